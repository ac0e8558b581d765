//! A vein network stepped over a run (docs/model.md section 9): its lines and nodes together by
//! `cuffsim_veins::NetworkFlow`, under the tissue's mean pressure at the lines' stations and at
//! the sinuses' centres, from the steady state under the first sample's pressures. Each line's
//! figures and series are read as a single line's are; the network's record feeds the
//! clinical figures.

use super::clinical::{NetworkTrace, SenseWeights};
use super::cycles::{SleeveCycle, Track, VeinFigures};
use super::error::VenousError;
use super::lines::ResolvedVeins;
use super::series::LineSeries;
use cuffsim_dynamics::Trajectory;
use cuffsim_veins::{NetworkFlow, NetworkState, NodeKind, Settings, VeinFlow};
use std::time::Instant;

/// An external pressure over a run: per sample, per station (one for a sinus), Pa.
type PressureSeries = Vec<Vec<f64>>;

/// Each line's figures and series, the network's record and its resting outflow (m^3/s).
pub(super) type NetworkRun = (Vec<(VeinFigures, LineSeries)>, NetworkTrace, f64);

/// The network of `veins` over `traj`: `external[l][k]` line l's pressure per station at
/// sample k, `sinus_external[s][k]` sinus s's (one value), Pa; the trace's `sensed_m3` what
/// `weights` see, when given.
pub(super) fn run_network(
    veins: &ResolvedVeins,
    traj: &Trajectory,
    (external, sinus_external): (&[PressureSeries], &[PressureSeries]),
    cycles: &[SleeveCycle],
    weights: Option<&SenseWeights>,
) -> Result<NetworkRun, VenousError> {
    let started = Instant::now();
    let t0 = traj.time_s[0];
    let failed = |time_s: f64| {
        move |source| VenousError::Network {
            time_s,
            source,
            choked: None,
        }
    };
    let stations = |l: usize| veins.lines[l].stations_m.len();
    let mut net = network_of(veins).map_err(failed(t0))?;
    // Each node's external pressure at sample k: a sinus' own, 0 at a junction.
    let sinus_index = sinus_indices(veins);
    let node_external = |k: usize| -> Vec<f64> {
        (sinus_index.iter())
            .map(|s| s.map_or(0.0, |s| sinus_external[s][k][0]))
            .collect()
    };
    let at_start: Vec<Vec<f64>> = external.iter().map(|e| e[0].clone()).collect();
    let mut state = initial_state(veins, &net, &at_start, &node_external(0));
    net.relax(&mut state, &at_start, &node_external(0))
        .map_err(failed(t0))?;
    let density = veins.blood.density_kg_m3;
    let mut tracks: Vec<Track> = (0..veins.lines.len())
        .map(|l| {
            let s = &state.lines[l];
            Track::new(density, net.lines()[l].volume_m3(s), s.flow_m3_s(s.cells()))
        })
        .collect();
    let resting_outflow: f64 = (0..veins.lines.len())
        .filter(|&l| veins.drains_out(l))
        .map(|l| state.lines[l].flow_m3_s(stations(l)))
        .sum();
    let mut series: Vec<LineSeries> = (0..veins.lines.len())
        .map(|l| LineSeries {
            s_m: (0..stations(l))
                .map(|i| net.lines()[l].centre_m(i))
                .collect(),
            time_s: Vec::new(),
            rows: Vec::new(),
        })
        .collect();
    let mut trace = NetworkTrace::default();
    let mut next_row = t0;
    let (mut steps, mut rejected) = (0, 0);
    let time = &traj.time_s;
    // The state is at sample `a`; it is stepped to sample k unless the flow is quiet (its
    // last step, drawn out to `veins.max_step_s`, would change no unknown by QUIET of its
    // scale) and sample k + 1 is within the longest step with the external pressures holding
    // still: then the samples between are stepped over, losing nothing.
    let mut a = 0;
    let mut quiet = false;
    for k in 0..time.len() {
        if k > 0 {
            let last = k + 1 == time.len();
            if quiet
                && !last
                && time[k + 1] - time[a] <= veins.max_step_s
                && holds_still(external, sinus_external, a, k + 1)
            {
                continue;
            }
            if time[k] <= time[a] {
                continue;
            }
            let before = state.clone();
            let done = step_between(
                &mut net,
                &mut state,
                (time[a], time[k]),
                (external, a, k),
                (&node_external(a), &node_external(k)),
            )
            .map_err(|source| VenousError::Network {
                time_s: time[a],
                source,
                choked: most_choked(veins, &tracks),
            })?;
            steps += done.steps + done.rejected;
            rejected += done.rejected;
            let rate = net.change(&before, &state) / (time[k] - time[a]);
            quiet = rate * veins.max_step_s < QUIET;
            for (track, ends) in tracks.iter_mut().zip(&done.ends_m3) {
                track.interval(time[k] - time[a], ends[1]);
            }
            let at = (time[k], done.outflow_m3);
            record(&mut tracks, &mut trace, (veins, &net, weights), &state, at);
            a = k;
        } else {
            record(
                &mut tracks,
                &mut trace,
                (veins, &net, weights),
                &state,
                (time[k], 0.0),
            );
        }
        let t = time[k];
        if t >= next_row - 1e-12 {
            for (l, s) in series.iter_mut().enumerate() {
                let law = veins.lines[l].vein.law;
                s.push_row(t, &state.lines[l], &external[l][k], &law);
            }
            next_row = t + veins.output_interval_s;
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let lines = (veins.lines.iter().zip(tracks).zip(series))
        .map(|((line, track), s)| (track.figures(line, cycles, steps, rejected, wall_s), s))
        .collect();
    Ok((lines, trace, resting_outflow))
}

/// The line that had choked the most at its last sample, if any had.
fn most_choked(veins: &ResolvedVeins, tracks: &[Track]) -> Option<super::error::Choked> {
    (veins.lines.iter().zip(tracks))
        .filter_map(|(line, track)| track.choked(&line.name))
        .max_by(|a, b| a.speed_index.total_cmp(&b.speed_index))
}

/// The network of `veins`: each line discretised at its stations, its nodes and joints.
fn network_of(veins: &ResolvedVeins) -> Result<NetworkFlow, cuffsim_veins::VeinError> {
    let flows = (veins.lines.iter())
        .map(|l| {
            let cells = l.stations_m.len();
            VeinFlow::try_new(l.vein.clone(), veins.blood, cells, Settings::default())
        })
        .collect::<Result<Vec<_>, _>>()?;
    let kinds: Vec<NodeKind> = veins.nodes.iter().map(|n| n.kind).collect();
    NetworkFlow::try_new(flows, kinds, veins.joints.clone())
}

/// Each node's index among the sinuses (their centres' pressures come in that order), None
/// for a junction.
fn sinus_indices(veins: &ResolvedVeins) -> Vec<Option<usize>> {
    let mut next = 0;
    (veins.nodes.iter())
        .map(|n| {
            n.is_sinus().then(|| {
                next += 1;
                next - 1
            })
        })
        .collect()
}

/// Whether every line's and sinus' external pressure at sample `k` is that at sample `a`, to
/// [`STILL_PA`].
fn holds_still(external: &[Vec<Vec<f64>>], sinus: &[Vec<Vec<f64>>], a: usize, k: usize) -> bool {
    let same = |e: &Vec<Vec<f64>>| (e[a].iter().zip(&e[k])).all(|(x, y)| (x - y).abs() <= STILL_PA);
    external.iter().all(same) && sinus.iter().all(same)
}

/// External pressures that differ by less than this hold still: 1 Pa, a hundredth of a mmHg.
pub const STILL_PA: f64 = 1.0;

/// A flow is quiet when a step of `veins.max_step_s` at its present rate would change no
/// unknown by more than this share of its scale (docs/validation.md: the clinical figures
/// then move by under 0.1 % from stepping at every sample).
pub const QUIET: f64 = 1e-2;

/// The network from `t.0` to `t.1` under pressures interpolated linearly between each line's
/// at samples `a` and `k` of `external` (per line, per sample) and each node's (`nodes`) at
/// the two times.
fn step_between(
    net: &mut NetworkFlow,
    state: &mut NetworkState,
    (ta, tb): (f64, f64),
    (external, a, k): (&[Vec<Vec<f64>>], usize, usize),
    (na, nb): (&[f64], &[f64]),
) -> Result<cuffsim_veins::NetworkAdvance, cuffsim_veins::VeinError> {
    let mut at = |t: f64, lines: &mut [Vec<f64>], nodes: &mut [f64]| {
        let w = (t - ta) / (tb - ta);
        for (out, e) in lines.iter_mut().zip(external) {
            let (from, to) = (&e[a], &e[k]);
            for i in 0..out.len() {
                out[i] = from[i] + w * (to[i] - from[i]);
            }
        }
        for (i, out) in nodes.iter_mut().enumerate() {
            *out = na[i] + w * (nb[i] - na[i]);
        }
    };
    net.advance(state, ta, tb, &mut at)
}

/// A sample at `t`: every line's figures' record and the network's trace (the outflow over the
/// interval that ends here, m^3).
fn record(
    tracks: &mut [Track],
    trace: &mut NetworkTrace,
    (veins, net, weights): (&ResolvedVeins, &NetworkFlow, Option<&SenseWeights>),
    state: &NetworkState,
    (t, outflow_m3): (f64, f64),
) {
    for (l, track) in tracks.iter_mut().enumerate() {
        track.sample(&net.lines()[l], &state.lines[l], t);
    }
    let measured = &state.lines[veins.measured_line];
    trace.push(t, calf_volume_m3(veins, net, state), outflow_m3, measured);
    if let Some(w) = weights {
        let lines: f64 = (0..veins.lines.len())
            .map(|l| w.line_m3(l, &net.lines()[l], &state.lines[l]))
            .sum();
        let nodes: f64 = w.nodes.iter().zip(&state.nodes).map(|(m, v)| m * v).sum();
        trace.sensed_m3.push(lines + nodes);
    }
}

/// The blood in the veins and the sinuses inside the tissue, m^3 (the calf's, whose emptying
/// the clinical figures read; not the thigh's veins beyond it).
fn calf_volume_m3(veins: &ResolvedVeins, net: &NetworkFlow, state: &NetworkState) -> f64 {
    let lines: f64 = (0..veins.lines.len())
        .filter(|&l| !veins.lines[l].outside_tissue)
        .map(|l| net.lines()[l].volume_m3(&state.lines[l]))
        .sum();
    let sinuses: f64 = (veins.nodes.iter().zip(&state.nodes))
        .filter(|(n, _)| matches!(n.kind, NodeKind::Sinus(_)) && !n.outside_tissue)
        .map(|(_, v)| v)
        .sum();
    lines + sinuses
}

/// A start for the relaxation: each line at the area of its ends' mean pressure against its
/// mean external pressure (as a single line starts), each junction at the mean of its lines'
/// end pressures, each sinus at the volume of that pressure against its centre's.
fn initial_state(
    veins: &ResolvedVeins,
    net: &NetworkFlow,
    external: &[Vec<f64>],
    node_external: &[f64],
) -> NetworkState {
    let ends_pa: Vec<f64> = (veins.lines.iter())
        .map(|l| l.vein.ends_pressure_pa())
        .collect();
    let lines = (veins.lines.iter().enumerate())
        .map(|(l, line)| {
            let mean = external[l].iter().sum::<f64>() / external[l].len() as f64;
            net.lines()[l].uniform(line.vein.law.area_m2(ends_pa[l] - mean), 0.0)
        })
        .collect();
    let nodes = (veins.nodes.iter().enumerate())
        .map(|(k, node)| {
            let joined: Vec<f64> = (veins.joints.iter())
                .filter(|j| j.node == k)
                .map(|j| ends_pa[j.line])
                .collect();
            let p = joined.iter().sum::<f64>() / joined.len().max(1) as f64;
            match node.kind {
                NodeKind::Junction => p,
                NodeKind::Sinus(law) => law.volume_at_pa(p - node_external[k]),
            }
        })
        .collect();
    NetworkState { lines, nodes }
}
