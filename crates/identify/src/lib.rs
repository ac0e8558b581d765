//! Identification of an orifice's ISO 6358 characteristics from a charge or discharge record of
//! a rigid, known volume (paper Eqs 10-13, docs/model.md section 3).
//!
//! Two estimates, the second started from the first:
//! 1. the paper's conductance-ratio fit: the flow is differentiated from the measured pressure,
//!    `q = V dP/dt / (R T)`, turned into an effective conductance `Ce = |q| / (rho0 P1 K_T)`; C is
//!    the choked plateau of Ce (or given), and (b, m) minimise
//!    `sum [Ce/C - (1 - ((r - b)/(1 - b))^2)^m]^2` over the subsonic points;
//! 2. the output-error fit: the chamber pressure is simulated with the orifice law and (C, b, m,
//!    P0) are adjusted by Levenberg-Marquardt until the simulated P(t) matches the measured P(t)
//!    in least squares. It needs no differentiation of noisy data, so it is not biased by it;
//!    the initial pressure P0 is fitted too, because the first sample is as noisy as any other.
//!
//! The confidence intervals are the linearised ones, `s^2 (J^T J)^-1` with
//! `s^2 = SSR / (N - p)`, at 95 % (1.96 standard errors), valid for white measurement noise.

#![forbid(unsafe_code)]

use cuffsim_ode::{Dopri5, Settings, System};
use cuffsim_pneumatics::{IsoReference, Orifice, orifice::subsonic_shape};
use faer::Mat;
use faer::linalg::solvers::{DenseSolveCore, Solve};
use serde::Serialize;

/// A pressure record of a test, absolute pressures in Pa.
#[derive(Debug, Clone, PartialEq)]
pub struct DischargeRecord {
    /// Sample times, s, increasing.
    pub time_s: Vec<f64>,
    /// Pressure in the test chamber, absolute, Pa.
    pub chamber_pa: Vec<f64>,
    /// Pressure on the other side of the orifice (supply for a charge, downstream for a
    /// discharge), absolute, Pa; `None` means the atmosphere.
    pub other_pa: Option<Vec<f64>>,
}

/// What is known about the test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Setup {
    /// Chamber volume, m^3 (rigid).
    pub volume_m3: f64,
    /// Gas temperature (isothermal test), K.
    pub temperature_k: f64,
    /// Specific gas constant, J/(kg K).
    pub gas_constant_j_kg_k: f64,
    /// Ambient absolute pressure, Pa.
    pub p_atm_pa: f64,
    /// ISO 6358 reference conditions.
    pub reference: IsoReference,
    /// Laminar ratio of the orifice model.
    pub laminar_ratio: f64,
    /// The sonic conductance if known (then only b and m are fitted), m^3/(s Pa).
    pub known_conductance_m3_s_pa: Option<f64>,
}

/// The paper's conductance-ratio estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QuickFit {
    /// C, m^3/(s Pa) (the choked plateau, or the given value).
    pub sonic_conductance_m3_s_pa: f64,
    /// b.
    pub critical_ratio: f64,
    /// m.
    pub subsonic_index: f64,
    /// Choked points used for C (0 when C was given).
    pub choked_points: usize,
    /// Subsonic points used for (b, m).
    pub subsonic_points: usize,
    /// RMS of Ce/C - shape over the subsonic points.
    pub residual_rms: f64,
}

/// One fitted parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// The value.
    pub value: f64,
    /// Its standard error (linearised).
    pub std_error: f64,
    /// Lower end of the 95 % interval.
    pub ci95_low: f64,
    /// Upper end of the 95 % interval.
    pub ci95_high: f64,
}

/// The output-error fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutputErrorFit {
    /// C, m^3/(s Pa) (`std_error` 0 when it was given).
    pub sonic_conductance_m3_s_pa: Estimate,
    /// b.
    pub critical_ratio: Estimate,
    /// m.
    pub subsonic_index: Estimate,
    /// Initial chamber pressure, absolute, Pa.
    pub initial_pressure_pa: Estimate,
    /// RMS of simulated minus measured pressure, Pa.
    pub residual_rms_pa: f64,
    /// Samples used.
    pub points_used: usize,
    /// Levenberg-Marquardt iterations.
    pub iterations: usize,
    /// Why the iteration stopped.
    pub stop_reason: String,
}

/// Both estimates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OrificeFit {
    /// The paper's conductance-ratio estimate (the starting guess).
    pub quick: QuickFit,
    /// The output-error fit (the result).
    pub output_error: OutputErrorFit,
    /// True when choked points (r <= b) were present in the record.
    pub has_choked_points: bool,
}

/// Why a fit failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// The record cannot be used.
    #[error("bad record: {0}")]
    BadRecord(String),
    /// C is not identifiable from this record and was not given.
    #[error(
        "the record has no choked points (pressure ratio below about 0.35), so the sonic conductance C cannot be \
         identified from it: give C (from a choked test or from the orifice geometry)"
    )]
    NoChokedPoints,
    /// The test setup cannot be used (a parameter out of its range).
    #[error("{0}")]
    BadSetup(String),
    /// The simulation of the model failed.
    #[error("simulating the test failed: {0}")]
    Simulation(String),
}

fn kt(setup: &Setup) -> f64 {
    (setup.reference.temperature_k / setup.temperature_k).sqrt()
}

/// The other side's pressure at time t (linear interpolation in the record, or atmosphere).
fn other_at(record: &DischargeRecord, setup: &Setup, t: f64) -> f64 {
    let Some(o) = &record.other_pa else {
        return setup.p_atm_pa;
    };
    let ts = &record.time_s;
    let i = ts.partition_point(|&x| x <= t).clamp(1, ts.len() - 1);
    let f = ((t - ts[i - 1]) / (ts[i] - ts[i - 1])).clamp(0.0, 1.0);
    o[i - 1] + f * (o[i] - o[i - 1])
}

/// Check the record's shape.
pub fn check_record(record: &DischargeRecord) -> Result<(), FitError> {
    let n = record.time_s.len();
    if n < 20 {
        return Err(FitError::BadRecord(format!(
            "{n} samples; at least 20 are needed"
        )));
    }
    if record.chamber_pa.len() != n || record.other_pa.as_ref().is_some_and(|o| o.len() != n) {
        return Err(FitError::BadRecord("columns of different lengths".into()));
    }
    if let Some(i) = record.time_s.windows(2).position(|w| !(w[1] > w[0])) {
        return Err(FitError::BadRecord(format!(
            "time is not strictly increasing at sample {} (t = {})",
            i + 2,
            record.time_s[i + 1]
        )));
    }
    let all = record
        .chamber_pa
        .iter()
        .chain(record.other_pa.iter().flatten());
    if let Some(p) = all.clone().find(|p| !(p.is_finite() && **p > 0.0)) {
        return Err(FitError::BadRecord(format!(
            "absolute pressure {p} Pa is not positive: if the pressure columns are gauge, leave out --absolute (gauge is the default)"
        )));
    }
    Ok(())
}

/// Local linear-regression slope of x(t) over a window of +-w samples.
fn slopes(t: &[f64], x: &[f64], w: usize) -> Vec<f64> {
    let n = t.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(w), (i + w + 1).min(n));
            let m = (b - a) as f64;
            let tm = t[a..b].iter().sum::<f64>() / m;
            let xm = x[a..b].iter().sum::<f64>() / m;
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for j in a..b {
                sxy += (t[j] - tm) * (x[j] - xm);
                sxx += (t[j] - tm) * (t[j] - tm);
            }
            sxy / sxx
        })
        .collect()
}

/// The paper's conductance-ratio estimate (paper Eqs 10-13).
pub fn quick_fit(record: &DischargeRecord, setup: &Setup) -> Result<QuickFit, FitError> {
    setup.check()?;
    check_record(record)?;
    let n = record.time_s.len();
    let w = (n / 200).max(5);
    let dpdt = slopes(&record.time_s, &record.chamber_pa, w);
    let rt = setup.gas_constant_j_kg_k * setup.temperature_k;
    // (r, Ce) per sample.
    let pts: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            let pc = record.chamber_pa[i];
            let po = other_at(record, setup, record.time_s[i]);
            let (up, down) = if pc >= po { (pc, po) } else { (po, pc) };
            let q = setup.volume_m3 * dpdt[i] / rt;
            (
                down / up,
                q.abs() / (setup.reference.density_kg_m3 * up * kt(setup)),
            )
        })
        .collect();
    let (c, choked_points) = match setup.known_conductance_m3_s_pa {
        Some(c) => (c, 0),
        None => {
            let mut ce: Vec<f64> = pts
                .iter()
                .filter(|(r, _)| *r <= 0.35)
                .map(|(_, c)| *c)
                .collect();
            if ce.len() < 10 {
                return Err(FitError::NoChokedPoints);
            }
            ce.sort_by(f64::total_cmp);
            (ce[ce.len() / 2], ce.len())
        }
    };
    let sub: Vec<(f64, f64)> = pts
        .iter()
        .filter(|(r, ce)| *r > 0.0 && *r < 0.995 && *ce / c < 0.999)
        .map(|(r, ce)| (*r, ce / c))
        .collect();
    if sub.len() < 10 {
        return Err(FitError::BadRecord(format!(
            "only {} subsonic points (0 < Ce/C < 1, r < 0.995): the record does not cover the subsonic range",
            sub.len()
        )));
    }
    let residuals = |x: &[f64], out: &mut Vec<f64>| -> Result<(), FitError> {
        out.clear();
        out.extend(
            sub.iter()
                .map(|(r, ratio)| ratio - subsonic_shape(x[0], x[1], *r)),
        );
        Ok(())
    };
    let lm = levenberg_marquardt(&[0.5, 0.5], &bounds_bm(setup.laminar_ratio), residuals, 200)?;
    Ok(QuickFit {
        sonic_conductance_m3_s_pa: c,
        critical_ratio: lm.x[0],
        subsonic_index: lm.x[1],
        choked_points,
        subsonic_points: sub.len(),
        residual_rms: (lm.ssr / sub.len() as f64).sqrt(),
    })
}

/// The critical ratio b is fitted in `(B_MARGIN, r_lam - B_MARGIN)`: it must stay below the
/// laminar ratio, where ISO 6358's subsonic branch hands over to the laminar one.
const B_MARGIN: f64 = 1e-3;

/// The smallest laminar ratio that leaves room for b below it (exclusive).
pub const MIN_LAMINAR_RATIO: f64 = 2.0 * B_MARGIN;

fn bounds_bm(r_lam: f64) -> Vec<(f64, f64)> {
    vec![(B_MARGIN, r_lam.min(0.999) - B_MARGIN), (1e-3, 1.0)]
}

impl Setup {
    /// Refuse a setup the fit cannot use: a laminar ratio outside (0.002, 1) leaves the
    /// critical ratio no interval to be fitted in.
    pub fn check(&self) -> Result<(), FitError> {
        if !(self.laminar_ratio > MIN_LAMINAR_RATIO && self.laminar_ratio < 1.0) {
            return Err(FitError::BadSetup(format!(
                "the laminar ratio must be in ({MIN_LAMINAR_RATIO}, 1), found {}: the critical \
                 ratio b is fitted between {B_MARGIN} and the laminar ratio - {B_MARGIN}",
                self.laminar_ratio
            )));
        }
        Ok(())
    }
}

/// The chamber of a test as an ODE: `dP/dt = (R T / V) q`, q the flow from the other side.
struct Chamber<'a> {
    record: &'a DischargeRecord,
    setup: &'a Setup,
    orifice: Orifice,
}

#[derive(Debug)]
struct Never;
impl std::fmt::Display for Never {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "never")
    }
}
impl std::error::Error for Never {}

impl System for Chamber<'_> {
    type Error = Never;
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), Never> {
        let s = self.setup;
        let po = other_at(self.record, s, t);
        let q = self.orifice.mass_flow(
            &s.reference,
            po,
            s.temperature_k,
            y[0].max(1.0),
            s.temperature_k,
        );
        dy[0] = s.gas_constant_j_kg_k * s.temperature_k / s.volume_m3 * q;
        Ok(())
    }
}

/// Simulated chamber pressure at the record's sample times.
pub fn simulate_record(
    record: &DischargeRecord,
    setup: &Setup,
    orifice: Orifice,
    p0_pa: f64,
) -> Result<Vec<f64>, FitError> {
    let t = &record.time_s;
    let mut sys = Chamber {
        record,
        setup,
        orifice,
    };
    // A measured other-side pressure is piecewise linear: no step may straddle a sample then.
    let max_step = if record.other_pa.is_some() {
        (t[1] - t[0]).max(1e-9)
    } else {
        f64::INFINITY
    };
    let mut ig = Dopri5::new(Settings {
        rtol: 1e-11,
        atol: vec![1e-11 * p0_pa],
        max_step,
        max_steps: 10_000_000,
    });
    let mut out = Vec::with_capacity(t.len());
    out.push(p0_pa);
    let mut y = [p0_pa];
    let mut next = 1;
    let mut buf = [0.0];
    ig.integrate(&mut sys, t[0], t[t.len() - 1], &mut y, |step| {
        while next < t.len() && t[next] <= step.t1 {
            step.interpolate(t[next], &mut buf);
            out.push(buf[0]);
            next += 1;
        }
    })
    .map_err(|e| FitError::Simulation(e.to_string()))?;
    while out.len() < t.len() {
        out.push(y[0]);
    }
    Ok(out)
}

/// Residual function of a least-squares problem: parameters in, residual vector out.
type Residuals<'a> = dyn FnMut(&[f64], &mut Vec<f64>) -> Result<(), FitError> + 'a;

struct LmResult {
    x: Vec<f64>,
    ssr: f64,
    jtj: Mat<f64>,
    iterations: usize,
    stop: String,
}

/// Levenberg-Marquardt with bounds by projection, central-difference Jacobian.
fn levenberg_marquardt(
    x0: &[f64],
    bounds: &[(f64, f64)],
    mut residuals: impl FnMut(&[f64], &mut Vec<f64>) -> Result<(), FitError>,
    max_iter: usize,
) -> Result<LmResult, FitError> {
    let p = x0.len();
    let clamp = |x: &mut [f64]| {
        for (v, (lo, hi)) in x.iter_mut().zip(bounds) {
            *v = v.clamp(*lo, *hi);
        }
    };
    let mut x = x0.to_vec();
    clamp(&mut x);
    let mut r = Vec::new();
    residuals(&x, &mut r)?;
    let ssr_of = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut ssr = ssr_of(&r);
    let mut lambda = 1e-3;
    let (mut rp, mut rm, mut trial) = (Vec::new(), Vec::new(), Vec::new());
    let mut jac = Mat::<f64>::zeros(r.len(), p);
    let mut stop = format!("iteration limit ({max_iter})");
    let mut iterations = 0;
    let build_jac = |x: &[f64],
                     jac: &mut Mat<f64>,
                     rp: &mut Vec<f64>,
                     rm: &mut Vec<f64>,
                     residuals: &mut Residuals<'_>|
     -> Result<(), FitError> {
        for j in 0..p {
            let h = 1e-6 * x[j].abs().max(1e-3);
            let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
            xp[j] += h;
            xm[j] -= h;
            residuals(&xp, rp)?;
            residuals(&xm, rm)?;
            for i in 0..rp.len() {
                jac[(i, j)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        Ok(())
    };
    build_jac(&x, &mut jac, &mut rp, &mut rm, &mut residuals)?;
    for it in 0..max_iter {
        iterations = it + 1;
        let jtj = jac.transpose() * &jac;
        let rv = Mat::from_fn(r.len(), 1, |i, _| r[i]);
        let jtr = jac.transpose() * &rv;
        let mut improved = false;
        for _ in 0..30 {
            let a = Mat::from_fn(p, p, |i, j| {
                jtj[(i, j)]
                    + if i == j {
                        lambda * jtj[(i, i)].max(1e-30)
                    } else {
                        0.0
                    }
            });
            let step = a.partial_piv_lu().solve(&jtr);
            let mut xn: Vec<f64> = (0..p).map(|j| x[j] - step[(j, 0)]).collect();
            clamp(&mut xn);
            residuals(&xn, &mut trial)?;
            let ssr_new = ssr_of(&trial);
            if ssr_new.is_finite() && ssr_new < ssr {
                let rel_step = (0..p)
                    .map(|j| (xn[j] - x[j]).abs() / x[j].abs().max(1e-3))
                    .fold(0.0, f64::max);
                let rel_ssr = (ssr - ssr_new) / ssr.max(f64::MIN_POSITIVE);
                x = xn;
                std::mem::swap(&mut r, &mut trial);
                ssr = ssr_new;
                lambda = (lambda * 0.3).max(1e-12);
                improved = true;
                if rel_ssr < 1e-14 || rel_step < 1e-12 {
                    stop = "converged: relative change below 1e-12".into();
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            stop = "converged: no further decrease of the residual".into();
            break;
        }
        build_jac(&x, &mut jac, &mut rp, &mut rm, &mut residuals)?;
        if stop.starts_with("converged") {
            break;
        }
    }
    let jtj = jac.transpose() * &jac;
    Ok(LmResult {
        x,
        ssr,
        jtj,
        iterations,
        stop,
    })
}

/// Fit C (unless known), b, m and P0 by output error, started from the paper's estimate.
pub fn fit(record: &DischargeRecord, setup: &Setup) -> Result<OrificeFit, FitError> {
    let quick = quick_fit(record, setup)?;
    let c0 = quick.sonic_conductance_m3_s_pa;
    let p0_meas = record.chamber_pa[0];
    let fit_c = setup.known_conductance_m3_s_pa.is_none();
    // Parameters: [b, m, P0 / P0_meas, (C / c0)].
    let mut x0 = vec![quick.critical_ratio, quick.subsonic_index, 1.0];
    let mut bounds = bounds_bm(setup.laminar_ratio);
    bounds.push((0.5, 2.0));
    if fit_c {
        x0.push(1.0);
        bounds.push((1e-3, 1e3));
    }
    let orifice_of = |x: &[f64]| Orifice {
        sonic_conductance_m3_s_pa: if fit_c { c0 * x[3] } else { c0 },
        critical_ratio: x[0],
        subsonic_index: x[1],
        laminar_ratio: setup.laminar_ratio,
    };
    let residuals = |x: &[f64], out: &mut Vec<f64>| -> Result<(), FitError> {
        let sim = simulate_record(record, setup, orifice_of(x), p0_meas * x[2])?;
        out.clear();
        out.extend(sim.iter().zip(&record.chamber_pa).map(|(s, m)| s - m));
        Ok(())
    };
    let lm = levenberg_marquardt(&x0, &bounds, residuals, 100)?;
    let npts = record.time_s.len();
    let np = x0.len();
    let s2 = lm.ssr / (npts - np) as f64;
    let cov = lm.jtj.partial_piv_lu().inverse();
    let est = |j: usize, scale: f64| {
        let value = lm.x[j] * scale;
        let se = (s2 * cov[(j, j)]).max(0.0).sqrt() * scale;
        Estimate {
            value,
            std_error: se,
            ci95_low: value - 1.96 * se,
            ci95_high: value + 1.96 * se,
        }
    };
    let c_est = if fit_c {
        est(3, c0)
    } else {
        Estimate {
            value: c0,
            std_error: 0.0,
            ci95_low: c0,
            ci95_high: c0,
        }
    };
    let b = lm.x[0];
    let has_choked = record.chamber_pa.iter().enumerate().any(|(i, &pc)| {
        let po = other_at(record, setup, record.time_s[i]);
        pc.min(po) / pc.max(po) <= b
    });
    Ok(OrificeFit {
        quick,
        output_error: OutputErrorFit {
            sonic_conductance_m3_s_pa: c_est,
            critical_ratio: est(0, 1.0),
            subsonic_index: est(1, 1.0),
            initial_pressure_pa: est(2, p0_meas),
            residual_rms_pa: (lm.ssr / npts as f64).sqrt(),
            points_used: npts,
            iterations: lm.iterations,
            stop_reason: lm.stop,
        },
        has_choked_points: has_choked,
    })
}
