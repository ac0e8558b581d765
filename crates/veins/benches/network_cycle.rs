//! The vein network's cost per 60 s cycle of a calf-like network (the target: <= 50 ms with
//! 100 stations per vein). Twelve lines and five nodes shaped as the calf's veins: paired
//! posterior tibial veins (one with a perforator from the great saphenous vein), paired peroneal
//! veins draining a soleal sinus, a gastrocnemius sinus and its vein, all meeting the popliteal
//! vein, which drains to a central venous pressure; the sinuses fed by their venules. The
//! dimensions are round values of the calf's (not a study's: `studies/` will carry the
//! anatomy with its sources). A sleeve's compression: 6 kPa on the calf, inflated over 1 s,
//! held 10 s and vented over 1 s, once a minute.
//! Prints the time per cycle (best of 3), the steps, the Newton iterations and the volume the
//! popliteal vein expels above its resting flow.
//!
//! Run: `cargo bench -p cuffsim-veins --bench network_cycle [-- --dt-ms D --cells N]`.

use cuffsim_veins::{
    Blood, End, Inlet, Joint, NetworkFlow, NetworkState, NodeKind, Outlet, Settings, SinusLaw,
    TubeLaw, ValveLaw, Vein, VeinFlow,
};
use std::time::Instant;

const MMHG: f64 = 133.322;

fn arg(name: &str, default: f64) -> f64 {
    std::env::args()
        .skip_while(|a| a != name)
        .nth(1)
        .map_or(default, |v| v.parse().expect("a number"))
}

/// A vein of `length_m` and `radius_m` with `valves` evenly spaced, fed by venules at 15 mmHg.
fn vein(length_m: f64, radius_m: f64, valves: usize) -> Vein {
    Vein {
        length_m,
        law: TubeLaw::shapiro(radius_m, 50.0),
        valves_m: (1..=valves)
            .map(|k| length_m * k as f64 / (valves + 1) as f64)
            .collect(),
        valve: ValveLaw {
            open_resistance_pa_s_m3: 1e5,
            leak_conductance_m3_s_pa: 1e-11,
        },
        incline: 0.0,
        inlet: Inlet::Pressure {
            pressure_pa: 15.0 * MMHG,
            resistance_pa_s_m3: 11.0 * MMHG * 1e6 * 4.0,
        },
        outlet: Outlet {
            pressure_pa: 5.0 * MMHG,
            resistance_pa_s_m3: 3.0 * MMHG * 1e6,
        },
    }
}

/// The calf-like network on `cells` cells per vein, and its nodes.
fn calf_network(cells: usize) -> (NetworkFlow, Vec<NodeKind>) {
    let blood = Blood::default();
    let sinus = |volume_ml: f64| {
        NodeKind::Sinus(SinusLaw {
            volume0_m3: volume_ml * 1e-6,
            stiffness_pa: 300.0,
            n1: 10.0,
            n2: 1.5,
        })
    };
    // Lines: 0 PT a below the perforator, 1 PT a above, 2 PT b, 3-4 peroneal a and b, 5 soleal
    // venules, 6 gastrocnemius venules, 7 gastrocnemius vein, 8 GSV below the perforator,
    // 9 the perforator, 10 GSV above, 11 popliteal. Nodes: 0 the perforator's deep end, 1 its
    // superficial end, 2 the popliteal confluence, 3 the soleal sinus, 4 the gastrocnemius one.
    let shapes = [
        (0.15, 2e-3, 1),
        (0.2, 2e-3, 2),
        (0.35, 2e-3, 3),
        (0.25, 2e-3, 2),
        (0.25, 2e-3, 2),
        (0.05, 1.5e-3, 0),
        (0.05, 1.5e-3, 0),
        (0.12, 2.5e-3, 1),
        (0.2, 2.5e-3, 2),
        (0.04, 1e-3, 1),
        (0.25, 2.5e-3, 2),
        (0.15, 4e-3, 1),
    ];
    let lines: Vec<VeinFlow> = (shapes.iter())
        .map(|&(l, r, v)| {
            VeinFlow::try_new(vein(l, r, v), blood, cells, Settings::default()).unwrap()
        })
        .collect();
    let nodes = vec![
        NodeKind::Junction,
        NodeKind::Junction,
        NodeKind::Junction,
        sinus(30.0),
        sinus(20.0),
    ];
    use End::{Distal, Proximal};
    // (line, end, node) of each joint.
    let joints = [
        (0, Proximal, 0),
        (1, Distal, 0),
        (9, Proximal, 0),
        (8, Proximal, 1),
        (9, Distal, 1),
        (10, Distal, 1),
        (1, Proximal, 2),
        (2, Proximal, 2),
        (3, Proximal, 2),
        (4, Proximal, 2),
        (7, Proximal, 2),
        (11, Distal, 2),
        (5, Proximal, 3),
        (3, Distal, 3),
        (4, Distal, 3),
        (6, Proximal, 4),
        (7, Distal, 4),
    ]
    .map(|(line, end, node)| Joint {
        line,
        end,
        node,
        resistance_pa_s_m3: 0.0,
    });
    let net = NetworkFlow::try_new(lines, nodes.clone(), joints.to_vec()).unwrap();
    (net, nodes)
}

/// The network's steady state with no sleeve on it, from rest areas and 6 mmHg at the
/// junctions; with the steps it took.
fn resting_state(net: &mut NetworkFlow, nodes: &[NodeKind]) -> (NetworkState, usize) {
    let mut rest = NetworkState {
        lines: (net.lines().iter())
            .map(|l| l.uniform(l.vein().law.area0_m2, 0.0))
            .collect(),
        nodes: (nodes.iter())
            .map(|n| match n {
                NodeKind::Junction => 6.0 * MMHG,
                NodeKind::Sinus(s) => s.volume0_m3,
            })
            .collect(),
    };
    let ext0: Vec<Vec<f64>> = net.lines().iter().map(|l| vec![0.0; l.cells()]).collect();
    let steps = net
        .relax(&mut rest, &ext0, &vec![0.0; nodes.len()])
        .unwrap();
    (rest, steps)
}

/// The sleeve's external pressure at `t`: on every line but the GSV above the knee and the
/// popliteal vein, and on the sinuses; 1 s to inflate, 10 s held, 1 s to vent (a sleeve's
/// valves take about that).
fn sleeve(t: f64, ext: &mut [Vec<f64>], node: &mut [f64]) {
    let level = 6000.0 * t.min(1.0) * (12.0 - t).clamp(0.0, 1.0);
    for (l, e) in ext.iter_mut().enumerate() {
        e.fill(if l != 10 && l != 11 { level } else { 0.0 });
    }
    node.fill(level);
}

fn main() {
    let cells = arg("--cells", 100.0) as usize;
    let dt_s = arg("--dt-ms", 50.0) * 1e-3;
    let (mut net, nodes) = calf_network(cells);
    let (rest, relax_steps) = resting_state(&mut net, &nodes);
    let resting = rest.lines[11].flow_m3_s(cells);
    let steps = (60.0 / dt_s).round() as usize;
    let (mut best, mut iterations, mut rejected, mut expelled) = (f64::INFINITY, 0, 0, 0.0);
    for _ in 0..3 {
        let mut state = rest.clone();
        (iterations, rejected, expelled) = (0, 0, 0.0);
        let start = Instant::now();
        for k in 0..steps {
            let (t0, t1) = (k as f64 * dt_s, (k + 1) as f64 * dt_s);
            let r = net
                .advance(&mut state, t0, t1, &mut sleeve)
                .unwrap_or_else(|e| panic!("at t = {t0} s: {e}"));
            iterations += r.iterations;
            rejected += r.rejected;
            expelled += (state.lines[11].flow_m3_s(cells) - resting) * dt_s;
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    let stations = cells * net.lines().len();
    println!(
        "network cycle: 60 s, 12 veins x {cells} cells ({stations} stations), 5 nodes, {steps} intervals of {:.0} ms ({rejected} steps halved), {iterations} Newton iterations: {:.1} ms (best of 3); popliteal expelled {:.2} mL above its resting {:.3} mL/s (rest reached in {relax_steps} steps)",
        dt_s * 1e3,
        best * 1e3,
        expelled * 1e6,
        resting * 1e6
    );
}
