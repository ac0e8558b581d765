//! Speed of one six-bladder 38 s cycle of the lumped paper study (issue: under 1 ms).
//!
//! Run: `cargo bench --bench lumped_cycle`. Prints the integrator's work, then divan's timings of
//! (a) the integration with output only at phase boundaries and (b) with the study's 10 ms
//! output samples, and (c) study-file resolution.

use cuffsim_dynamics::{Solver, simulate};
use std::path::Path;

fn study() -> cuffsim_study::ResolvedStudy {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/paper-phantom-lumped.toml");
    cuffsim_study::resolve_file(&path).expect("bundled study")
}

fn network(s: &cuffsim_study::ResolvedStudy) -> cuffsim_dynamics::Network {
    s.network(s.lumped_tissue().expect("a lumped study"))
}

fn boundaries_only(s: &Solver) -> Solver {
    Solver {
        output_interval_s: 1e9,
        ..*s
    }
}

fn main() {
    let s = study();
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
fn resolve_study_file() -> cuffsim_study::ResolvedStudy {
    study()
}
