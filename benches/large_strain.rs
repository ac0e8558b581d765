//! The large-strain static solve of the six-band phantom (R = 55 mm, L = 200 mm, bone 15 mm,
//! sliding ends; the neo-Hookean of FEBio's form with the small-strain E = 50 kPa and
//! nu = 0.45, so the mixed form as `cuffsim load` takes it) under a follower pressure on
//! every band, against the linear compliance of the same mesh and form. Prints each load
//! step's Newton residuals, the footprint volumes against the linear C p, the times and the
//! peak memory (what `cuffsim load studies/paper-phantom-neo-hookean.toml
//! --pressure "30 kPa"` solves).
//!
//! Run: `cargo bench --bench large_strain [-- coarse|default|fine] [-- PRESSURE_KPA]
//! [-- displacement]` (default preset, 30 kPa, the mixed form).

use cuffsim_fem::finite_strain::hyperelastic::NeoHookean;
use cuffsim_fem::finite_strain::newton::{LargeStrainTissue, NewtonSettings, solve};
use cuffsim_fem::{Formulation, ReductionOptions, Supports, compliance};
use cuffsim_mesh::Preset;
use std::time::Instant;

mod common;
use common::{PHANTOM_MATERIAL, large_strain_phantom_mesh, peak_rss_mb};

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let formulation = if args.iter().any(|a| a == "displacement") {
        Formulation::Displacement
    } else {
        Formulation::Auto
    };
    let preset = match args
        .iter()
        .find(|a| a.parse::<f64>().is_err() && *a != "displacement")
        .map(String::as_str)
    {
        None | Some("default") => Preset::Default,
        Some("coarse") => Preset::Coarse,
        Some("fine") => Preset::Fine,
        Some(other) => panic!("unknown preset {other}"),
    };
    let pressure_pa = args
        .iter()
        .find_map(|a| a.parse::<f64>().ok())
        .unwrap_or(30.0)
        * 1e3;
    let mesh = large_strain_phantom_mesh(preset);
    let m = PHANTOM_MATERIAL;
    let supports = Supports::plane_strain();
    let t0 = Instant::now();
    let linear = compliance(
        &mesh,
        &[m],
        &supports,
        &ReductionOptions {
            formulation,
            ..ReductionOptions::default()
        },
    )
    .unwrap();
    let linear_s = t0.elapsed().as_secs_f64();
    println!(
        "{preset:?} preset, {:?}: {} nodes, {} unknowns; linear compliance {linear_s:.2} s",
        linear.stats.formulation,
        mesh.nodes.len(),
        linear.stats.free_dofs
    );
    let tissue = LargeStrainTissue {
        mesh: &mesh,
        materials: vec![std::sync::Arc::new(NeoHookean::from_linear(&m))],
        supports,
        formulation,
    };
    let t1 = Instant::now();
    let solution = solve(&tissue, &[pressure_pa; 6], &NewtonSettings::default()).unwrap();
    let load_s = t1.elapsed().as_secs_f64();
    let mut iterations = 0;
    for step in &solution.steps {
        iterations += step.residuals.len() - 1;
        let shown: Vec<String> = step.residuals.iter().map(|r| format!("{r:.1e}")).collect();
        println!(
            "  load {:5.3} ({:5.1} kPa): residuals {}",
            step.load_factor,
            step.load_factor * pressure_pa * 1e-3,
            shown.join(" ")
        );
    }
    let c = &linear.c_m3_pa;
    let last = &solution.steps.last().unwrap().volumes_m3;
    for (k, v) in last.iter().enumerate() {
        let lin: f64 = (0..6).map(|j| c[k * 6 + j] * pressure_pa).sum();
        println!(
            "  band {}: volume {:.2} mL, linear {:.2} mL ({:+.1} %)",
            k + 1,
            v * 1e6,
            lin * 1e6,
            (v / lin - 1.0) * 100.0
        );
    }
    println!(
        "large strain at {:.0} kPa: {} load steps, {iterations} Newton iterations, {load_s:.1} s ({:.1}x the linear compliance); peak memory {:.0} MB",
        pressure_pa * 1e-3,
        solution.steps.len(),
        load_s / linear_s,
        peak_rss_mb()
    );
}
