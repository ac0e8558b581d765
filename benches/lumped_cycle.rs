//! Speed of one six-bladder 38 s cycle of the paper study: lumped tissue (target under 1 ms),
//! and FE tissue after the factorisation (target under 5 ms; the 6 x 6 compliance matrix of
//! studies/paper-phantom.toml at the coarse preset, computed once before timing).
//!
//! Run: `cargo bench --bench lumped_cycle`. Prints the integrator's work, then divan's timings of
//! (a) the integration with output only at phase boundaries and (b) with the study's 10 ms
//! output samples, (c) the FE-tissue cycle, and (d) study-file resolution.

use cuffsim_dynamics::{IntegrationSettings, simulate};
use std::path::Path;

fn study() -> cuffsim_study::ResolvedStudy {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/paper-phantom-lumped.toml");
    cuffsim_study::resolve_file(&path).expect("bundled study")
}

fn network(s: &cuffsim_study::ResolvedStudy) -> cuffsim_dynamics::Network {
    s.network(s.tissue.model().bladder_tissue(&s.areas_m2(), None))
}

fn boundaries_only(s: &IntegrationSettings) -> IntegrationSettings {
    IntegrationSettings {
        output_interval_s: 1e9,
        ..*s
    }
}

/// The lumped study's bladders on the FE phantom's compliance (full 6 x 6, cross-talk included).
fn fe_network() -> cuffsim_dynamics::Network {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/paper-phantom.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("mesh = \"default\"", "mesh = \"coarse\"");
    let fe_study = cuffsim_study::resolve_str(&path, &text).expect("bundled FE study");
    let (tissue, _) = cuffsim_tissue::reduced_tissue(&fe_study, false).expect("compliance");
    // Same schedule as the lumped benchmark: all bladders together, one 38 s cycle.
    study().network(tissue)
}

fn main() {
    let s = study();
    let tr = simulate(&fe_network(), &boundaries_only(&s.solver)).expect("simulate FE");
    println!(
        "FE tissue (full C): {} steps, {} rejected, {} rhs evaluations",
        tr.stats.steps, tr.stats.rejected_steps, tr.stats.rhs_evaluations
    );
    for (label, solver) in [
        ("boundary output", boundaries_only(&s.solver)),
        ("10 ms output", s.solver),
    ] {
        let tr = simulate(&network(&s), &solver).expect("simulate");
        println!(
            "{label}: {} bladders, rtol {:e}: {} steps, {} rejected, {} rhs evaluations, {} samples",
            s.bladders.len(),
            solver.rtol,
            tr.stats.steps,
            tr.stats.rejected_steps,
            tr.stats.rhs_evaluations,
            tr.time_s.len()
        );
    }
    divan::main();
}

#[divan::bench]
fn cycle_boundary_output(b: divan::Bencher) {
    let s = study();
    let net = network(&s);
    let solver = boundaries_only(&s.solver);
    b.bench(|| simulate(divan::black_box(&net), &solver).unwrap());
}

#[divan::bench]
fn cycle_10ms_output(b: divan::Bencher) {
    let s = study();
    let net = network(&s);
    b.bench(|| simulate(divan::black_box(&net), &s.solver).unwrap());
}

#[divan::bench]
fn cycle_fe_tissue_boundary_output(b: divan::Bencher) {
    let s = study();
    let net = fe_network();
    let solver = boundaries_only(&s.solver);
    b.bench(|| simulate(divan::black_box(&net), &solver).unwrap());
}

#[divan::bench]
fn resolve_study_file() -> cuffsim_study::ResolvedStudy {
    study()
}
