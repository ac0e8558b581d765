//! Physics checks of the reduced system with lumped tissue (docs/model.md section 4): conservation,
//! equilibria found by an independent root finder, the paper's Fig 10 trends and the valves.

use cuffsim_dynamics::{
    Bladder, EventKind, IntegrationSettings, Network, ShellReading, SimError, Tissue,
    TissueResponse, Trajectory, simulate, simulate_on,
};
use cuffsim_pneumatics::{Air, Inflation, IsoReference, Orifice, Relief, Schedule, Valving};

/// One lumped bladder's parameters, SI.
#[derive(Clone, Copy)]
struct Spec {
    area: f64,
    h0: f64,
    ka: f64,
    ksh: f64,
    ks: f64,
    ca: f64,
    cs: f64,
    q: f64,
    reading: ShellReading,
    schedule: Schedule,
    set_pressure: Option<f64>,
    relief: Option<Relief>,
}

const ORIFICE: Orifice = Orifice {
    sonic_conductance_m3_s_pa: 1.2e-9,
    critical_ratio: 0.5,
    subsonic_index: 0.5,
    laminar_ratio: 0.999,
};

fn paper(reading: ShellReading) -> Spec {
    Spec {
        area: 2.0 * std::f64::consts::PI * 0.055 * 0.2 / 6.0,
        h0: 3e-3,
        ka: 1.5e6,
        ksh: 1e6,
        ks: 5e6,
        ca: 0.0,
        cs: 0.0,
        q: 7e-6,
        reading,
        schedule: Schedule {
            inflate_s: 20.0,
            hold_s: 10.0,
            deflate_s: 8.0,
            cycles: 1,
            delay_s: 0.0,
        },
        set_pressure: None,
        relief: None,
    }
}

fn network(specs: &[Spec], air: Air) -> Network {
    let bladders = specs
        .iter()
        .map(|s| {
            let ws = s.reading.wall_and_shell(s.ka, s.ksh, s.area);
            Bladder {
                area_m2: s.area,
                initial_volume_m3: s.area * s.h0,
                wall_stiffness_pa_m: ws.wall_stiffness_pa_m,
                wall_damping_pa_s_m: s.ca,
                shell_compliance_m3_pa: ws.shell_compliance_m3_pa,
                schedule: s.schedule,
                valving: Valving {
                    inflation: Inflation::Pump {
                        mass_flow_kg_s: s.q,
                    },
                    set_pressure_pa: s.set_pressure,
                    relief: s.relief,
                    exhaust: ORIFICE,
                    leak: None,
                },
            }
        })
        .collect();
    let areas: Vec<f64> = specs.iter().map(|s| s.area).collect();
    let ks: Vec<f64> = specs.iter().map(|s| s.ks).collect();
    let cs: Vec<f64> = specs.iter().map(|s| s.cs).collect();
    Network {
        air,
        reference: IsoReference::default(),
        bladders,
        tissue: Tissue::lumped(&areas, &ks, &cs),
    }
}

fn solver(rtol: f64) -> IntegrationSettings {
    IntegrationSettings {
        rtol,
        ..IntegrationSettings::default()
    }
}

fn run(spec: Spec, rtol: f64) -> (Network, Trajectory) {
    let net = network(&[spec], Air::default());
    let tr = simulate(&net, &solver(rtol)).unwrap();
    (net, tr)
}

fn at(tr: &Trajectory, t: f64) -> usize {
    tr.time_s
        .iter()
        .position(|&x| (x - t).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no sample at {t}"))
}

#[test]
fn pump_inflation_adds_exactly_q_times_t() {
    for reading in [ShellReading::Series, ShellReading::Laminated] {
        let s = paper(reading);
        let (net, tr) = run(s, 1e-9);
        let m0 = net.rest_mass_kg(0);
        let m = tr.bladders[0].mass_kg[at(&tr, 20.0)];
        let expected = m0 + s.q * 20.0;
        assert!((m - expected).abs() <= 1e-9 * expected, "{m} vs {expected}");
        // And the hold keeps it (no leak).
        let m_hold = tr.bladders[0].mass_kg[at(&tr, 30.0)];
        assert!((m_hold - expected).abs() <= 1e-9 * expected);
    }
}

#[test]
fn long_deflation_returns_to_the_rest_mass() {
    let mut s = paper(ShellReading::Series);
    s.schedule.deflate_s = 60.0;
    let (net, tr) = run(s, 1e-9);
    let m0 = net.rest_mass_kg(0);
    let m_end = *tr.bladders[0].mass_kg.last().unwrap();
    assert!((m_end - m0).abs() <= 1e-7 * m0, "m_end {m_end} vs m0 {m0}");
    let p_end = *tr.bladders[0].p_pa.last().unwrap();
    assert!(p_end.abs() < 1e-2, "residual pressure {p_end} Pa");
    assert!(tr.bladders[0].mass_kg.iter().all(|&m| m > 0.0));
}

#[test]
fn gas_law_holds_on_every_sample() {
    let air = Air::default();
    for reading in [ShellReading::Series, ShellReading::Laminated] {
        let (net, tr) = run(paper(reading), 1e-8);
        let b = &net.bladders[0];
        for i in 0..tr.time_s.len() {
            let s = &tr.bladders[0];
            let v =
                b.initial_volume_m3 + b.area_m2 * s.y_m[i] + b.shell_compliance_m3_pa * s.p_pa[i];
            let m = air.mass(air.p_atm_pa + s.p_pa[i], v, air.temperature_k);
            assert!(
                (m - s.mass_kg[i]).abs() <= 1e-9 * s.mass_kg[i],
                "t = {}",
                tr.time_s[i]
            );
        }
    }
}

/// Gauge pressure of mass m at equilibrium, by bisection on the scalar gas law (docs/model.md
/// section 4): (p_atm + p) A (h0 + p / (K_w + K_s) + V_shell / A) = m R T.
fn equilibrium_pressure(air: &Air, s: &Spec, m: f64) -> f64 {
    let ws = s.reading.wall_and_shell(s.ka, s.ksh, s.area);
    let kw = ws.wall_stiffness_pa_m;
    let f = |p: f64| {
        (air.p_atm_pa + p) * (s.area * (s.h0 + p / (kw + s.ks)) + ws.shell_compliance_m3_pa * p)
            - m * air.gas_constant_j_kg_k * air.temperature_k
    };
    let (mut lo, mut hi) = (0.0, 1e7);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    0.5 * (lo + hi)
}

#[test]
fn damped_hold_settles_on_the_static_equilibrium() {
    let air = Air::default();
    for reading in [ShellReading::Series, ShellReading::Laminated] {
        let mut s = paper(reading);
        s.ca = 2e6; // Pa s/m: a wall time scale C_a / K_w near 1 s
        s.cs = 2.5e6; // tau = C_s / K_s = 0.5 s
        s.schedule.hold_s = 120.0;
        let (net, tr) = run(s, 1e-11);
        let i = at(&tr, 140.0);
        let sb = &tr.bladders[0];
        let p_eq = equilibrium_pressure(&air, &s, sb.mass_kg[i]);
        let kw = net.bladders[0].wall_stiffness_pa_m;
        assert!(
            (sb.p_pa[i] - p_eq).abs() <= 1e-9 * p_eq,
            "{reading:?}: p {} vs {p_eq}",
            sb.p_pa[i]
        );
        let y_eq = p_eq / (kw + s.ks);
        assert!(
            (sb.y_m[i] - y_eq).abs() <= 1e-9 * y_eq,
            "{reading:?}: y {} vs {y_eq}",
            sb.y_m[i]
        );
        // Damping delays the rise: at the end of inflation the damped run is not yet there.
        let j = at(&tr, 20.0);
        let undamped = run(paper(reading), 1e-9).1;
        assert!(sb.y_m[j] < undamped.bladders[0].y_m[j]);
    }
}

/// Peak p, y, pc of one run.
fn peaks(s: Spec) -> [f64; 3] {
    let (_, tr) = run(s, 1e-7);
    let b = &tr.bladders[0];
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    [max(&b.p_pa), max(&b.y_m), max(&b.pc_pa)]
}

/// Check the sign of d(peak)/d(parameter) over a sweep: +1 rising, -1 falling, for p, y, pc.
fn trend(name: &str, base: Spec, values: &[f64], set: impl Fn(&mut Spec, f64), signs: [i32; 3]) {
    let series: Vec<[f64; 3]> = values
        .iter()
        .map(|&v| {
            let mut s = base;
            set(&mut s, v);
            peaks(s)
        })
        .collect();
    for w in series.windows(2) {
        for (q, &sign) in ["p", "y", "pc"].iter().zip(&signs) {
            let i = ["p", "y", "pc"].iter().position(|x| x == q).unwrap();
            let d = w[1][i] - w[0][i];
            assert!(
                d * f64::from(sign) > 0.0,
                "{name}: peak {q} should {} but went {:e} -> {:e}",
                if sign > 0 { "rise" } else { "fall" },
                w[0][i],
                w[1][i]
            );
        }
    }
}

#[test]
fn fig10_trends_laminated_reading() {
    let b = paper(ShellReading::Laminated);
    let stiff = [1e5, 1e6, 3e6, 1e7];
    trend("laminated K_a", b, &stiff, |s, v| s.ka = v, [1, -1, -1]);
    trend("laminated K_sh", b, &stiff, |s, v| s.ksh = v, [1, -1, -1]);
    trend("laminated K_s", b, &stiff, |s, v| s.ks = v, [1, -1, 1]);
    trend(
        "laminated A",
        b,
        &[0.005, 0.01, 0.02, 0.04],
        |s, v| s.area = v,
        [-1, -1, -1],
    );
    trend(
        "laminated h0",
        b,
        &[1e-3, 2e-3, 4e-3, 8e-3],
        |s, v| s.h0 = v,
        [-1, -1, -1],
    );
    trend(
        "laminated Q",
        b,
        &[2e-6, 4e-6, 7e-6, 1e-5],
        |s, v| s.q = v,
        [1, 1, 1],
    );
}

#[test]
fn fig10_trends_series_reading() {
    let b = paper(ShellReading::Series);
    let stiff = [1e5, 1e6, 3e6, 1e7];
    trend("series K_a", b, &stiff, |s, v| s.ka = v, [1, -1, -1]);
    trend("series K_sh", b, &stiff, |s, v| s.ksh = v, [1, 1, 1]);
    trend("series K_s", b, &stiff, |s, v| s.ks = v, [1, -1, 1]);
    trend(
        "series A",
        b,
        &[0.005, 0.01, 0.02, 0.04],
        |s, v| s.area = v,
        [-1, -1, -1],
    );
    trend(
        "series h0",
        b,
        &[1e-3, 2e-3, 4e-3, 8e-3],
        |s, v| s.h0 = v,
        [-1, -1, -1],
    );
    trend(
        "series Q",
        b,
        &[2e-6, 4e-6, 7e-6, 1e-5],
        |s, v| s.q = v,
        [1, 1, 1],
    );
}

#[test]
fn pressure_controlled_inflation_stops_at_the_set_pressure() {
    for (cs, ca) in [(0.0, 0.0), (2.5e6, 0.0), (0.0, 1e6)] {
        let mut s = paper(ShellReading::Laminated);
        s.set_pressure = Some(30e3);
        s.cs = cs;
        s.ca = ca;
        let (_, tr) = run(s, 1e-9);
        assert_eq!(tr.events.len(), 1, "{:?}", tr.events);
        let e = tr.events[0];
        assert!(
            (e.pressure_pa - 30e3).abs() <= 1e-6 * 30e3,
            "event at {} Pa",
            e.pressure_pa
        );
        assert!(e.time_s > 0.0 && e.time_s < 20.0);
        let peak = tr.bladders[0].p_pa.iter().copied().fold(0.0, f64::max);
        assert!(
            peak <= 30e3 * (1.0 + 1e-6),
            "peak {peak} above the set pressure"
        );
        // The valve closed: no flow after the event until deflation.
        let i = at(&tr, e.time_s);
        let j = at(&tr, 30.0);
        assert!(tr.bladders[0].flow_kg_s[i + 1..j].iter().all(|&q| q == 0.0));
    }
}

#[test]
fn relief_valve_caps_the_pressure() {
    let mut s = paper(ShellReading::Laminated);
    let g = 1e-8;
    s.relief = Some(Relief {
        pressure_pa: 25e3,
        conductance_kg_s_pa: g,
    });
    let (_, tr) = run(s, 1e-9);
    let peak = tr.bladders[0].p_pa.iter().copied().fold(0.0, f64::max);
    // At steady venting the relief carries the whole pump flow: p = p_relief + Q / g.
    let cap = 25e3 + s.q / g;
    assert!(
        peak <= cap * (1.0 + 1e-6) && peak > 25e3,
        "peak {peak}, cap {cap}"
    );
    let i = at(&tr, 20.0);
    assert!(
        (tr.bladders[0].p_pa[i] - cap).abs() < 1e-3 * cap,
        "{}",
        tr.bladders[0].p_pa[i]
    );
}

#[test]
fn sequential_delays_shift_each_bladder() {
    let specs: Vec<Spec> = (0..3)
        .map(|k| {
            let mut s = paper(ShellReading::Series);
            s.schedule.delay_s = 2.0 * k as f64;
            s
        })
        .collect();
    let net = network(&specs, Air::default());
    let tr = simulate(&net, &solver(1e-9)).unwrap();
    for k in 0..3 {
        let delay = 2.0 * k as f64;
        let b = &tr.bladders[k];
        for (i, &t) in tr.time_s.iter().enumerate() {
            if t <= delay {
                assert_eq!(
                    b.p_pa[i], 0.0,
                    "bladder {k} pressurised before its delay at t = {t}"
                );
            }
        }
        // Uncoupled identical bladders: bladder k at t + delay equals bladder 0 at t.
        let i0 = at(&tr, 10.0);
        let ik = at(&tr, 10.0 + delay);
        assert!((b.p_pa[ik] - tr.bladders[0].p_pa[i0]).abs() <= 1e-6 * tr.bladders[0].p_pa[i0]);
    }
}

#[test]
fn adiabatic_rigid_bladder_matches_energy_balance() {
    // Rigid chamber (tissue and wall practically rigid), n = gamma: dP/dt = gamma R T_in Q / V.
    let air = Air {
        polytropic_index: 1.4,
        ..Air::default()
    };
    let mut s = paper(ShellReading::Laminated);
    // y = p / (K_w + K_s) = 2e-14 m: a relative volume change of 1e-11.
    s.ks = 1e19;
    s.ka = 1e19;
    let net = network(&[s], air);
    let tr = simulate(&net, &solver(1e-10)).unwrap();
    let v = s.area * s.h0;
    let i = at(&tr, 20.0);
    let expected = 1.4 * air.gas_constant_j_kg_k * air.temperature_k * s.q * 20.0 / v;
    let p = tr.bladders[0].p_pa[i];
    assert!((p - expected).abs() <= 1e-8 * expected, "{p} vs {expected}");
    // The gas heats: T = P V / (m R) above the supply temperature.
    let m = tr.bladders[0].mass_kg[i];
    let t_gas = (air.p_atm_pa + p) * v / (m * air.gas_constant_j_kg_k);
    assert!(t_gas > air.temperature_k + 10.0);
}

#[test]
fn supply_inflation_settles_at_the_supply_pressure() {
    let mut net = network(&[paper(ShellReading::Series)], Air::default());
    net.bladders[0].valving.inflation = Inflation::Supply {
        pressure_pa: 20e3,
        orifice: ORIFICE,
    };
    let tr = simulate(&net, &solver(1e-9)).unwrap();
    let p = tr.bladders[0].p_pa[at(&tr, 20.0)];
    assert!((p - 20e3).abs() < 1.0, "p at end of inflation {p}");
}

/// Two bladders with strong negative cross-talk (C_12 = -0.5 C_11); bladder 2 vents from the
/// start, so its gas cannot resist when bladder 1 pushes its skin outward.
fn squeezed_pair() -> Network {
    let mut a = paper(ShellReading::Laminated);
    a.schedule.hold_s = 0.0;
    let mut b = a;
    b.h0 = 1e-4;
    b.schedule = Schedule {
        inflate_s: 0.0,
        hold_s: 0.0,
        deflate_s: 28.0,
        cycles: 1,
        delay_s: 0.0,
    };
    let mut net = network(&[a, b], Air::default());
    let c11 = net.tissue.compliance_m3_pa[0];
    net.tissue.compliance_m3_pa[1] = -0.5 * c11;
    net.tissue.compliance_m3_pa[2] = -0.5 * c11;
    net
}

/// Wall contact (docs/model.md section 8): bladder 1 inflates and pushes the skin under
/// bladder 2 outward until bladder 2's walls touch; its walls then carry the skin and its gas
/// is at atmospheric pressure, and they part again as bladder 1 deflates. At every sample the
/// run's contact pressures and displacements are the complementarity solution of the same C
/// at the sampled gas pressures, found here by trying the states of bladder 2: open,
/// `p_k = pc_k + K_w y_k` for both (feasible while pc_2 >= 0 and V0_2 + A y_2 >= V_c); flat,
/// the same for bladder 1 and `V0_2 + A y_2 = V_c` with a wall pressure
/// `pc_2 - (p_2 - K_w y_2) >= 0`; lifted, `pc_2 = 0` with the gap `y_2 - p_2 / K_w >= 0`;
/// `y = C pc / A`. Each 2x2 system is solved by Cramer's rule.
#[test]
fn a_bladder_squeezed_flat_carries_the_skin_on_its_walls() {
    let net = squeezed_pair();
    let tr = simulate(&net, &solver(1e-10)).unwrap();
    let c = &net.tissue.compliance_m3_pa;
    let area = net.bladders[0].area_m2;
    let kw = net.bladders[0].wall_stiffness_pa_m;
    let v0 = net.bladders[1].initial_volume_m3;
    let v_c = 1e-3 * v0; // FLAT_FRACTION, the walls' contact volume
    let cramer = |m: [f64; 4], r: [f64; 2]| {
        let det = m[0] * m[3] - m[1] * m[2];
        [
            (r[0] * m[3] - m[1] * r[1]) / det,
            (m[0] * r[1] - m[2] * r[0]) / det,
        ]
    };
    let (mut worst, mut flat_samples) = (0.0f64, 0);
    for i in 0..tr.time_s.len() {
        let p = [tr.bladders[0].p_pa[i], tr.bladders[1].p_pa[i]];
        // Open: (I + K_w C / A) pc = p.
        let m_open = [
            1.0 + kw * c[0] / area,
            kw * c[1] / area,
            kw * c[2] / area,
            1.0 + kw * c[3] / area,
        ];
        let pc_open = cramer(m_open, p);
        let base_open = v0 + c[2] * pc_open[0] + c[3] * pc_open[1];
        let pc = if pc_open[1] < 0.0 {
            // Lifted: pc_2 = 0, and the skin's gap y_2 - p_2 / K_w >= 0.
            let pc = [p[0] / m_open[0], 0.0];
            let gap = c[2] * pc[0] / area - p[1] / kw;
            assert!(gap >= -1e-12, "neither state at sample {i}: gap {gap} m");
            pc
        } else if base_open >= v_c * (1.0 - 1e-6) {
            pc_open
        } else {
            // Flat: row 2 is (C pc)_2 = V_c - V0.
            let pc = cramer([m_open[0], m_open[1], c[2], c[3]], [p[0], v_c - v0]);
            let y2 = (c[2] * pc[0] + c[3] * pc[1]) / area;
            let wall = pc[1] - (p[1] - kw * y2);
            assert!(wall >= -1e-6, "neither state at sample {i}: wall {wall} Pa");
            flat_samples += 1;
            // At the vent's pressure, to the gas law's round-off (1e-11 of P).
            assert!(
                p[1].abs() < 1e-5,
                "gas between touching walls at {} Pa",
                p[1]
            );
            pc
        };
        let y = [
            (c[0] * pc[0] + c[1] * pc[1]) / area,
            (c[2] * pc[0] + c[3] * pc[1]) / area,
        ];
        for k in 0..2 {
            let s = &tr.bladders[k];
            worst = worst
                .max((s.pc_pa[i] - pc[k]).abs() / 1e3)
                .max((s.y_m[i] - y[k]).abs() / 1e-3);
        }
    }
    let kinds: Vec<String> = (tr.events.iter())
        .map(|e| format!("{:?} {} at {:.4} s", e.kind, e.bladder, e.time_s))
        .collect();
    println!(
        "largest difference from the complementarity solution: {worst:.1e} (of 1 kPa, 1 mm); \
         bladder 2 flat at {flat_samples} of {} samples; events {kinds:?}",
        tr.time_s.len()
    );
    // Measured 1.4e-9; held to 3x.
    assert!(worst < 5e-9, "{worst}");
    assert!(flat_samples > 100, "bladder 2 never went flat");
    let of_2: Vec<EventKind> = (tr.events.iter())
        .filter(|e| e.bladder == 2)
        .map(|e| e.kind)
        .collect();
    // Flat, open again, and the skin leaves it as bladder 1's load falls.
    assert!(
        of_2.starts_with(&[
            EventKind::SqueezedFlat,
            EventKind::Reopened,
            EventKind::LiftOff
        ]),
        "{kinds:?}"
    );
    // The walls part during bladder 1's deflation, not before.
    let reopened = tr
        .events
        .iter()
        .find(|e| e.kind == EventKind::Reopened)
        .unwrap();
    assert!(
        reopened.time_s > 20.0 && reopened.time_s < 28.0,
        "{kinds:?}"
    );
}

/// Where wall contact is not modelled (a bladder with a rate term: its load is a state, not
/// a constraint's multiplier) a bladder squeezed flat stops the run with an error naming it.
#[test]
fn a_bladder_squeezed_flat_without_wall_contact_is_an_error() {
    let mut net = squeezed_pair();
    for b in &mut net.bladders {
        b.wall_damping_pa_s_m = 1e4;
    }
    let err = simulate(&net, &solver(1e-8)).unwrap_err();
    assert!(
        matches!(err, SimError::SqueezedFlat { bladder: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("squeezed flat"), "{err}");
}

#[test]
fn paper_scale_is_reproduced() {
    // The bundled paper study's values: peak p about 45 kPa and y about 6 mm (paper Fig 10f).
    let (_, tr) = run(paper(ShellReading::Laminated), 1e-8);
    let b = &tr.bladders[0];
    let p = b.p_pa.iter().copied().fold(0.0, f64::max);
    let y = b.y_m.iter().copied().fold(0.0, f64::max);
    // The closed form at the end of the pump's inflation (C_a = C_s = 0, isothermal, the
    // laminated reading: y = p / (K_a + K_sh + K_s)): (p_atm + p) A (h0 + y) = (m0 + Q t) R T,
    // a quadratic in p, solved with Python 3.11 for A = 2 pi 0.055 0.2 / 6 m^2, h0 = 3 mm,
    // K = 7.5e6 Pa/m, Q = 7e-6 kg/s, t = 20 s, p_atm = 101325 Pa, R = 287.05, T = 293.15 K:
    // p = 45341.927993 Pa, y = 6.0455904 mm.
    let (p_exact, y_exact) = (45_341.927_993_054_305, 6.045_590_399_073_908e-3);
    println!("peak p {p} Pa (closed form {p_exact}), peak y {y} m (closed form {y_exact})");
    // Measured within 1e-15: the pump's mass is linear in time, which every Runge-Kutta step
    // integrates exactly, and p(m) is solved in closed form. Held to 1e-12.
    assert!((p - p_exact).abs() < 1e-12 * p_exact, "peak p {p}");
    assert!((y - y_exact).abs() < 1e-12 * y_exact, "peak y {y}");
}

/// A linear tissue seen as a nonlinear one: the integrator then reads its Jacobian at every
/// Newton iteration instead of once. Same answers. With `chord` it asks for the chord
/// iteration (`TissueResponse::reuse_jacobian`).
struct AsNonlinear<'a> {
    tissue: &'a Tissue,
    chord: bool,
}

impl TissueResponse for AsNonlinear<'_> {
    fn footprints(&self) -> usize {
        self.tissue.footprints()
    }
    fn retardation_s(&self) -> &[f64] {
        self.tissue.retardation_s()
    }
    fn volumes(&self, z: &[f64], dv: &mut [f64]) {
        self.tissue.volumes(z, dv)
    }
    fn jacobian(&self, z: &[f64], jac: &mut [f64]) {
        self.tissue.jacobian(z, jac)
    }
    fn is_linear(&self) -> bool {
        false
    }
    fn reuse_jacobian(&self) -> bool {
        self.chord
    }
}

/// The tissue interface changes nothing. Six paper bladders, inflated
/// one after another, on a coupled C (neighbours' cross-talk -0.1 of the diagonal), run as
/// today and through the nonlinear path of the interface: every series equal to 1e-12 of its
/// largest value.
#[test]
fn a_linear_tissue_through_the_nonlinear_path_is_the_same_run() {
    let specs: Vec<Spec> = (0..6)
        .map(|k| {
            let mut s = paper(ShellReading::Laminated);
            s.schedule.delay_s = 2.0 * k as f64;
            s
        })
        .collect();
    let mut net = network(&specs, Air::default());
    let c = net.tissue.compliance_m3_pa.clone();
    for k in 0..5 {
        let x = -0.1 * c[k * 6 + k];
        net.tissue.compliance_m3_pa[k * 6 + k + 1] = x;
        net.tissue.compliance_m3_pa[(k + 1) * 6 + k] = x;
    }
    let linear = simulate(&net, &solver(1e-9)).unwrap();
    let through = simulate_on(
        &net,
        &AsNonlinear {
            tissue: &net.tissue,
            chord: false,
        },
        &solver(1e-9),
    )
    .unwrap();
    assert_eq!(linear.time_s, through.time_s);
    let mut worst = 0.0f64;
    for (a, b) in linear.bladders.iter().zip(&through.bladders) {
        for (x, y) in [(&a.p_pa, &b.p_pa), (&a.pc_pa, &b.pc_pa), (&a.y_m, &b.y_m)] {
            let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (u, v) in x.iter().zip(y) {
                worst = worst.max((u - v).abs() / scale);
            }
        }
    }
    println!("linear path against the nonlinear one: {worst:.1e} of each series' largest value");
    assert!(worst < 1e-12, "{worst}");
    // With the chord iteration a costly Jacobian asks for (TissueResponse::reuse_jacobian)
    // the loads agree to Newton's tolerance, so the run to the integrator's: the same
    // samples, the events within microseconds.
    let chord = simulate_on(
        &net,
        &AsNonlinear {
            tissue: &net.tissue,
            chord: true,
        },
        &solver(1e-9),
    )
    .unwrap();
    assert_eq!(linear.time_s.len(), chord.time_s.len());
    let (mut worst, mut times) = (0.0f64, 0.0f64);
    for (a, b) in linear.time_s.iter().zip(&chord.time_s) {
        times = times.max((a - b).abs());
    }
    for (a, b) in linear.bladders.iter().zip(&chord.bladders) {
        for (x, y) in [(&a.p_pa, &b.p_pa), (&a.pc_pa, &b.pc_pa), (&a.y_m, &b.y_m)] {
            let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (u, v) in x.iter().zip(y) {
                worst = worst.max((u - v).abs() / scale);
            }
        }
    }
    println!("chord iteration: {worst:.1e} of each series' largest value, times {times:.1e} s");
    // Measured 2.9e-9 (rtol 1e-9) and 2.0e-6 s (1.0e-8 and 2.2e-6 s when the chord kept its
    // Jacobian down to a contraction of 5x per iteration instead of 100x); held to 3x.
    assert!(worst < 9e-9 && times < 6e-6, "{worst} {times}");
}

/// A stiffening tissue, `y(z) = (z / K_s) / (1 + z / z0)` under one bladder (z0 = 20 kPa): the
/// integrator's state at the end of the hold is the static equilibrium of the gas in it,
/// `(p_atm + p)(A (h0 + y) + s p) = m R T` with `p = z + K_w y(z)`, found here by bisection on
/// z; and it takes more pressure than the linear tissue for the same gas.
#[test]
fn a_nonlinear_tissue_holds_at_its_own_equilibrium() {
    struct Stiffening {
        area_m2: f64,
        ks: f64,
        z0: f64,
        tau: Vec<f64>,
    }
    impl TissueResponse for Stiffening {
        fn footprints(&self) -> usize {
            1
        }
        fn retardation_s(&self) -> &[f64] {
            &self.tau
        }
        fn volumes(&self, z: &[f64], dv: &mut [f64]) {
            dv[0] = self.area_m2 * z[0] / self.ks / (1.0 + z[0] / self.z0);
        }
        fn jacobian(&self, z: &[f64], jac: &mut [f64]) {
            jac[0] = self.area_m2 / self.ks / (1.0 + z[0] / self.z0).powi(2);
        }
        fn is_linear(&self) -> bool {
            false
        }
    }
    let s = paper(ShellReading::Series);
    let net = network(&[s], Air::default());
    let tissue = Stiffening {
        area_m2: s.area,
        ks: s.ks,
        z0: 20e3,
        tau: vec![0.0],
    };
    let tr = simulate_on(&net, &tissue, &solver(1e-10)).unwrap();
    let i = at(&tr, 30.0);
    let b = &tr.bladders[0];
    let (air, kw, shell) = (
        Air::default(),
        net.bladders[0].wall_stiffness_pa_m,
        net.bladders[0].shell_compliance_m3_pa,
    );
    let y_of = |z: f64| z / s.ks / (1.0 + z / 20e3);
    let residual = |z: f64| {
        let p = z + kw * y_of(z);
        (air.p_atm_pa + p) * (s.area * (s.h0 + y_of(z)) + shell * p)
            - b.mass_kg[i] * air.gas_constant_j_kg_k * air.temperature_k
    };
    let (mut lo, mut hi) = (0.0, 1e6);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if residual(mid) > 0.0 {
            hi = mid
        } else {
            lo = mid
        }
    }
    let z = 0.5 * (lo + hi);
    let p = z + kw * y_of(z);
    println!(
        "hold end: p {:.6} kPa vs {:.6} kPa by bisection; y {:.6} mm vs {:.6} mm",
        b.p_pa[i] * 1e-3,
        p * 1e-3,
        b.y_m[i] * 1e3,
        y_of(z) * 1e3
    );
    assert!((b.p_pa[i] - p).abs() <= 1e-9 * p, "{} vs {p}", b.p_pa[i]);
    assert!((b.y_m[i] - y_of(z)).abs() <= 1e-9 * y_of(z));
    assert!((b.pc_pa[i] - z).abs() <= 1e-9 * z);
    let linear = simulate(&net, &solver(1e-10)).unwrap();
    assert!(
        linear.bladders[0].p_pa[i] < b.p_pa[i],
        "a stiffer tissue takes more pressure"
    );
    // With a rate term the load would enter the rate matrix: refused, not approximated.
    let damped = Stiffening {
        tau: vec![0.5],
        ..tissue
    };
    let err = simulate_on(&net, &damped, &solver(1e-8)).unwrap_err();
    assert!(err.to_string().contains("no rate term"), "{err}");
}

/// Unilateral contact (docs/model.md section 8): two bladders on a tissue where loading one draws the skin
/// under the other inward (C_12 = 0.4 C_11). Bladder 2 waits 10 s at rest, so the skin leaves
/// it (pc would otherwise turn tensile), then inflates until its wall meets the skin again,
/// and lifts off once more as bladder 1's load persists while it deflates. At every sample the
/// run's contact pressures and skin displacements are the solution of the linear
/// complementarity problem of the same C at the sampled gas pressures, found here by trying
/// each contact set: in contact `p_k = pc_k + K_w y_k`, lifted `pc_k = 0` with the gap
/// `y_k - p_k / K_w >= 0`, `y = C pc / A`.
#[test]
fn contact_is_unilateral_and_the_loads_solve_the_complementarity_problem() {
    let mut a = paper(ShellReading::Laminated);
    a.schedule.hold_s = 20.0;
    let mut b = paper(ShellReading::Laminated);
    b.schedule.delay_s = 10.0;
    b.schedule.inflate_s = 10.0;
    b.q = 5e-6;
    let mut net = network(&[a, b], Air::default());
    let c11 = net.tissue.compliance_m3_pa[0];
    net.tissue.compliance_m3_pa[1] = 0.4 * c11;
    net.tissue.compliance_m3_pa[2] = 0.4 * c11;
    let tr = simulate(&net, &solver(1e-10)).unwrap();
    let c = &net.tissue.compliance_m3_pa;
    let (area, kw) = (a.area, net.bladders[0].wall_stiffness_pa_m);
    let mut worst = 0.0f64;
    let mut lifted_samples = 0;
    for i in 0..tr.time_s.len() {
        let p = [tr.bladders[0].p_pa[i], tr.bladders[1].p_pa[i]];
        // Each contact set S: pc_k = 0 off S; on S, p_k = pc_k + K_w (C pc)_k / A.
        let mut found = None;
        for set in [[true, true], [true, false], [false, true], [false, false]] {
            let m = |r: usize, s: usize| f64::from(u8::from(r == s)) + kw * c[r * 2 + s] / area;
            let pc = match set {
                [true, true] => {
                    let det = m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0);
                    [
                        (p[0] * m(1, 1) - m(0, 1) * p[1]) / det,
                        (m(0, 0) * p[1] - m(1, 0) * p[0]) / det,
                    ]
                }
                [true, false] => [p[0] / m(0, 0), 0.0],
                [false, true] => [0.0, p[1] / m(1, 1)],
                [false, false] => [0.0, 0.0],
            };
            let y = [
                (c[0] * pc[0] + c[1] * pc[1]) / area,
                (c[2] * pc[0] + c[3] * pc[1]) / area,
            ];
            let feasible = (0..2).all(|k| {
                if set[k] {
                    pc[k] >= -1e-9
                } else {
                    y[k] - p[k] / kw >= -1e-15
                }
            });
            if feasible {
                found = Some((set, pc, y));
                break;
            }
        }
        let (set, pc, y) = found.unwrap_or_else(|| panic!("no contact set at sample {i}"));
        if !set[1] {
            lifted_samples += 1;
        }
        for k in 0..2 {
            let s = &tr.bladders[k];
            assert!(s.pc_pa[i] >= 0.0, "tensile contact at sample {i}");
            worst = worst
                .max((s.pc_pa[i] - pc[k]).abs() / 1e3)
                .max((s.y_m[i] - y[k]).abs() / 1e-3);
        }
    }
    let kinds: Vec<String> = (tr.events.iter())
        .map(|e| format!("{:?} {} at {:.4} s", e.kind, e.bladder, e.time_s))
        .collect();
    println!(
        "largest difference from the LCP: {worst:.1e} (of 1 kPa, 1 mm); bladder 2 lifted at {lifted_samples} of {} samples; events {kinds:?}",
        tr.time_s.len()
    );
    // Measured 5.9e-12; held to 3x.
    assert!(worst < 2e-11, "{worst}");
    assert!(lifted_samples > 100, "bladder 2 never lifted off");
    let of_2: Vec<EventKind> = (tr.events.iter())
        .filter(|e| e.bladder == 2)
        .map(|e| e.kind)
        .collect();
    assert!(
        of_2.starts_with(&[EventKind::LiftOff, EventKind::TouchDown, EventKind::LiftOff]),
        "{kinds:?}"
    );
}

/// Unilateral contact reads the skin's gap from the wall's spring, so a bladder coupled to a
/// neighbour through the tissue and without a wall stiffness is refused, naming it and the
/// neighbour, where it used to run with contact left bilateral (its contact pressure followed
/// its gas below atmospheric with no lift-off). The same pair with K_w > 0 runs, and a single
/// bladder (nothing to lift it) runs with K_w = 0.
#[test]
fn a_coupled_bladder_without_wall_stiffness_is_refused() {
    let mut spec = paper(ShellReading::Series);
    spec.ka = 0.0;
    let mut net = network(&[spec, spec], Air::default());
    let c11 = net.tissue.compliance_m3_pa[0];
    net.tissue.compliance_m3_pa[1] = 0.4 * c11;
    net.tissue.compliance_m3_pa[2] = 0.4 * c11;
    let err = simulate(&net, &solver(1e-8)).unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, SimError::Network(_))
            && text.contains("bladder 1 has no wall stiffness")
            && text.contains("to bladder 2"),
        "{text}"
    );
    for b in &mut net.bladders {
        b.wall_stiffness_pa_m = 1.5e6;
    }
    simulate(&net, &solver(1e-8)).unwrap();
    let (single, _) = run(spec, 1e-8);
    assert_eq!(single.bladders[0].wall_stiffness_pa_m, 0.0);
}

/// The integrator holds a tissue's loads to the range it answers for at both ends, as the
/// reduced model does: a tissue that answers for [0, 1 MPa] and holds its footprint 0.1 mm in
/// at zero load, so that at rest the gas, expanded into it, and the wall's spring pull the skin
/// with a negative load, stops at its first sample, naming the bladder and the load (a check
/// of the top alone let it run).
#[test]
fn a_load_below_the_tissues_range_stops_the_run() {
    struct Ranged {
        area_m2: f64,
        ks: f64,
        tau: Vec<f64>,
    }
    const D0_M: f64 = 1e-4;
    impl TissueResponse for Ranged {
        fn footprints(&self) -> usize {
            1
        }
        fn retardation_s(&self) -> &[f64] {
            &self.tau
        }
        fn volumes(&self, z: &[f64], dv: &mut [f64]) {
            dv[0] = self.area_m2 * (z[0] / self.ks + D0_M);
        }
        fn jacobian(&self, _z: &[f64], jac: &mut [f64]) {
            jac[0] = self.area_m2 / self.ks;
        }
        fn is_linear(&self) -> bool {
            false
        }
        fn load_range(&self) -> Option<cuffsim_dynamics::LoadRange> {
            Some(cuffsim_dynamics::LoadRange { top_pa: 1e6 })
        }
    }
    let s = paper(ShellReading::Series);
    let net = network(&[s], Air::default());
    let tissue = Ranged {
        area_m2: s.area,
        ks: s.ks,
        tau: vec![0.0],
    };
    let err = simulate_on(&net, &tissue, &solver(1e-8)).unwrap_err();
    let text = err.to_string();
    match err {
        SimError::TissueRange {
            bladder,
            load_pa,
            time_s,
            ..
        } => {
            assert_eq!((bladder, time_s), (1, 0.0), "{text}");
            assert!(load_pa < -100.0, "{text}");
            assert!(text.contains("outside the 0 to 1000000 Pa"), "{text}");
        }
        other => panic!("{other}"),
    }
    let range = cuffsim_dynamics::LoadRange { top_pa: 1e3 };
    assert!(range.contains(0.0) && range.contains(1e3) && range.contains(-1e-7));
    assert!(!range.contains(-1e-5) && !range.contains(1e3 + 1e-5));
}
