//! Mesh convergence of the large-strain footprint volume in 3D: the six-band phantom of
//! `large_strain.rs` with band 4 alone at 30 kPa (about 20 % mean strain through the 40 mm of
//! tissue under it), mixed form, for the neo-Hookean law in FEBio's form and in the
//! isochoric/volumetric split (`mooney_rivlin` with c01 = 0), at the coarse, default and fine
//! presets, against the axisymmetric solution of the same problem (a full band is
//! axisymmetric) at R / 56 (within 0.01 % of R / 28, both graded as a large-strain tissue is). Prints
//! each preset's volume, its error, the linear C p of the same mesh, the Newton work, the time
//! and the peak memory.
//!
//! Run: `cargo bench --bench large_strain_convergence [-- coarse|default|fine ...]
//! [linear-grading]` (all three presets when none is named; `linear-grading` meshes the 3D
//! phantom as for the linear compliance instead of as a large-strain tissue is).

use cuffsim_fem::finite_strain::hyperelastic::{HyperelasticMaterial, MooneyRivlin, NeoHookean};
use cuffsim_fem::finite_strain::newton::{
    LargeStrainTissue, NewtonSettings, linear_volumes, solve,
};
use cuffsim_fem::{Formulation, Supports};
use cuffsim_mesh::axisym::mesh_axisym_sized;
use cuffsim_mesh::{Bone, EdgeGrading, Footprint, LimbGeometry, Preset};
use std::time::Instant;

mod common;
use common::{
    PHANTOM_LENGTH_M, PHANTOM_MATERIAL, PHANTOM_RADIUS_M, large_strain_phantom_mesh, peak_rss_mb,
    phantom_mesh,
};

const PRESSURES_PA: [f64; 6] = [0.0, 0.0, 0.0, 30e3, 0.0, 0.0];

type Law = std::sync::Arc<dyn HyperelasticMaterial>;

fn tissue<'a, M: cuffsim_fem::finite_strain::newton::Domain>(
    mesh: &'a M,
    law: &Law,
) -> LargeStrainTissue<'a, M> {
    LargeStrainTissue {
        mesh,
        materials: vec![law.clone()],
        supports: Supports::plane_strain(),
        formulation: Formulation::Auto,
    }
}

/// Band 4's volume on the half-section at R / per_radius, m^3.
fn axisymmetric(per_radius: f64, law: &Law) -> f64 {
    let bone = Some(Bone {
        radius_m: 0.015,
        offset_m: [0.0, 0.0],
    });
    let h = PHANTOM_RADIUS_M / per_radius;
    let mesh = mesh_axisym_sized(
        &LimbGeometry::cylinder(PHANTOM_RADIUS_M, PHANTOM_LENGTH_M, bone),
        &Footprint::tile(PHANTOM_LENGTH_M, 6),
        h,
        h,
        EdgeGrading::LargeStrain,
    )
    .unwrap();
    let solution = solve(
        &tissue(&mesh, law),
        &PRESSURES_PA,
        &NewtonSettings::default(),
    )
    .unwrap();
    solution.steps.last().unwrap().volumes_m3[3]
}

fn main() {
    let mut presets: Vec<Preset> = std::env::args()
        .skip(1)
        .filter_map(|a| match a.as_str() {
            "coarse" => Some(Preset::Coarse),
            "default" => Some(Preset::Default),
            "fine" => Some(Preset::Fine),
            _ => None,
        })
        .collect();
    // The 3D meshes graded at the band edges as for the linear compliance, to compare.
    let linear_grading = std::env::args().any(|a| a == "linear-grading");
    if presets.is_empty() {
        presets = vec![Preset::Coarse, Preset::Default, Preset::Fine];
    }
    let laws: [(&str, Law); 2] = [
        (
            "neo-Hookean (FEBio's form)",
            std::sync::Arc::new(NeoHookean::from_linear(&PHANTOM_MATERIAL)),
        ),
        (
            "neo-Hooke in the split form",
            std::sync::Arc::new(MooneyRivlin::from_linear(&PHANTOM_MATERIAL, 0.0)),
        ),
    ];
    // The section at R / 28 and R / 56: the second is the reference, the change between
    // them says how far it is from converged.
    let references: Vec<[f64; 2]> = laws
        .iter()
        .map(|(name, law)| {
            let v = [axisymmetric(28.0, law), axisymmetric(56.0, law)];
            println!(
                "{name}, axisymmetric band 4 at 30 kPa: {:.3} mL at R / 56 ({:+.3} % from R / 28)",
                v[1] * 1e6,
                (v[1] / v[0] - 1.0) * 100.0
            );
            v
        })
        .collect();
    for preset in presets {
        let mesh = if linear_grading {
            phantom_mesh(preset)
        } else {
            large_strain_phantom_mesh(preset)
        };
        for ((name, law), reference) in laws.iter().zip(&references) {
            let t0 = Instant::now();
            let t = tissue(&mesh, law);
            let solution = solve(&t, &PRESSURES_PA, &NewtonSettings::default()).unwrap();
            let seconds = t0.elapsed().as_secs_f64();
            let linear =
                linear_volumes(&t, &PRESSURES_PA, cuffsim_fem::Precision::Double).unwrap()[3];
            let iterations: usize = solution.steps.iter().map(|s| s.residuals.len() - 1).sum();
            let volume = solution.steps.last().unwrap().volumes_m3[3];
            println!(
                "{preset:?} (h = R / {:.1}), {name}: {} nodes, {} elements; band 4 {:.3} mL, {:+.2} % from the axisymmetric R / 56; linear C p {:.3} mL; {} load steps, {iterations} Newton iterations, {seconds:.0} s, peak memory so far {:.0} MB",
                PHANTOM_RADIUS_M / preset.element_size_m(PHANTOM_RADIUS_M),
                mesh.nodes.len(),
                mesh.tets.len(),
                volume * 1e6,
                (volume / reference[1] - 1.0) * 100.0,
                linear * 1e6,
                solution.steps.len(),
                peak_rss_mb()
            );
        }
    }
}
