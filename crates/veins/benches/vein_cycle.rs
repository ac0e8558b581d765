//! The vein model's cost per 38 s cycle (the target: <= 20 ms with 100 stations per
//! line). A 0.4 m deep calf vein on 100 cells, squeezed along its middle by an IPC-like
//! external pressure (6 kPa, 11 s inflation ramp, 6 s hold, 1 s release, 20 s refill), stepped
//! by backward Euler at 10 ms. Prints the time per cycle (best of 5), the steps, the Newton
//! iterations and the volume expelled.
//!
//! Run: `cargo bench -p cuffsim-veins --bench vein_cycle`.

use cuffsim_veins::{Blood, Inlet, Outlet, Settings, TubeLaw, ValveLaw, Vein, VeinFlow};
use std::time::Instant;

fn main() {
    let cells = 100;
    let vein = Vein {
        length_m: 0.4,
        law: TubeLaw::shapiro(4e-3, 50.0),
        valves_m: vec![0.1, 0.2, 0.3],
        valve: ValveLaw {
            open_resistance_pa_s_m3: 1e5,
            leak_conductance_m3_s_pa: 1e-11,
        },
        incline: 0.0,
        inlet: Inlet::Pressure {
            pressure_pa: 2000.0,
            resistance_pa_s_m3: 5e8,
        },
        outlet: Outlet {
            pressure_pa: 1300.0,
            resistance_pa_s_m3: 2e8,
        },
    };
    let mut flow = VeinFlow::try_new(vein, Blood::default(), cells, Settings::default()).unwrap();
    let external = |t: f64| {
        let level = 6000.0 * (t / 11.0).min(1.0).min((18.0 - t).max(0.0));
        (0..cells)
            .map(|i| if (25..75).contains(&i) { level } else { 0.0 })
            .collect::<Vec<f64>>()
    };
    let mut rest = flow.uniform(flow.vein().law.area0_m2, 0.0);
    flow.relax(&mut rest, &external(0.0)).unwrap();
    let dt_s: f64 = std::env::args()
        .skip_while(|a| a != "--dt-ms")
        .nth(1)
        .map_or(10.0, |v| v.parse().expect("--dt-ms in ms"))
        * 1e-3;
    let steps = (38.0 / dt_s).round() as usize;
    let mut best = f64::INFINITY;
    let (mut iterations, mut rejected, mut expelled, mut peak) = (0, 0, 0.0, 0.0f64);
    for _ in 0..5 {
        let mut state = rest.clone();
        let start = Instant::now();
        (iterations, rejected) = (0, 0);
        let (v0, mut least) = (flow.volume_m3(&state), f64::INFINITY);
        for k in 0..steps {
            let (t0, t1) = (k as f64 * dt_s, (k + 1) as f64 * dt_s);
            let mut at = |t: f64, p: &mut [f64]| p.copy_from_slice(&external(t));
            let r = flow.advance(&mut state, t0, t1, &mut at).unwrap();
            iterations += r.iterations;
            rejected += r.rejected;
            least = least.min(flow.volume_m3(&state));
            peak = peak.max(state.flow_m3_s(cells));
        }
        best = best.min(start.elapsed().as_secs_f64());
        expelled = v0 - least;
    }
    println!(
        "vein cycle: 38 s, {cells} cells, {steps} intervals of {:.0} ms ({rejected} steps halved), {iterations} Newton iterations: {:.1} ms (best of 5); expelled {:.3} mL, peak outflow {:.3} mL/s",
        dt_s * 1e3,
        best * 1e3,
        expelled * 1e6,
        peak * 1e6
    );
}
