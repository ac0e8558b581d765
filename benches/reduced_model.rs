//! The reduced large-strain model of the six-band phantom: its offline cost
//! against the linear compliance of the same mesh and form, its size, the time of one reduced
//! equilibrium (cold, and warm-started as the integrator's next call would be), and its
//! footprint volumes against full-order static solves at a few pressure combinations inside
//! its range (the ln J neo-Hookean from E 50 kPa and nu 0.45, the mixed form).
//!
//! Run: `cargo bench --bench reduced_model [-- coarse|default|fine] [-- RANGE_KPA]
//! [-- CHECKS]` (default preset, 20 kPa, two full-order checks).

use cuffsim_fem::finite_strain::hyperelastic::{HyperelasticMaterial, NeoHookean};
use cuffsim_fem::finite_strain::newton::{LargeStrainTissue, NewtonSettings, solve};
use cuffsim_fem::reduced::{ReducedModel, ReducedSettings, build};
use cuffsim_fem::{Formulation, ReductionOptions, Supports, compliance};
use cuffsim_mesh::Preset;
use std::sync::Arc;
use std::time::Instant;

mod common;
use common::{PHANTOM_MATERIAL, large_strain_phantom_mesh, peak_rss_mb};

fn main() {
    let (preset, range_pa, checks) = arguments();
    let mesh = Arc::new(large_strain_phantom_mesh(preset));
    let m = PHANTOM_MATERIAL;
    let supports = Supports::plane_strain();
    let t0 = Instant::now();
    let linear = compliance(&mesh, &[m], &supports, &ReductionOptions::default()).unwrap();
    let linear_s = t0.elapsed().as_secs_f64();
    println!(
        "{preset:?} preset, {:?}: {} nodes, {} unknowns; linear compliance {linear_s:.2} s",
        linear.stats.formulation,
        mesh.nodes.len(),
        linear.stats.free_dofs
    );
    let materials: Vec<Arc<dyn HyperelasticMaterial>> = vec![Arc::new(NeoHookean::from_linear(&m))];
    let settings = ReducedSettings {
        range_pa,
        ..ReducedSettings::default()
    };
    let model = build(
        mesh.clone(),
        materials.clone(),
        supports,
        Formulation::Auto,
        &settings,
    )
    .unwrap();
    print_offline(&model, range_pa, linear_s);
    // Online: one equilibrium from rest, then one warm-started 1 % away.
    let z: Vec<f64> = (0..6).map(|k| range_pa * (0.4 + 0.1 * k as f64)).collect();
    let z2: Vec<f64> = z.iter().map(|p| 0.99 * p).collect();
    time_equilibria(&model, &z, &z2);
    time_surface(&model, &z2);
    let tissue = LargeStrainTissue {
        mesh: mesh.as_ref(),
        materials,
        supports,
        formulation: Formulation::Auto,
    };
    let combos: Vec<Vec<f64>> = vec![
        vec![range_pa; 6],
        vec![0.0, 0.0, 0.0, range_pa, 0.0, 0.0],
        z.clone(),
    ];
    for zc in combos.iter().take(checks) {
        check_against_full_order(&model, &tissue, zc);
    }
    println!("peak memory {:.0} MB", peak_rss_mb());
}

/// (preset, range in Pa, number of full-order checks) from the command line.
fn arguments() -> (Preset, f64, usize) {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let preset = match args
        .iter()
        .find(|a| a.parse::<f64>().is_err())
        .map(String::as_str)
    {
        None | Some("default") => Preset::Default,
        Some("coarse") => Preset::Coarse,
        Some("fine") => Preset::Fine,
        Some(other) => panic!("unknown preset {other}"),
    };
    let numbers: Vec<f64> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let range_pa = numbers.first().copied().unwrap_or(20.0) * 1e3;
    let checks = numbers.get(1).copied().unwrap_or(2.0) as usize;
    (preset, range_pa, checks)
}

fn print_offline(model: &ReducedModel, range_pa: f64, linear_s: f64) {
    let r = &model.report;
    println!(
        "reduced model: {} unknowns ({} responses, {} derivatives, {} pressure modes), {} of {} elements sampled \
         (fit {:.1e} over {} states), range 0-{:.0} kPa; built in {:.1} s = {:.2}x the linear compliance",
        r.basis_size,
        r.linear_modes,
        r.derivative_modes,
        r.pressure_modes,
        r.sampled_elements,
        r.elements,
        r.ecsw_residual,
        r.training_states,
        range_pa * 1e-3,
        r.offline_s,
        r.offline_s / linear_s
    );
}

/// One equilibrium at `z` from rest, and the mean of 20 at `z2` warm-started from it.
fn time_equilibria(model: &ReducedModel, z: &[f64], z2: &[f64]) {
    let t = Instant::now();
    let cold = model.equilibrium(z, None).unwrap();
    let cold_ms = t.elapsed().as_secs_f64() * 1e3;
    let reps = 20;
    let t = Instant::now();
    let mut warm = cold.clone();
    for _ in 0..reps {
        warm = model.equilibrium(z2, Some(&cold.q)).unwrap();
    }
    let warm_ms = t.elapsed().as_secs_f64() * 1e3 / reps as f64;
    println!(
        "one equilibrium: {cold_ms:.2} ms from rest ({} Newton iterations), {warm_ms:.2} ms warm-started ({} iterations)",
        cold.iterations, warm.iterations
    );
}

/// The degree-4 response surface: its fit, and the time of one evaluation with the Jacobian.
fn time_surface(model: &ReducedModel, z: &[f64]) {
    let (surface, fit) = model.tabulate(4).unwrap();
    let (mut v, mut j) = (vec![0.0; 6], vec![0.0; 36]);
    let t = Instant::now();
    for _ in 0..10_000 {
        surface.evaluate(z, &mut v, Some(&mut j));
    }
    println!(
        "response surface: degree {}, {} terms, fitted to {} equilibria in {:.1} s; against the reduced model at {} more: \
         volumes {:.1e}, Jacobian {:.1e}; {:.1} us per evaluation with the Jacobian",
        fit.degree,
        fit.terms,
        fit.fit_points,
        fit.build_s,
        fit.check_points,
        fit.volume_error,
        fit.jacobian_error,
        t.elapsed().as_secs_f64() * 1e6 / 1e4
    );
}

/// The reduced volumes at `z` against a full-order static solve's.
fn check_against_full_order(
    model: &ReducedModel,
    tissue: &LargeStrainTissue<'_, cuffsim_mesh::TetMesh>,
    z: &[f64],
) {
    let t = Instant::now();
    let full = solve(tissue, z, &NewtonSettings::default()).unwrap();
    let full_s = t.elapsed().as_secs_f64();
    let vf = &full.steps.last().unwrap().volumes_m3;
    let vr = model.equilibrium(z, None).unwrap().volumes_m3;
    let largest = vf.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let worst = (vf.iter().zip(&vr))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let kpa: Vec<String> = z.iter().map(|p| format!("{:.0}", p * 1e-3)).collect();
    println!(
        "  against full order at [{}] kPa: largest error {:.2e} of the largest volume ({:.2} mL); full solve {full_s:.1} s",
        kpa.join(", "),
        worst / largest,
        largest * 1e6
    );
}
