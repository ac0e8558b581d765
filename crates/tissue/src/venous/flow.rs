//! Each vein line stepped over a run under the tissue's mean pressure at its stations
//! ([`crate::stations`]), from its steady state under the first sample's pressures (one-way
//! coupling: the veins' collapse does not change the tissue's stress).

use super::clinical::{ClinicalFigures, NetworkTrace, SenseWeights, clinical_figures};
use super::cycles::{SleeveCycle, TimedCycle, Track, VeinFigures};
pub use super::error::VenousError;
use super::lines::{ResolvedVeins, VeinLine};
pub use super::series::LineSeries;
use crate::stations::{StationError, StationTissue};
use cuffsim_dynamics::Trajectory;
use cuffsim_veins::{Settings, VeinFlow};
use std::time::Instant;

/// The error of a station the tissue could not read, naming the line (its arc length and
/// point) or the sinus: `inside` the lines asked of the tissue, before the sinus centres.
pub(super) fn station_error(
    veins: &ResolvedVeins,
    inside: &[usize],
    e: StationError,
) -> VenousError {
    let sinus = |k: usize| {
        let mut centres = veins.nodes.iter().filter(|n| n.point_m.is_some());
        centres
            .nth(k - inside.len())
            .expect("a sinus centre")
            .name
            .clone()
    };
    let at = |line: usize, i: usize| {
        let line = &veins.lines[inside[line]];
        let p = line.stations_m[i];
        let s = (i as f64 + 0.5) * line.vein.length_m / line.stations_m.len() as f64;
        (line.name.clone(), s, p)
    };
    match e {
        StationError::Outside { line, .. } if line >= inside.len() => {
            VenousError::SinusOutside(sinus(line))
        }
        StationError::InRod { line, rod, .. } if line >= inside.len() => {
            VenousError::SinusInRod(sinus(line), rod)
        }
        StationError::Outside { line, station } => {
            let (name, s, p) = at(line, station);
            VenousError::Outside(name, s, p[0], p[1], p[2])
        }
        StationError::InRod { line, station, rod } => {
            let (name, s, p) = at(line, station);
            VenousError::InRod(name, s, p[0], p[1], p[2], rod)
        }
        StationError::Tissue { time_s, why } => VenousError::Tissue { time_s, why },
    }
}

/// The vein flow of a run: each line's figures and series, and the network's clinical figures.
#[derive(Debug, Clone)]
pub struct VenousRun {
    /// Each line's figures and series, in the study's order.
    pub lines: Vec<(VeinFigures, LineSeries)>,
    /// The network's clinical figures.
    pub clinical: ClinicalFigures,
}

/// Steps every line of `veins` over `traj` under `tissue`'s mean pressure at its stations
/// ([`StationTissue::mean_pressures`]), and each sinus under the pressure at its centre or its
/// bladder's contact pressure, from
/// the steady state under the first sample's pressures: each line's series at
/// `veins.output_interval_s` and figures per cycle of `cycles` (each with its compression's
/// end, s), and the network's clinical figures. Lines joined by no node are stepped each on
/// its own; a network together ([`super::network`]).
pub fn run_on_tissue(
    tissue: &StationTissue<'_>,
    veins: &ResolvedVeins,
    traj: &Trajectory,
    cycles: &[TimedCycle],
) -> Result<VenousRun, VenousError> {
    let external = external_pressures(tissue, veins, traj)?;
    Ok(run_on_external(veins, traj, &external, cycles, None)?.0)
}

/// [`run_on_tissue`] under `external` ([`external_pressures`]'s), with the network's trace;
/// its `sensed_m3` is what `weights` see, when given.
pub(super) fn run_on_external(
    veins: &ResolvedVeins,
    traj: &Trajectory,
    external: &[Vec<Vec<f64>>],
    cycles: &[TimedCycle],
    weights: Option<&SenseWeights>,
) -> Result<(VenousRun, NetworkTrace), VenousError> {
    let sleeve: Vec<SleeveCycle> = cycles.iter().map(|c| c.cycle).collect();
    let (lines, trace, resting_outflow) = if veins.nodes.is_empty() {
        let mut runs = Vec::with_capacity(veins.lines.len());
        let samples = traj.time_s.len();
        let mut trace = NetworkTrace {
            time_s: traj.time_s.clone(),
            volume_m3: vec![0.0; samples],
            outflow_m3: vec![0.0; samples],
            velocity_m_s: Vec::new(),
            sensed_m3: vec![0.0; if weights.is_some() { samples } else { 0 }],
        };
        let mut resting_outflow = 0.0;
        for (l, (line, external)) in veins.lines.iter().zip(external).enumerate() {
            let seen = weights.map(|w| (w, l));
            let (figures, series, line_trace) =
                run_line(veins, (line, seen), traj, external, &sleeve)?;
            for k in 0..trace.time_s.len() {
                if !line.outside_tissue {
                    trace.volume_m3[k] += line_trace.volume_m3[k];
                }
                trace.outflow_m3[k] += line_trace.outflow_m3[k];
            }
            for (total, seen) in trace.sensed_m3.iter_mut().zip(&line_trace.sensed_m3) {
                *total += seen;
            }
            resting_outflow += figures.resting_flow_ml_s * 1e-6;
            if l == veins.measured_line {
                trace.velocity_m_s = line_trace.velocity_m_s;
            }
            runs.push((figures, series));
        }
        (runs, trace, resting_outflow)
    } else {
        let external = external.split_at(veins.lines.len());
        super::network::run_network(veins, traj, external, &sleeve, weights)?
    };
    let measured = &veins.lines[veins.measured_line].name;
    let clinical = clinical_figures(&trace, cycles, resting_outflow, measured);
    Ok((VenousRun { lines, clinical }, trace))
}

/// What the tissue is asked for: the lines inside it (their indices) and the sinus centres.
pub(super) fn asked_of_tissue(veins: &ResolvedVeins) -> (Vec<usize>, Vec<[f64; 3]>) {
    let inside = (0..veins.lines.len())
        .filter(|&l| !veins.lines[l].outside_tissue)
        .collect();
    (
        inside,
        veins.nodes.iter().filter_map(|n| n.point_m).collect(),
    )
}

/// The points of [`asked_of_tissue`]'s answer, as the tissue takes them: each line's
/// stations, then each centre alone.
pub(super) fn tissue_points<'a>(
    veins: &'a ResolvedVeins,
    inside: &[usize],
    centres: &'a [[f64; 3]],
) -> Vec<&'a [[f64; 3]]> {
    let lines = inside.iter().map(|&l| veins.lines[l].stations_m.as_slice());
    lines
        .chain(centres.iter().map(std::slice::from_ref))
        .collect()
}

/// The tissue's mean pressure at every line's stations, then every sinus' external pressure
/// in node order (the tissue's at its centre, or its bladder's contact pressure): per line
/// (sinus), per sample, per station (one for a sinus), Pa; zero on a line outside the tissue.
pub(super) fn external_pressures(
    tissue: &StationTissue<'_>,
    veins: &ResolvedVeins,
    traj: &Trajectory,
) -> Result<Vec<Vec<Vec<f64>>>, VenousError> {
    let (inside, centres) = asked_of_tissue(veins);
    let points = tissue_points(veins, &inside, &centres);
    let mut asked =
        (tissue.mean_pressures(&points, traj)).map_err(|e| station_error(veins, &inside, e))?;
    let mut at_centres = asked.split_off(inside.len()).into_iter();
    let mut asked = asked.into_iter();
    let mut out: Vec<Vec<Vec<f64>>> = (veins.lines.iter())
        .map(|l| match l.outside_tissue {
            true => vec![vec![0.0; l.stations_m.len()]; traj.time_s.len()],
            false => asked.next().expect("a series per line inside"),
        })
        .collect();
    for node in veins.nodes.iter().filter(|n| n.is_sinus()) {
        out.push(match (node.bladder, node.point_m) {
            // A pad pushes and never pulls: a tensile contact pressure (a bonded reading) is 0.
            (Some(b), _) => (traj.bladders[b].pc_pa.iter())
                .map(|&pc| vec![pc.max(0.0)])
                .collect(),
            (None, Some(_)) => at_centres.next().expect("a series per sinus centre"),
            // Beyond the modelled tissue.
            (None, None) => vec![vec![0.0]; traj.time_s.len()],
        });
    }
    Ok(out)
}

/// One line stepped over `traj` under `external` (Pa, per sample and station), its figures
/// per cycle of `cycles` and its record at every sample.
fn run_line(
    veins: &ResolvedVeins,
    (line, seen): (&VeinLine, Option<(&SenseWeights, usize)>),
    traj: &Trajectory,
    external: &[Vec<f64>],
    cycles: &[SleeveCycle],
) -> Result<(VeinFigures, LineSeries, NetworkTrace), VenousError> {
    let started = Instant::now();
    let n = line.stations_m.len();
    let failed = |time_s: f64| {
        let name = line.name.clone();
        move |source| VenousError::Flow {
            line: name,
            time_s,
            source,
            choked: None,
        }
    };
    let mut flow = VeinFlow::try_new(line.vein.clone(), veins.blood, n, Settings::default())
        .map_err(failed(traj.time_s[0]))?;
    let law = line.vein.law;
    // Relaxed from the area of the ends' mean pressure (`Vein::ends_pressure_pa`).
    let ends_pa = line.vein.ends_pressure_pa();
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
    let mut trace = NetworkTrace::default();
    for k in 0..traj.time_s.len() {
        let mut outflow_m3 = 0.0;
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
                    .map_err(|source| VenousError::Flow {
                        line: line.name.clone(),
                        time_s: t0,
                        source,
                        choked: track.choked(&line.name),
                    })?;
                steps += done.steps + done.rejected;
                rejected += done.rejected;
                track.interval(t1 - t0, done.outflow_m3);
                outflow_m3 = done.outflow_m3;
            }
        }
        let t = traj.time_s[k];
        track.sample(&flow, &state, t);
        trace.push(t, flow.volume_m3(&state), outflow_m3, &state);
        if let Some((weights, l)) = seen {
            trace.sensed_m3.push(weights.line_m3(l, &flow, &state));
        }
        if t >= next_row - 1e-12 {
            series.push_row(t, &state, &external[k], &law);
            next_row = t + veins.output_interval_s;
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let figures = track.figures(line, cycles, steps, rejected, wall_s);
    Ok((figures, series, trace))
}
