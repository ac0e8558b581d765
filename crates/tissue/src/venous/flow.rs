//! Each vein line stepped over a run under the tissue's mean pressure at its stations
//! ([`crate::stations`]), from its steady state under the first sample's pressures (one-way
//! coupling: the veins' collapse does not change the tissue's stress).

use super::cycles::{SleeveCycle, Track, VeinFigures};
use super::lines::{ResolvedVeins, VeinLine};
use crate::stations::{StationError, StationTissue};
use cuffsim_dynamics::Trajectory;
use cuffsim_veins::{Settings, VeinError, VeinFlow};
use std::time::Instant;

/// Why the vein flow could not be run.
#[derive(Debug, thiserror::Error)]
pub enum VenousError {
    /// A station outside the tissue (input: the line's points).
    #[error(
        "vein line `{0}` leaves the tissue at {1:.4} m from its distal end, at ({2:.4}, {3:.4}, {4:.4}) m"
    )]
    Outside(String, f64, f64, f64, f64),
    /// The large-strain tissue gave no state at a sample (input: its load range or law).
    #[error("the large-strain tissue's stress at the vein stations at t = {time_s:.6} s: {why}")]
    Tissue {
        /// The sample.
        time_s: f64,
        /// Why.
        why: String,
    },
    /// The flow's Newton iteration failed even on small steps.
    #[error("vein line `{line}`: the flow could not be stepped past t = {time_s:.6} s: {source}")]
    Flow {
        /// The line.
        line: String,
        /// Where it stopped.
        time_s: f64,
        /// Why.
        source: VeinError,
    },
}

/// One line's series at the recorded samples.
#[derive(Debug, Clone)]
pub struct LineSeries {
    /// Arc length of each station from the distal end, m.
    pub s_m: Vec<f64>,
    /// Recorded sample times, s.
    pub time_s: Vec<f64>,
    /// Per recorded sample, per station: area (m^2), flow at the centre (m^3/s), external
    /// pressure (Pa), transmural pressure (Pa).
    pub rows: Vec<Vec<[f64; 4]>>,
}

/// Station `i` of `line` lies outside the tissue: the error naming its arc length and point.
fn outside(line: &VeinLine, i: usize) -> VenousError {
    let p = line.stations_m[i];
    let s = (i as f64 + 0.5) * line.vein.length_m / line.stations_m.len() as f64;
    VenousError::Outside(line.name.clone(), s, p[0], p[1], p[2])
}

/// Steps every line of `veins` over `traj` under `tissue`'s mean pressure at its stations
/// ([`StationTissue::mean_pressures`]), from its steady state under the first sample's
/// pressures: its series at `veins.output_interval_s` and its figures per cycle of `cycles`.
pub fn run_on_tissue(
    tissue: &StationTissue<'_>,
    veins: &ResolvedVeins,
    traj: &Trajectory,
    cycles: &[SleeveCycle],
) -> Result<Vec<(VeinFigures, LineSeries)>, VenousError> {
    let lines: Vec<&[[f64; 3]]> = (veins.lines.iter())
        .map(|l| l.stations_m.as_slice())
        .collect();
    let external = tissue.mean_pressures(&lines, traj).map_err(|e| match e {
        StationError::Outside { line, station } => outside(&veins.lines[line], station),
        StationError::Tissue { time_s, why } => VenousError::Tissue { time_s, why },
    })?;
    (veins.lines.iter().zip(&external))
        .map(|(line, external)| run_line(veins, line, traj, external, cycles))
        .collect()
}

/// One line stepped over `traj` under `external` (Pa, per sample and station), its figures
/// per cycle of `cycles`.
fn run_line(
    veins: &ResolvedVeins,
    line: &VeinLine,
    traj: &Trajectory,
    external: &[Vec<f64>],
    cycles: &[SleeveCycle],
) -> Result<(VeinFigures, LineSeries), VenousError> {
    let started = Instant::now();
    let n = line.stations_m.len();
    let failed = |time_s: f64| {
        let name = line.name.clone();
        move |source| VenousError::Flow {
            line: name,
            time_s,
            source,
        }
    };
    let mut flow = VeinFlow::try_new(line.vein.clone(), veins.blood, n, Settings::default())
        .map_err(failed(traj.time_s[0]))?;
    let law = line.vein.law;
    // Relaxed from the area of the ends' mean pressure: from A0, a vein that the outlet's
    // pressure distends far (a standing limb) overshoots the stiff distension branch.
    let ends_pa = match line.vein.inlet {
        cuffsim_veins::Inlet::Pressure { pressure_pa, .. } => {
            0.5 * (pressure_pa + line.vein.outlet.pressure_pa)
        }
        cuffsim_veins::Inlet::Flow { .. } => line.vein.outlet.pressure_pa,
    };
    let mean_external = external[0].iter().sum::<f64>() / n as f64;
    let mut state = flow.uniform(law.area_m2(ends_pa - mean_external), 0.0);
    flow.relax(&mut state, &external[0])
        .map_err(failed(traj.time_s[0]))?;
    let resting_volume = flow.volume_m3(&state);
    let resting_flow = state.flow_m3_s(n);
    let mut track = Track::new(veins.blood.density_kg_m3, resting_volume, resting_flow);
    let mut series = LineSeries {
        s_m: (0..n).map(|i| flow.centre_m(i)).collect(),
        time_s: Vec::new(),
        rows: Vec::new(),
    };
    let mut next_row = traj.time_s[0];
    let (mut steps, mut rejected) = (0, 0);
    for k in 0..traj.time_s.len() {
        if k > 0 {
            let (t0, t1) = (traj.time_s[k - 1], traj.time_s[k]);
            if t1 > t0 {
                let (e0, e1) = (&external[k - 1], &external[k]);
                let mut at = |t: f64, out: &mut [f64]| {
                    let w = (t - t0) / (t1 - t0);
                    for i in 0..out.len() {
                        out[i] = e0[i] + w * (e1[i] - e0[i]);
                    }
                };
                let done = flow
                    .advance(&mut state, t0, t1, &mut at)
                    .map_err(failed(t0))?;
                steps += done.steps + done.rejected;
                rejected += done.rejected;
                track.interval(t1 - t0, done.outflow_m3);
            }
        }
        let t = traj.time_s[k];
        track.sample(&flow, &state, t);
        if t >= next_row - 1e-12 {
            series.time_s.push(t);
            series.rows.push(
                (0..n)
                    .map(|i| {
                        let a = state.area_m2(i);
                        let q = 0.5 * (state.flow_m3_s(i) + state.flow_m3_s(i + 1));
                        [a, q, external[k][i], law.transmural_pa(a)]
                    })
                    .collect(),
            );
            next_row = t + veins.output_interval_s;
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let figures = track.figures(line, cycles, steps, rejected, wall_s);
    Ok((figures, series))
}
