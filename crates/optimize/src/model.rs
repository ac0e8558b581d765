//! A [`Problem`] as an [`Evaluator`]: a design xi becomes a study per scenario, each is simulated by
//! the reduced integrator, and the trajectories become residuals and constraint values.
//!
//! Residuals (optimize), per target on the uniform output grid of its window, trapezoid weights
//! omega_i summing to 1:
//!     r_i = sqrt(w omega_i) (x(t_i) - x*(t_i)) / 1 mmHg,
//! so F = 1/2 sum_targets w * (mean-square mismatch in mmHg^2). Residuals (calibrate), per
//! record sample: r_i = (x(t_i) - x_meas,i) / 1 kPa, plain least squares, so that
//! s^2 = 2 F / (m - n) estimates the measurement variance for the intervals.
//!
//! Constraints, scaled to order one (`<= 0` met):
//!     peak p_k / p_max - 1                       every bladder (peaks located, see
//!                                                [`located_peak`])
//!     (plateau_{k+1} - plateau_k) / p_ref        plateau = mean pc over the last hold
//!     peak pc_k / pc_max - 1                     every bladder
//!     (f - at_most) / |at_most|, ...             venous limits (crate::venous)
//!     sum Q_k / Q_max - 1                        pump capacity
//!
//! Venous goals add a residual each (crate::venous): sqrt(w) f0 / f to maximise a figure f.

use crate::spec::{Kind, Problem, Series};
use crate::trust_region::{Evaluation, EvaluationError, Evaluator};
use cuffsim_dynamics::{Trajectory, summarise};
use cuffsim_pneumatics::{Inflation, PA_PER_MMHG};
use cuffsim_study::ResolvedStudy;
use cuffsim_tissue::linear::VeinStress;
use cuffsim_tissue::reductions::Reductions;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Pressure unit of the optimize residuals, Pa.
pub const OBJECTIVE_PA: f64 = PA_PER_MMHG;
/// Pressure unit of the calibrate residuals, Pa.
pub const CALIBRATE_PA: f64 = 1e3;

/// One of a bladder's series in a trajectory (p or pc), for the per-bladder pressure limits.
type SeriesOf = fn(&cuffsim_dynamics::BladderSeries) -> &[f64];

/// A named constraint row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ConstraintInfo {
    /// What it is.
    pub name: String,
    /// Scenario name.
    pub scenario: String,
    /// The limit in SI (p_max, 0 for the gradient, Q_max).
    pub limit: f64,
    /// The scale the row is divided by, SI (row = (value - limit) / scale).
    pub scale: f64,
    /// SI unit of value and limit.
    pub unit: &'static str,
}

/// The message of an evaluation refused because the run was stopped ([`StudyEvaluator::cancel`]).
pub const STOPPED: &str = "the optimisation was stopped";

/// The problem with its FE reductions, counting simulated cycles.
pub struct StudyEvaluator<'a> {
    /// The problem.
    pub problem: &'a Problem,
    /// One unit-modulus reduction per distinct FE tissue (by reduction key).
    reductions: Reductions,
    simulations: AtomicUsize,
    /// FE factorisation time, s.
    pub factorisation_s: f64,
    /// Each venous term's figure at the start design, per scenario (the goals' f0).
    pub venous_start: Vec<Vec<f64>>,
    /// Set to stop the loop at its next evaluation (Ctrl-C from the Python package): the
    /// evaluation fails as fatal, so nothing is written.
    pub cancel: Option<Arc<AtomicBool>>,
}

/// What one scenario's simulation gives.
pub struct ScenarioRun {
    /// The study at this design.
    pub study: ResolvedStudy,
    /// Its trajectory.
    pub trajectory: Trajectory,
    /// Vein stresses per unit pressure (FE tissue with veins).
    pub veins: Vec<VeinStress>,
    /// The `[veins]` lines' figures (only when the problem has venous terms).
    pub venous: crate::venous::VenousFigures,
}

/// The largest value of a sampled smooth series, located between samples: the vertex of the
/// parabola through the largest sample and its neighbours when the largest sample is interior
/// and the three are not at a kink (a valve switching is a sample, and p has a corner there, so a
/// peak at a switching is the sample itself: `kinks` lists those times). Error O(h^3 p''').
pub fn located_peak(t: &[f64], x: &[f64], kinks: &[f64]) -> f64 {
    let Some((i, &m)) = x.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
        return f64::NAN;
    };
    if i == 0 || i + 1 >= x.len() {
        return m;
    }
    let tol = 1e-9 * t[i].abs().max(1.0);
    if kinks.iter().any(|k| (k - t[i]).abs() <= tol) {
        return m;
    }
    let (t0, t1, t2) = (t[i - 1], t[i], t[i + 1]);
    let (x0, x1, x2) = (x[i - 1], x[i], x[i + 1]);
    // Divided differences of the interpolating parabola.
    let d01 = (x1 - x0) / (t1 - t0);
    let d12 = (x2 - x1) / (t2 - t1);
    let a = (d12 - d01) / (t2 - t0);
    if !(a < 0.0) {
        return m;
    }
    // x(t) = x1 + d (t - t1) + a (t - t1)^2 near t1 with d = slope at t1.
    let d = d01 + a * (t1 - t0);
    let tv = t1 - d / (2.0 * a);
    if tv <= t0 || tv >= t2 {
        return m;
    }
    (x1 + d * (tv - t1) + a * (tv - t1) * (tv - t1)).max(m)
}

/// Trapezoid weights of the points `t` over [t0, tn], normalised to sum 1.
fn trapezoid_weights(t: &[f64]) -> Vec<f64> {
    let n = t.len();
    if n < 2 {
        return vec![1.0; n];
    }
    let span = t[n - 1] - t[0];
    (0..n)
        .map(|i| {
            let left = if i > 0 { t[i] - t[i - 1] } else { 0.0 };
            let right = if i + 1 < n { t[i + 1] - t[i] } else { 0.0 };
            0.5 * (left + right) / span
        })
        .collect()
}

impl<'a> StudyEvaluator<'a> {
    /// Prepare the model: one FE factorisation at unit E per distinct tissue of the scenarios.
    pub fn new(problem: &'a Problem) -> Result<StudyEvaluator<'a>, crate::OptimizeError> {
        let started = std::time::Instant::now();
        let mut reductions = Reductions::new();
        for sc in &problem.scenarios {
            reductions
                .prepare(&sc.study)
                .map_err(|source| crate::OptimizeError::Tissue {
                    scenario: sc.name.clone(),
                    source,
                })?;
        }
        // A large-strain tissue: one reduced model per distinct tissue at unit modulus, over
        // the widest range the scenarios' starting designs ask for; every design reads it at
        // its own E (`cuffsim_tissue::large_strain::shared`).
        reductions
            .build_large_strain()
            .map_err(|source| crate::OptimizeError::Tissue {
                scenario: problem
                    .scenarios
                    .first()
                    .map_or_else(String::new, |s| s.name.clone()),
                source,
            })?;
        let mut model = StudyEvaluator {
            problem,
            reductions,
            simulations: AtomicUsize::new(0),
            factorisation_s: started.elapsed().as_secs_f64(),
            venous_start: Vec::new(),
            cancel: None,
        };
        model.venous_start = model.venous_start_values()?;
        Ok(model)
    }

    /// The venous terms' figures at the start design, which scale the goals: a goal needs its
    /// figure positive there.
    fn venous_start_values(&self) -> Result<Vec<Vec<f64>>, crate::OptimizeError> {
        let p = self.problem;
        if p.venous.is_empty() {
            return Ok(vec![Vec::new(); p.scenarios.len()]);
        }
        let start: Vec<f64> = p.variables.iter().map(|v| v.to_xi(v.start)).collect();
        (0..p.scenarios.len())
            .map(|s| {
                let run = self.run_scenario(s, &start).map_err(|e| {
                    crate::OptimizeError::Evaluator(format!(
                        "scenario `{}` at the start design: {e}",
                        p.scenarios[s].name
                    ))
                })?;
                (p.venous.iter())
                    .map(|t| {
                        let v = t.value(&run.venous);
                        if t.goal.is_some() && !(v.is_finite() && v > 0.0) {
                            return Err(crate::OptimizeError::Evaluator(format!(
                                "scenario `{}`: {}.{} is {v} at the start design; a goal is scaled by its start value, which must be positive",
                                p.scenarios[s].name, t.vein, t.figure
                            )));
                        }
                        Ok(v)
                    })
                    .collect()
            })
            .collect()
    }

    /// Number of FE factorisations made.
    pub fn factorisations(&self) -> usize {
        self.reductions.len()
    }

    /// Simulated cycles so far (one per scenario per evaluation).
    pub fn simulations(&self) -> usize {
        self.simulations.load(Ordering::Relaxed)
    }

    /// The physical design (SI, one per variable) at xi.
    pub fn design(&self, xi: &[f64]) -> Vec<f64> {
        self.problem
            .variables
            .iter()
            .zip(xi)
            .map(|(v, &x)| v.from_xi(x))
            .collect()
    }

    /// The study of scenario `s` at the physical design `xs`, as a document.
    pub fn document(&self, s: usize, xs: &[f64]) -> Result<toml::Table, String> {
        let p = self.problem;
        let mut doc = p.scenarios[s].doc.clone();
        crate::variables::apply(&mut doc, &p.variables, xs, p.bladders)?;
        Ok(doc)
    }

    /// The study of scenario `s` at the physical design `xs`: the scenario's study with the
    /// values set in place ([`ResolvedStudy::set_in_place`], the same bits as resolving the
    /// edited document), or, for a key that is not set in place, its document resolved.
    pub fn study(&self, s: usize, xs: &[f64]) -> Result<ResolvedStudy, EvaluationError> {
        let p = self.problem;
        let mut study = p.scenarios[s].study.clone();
        let values: Vec<toml::Value> = (p.variables.iter().zip(xs))
            .map(|(v, &x)| crate::variables::si_value(x, v.unit))
            .collect();
        let settings = (p.variables.iter().zip(&values))
            .flat_map(|(v, value)| v.paths.iter().map(move |path| (path.as_str(), value)));
        if study.set_all_in_place(settings).is_ok() {
            return Ok(study);
        }
        let doc = self.document(s, xs).map_err(EvaluationError::Fatal)?;
        crate::spec::resolve_doc(&p.base_file, &doc, &p.assets)
            .map_err(|e| EvaluationError::Infeasible(e.to_string()))
    }

    /// Simulate scenario `s` at xi.
    pub fn run_scenario(&self, s: usize, xi: &[f64]) -> Result<ScenarioRun, EvaluationError> {
        let study = self.study(s, &self.design(xi))?;
        let (_, reduction) = self
            .reductions
            .tissue_and_reduction(&study)
            .ok_or_else(|| {
                EvaluationError::Fatal("the design changed the FE tissue's mesh or supports".into())
            })?;
        let veins = reduction.map_or_else(Vec::new, |r| r.veins.clone());
        // A refill-timed design's cycle is its probe's, as `cuffsim run` times it.
        let study = match study.refill_timed {
            Some(sensor) => {
                let timed = cuffsim_study::run::refill::timed_on(&study, sensor, &self.reductions);
                timed
                    .map_err(|e| EvaluationError::Infeasible(e.to_string()))?
                    .0
            }
            None => study,
        };
        self.simulations.fetch_add(1, Ordering::Relaxed);
        let trajectory = (self.reductions.cycle(&study))
            .ok_or_else(|| {
                EvaluationError::Fatal("the design's large-strain model was not built".into())
            })?
            .map_err(|e| {
                EvaluationError::Infeasible(cuffsim_tissue::large_strain::shared::failure_message(
                    &e,
                ))
            })?;
        // The veins run only for venous goals and limits.
        let runs = (!self.problem.venous.is_empty())
            .then(|| cuffsim_study::venous::on_prepared(&self.reductions, &study, &trajectory))
            .flatten();
        let venous = match runs {
            Some(runs) => {
                let run = runs.map_err(|e| EvaluationError::Infeasible(e.to_string()))?;
                crate::venous::VenousFigures {
                    lines: run.lines.into_iter().map(|(f, _)| f).collect(),
                    clinical: Some(run.clinical),
                }
            }
            _ => crate::venous::VenousFigures::default(),
        };
        Ok(ScenarioRun {
            study,
            trajectory,
            veins,
            venous,
        })
    }

    /// The constraint rows' descriptions, in the order `evaluate` gives them.
    pub fn constraint_info(&self) -> Vec<ConstraintInfo> {
        let p = self.problem;
        let c = &p.constraints;
        let mut out = Vec::new();
        let p_ref = self.pressure_reference();
        for (s, sc) in p.scenarios.iter().enumerate() {
            // A pressure limit is a row per bladder, scaled by the limit.
            for (name, limit) in [
                ("max_pressure", c.max_pressure_pa),
                ("max_contact_pressure", c.max_contact_pressure_pa),
            ] {
                let Some(limit) = limit else { continue };
                out.extend((1..=p.bladders).map(|k| ConstraintInfo {
                    name: format!("{name} bladder {k}"),
                    scenario: sc.name.clone(),
                    limit,
                    scale: limit,
                    unit: "Pa",
                }));
            }
            for term in &p.venous {
                for (name, limit, scale) in term.limits() {
                    out.push(ConstraintInfo {
                        name,
                        scenario: sc.name.clone(),
                        limit,
                        scale,
                        unit: "",
                    });
                }
            }
            if c.gradient {
                for k in 0..p.bladders.saturating_sub(1) {
                    out.push(ConstraintInfo {
                        name: format!("gradient plateau {} >= plateau {}", k + 1, k + 2),
                        scenario: sc.name.clone(),
                        limit: 0.0,
                        scale: p_ref,
                        unit: "Pa",
                    });
                }
            }
            if let (Some(q), 0) = (c.pump_capacity_kg_s, s) {
                out.push(ConstraintInfo {
                    name: "pump_capacity".into(),
                    scenario: "all".into(),
                    limit: q,
                    scale: q,
                    unit: "kg/s",
                });
            }
        }
        out
    }

    /// The pressure scale of the gradient rows: the largest target level (1 kPa without).
    fn pressure_reference(&self) -> f64 {
        let m = self
            .problem
            .targets
            .iter()
            .fold(0.0, |m: f64, t| m.max(t.curve.level_pa()));
        if m > 0.0 { m } else { 1e3 }
    }

    /// The residuals and constraints of one scenario's run.
    pub fn scenario_terms(&self, s: usize, run: &ScenarioRun) -> (Vec<f64>, Vec<f64>) {
        let p = self.problem;
        let traj = &run.trajectory;
        let t = &traj.time_s;
        let mut r = Vec::new();
        match p.kind {
            Kind::Optimize => {
                let dt = run.study.solver.output_interval_s;
                for target in &p.targets {
                    let [a, b] = target.window_s;
                    let b = b.min(*t.last().unwrap_or(&b));
                    let steps = ((b - a) / dt).round().max(1.0) as usize;
                    let grid: Vec<f64> = (0..=steps)
                        .map(|i| a + (b - a) * i as f64 / steps as f64)
                        .collect();
                    let w = trapezoid_weights(&grid);
                    let series = series_values(run, &target.series);
                    for (ti, wi) in grid.iter().zip(&w) {
                        let x = crate::spec::interpolate(t, &series, *ti);
                        r.push(
                            (target.weight * wi).sqrt() * (x - target.curve.at(*ti)) / OBJECTIVE_PA,
                        );
                    }
                }
            }
            Kind::Calibrate => {
                let rec = p.record.as_ref().expect("a calibration has a record");
                for (series, meas) in &rec.columns {
                    let x = series_values(run, series);
                    for (ti, m) in rec.time_s.iter().zip(meas) {
                        r.push((crate::spec::interpolate(t, &x, *ti) - m) / CALIBRATE_PA);
                    }
                }
            }
        }
        for (term, &start) in p.venous.iter().zip(&self.venous_start[s]) {
            r.extend(term.residual(term.value(&run.venous), start));
        }
        let c = &p.constraints;
        let mut g = Vec::new();
        let end = *t.last().unwrap_or(&0.0);
        let mut kinks = cuffsim_dynamics::simulate::breakpoints(&run.study.bladders, end);
        kinks.extend(traj.events.iter().map(|e| e.time_s));
        let pressures: [(Option<f64>, SeriesOf); 2] = [
            (c.max_pressure_pa, |b| &b.p_pa),
            (c.max_contact_pressure_pa, |b| &b.pc_pa),
        ];
        for (limit, series) in pressures {
            let Some(limit) = limit else { continue };
            g.extend(
                (traj.bladders.iter()).map(|b| located_peak(t, series(b), &kinks) / limit - 1.0),
            );
        }
        for term in &p.venous {
            g.extend(term.rows(term.value(&run.venous)));
        }
        if c.gradient {
            let f = summarise(&run.study.bladders, traj);
            let p_ref = self.pressure_reference();
            for k in 0..f.len().saturating_sub(1) {
                g.push((f[k + 1].mean_pc_hold_pa - f[k].mean_pc_hold_pa) / p_ref);
            }
        }
        if let (Some(q), 0) = (c.pump_capacity_kg_s, s) {
            g.push(pump_total_kg_s(&run.study) / q - 1.0);
        }
        (r, g)
    }
}

/// Sum of the pumps' mass flows, kg/s.
pub fn pump_total_kg_s(study: &ResolvedStudy) -> f64 {
    study
        .bladders
        .iter()
        .map(|b| match b.valving.inflation {
            Inflation::Pump { mass_flow_kg_s } => mass_flow_kg_s,
            Inflation::Supply { .. } => 0.0,
        })
        .sum()
}

/// A series of a run, Pa, on the trajectory's samples.
pub fn series_values(run: &ScenarioRun, s: &Series) -> Vec<f64> {
    let traj = &run.trajectory;
    match s {
        Series::ContactPressure(k) => traj.bladders[*k].pc_pa.clone(),
        Series::BladderPressure(k) => traj.bladders[*k].p_pa.clone(),
        Series::VeinPressure(i) => {
            let m = &run.veins[*i].mean_pressure_per_pa;
            (0..traj.time_s.len())
                .map(|j| {
                    traj.bladders
                        .iter()
                        .zip(m)
                        .map(|(b, mk)| b.pc_pa[j] * mk)
                        .sum()
                })
                .collect()
        }
    }
}

impl Evaluator for StudyEvaluator<'_> {
    fn dimension(&self) -> usize {
        self.problem.variables.len()
    }

    fn evaluate(&self, xi: &[f64]) -> Result<Evaluation, EvaluationError> {
        if (self.cancel.as_ref()).is_some_and(|c| c.load(Ordering::Relaxed)) {
            return Err(EvaluationError::Fatal(STOPPED.into()));
        }
        let mut residuals = Vec::new();
        let mut constraints = Vec::new();
        let scenarios = &self.problem.scenarios;
        for s in 0..scenarios.len() {
            let run = self.run_scenario(s, xi).map_err(|e| {
                if scenarios.len() > 1 {
                    e.context(format_args!("scenario `{}`: ", scenarios[s].name))
                } else {
                    e
                }
            })?;
            let (r, g) = self.scenario_terms(s, &run);
            residuals.push(r);
            constraints.extend(g);
        }
        Ok(Evaluation {
            residuals,
            constraints,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_peak_between_samples_is_located() {
        // x = 1 - (t - 0.537)^2 sampled at 0.1 spacing: the parabola is exact.
        let t: Vec<f64> = (0..11).map(|i| i as f64 * 0.1).collect();
        let x: Vec<f64> = t.iter().map(|t| 1.0 - (t - 0.537) * (t - 0.537)).collect();
        let sampled = x.iter().copied().fold(f64::MIN, f64::max);
        assert!(sampled < 1.0 - 1e-4);
        assert!((located_peak(&t, &x, &[]) - 1.0).abs() < 1e-14);
        // A smooth non-parabolic peak: error third order in the spacing.
        let f = |t: f64| (3.0 * (t - 0.537)).cos();
        for (h, tol) in [(0.1, 2e-3), (0.05, 3e-4)] {
            let t: Vec<f64> = (0..=(1.0 / h) as usize).map(|i| i as f64 * h).collect();
            let x: Vec<f64> = t.iter().map(|&t| f(t)).collect();
            assert!((located_peak(&t, &x, &[]) - 1.0).abs() < tol, "h {h}");
        }
        // A corner (a ramp that stops at a valve switching, t = 2) is its sample; without
        // knowing the kink the parabola would overshoot.
        let x = [0.0, 0.5, 1.0, 0.9, 0.8];
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(located_peak(&t, &x, &[2.0]), 1.0);
        assert!(located_peak(&t, &x, &[]) > 1.0);
    }

    #[test]
    fn trapezoid_weights_sum_to_one() {
        let w = trapezoid_weights(&[0.0, 0.5, 1.5, 2.0]);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert!((w[0] - 0.125).abs() < 1e-15);
    }
}
