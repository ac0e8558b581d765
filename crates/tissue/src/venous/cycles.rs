//! The sleeve's cycles and each line's figures in each: the cycles from the bladders'
//! schedules, and from a line's samples its expelled and emptied volumes, velocities, least
//! area and refill time (summary.json's `venous_return`).

use super::lines::VeinLine;
use cuffsim_veins::VeinFlow;
use serde::Serialize;

/// The figures of one line (summary.json `venous_return`): the resting state, then the
/// figures of the last complete cycle of the sleeve at the top level (the periodic steady
/// state's nearest; the first cycle starts from rest and is a transient), then every cycle's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VeinFigures {
    /// The line.
    pub name: String,
    /// Stations (cells) along it.
    pub stations: usize,
    /// Its length, m.
    pub length_m: f64,
    /// Its resting volume, mL.
    pub resting_volume_ml: f64,
    /// Its resting flow towards the heart, mL/s.
    pub resting_flow_ml_s: f64,
    /// The figures of the last complete cycle (of the cut-off cycle when none is complete:
    /// then `incomplete_cycle` says so).
    #[serde(flatten)]
    pub last_cycle: VenousCycleFigures,
    /// Every cycle's figures, the sleeve's cycles as [`sleeve_cycles`] splits the run.
    pub cycles: Vec<VenousCycleFigures>,
    /// The cycle `solver.end_time` cut off before the sleeve's deflation ended, if any: its
    /// figures are in `cycles`, not at the top level (unless no cycle is complete).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub incomplete_cycle: Option<u32>,
    /// Steps of the flow's integrator, halvings included.
    pub steps: usize,
    /// Steps Newton refused, halved.
    pub rejected_steps: usize,
    /// Wall time of the line's flow, s.
    pub wall_s: f64,
}

/// The venous figures of one cycle of the sleeve ([`SleeveCycle`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VenousCycleFigures {
    /// The cycle, 1-based.
    pub cycle: u32,
    /// Its start, s.
    pub start_s: f64,
    /// Its end, s: the next cycle's start, or the run's end for the last.
    pub end_s: f64,
    /// Volume pushed towards the heart beyond the resting flow in the cycle: the integral of
    /// the proximal flow's excess over the resting flow where it exceeds it, mL.
    pub expelled_volume_ml: f64,
    /// The resting volume less the cycle's least volume, mL.
    pub emptied_volume_ml: f64,
    /// Peak blood velocity at the proximal end in the cycle, cm/s.
    pub peak_velocity_cm_s: f64,
    /// Mean blood velocity at the proximal end over the cycle, cm/s.
    pub mean_velocity_cm_s: f64,
    /// When the peak velocity occurs, s.
    pub peak_velocity_time_s: f64,
    /// The least A/A0 of any station at any time of the cycle.
    pub min_area_ratio: f64,
    /// Where it is reached (arc length from the distal end, m): the narrowest station at
    /// `min_area_time_s`.
    pub min_area_at_m: f64,
    /// When the least area is reached, s: the first sample within [`SETTLED`] of the way from
    /// A0 down to it (a collapsed vein under a constant pressure holds its least area for
    /// seconds, and the sample of the very least would be decided by rounding).
    pub min_area_time_s: f64,
    /// Refill time after deflation, s: from the vein leaving the cycle's least volume (rising
    /// past [`SETTLED`] of the way back to the resting volume, after its last visit there) to
    /// 90 % of the resting volume, both crossings interpolated between samples (None: the
    /// vein never fell below 90 % of it in the cycle, or did not regain it before the cycle
    /// ended).
    pub refill_time_s: Option<f64>,
    /// The largest speed index u/c of any station at any recorded sample of the cycle (1:
    /// choked).
    pub max_speed_index: f64,
}

impl VeinFigures {
    /// The figures that describe the flow (not its cost), by their summary.json names, in a
    /// fixed order: a sweep's columns and an optimiser's objectives. A refill time the run did
    /// not reach is NaN.
    pub fn physical_figures(&self) -> impl Iterator<Item = (&'static str, f64)> {
        let c = &self.last_cycle;
        let values = [
            self.resting_volume_ml,
            self.resting_flow_ml_s,
            c.expelled_volume_ml,
            c.emptied_volume_ml,
            c.peak_velocity_cm_s,
            c.mean_velocity_cm_s,
            c.peak_velocity_time_s,
            c.min_area_ratio,
            c.min_area_at_m,
            c.min_area_time_s,
            c.refill_time_s.unwrap_or(f64::NAN),
            c.max_speed_index,
        ];
        Self::FIGURE_NAMES.into_iter().zip(values)
    }

    /// Names of [`VeinFigures::physical_figures`], in its order (the fields' names).
    pub const FIGURE_NAMES: [&'static str; 12] = [
        "resting_volume_ml",
        "resting_flow_ml_s",
        "expelled_volume_ml",
        "emptied_volume_ml",
        "peak_velocity_cm_s",
        "mean_velocity_cm_s",
        "peak_velocity_time_s",
        "min_area_ratio",
        "min_area_at_m",
        "min_area_time_s",
        "refill_time_s",
        "max_speed_index",
    ];
}

/// The fraction of the way from the rest to the least (area, volume) within which a vein counts
/// as having reached its least: 0.1 %, far above rounding and well inside the figures' digits.
pub const SETTLED: f64 = 1e-3;

/// One cycle of the sleeve, as the venous figures split a run: from the start of the cycle's
/// first inflation (of whichever bladder starts first; the run's start for the first cycle)
/// to the next cycle's, the last cycle to the run's end. A cycle is complete when the run
/// reached the end of its last bladder's deflation (the next cycle's start for all but the
/// last: the deflations of a sequential sleeve's proximal bladders then overlap the next
/// cycle's first inflations, and their outflow counts in that cycle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SleeveCycle {
    /// 1-based.
    pub cycle: u32,
    /// Its start, s.
    pub start_s: f64,
    /// Its end, s.
    pub end_s: f64,
    /// The run reached its end.
    pub complete: bool,
}

/// The cycles of `bladders`' schedules over a run sampled at `time_s`.
pub fn sleeve_cycles(bladders: &[cuffsim_dynamics::Bladder], time_s: &[f64]) -> Vec<SleeveCycle> {
    let run_start_s = time_s.first().copied().unwrap_or(0.0);
    let run_end_s = time_s.last().copied().unwrap_or(0.0);
    let tol = 1e-9 * run_end_s.abs().max(1.0);
    let count = (bladders.iter())
        .map(|b| b.schedule.cycles)
        .max()
        .unwrap_or(1);
    let start = |c: u32| {
        (bladders.iter())
            .map(|b| b.schedule.cycle_start_s(c))
            .fold(f64::INFINITY, f64::min)
    };
    let last_end = |c: u32| {
        (bladders.iter())
            .map(|b| b.schedule.cycle_start_s(c) + b.schedule.period_s())
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let mut out = Vec::new();
    for c in 0..count {
        let start_s = if c == 0 { run_start_s } else { start(c) };
        if c > 0 && start_s >= run_end_s - tol {
            break;
        }
        let (end_s, complete) = if c + 1 < count && start(c + 1) < run_end_s - tol {
            (start(c + 1), true)
        } else {
            (run_end_s, run_end_s + tol >= last_end(c))
        };
        out.push(SleeveCycle {
            cycle: c + 1,
            start_s,
            end_s,
            complete,
        });
        if end_s >= run_end_s - tol {
            break;
        }
    }
    out
}

/// A cycle of the sleeve with what the clinical figures read of its schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedCycle {
    /// The cycle as the figures split the run.
    pub cycle: SleeveCycle,
    /// The end of its compression: the latest of its bladders' vent starts, s.
    pub compression_end_s: f64,
    /// Its period: the longest of its bladders' cycles, s (the last cycle's window runs on to
    /// the run's end, past the period of a sequence whose later bladders start late).
    pub period_s: f64,
}

/// The cycles of `bladders`' schedules over a run sampled at `time_s` ([`sleeve_cycles`]),
/// each with its compression's end and its period.
pub fn sleeve_cycles_with_compression(
    bladders: &[cuffsim_dynamics::Bladder],
    time_s: &[f64],
) -> Vec<TimedCycle> {
    (sleeve_cycles(bladders, time_s).into_iter())
        .map(|c| {
            let active = || (bladders.iter()).filter(|b| c.cycle <= b.schedule.cycles);
            let end = active()
                .map(|b| {
                    let s = &b.schedule;
                    s.cycle_start_s(c.cycle - 1) + s.inflate_s + s.hold_s
                })
                .fold(f64::NEG_INFINITY, f64::max);
            let period = active().map(|b| b.schedule.period_s()).fold(0.0, f64::max);
            TimedCycle {
                cycle: c,
                compression_end_s: if end.is_finite() { end } else { c.end_s },
                period_s: if period > 0.0 {
                    period
                } else {
                    c.end_s - c.start_s
                },
            }
        })
        .collect()
}

/// One recorded sample of a line, as the figures read it.
#[derive(Debug, Clone, Copy)]
struct Sample {
    time_s: f64,
    /// Blood velocity at the proximal end, m/s.
    velocity_m_s: f64,
    /// The narrowest station's A/A0 and its arc length, m.
    narrowest: (f64, f64),
    /// The line's volume, m^3.
    volume_m3: f64,
    /// The largest speed index u/c of its stations.
    speed_index: f64,
    /// The volume expelled beyond the resting flow over the interval that ends here, m^3.
    expelled_m3: f64,
}

/// The per-sample record behind [`VeinFigures`]: each cycle's figures are read from the
/// samples inside it.
pub(super) struct Track {
    density_kg_m3: f64,
    resting_volume: f64,
    resting_flow: f64,
    samples: Vec<Sample>,
    /// The expelled volume over the interval ending at the next sample, m^3.
    pending_expelled: f64,
    /// Scratch of [`Track::sample`]: each station's speed index by the tube law's fast pair.
    fast_speeds: Vec<f64>,
}

impl Track {
    pub(super) fn new(density_kg_m3: f64, resting_volume: f64, resting_flow: f64) -> Self {
        Track {
            density_kg_m3,
            resting_volume,
            resting_flow,
            samples: Vec::new(),
            pending_expelled: 0.0,
            fast_speeds: Vec::new(),
        }
    }

    /// The line as `name`, if its last sample had choked (u/c > 1).
    pub(super) fn choked(&self, name: &str) -> Option<super::error::Choked> {
        let last = self.samples.last().filter(|s| s.speed_index > 1.0)?;
        Some(super::error::Choked {
            line: name.to_string(),
            speed_index: last.speed_index,
            area_ratio: last.narrowest.0,
        })
    }

    /// Over an interval of `dt` the proximal end passed `outflow_m3`.
    pub(super) fn interval(&mut self, dt: f64, outflow_m3: f64) {
        self.pending_expelled += (outflow_m3 - self.resting_flow * dt).max(0.0);
    }

    pub(super) fn sample(&mut self, flow: &VeinFlow, state: &cuffsim_veins::State, t: f64) {
        let n = state.cells();
        let law = flow.vein().law;
        let mut narrowest = (f64::INFINITY, 0.0);
        // The speed index max |u| / c, with c from the tube law's powf (as it is reported):
        // first ranked by the fast pair's c (`TubeLaw::transmural_and_slope`, within 2e-15 of
        // it), then computed exactly at the cells within 1e-12 of the fastest, so the figure is
        // bit for bit the exact maximum at a fraction of the powf calls (a sample a step).
        let speed = |i: usize, c: f64| {
            let q = 0.5 * (state.flow_m3_s(i) + state.flow_m3_s(i + 1));
            (q / state.area_m2(i)).abs() / c
        };
        let fast = |i: usize| {
            let a = state.area_m2(i);
            speed(
                i,
                (a / self.density_kg_m3 * law.transmural_and_slope(a).1).sqrt(),
            )
        };
        let mut fast_speeds = std::mem::take(&mut self.fast_speeds);
        fast_speeds.clear();
        let mut fastest = 0.0f64;
        for i in 0..n {
            let ratio = state.area_m2(i) / law.area0_m2;
            if ratio < narrowest.0 {
                narrowest = (ratio, flow.centre_m(i));
            }
            fast_speeds.push(fast(i));
            fastest = fastest.max(fast_speeds[i]);
        }
        let mut speed_index = 0.0f64;
        let near = |&(_, f): &(usize, &f64)| *f >= fastest * (1.0 - 1e-12) || f.is_nan();
        for (i, _) in fast_speeds.iter().enumerate().filter(near) {
            let c = law.wave_speed_m_s(state.area_m2(i), self.density_kg_m3);
            speed_index = speed_index.max(speed(i, c));
        }
        self.fast_speeds = fast_speeds;
        self.samples.push(Sample {
            time_s: t,
            velocity_m_s: state.flow_m3_s(n) / state.area_m2(n - 1),
            narrowest,
            volume_m3: flow.volume_m3(state),
            speed_index,
            expelled_m3: std::mem::take(&mut self.pending_expelled),
        });
    }

    /// The samples of `cycle` (both ends included, with a tolerance of round-off).
    fn window(&self, cycle: &SleeveCycle) -> &[Sample] {
        let tol = 1e-9 * cycle.end_s.abs().max(1.0);
        let lo = (self.samples).partition_point(|s| s.time_s < cycle.start_s - tol);
        let hi = (self.samples).partition_point(|s| s.time_s <= cycle.end_s + tol);
        &self.samples[lo..hi.max(lo)]
    }

    /// The figures of `cycle` from its samples.
    fn cycle_figures(&self, cycle: &SleeveCycle) -> VenousCycleFigures {
        let w = self.window(cycle);
        let first_time_s = w.first().map_or(cycle.start_s, |s| s.time_s);
        // The intervals inside the cycle: those ending at its second sample onwards.
        let expelled: f64 = w.iter().skip(1).fold(0.0, |a, s| a + s.expelled_m3);
        let mut peak_velocity = (f64::NEG_INFINITY, first_time_s);
        let mut velocity_integral = 0.0;
        for (k, s) in w.iter().enumerate() {
            if s.velocity_m_s > peak_velocity.0 {
                peak_velocity = (s.velocity_m_s, s.time_s);
            }
            if k > 0 {
                let p = &w[k - 1];
                velocity_integral +=
                    0.5 * (p.velocity_m_s + s.velocity_m_s) * (s.time_s - p.time_s);
            }
        }
        let duration = w.last().map_or(0.0, |s| s.time_s - first_time_s);
        let (min_area_ratio, min_area_at_m, min_area_time_s) = least_area(w, first_time_s);
        let (least_volume, refill) = least_volume_and_refill(w, self.resting_volume);
        VenousCycleFigures {
            cycle: cycle.cycle,
            start_s: cycle.start_s,
            end_s: cycle.end_s,
            expelled_volume_ml: expelled * 1e6,
            emptied_volume_ml: (self.resting_volume - least_volume) * 1e6,
            peak_velocity_cm_s: peak_velocity.0 * 100.0,
            peak_velocity_time_s: peak_velocity.1,
            mean_velocity_cm_s: if duration > 0.0 {
                velocity_integral / duration * 100.0
            } else {
                peak_velocity.0 * 100.0
            },
            min_area_ratio,
            min_area_at_m,
            min_area_time_s,
            refill_time_s: refill,
            max_speed_index: w.iter().fold(0.0, |m, s| m.max(s.speed_index)),
        }
    }

    pub(super) fn figures(
        &self,
        line: &VeinLine,
        cycles: &[SleeveCycle],
        steps: usize,
        rejected: usize,
        wall_s: f64,
    ) -> VeinFigures {
        let whole = [SleeveCycle {
            cycle: 1,
            start_s: self.samples.first().map_or(0.0, |s| s.time_s),
            end_s: self.samples.last().map_or(0.0, |s| s.time_s),
            complete: false,
        }];
        let cycles = if cycles.is_empty() {
            &whole[..]
        } else {
            cycles
        };
        let per_cycle: Vec<VenousCycleFigures> =
            cycles.iter().map(|c| self.cycle_figures(c)).collect();
        let last = (cycles.iter().zip(&per_cycle))
            .rfind(|(c, _)| c.complete)
            .map_or(&per_cycle[0], |(_, f)| f);
        VeinFigures {
            name: line.name.clone(),
            stations: line.stations_m.len(),
            length_m: line.vein.length_m,
            resting_volume_ml: self.resting_volume * 1e6,
            resting_flow_ml_s: self.resting_flow * 1e6,
            last_cycle: last.clone(),
            incomplete_cycle: cycles.iter().find(|c| !c.complete).map(|c| c.cycle),
            cycles: per_cycle,
            steps,
            rejected_steps: rejected,
            wall_s,
        }
    }
}

/// The least A/A0 of samples `w`, where and when it is reached
/// ([`VenousCycleFigures::min_area_time_s`]); at `first_time_s` when there are none.
fn least_area(w: &[Sample], first_time_s: f64) -> (f64, f64, f64) {
    let least = w.iter().fold(f64::INFINITY, |m, s| m.min(s.narrowest.0));
    let settled = least + SETTLED * (1.0 - least).max(0.0);
    (w.iter())
        .find(|s| s.narrowest.0 <= settled)
        .map_or((least, 0.0, first_time_s), |s| {
            (least, s.narrowest.1, s.time_s)
        })
}

/// The least volume of samples `w`, m^3, and the refill time to 90 % of `rest`
/// ([`VenousCycleFigures::refill_time_s`]).
fn least_volume_and_refill(w: &[Sample], rest: f64) -> (f64, Option<f64>) {
    let least = w.iter().fold(rest, |m, s| m.min(s.volume_m3));
    let full = 0.9 * rest;
    if least >= full {
        return (least, None);
    }
    let settled = least + SETTLED * (rest - least);
    // The time volume `level` is crossed between samples k - 1 and k.
    let crossing = |k: usize, level: f64| {
        let (a, b) = (&w[k - 1], &w[k]);
        let (v0, v1) = (a.volume_m3, b.volume_m3);
        a.time_s + (b.time_s - a.time_s) * ((level - v0) / (v1 - v0)).clamp(0.0, 1.0)
    };
    let Some(last_low) = w.iter().rposition(|s| s.volume_m3 <= settled) else {
        return (least, None);
    };
    let refill = (last_low + 1..w.len())
        .find(|&k| w[k].volume_m3 >= full)
        .map(|k| crossing(k, full) - crossing(last_low + 1, settled));
    (least, refill)
}

#[cfg(test)]
mod tests {
    use super::{
        SETTLED, Sample, SleeveCycle, Track, VeinFigures, VenousCycleFigures,
        least_volume_and_refill,
    };
    use crate::venous::lines::VeinLine;
    use cuffsim_veins::{Inlet, Outlet, TubeLaw, ValveLaw, Vein};

    /// A straight 0.3 m line of 10 stations (the figures read its name, stations and length).
    fn a_line() -> VeinLine {
        let stations_m: Vec<[f64; 3]> = (0..10)
            .map(|i| [0.0, 0.0, 0.015 + 0.03 * i as f64])
            .collect();
        VeinLine {
            name: "deep".into(),
            points_m: vec![[0.0; 3], [0.0, 0.0, 0.3]],
            stations_m,
            vein: Vein {
                length_m: 0.3,
                law: TubeLaw::shapiro(4e-3, 500.0),
                valves_m: Vec::new(),
                valve: ValveLaw {
                    open_resistance_pa_s_m3: 1e6,
                    leak_conductance_m3_s_pa: 1e-12,
                },
                incline: 0.0,
                inlet: Inlet::Flow { flow_m3_s: 0.0 },
                outlet: Outlet {
                    pressure_pa: 1000.0,
                    resistance_pa_s_m3: 1e6,
                },
            },
            outside_tissue: false,
        }
    }

    /// The sampled speed index is the exact max |u| / c over the stations (c from
    /// `TubeLaw::wave_speed_m_s`), bit for bit, on states from collapsed to distended with
    /// flows either way, ties between stations included.
    #[test]
    fn the_speed_index_is_the_exact_maximum() {
        let line = a_line();
        let flow = cuffsim_veins::VeinFlow::try_new(
            line.vein.clone(),
            cuffsim_veins::Blood::default(),
            10,
            cuffsim_veins::Settings::default(),
        )
        .unwrap();
        let law = line.vein.law;
        let density = cuffsim_veins::Blood::default().density_kg_m3;
        let mut track = Track::new(density, 0.0, 0.0);
        for case in 0..200 {
            let areas: Vec<f64> = (0..10)
                .map(|i| law.area0_m2 * (0.05 + 1.5 * (((case * 31 + i * 17) % 97) as f64 / 97.0)))
                .collect();
            let flows: Vec<f64> = (0..=10)
                .map(|f| match case % 3 {
                    // Equal speeds at every station: a tie.
                    0 => 1e-6,
                    _ => 1e-6 * ((((case * 13 + f * 7) % 23) as f64) - 11.0),
                })
                .collect();
            let areas = if case % 3 == 0 {
                vec![law.area0_m2; 10]
            } else {
                areas
            };
            let state = flow.state(&areas, &flows).unwrap();
            track.sample(&flow, &state, case as f64);
            let exact = (0..10).fold(0.0f64, |m, i| {
                let (a, q) = (areas[i], 0.5 * (flows[i] + flows[i + 1]));
                m.max((q / a).abs() / law.wave_speed_m_s(a, density))
            });
            let sampled = track.samples.last().unwrap().speed_index;
            assert_eq!(sampled.to_bits(), exact.to_bits(), "case {case}");
        }
    }

    /// A sample at `t` of volume `v` (the other figures at rest).
    fn at(t: f64, v: f64) -> Sample {
        Sample {
            time_s: t,
            velocity_m_s: 0.0,
            narrowest: (1.0, 0.0),
            volume_m3: v,
            speed_index: 0.0,
            expelled_m3: 0.0,
        }
    }

    /// A volume record (t, V) sampled every 10 ms: rest 10 until 1 s, falling linearly to 1 at
    /// 3 s, a plateau at 1 (with rounding-sized wobbles) to 8 s, rising linearly to 10 at 12 s.
    fn emptied_and_refilled(wobble: f64) -> Vec<Sample> {
        (0..=1500)
            .map(|k| {
                let t = k as f64 * 0.01;
                let v = if t < 1.0 {
                    10.0
                } else if t < 3.0 {
                    10.0 - 4.5 * (t - 1.0)
                } else if t < 8.0 {
                    1.0 + wobble * ((k * 7919) % 13) as f64
                } else {
                    (1.0 + 2.25 * (t - 8.0)).min(10.0)
                };
                at(t, v)
            })
            .collect()
    }

    /// The refill time runs from leaving the plateau to 90 % of rest, by hand: the rise
    /// (2.25 per s from 1 at 8 s) passes 1 + SETTLED * 9 at 8 + 0.004 s and 9 at 8 + 8/2.25 s;
    /// rounding-sized wobbles on the plateau move it by no more than they should (a figure
    /// counted from the sample of the very least would move by seconds).
    #[test]
    fn the_refill_time_runs_from_leaving_the_least_volume() {
        let by_hand = 8.0 / 2.25 - SETTLED * 9.0 / 2.25;
        let (least, refill) = least_volume_and_refill(&emptied_and_refilled(0.0), 10.0);
        assert_eq!(least, 1.0);
        let refill = refill.unwrap();
        // 4.4e-16 measured (one rounding of 3.55 s), held to 2e-15; the wobbled record 0.
        assert!((refill - by_hand).abs() < 2e-15, "{refill} vs {by_hand}");
        let (_, wobbled) = least_volume_and_refill(&emptied_and_refilled(1e-12), 10.0);
        assert!(
            (wobbled.unwrap() - refill).abs() < 2e-15,
            "{wobbled:?} vs {refill}"
        );
        // A record that ends before 90 % has no refill time.
        let short = &emptied_and_refilled(0.0)[..1000];
        assert_eq!(least_volume_and_refill(short, 10.0).1, None);
    }

    /// Each cycle's figures come from its own samples: a record whose proximal flow expels
    /// 1 mL in each of two cycles (0-10 s, 10-20 s) and peaks at 12 s gives 1 mL per cycle
    /// (not the run's 2 mL) and the second cycle's peak at the top level.
    #[test]
    fn each_cycles_figures_come_from_its_samples() {
        let mut track = Track::new(1050.0, 10e-6, 0.0);
        track.samples = (0..=200)
            .map(|k| {
                let t = k as f64 * 0.1;
                Sample {
                    velocity_m_s: if k == 120 {
                        0.5
                    } else if k == 30 {
                        0.4
                    } else {
                        0.1
                    },
                    // 1 mL over the 100 intervals of each cycle.
                    expelled_m3: if k == 0 { 0.0 } else { 1e-8 },
                    ..at(t, 10e-6)
                }
            })
            .collect();
        let cycles = [
            SleeveCycle {
                cycle: 1,
                start_s: 0.0,
                end_s: 10.0,
                complete: true,
            },
            SleeveCycle {
                cycle: 2,
                start_s: 10.0,
                end_s: 20.0,
                complete: true,
            },
        ];
        let line = a_line();
        let f = track.figures(&line, &cycles, 0, 0, 0.0);
        assert_eq!(f.cycles.len(), 2);
        for c in &f.cycles {
            assert!((c.expelled_volume_ml - 1.0).abs() < 1e-12, "{c:?}");
        }
        assert_eq!(f.last_cycle, f.cycles[1]);
        assert_eq!(f.cycles[0].peak_velocity_time_s, 3.0);
        assert_eq!(f.last_cycle.peak_velocity_time_s, 12.0);
        assert_eq!(f.incomplete_cycle, None);
    }

    /// `FIGURE_NAMES` are the summary.json names of the values `physical_figures` gives, each
    /// with its own value (distinct values, so a swapped pair shows).
    #[test]
    fn the_named_figures_are_the_summary_fields() {
        let cycle = VenousCycleFigures {
            cycle: 1,
            start_s: 0.0,
            end_s: 1.0,
            expelled_volume_ml: 3.0,
            emptied_volume_ml: 4.0,
            peak_velocity_cm_s: 5.0,
            mean_velocity_cm_s: 6.0,
            peak_velocity_time_s: 7.0,
            min_area_ratio: 8.0,
            min_area_at_m: 9.0,
            min_area_time_s: 10.0,
            refill_time_s: Some(11.0),
            max_speed_index: 12.0,
        };
        let f = VeinFigures {
            name: "deep".into(),
            stations: 100,
            length_m: 0.2,
            resting_volume_ml: 1.0,
            resting_flow_ml_s: 2.0,
            last_cycle: cycle.clone(),
            cycles: vec![cycle.clone()],
            incomplete_cycle: None,
            steps: 13,
            rejected_steps: 14,
            wall_s: 15.0,
        };
        let json = serde_json::to_value(&f).unwrap();
        let figures: Vec<(&str, f64)> = f.physical_figures().collect();
        assert_eq!(figures.len(), VeinFigures::FIGURE_NAMES.len());
        for (name, value) in figures {
            assert_eq!(json[name].as_f64(), Some(value), "{name}");
        }
        let none = VeinFigures {
            last_cycle: VenousCycleFigures {
                refill_time_s: None,
                ..cycle
            },
            ..f
        };
        assert!(
            none.physical_figures()
                .any(|(n, v)| n == "refill_time_s" && v.is_nan())
        );
    }
}
