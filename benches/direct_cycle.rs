//! The direct coupled stepper against the reduced path on the same case at the same tolerance:
//! the six bladders of the paper study inflated together for one 38 s cycle on the FE phantom
//! (coarse preset, displacement form for both, rtol 1e-8, output at the phase boundaries).
//!
//! Run: `cargo bench --bench direct_cycle` (about half an hour: the direct stepper is the
//! honest baseline, not a fast path). `-- --end 5` stops both at 5 s for a quick look;
//! `-- --preset default` uses the default mesh.
//!
//! Prints the reduced path's median over repeated runs after its factorisation, the direct
//! stepper's setup and stepping time with its Newton and PCG counts, the ratio, and the largest
//! difference of p between the two relative to the peak.

use cuffsim_direct::DirectSettings;
use cuffsim_dynamics::{IntegrationSettings, simulate};
use std::path::Path;
use std::time::Instant;

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lumped = cuffsim_study::resolve_file(&root.join("studies/paper-phantom-lumped.toml"))
        .expect("bundled lumped study");
    let preset = arg("--preset").unwrap_or_else(|| "coarse".into());
    let fe_path = root.join("studies/paper-phantom.toml");
    let text = std::fs::read_to_string(&fe_path).unwrap().replace(
        "mesh = \"default\"",
        &format!("mesh = \"{preset}\"\nformulation = \"displacement\""),
    );
    let fe_study = cuffsim_study::resolve_str(&fe_path, &text).expect("bundled FE study");
    let Some(fe) = fe_study.tissue.fe() else {
        panic!("an FE study")
    };
    let t0 = Instant::now();
    let (tissue, _) = cuffsim_tissue::reduced_tissue(&fe_study, false).expect("compliance");
    let reduction_s = t0.elapsed().as_secs_f64();
    // The lumped study's bladders and schedule (all six together, one 38 s cycle).
    let net = lumped.network(tissue);
    let end = arg("--end").map(|e| e.parse::<f64>().expect("--end in seconds"));
    let solver = IntegrationSettings {
        output_interval_s: 1e9,
        end_time_s: end,
        ..lumped.solver
    };
    let reduced = simulate(&net, &solver).expect("reduced");
    let runs = 20;
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            simulate(&net, &solver).expect("reduced");
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let reduced_s = times[runs / 2];
    println!(
        "reduced: compliance {reduction_s:.2} s once, then {:.3} ms per cycle (median of {runs}; {} steps, rtol {:e})",
        1e3 * reduced_s,
        reduced.stats.steps,
        solver.rtol
    );
    let direct = cuffsim_study::simulate_direct(
        fe,
        &net.bladders,
        net.air,
        net.reference,
        &DirectSettings {
            rtol: solver.rtol,
            output_interval_s: 1e9,
            end_time_s: end,
            ..DirectSettings::default()
        },
    )
    .expect("direct");
    let st = direct.stats;
    println!(
        "direct: {} unknowns, setup {:.2} s, stepping {:.1} s ({} steps, {} rejected, {} Newton iterations, \
         {} PCG iterations; preconditioner {:.1} s, stiffness products {:.1} s)",
        st.unknowns,
        st.setup_s,
        st.stepping_s,
        st.steps,
        st.rejected_steps,
        st.newton_iterations,
        st.pcg_iterations,
        st.precondition_s,
        st.stiffness_products_s
    );
    println!(
        "ratio direct stepping / reduced cycle: {:.3e}",
        st.stepping_s / reduced_s
    );
    let d = &direct.trajectory;
    let mut worst = 0.0f64;
    for (a, b) in reduced.bladders.iter().zip(&d.bladders) {
        let peak = a.p_pa.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, y) in a.p_pa.iter().zip(&b.p_pa) {
            worst = worst.max((x - y).abs() / peak);
        }
    }
    println!(
        "largest |p_direct - p_reduced| / peak p at the {} common samples: {worst:.2e}",
        d.time_s.len()
    );
}
