//! Optimisation speed: the bundled `studies/optimise-gradient.toml` (18 design variables: h0,
//! K_sh and Q of six bladders on the FE phantom at the default preset, from the base study's
//! neutral design), on 1 and on 2 finite-difference threads. Reports the FE factorisation time
//! separately from the optimisation after it, with iterations and simulated cycles.
//!
//! First the cost of one evaluation at the start design, split into making its study (the
//! values set in place, and for comparison the route before: the design written into the
//! study's document and the document resolved) and the whole evaluation (the study and the
//! cycle).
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
    evaluation_cost(&problem);
    let dir = tempfile::tempdir().unwrap();
    for t in threads {
        let report = cuffsim_optimize::run(
            &problem,
            &dir.path().join(format!("t{t}")),
            &cuffsim_optimize::OptimizeOptions {
                threads: Some(t),
                quiet: true,
                recording: cuffsim_study::Recording::off(),
                ..cuffsim_optimize::OptimizeOptions::default()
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

/// Milliseconds per call of `f`, over `n` calls.
fn ms_per_call(n: usize, mut f: impl FnMut()) -> f64 {
    let t = std::time::Instant::now();
    for _ in 0..n {
        f();
    }
    t.elapsed().as_secs_f64() * 1e3 / n as f64
}

/// One evaluation's cost at the start design, on one thread.
fn evaluation_cost(problem: &cuffsim_optimize::Problem) {
    use cuffsim_optimize::trust_region::Evaluator;
    let model = cuffsim_optimize::model::StudyEvaluator::new(problem).expect("the model");
    let xi: Vec<f64> = problem.variables.iter().map(|v| v.to_xi(v.start)).collect();
    let xs = model.design(&xi);
    let in_place = model.study(0, &xs).expect("set in place");
    let from_document = || {
        let doc = model.document(0, &xs).expect("the document");
        cuffsim_optimize::spec::resolve_doc(&problem.base_file, &doc, &problem.assets)
            .expect("resolves")
    };
    assert!(
        from_document() == in_place,
        "in place differs from the document"
    );
    let n = 200;
    let set = ms_per_call(n, || drop(model.study(0, &xs).expect("set in place")));
    let document = ms_per_call(n, || drop(from_document()));
    let key = ms_per_call(n, || drop(in_place.tissue.model().reduction_key()));
    let run = ms_per_call(n, || drop(model.run_scenario(0, &xi).expect("runs")));
    let whole = ms_per_call(n, || drop(model.evaluate(&xi).expect("evaluates")));
    println!(
        "optimise-gradient, one evaluation: {whole:.2} ms in all; its study {set:.3} ms set in place \
         (by the document route before: {document:.2} ms); its tissue's reduction key {key:.3} ms; \
         study, tissue and cycle {run:.2} ms; residuals and constraints {:.2} ms",
        whole - run
    );
}
