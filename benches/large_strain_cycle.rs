//! The reduced large-strain model against the full-order tissue on one cycle: the
//! bundled `paper-phantom-neo-hookean.toml` on the section (its whole 38 s six-bladder cycle at
//! 7 mg/s, rtol 1e-8, output every 10 ms), once on its reduced model's response surface and once
//! with every volume a full static solve of the mesh (`cuffsim_tissue::large_strain::full_order`), in the
//! same integrator at the same tolerance.
//!
//! Run: `cargo test --release --bench large_strain_cycle -- --mesh coarse` (about an hour on
//! 2 cores: every one of the cycle's 4 339 output samples and integrator stages costs a static
//! solve of the whole mesh; the full-order tissue is the honest baseline). Without `--mesh` it
//! runs the default section (it ran 43 min here without finishing); `-- --model fe` the 3D
//! mesh (more than a day).
//!
//! Prints the model's build time, each cycle's time, the ratio of the cycles (online) and of
//! the full-order cycle to the reduced build and cycle together, the full-order solves, and
//! per bladder where (when, and both values) its p, pc and y differ most, relative to its
//! peak. `-- --out DIR` writes both trajectories (`reduced.csv`, `full_order.csv`, the
//! columns of timeseries.csv) to study a difference without another run. `-- --online N`
//! runs only the reduced cycle, N more times on the one model, and prints the best and median
//! time (the online cost without the hour of the full order; what to profile); with `--out`
//! it writes `reduced.csv` alone, to set beside a `full_order.csv` written before.

use cuffsim_dynamics::Trajectory;
use std::path::Path;
use std::time::Instant;

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

/// Where a series differs most: relative to the full-order peak of its bladder, the bladder
/// (1-based), the time and both values.
struct Worst {
    relative: f64,
    bladder: usize,
    time_s: f64,
    reduced: f64,
    full: f64,
}

/// The largest difference of a series over the cycle per bladder, relative to the full-order
/// series' peak, at the samples both have (the regular ones; events such as a lift-off fall
/// microseconds apart on the two).
fn worst(
    a: &Trajectory,
    b: &Trajectory,
    series: impl Fn(&Trajectory, usize) -> Vec<f64>,
) -> Vec<Worst> {
    let rows: Vec<(usize, usize)> = (0..a.time_s.len())
        .filter_map(|i| (b.time_s.iter().position(|t| *t == a.time_s[i])).map(|j| (i, j)))
        .collect();
    (0..a.bladders.len())
        .map(|k| {
            let (x, y) = (series(a, k), series(b, k));
            let peak = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let (mut at, mut diff) = ((0, 0), -1.0);
            for &(i, j) in &rows {
                if (x[i] - y[j]).abs() > diff {
                    (at, diff) = ((i, j), (x[i] - y[j]).abs());
                }
            }
            Worst {
                relative: diff / peak,
                bladder: k + 1,
                time_s: a.time_s[at.0],
                reduced: x[at.0],
                full: y[at.1],
            }
        })
        .collect()
}

/// The worst bladder of `per_bladder`, and a line per bladder.
fn report(name: &str, per_bladder: &[Worst]) -> f64 {
    for w in per_bladder {
        println!(
            "  {name} bladder {}: {:.2e} of its peak at t = {:.3} s (reduced {:.6e}, full order {:.6e})",
            w.bladder, w.relative, w.time_s, w.reduced, w.full
        );
    }
    per_bladder.iter().map(|w| w.relative).fold(0.0, f64::max)
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join("studies/paper-phantom-neo-hookean.toml");
    let model = arg("--model").unwrap_or_else(|| "axisymmetric".into());
    let mesh = arg("--mesh").unwrap_or_else(|| "default".into());
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("model = \"fe\"", &format!("model = \"{model}\""))
        .replace("mesh = \"default\"", &format!("mesh = \"{mesh}\""));
    let study = cuffsim_study::resolve_str(&path, &text).expect("the bundled study");
    let Some(tissue) = study.tissue.large_strain() else {
        panic!("a large-strain study")
    };
    let (tangent, _) = cuffsim_tissue::reduced_tissue(&study, false).unwrap();
    let network = study.network(tangent);
    let (reduced, run) =
        cuffsim_tissue::large_strain::cycle::run(tissue, &network, &study.solver).unwrap();
    let (summary, response) = (run.summary, run.response);
    println!(
        "{model}, {mesh} mesh: reduced model over {:.1} kPa built in {:.2} s; its cycle {:.3} s ({} samples)",
        summary.range_pa * 1e-3,
        summary.build_s,
        summary.cycle_s,
        reduced.time_s.len()
    );
    // Both trajectories kept, so a difference can be studied without another full-order run:
    // the reduced one now (the full order's, after its hour, below).
    let out = arg("--out").map(std::path::PathBuf::from);
    if let Some(dir) = &out {
        std::fs::create_dir_all(dir).unwrap();
        cuffsim_study::output::write_timeseries(&dir.join("reduced.csv"), &reduced).unwrap();
        println!("the reduced trajectory written to {}", dir.display());
    }
    if let Some(times) = arg("--online") {
        let times: usize = times.parse().expect("--online N: a count");
        let mut seconds: Vec<f64> = (0..times.max(1))
            .map(|_| {
                let t0 = Instant::now();
                let traj = cuffsim_dynamics::simulate_on(&network, &response, &study.solver)
                    .expect("the reduced cycle");
                assert_eq!(traj.time_s, reduced.time_s, "the same cycle each time");
                t0.elapsed().as_secs_f64()
            })
            .collect();
        seconds.sort_by(f64::total_cmp);
        println!(
            "online: the reduced cycle {} times, best {:.4} s, median {:.4} s",
            seconds.len(),
            seconds[0],
            seconds[seconds.len() / 2]
        );
        // The tissue's share, steadier on a busy machine: volume evaluations at the cycle's
        // own contact pressures, best of 20 passes.
        use cuffsim_dynamics::TissueResponse;
        let n = reduced.bladders.len();
        let loads: Vec<Vec<f64>> = (0..reduced.time_s.len())
            .map(|i| {
                (0..n)
                    .map(|k| reduced.bladders[k].pc_pa[i].max(0.0))
                    .collect()
            })
            .collect();
        let mut dv = vec![0.0; n];
        let best = (0..20)
            .map(|_| {
                let t0 = Instant::now();
                for z in &loads {
                    response.volumes(z, &mut dv);
                }
                t0.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        println!(
            "online: {:.2} us per volume evaluation of the surface (best of 20 passes over the cycle's {} loads)",
            best / loads.len() as f64 * 1e6,
            loads.len()
        );
        return;
    }
    let t0 = Instant::now();
    let (full, stats) =
        cuffsim_tissue::large_strain::cycle::run_full_order(tissue, &network, &study.solver)
            .unwrap();
    let full_s = t0.elapsed().as_secs_f64();
    println!(
        "full order: {full_s:.1} s; {} volume solves and {} for Jacobians of {} unknowns, {} Newton iterations",
        stats.volume_solves, stats.jacobian_solves, stats.unknowns, stats.newton_iterations
    );
    println!(
        "ratio: {:.0}x the reduced cycle, {:.1}x the reduced build and cycle",
        full_s / summary.cycle_s,
        full_s / (summary.build_s + summary.cycle_s)
    );
    // The regular samples are common; an event (a lift-off) falls microseconds apart on the
    // two, so rows are compared at the times both have.
    println!(
        "samples: reduced {}, full order {}",
        reduced.time_s.len(),
        full.time_s.len()
    );
    if let Some(dir) = &out {
        cuffsim_study::output::write_timeseries(&dir.join("full_order.csv"), &full).unwrap();
        println!("the full-order trajectory written to {}", dir.display());
    }
    let p = report(
        "p",
        &worst(&reduced, &full, |t, k| t.bladders[k].p_pa.clone()),
    );
    let pc = report(
        "pc",
        &worst(&reduced, &full, |t, k| t.bladders[k].pc_pa.clone()),
    );
    let y = report(
        "y",
        &worst(&reduced, &full, |t, k| t.bladders[k].y_m.clone()),
    );
    println!(
        "reduced against full order, largest difference over the cycle relative to the peak: p {p:.2e}, pc {pc:.2e}, y {y:.2e}"
    );
}
