//! Constraints, multipliers, a grid search, infeasible targets and robust scenarios.

use crate::common::*;
use cuffsim_optimize::trust_region::Evaluator;

/// The lumped phantom with a 5 s pump stroke and a 25 s hold (so a trapezoid target is
/// reachable), `variables` and `extra` TOML appended.
fn file(dir: &std::path::Path, name: &str, variables: &str, extra: &str) -> std::path::PathBuf {
    let text = format!(
        r#"[study]
name = "{name}"
kind = "optimize"
[optimize]
base = "{}"
set = {{ "schedule.inflate" = "5 s", "schedule.hold" = "25 s" }}
{extra}
{variables}
"#,
        studies().join("paper-phantom-lumped.toml").display()
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

const Q_AND_KSH: &str = r#"
[[optimize.variables]]
path = "schedule.mass_flow"
from = "1 mg/s"
to = "30 mg/s"
[[optimize.variables]]
path = "bladders.shell_stiffness"
from = "1e5 Pa/m"
to = "1e7 Pa/m"
"#;

fn plateau_targets(mmhg: f64) -> String {
    (1..=6)
        .map(|k| {
            format!(
                "[[optimize.targets]]\nbladder = {k}\nplateau = \"{mmhg} mmHg\"\nrise = \"5 s\"\nwindow = [\"0 s\", \"30 s\"]\n"
            )
        })
        .collect()
}

/// p_max below what the 60 mmHg target needs: the constraint is active at the optimum, holds
/// to 1e-6, and its price (the multipliers of the six bladders' rows, which relaxing p_max
/// relaxes together) equals the finite-difference sensitivity of the optimum to p_max.
#[test]
fn an_active_pressure_limit_holds_and_its_multiplier_is_its_price() {
    let dir = tempfile::tempdir().unwrap();
    let solve = |name: &str, pmax: f64| {
        let extra = format!(
            "[optimize.constraints]\nmax_pressure = \"{pmax} mmHg\"\n{}",
            plateau_targets(60.0)
        );
        run(&file(dir.path(), name, Q_AND_KSH, &extra))
    };
    let s = solve("nominal", 70.0);
    let rows: Vec<_> = s
        .constraints
        .iter()
        .filter(|c| c.name.starts_with("max_pressure"))
        .collect();
    assert_eq!(rows.len(), 6);
    for c in &rows {
        assert!(
            c.active,
            "{} is not active: {:e} Pa vs {:e}",
            c.name, c.value, c.limit
        );
        assert!(
            c.relative_violation <= 1e-6,
            "{}: violation {:e}",
            c.name,
            c.relative_violation
        );
    }
    let price_mmhg: f64 = rows.iter().map(|c| c.multiplier_per_mmhg.unwrap()).sum();
    eprintln!("price of p_max: multipliers {price_mmhg:e} mmHg^2 per mmHg");
    let d = 0.5;
    let (up, down) = (solve("up", 70.0 + d), solve("down", 70.0 - d));
    let fd = -(up.objective - down.objective) / (2.0 * d);
    eprintln!("finite-difference price {fd:e}; F* {:e}", s.objective);
    assert!(
        (price_mmhg - fd).abs() < 0.05 * fd.abs(),
        "multiplier {price_mmhg:e} mmHg^2/mmHg vs finite-difference price {fd:e}"
    );
    assert_eq!(s.status, "best_compromise", "{}", s.status_message);
}

/// Two variables: the optimum matches the best point of a 41 x 41 grid within one spacing,
/// and is no worse than it (both interior).
#[test]
fn two_variables_match_a_dense_grid_search() {
    let dir = tempfile::tempdir().unwrap();
    // The pump's flow sets the slope, the stroke's length where the rise stops.
    let vars = r#"
[[optimize.variables]]
path = "schedule.mass_flow"
from = "1 mg/s"
to = "20 mg/s"
[[optimize.variables]]
path = "schedule.inflate"
from = "2 s"
to = "8 s"
"#;
    // A target the pump cycle cannot follow exactly (a 4 s straight rise to 40 mmHg, then flat).
    let targets: String = (1..=6)
        .map(|k| format!("[[optimize.targets]]\nbladder = {k}\nplateau = \"40 mmHg\"\nrise = \"4 s\"\nwindow = [\"0 s\", \"25 s\"]\n"))
        .collect();
    let f = file(dir.path(), "grid", vars, &targets);
    let s = run(&f);
    let problem = cuffsim_optimize::prepare(&f).unwrap();
    let model = cuffsim_optimize::model::StudyEvaluator::new(&problem).unwrap();
    let steps = 40;
    let mut best = (f64::INFINITY, [0.0, 0.0]);
    for i in 0..=steps {
        for j in 0..=steps {
            let xi = [i as f64 / steps as f64, j as f64 / steps as f64];
            let e = model.evaluate(&xi).unwrap();
            let f = e.scenario_objectives()[0];
            if f < best.0 {
                best = (f, xi);
            }
        }
    }
    let opt: Vec<f64> = problem
        .variables
        .iter()
        .zip(&s.variables)
        .map(|(v, r)| v.to_xi(r.value))
        .collect();
    eprintln!(
        "optimum {opt:?} F {} ({:?}); grid best {:?} F {}",
        s.objective, s.stop_reason, best.1, best.0
    );
    let h = 1.0 / steps as f64;
    for k in 0..2 {
        assert!(
            (opt[k] - best.1[k]).abs() <= h,
            "variable {k}: optimum xi {} vs grid best {}",
            opt[k],
            best.1[k]
        );
    }
    assert!(
        s.objective <= best.0 * (1.0 + 1e-9),
        "{} > grid {}",
        s.objective,
        best.0
    );
    assert!(
        s.variables.iter().all(|v| v.at_bound.is_none()),
        "an optimum on a bound"
    );
    assert!(s.objective < s.objective_start);
}

/// Asking for more pressure than any bounded design gives ends in a best-compromise report,
/// and conflicting constraints in an infeasible one; both write their files.
#[test]
fn infeasible_targets_and_constraints_end_in_a_report() {
    let dir = tempfile::tempdir().unwrap();
    let extra = format!(
        "[optimize.constraints]\nmax_pressure = \"80 mmHg\"\n{}",
        plateau_targets(300.0)
    );
    let f = file(dir.path(), "too-much", Q_AND_KSH, &extra);
    let s = run(&f);
    assert_eq!(s.status, "best_compromise", "{}", s.status_message);
    assert!(
        s.status_message.contains("best compromise"),
        "{}",
        s.status_message
    );
    assert!(s.constraints.iter().any(|c| c.active));
    assert!(s.constraints.iter().all(|c| c.relative_violation <= 1e-6));
    let out = dir.path().join("out-too-much");
    for name in ["optimized.toml", "history.csv", "summary.json", "fit.csv"] {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    // The optimum is a runnable study.
    cuffsim_study::resolve_file(&out.join("optimized.toml")).unwrap();

    // Six pumps of at least 2 mg/s each cannot share 6 mg/s.
    let vars = r#"
[[optimize.variables]]
path = "schedule.mass_flow"
bladders = "each"
from = "2 mg/s"
to = "30 mg/s"
start = "5 mg/s"
"#;
    let extra = format!(
        "[optimize.constraints]\npump_capacity = \"6 mg/s\"\n{}",
        plateau_targets(40.0)
    );
    let s = run(&file(dir.path(), "over-capacity", vars, &extra));
    assert_eq!(s.status, "infeasible", "{}", s.status_message);
    assert!(
        s.status_message.contains("infeasible"),
        "{}",
        s.status_message
    );
    // The least violation: every pump at its lower bound.
    for v in &s.variables {
        assert!(rel(v.value, 2e-6) < 1e-6, "{}: {:e}", v.name, v.value);
    }
}

/// Robust design over a soft and a firm tissue: each optimum is the best under its own
/// criterion (mean or worst case) against the other's optimum.
#[test]
fn robust_scenarios_mean_and_worst_case() {
    let dir = tempfile::tempdir().unwrap();
    let scenarios = r#"
[[optimize.scenarios]]
name = "soft"
set = { "tissue.stiffness" = "3e6 Pa/m" }
[[optimize.scenarios]]
name = "firm"
set = { "tissue.stiffness" = "8e6 Pa/m" }
"#;
    let solve = |name: &str, objective: &str| {
        let extra = format!(
            "objective = \"{objective}\"\n{scenarios}\n{}",
            plateau_targets(40.0)
        );
        run(&file(dir.path(), name, Q_AND_KSH, &extra))
    };
    let mean = solve("mean", "mean");
    let worst = solve("worst", "worst");
    let avg = |s: &cuffsim_optimize::OptimizeSummary| {
        s.scenario_objectives.iter().sum::<f64>() / s.scenario_objectives.len() as f64
    };
    let max = |s: &cuffsim_optimize::OptimizeSummary| {
        s.scenario_objectives
            .iter()
            .copied()
            .fold(f64::MIN, f64::max)
    };
    assert_eq!(mean.scenario_objectives.len(), 2);
    assert!(
        avg(&mean) <= avg(&worst) * (1.0 + 1e-6),
        "{} vs {}",
        avg(&mean),
        avg(&worst)
    );
    assert!(
        max(&worst) <= max(&mean) * (1.0 + 1e-6),
        "{} vs {}",
        max(&worst),
        max(&mean)
    );
    // The two criteria disagree here, so the test can tell them apart.
    assert!(
        max(&worst) < 0.99 * max(&mean),
        "{} vs {}",
        max(&worst),
        max(&mean)
    );
}
