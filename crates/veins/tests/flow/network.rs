//! The vein network's numerics: mass through junctions and sinuses, parallel identical tubes
//! against one tube of their summed area, a sinus emptying against its ODE, and refused
//! networks.

use cuffsim_veins::{
    Blood, End, Inlet, Joint, NetworkFlow, NetworkState, NodeKind, Outlet, Settings, SinusLaw,
    TubeLaw, ValveLaw, Vein, VeinFlow,
};
use std::f64::consts::PI;

fn law(area0_m2: f64, stiffness_pa: f64) -> TubeLaw {
    TubeLaw {
        area0_m2,
        stiffness_pa,
        n1: 10.0,
        n2: 1.5,
    }
}

fn line(length_m: f64, law: TubeLaw, valves_m: Vec<f64>, outlet_resistance: f64) -> Vein {
    Vein {
        length_m,
        law,
        valves_m,
        valve: ValveLaw {
            open_resistance_pa_s_m3: 1e5,
            leak_conductance_m3_s_pa: 1e-11,
        },
        incline: 0.0,
        inlet: Inlet::Pressure {
            pressure_pa: 2000.0,
            resistance_pa_s_m3: 2e9,
        },
        outlet: Outlet {
            pressure_pa: 1000.0,
            resistance_pa_s_m3: outlet_resistance,
        },
    }
}

fn flow(vein: Vein, blood: Blood, cells: usize) -> VeinFlow {
    VeinFlow::try_new(vein, blood, cells, Settings::default()).unwrap()
}

fn joint(line: usize, end: End, node: usize) -> Joint {
    Joint {
        line,
        end,
        node,
        resistance_pa_s_m3: 0.0,
    }
}

/// A resting state: every line at its rest area with no flow, every junction at `p0`, every
/// sinus at its rest volume.
fn rest(net: &NetworkFlow, nodes: &[NodeKind], p0: f64) -> NetworkState {
    NetworkState {
        lines: (net.lines().iter())
            .map(|l| l.uniform(l.vein().law.area0_m2, 0.0))
            .collect(),
        nodes: (nodes.iter())
            .map(|n| match n {
                NodeKind::Junction => p0,
                NodeKind::Sinus(s) => s.volume0_m3,
            })
            .collect(),
    }
}

/// A squeeze of the middle lines: 0 to 4 kPa over 1 s, held, released at 2 s.
fn squeeze(t: f64) -> f64 {
    4000.0 * (t.min(1.0) - (t - 2.0).clamp(0.0, 1.0)).max(0.0)
}

/// inlet line -> junction -> `middle` lines -> junction -> outlet line; `middle` lines of area
/// `2 a / middle` each (one line of 2 a, or two of a), inviscid blood.
fn split_network(middle: usize) -> (NetworkFlow, Vec<NodeKind>) {
    let blood = Blood {
        density_kg_m3: 1050.0,
        kinematic_viscosity_m2_s: 0.0,
    };
    let a = PI * 3e-3 * 3e-3;
    let mut lines = vec![flow(line(0.1, law(2.0 * a, 300.0), vec![], 1e8), blood, 20)];
    for _ in 0..middle {
        let area = 2.0 * a / middle as f64;
        lines.push(flow(line(0.2, law(area, 300.0), vec![], 1e8), blood, 40));
    }
    lines.push(flow(line(0.1, law(2.0 * a, 300.0), vec![], 1e8), blood, 20));
    let nodes = vec![NodeKind::Junction, NodeKind::Junction];
    let last = middle + 1;
    let mut joints = vec![joint(0, End::Proximal, 0), joint(last, End::Distal, 1)];
    for m in 1..=middle {
        joints.push(joint(m, End::Distal, 0));
        joints.push(joint(m, End::Proximal, 1));
    }
    (
        NetworkFlow::try_new(lines, nodes.clone(), joints).unwrap(),
        nodes,
    )
}

/// Run `net` from rest for `t_end` s in steps of `dt`, the middle lines squeezed.
fn run_split(net: &mut NetworkFlow, nodes: &[NodeKind], dt: f64, t_end: f64) -> NetworkState {
    let mut state = rest(net, nodes, 1500.0);
    let steps = (t_end / dt).round() as usize;
    for k in 1..=steps {
        let t = k as f64 * dt;
        let ext: Vec<Vec<f64>> = (net.lines().iter().enumerate())
            .map(|(l, line)| {
                let middle = l > 0 && l + 1 < net.lines().len();
                vec![if middle { squeeze(t) } else { 0.0 }; line.cells()]
            })
            .collect();
        net.step(&mut state, dt, &ext, &[0.0, 0.0]).unwrap();
    }
    state
}

#[test]
fn two_identical_tubes_in_parallel_are_one_tube_of_their_summed_area() {
    // Inviscid, so the equations of two tubes of area a carrying q each are those of one tube
    // of 2 a carrying 2 q (mass, momentum flux Q^2/A, pressure term and the tube law in A/A0
    // all scale alike; Poiseuille's 8 pi nu Q / A does not, hence nu = 0).
    let (mut one, nodes1) = split_network(1);
    let (mut two, nodes2) = split_network(2);
    let (s1, s2) = (
        run_split(&mut one, &nodes1, 0.01, 3.0),
        run_split(&mut two, &nodes2, 0.01, 3.0),
    );
    let peak_q = (s1.lines[1].flows_m3_s()).fold(0.0f64, |m, q| m.max(q.abs()));
    assert!(peak_q > 1e-7, "the squeeze moves blood: {peak_q:e}");
    let mut worst: f64 = 0.0;
    for f in 0..=40 {
        let q1 = s1.lines[1].flow_m3_s(f);
        let (qa, qb) = (s2.lines[1].flow_m3_s(f), s2.lines[2].flow_m3_s(f));
        worst = worst.max((qa - qb).abs()).max((qa + qb - q1).abs());
    }
    for (a, b) in [(0, 0), (2, 3)] {
        for f in 0..=20 {
            worst = worst.max((s1.lines[a].flow_m3_s(f) - s2.lines[b].flow_m3_s(f)).abs());
        }
    }
    let worst = worst / peak_q;
    println!("parallel tubes against one: {worst:.1e} of the peak flow");
    // Measured 3.0e-16 (rounding: the two networks do the same arithmetic on halved numbers).
    assert!(worst < 1e-15, "{worst:e}");
}

/// venules -> line 0 -> junction 0 -> lines 1 (a valve) and 2 -> sinus 1 -> line 3 (a
/// valve) -> out, every line's Newton on `settings`.
fn valved_network(settings: Settings) -> (NetworkFlow, Vec<NodeKind>) {
    let blood = Blood::default();
    let a = PI * 3e-3 * 3e-3;
    let sinus = SinusLaw {
        volume0_m3: 15e-6,
        stiffness_pa: 400.0,
        n1: 10.0,
        n2: 1.5,
    };
    let flow = |vein, cells| VeinFlow::try_new(vein, blood, cells, settings).unwrap();
    let lines = vec![
        flow(line(0.1, law(a, 300.0), vec![], 1e8), 20),
        flow(line(0.15, law(a, 300.0), vec![0.07], 1e8), 30),
        flow(line(0.15, law(0.5 * a, 300.0), vec![], 1e8), 30),
        flow(line(0.1, law(2.0 * a, 300.0), vec![0.05], 3e8), 20),
    ];
    let nodes = vec![NodeKind::Junction, NodeKind::Sinus(sinus)];
    let joints = vec![
        joint(0, End::Proximal, 0),
        joint(1, End::Distal, 0),
        joint(2, End::Distal, 0),
        joint(1, End::Proximal, 1),
        joint(2, End::Proximal, 1),
        joint(3, End::Distal, 1),
    ];
    (
        NetworkFlow::try_new(lines, nodes.clone(), joints).unwrap(),
        nodes,
    )
}

/// The external pressures of [`valved_network`]'s squeeze at `t`: half the squeeze on every
/// line's cells, the whole on the sinus.
fn valved_squeeze(net: &NetworkFlow, t: f64) -> (Vec<Vec<f64>>, Vec<f64>) {
    let lines = (net.lines().iter())
        .map(|l| vec![0.5 * squeeze(t); l.cells()])
        .collect();
    (lines, vec![0.0, squeeze(t)])
}

#[test]
fn blood_is_conserved_through_junctions_sinuses_and_valves() {
    let (mut net, nodes) = valved_network(Settings::default());
    let mut state = rest(&net, &nodes, 1200.0);
    let (dt, start) = (0.01, net.volume_m3(&state));
    let (mut inflow, mut outflow, mut moved) = (0.0, 0.0, 0.0f64);
    for k in 1..=400 {
        let t = k as f64 * dt;
        let (ext, node_ext) = valved_squeeze(&net, t);
        let before = net.volume_m3(&state);
        let r = net.step(&mut state, dt, &ext, &node_ext).unwrap();
        inflow += r.inflow_m3;
        outflow += r.outflow_m3;
        moved = moved.max((net.volume_m3(&state) - before).abs());
    }
    let change = net.volume_m3(&state) - start;
    let error = (change - (inflow - outflow)).abs() / outflow.abs().max(moved);
    println!(
        "network over 4 s: in {:.4} mL, out {:.4} mL, volume change {:.4} mL, imbalance {error:.1e}",
        inflow * 1e6,
        outflow * 1e6,
        change * 1e6
    );
    assert!(outflow > 1e-6, "the squeeze sends blood out: {outflow:e}");
    // Measured 2.4e-15 (6.0e-16 before the collapsed tube's friction changed Newton's path):
    // each node's balance and each cell's mass row hold to Newton's quadratically small
    // residual, so what is left is rounding.
    assert!(error < 7e-15, "{error:e}");
}

/// The largest difference over 3 s between a sinus emptied through a vein of `cells` cells in
/// the network and its ODE, relative to V0, and the share of V0 it emptied.
fn sinus_against_its_ode(cells: usize, dt: f64) -> (f64, f64) {
    // A sinus of 20 mL drains through a short stiff vein (its Poiseuille resistance
    // 8 mu L / (pi r^4), its inertance rho L / A; its own compliance is 1e-9 of the sinus') and
    // an outlet resistance to 0 Pa. The ODE of the lumped circuit, dV/dt = -Q and
    // I dQ/dt = p_ext + K [(V/V0)^n1 - (V/V0)^-n2] - R Q (R the vein's and the outlet's), is
    // integrated here by RK4 on a fine step.
    let blood = Blood::default();
    let (r, l): (f64, f64) = (2e-3, 0.02);
    let mu = blood.density_kg_m3 * blood.kinematic_viscosity_m2_s;
    let r_vein = 8.0 * mu * l / (PI * r.powi(4));
    let r_out = 2e8;
    let mut vein = line(l, law(PI * r * r, 1e6), vec![], r_out);
    vein.outlet.pressure_pa = 0.0;
    let sinus = SinusLaw {
        volume0_m3: 20e-6,
        stiffness_pa: 500.0,
        n1: 10.0,
        n2: 1.5,
    };
    let nodes = vec![NodeKind::Sinus(sinus)];
    let mut net = NetworkFlow::try_new(
        vec![flow(vein, blood, cells)],
        nodes.clone(),
        vec![joint(0, End::Distal, 0)],
    )
    .unwrap();
    let mut state = rest(&net, &nodes, 0.0);
    let p_ext = 3000.0;
    let inertance = blood.density_kg_m3 * l / (PI * r * r);
    let rate = |(v, q): (f64, f64)| {
        let x = v / sinus.volume0_m3;
        let p = p_ext + sinus.stiffness_pa * (x.powf(sinus.n1) - x.powf(-sinus.n2));
        (-q, (p - (r_vein + r_out) * q) / inertance)
    };
    let add = |(v, q): (f64, f64), s: f64, (dv, dq): (f64, f64)| (v + s * dv, q + s * dq);
    let h = 1e-5;
    let mut ode = (sinus.volume0_m3, 0.0);
    let mut worst: f64 = 0.0;
    let ext = vec![vec![0.0; cells]];
    for _ in 0..(3.0 / dt).round() as usize {
        net.step(&mut state, dt, &ext, &[p_ext]).unwrap();
        for _ in 0..(dt / h).round() as usize {
            let k1 = rate(ode);
            let k2 = rate(add(ode, 0.5 * h, k1));
            let k3 = rate(add(ode, 0.5 * h, k2));
            let k4 = rate(add(ode, h, k3));
            ode.0 += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            ode.1 += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        worst = worst.max((state.nodes[0] - ode.0).abs() / sinus.volume0_m3);
    }
    (worst, 1.0 - state.nodes[0] / sinus.volume0_m3)
}

#[test]
fn a_sinus_squeezed_by_a_step_of_pressure_empties_as_its_ode() {
    // Two errors: the vein's ends sit at its end cells' centres, so its friction acts over
    // L (1 - 1/N), first order in the cells; and backward Euler's, first order in the step.
    let mut errors = Vec::new();
    for (cells, dt) in [(10, 2e-3), (20, 1e-3), (40, 5e-4)] {
        let (worst, emptied) = sinus_against_its_ode(cells, dt);
        println!(
            "{cells} cells, dt {dt}: emptied {:.1} % of V0 in 3 s; against the ODE {worst:.2e} of V0",
            100.0 * emptied
        );
        assert!(emptied > 0.5, "the step empties the sinus: {emptied}");
        errors.push(worst);
    }
    // Measured 1.80e-3, 9.04e-4, 4.55e-4 of V0: first order, each halving of cells and step
    // halving the error (held to a ratio of at least 1.8), the finest held to 1.4e-3.
    for w in errors.windows(2) {
        assert!(w[0] / w[1] > 1.8, "not first order: {errors:?}");
    }
    assert!(errors[2] < 1.4e-3, "{errors:?}");
}

#[test]
fn a_network_that_cannot_be_solved_is_refused_with_what_is_wrong() {
    let blood = Blood::default();
    let a = PI * 3e-3 * 3e-3;
    let two = || {
        vec![
            flow(line(0.1, law(a, 300.0), vec![], 1e8), blood, 10),
            flow(line(0.1, law(a, 300.0), vec![], 1e8), blood, 10),
        ]
    };
    let refused = |lines, nodes, joints| match NetworkFlow::try_new(lines, nodes, joints) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted"),
    };
    let e = refused(
        two(),
        vec![NodeKind::Junction],
        vec![joint(0, End::Proximal, 0)],
    );
    assert!(e.contains("joins one line end only"), "{e}");
    let e = refused(
        two(),
        vec![NodeKind::Junction, NodeKind::Junction],
        vec![joint(0, End::Proximal, 0), joint(1, End::Distal, 0)],
    );
    assert!(e.contains("node 1 joins no line"), "{e}");
    let e = refused(
        two(),
        vec![NodeKind::Junction],
        vec![joint(0, End::Proximal, 0), joint(0, End::Proximal, 0)],
    );
    assert!(e.contains("joined twice"), "{e}");
    let e = refused(
        two(),
        vec![NodeKind::Junction],
        vec![joint(0, End::Proximal, 0), joint(5, End::Distal, 0)],
    );
    assert!(e.contains("do not exist"), "{e}");
}

#[test]
fn a_pressure_wave_is_reflected_at_a_junction_as_the_tubes_admittances_say() {
    // Linear acoustics of three tubes meeting at a point, with mass conserved and the pressure
    // continuous there (e.g. Formaggia, Quarteroni and Veneziani 2009, chapter 10): a pressure
    // wave in the parent is reflected by R = (Y1 - Y2 - Y3) / (Y1 + Y2 + Y3) and transmitted by
    // T = 1 + R, each tube's admittance Y = A / (rho c) with c = sqrt(K (n1 + n2) / rho) its
    // wave speed at rest. The wave starts as a right-going 20 Pa Gaussian (dQ = c dA, small
    // against the tubes' K, so linear); inviscid blood, so nothing but the scheme damps it.
    let blood = Blood {
        density_kg_m3: 1050.0,
        kinematic_viscosity_m2_s: 0.0,
    };
    let rho = blood.density_kg_m3;
    let tubes = [(3e-3, 300.0), (2.5e-3, 500.0), (2e-3, 800.0)];
    let speed = |k: f64| (k * (10.0 + 1.5) / rho).sqrt();
    let y: Vec<f64> = (tubes.iter())
        .map(|&(r, k)| PI * r * r / (rho * speed(k)))
        .collect();
    let r_theory = (y[0] - y[1] - y[2]) / (y[0] + y[1] + y[2]);
    let cells = 400;
    let mut lines = Vec::new();
    for (i, &(r, k)) in tubes.iter().enumerate() {
        // Each far end closed by its tube's own impedance, so nothing comes back from it.
        let mut v = line(1.0, law(PI * r * r, k), vec![], 1.0 / y[i]);
        v.inlet = Inlet::Flow { flow_m3_s: 0.0 };
        v.outlet.pressure_pa = 0.0;
        lines.push(flow(v, blood, cells));
    }
    let nodes = vec![NodeKind::Junction];
    let joints = vec![
        joint(0, End::Proximal, 0),
        joint(1, End::Distal, 0),
        joint(2, End::Distal, 0),
    ];
    let mut net = NetworkFlow::try_new(lines, nodes.clone(), joints).unwrap();
    let mut state = rest(&net, &nodes, 0.0);
    let (sigma, x0, dp) = (0.05, 0.4, 20.0);
    let (a0, c0) = (PI * 9e-6, speed(300.0));
    let da = dp * a0 / (300.0 * 11.5);
    let g = |x: f64| (-((x - x0) / sigma).powi(2)).exp();
    let parent = &net.lines()[0];
    let areas: Vec<f64> = (0..cells)
        .map(|i| a0 + da * g(parent.centre_m(i)))
        .collect();
    let flows: Vec<f64> = (0..=cells)
        .map(|f| c0 * da * g(f as f64 * parent.dx_m()))
        .collect();
    state.lines[0] = parent.state(&areas, &flows).unwrap();
    let dt = 1e-4;
    let probe = |line: &VeinFlow, s: &cuffsim_veins::State, x: f64| {
        line.pressure_pa(s, (x / line.dx_m()) as usize, 0.0)
    };
    let (mut incident, mut reflected) = (0.0f64, 0.0f64);
    let mut transmitted = [0.0f64; 2];
    let ext: Vec<Vec<f64>> = net.lines().iter().map(|l| vec![0.0; l.cells()]).collect();
    for k in 1..=(0.5 / dt) as usize {
        let t = k as f64 * dt;
        net.step(&mut state, dt, &ext, &[0.0]).unwrap();
        let lines = net.lines();
        // The probe 0.3 m before the junction: the incident wave passes by 0.25 s, its
        // reflection from 0.3 s.
        let p = probe(&lines[0], &state.lines[0], 0.7);
        if t < 0.25 {
            incident = incident.max(p);
        } else {
            reflected = reflected.max(p);
        }
        for d in 0..2 {
            transmitted[d] = transmitted[d].max(probe(&lines[d + 1], &state.lines[d + 1], 0.3));
        }
    }
    let r_measured = reflected / incident;
    let t_measured = [transmitted[0] / incident, transmitted[1] / incident];
    let ratio_theory = r_theory / (1.0 + r_theory);
    let ratios = t_measured.map(|t| r_measured / t);
    println!(
        "junction: R {r_measured:.4} against {r_theory:.4}; T {:.4} and {:.4} against {:.4}; \
         R / T {:.4} and {:.4} against {ratio_theory:.4}",
        t_measured[0],
        t_measured[1],
        1.0 + r_theory,
        ratios[0],
        ratios[1]
    );
    assert!(
        incident > 0.9 * dp,
        "the wave reaches the probe: {incident}"
    );
    // The scheme damps a wave as it travels (backward Euler): the reflected and transmitted
    // waves, 0.3 m further on than the incident one at its probe, arrive 3-4 % low (measured R
    // 0.1014 against 0.1049, T 1.065 and 1.068 against 1.105; held to 0.01 and 0.06). Their
    // ratio, damped alike, holds the junction's physics: measured within 0.3 % and 0.0 % of
    // R / T, held to 3 %. A junction that lost mass or pressure continuity fails all three.
    assert!(
        (r_measured - r_theory).abs() < 0.01,
        "R {r_measured} against {r_theory}"
    );
    for t in t_measured {
        assert!(
            (t - (1.0 + r_theory)).abs() < 0.06,
            "T {t} against {}",
            1.0 + r_theory
        );
    }
    for ratio in ratios {
        assert!(
            (ratio / ratio_theory - 1.0).abs() < 0.03,
            "R / T {ratio} against {ratio_theory}"
        );
    }
}

#[test]
fn newtons_early_stop_and_first_guess_leave_the_state_of_a_full_convergence() {
    // Newton stops when the error an update leaves, estimated from the last two updates'
    // contraction, is under the tolerance, and starts from the last step's rate carried on.
    // Against a run converged to 1e-13 (where each step's last update is at rounding), the
    // default run must lie within the default tolerance's reach, in fewer iterations than the
    // three a step took when it started from the old state and stopped on the update alone.
    let run = |settings: Settings| {
        let (mut net, nodes) = valved_network(settings);
        let mut state = rest(&net, &nodes, 1200.0);
        let (mut iterations, mut largest) = (0, 0.0f64);
        for k in 1..=400 {
            let before = state.clone();
            let (ext, node_ext) = valved_squeeze(&net, k as f64 * 0.01);
            iterations += net
                .step(&mut state, 0.01, &ext, &node_ext)
                .unwrap()
                .iterations;
            largest = largest.max(net.change(&before, &state));
        }
        (net, state, iterations as f64 / 400.0, largest)
    };
    let (net, state, per_step, largest) = run(Settings::default());
    let tight = Settings {
        tolerance: 1e-13,
        ..Settings::default()
    };
    let (_, reference, tight_per_step, _) = run(tight);
    let error = net.change(&state, &reference);
    println!(
        "early stop: {per_step:.2} iterations a step (converged to 1e-13: {tight_per_step:.2}), \
         {error:.1e} of the scales from the tight run (a step changes up to {largest:.1e})"
    );
    assert!(largest > 1e-3, "the squeeze moves the state: {largest:e}");
    // Measured: see the printed line; the error is held to 4x the measured 7.1e-13, the iterations to
    // about half an iteration above the measured count.
    assert!(error < 3e-12, "{error:e}");
    assert!(per_step < 2.5, "{per_step}");
}
