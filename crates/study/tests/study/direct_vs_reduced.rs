//! The reduced path (compliance matrix + the shared integrator) against the direct coupled
//! stepper (the whole displacement field and the gas in one implicit step, Newton and PCG), on
//! the six-band phantom at the coarse preset (docs/model.md section 5).

use cuffsim_direct::DirectSettings;
use cuffsim_dynamics::{IntegrationSettings, simulate};
use cuffsim_study::resolve_str;
use std::path::Path;

/// The bundled phantom with the lines of the given keys replaced (`key = value`, comments and
/// all), and the displacement form (the direct stepper's PCG needs a definite operator).
fn phantom(edits: &[(&str, String)]) -> cuffsim_study::ResolvedStudy {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies/paper-phantom.toml");
    let text: Vec<String> = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .map(|line| {
            let key = line.split('=').next().unwrap_or("").trim();
            let line = match edits.iter().find(|(k, _)| *k == key) {
                Some((k, v)) => format!("{k} = {v}"),
                None => line.to_string(),
            };
            if key == "mesh" {
                format!("{line}\nformulation = \"displacement\"")
            } else {
                line
            }
        })
        .collect();
    resolve_str(&p, &text.join("\n")).unwrap()
}

/// Both paths on the phantom with `edits`, sampled at the same times; the largest
/// |p_direct - p_reduced| over the run, relative to each bladder's peak p.
fn compare(edits: &[(&str, String)], rtol: f64) -> f64 {
    let study = phantom(edits);
    let Some(fe) = study.tissue.fe() else {
        panic!("the phantom has an FE tissue")
    };
    let (tissue, _) = cuffsim_tissue::reduced_tissue(&study, false).unwrap();
    let net = study.network(tissue);
    let interval = study.solver.output_interval_s;
    let t0 = std::time::Instant::now();
    let reduced = simulate(
        &net,
        &IntegrationSettings {
            rtol,
            ..study.solver
        },
    )
    .unwrap();
    let t_reduced = t0.elapsed().as_secs_f64();
    let direct = cuffsim_study::simulate_direct(
        fe,
        &net.bladders,
        net.air,
        net.reference,
        &DirectSettings {
            rtol,
            output_interval_s: interval,
            end_time_s: study.solver.end_time_s,
            ..DirectSettings::default()
        },
    )
    .unwrap();
    println!(
        "tau {} s: reduced {t_reduced:.4} s ({} steps); direct {:?}",
        fe.retardation_s, reduced.stats.steps, direct.stats
    );
    let d = &direct.trajectory;
    assert_eq!(reduced.time_s.len(), d.time_s.len());
    let mut worst = 0.0f64;
    for (a, b) in reduced.bladders.iter().zip(&d.bladders) {
        let peak = a.p_pa.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(peak > 1e3, "the bladders inflate");
        for (i, (x, y)) in a.p_pa.iter().zip(&b.p_pa).enumerate() {
            assert!((reduced.time_s[i] - d.time_s[i]).abs() < 1e-9);
            worst = worst.max((x - y).abs() / peak);
        }
    }
    println!(
        "tau {} s: worst |dp| / peak p = {worst:e}",
        fe.retardation_s
    );
    worst
}

/// The phantom at the coarse preset on a compressed cycle, all six bladders together (0.5 s
/// inflate, 0.25 s hold, 0.5 s deflate): every phase, with the full cross-talk, in 1.25 s of
/// simulated time and three valve switchings. Every switching starts a transient that the
/// direct stepper resolves to rtol 1e-9 with many small implicit steps, each several PCG
/// solves on the whole field: this is minutes of work for it, milliseconds for the reduced path.
fn compressed_phantom(tau_s: f64) -> Vec<(&'static str, String)> {
    vec![
        ("retardation_time", format!("\"{tau_s} s\"")),
        ("mesh", "\"coarse\"".into()),
        ("inflate", "\"0.5 s\"".into()),
        ("hold", "\"0.25 s\"".into()),
        ("deflate", "\"0.5 s\"".into()),
        ("output_interval", "\"0.125 s\"".into()),
        ("delay", "\"0 s\"".into()),
    ]
}

#[test]
fn direct_stepping_matches_the_reduced_path_without_tissue_damping() {
    // tau = 0: the displacement field is algebraic (an index-1 system for the direct stepper).
    let worst = compare(&compressed_phantom(0.0), 1e-9);
    assert!(worst < 1e-6, "{worst:e}");
}

#[test]
fn direct_stepping_matches_the_reduced_path_with_kelvin_voigt_tissue() {
    let worst = compare(&compressed_phantom(1.0), 1e-9);
    assert!(worst < 1e-6, "{worst:e}");
}

/// The direct stepper's preconditioner factorised in f32 (`tissue.factor_precision = "mixed"`)
/// gives the f64 preconditioner's run: PCG iterates to the same tolerance on either, so the
/// pressures agree to the solver's tolerances, not bit for bit: within 1.6e-14 of each
/// bladder's peak over the first 0.25 s of the compressed cycle (the inflation's transient),
/// with 870 PCG iterations against 635 and the stepping 0.85x the time.
#[test]
fn an_f32_preconditioner_gives_the_f64_direct_run() {
    let study = phantom(&compressed_phantom(0.0));
    let Some(fe) = study.tissue.fe() else {
        panic!("the phantom has an FE tissue")
    };
    let (tissue, _) = cuffsim_tissue::reduced_tissue(&study, false).unwrap();
    let net = study.network(tissue);
    let run = |precision| {
        cuffsim_study::simulate_direct(
            fe,
            &net.bladders,
            net.air,
            net.reference,
            &DirectSettings {
                rtol: 1e-9,
                output_interval_s: study.solver.output_interval_s,
                end_time_s: Some(0.25),
                precision,
                ..DirectSettings::default()
            },
        )
        .unwrap()
    };
    let double = run(cuffsim_fem::Precision::Double);
    let single = run(cuffsim_fem::Precision::Mixed);
    let mut worst = 0.0f64;
    for (a, b) in double
        .trajectory
        .bladders
        .iter()
        .zip(&single.trajectory.bladders)
    {
        let peak = a.p_pa.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, y) in a.p_pa.iter().zip(&b.p_pa) {
            worst = worst.max((x - y).abs() / peak);
        }
    }
    println!(
        "f64 preconditioner {:?}\nf32 preconditioner {:?}\nworst |dp| / peak p = {worst:e}",
        double.stats, single.stats
    );
    assert!(worst < 5e-14, "{worst:e}");
}
