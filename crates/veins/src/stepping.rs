//! The step-size policy a single vein and a network share: over an interval, a step Newton
//! refuses is halved and the step grows back after easy ones; to rest, steps double until a long
//! one changes nothing. And the network's Newton test ([`newton_converged`]).

use crate::error::VeinError;

/// Step from `t0_s` to `t1_s`: `step(t, end)` tries one step from t to end and gives its Newton
/// iterations. A refused step is halved (down to 1e-6 of the interval, where its error is
/// returned); the step doubles, up to the interval, after one of four iterations or fewer.
/// Returns the steps accepted and refused.
pub(crate) fn over_interval(
    t0_s: f64,
    t1_s: f64,
    step: &mut dyn FnMut(f64, f64) -> Result<usize, VeinError>,
) -> Result<(usize, usize), VeinError> {
    let interval = t1_s - t0_s;
    let (mut accepted, mut rejected) = (0, 0);
    let (mut t, mut dt) = (t0_s, interval);
    while t < t1_s {
        // A remainder under 1e-9 of the interval joins this step: a sliver step of rounding's
        // length would put 1/dt ~ 1e16 into the equations and stall Newton on its round-off.
        let h = if t1_s - t - dt < 1e-9 * interval {
            t1_s - t
        } else {
            dt
        };
        let end = if h == t1_s - t { t1_s } else { t + h };
        match step(t, end) {
            Ok(iterations) => {
                accepted += 1;
                t = end;
                if iterations <= 4 {
                    dt = (2.0 * h).min(interval);
                }
            }
            Err(e) => {
                rejected += 1;
                dt = 0.5 * h;
                if dt < 1e-6 * interval {
                    return Err(e);
                }
            }
        }
    }
    Ok((accepted, rejected))
}

/// Steps to a steady state: `step(dt)` takes one step of dt under constant conditions and gives
/// the largest scaled change it made. From 1 ms the step doubles (up to 1e6 s) after three that
/// converged in a row and halves after a refused one (giving up below 1e-9 s or after 400
/// steps); the state is at rest when a step of 1000 s or more changes nothing beyond ten times
/// `tolerance`. Returns the steps.
pub(crate) fn to_rest(
    tolerance: f64,
    step: &mut dyn FnMut(f64) -> Result<f64, VeinError>,
) -> Result<usize, VeinError> {
    let mut dt_s = 1e-3;
    let mut result = Err(VeinError::NotConverged {
        iterations: 0,
        update: f64::INFINITY,
    });
    // Successes since the last refusal: the step grows again only after three.
    let mut settled = 3;
    for steps in 1..=400 {
        match step(dt_s) {
            Ok(change) => {
                settled += 1;
                if dt_s >= 1e3 && change < 10.0 * tolerance {
                    result = Ok(steps);
                    break;
                }
                if settled >= 3 {
                    dt_s = (2.0 * dt_s).min(1e6);
                }
            }
            Err(e) => {
                result = Err(e);
                settled = 0;
                dt_s *= 0.5;
                if dt_s < 1e-9 {
                    break;
                }
            }
        }
    }
    result
}

/// Whether Newton has converged after an update of scaled size `update` (taken whole, not
/// damped), `previous` the one before it if that too was taken whole: the update is under
/// `tolerance`, or the error it leaves, estimated from the contraction rho = update / previous
/// as rho / (1 - rho) times the update, is (Hairer & Wanner, Solving ODEs II, section IV.8).
/// The second test spares the iteration that would only confirm a quadratic convergence.
pub(crate) fn newton_converged(update: f64, previous: Option<f64>, tolerance: f64) -> bool {
    if update < tolerance {
        return true;
    }
    previous.is_some_and(|p| {
        let rho = update / p;
        rho < 1.0 && rho / (1.0 - rho) * update < tolerance
    })
}
