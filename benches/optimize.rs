//! Optimisation speed: the bundled `studies/optimise-gradient.toml` (18 design variables: h0,
//! K_sh and Q of six bladders on the FE phantom at the default preset, from the base study's
//! neutral design), on 1 and on 2 finite-difference threads. Reports the FE factorisation time
//! separately from the optimisation after it, with iterations and simulated cycles.
//!
//! Run: `cargo bench --bench optimize` (`-- --threads 2` for one thread count). Output goes to
//! a temporary folder.

use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let threads: Vec<usize> = match args.iter().position(|a| a == "--threads") {
        Some(i) => vec![args[i + 1].parse().expect("a thread count")],
        None => vec![1, 2],
    };
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/optimise-gradient.toml");
    let problem = cuffsim_optimize::prepare(&file).expect("the bundled study is valid");
    let dir = tempfile::tempdir().unwrap();
    for t in threads {
        let report = cuffsim_optimize::run(
            &problem,
            &dir.path().join(format!("t{t}")),
            &cuffsim_optimize::Options {
                threads: Some(t),
                quiet: true,
                recording: cuffsim_study::Recording::off(),
            },
        )
        .expect("the optimisation runs");
        let s = &report.summary;
        println!(
            "optimise-gradient, {t} thread(s): {} variables; {} FE factorisation in {:.2} s; then {} iterations, \
             {} simulated cycles in {:.2} s ({:.2} ms per cycle and thread); {}; {}",
            s.variables.len(),
            s.factorisations,
            s.factorisation_s,
            s.iterations,
            s.simulated_cycles,
            s.optimisation_s,
            s.optimisation_s * 1e3 * t as f64 / s.simulated_cycles as f64,
            s.stop_message,
            s.status_message
        );
    }
}
