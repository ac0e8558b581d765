//! An adaptive, error-controlled explicit Runge-Kutta integrator for cuffsim's reduced systems.
//!
//! The method is Dormand & Prince's 5(4) pair with Hairer's PI step-size controller and the
//! 4th-order continuous extension (E. Hairer, S. P. Norsett, G. Wanner, *Solving Ordinary
//! Differential Equations I*, 2nd ed., section II.5 and II.6; the constants are those of the
//! authors' `dopri5.f`).
//!
//! Why a hand-written integrator rather than a crate: the reduced bladder systems need three things
//! together that the Rust ODE crates checked here do not offer together without allocation in the
//! inner loop: integration *segment by segment* between known breakpoints (every phase boundary
//! of every bladder, where the right-hand side jumps), event functions located on the dense output
//! to round-off (a pressure-controlled pump stops at its set pressure), and right-hand sides that
//! may fail (a Newton solve of the algebraic mechanics, a bladder squeezed flat), with the failure
//! reported rather than integrated through.
//!
//! The system is explicit, so a very stiff right-hand side costs steps, never accuracy: the step
//! controller keeps the step inside the stability region. The stiffest part of cuffsim's models,
//! the orifice near pressure ratio 1, is regularised by a laminar branch (docs/model.md section 2).

#![forbid(unsafe_code)]

use std::fmt;

/// A first-order system `dy/dt = f(t, y)` whose evaluation may fail.
pub trait System {
    /// Error of a right-hand-side evaluation (for example a failed inner Newton solve).
    type Error: std::error::Error + 'static;

    /// Number of state components.
    fn dim(&self) -> usize;

    /// Evaluate `dy = f(t, y)`. Takes `&mut self` so the system can keep warm starts.
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), Self::Error>;

    /// Number of event functions (zero when the system has none at this moment).
    fn event_count(&self) -> usize {
        0
    }

    /// Evaluate the event functions at `(t, y)` into `g`. An event fires where a function goes
    /// from negative to non-negative. Called only when `event_count() > 0`.
    fn events(&mut self, _t: f64, _y: &[f64], _g: &mut [f64]) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// Tolerances and limits of the integration.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Relative tolerance (dimensionless).
    pub rtol: f64,
    /// Absolute tolerance per component, in that component's unit.
    pub atol: Vec<f64>,
    /// Largest step allowed, in the unit of t (s).
    pub max_step: f64,
    /// Largest number of attempted steps in one call of [`Dopri5::integrate`].
    pub max_steps: usize,
}

/// Counters of work done, accumulated over calls.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (error estimate above tolerance).
    pub rejected: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
}

/// Why an integration stopped early.
#[derive(Debug)]
pub enum Error<E> {
    /// The system's right-hand side or event function failed.
    System {
        /// Time of the failing evaluation.
        t: f64,
        /// The system's error.
        source: E,
    },
    /// The step size fell below round-off relative to t.
    StepSizeUnderflow {
        /// Time at which it happened.
        t: f64,
        /// The step size that was too small.
        h: f64,
    },
    /// `max_steps` attempted steps did not reach the end.
    TooManySteps {
        /// Time reached.
        t: f64,
        /// The limit.
        max_steps: usize,
    },
    /// A state component became NaN or infinite.
    NonFinite {
        /// Time at which it happened.
        t: f64,
    },
}

impl<E: fmt::Display> fmt::Display for Error<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::System { t, source } => write!(f, "at t = {t:.9} s: {source}"),
            Error::StepSizeUnderflow { t, h } => write!(
                f,
                "step size collapsed to {h:e} s at t = {t:.9} s (the model is too stiff or discontinuous there)"
            ),
            Error::TooManySteps { t, max_steps } => write!(
                f,
                "more than {max_steps} steps without reaching the end (stopped at t = {t:.9} s)"
            ),
            Error::NonFinite { t } => write!(f, "the state became NaN or infinite at t = {t:.9} s"),
        }
    }
}

impl<E: std::error::Error + 'static> std::error::Error for Error<E> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::System { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// How a call of [`Dopri5::integrate`] ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum End {
    /// The end time was reached.
    Reached,
    /// Event function `index` fired at time `t`; the state is the one at `t`.
    Event {
        /// Which event function.
        index: usize,
        /// Where it crossed zero (s), located on the dense output to round-off.
        t: f64,
    },
}

/// One accepted step, with its dense output, handed to the observer.
pub struct StepView<'a> {
    /// Start of the step.
    pub t0: f64,
    /// End of the step (the event time if the step was cut by an event).
    pub t1: f64,
    h: f64,
    t_start: f64,
    cont: &'a [Vec<f64>; 5],
}

impl StepView<'_> {
    /// The 4th-order continuous extension at `t` in `[t0, t1]`, written into `out`.
    pub fn interpolate(&self, t: f64, out: &mut [f64]) {
        dense(self.cont, (t - self.t_start) / self.h, out);
    }
}

fn dense(cont: &[Vec<f64>; 5], theta: f64, out: &mut [f64]) {
    let theta1 = 1.0 - theta;
    for (i, o) in out.iter_mut().enumerate() {
        *o = cont[0][i]
            + theta
                * (cont[1][i] + theta1 * (cont[2][i] + theta * (cont[3][i] + theta1 * cont[4][i])));
    }
}

// Dormand-Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error coefficients: 5th-order minus embedded 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Continuous extension.
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The Dormand-Prince 5(4) integrator with its work vectors (allocated once, reused).
pub struct Dopri5 {
    settings: Settings,
    k: [Vec<f64>; 7],
    y_stage: Vec<f64>,
    y_new: Vec<f64>,
    cont: [Vec<f64>; 5],
    g_old: Vec<f64>,
    g_new: Vec<f64>,
    g_tmp: Vec<f64>,
    y_tmp: Vec<f64>,
    facold: f64,
    /// Counters, accumulated over every call.
    pub stats: Stats,
}

impl Dopri5 {
    /// A new integrator for systems of dimension `settings.atol.len()`.
    pub fn new(settings: Settings) -> Self {
        let n = settings.atol.len();
        let v = || vec![0.0; n];
        Dopri5 {
            settings,
            k: [v(), v(), v(), v(), v(), v(), v()],
            y_stage: v(),
            y_new: v(),
            cont: [v(), v(), v(), v(), v()],
            g_old: Vec::new(),
            g_new: Vec::new(),
            g_tmp: Vec::new(),
            y_tmp: v(),
            facold: 1e-4,
            stats: Stats::default(),
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Change the limit on attempted steps of the next calls (for a budget shared by calls).
    pub fn set_max_steps(&mut self, max_steps: usize) {
        self.settings.max_steps = max_steps;
    }

    fn scale(&self, i: usize, a: f64, b: f64) -> f64 {
        self.settings.atol[i] + self.settings.rtol * a.abs().max(b.abs())
    }

    /// Hairer's starting step (HINIT), with one change: a state whose derivative is zero
    /// everywhere it was probed is an equilibrium of the segment, so the whole segment is one step.
    fn initial_step<S: System>(
        &mut self,
        sys: &mut S,
        t: f64,
        y: &[f64],
        span: f64,
    ) -> Result<f64, Error<S::Error>> {
        let n = y.len();
        let (mut d0, mut d1) = (0.0f64, 0.0f64);
        for i in 0..n {
            let sc = self.scale(i, y[i], y[i]);
            d0 += (y[i] / sc).powi(2);
            d1 += (self.k[0][i] / sc).powi(2);
        }
        let (d0, d1) = ((d0 / n as f64).sqrt(), (d1 / n as f64).sqrt());
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let h0 = h0.min(span);
        for i in 0..n {
            self.y_stage[i] = y[i] + h0 * self.k[0][i];
        }
        let (ys, k1) = (&self.y_stage, &mut self.k[1]);
        sys.rhs(t + h0, ys, k1)
            .map_err(|source| Error::System { t: t + h0, source })?;
        self.stats.rhs_evals += 1;
        let mut d2 = 0.0f64;
        for i in 0..n {
            let sc = self.scale(i, y[i], y[i]);
            d2 += ((self.k[1][i] - self.k[0][i]) / sc).powi(2);
        }
        let d2 = (d2 / n as f64).sqrt() / h0;
        let dmax = d1.max(d2);
        if dmax <= 1e-15 {
            return Ok(span.min(self.settings.max_step));
        }
        let h1 = (0.01 / dmax).powf(0.2);
        Ok((100.0 * h0).min(h1).min(span).min(self.settings.max_step))
    }

    /// Ready a call of [`Dopri5::integrate`] at `(t0, y)`: the events' values and the first
    /// stage there. Returns the number of events and the first step size.
    fn start<S: System>(
        &mut self,
        sys: &mut S,
        t0: f64,
        t1: f64,
        y: &[f64],
    ) -> Result<(usize, f64), Error<S::Error>> {
        assert_eq!(
            y.len(),
            self.settings.atol.len(),
            "state dimension differs from atol"
        );
        assert!(t1 > t0, "integrate needs t1 > t0");
        let n_events = sys.event_count();
        self.g_old.resize(n_events, 0.0);
        self.g_new.resize(n_events, 0.0);
        self.g_tmp.resize(n_events, 0.0);
        if n_events > 0 {
            sys.events(t0, y, &mut self.g_old)
                .map_err(|source| Error::System { t: t0, source })?;
        }
        sys.rhs(t0, y, &mut self.k[0])
            .map_err(|source| Error::System { t: t0, source })?;
        self.stats.rhs_evals += 1;
        let h = self.initial_step(sys, t0, y, t1 - t0)?;
        Ok((n_events, h))
    }

    /// The RMS norm of the embedded error estimate of the step of size `h` from `y` to
    /// `y_new`, weighted by the tolerances.
    fn error_norm(&self, h: f64, y: &[f64]) -> f64 {
        let n = y.len();
        let mut err = 0.0f64;
        for i in 0..n {
            let e = h
                * (E1 * self.k[0][i]
                    + E3 * self.k[2][i]
                    + E4 * self.k[3][i]
                    + E5 * self.k[4][i]
                    + E6 * self.k[5][i]
                    + E7 * self.k[6][i]);
            let sc = self.scale(i, y[i], self.y_new[i]);
            err += (e / sc).powi(2);
        }
        (err / n as f64).sqrt()
    }

    /// Integrate `y` from `t0` to `t1` (forward, `t1 > t0`), calling `observer` after every
    /// accepted step. The right-hand side is assumed smooth inside `(t0, t1)`: put every
    /// discontinuity of the model at a segment end. Returns at `t1` or at the first event.
    ///
    /// On return `y` holds the state at the end time (or event time).
    pub fn integrate<S: System, F: FnMut(&StepView<'_>)>(
        &mut self,
        sys: &mut S,
        t0: f64,
        t1: f64,
        y: &mut [f64],
        mut observer: F,
    ) -> Result<End, Error<S::Error>> {
        let (n_events, mut h) = self.start(sys, t0, t1, y)?;
        let mut t = t0;
        let mut last_rejected = false;
        let mut attempts = 0usize;
        self.facold = 1e-4;
        loop {
            if attempts >= self.settings.max_steps {
                return Err(Error::TooManySteps {
                    t,
                    max_steps: self.settings.max_steps,
                });
            }
            attempts += 1;
            let remaining = t1 - t;
            // Land exactly on t1; avoid a sliver step just before it.
            let finishing =
                h >= remaining * (1.0 - 1e-12) || remaining - h < 1e-12 * t1.abs().max(1.0);
            if finishing {
                h = remaining;
            }
            if h <= 8.0 * f64::EPSILON * t.abs().max(1.0) {
                return Err(Error::StepSizeUnderflow { t, h });
            }
            if let Err(e) = self.stage(sys, t, h, y) {
                // A stage the system cannot evaluate (a trial state outside its domain, such as
                // a negative gas mass) is a rejected step; only a failure that persists down to
                // round-off step sizes is reported.
                self.stats.rejected += 1;
                last_rejected = true;
                h *= 0.25;
                if h <= 8.0 * f64::EPSILON * t.abs().max(1.0) {
                    return Err(e);
                }
                continue;
            }
            let err = self.error_norm(h, y);
            if !err.is_finite() {
                // A non-finite stage: shrink hard and retry, the state itself is still finite.
                self.stats.rejected += 1;
                h *= 0.1;
                last_rejected = true;
                continue;
            }
            let fac11 = err.powf(0.17);
            if err <= 1.0 {
                // Accepted.
                let fac = (fac11 / self.facold.powf(0.04) / 0.9).clamp(0.1, 5.0);
                let mut h_new = h / fac;
                if last_rejected {
                    h_new = h_new.min(h);
                }
                self.facold = err.max(1e-4);
                self.stats.steps += 1;
                self.build_dense(h, y);
                let t_new = if finishing { t1 } else { t + h };
                if self.y_new.iter().any(|v| !v.is_finite()) {
                    return Err(Error::NonFinite { t: t_new });
                }
                // Events on the accepted step.
                if n_events > 0 {
                    sys.events(t_new, &self.y_new, &mut self.g_new)
                        .map_err(|source| Error::System { t: t_new, source })?;
                    if let Some((index, te)) = self.locate_event(sys, t, h)? {
                        dense(&self.cont, (te - t) / h, y);
                        observer(&StepView {
                            t0: t,
                            t1: te,
                            h,
                            t_start: t,
                            cont: &self.cont,
                        });
                        return Ok(End::Event { index, t: te });
                    }
                    std::mem::swap(&mut self.g_old, &mut self.g_new);
                }
                observer(&StepView {
                    t0: t,
                    t1: t_new,
                    h,
                    t_start: t,
                    cont: &self.cont,
                });
                y.copy_from_slice(&self.y_new);
                // FSAL: the last stage is the derivative at the new point.
                self.k.swap(0, 6);
                t = t_new;
                if finishing {
                    return Ok(End::Reached);
                }
                h = h_new.min(self.settings.max_step);
                last_rejected = false;
            } else {
                self.stats.rejected += 1;
                h /= (fac11 / 0.9).min(5.0);
                last_rejected = true;
            }
        }
    }

    /// The six new stages of one step from (t, y) with step h; k[0] holds f(t, y) on entry.
    fn stage<S: System>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        y: &[f64],
    ) -> Result<(), Error<S::Error>> {
        let n = y.len();
        type Row = (f64, &'static [f64]);
        const ROWS: [Row; 6] = [
            (C2, &[A21]),
            (C3, &[A31, A32]),
            (C4, &[A41, A42, A43]),
            (C5, &[A51, A52, A53, A54]),
            (1.0, &[A61, A62, A63, A64, A65]),
            (1.0, &[A71, 0.0, A73, A74, A75, A76]),
        ];
        for (s, (c, a)) in ROWS.iter().enumerate() {
            for i in 0..n {
                let mut acc = 0.0;
                for (j, aj) in a.iter().enumerate() {
                    acc += aj * self.k[j][i];
                }
                self.y_stage[i] = y[i] + h * acc;
            }
            let ts = t + c * h;
            sys.rhs(ts, &self.y_stage, &mut self.k[s + 1])
                .map_err(|source| Error::System { t: ts, source })?;
            self.stats.rhs_evals += 1;
            if s == 5 {
                // The last stage is evaluated at the 5th-order solution itself.
                self.y_new.copy_from_slice(&self.y_stage);
            }
        }
        Ok(())
    }

    fn build_dense(&mut self, h: f64, y: &[f64]) {
        for i in 0..y.len() {
            let ydiff = self.y_new[i] - y[i];
            let bspl = h * self.k[0][i] - ydiff;
            self.cont[0][i] = y[i];
            self.cont[1][i] = ydiff;
            self.cont[2][i] = bspl;
            self.cont[3][i] = ydiff - h * self.k[6][i] - bspl;
            self.cont[4][i] = h
                * (D1 * self.k[0][i]
                    + D3 * self.k[2][i]
                    + D4 * self.k[3][i]
                    + D5 * self.k[4][i]
                    + D6 * self.k[5][i]
                    + D7 * self.k[6][i]);
        }
    }

    /// The earliest upward zero crossing of any event function inside the step, found by the
    /// Illinois variant of regula falsi on the dense output, to a bracket of a few ulps of t.
    fn locate_event<S: System>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
    ) -> Result<Option<(usize, f64)>, Error<S::Error>> {
        let mut first: Option<(usize, f64)> = None;
        for e in 0..self.g_old.len() {
            let (ga, gb) = (self.g_old[e], self.g_new[e]);
            if !(ga < 0.0 && gb >= 0.0) {
                continue;
            }
            let (mut a, mut b, mut fa, mut fb) = (t, t + h, ga, gb);
            let mut side = 0i32;
            for _ in 0..200 {
                if (b - a).abs() <= 4.0 * f64::EPSILON * b.abs().max(1.0) {
                    break;
                }
                let mut c = (a * fb - b * fa) / (fb - fa);
                if !(c > a && c < b) {
                    c = 0.5 * (a + b);
                }
                dense(&self.cont, (c - t) / h, &mut self.y_tmp);
                sys.events(c, &self.y_tmp, &mut self.g_tmp)
                    .map_err(|source| Error::System { t: c, source })?;
                let fc = self.g_tmp[e];
                if fc >= 0.0 {
                    b = c;
                    fb = fc;
                    if side == 1 {
                        fa *= 0.5;
                    }
                    side = 1;
                } else {
                    a = c;
                    fa = fc;
                    if side == -1 {
                        fb *= 0.5;
                    }
                    side = -1;
                }
                if fc == 0.0 {
                    break;
                }
            }
            if first.is_none_or(|(_, tf)| b < tf) {
                first = Some((e, b));
            }
        }
        Ok(first)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Never;
    impl fmt::Display for Never {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "never")
        }
    }
    impl std::error::Error for Never {}

    /// y'' = -y as a first-order system: y = (cos t, -sin t).
    struct Oscillator {
        threshold: Option<f64>,
    }
    impl System for Oscillator {
        type Error = Never;
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), Never> {
            dy[0] = y[1];
            dy[1] = -y[0];
            Ok(())
        }
        fn event_count(&self) -> usize {
            usize::from(self.threshold.is_some())
        }
        fn events(&mut self, _t: f64, y: &[f64], g: &mut [f64]) -> Result<(), Never> {
            // Fires when cos t falls below the threshold (g = threshold - y0 rises through 0).
            g[0] = self.threshold.unwrap() - y[0];
            Ok(())
        }
    }

    fn settings(rtol: f64) -> Settings {
        Settings {
            rtol,
            atol: vec![rtol; 2],
            max_step: f64::INFINITY,
            max_steps: 1_000_000,
        }
    }

    #[test]
    fn global_error_falls_with_tolerance_at_fifth_order() {
        // Global error of a 5th-order method with tolerance proportional control scales like
        // tol^(5/5) = tol; check it tracks the tolerance and that steps grow like tol^(-1/5).
        let mut errors = Vec::new();
        let mut steps = Vec::new();
        for rtol in [1e-6, 1e-8, 1e-10] {
            let mut sys = Oscillator { threshold: None };
            let mut ig = Dopri5::new(settings(rtol));
            let mut y = [1.0, 0.0];
            ig.integrate(&mut sys, 0.0, 10.0, &mut y, |_| {}).unwrap();
            let err = ((y[0] - 10f64.cos()).powi(2) + (y[1] + 10f64.sin()).powi(2)).sqrt();
            errors.push(err);
            steps.push(ig.stats.steps as f64);
        }
        for w in errors.windows(2) {
            assert!(
                w[1] < w[0] / 20.0,
                "error did not fall with tolerance: {errors:?}"
            );
        }
        assert!(errors[2] < 1e-8, "{errors:?}");
        // 100x tighter tolerance -> about 100^(1/5) = 2.5x more steps.
        for w in steps.windows(2) {
            let ratio = w[1] / w[0];
            assert!(
                (1.8..3.5).contains(&ratio),
                "step ratio {ratio} from {steps:?}"
            );
        }
    }

    #[test]
    fn dense_output_is_fourth_order_inside_a_step() {
        // One forced step of size h from t = 0; the interpolant error at mid-step must fall
        // like h^5 (local error of a 4th-order continuous extension).
        let mut errs = Vec::new();
        for h in [0.2, 0.1, 0.05] {
            let mut sys = Oscillator { threshold: None };
            let mut s = settings(1e-3);
            s.max_step = h;
            s.atol = vec![1e3; 2]; // never reject: we want exactly one step of size h
            let mut ig = Dopri5::new(s);
            let mut y = [1.0, 0.0];
            let mut mid = [0.0; 2];
            ig.integrate(&mut sys, 0.0, h, &mut y, |v| {
                v.interpolate(0.5 * h, &mut mid)
            })
            .unwrap();
            assert_eq!(ig.stats.steps, 1);
            errs.push(
                (mid[0] - (0.5 * h).cos())
                    .abs()
                    .max((mid[1] + (0.5 * h).sin()).abs()),
            );
        }
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(
                order > 4.6,
                "dense output local order {order} from {errs:?}"
            );
        }
    }

    #[test]
    fn event_is_located_to_round_off() {
        let mut sys = Oscillator {
            threshold: Some(0.5),
        };
        let mut ig = Dopri5::new(settings(1e-10));
        let mut y = [1.0, 0.0];
        let end = ig.integrate(&mut sys, 0.0, 3.0, &mut y, |_| {}).unwrap();
        let End::Event { index, t } = end else {
            panic!("no event: {end:?}")
        };
        assert_eq!(index, 0);
        // cos t = 0.5 at t = pi/3; the located state satisfies the event to round-off.
        assert!((t - std::f64::consts::FRAC_PI_3).abs() < 1e-9, "t = {t}");
        assert!((y[0] - 0.5).abs() < 1e-13, "y0 = {}", y[0]);
    }

    #[test]
    fn lands_exactly_on_the_end_time_and_reports_failures() {
        struct Fails;
        #[derive(Debug)]
        struct Boom;
        impl fmt::Display for Boom {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "boom")
            }
        }
        impl std::error::Error for Boom {}
        impl System for Fails {
            type Error = Boom;
            fn dim(&self) -> usize {
                1
            }
            fn rhs(&mut self, t: f64, _y: &[f64], dy: &mut [f64]) -> Result<(), Boom> {
                dy[0] = 1.0;
                if t > 0.5 { Err(Boom) } else { Ok(()) }
            }
        }
        let mut ig = Dopri5::new(Settings {
            rtol: 1e-9,
            atol: vec![1e-9],
            max_step: 0.1,
            max_steps: 1000,
        });
        let mut y = [0.0];
        let mut last = 0.0;
        ig.integrate(&mut Fails, 0.0, 0.3, &mut y, |v| last = v.t1)
            .unwrap();
        assert_eq!(last, 0.3);
        assert!((y[0] - 0.3).abs() < 1e-15);
        let err = ig
            .integrate(&mut Fails, 0.3, 1.0, &mut y, |_| {})
            .unwrap_err();
        assert!(matches!(err, Error::System { .. }), "{err}");
        assert!(err.to_string().contains("boom"));
    }
}
