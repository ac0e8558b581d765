//! Mesh convergence of the large-strain footprint volume in 3D (issue 17): the six-band
//! phantom of `large_strain.rs` with band 4 alone at 30 kPa (about 20 % mean strain through
//! the 40 mm of tissue under it), mixed form, at the coarse, default and fine presets, against
//! the axisymmetric solution of the same problem (a full band is axisymmetric) at R / 28 and
//! its Richardson extrapolation from R / 7, R / 14, R / 28. Prints each preset's volume, its
//! error, the Newton work, the time and the peak memory.
//!
//! Run: `cargo bench --bench large_strain_convergence [-- coarse|default|fine ...]` (all three
//! when none is named).

use cuffsim_fem::finite_strain::hyperelastic::NeoHookean;
use cuffsim_fem::finite_strain::newton::{LargeStrainTissue, NewtonSettings, solve};
use cuffsim_fem::{Formulation, Supports};
use cuffsim_mesh::axisym::mesh_axisym;
use cuffsim_mesh::{Bone, Footprint, LimbGeometry, Preset};
use std::time::Instant;

mod common;
use common::{PHANTOM_LENGTH_M, PHANTOM_MATERIAL, PHANTOM_RADIUS_M, peak_rss_mb, phantom_mesh};

const PRESSURES_PA: [f64; 6] = [0.0, 0.0, 0.0, 30e3, 0.0, 0.0];

fn tissue<M: cuffsim_fem::finite_strain::newton::Domain>(mesh: &M) -> LargeStrainTissue<'_, M> {
    LargeStrainTissue {
        mesh,
        materials: vec![std::sync::Arc::new(NeoHookean::from_linear(
            &PHANTOM_MATERIAL,
        ))],
        supports: Supports::plane_strain(),
        formulation: Formulation::Auto,
    }
}

/// Band 4's volume on the half-section at R / per_radius, m^3.
fn axisymmetric(per_radius: f64) -> f64 {
    let bone = Some(Bone {
        radius_m: 0.015,
        offset_m: [0.0, 0.0],
    });
    let mesh = mesh_axisym(
        &LimbGeometry::cylinder(PHANTOM_RADIUS_M, PHANTOM_LENGTH_M, bone),
        &Footprint::tile(PHANTOM_LENGTH_M, 6),
        PHANTOM_RADIUS_M / per_radius,
    )
    .unwrap();
    let solution = solve(&tissue(&mesh), &PRESSURES_PA, &NewtonSettings::default()).unwrap();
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
    if presets.is_empty() {
        presets = vec![Preset::Coarse, Preset::Default, Preset::Fine];
    }
    let v: Vec<f64> = [7.0, 14.0, 28.0].iter().map(|&n| axisymmetric(n)).collect();
    let r = (v[2] - v[1]) / (v[1] - v[0]);
    let limit = v[2] + (v[2] - v[1]) * r / (1.0 - r);
    println!(
        "axisymmetric band 4 at 30 kPa: {:.3} mL at R / 28, extrapolated {:.3} mL (rate h^{:.2})",
        v[2] * 1e6,
        limit * 1e6,
        -r.log2()
    );
    for preset in presets {
        let mesh = phantom_mesh(preset);
        let t0 = Instant::now();
        let solution = solve(&tissue(&mesh), &PRESSURES_PA, &NewtonSettings::default()).unwrap();
        let seconds = t0.elapsed().as_secs_f64();
        let iterations: usize = solution.steps.iter().map(|s| s.residuals.len() - 1).sum();
        let volume = solution.steps.last().unwrap().volumes_m3[3];
        println!(
            "{preset:?} (h = R / {:.1}): {} nodes; band 4 {:.3} mL, {:+.2} % from the axisymmetric R / 28, {:+.2} % from its limit; {} load steps, {iterations} Newton iterations, {seconds:.0} s, peak memory {:.0} MB",
            PHANTOM_RADIUS_M / preset.element_size_m(PHANTOM_RADIUS_M),
            mesh.nodes.len(),
            volume * 1e6,
            (volume / v[2] - 1.0) * 100.0,
            (volume / limit - 1.0) * 100.0,
            solution.steps.len(),
            peak_rss_mb()
        );
    }
}
