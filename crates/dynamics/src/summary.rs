//! Per-bladder, per-cycle figures of a trajectory: what `summary.json` reports.

use crate::network::Bladder;
use crate::simulate::Trajectory;
use cuffsim_pneumatics::PA_PER_MMHG;
use serde::{Deserialize, Serialize};

/// Figures of one cycle of one bladder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleFigures {
    /// Cycle number, 1-based.
    pub cycle: u32,
    /// Start of the cycle's inflation, s.
    pub start_s: f64,
    /// Peak gauge pressure in the bladder, Pa.
    pub peak_p_pa: f64,
    /// Peak contact pressure on the skin, Pa.
    pub peak_pc_pa: f64,
    /// Peak contact pressure, mmHg.
    pub peak_pc_mmhg: f64,
    /// Peak inward skin displacement, m.
    pub peak_y_m: f64,
    /// Smallest contact pressure in the cycle, Pa (negative: the bladder would lift off).
    pub min_pc_pa: f64,
    /// Time-mean contact pressure over the hold phase, Pa (trapezoid rule on the samples).
    pub mean_pc_hold_pa: f64,
    /// Time-mean contact pressure over the hold phase, mmHg.
    pub mean_pc_hold_mmhg: f64,
    /// Time from the start of inflation until p first reaches 90 % of this cycle's peak, s.
    pub t90_p_s: f64,
    /// Time from the start of inflation until pc first reaches 90 % of this cycle's peak, s.
    pub t90_pc_s: f64,
    /// Gauge pressure left at the end of the deflation, Pa.
    pub residual_p_end_deflation_pa: f64,
}

/// Figures of one bladder over the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BladderFigures {
    /// Bladder number, 1-based.
    pub bladder: usize,
    /// Peak gauge pressure over the run, Pa.
    pub peak_p_pa: f64,
    /// Peak contact pressure over the run, Pa.
    pub peak_pc_pa: f64,
    /// Peak contact pressure over the run, mmHg.
    pub peak_pc_mmhg: f64,
    /// Peak skin displacement over the run, m.
    pub peak_y_m: f64,
    /// Smallest contact pressure over the run, Pa.
    pub min_pc_pa: f64,
    /// Mean contact pressure over the hold of the last cycle (closest to the periodic steady
    /// state), Pa.
    pub mean_pc_hold_pa: f64,
    /// The same in mmHg.
    pub mean_pc_hold_mmhg: f64,
    /// Time to 90 % of peak p in the last cycle, s.
    pub t90_p_s: f64,
    /// Residual gauge pressure at the end of each deflation, Pa, one per cycle.
    pub residual_p_end_deflation_pa: Vec<f64>,
    /// Every complete cycle's figures (a cycle the run reached the end of).
    pub cycles: Vec<CycleFigures>,
    /// A cycle that `solver.end_time` cut off before its deflation ended: it has no figures
    /// (its peaks and residual would be those of an unfinished cycle). The top-level cycle
    /// figures are then those of the last complete cycle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub incomplete_cycle: Option<IncompleteCycle>,
}

impl BladderFigures {
    /// The single-number figures, by their field names: a sweep's per-bladder metrics
    /// (`b<k>_<name>`), in field order.
    pub const METRIC_NAMES: [&'static str; 8] = [
        "peak_p_pa",
        "peak_pc_pa",
        "peak_pc_mmhg",
        "peak_y_m",
        "min_pc_pa",
        "mean_pc_hold_pa",
        "mean_pc_hold_mmhg",
        "t90_p_s",
    ];
}

/// A cycle the run ended in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IncompleteCycle {
    /// Cycle number, 1-based.
    pub cycle: u32,
    /// Start of the cycle's inflation, s.
    pub start_s: f64,
    /// Where the cycle would have ended, s.
    pub end_s: f64,
    /// Where the run ended, s.
    pub run_end_s: f64,
}

fn max(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(f64::NEG_INFINITY, f64::max)
}

fn min(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(f64::INFINITY, f64::min)
}

/// First time (linearly interpolated between samples) at which `x` reaches `level` inside the
/// index range, or NaN if it never does.
fn first_crossing(t: &[f64], x: &[f64], range: std::ops::Range<usize>, level: f64) -> f64 {
    for i in range {
        if x[i] >= level {
            if i == 0 || x[i - 1] >= level {
                return t[i];
            }
            let f = (level - x[i - 1]) / (x[i] - x[i - 1]);
            return t[i - 1] + f * (t[i] - t[i - 1]);
        }
    }
    f64::NAN
}

/// Index range of samples with time in [a, b] (inclusive, with a tolerance of round-off).
fn window(t: &[f64], a: f64, b: f64) -> std::ops::Range<usize> {
    let tol = 1e-9 * b.abs().max(1.0);
    let lo = t.partition_point(|&x| x < a - tol);
    let hi = t.partition_point(|&x| x <= b + tol);
    lo..hi
}

fn mean_trapezoid(t: &[f64], x: &[f64], r: std::ops::Range<usize>) -> f64 {
    let (lo, hi) = (r.start, r.end);
    if hi <= lo + 1 {
        return if hi > lo { x[lo] } else { f64::NAN };
    }
    let mut acc = 0.0;
    for i in lo + 1..hi {
        acc += 0.5 * (x[i] + x[i - 1]) * (t[i] - t[i - 1]);
    }
    acc / (t[hi - 1] - t[lo])
}

/// The figures of every bladder.
pub fn summarise(bladders: &[Bladder], traj: &Trajectory) -> Vec<BladderFigures> {
    let t = &traj.time_s;
    bladders
        .iter()
        .zip(&traj.bladders)
        .enumerate()
        .map(|(k, (b, s))| {
            let sch = &b.schedule;
            let run_end = t.last().copied().unwrap_or(0.0);
            let tol = 1e-9 * run_end.abs().max(1.0);
            // A cycle is complete when the run reached the end of its deflation.
            let complete = |c: u32| sch.cycle_start_s(c) + sch.period_s() <= run_end + tol;
            let incomplete_cycle =
                (0..sch.cycles)
                    .find(|&c| !complete(c))
                    .map(|c| IncompleteCycle {
                        cycle: c + 1,
                        start_s: sch.cycle_start_s(c),
                        end_s: sch.cycle_start_s(c) + sch.period_s(),
                        run_end_s: run_end,
                    });
            let cycles: Vec<CycleFigures> = (0..sch.cycles)
                .take_while(|&c| complete(c))
                .map(|c| {
                    let start = sch.cycle_start_s(c);
                    let r = window(t, start, start + sch.period_s());
                    let hold = window(t, start + sch.inflate_s, start + sch.inflate_s + sch.hold_s);
                    let peak_p = max(s.p_pa[r.clone()].iter().copied());
                    let peak_pc = max(s.pc_pa[r.clone()].iter().copied());
                    let mean_hold = mean_trapezoid(t, &s.pc_pa, hold);
                    let end_idx = r.end.saturating_sub(1);
                    CycleFigures {
                        cycle: c + 1,
                        start_s: start,
                        peak_p_pa: peak_p,
                        peak_pc_pa: peak_pc,
                        peak_pc_mmhg: peak_pc / PA_PER_MMHG,
                        peak_y_m: max(s.y_m[r.clone()].iter().copied()),
                        min_pc_pa: min(s.pc_pa[r.clone()].iter().copied()),
                        mean_pc_hold_pa: mean_hold,
                        mean_pc_hold_mmhg: mean_hold / PA_PER_MMHG,
                        t90_p_s: first_crossing(t, &s.p_pa, r.clone(), 0.9 * peak_p) - start,
                        t90_pc_s: first_crossing(t, &s.pc_pa, r.clone(), 0.9 * peak_pc) - start,
                        residual_p_end_deflation_pa: s
                            .p_pa
                            .get(end_idx)
                            .copied()
                            .unwrap_or(f64::NAN),
                    }
                })
                .collect();
            let last = cycles.last().cloned();
            BladderFigures {
                bladder: k + 1,
                peak_p_pa: max(s.p_pa.iter().copied()),
                peak_pc_pa: max(s.pc_pa.iter().copied()),
                peak_pc_mmhg: max(s.pc_pa.iter().copied()) / PA_PER_MMHG,
                peak_y_m: max(s.y_m.iter().copied()),
                min_pc_pa: min(s.pc_pa.iter().copied()),
                mean_pc_hold_pa: last.as_ref().map_or(f64::NAN, |c| c.mean_pc_hold_pa),
                mean_pc_hold_mmhg: last.as_ref().map_or(f64::NAN, |c| c.mean_pc_hold_mmhg),
                t90_p_s: last.as_ref().map_or(f64::NAN, |c| c.t90_p_s),
                residual_p_end_deflation_pa: cycles
                    .iter()
                    .map(|c| c.residual_p_end_deflation_pa)
                    .collect(),
                cycles,
                incomplete_cycle,
            }
        })
        .collect()
}
