//! The compliance on an f32 factor refined to f64 (`tissue.factor_precision = "mixed"`)
//! against the f64 factor of the same matrix: C within 1e-9 of C_max on the phantom (mixed
//! form, L D L^T), the three-layer mesh with a skin 300 times stiffer than the fat (regions of
//! very different E are the hard case for refinement), and a nearly incompressible tissue
//! (nu = 0.49); the stats say which precision ran and how many refinement steps it took. And a
//! whole run: the f32 factor moves its series no more than a change of E in its sixteenth
//! digit does in f64 alone.

use cuffsim_study::resolve::resolve_str;
use std::path::{Path, PathBuf};

fn studies() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies")
}

/// The study's compliance (unit modulus) and stats, in f64 and in mixed precision.
fn both(name: &str, edits: &[(&str, &str)]) -> [(Vec<f64>, cuffsim_fem::assembly::SolveStats); 2] {
    let path = studies().join(name);
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (old, new) in edits {
        assert!(text.contains(old), "{name} has no `{old}`");
        text = text.replacen(old, new, 1);
    }
    ["double", "mixed"].map(|precision| {
        let with = text.replacen(
            "[tissue]\n",
            &format!("[tissue]\nfactor_precision = \"{precision}\"\n"),
            1,
        );
        let study = resolve_str(&path, &with).unwrap();
        let r = study.tissue.model().reduce_at_unit_modulus(false).unwrap();
        (r.compliance.c_m3_pa.clone(), r.compliance.stats)
    })
}

/// Largest |C_mixed - C_double| over the largest |C_double|.
fn difference(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

fn check(label: &str, name: &str, edits: &[(&str, &str)]) {
    let [(c64, s64), (c32, s32)] = both(name, edits);
    let e = difference(&c32, &c64);
    let mixed = s32
        .mixed_precision
        .expect("a mixed reduction reports how it did");
    println!(
        "{label}: {} unknowns, {:?} form; f32 factor {:.3} s ({} values) vs f64 {:.3} s ({} values); \
         {} refinement steps, fell back: {}; |C_mixed - C_double| = {e:.1e} of C_max",
        s64.free_dofs,
        s64.formulation,
        mixed.f32_numeric_s,
        mixed.f32_factor_values,
        s64.numeric_s,
        s64.factor_values,
        mixed.refinement_steps,
        mixed.fell_back_to_double
    );
    assert!(
        s64.mixed_precision.is_none(),
        "{label}: f64 reports no refinement"
    );
    // mesh.json's `solve` block: the precision's report only when mixed was asked for.
    let json = |s: &cuffsim_fem::assembly::SolveStats| serde_json::to_value(s).unwrap();
    assert!(json(&s64).get("mixed_precision").is_none(), "{label}");
    assert_eq!(
        json(&s32)["mixed_precision"]["refinement_steps"],
        mixed.refinement_steps,
        "{label}"
    );
    // Measured 0.5e-15 to 8.1e-15 (the largest with the stiff skin); the aim is 1e-9.
    assert!(e <= 2e-14, "{label}: C differs by {e:e} of C_max");
    if !mixed.fell_back_to_double {
        assert!((1..=12).contains(&mixed.refinement_steps), "{label}");
        // The f32 factor has the f64 factor's pattern: the same count of values.
        assert_eq!(mixed.f32_factor_values, s64.factor_values, "{label}");
    }
}

#[test]
fn mixed_precision_gives_the_double_precision_compliance_on_the_phantom() {
    check(
        "phantom, coarse, nu 0.45",
        "paper-phantom.toml",
        &[("mesh = \"default\"", "mesh = \"coarse\"")],
    );
}

#[test]
fn mixed_precision_gives_the_double_precision_compliance_on_three_layers() {
    check(
        "three layers, skin 300 x the fat",
        "three-layer-limb.toml",
        &[("youngs_modulus = \"150 kPa\"", "youngs_modulus = \"6 MPa\"")],
    );
}

#[test]
fn mixed_precision_gives_the_double_precision_compliance_when_nearly_incompressible() {
    check(
        "phantom, coarse, nu 0.49, mixed form",
        "paper-phantom.toml",
        &[
            ("mesh = \"default\"", "mesh = \"coarse\""),
            ("poisson_ratio = 0.45", "poisson_ratio = 0.49"),
        ],
    );
}

/// The phantom's run (coarse mesh) in f64, in mixed precision, and in f64 with E changed by
/// one part in 1e15: each series' largest difference from the f64 run, over its peak. C moves
/// by about 1e-15 either way; the run's series move by much more near the contact events
/// (lift-off at the end of deflation), where the integrator's step and event decisions amplify
/// any rounding-sized change of C to its own tolerance (rtol 1e-8). The f32 factor's change is
/// held to at most 3x the f64 perturbation's (measured here: 4.2e-10 against 3.0e-10; on the
/// default mesh both 4-6e-8, in the flows at lift-off), and both far inside rtol.
#[test]
fn a_run_on_the_f32_factor_moves_no_more_than_a_rounding_change_of_e() {
    let path = studies().join("paper-phantom.toml");
    let text = std::fs::read_to_string(&path).unwrap().replacen(
        "mesh = \"default\"",
        "mesh = \"coarse\"",
        1,
    );
    let run = |precision: &str, modulus: &str| {
        let text = text
            .replacen(
                "[tissue]\n",
                &format!("[tissue]\nfactor_precision = \"{precision}\"\n"),
                1,
            )
            .replacen(
                "youngs_modulus = \"50 kPa\"",
                &format!("youngs_modulus = \"{modulus}\""),
                1,
            );
        let study = resolve_str(&path, &text).unwrap();
        cuffsim_study::simulate(&study).unwrap().trajectory
    };
    let double = run("double", "50 kPa");
    let mixed = run("mixed", "50 kPa");
    let perturbed = run("double", "50.00000000000005 kPa");
    let worst = |other: &cuffsim_dynamics::simulate::Trajectory| {
        assert_eq!(other.time_s.len(), double.time_s.len());
        let mut worst = 0.0f64;
        for (a, b) in double.bladders.iter().zip(&other.bladders) {
            for (x, y) in [
                (&a.p_pa, &b.p_pa),
                (&a.flow_kg_s, &b.flow_kg_s),
                (&a.volume_m3, &b.volume_m3),
            ] {
                let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for (u, v) in x.iter().zip(y) {
                    worst = worst.max((u - v).abs() / peak);
                }
            }
        }
        worst
    };
    let (by_f32, by_e) = (worst(&mixed), worst(&perturbed));
    println!(
        "largest change of a series over its peak: f32 factor {by_f32:.2e}, E + 1e-15 E {by_e:.2e}"
    );
    assert!(by_e > 0.0, "the perturbation reaches the run");
    assert!(by_f32 <= 3.0 * by_e, "{by_f32:e} against {by_e:e}");
    assert!(by_f32 < 1e-6, "{by_f32:e}");
}
