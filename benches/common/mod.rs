//! What several benches share: the six-band phantom of the FE benches (R = 55 mm,
//! L = 200 mm, bone 15 mm, E = 50 kPa, nu = 0.45) and the peak-memory reading. Each bench uses
//! a part of it.
#![allow(dead_code)]

use cuffsim_fem::Material;
use cuffsim_mesh::{Bone, EdgeGrading, Footprint, LimbGeometry, Preset, TetMesh, mesh_limb_graded};

/// Skin radius and length of the phantom, m.
pub const PHANTOM_RADIUS_M: f64 = 0.055;
pub const PHANTOM_LENGTH_M: f64 = 0.2;

/// The phantom meshed at a preset for the linear compliance: six equal bands tiling its
/// length, a centred 15 mm bone.
pub fn phantom_mesh(preset: Preset) -> TetMesh {
    phantom_mesh_graded(preset, EdgeGrading::Linear)
}

/// The phantom meshed at a preset, graded towards the band edges as a large-strain tissue
/// is (what `cuffsim` meshes for a hyperelastic `tissue.material`).
pub fn large_strain_phantom_mesh(preset: Preset) -> TetMesh {
    phantom_mesh_graded(preset, EdgeGrading::LargeStrain)
}

fn phantom_mesh_graded(preset: Preset, edge_grading: EdgeGrading) -> TetMesh {
    let bone = Some(Bone {
        radius_m: 0.015,
        offset_m: [0.0, 0.0],
    });
    mesh_limb_graded(
        &LimbGeometry::cylinder(PHANTOM_RADIUS_M, PHANTOM_LENGTH_M, bone),
        &Footprint::tile(PHANTOM_LENGTH_M, 6),
        preset.element_size_m(PHANTOM_RADIUS_M),
        edge_grading,
    )
    .unwrap()
}

/// The phantom's small-strain material.
pub const PHANTOM_MATERIAL: Material = Material {
    youngs_modulus_pa: 50e3,
    poisson_ratio: 0.45,
};

/// The process's peak resident memory (VmHWM), MB; NaN where /proc is not there.
pub fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<f64>().ok())
            })
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}
