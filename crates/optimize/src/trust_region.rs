//! The trust-region Gauss-Newton / SQP loop (MODEL.md section 6), over any model that maps the
//! scaled design xi in [0, 1]^n to residuals (one vector per scenario) and constraint values
//! (`c <= 0` feasible).
//!
//! Each iteration:
//! 1. linearise: the Jacobian of residuals and constraints by central differences, the columns
//!    evaluated in parallel (rayon);
//! 2. solve the convex subproblem (QP, or SOCP for the worst case) with Clarabel
//!    ([`crate::subproblem`]); a status other than solved ends the run and is reported;
//! 3. stop if the projected gradient of the Lagrangian is small (a KKT point), if the step is
//!    small, or at the iteration limit, and say which;
//! 4. evaluate the trial point and accept it if the l1 merit
//!    `phi = F + mu sum max(0, c_i)` fell by at least 1e-4 of what the model predicted; grow or
//!    shrink the radius by that ratio.
//!
//! The penalty mu starts at 10 max(1, F(x0)) and grows tenfold whenever the subproblem keeps a
//! constraint violated while paying the full penalty for it (its multiplier at mu): then mu was
//! too small to make the linearised constraints win, not the constraints infeasible.

use crate::subproblem::{self, Aggregation, ReducedLeastSquares, SubproblemInput};
use rayon::prelude::*;
use serde::Serialize;

/// A model the loop can minimise.
pub trait Evaluator: Sync {
    /// Number of design variables.
    fn dimension(&self) -> usize;
    /// Residuals and constraints at xi, or why the design cannot be evaluated.
    fn evaluate(&self, xi: &[f64]) -> Result<Evaluation, EvaluationError>;
}

/// Why a model could not evaluate a design.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvaluationError {
    /// This design cannot be run (a bladder squeezed flat, a value the study refuses): the
    /// loop steps back from it (a trial point is rejected and the radius shrinks).
    #[error("{0}")]
    Infeasible(String),
    /// The model cannot go on at any design (its FE reduction does not fit the design): the
    /// loop stops with this error.
    #[error("{0}")]
    Fatal(String),
}

impl EvaluationError {
    /// The same kind of error with `context` before its message.
    pub fn context(self, context: impl std::fmt::Display) -> Self {
        match self {
            EvaluationError::Infeasible(m) => EvaluationError::Infeasible(format!("{context}{m}")),
            EvaluationError::Fatal(m) => EvaluationError::Fatal(format!("{context}{m}")),
        }
    }
}

/// What a model gives at one design.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Residuals, one vector per scenario; the objective is `1/2 ||r_s||^2` aggregated.
    pub residuals: Vec<Vec<f64>>,
    /// Constraint values, `<= 0` feasible, scaled to order one.
    pub constraints: Vec<f64>,
}

impl Evaluation {
    /// Per-scenario objectives `1/2 ||r_s||^2`.
    pub fn scenario_objectives(&self) -> Vec<f64> {
        self.residuals
            .iter()
            .map(|r| 0.5 * r.iter().map(|x| x * x).sum::<f64>())
            .collect()
    }

    /// Largest constraint violation (0 when feasible).
    pub fn max_violation(&self) -> f64 {
        self.constraints.iter().fold(0.0, |m, &c| m.max(c))
    }
}

/// Settings of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Settings {
    /// Largest number of iterations (linearisations).
    pub max_iterations: usize,
    /// Initial trust radius (infinity norm, in xi).
    pub initial_radius: f64,
    /// Largest trust radius.
    pub max_radius: f64,
    /// Finite-difference step in xi (central differences).
    pub fd_step: f64,
    /// eps of the regularisation `1/2 eps ||xi - xi_0||^2`.
    pub regularisation: f64,
    /// Stop when the projected gradient of the Lagrangian is below this times (1 + F): an
    /// absolute test near a zero-residual optimum, a relative one for a compromise.
    pub gradient_tolerance: f64,
    /// Stop when the step (infinity norm in xi) is below this.
    pub step_tolerance: f64,
    /// A constraint counts as met below this scaled violation.
    pub constraint_tolerance: f64,
    /// How scenarios combine.
    pub aggregation: Aggregation,
    /// Correct each step by the residuals' second derivative along it (one extra evaluation).
    pub geodesic_acceleration: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iterations: 100,
            initial_radius: 0.2,
            max_radius: 1.0,
            fd_step: 1e-4,
            regularisation: 0.0,
            gradient_tolerance: 1e-10,
            step_tolerance: 1e-9,
            constraint_tolerance: 1e-6,
            aggregation: Aggregation::Mean,
            geodesic_acceleration: true,
        }
    }
}

/// Why the loop stopped.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The projected gradient of the Lagrangian fell below its tolerance: a KKT point.
    ProjectedGradient,
    /// The step (or the trust radius) fell below its tolerance, or the model predicted no
    /// decrease above round-off: no further progress is possible at this accuracy.
    SmallStep,
    /// The iteration limit was reached.
    IterationLimit,
    /// Clarabel did not solve a subproblem; its status is in the history.
    SubproblemFailed,
}

impl StopReason {
    /// One line for reports.
    pub fn describe(&self) -> &'static str {
        match self {
            StopReason::ProjectedGradient => "converged: small projected gradient (a KKT point)",
            StopReason::SmallStep => "converged: small step (no further progress possible)",
            StopReason::IterationLimit => "stopped: iteration limit reached",
            StopReason::SubproblemFailed => "stopped: Clarabel did not solve a subproblem",
        }
    }
}

/// One row of `history.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IterationRecord {
    /// Iteration, 0 = the start.
    pub iteration: usize,
    /// Aggregated objective F at the current point (after this iteration's decision).
    pub objective: f64,
    /// Merit F + mu sum max(0, c).
    pub merit: f64,
    /// Infinity norm of the step tried (in xi).
    pub step: f64,
    /// Trust radius after the update.
    pub trust_radius: f64,
    /// Largest scaled constraint violation at the current point.
    pub max_violation: f64,
    /// Projected gradient of the Lagrangian at the linearisation point.
    pub projected_gradient: f64,
    /// Actual over predicted merit decrease of the step.
    pub ratio: f64,
    /// Whether the step was taken.
    pub accepted: bool,
    /// Penalty mu.
    pub penalty: f64,
    /// Clarabel's status of this iteration's subproblem.
    pub clarabel_status: String,
    /// Evaluations so far.
    pub evaluations: usize,
    /// The current point after this iteration, xi.
    #[serde(skip)]
    pub xi: Vec<f64>,
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The final design, xi.
    pub xi: Vec<f64>,
    /// Its evaluation.
    pub evaluation: Evaluation,
    /// Its aggregated objective F.
    pub objective: f64,
    /// Every iteration.
    pub history: Vec<IterationRecord>,
    /// Why it stopped.
    pub stop: StopReason,
    /// Multiplier of each constraint at the final linearisation (>= 0; the price of the
    /// constraint: -dF*/dc_i).
    pub multipliers: Vec<f64>,
    /// Residual Jacobian per scenario at the final point, row-major m_s x n.
    pub jacobians: Vec<Vec<f64>>,
    /// Constraint Jacobian at the final point.
    pub constraint_jacobian: Vec<Vec<f64>>,
    /// Evaluations in all.
    pub evaluations: usize,
    /// Projected gradient at the final linearisation.
    pub projected_gradient: f64,
}

/// Why the loop stopped without an outcome.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoopError {
    /// The start design cannot be evaluated.
    #[error("the start design cannot be evaluated: {0}")]
    Start(EvaluationError),
    /// A point of a finite-difference linearisation cannot be evaluated.
    #[error("variable {variable} at xi {xi:.6}: {error}")]
    Linearisation {
        /// The variable whose column failed, 1-based.
        variable: usize,
        /// Its xi there.
        xi: f64,
        /// Why.
        error: EvaluationError,
    },
    /// The model cannot go on (a trial point's [`EvaluationError::Fatal`]).
    #[error("{0}")]
    Fatal(EvaluationError),
}

struct Linearisation {
    jac: Vec<Vec<f64>>,
    cjac: Vec<Vec<f64>>,
}

/// Central differences, columns in parallel (two evaluations each); a column whose step would
/// leave [0, 1] is taken one-sided. Central differences matter: the integrator's error (rtol)
/// divided by the step is the noise of a difference quotient, and a weakly determined direction
/// (singular value 1e-4 of the largest) is lost in a forward difference's O(h) error long before
/// it is lost in that noise.
fn linearise(
    model: &dyn Evaluator,
    xi: &[f64],
    at: &Evaluation,
    h: f64,
) -> Result<(Linearisation, usize), LoopError> {
    let n = xi.len();
    // Per column: the evaluation at +h (or the one-sided point), at -h, and the span.
    type Column = (Evaluation, Option<Evaluation>, f64);
    let cols: Vec<Result<Column, LoopError>> = (0..n)
        .into_par_iter()
        .map(|k| {
            let at_step = |step: f64| {
                let mut x = xi.to_vec();
                x[k] += step;
                model
                    .evaluate(&x)
                    .map_err(|error| LoopError::Linearisation {
                        variable: k + 1,
                        xi: x[k],
                        error,
                    })
            };
            if xi[k] + h <= 1.0 && xi[k] - h >= 0.0 {
                Ok((at_step(h)?, Some(at_step(-h)?), 2.0 * h))
            } else if xi[k] + h <= 1.0 {
                Ok((at_step(h)?, None, h))
            } else {
                Ok((at_step(-h)?, None, -h))
            }
        })
        .collect();
    let mut jac: Vec<Vec<f64>> = at
        .residuals
        .iter()
        .map(|r| vec![0.0; r.len() * n])
        .collect();
    let mut cjac = vec![vec![0.0; n]; at.constraints.len()];
    let mut evaluations = 0;
    for (k, col) in cols.into_iter().enumerate() {
        let (plus, minus, span) = col?;
        evaluations += 1 + usize::from(minus.is_some());
        let base = minus.as_ref().unwrap_or(at);
        for (s, r) in plus.residuals.iter().enumerate() {
            for (i, v) in r.iter().enumerate() {
                jac[s][i * n + k] = (v - base.residuals[s][i]) / span;
            }
        }
        for (i, c) in plus.constraints.iter().enumerate() {
            cjac[i][k] = (c - base.constraints[i]) / span;
        }
    }
    Ok((Linearisation { jac, cjac }, evaluations))
}

fn merit(e: &Evaluation, xi: &[f64], xi0: &[f64], s: &Settings, mu: f64) -> (f64, f64) {
    let f = subproblem::aggregate(s.aggregation, &e.scenario_objectives())
        + 0.5
            * s.regularisation
            * xi.iter()
                .zip(xi0)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>();
    let pen: f64 = e.constraints.iter().map(|c| c.max(0.0)).sum();
    (f, f + mu * pen)
}

/// The gradient of the Lagrangian, projected onto the box [0, 1]^n: for mean aggregation
/// `grad F + G^T lambda`; for the worst case each scenario's gradient weighted by its share of
/// the epigraph's multipliers is not recovered, so the largest scenario's gradient is used.
fn projected_gradient(
    e: &Evaluation,
    lin: &Linearisation,
    lambda: &[f64],
    xi: &[f64],
    xi0: &[f64],
    s: &Settings,
) -> f64 {
    let n = xi.len();
    let f = e.scenario_objectives();
    let worst = f
        .iter()
        .enumerate()
        .fold(
            (0, f64::NEG_INFINITY),
            |m, (i, &v)| if v > m.1 { (i, v) } else { m },
        )
        .0;
    let weights: Vec<f64> = (0..f.len())
        .map(|i| match s.aggregation {
            Aggregation::Mean => 1.0 / f.len() as f64,
            Aggregation::Worst => f64::from(u8::from(i == worst)),
        })
        .collect();
    let mut g = vec![0.0; n];
    for (sc, r) in e.residuals.iter().enumerate() {
        for (i, ri) in r.iter().enumerate() {
            for k in 0..n {
                g[k] += weights[sc] * lin.jac[sc][i * n + k] * ri;
            }
        }
    }
    for k in 0..n {
        g[k] += s.regularisation * (xi[k] - xi0[k]);
        for (row, l) in lin.cjac.iter().zip(lambda) {
            g[k] += l * row[k];
        }
    }
    (0..n)
        .map(|k| ((xi[k] - g[k]).clamp(0.0, 1.0) - xi[k]).abs())
        .fold(0.0, f64::max)
}

/// The geodesic acceleration a of step d: the least-squares solution of `J a = -r''` with
/// `r'' = 2/h (J_h d - J d)`, `J_h d = (r(xi + h d) - r(xi)) / h`, h = 0.1 (stacked over the
/// scenarios). None if the extra point cannot be evaluated.
fn acceleration(
    model: &dyn Evaluator,
    xi: &[f64],
    e: &Evaluation,
    lin: &Linearisation,
    d: &[f64],
    settings: &Settings,
) -> Option<Vec<f64>> {
    let n = xi.len();
    let h = 0.1;
    let x: Vec<f64> = xi
        .iter()
        .zip(d)
        .map(|(x, d)| (x + h * d).clamp(0.0, 1.0))
        .collect();
    let eh = model.evaluate(&x).ok()?;
    let mut g = vec![0.0; n * n];
    let mut b = vec![0.0; n];
    for (s, r) in e.residuals.iter().enumerate() {
        let j = &lin.jac[s];
        for (i, ri) in r.iter().enumerate() {
            let row = &j[i * n..(i + 1) * n];
            let jd: f64 = row.iter().zip(d).map(|(a, b)| a * b).sum();
            let rdd = 2.0 / h * ((eh.residuals[s][i] - ri) / h - jd);
            for a in 0..n {
                b[a] -= row[a] * rdd;
                for c in 0..n {
                    g[a * n + c] += row[a] * row[c];
                }
            }
        }
    }
    let trace: f64 = (0..n).map(|k| g[k * n + k]).sum();
    for k in 0..n {
        g[k * n + k] += 1e-12 * trace + settings.regularisation;
    }
    let gm = faer::Mat::<f64>::from_fn(n, n, |a, c| g[a * n + c]);
    let bm = faer::Mat::<f64>::from_fn(n, 1, |a, _| b[a]);
    let llt = gm.llt(faer::Side::Lower).ok()?;
    use faer::linalg::solvers::Solve;
    let a = llt.solve(&bm);
    let a: Vec<f64> = (0..n).map(|k| a[(k, 0)]).collect();
    a.iter().all(|v| v.is_finite()).then_some(a)
}

/// The subproblem's data at a linearisation point: the reduced models and the step's bounds.
struct Frame<'a> {
    models: Vec<ReducedLeastSquares>,
    offset: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    lin: &'a Linearisation,
    settings: &'a Settings,
}

impl<'a> Frame<'a> {
    fn new(
        e: &Evaluation,
        lin: &'a Linearisation,
        xi: &[f64],
        xi0: &[f64],
        settings: &'a Settings,
    ) -> Frame<'a> {
        let n = xi.len();
        Frame {
            models: e
                .residuals
                .iter()
                .zip(&lin.jac)
                .map(|(r, j)| ReducedLeastSquares::new(r, j, n))
                .collect(),
            offset: xi.iter().zip(xi0).map(|(a, b)| a - b).collect(),
            lower: xi.iter().map(|x| -x).collect(),
            upper: xi.iter().map(|x| 1.0 - x).collect(),
            lin,
            settings,
        }
    }

    /// The subproblem with constraint values `constraints`, radius and penalty.
    fn input<'b>(&'b self, constraints: &'b [f64], radius: f64, mu: f64) -> SubproblemInput<'b> {
        SubproblemInput {
            scenarios: &self.models,
            aggregation: self.settings.aggregation,
            regularisation: self.settings.regularisation,
            offset: &self.offset,
            constraints,
            constraint_jacobian: &self.lin.cjac,
            lower: &self.lower,
            upper: &self.upper,
            radius,
            penalty: mu,
        }
    }
}

/// Sum of the linearised violations `max(0, c + G d)`.
fn linear_violation(e: &Evaluation, lin: &Linearisation, d: &[f64]) -> f64 {
    e.constraints
        .iter()
        .zip(&lin.cjac)
        .map(|(c, g)| (c + g.iter().zip(d).map(|(a, b)| a * b).sum::<f64>()).max(0.0))
        .sum()
}

/// Whether the step leaves a linearised constraint violated at a multiplier at the penalty.
fn pays_penalty(
    e: &Evaluation,
    lin: &Linearisation,
    step: &subproblem::Step,
    mu: f64,
    s: &Settings,
) -> bool {
    e.constraints
        .iter()
        .zip(&lin.cjac)
        .zip(&step.multipliers)
        .any(|((c, g), l)| {
            c + g.iter().zip(&step.d).map(|(a, b)| a * b).sum::<f64>() > s.constraint_tolerance
                && *l >= 0.99 * mu
        })
}

/// Minimise from `start` (xi). `progress` sees every iteration's record.
pub fn minimise(
    model: &dyn Evaluator,
    start: &[f64],
    settings: &Settings,
    progress: &mut dyn FnMut(&IterationRecord),
) -> Result<Outcome, LoopError> {
    let n = model.dimension();
    let xi0: Vec<f64> = start.iter().map(|x| x.clamp(0.0, 1.0)).collect();
    let mut xi = xi0.clone();
    let mut e = model.evaluate(&xi).map_err(LoopError::Start)?;
    let mut evaluations = 1;
    let (f_start, _) = merit(&e, &xi, &xi0, settings, 0.0);
    let scale = f_start.max(1.0);
    let mut mu = 10.0 * scale;
    let mu_max = 1e8 * scale;
    let mut radius = settings.initial_radius;
    let mut history = vec![IterationRecord {
        iteration: 0,
        objective: f_start,
        merit: merit(&e, &xi, &xi0, settings, mu).1,
        step: 0.0,
        trust_radius: radius,
        max_violation: e.max_violation(),
        projected_gradient: f64::NAN,
        ratio: f64::NAN,
        accepted: true,
        penalty: mu,
        clarabel_status: String::new(),
        evaluations,
        xi: xi.clone(),
    }];
    progress(&history[0]);
    let (mut lin, used) = linearise(model, &xi, &e, settings.fd_step)?;
    evaluations += used;
    let mut multipliers = vec![0.0; e.constraints.len()];
    let mut pg = f64::NAN;
    let mut stop = StopReason::IterationLimit;
    let mut linearised_here = true;
    for iteration in 1..=settings.max_iterations {
        if !linearised_here {
            let used;
            (lin, used) = linearise(model, &xi, &e, settings.fd_step)?;
            evaluations += used;
            linearised_here = true;
        }
        let frame = Frame::new(&e, &lin, &xi, &xi0, settings);
        let (lower, upper) = (&frame.lower, &frame.upper);
        // At a feasible point the penalty only needs to exceed the multipliers: bring it down
        // to ten times the last ones (but not below the current objective, so a violation of
        // the constraints' own scale never pays), so that the constraints' evaluation noise
        // (the integrator's tolerance) is not amplified by a penalty set by the start.
        if e.max_violation() <= settings.constraint_tolerance {
            let largest = multipliers.iter().copied().fold(0.0, f64::max);
            let f_here = merit(&e, &xi, &xi0, settings, 0.0).0;
            mu = mu.min((10.0 * largest).max(f_here).max(1e-6 * scale));
        }
        let solve_with =
            |mu: f64, constraints: &[f64]| subproblem::solve(&frame.input(constraints, radius, mu));
        let solve_at = |mu: f64| solve_with(mu, &e.constraints);
        let mut step = solve_at(mu);
        // Steering: while the step pays the full penalty for a violation, try a tenfold mu, and
        // keep it if the step then reduces the linearised violation (mu was too small); if it
        // does not, the linearised constraints cannot be met in this region and mu stays.
        while mu < mu_max
            && step.model_merit.is_finite()
            && pays_penalty(&e, &lin, &step, mu, settings)
        {
            let stronger = solve_at(10.0 * mu);
            if !stronger.model_merit.is_finite()
                || linear_violation(&e, &lin, &stronger.d)
                    > 0.99 * linear_violation(&e, &lin, &step.d)
            {
                break;
            }
            mu *= 10.0;
            step = stronger;
        }
        let status = format!("{:?}", step.status);
        if !step.model_merit.is_finite() {
            history.push(IterationRecord {
                iteration,
                clarabel_status: status,
                accepted: false,
                ratio: f64::NAN,
                step: 0.0,
                ..history.last().cloned().expect("the start is recorded")
            });
            progress(history.last().expect("just pushed"));
            stop = StopReason::SubproblemFailed;
            break;
        }
        multipliers = step.multipliers.clone();
        pg = projected_gradient(&e, &lin, &multipliers, &xi, &xi0, settings);
        let (f_now, phi_now) = merit(&e, &xi, &xi0, settings, mu);
        let feasible = e.max_violation() <= settings.constraint_tolerance;
        let step_norm = step.d.iter().fold(0.0, |m: f64, d| m.max(d.abs()));
        let predicted = phi_now - step.model_merit;
        let record =
            |objective, merit, ratio, accepted, radius, violation, evaluations, at: &[f64]| {
                IterationRecord {
                    xi: at.to_vec(),
                    iteration,
                    objective,
                    merit,
                    step: step_norm,
                    trust_radius: radius,
                    max_violation: violation,
                    projected_gradient: pg,
                    ratio,
                    accepted,
                    penalty: mu,
                    clarabel_status: status.clone(),
                    evaluations,
                }
            };
        let converged = if feasible && pg <= settings.gradient_tolerance * (1.0 + f_now) {
            Some(StopReason::ProjectedGradient)
        } else if step_norm <= settings.step_tolerance
            || radius <= settings.step_tolerance
            || predicted <= 1e-13 * phi_now.abs().max(1e-300)
        {
            Some(StopReason::SmallStep)
        } else {
            None
        };
        if let Some(reason) = converged {
            history.push(record(
                f_now,
                phi_now,
                f64::NAN,
                false,
                radius,
                e.max_violation(),
                evaluations,
                &xi,
            ));
            progress(history.last().expect("just pushed"));
            stop = reason;
            break;
        }
        // Geodesic acceleration (Transtrum and Sethna): in a narrow curved valley the
        // Gauss-Newton step leaves the valley, and the trust region then crawls. The residuals'
        // second derivative along d, from one extra evaluation, gives the correction a with
        // J a = -r''; the step d + a/2 follows the valley's curve. Kept only while small
        // (|a| <= 0.75 |d|), as the second-order term of a series should be.
        let mut d = step.d.clone();
        if settings.geodesic_acceleration
            && let Some(a) = acceleration(model, &xi, &e, &lin, &step.d, settings)
        {
            evaluations += 1;
            let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm(&a) <= 0.75 * norm(&step.d) {
                for k in 0..n {
                    d[k] =
                        (step.d[k] + 0.5 * a[k]).clamp(lower[k].max(-radius), upper[k].min(radius));
                }
            }
        }
        let predicted = if d == step.d {
            predicted
        } else {
            let at = subproblem::model_merit(&frame.input(&e.constraints, radius, mu), &d);
            // The accelerated step is judged against the model's decrease at the plain step
            // (the model cannot see the curvature it corrects for).
            (phi_now - at).max(predicted)
        };
        let trial: Vec<f64> = xi
            .iter()
            .zip(&d)
            .map(|(x, d)| (x + d).clamp(0.0, 1.0))
            .collect();
        let trial_eval = model.evaluate(&trial);
        evaluations += 1;
        let (mut ratio, mut trial_pair) = match trial_eval {
            Ok(te) => {
                let (_, phi_trial) = merit(&te, &trial, &xi0, settings, mu);
                ((phi_now - phi_trial) / predicted, Some(te))
            }
            // A design the model cannot evaluate (a bladder squeezed flat): shrink.
            Err(EvaluationError::Infeasible(_)) => (f64::NEG_INFINITY, None),
            Err(fatal) => return Err(LoopError::Fatal(fatal)),
        };
        let mut trial = trial;
        // Second-order correction (the Maratos effect): a step along a curved active
        // constraint violates it by O(|d|^2), which the l1 merit punishes though the step is
        // good. Re-solve with the constraints' values at the trial point, shifted back by the
        // linear part, and try the corrected step once.
        if ratio <= 1e-4
            && let Some(te) = &trial_pair
            && te.max_violation() > 0.5 * settings.constraint_tolerance
        {
            let shifted: Vec<f64> = te
                .constraints
                .iter()
                .zip(&lin.cjac)
                .map(|(c, g)| c - g.iter().zip(&step.d).map(|(a, b)| a * b).sum::<f64>())
                .collect();
            let corrected = solve_with(mu, &shifted);
            if corrected.model_merit.is_finite() {
                let model_at =
                    subproblem::model_merit(&frame.input(&e.constraints, radius, mu), &corrected.d);
                let pred2 = phi_now - model_at;
                let second: Vec<f64> = xi
                    .iter()
                    .zip(&corrected.d)
                    .map(|(x, d)| (x + d).clamp(0.0, 1.0))
                    .collect();
                evaluations += 1;
                if pred2 > 0.0
                    && let Ok(se) = model.evaluate(&second)
                {
                    let (_, phi2) = merit(&se, &second, &xi0, settings, mu);
                    let r2 = (phi_now - phi2) / pred2;
                    if r2 > 1e-4 {
                        ratio = r2;
                        trial = second;
                        trial_pair = Some(se);
                    }
                }
            }
        }
        let accepted = ratio > 1e-4;
        if ratio < 0.25 {
            radius = 0.25 * step_norm;
        } else if ratio > 0.75 && step_norm >= 0.9 * radius {
            radius = (2.0 * radius).min(settings.max_radius);
        }
        if accepted {
            xi = trial;
            e = trial_pair.expect("an accepted trial was evaluated");
            linearised_here = false;
        }
        let (f_new, phi_new) = merit(&e, &xi, &xi0, settings, mu);
        history.push(record(
            f_new,
            phi_new,
            ratio,
            accepted,
            radius,
            e.max_violation(),
            evaluations,
            &xi,
        ));
        progress(history.last().expect("just pushed"));
    }
    // The multipliers and Jacobians belong to the final point.
    if !linearised_here {
        let used;
        (lin, used) = linearise(model, &xi, &e, settings.fd_step)?;
        evaluations += used;
        let frame = Frame::new(&e, &lin, &xi, &xi0, settings);
        let step = subproblem::solve(&frame.input(&e.constraints, radius, mu));
        multipliers = step.multipliers;
        pg = projected_gradient(&e, &lin, &multipliers, &xi, &xi0, settings);
    }
    let (objective, _) = merit(&e, &xi, &xi0, settings, 0.0);
    Ok(Outcome {
        xi,
        evaluation: e,
        objective,
        history,
        stop,
        multipliers,
        jacobians: lin.jac,
        constraint_jacobian: lin.cjac,
        evaluations,
        projected_gradient: pg,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as least squares on a box: r = (10 (y - x^2), 1 - x), x, y in [-2, 2]
    /// mapped to xi in [0, 1]. Minimum (1, 1) with zero residual.
    struct Rosenbrock {
        limit: Option<f64>,
    }

    fn xy(xi: &[f64]) -> (f64, f64) {
        (4.0 * xi[0] - 2.0, 4.0 * xi[1] - 2.0)
    }

    impl Evaluator for Rosenbrock {
        fn dimension(&self) -> usize {
            2
        }
        fn evaluate(&self, xi: &[f64]) -> Result<Evaluation, EvaluationError> {
            let (x, y) = xy(xi);
            Ok(Evaluation {
                residuals: vec![vec![10.0 * (y - x * x), 1.0 - x]],
                // x + y <= limit
                constraints: self.limit.map(|l| vec![x + y - l]).unwrap_or_default(),
            })
        }
    }

    #[test]
    fn rosenbrock_is_solved_from_the_far_corner() {
        let out = minimise(
            &Rosenbrock { limit: None },
            &[0.2, 0.9],
            &Settings::default(),
            &mut |_| {},
        )
        .unwrap();
        let (x, y) = xy(&out.xi);
        assert!((x - 1.0).abs() < 1e-7 && (y - 1.0).abs() < 1e-7, "{x} {y}");
        assert_ne!(out.stop, StopReason::IterationLimit);
        assert_ne!(out.stop, StopReason::SubproblemFailed);
    }

    /// With x + y <= 1 active, the optimum's multiplier equals -dF*/dlimit, checked by
    /// re-solving with the limit moved both ways.
    #[test]
    fn an_active_constraint_holds_and_its_multiplier_is_the_price() {
        let solve = |l: f64| {
            minimise(
                &Rosenbrock { limit: Some(l) },
                &[0.3, 0.3],
                &Settings {
                    gradient_tolerance: 1e-12,
                    ..Settings::default()
                },
                &mut |_| {},
            )
            .unwrap()
        };
        let out = solve(1.0);
        let (x, y) = xy(&out.xi);
        assert!(x + y - 1.0 <= 1e-6, "violation {}", x + y - 1.0);
        assert!((x + y - 1.0).abs() < 1e-6, "the constraint is active");
        let d = 1e-3;
        let price = -(solve(1.0 + d).objective - solve(1.0 - d).objective) / (2.0 * d);
        assert!(
            (out.multipliers[0] - price).abs() < 0.05 * price,
            "multiplier {} vs finite-difference price {price}",
            out.multipliers[0]
        );
    }

    /// An infeasible constraint (x + y <= -5 on a box where x + y >= -4) ends with the least
    /// violation, not an error.
    #[test]
    fn an_infeasible_constraint_ends_in_a_best_compromise() {
        let out = minimise(
            &Rosenbrock { limit: Some(-5.0) },
            &[0.5, 0.5],
            &Settings::default(),
            &mut |_| {},
        )
        .unwrap();
        let (x, y) = xy(&out.xi);
        assert!((x + 2.0).abs() < 1e-6 && (y + 2.0).abs() < 1e-6, "{x} {y}");
        assert!((out.evaluation.max_violation() - 1.0).abs() < 1e-6);
    }

    /// A subproblem Clarabel cannot solve (a NaN in the linearisation) ends the run with its
    /// status reported, never used as a step.
    #[test]
    fn an_unsolved_subproblem_is_reported() {
        struct Broken;
        impl Evaluator for Broken {
            fn dimension(&self) -> usize {
                1
            }
            fn evaluate(&self, xi: &[f64]) -> Result<Evaluation, EvaluationError> {
                Ok(Evaluation {
                    residuals: vec![vec![xi[0] - 0.3]],
                    constraints: vec![f64::NAN],
                })
            }
        }
        let out = minimise(&Broken, &[0.9], &Settings::default(), &mut |_| {}).unwrap();
        assert_eq!(out.stop, StopReason::SubproblemFailed);
        let last = out.history.last().unwrap();
        assert!(!last.clarabel_status.is_empty() && last.clarabel_status != "Solved");
        assert_eq!(out.xi, vec![0.9], "no step was taken");
    }
}
