//! The figures a clinician measures a sleeve by, of the whole vein network (summary.json's
//! `venous_clinical`, docs/model.md section 9): the volume it expels to the central veins per
//! compression and per hour, the velocity a Doppler probe sees at the measured line's proximal
//! end (the popliteal or femoral vein) against its resting value, the refill time, and the
//! calf veins' ejection fraction.
//!
//! Definitions, each as the measurement it stands for:
//! - expelled volume: the network's outflow (every free proximal end) above its resting flow,
//!   integrated where it exceeds it, over a cycle of the sleeve (duplex volume flow, Kakkos
//!   et al. 2005; Comerota et al. in PMID 16355089);
//! - per hour: the cycle's expelled volume times the cycles an hour at its period;
//! - compression volume: the same outflow over the compression (the cycle's start to its
//!   compression's end), its resting flow included: the "volume of blood expelled ... during
//!   compression" PMID 16355089 calculated from the common femoral vein's volume flow, and per
//!   hour at the cycle's period;
//! - refill time: from the end of the cycle's compression (its last bladder venting) until the
//!   measured line's velocity is back within 10 % of its resting value and stays there
//!   (PMID 16355089 read refill "from velocity recordings of the common femoral vein");
//!   `volume_refill_time_s` the same on the blood volume of the veins inside the tissue
//!   (plethysmography's, which sees the limb under the sensor);
//! - ejection fraction: that volume's emptying over its resting value (air plethysmography's
//!   EF). Lines `outside_tissue` (the thigh above a calf model) carry blood out but are not
//!   counted in the volume.

use super::cycles::{SleeveCycle, TimedCycle};
use cuffsim_veins::State;
use serde::Serialize;

/// The band around the resting value within which a refill counts as complete: 10 %.
pub const REFILL_BAND: f64 = 0.1;

/// The network's record at every sample of the run.
#[derive(Debug, Clone, Default)]
pub struct NetworkTrace {
    /// Sample times, s.
    pub time_s: Vec<f64>,
    /// Blood volume of the veins inside the tissue and the sinuses, m^3.
    pub volume_m3: Vec<f64>,
    /// Volume out of the network's free proximal ends over the interval ending at the sample
    /// (0 at the first), m^3.
    pub outflow_m3: Vec<f64>,
    /// The measured line's proximal velocity, m/s.
    pub velocity_m_s: Vec<f64>,
    /// The blood volume a sensing bladder's footprint sees ([`SenseWeights`]), m^3: empty
    /// when no bladder senses.
    pub sensed_m3: Vec<f64>,
}

/// What a bladder's footprint sees of the veins' blood: the share of a volume a vein gains at
/// each cell (and each sinus) that pushes the skin out under the footprint, by reciprocity the
/// mean tissue pressure there per pascal on the footprint (docs/model.md section 9).
#[derive(Debug, Clone, PartialEq)]
pub struct SenseWeights {
    /// Per line, per cell (0 on a line outside the tissue).
    pub lines: Vec<Vec<f64>>,
    /// Per node (0 at a junction).
    pub nodes: Vec<f64>,
}

impl SenseWeights {
    /// The volume the footprint sees of one line in `state`, m^3: sum of m_i A_i dx.
    pub(crate) fn line_m3(
        &self,
        line: usize,
        flow: &cuffsim_veins::VeinFlow,
        state: &State,
    ) -> f64 {
        let dx = flow.dx_m();
        (self.lines[line].iter().enumerate())
            .map(|(i, m)| m * state.area_m2(i) * dx)
            .sum()
    }
}

/// The clinical figures of the network, summary.json's `venous_clinical`: the resting state,
/// the last complete cycle's figures at the top level, every cycle's in `cycles`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClinicalFigures {
    /// The line whose proximal velocity is read.
    pub measured_line: String,
    /// Resting blood volume of the veins inside the tissue and the sinuses (the calf's), mL.
    pub resting_volume_ml: f64,
    /// Resting outflow to the central veins, mL/s.
    pub resting_outflow_ml_s: f64,
    /// Resting velocity at the measured line's proximal end, cm/s.
    pub resting_velocity_cm_s: f64,
    /// The last complete cycle's figures (the cut-off one's when none is complete).
    #[serde(flatten)]
    pub last_cycle: ClinicalCycle,
    /// Every cycle's figures.
    pub cycles: Vec<ClinicalCycle>,
}

/// One cycle's clinical figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClinicalCycle {
    /// The cycle, 1-based.
    pub cycle: u32,
    /// Its start and end, s.
    pub start_s: f64,
    /// Its end, s.
    pub end_s: f64,
    /// The end of its compression (the last bladder starts to vent), s.
    pub compression_end_s: f64,
    /// Volume expelled to the central veins above the resting flow, mL.
    pub expelled_volume_ml: f64,
    /// The same at this cycle's period, repeated for an hour, mL/h.
    pub expelled_per_hour_ml: f64,
    /// Volume to the central veins over the compression, the resting flow included, mL.
    pub compression_volume_ml: f64,
    /// The same at this cycle's period, repeated for an hour, mL/h.
    pub compression_volume_per_hour_ml: f64,
    /// Peak velocity at the measured line's proximal end, cm/s.
    pub peak_velocity_cm_s: f64,
    /// Its ratio to the resting velocity.
    pub peak_velocity_ratio: f64,
    /// Mean velocity there over the compression (cycle start to compression end), cm/s.
    pub mean_velocity_cm_s: f64,
    /// Its ratio to the resting velocity.
    pub mean_velocity_ratio: f64,
    /// The resting volume less the cycle's least volume, mL.
    pub emptied_volume_ml: f64,
    /// Emptied over resting volume.
    pub ejection_fraction: f64,
    /// From the compression's end until the velocity is back within 10 % of rest, s (None:
    /// not back before the cycle ended).
    pub refill_time_s: Option<f64>,
    /// From the compression's end until the calf veins' volume is back within 10 % of rest, s.
    pub volume_refill_time_s: Option<f64>,
}

impl ClinicalFigures {
    /// Names of [`ClinicalFigures::figures`], in its order (summary.json's names).
    pub const FIGURE_NAMES: [&'static str; 15] = [
        "resting_volume_ml",
        "resting_outflow_ml_s",
        "resting_velocity_cm_s",
        "expelled_volume_ml",
        "expelled_per_hour_ml",
        "peak_velocity_cm_s",
        "peak_velocity_ratio",
        "mean_velocity_cm_s",
        "mean_velocity_ratio",
        "emptied_volume_ml",
        "ejection_fraction",
        "refill_time_s",
        "volume_refill_time_s",
        "compression_volume_ml",
        "compression_volume_per_hour_ml",
    ];

    /// The last complete cycle's figures in a line, as the run's report and the recording's
    /// summary print them.
    pub fn describe(&self) -> String {
        let l = &self.last_cycle;
        let refill = |t: Option<f64>| t.map_or("-".to_string(), |t| format!("{t:.1} s"));
        format!(
            "(cycle {}): expelled {:.1} mL ({:.0} mL/h) above rest, {:.1} mL in all over the compression; ejection fraction {:.2}; at `{}`: peak {:.1} cm/s ({:.2}x rest), mean {:.1} cm/s over the compression; refill {} (velocity), {} (volume)",
            l.cycle,
            l.expelled_volume_ml,
            l.expelled_per_hour_ml,
            l.compression_volume_ml,
            l.ejection_fraction,
            self.measured_line,
            l.peak_velocity_cm_s,
            l.peak_velocity_ratio,
            l.mean_velocity_cm_s,
            refill(l.refill_time_s),
            refill(l.volume_refill_time_s),
        )
    }

    /// The figures by their summary.json names (the last complete cycle's), in a fixed order:
    /// a sweep's columns and an optimiser's objectives. A refill the run did not reach is NaN.
    pub fn figures(&self) -> impl Iterator<Item = (&'static str, f64)> {
        let c = &self.last_cycle;
        let values = [
            self.resting_volume_ml,
            self.resting_outflow_ml_s,
            self.resting_velocity_cm_s,
            c.expelled_volume_ml,
            c.expelled_per_hour_ml,
            c.peak_velocity_cm_s,
            c.peak_velocity_ratio,
            c.mean_velocity_cm_s,
            c.mean_velocity_ratio,
            c.emptied_volume_ml,
            c.ejection_fraction,
            c.refill_time_s.unwrap_or(f64::NAN),
            c.volume_refill_time_s.unwrap_or(f64::NAN),
            c.compression_volume_ml,
            c.compression_volume_per_hour_ml,
        ];
        Self::FIGURE_NAMES.into_iter().zip(values)
    }
}

/// The clinical figures of `trace` over `cycles`, with each cycle's compression end, the
/// resting outflow (m^3/s) and the measured line's name.
pub fn clinical_figures(
    trace: &NetworkTrace,
    cycles: &[TimedCycle],
    resting_outflow_m3_s: f64,
    measured_line: &str,
) -> ClinicalFigures {
    let rest_volume = trace.volume_m3.first().copied().unwrap_or(0.0);
    let rest_velocity = trace.velocity_m_s.first().copied().unwrap_or(0.0);
    let per_cycle: Vec<ClinicalCycle> = (cycles.iter())
        .map(|c| cycle_figures(trace, c, resting_outflow_m3_s))
        .collect();
    let last = (cycles.iter().zip(&per_cycle))
        .rfind(|(c, _)| c.cycle.complete)
        .map(|(_, f)| f)
        .or(per_cycle.first())
        .cloned()
        .unwrap_or_else(|| cycle_figures(trace, &whole_run(trace), resting_outflow_m3_s));
    ClinicalFigures {
        measured_line: measured_line.to_string(),
        resting_volume_ml: rest_volume * 1e6,
        resting_outflow_ml_s: resting_outflow_m3_s * 1e6,
        resting_velocity_cm_s: rest_velocity * 100.0,
        last_cycle: last,
        cycles: per_cycle,
    }
}

/// The run as one cycle (a run with no cycle of the sleeve).
fn whole_run(trace: &NetworkTrace) -> TimedCycle {
    let (start_s, end_s) = (
        trace.time_s.first().copied().unwrap_or(0.0),
        trace.time_s.last().copied().unwrap_or(0.0),
    );
    TimedCycle {
        cycle: SleeveCycle {
            cycle: 1,
            start_s,
            end_s,
            complete: false,
        },
        compression_end_s: start_s,
        period_s: end_s - start_s,
    }
}

/// The samples of `cycle`, as a range (both ends included, with round-off's tolerance).
fn window(trace: &NetworkTrace, cycle: &SleeveCycle) -> std::ops::Range<usize> {
    let tol = 1e-9 * cycle.end_s.abs().max(1.0);
    let lo = (trace.time_s).partition_point(|&t| t < cycle.start_s - tol);
    let hi = (trace.time_s).partition_point(|&t| t <= cycle.end_s + tol);
    lo..hi.max(lo)
}

fn cycle_figures(
    trace: &NetworkTrace,
    timed: &TimedCycle,
    resting_outflow_m3_s: f64,
) -> ClinicalCycle {
    let (cycle, compression_end_s) = (&timed.cycle, timed.compression_end_s);
    let w = window(trace, cycle);
    let t = &trace.time_s[w.clone()];
    let u = &trace.velocity_m_s[w.clone()];
    let v = &trace.volume_m3[w.clone()];
    let rest_volume = trace.volume_m3.first().copied().unwrap_or(0.0);
    let rest_velocity = trace.velocity_m_s.first().copied().unwrap_or(0.0);
    let (mut expelled, mut compression_volume) = (0.0, 0.0);
    for k in w.start + 1..w.end {
        let dt = trace.time_s[k] - trace.time_s[k - 1];
        expelled += (trace.outflow_m3[k] - resting_outflow_m3_s * dt).max(0.0);
        if trace.time_s[k] <= compression_end_s + 1e-12 {
            compression_volume += trace.outflow_m3[k];
        }
    }
    let period_s = timed.period_s;
    let per_hour = |v_m3: f64| {
        if period_s > 0.0 {
            v_m3 * 1e6 * 3600.0 / period_s
        } else {
            0.0
        }
    };
    let peak = u.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // The mean over the compression: trapezoids over the samples up to its end.
    let (mut integral, mut span) = (0.0, 0.0);
    for k in 1..t.len() {
        if t[k] > compression_end_s + 1e-12 {
            break;
        }
        integral += 0.5 * (u[k] + u[k - 1]) * (t[k] - t[k - 1]);
        span += t[k] - t[k - 1];
    }
    let mean = if span > 0.0 { integral / span } else { peak };
    let least = v.iter().copied().fold(rest_volume, f64::min);
    let ratio = |x: f64| {
        if rest_velocity > 0.0 {
            x / rest_velocity
        } else {
            f64::NAN
        }
    };
    ClinicalCycle {
        cycle: cycle.cycle,
        start_s: cycle.start_s,
        end_s: cycle.end_s,
        compression_end_s,
        expelled_volume_ml: expelled * 1e6,
        expelled_per_hour_ml: per_hour(expelled),
        compression_volume_ml: compression_volume * 1e6,
        compression_volume_per_hour_ml: per_hour(compression_volume),
        peak_velocity_cm_s: peak * 100.0,
        peak_velocity_ratio: ratio(peak),
        mean_velocity_cm_s: mean * 100.0,
        mean_velocity_ratio: ratio(mean),
        emptied_volume_ml: (rest_volume - least) * 1e6,
        ejection_fraction: if rest_volume > 0.0 {
            (rest_volume - least) / rest_volume
        } else {
            0.0
        },
        refill_time_s: back_to_rest(t, u, rest_velocity, compression_end_s),
        volume_refill_time_s: back_to_rest(t, v, rest_volume, compression_end_s),
    }
}

/// The time from `from_s` until `x` is back within [`REFILL_BAND`] of `rest` and stays there
/// to the last sample, the crossing interpolated between samples: 0 if it never left the band
/// after `from_s`, None if it is outside at the last sample.
pub fn back_to_rest(t: &[f64], x: &[f64], rest: f64, from_s: f64) -> Option<f64> {
    let band = REFILL_BAND * rest.abs();
    let outside = |k: usize| (x[k] - rest).abs() > band;
    let first = t.partition_point(|&s| s < from_s - 1e-12);
    if first >= t.len() {
        return None;
    }
    let Some(last_out) = (first..t.len()).rev().find(|&k| outside(k)) else {
        return Some(0.0);
    };
    if last_out + 1 >= t.len() {
        return None;
    }
    // Where x enters the band between samples last_out and last_out + 1.
    let (k0, k1) = (last_out, last_out + 1);
    let edge = if x[k0] > rest {
        rest + band
    } else {
        rest - band
    };
    let w = ((edge - x[k0]) / (x[k1] - x[k0])).clamp(0.0, 1.0);
    Some((t[k0] + w * (t[k1] - t[k0]) - from_s).max(0.0))
}

impl NetworkTrace {
    /// A sample at `t`: the volume, the outflow over the interval ending here, and the
    /// proximal velocity of `state` (the measured line's).
    pub(crate) fn push(&mut self, t: f64, volume_m3: f64, outflow_m3: f64, state: &State) {
        let n = state.cells();
        self.time_s.push(t);
        self.volume_m3.push(volume_m3);
        self.outflow_m3.push(outflow_m3);
        self.velocity_m_s
            .push(state.flow_m3_s(n) / state.area_m2(n - 1));
    }
}

#[cfg(test)]
mod tests {
    use super::{NetworkTrace, back_to_rest, clinical_figures};
    use crate::venous::cycles::{SleeveCycle, TimedCycle};

    /// A record by hand: rest 10 until 1 s, falling linearly to 4 at 4 s, held to 6 s, rising
    /// linearly back to 10 at 18 s. Compression ends at 6 s; the band's edge 9 is crossed at
    /// 6 + 5/6 x 12 = 16 s, so the refill time is 10 s.
    #[test]
    fn the_refill_is_timed_from_the_compressions_end_to_the_band() {
        let t: Vec<f64> = (0..=300).map(|k| k as f64 * 0.1).collect();
        let x: Vec<f64> = (t.iter())
            .map(|&s| {
                if s < 1.0 {
                    10.0
                } else if s < 4.0 {
                    10.0 - 2.0 * (s - 1.0)
                } else if s < 6.0 {
                    4.0
                } else {
                    (4.0 + 0.5 * (s - 6.0)).min(10.0)
                }
            })
            .collect();
        let r = back_to_rest(&t, &x, 10.0, 6.0).unwrap();
        // 1.8e-15 measured (the sample times' rounding), held to 1e-13.
        assert!((r - 10.0).abs() < 1e-13, "{r}");
        // Cut before the band: no refill.
        assert_eq!(back_to_rest(&t[..150], &x[..150], 10.0, 6.0), None);
        // Never out of the band after the compression: 0.
        assert_eq!(back_to_rest(&t, &vec![10.0; t.len()], 10.0, 6.0), Some(0.0));
    }

    /// The expelled volume is the outflow above the resting flow, per cycle, and per hour at
    /// the cycle's length: a trace of 1 mL/s at rest that passes 5 mL more in each 30 s cycle
    /// expels 5 mL a cycle and 600 mL an hour; the compression volume is all the outflow over
    /// the compression; the ejection fraction is the emptied share.
    #[test]
    fn the_expelled_volume_is_the_outflow_above_rest() {
        let dt = 0.1;
        let n = 601;
        let mut trace = NetworkTrace::default();
        for k in 0..n {
            let t = k as f64 * dt;
            let phase = t % 30.0;
            trace.time_s.push(t);
            // 5 mL extra between 1 s and 2 s of each cycle.
            let extra = if k > 0 && phase > 1.0 + 1e-9 && phase <= 2.0 + 1e-9 {
                5e-6 * dt
            } else {
                0.0
            };
            trace
                .outflow_m3
                .push(if k == 0 { 0.0 } else { 1e-6 * dt + extra });
            trace.volume_m3.push(if phase > 1.0 && phase < 3.0 {
                60e-6
            } else {
                100e-6
            });
            trace.velocity_m_s.push(0.05);
        }
        let cycle = |n: u32, start_s: f64| TimedCycle {
            cycle: SleeveCycle {
                cycle: n,
                start_s,
                end_s: start_s + 30.0,
                complete: true,
            },
            compression_end_s: start_s + 2.0,
            period_s: 30.0,
        };
        let cycles = [cycle(1, 0.0), cycle(2, 30.0)];
        let f = clinical_figures(&trace, &cycles, 1e-6, "popliteal");
        for c in &f.cycles {
            assert!((c.expelled_volume_ml - 5.0).abs() < 1e-9, "{c:?}");
            assert!((c.expelled_per_hour_ml - 600.0).abs() < 1e-6, "{c:?}");
            // Over the compression (the cycle's first 2 s) 2 mL of resting flow and the 5 mL
            // above it: 7 mL, 840 mL an hour.
            assert!((c.compression_volume_ml - 7.0).abs() < 1e-9, "{c:?}");
            assert!(
                (c.compression_volume_per_hour_ml - 840.0).abs() < 1e-6,
                "{c:?}"
            );
            assert!((c.ejection_fraction - 0.4).abs() < 1e-12, "{c:?}");
            assert!((c.peak_velocity_ratio - 1.0).abs() < 1e-12);
        }
        assert_eq!(f.last_cycle, f.cycles[1]);
        assert!((f.resting_volume_ml - 100.0).abs() < 1e-9);
    }
}
