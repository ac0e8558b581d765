//! The trust-region Gauss-Newton / SQP loop (docs/model.md section 6), over any model that maps the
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

/// The subproblem's step at penalty `mu`, the penalty steered: while the step pays the full
/// penalty for a violation, a tenfold mu is tried and kept if the step then reduces the
/// linearised violation (mu was too small); if it does not, the linearised constraints cannot
/// be met in this region and mu stays. Returns the step and the penalty it was solved at.
fn steered_step(
    frame: &Frame,
    e: &Evaluation,
    radius: f64,
    mut mu: f64,
    mu_max: f64,
) -> (subproblem::Step, f64) {
    let (lin, settings) = (frame.lin, frame.settings);
    let solve_at = |mu: f64| subproblem::solve(&frame.input(&e.constraints, radius, mu));
    let mut step = solve_at(mu);
    while mu < mu_max && step.model_merit.is_finite() && pays_penalty(e, lin, &step, mu, settings) {
        let stronger = solve_at(10.0 * mu);
        if !stronger.model_merit.is_finite()
            || linear_violation(e, lin, &stronger.d) > 0.99 * linear_violation(e, lin, &step.d)
        {
            break;
        }
        mu *= 10.0;
        step = stronger;
    }
    (step, mu)
}

/// The step to try and the model's decrease it is judged against. Geodesic acceleration
/// (Transtrum and Sethna): in a narrow curved valley the Gauss-Newton step leaves the valley,
/// and the trust region then crawls. The residuals' second derivative along d, from one extra
/// evaluation (counted in `evaluations`), gives the correction a with J a = -r''; the step
/// d + a/2 follows the valley's curve. Kept only while small (|a| <= 0.75 |d|), as the
/// second-order term of a series should be.
#[allow(clippy::too_many_arguments)]
fn accelerated_step(
    model: &dyn Evaluator,
    frame: &Frame,
    xi: &[f64],
    e: &Evaluation,
    step: &subproblem::Step,
    (radius, mu): (f64, f64),
    (phi_now, predicted): (f64, f64),
    evaluations: &mut usize,
) -> (Vec<f64>, f64) {
    let settings = frame.settings;
    let mut d = step.d.clone();
    if settings.geodesic_acceleration
        && let Some(a) = acceleration(model, xi, e, frame.lin, &step.d, settings)
    {
        *evaluations += 1;
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm(&a) <= 0.75 * norm(&step.d) {
            for k in 0..d.len() {
                d[k] = (step.d[k] + 0.5 * a[k])
                    .clamp(frame.lower[k].max(-radius), frame.upper[k].min(radius));
            }
        }
    }
    if d == step.d {
        return (d, predicted);
    }
    let at = subproblem::model_merit(&frame.input(&e.constraints, radius, mu), &d);
    // The accelerated step is judged against the model's decrease at the plain step (the
    // model cannot see the curvature it corrects for).
    (d, (phi_now - at).max(predicted))
}

/// `xi + d` kept in the box.
fn moved(xi: &[f64], d: &[f64]) -> Vec<f64> {
    xi.iter()
        .zip(d)
        .map(|(x, d)| (x + d).clamp(0.0, 1.0))
        .collect()
}

/// Second-order correction (the Maratos effect): a step along a curved active constraint
/// violates it by O(|d|^2), which the l1 merit punishes though the step is good. Re-solve with
/// the constraints' values at the trial point `te`, shifted back by the linear part, and try
/// the corrected step once (its evaluation counted in `evaluations`). Returns its ratio,
/// point and evaluation when it is accepted.
#[allow(clippy::too_many_arguments)]
fn second_order_correction(
    model: &dyn Evaluator,
    frame: &Frame,
    (xi, xi0): (&[f64], &[f64]),
    e: &Evaluation,
    te: &Evaluation,
    step: &subproblem::Step,
    (radius, mu, phi_now): (f64, f64, f64),
    evaluations: &mut usize,
) -> Option<(f64, Vec<f64>, Evaluation)> {
    let shifted: Vec<f64> = te
        .constraints
        .iter()
        .zip(&frame.lin.cjac)
        .map(|(c, g)| c - g.iter().zip(&step.d).map(|(a, b)| a * b).sum::<f64>())
        .collect();
    let corrected = subproblem::solve(&frame.input(&shifted, radius, mu));
    if !corrected.model_merit.is_finite() {
        return None;
    }
    let model_at = subproblem::model_merit(&frame.input(&e.constraints, radius, mu), &corrected.d);
    let predicted = phi_now - model_at;
    let second = moved(xi, &corrected.d);
    *evaluations += 1;
    if predicted <= 0.0 {
        return None;
    }
    let se = model.evaluate(&second).ok()?;
    let (_, phi2) = merit(&se, &second, xi0, frame.settings, mu);
    let ratio = (phi_now - phi2) / predicted;
    (ratio > 1e-4).then_some((ratio, second, se))
}

/// The trust radius after a step of length `step_norm` with agreement `ratio`.
fn next_radius(radius: f64, ratio: f64, step_norm: f64, settings: &Settings) -> f64 {
    if ratio < 0.25 {
        0.25 * step_norm
    } else if ratio > 0.75 && step_norm >= 0.9 * radius {
        (2.0 * radius).min(settings.max_radius)
    } else {
        radius
    }
}

/// Why the loop stops at the current point before taking a step, if it does.
fn convergence(
    feasible: bool,
    pg: f64,
    f_now: f64,
    (step_norm, radius): (f64, f64),
    (predicted, phi_now): (f64, f64),
    settings: &Settings,
) -> Option<StopReason> {
    if feasible && pg <= settings.gradient_tolerance * (1.0 + f_now) {
        Some(StopReason::ProjectedGradient)
    } else if step_norm <= settings.step_tolerance
        || radius <= settings.step_tolerance
        || predicted <= 1e-13 * phi_now.abs().max(1e-300)
    {
        Some(StopReason::SmallStep)
    } else {
        None
    }
}

/// The trial point of a step and its agreement ratio (actual over predicted decrease of the
/// merit; -inf where the model cannot evaluate it), after the geodesic acceleration and, when
/// the ratio is poor because the step violates a curved constraint, the second-order
/// correction. Counts its evaluations in `evaluations`.
#[allow(clippy::too_many_arguments)]
fn trial_step(
    model: &dyn Evaluator,
    frame: &Frame,
    (xi, xi0, e): (&[f64], &[f64], &Evaluation),
    step: &subproblem::Step,
    (radius, mu): (f64, f64),
    (phi_now, predicted): (f64, f64),
    evaluations: &mut usize,
) -> Result<(f64, Vec<f64>, Option<Evaluation>), LoopError> {
    let settings = frame.settings;
    let (d, predicted) = accelerated_step(
        model,
        frame,
        xi,
        e,
        step,
        (radius, mu),
        (phi_now, predicted),
        evaluations,
    );
    let mut trial = moved(xi, &d);
    let trial_eval = model.evaluate(&trial);
    *evaluations += 1;
    let (mut ratio, mut trial_pair) = match trial_eval {
        Ok(te) => {
            let (_, phi_trial) = merit(&te, &trial, xi0, settings, mu);
            ((phi_now - phi_trial) / predicted, Some(te))
        }
        // A design the model cannot evaluate (a bladder squeezed flat): shrink.
        Err(EvaluationError::Infeasible(_)) => (f64::NEG_INFINITY, None),
        Err(fatal) => return Err(LoopError::Fatal(fatal)),
    };
    if ratio <= 1e-4
        && let Some(te) = &trial_pair
        && te.max_violation() > 0.5 * settings.constraint_tolerance
        && let Some((r2, second, se)) = second_order_correction(
            model,
            frame,
            (xi, xi0),
            e,
            te,
            step,
            (radius, mu, phi_now),
            evaluations,
        )
    {
        ratio = r2;
        trial = second;
        trial_pair = Some(se);
    }
    Ok((ratio, trial, trial_pair))
}

/// The penalty at the current point. At a feasible point it only needs to exceed the
/// multipliers: bring it down to ten times the last ones (but not below the current objective,
/// so a violation of the constraints' own scale never pays), so that the constraints'
/// evaluation noise (the integrator's tolerance) is not amplified by a penalty set by the
/// start.
fn lowered_penalty(
    mu: f64,
    multipliers: &[f64],
    (e, xi, xi0): (&Evaluation, &[f64], &[f64]),
    scale: f64,
    settings: &Settings,
) -> f64 {
    if e.max_violation() > settings.constraint_tolerance {
        return mu;
    }
    let largest = multipliers.iter().copied().fold(0.0, f64::max);
    let f_here = merit(e, xi, xi0, settings, 0.0).0;
    mu.min((10.0 * largest).max(f_here).max(1e-6 * scale))
}

/// The state of the loop between iterations.
struct Iterate {
    xi: Vec<f64>,
    e: Evaluation,
    lin: Linearisation,
    /// Whether `lin` belongs to `xi`.
    linearised_here: bool,
    radius: f64,
    mu: f64,
    multipliers: Vec<f64>,
    pg: f64,
    evaluations: usize,
    history: Vec<IterationRecord>,
}

/// How one iteration ended.
enum Turn {
    /// Go on from the (possibly new) iterate.
    Continue,
    /// Stop for this reason.
    Stop(StopReason),
}

/// One iteration of [`minimise`]: the subproblem's step, its trial and the decision, the
/// iteration's record pushed to the history and shown to `progress`.
fn iterate(
    model: &dyn Evaluator,
    it: &mut Iterate,
    (iteration, xi0, scale): (usize, &[f64], f64),
    settings: &Settings,
    progress: &mut dyn FnMut(&IterationRecord),
) -> Result<Turn, LoopError> {
    if !it.linearised_here {
        let used;
        (it.lin, used) = linearise(model, &it.xi, &it.e, settings.fd_step)?;
        it.evaluations += used;
        it.linearised_here = true;
    }
    let (xi, e, radius) = (&it.xi, &it.e, it.radius);
    let frame = Frame::new(e, &it.lin, xi, xi0, settings);
    it.mu = lowered_penalty(it.mu, &it.multipliers, (e, xi, xi0), scale, settings);
    let step;
    (step, it.mu) = steered_step(&frame, e, radius, it.mu, 1e8 * scale);
    let mu = it.mu;
    let status = format!("{:?}", step.status);
    if !step.model_merit.is_finite() {
        let failed = IterationRecord {
            iteration,
            clarabel_status: status,
            accepted: false,
            ratio: f64::NAN,
            step: 0.0,
            ..it.history.last().cloned().expect("the start is recorded")
        };
        progress(&failed);
        it.history.push(failed);
        return Ok(Turn::Stop(StopReason::SubproblemFailed));
    }
    it.multipliers = step.multipliers.clone();
    it.pg = projected_gradient(e, &it.lin, &it.multipliers, xi, xi0, settings);
    let (f_now, phi_now) = merit(e, xi, xi0, settings, mu);
    let feasible = e.max_violation() <= settings.constraint_tolerance;
    let step_norm = step.d.iter().fold(0.0, |m: f64, d| m.max(d.abs()));
    let predicted = phi_now - step.model_merit;
    let record = |objective, merit, ratio, accepted, radius, violation, evaluations, at: &[f64]| {
        IterationRecord {
            xi: at.to_vec(),
            iteration,
            objective,
            merit,
            step: step_norm,
            trust_radius: radius,
            max_violation: violation,
            projected_gradient: it.pg,
            ratio,
            accepted,
            penalty: mu,
            clarabel_status: status.clone(),
            evaluations,
        }
    };
    let converged = convergence(
        feasible,
        it.pg,
        f_now,
        (step_norm, radius),
        (predicted, phi_now),
        settings,
    );
    if let Some(reason) = converged {
        let r = record(
            f_now,
            phi_now,
            f64::NAN,
            false,
            radius,
            e.max_violation(),
            it.evaluations,
            xi,
        );
        it.history.push(r);
        progress(it.history.last().expect("just pushed"));
        return Ok(Turn::Stop(reason));
    }
    let mut evaluations = it.evaluations;
    let (ratio, trial, trial_pair) = trial_step(
        model,
        &frame,
        (xi, xi0, e),
        &step,
        (radius, mu),
        (phi_now, predicted),
        &mut evaluations,
    )?;
    let accepted = ratio > 1e-4;
    let radius = next_radius(radius, ratio, step_norm, settings);
    let r = accepted.then(|| (trial, trial_pair.expect("an accepted trial was evaluated")));
    let (at_xi, at_e) = match &r {
        Some((x, te)) => (x.as_slice(), te),
        None => (xi.as_slice(), e),
    };
    let (f_new, phi_new) = merit(at_e, at_xi, xi0, settings, mu);
    let rec = record(
        f_new,
        phi_new,
        ratio,
        accepted,
        radius,
        at_e.max_violation(),
        evaluations,
        at_xi,
    );
    drop(frame);
    it.history.push(rec);
    it.radius = radius;
    it.evaluations = evaluations;
    if let Some((x, te)) = r {
        it.xi = x;
        it.e = te;
        it.linearised_here = false;
    }
    progress(it.history.last().expect("just pushed"));
    Ok(Turn::Continue)
}

/// Minimise from `start` (xi). `progress` sees every iteration's record.
pub fn minimise(
    model: &dyn Evaluator,
    start: &[f64],
    settings: &Settings,
    progress: &mut dyn FnMut(&IterationRecord),
) -> Result<Outcome, LoopError> {
    let xi0: Vec<f64> = start.iter().map(|x| x.clamp(0.0, 1.0)).collect();
    let xi = xi0.clone();
    let e = model.evaluate(&xi).map_err(LoopError::Start)?;
    let (f_start, _) = merit(&e, &xi, &xi0, settings, 0.0);
    let scale = f_start.max(1.0);
    let mu = 10.0 * scale;
    let radius = settings.initial_radius;
    let start_record = IterationRecord {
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
        evaluations: 1,
        xi: xi.clone(),
    };
    progress(&start_record);
    let (lin, used) = linearise(model, &xi, &e, settings.fd_step)?;
    let mut it = Iterate {
        multipliers: vec![0.0; e.constraints.len()],
        xi,
        e,
        lin,
        linearised_here: true,
        radius,
        mu,
        pg: f64::NAN,
        evaluations: 1 + used,
        history: vec![start_record],
    };
    let mut stop = StopReason::IterationLimit;
    for iteration in 1..=settings.max_iterations {
        if let Turn::Stop(reason) =
            iterate(model, &mut it, (iteration, &xi0, scale), settings, progress)?
        {
            stop = reason;
            break;
        }
    }
    // The multipliers and Jacobians belong to the final point.
    if !it.linearised_here {
        let used;
        (it.lin, used) = linearise(model, &it.xi, &it.e, settings.fd_step)?;
        it.evaluations += used;
        let frame = Frame::new(&it.e, &it.lin, &it.xi, &xi0, settings);
        let step = subproblem::solve(&frame.input(&it.e.constraints, it.radius, it.mu));
        it.multipliers = step.multipliers;
        it.pg = projected_gradient(&it.e, &it.lin, &it.multipliers, &it.xi, &xi0, settings);
    }
    let (objective, _) = merit(&it.e, &it.xi, &xi0, settings, 0.0);
    Ok(Outcome {
        xi: it.xi,
        evaluation: it.e,
        objective,
        history: it.history,
        stop,
        multipliers: it.multipliers,
        jacobians: it.lin.jac,
        constraint_jacobian: it.lin.cjac,
        evaluations: it.evaluations,
        projected_gradient: it.pg,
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
