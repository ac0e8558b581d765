//! The vein's flow on a staggered finite-volume grid, stepped implicitly (MODEL.md section 9).
//!
//! N cells of length dx carry the areas A_i (cell centres s_i = (i + 1/2) dx), the N + 1 faces
//! the flows Q_f (s_f = f dx). Per cell, mass: `dA_i/dt = -(Q_{i+1} - Q_i) / dx`. Per interior
//! face, momentum:
//!
//! `dQ_f/dt = -(F_f - F_{f-1}) / dx - (A_f / rho) (p_f - p_{f-1} + dp_valve(Q_f)) / dx
//!            - 8 pi nu Q_f / A_f - g sin(theta) A_f`
//!
//! with A_f the mean of its cells' areas, p_i = p_ext,i + the tube law at A_i, and the momentum
//! flux at a cell `F_i = Qbar_i Q_up / A_i` (Qbar_i the mean of its faces' flows, Q_up that of
//! the face upstream of it: donor-cell upwinding, which keeps the scheme stable where the flow
//! approaches the wave speed and chokes). The end faces are algebraic: the inlet's flow (given,
//! or through its resistance from cell 0's pressure) and the outlet's (through its resistance
//! from cell N - 1's).
//!
//! Time: the theta method (1 = backward Euler, the default: L-stable, no ringing where the tube
//! collapses and the wave speed and flow change fast; 1/2 = the trapezoidal rule), each step a
//! Newton solve of all 2N + 1 unknowns with the banded Jacobian (bandwidth 2 each side). Mass is
//! conserved to Newton's tolerance: the cells' volume changes sum to the end faces' flows over
//! the step, weighted as the scheme weights them ([`StepReport`]).

use crate::VeinError;
use crate::banded::Banded;
use crate::blood::Blood;
use crate::line::{Inlet, Vein};

/// Acceleration of gravity, m/s^2.
pub const GRAVITY_M_S2: f64 = 9.81;

/// The flow, relative to A0 c0, over which the momentum flux's upstream face turns.
pub const UPWIND_SWITCH: f64 = 1e-3;

/// How the steps are solved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// The theta of the theta method, in [1/2, 1].
    pub theta: f64,
    /// Newton's tolerance on the update, relative to A0 and to A0 c0 (c0 the wave speed at A0):
    /// the iteration is quadratic, so the state after an update of 1e-9 is exact to rounding
    /// (mass is conserved to 1e-15 either way; 1e-11 cost 12 % more iterations).
    pub tolerance: f64,
    /// Newton iterations before a step is refused.
    pub max_iterations: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            theta: 1.0,
            tolerance: 1e-9,
            max_iterations: 30,
        }
    }
}

/// The state of a vein: areas (one per cell) and flows (one per face), interleaved as the
/// unknowns of the implicit system (`Q_0, A_0, Q_1, A_1, ..., A_{N-1}, Q_N`).
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    unknowns: Vec<f64>,
}

impl State {
    /// Cells.
    pub fn cells(&self) -> usize {
        self.unknowns.len() / 2
    }
    /// Area of cell `i`, m^2.
    pub fn area_m2(&self, i: usize) -> f64 {
        self.unknowns[2 * i + 1]
    }
    /// Flow at face `f` (0 the distal end, N the proximal), m^3/s.
    pub fn flow_m3_s(&self, f: usize) -> f64 {
        self.unknowns[2 * f]
    }
    /// The areas, cell by cell.
    pub fn areas_m2(&self) -> impl Iterator<Item = f64> + '_ {
        self.unknowns.iter().skip(1).step_by(2).copied()
    }
    /// The flows, face by face.
    pub fn flows_m3_s(&self) -> impl Iterator<Item = f64> + '_ {
        self.unknowns.iter().step_by(2).copied()
    }
}

/// What a step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Newton iterations.
    pub iterations: usize,
    /// Volume in at the distal end over the step, m^3, weighted as the scheme weights it.
    pub inflow_m3: f64,
    /// Volume out at the proximal end over the step, m^3.
    pub outflow_m3: f64,
}

/// What [`VeinFlow::advance`] did over its interval.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Advance {
    /// Steps accepted.
    pub steps: usize,
    /// Steps refused by Newton and halved.
    pub rejected: usize,
    /// Newton iterations of the accepted steps.
    pub iterations: usize,
    /// Volume in at the distal end, m^3.
    pub inflow_m3: f64,
    /// Volume out at the proximal end, m^3.
    pub outflow_m3: f64,
}

/// A vein discretised on `cells` cells, with the scratch of its implicit steps.
#[derive(Debug, Clone)]
pub struct VeinFlow {
    vein: Vein,
    blood: Blood,
    settings: Settings,
    cells: usize,
    dx_m: f64,
    /// Per face: whether a valve there is open (None: no valve).
    valve_open: Vec<Option<bool>>,
    jacobian: Banded,
    rates_old: Vec<f64>,
    rates: Vec<f64>,
    residual: Vec<f64>,
    scratch_pa: Vec<f64>,
    /// Each cell's momentum flux and its derivatives, computed once per evaluation (every
    /// face but the ends reads two cells').
    scratch_flux: Vec<(f64, f64, f64, f64)>,
    /// The scales of Newton's test: A0, m^2, and A0 c0, m^3/s (c0 the wave speed at A0; the
    /// law does not change after construction).
    scales: (f64, f64),
}

impl VeinFlow {
    /// `vein` on `cells` cells (at least 2); each valve on the interior face nearest to it.
    pub fn try_new(
        vein: Vein,
        blood: Blood,
        cells: usize,
        settings: Settings,
    ) -> Result<Self, VeinError> {
        vein.check().map_err(VeinError::Invalid)?;
        if !(blood.density_kg_m3 > 0.0) || !(blood.kinematic_viscosity_m2_s >= 0.0) {
            return Err(VeinError::Invalid(format!(
                "blood: density must be positive and viscosity non-negative, got {blood:?}"
            )));
        }
        if cells < 2 {
            return Err(VeinError::Invalid(format!(
                "a vein needs at least 2 cells, got {cells}"
            )));
        }
        if !(settings.theta >= 0.5 && settings.theta <= 1.0) {
            return Err(VeinError::Invalid(format!(
                "theta must be in [0.5, 1], got {}",
                settings.theta
            )));
        }
        let dx_m = vein.length_m / cells as f64;
        let mut valve_open = vec![None; cells + 1];
        for &s in &vein.valves_m {
            let f = ((s / dx_m).round() as usize).clamp(1, cells - 1);
            if valve_open[f].is_some() {
                return Err(VeinError::Invalid(format!(
                    "two valves share the face at {} m: {cells} cells are too few to part them",
                    f as f64 * dx_m
                )));
            }
            valve_open[f] = Some(true);
        }
        let n = 2 * cells + 1;
        let law = vein.law;
        let scales = (
            law.area0_m2,
            law.area0_m2 * law.wave_speed_m_s(law.area0_m2, blood.density_kg_m3),
        );
        Ok(VeinFlow {
            vein,
            blood,
            settings,
            cells,
            dx_m,
            valve_open,
            jacobian: Banded::zeros(n, 2, 2),
            rates_old: vec![0.0; n],
            rates: vec![0.0; n],
            residual: vec![0.0; n],
            scratch_pa: vec![0.0; 2 * cells],
            scratch_flux: vec![(0.0, 0.0, 0.0, 0.0); cells],
            scales,
        })
    }

    /// The vein.
    pub fn vein(&self) -> &Vein {
        &self.vein
    }

    /// A new distal boundary (a time-varying inflow is set step by step).
    pub fn set_inlet(&mut self, inlet: Inlet) {
        self.vein.inlet = inlet;
    }

    /// Cells.
    pub fn cells(&self) -> usize {
        self.cells
    }

    /// Cell length, m.
    pub fn dx_m(&self) -> f64 {
        self.dx_m
    }

    /// Arc length of cell `i`'s centre, m from the distal end.
    pub fn centre_m(&self, i: usize) -> f64 {
        (i as f64 + 0.5) * self.dx_m
    }

    /// A state of uniform area `area_m2` and uniform flow `flow_m3_s`.
    pub fn uniform(&self, area_m2: f64, flow_m3_s: f64) -> State {
        let mut unknowns = vec![flow_m3_s; 2 * self.cells + 1];
        for i in 0..self.cells {
            unknowns[2 * i + 1] = area_m2;
        }
        State { unknowns }
    }

    /// The blood volume of the vein, m^3.
    pub fn volume_m3(&self, state: &State) -> f64 {
        state.areas_m2().sum::<f64>() * self.dx_m
    }

    /// The blood pressure in cell `i` under external pressure `external_pa`, Pa.
    pub fn pressure_pa(&self, state: &State, i: usize, external_pa: f64) -> f64 {
        external_pa + self.vein.law.transmural_pa(state.area_m2(i))
    }

    /// One step of `dt_s` from `state` (external pressures `external_old_pa` at its start and
    /// `external_new_pa` at its end, per cell), the state replaced by the new one. On failure
    /// the state is left as it was.
    ///
    /// Each valve is open (its forward resistance) or closed (its leak) through a step's
    /// Newton solve, guessed from the flow at the start; a valve the solution contradicts
    /// (open with reverse flow, closed with forward flow) turns and the step is solved again.
    /// The law is piecewise linear with a kink at Q = 0: held fixed per solve, Newton sees a
    /// smooth system, and a closed valve passes exactly its leak.
    pub fn step(
        &mut self,
        state: &mut State,
        dt_s: f64,
        external_old_pa: &[f64],
        external_new_pa: &[f64],
    ) -> Result<StepReport, VeinError> {
        let n = self.cells;
        assert_eq!(external_new_pa.len(), n, "one external pressure per cell");
        assert_eq!(external_old_pa.len(), n, "one external pressure per cell");
        let theta = self.settings.theta;
        let mut rates_old = std::mem::take(&mut self.rates_old);
        if theta < 1.0 {
            self.rates_into(&state.unknowns, external_old_pa, &mut rates_old, false);
        }
        let old = &state.unknowns;
        for (f, open) in self.valve_open.iter_mut().enumerate() {
            if let Some(open) = open {
                *open = old[2 * f] >= 0.0;
            }
        }
        let mut y = old.clone();
        let mut iterations = 0;
        let mut result = Ok(());
        for _ in 0..=2 * self.vein.valves_m.len() + 1 {
            y.copy_from_slice(old);
            match self.newton(old, &mut y, dt_s, external_new_pa, &rates_old) {
                Ok(i) => iterations += i,
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
            let mut turned = false;
            for (f, open) in self.valve_open.iter_mut().enumerate() {
                if let Some(open) = open {
                    let q = y[2 * f];
                    if (*open && q < 0.0) || (!*open && q > 0.0) {
                        *open = !*open;
                        turned = true;
                    }
                }
            }
            if !turned {
                result = Ok(());
                break;
            }
            result = Err(VeinError::ValvesUnsettled);
        }
        self.rates_old = rates_old;
        result?;
        let flow = |v: &[f64], f: usize| v[2 * f];
        let weighted = |f: usize| dt_s * (theta * flow(&y, f) + (1.0 - theta) * flow(old, f));
        let report = StepReport {
            iterations,
            inflow_m3: weighted(0),
            outflow_m3: weighted(n),
        };
        state.unknowns = y;
        Ok(report)
    }

    /// Newton's method on the step's equations from `y` (the valves as they are), into `y`;
    /// the iterations it took.
    fn newton(
        &mut self,
        old: &[f64],
        y: &mut [f64],
        dt_s: f64,
        external_pa: &[f64],
        rates_old: &[f64],
    ) -> Result<usize, VeinError> {
        let n = self.cells;
        let theta = self.settings.theta;
        let (a_scale, q_scale) = self.scales;
        let mut rates = std::mem::take(&mut self.rates);
        let mut residual = std::mem::take(&mut self.residual);
        let mut result = Err(VeinError::NotConverged {
            iterations: 0,
            update: f64::INFINITY,
        });
        for iteration in 1..=self.settings.max_iterations {
            self.rates_into(y, external_pa, &mut rates, true);
            // Differential rows: (y - y_old)/dt - theta f - (1 - theta) f_old, Jacobian
            // identity/dt - theta df/dy; algebraic rows (the end faces): g, dg/dy.
            for r in 0..y.len() {
                if r == 0 || r == 2 * n {
                    residual[r] = -rates[r];
                } else {
                    self.jacobian.add(r, r, 1.0 / dt_s);
                    residual[r] =
                        -((y[r] - old[r]) / dt_s - theta * rates[r] - (1.0 - theta) * rates_old[r]);
                }
            }
            if let Err(s) = self.jacobian.solve_in_place(&mut residual) {
                result = Err(VeinError::Singular { column: s.column });
                break;
            }
            // Damped so no area falls below a tenth of itself in one iteration.
            let mut lambda: f64 = 1.0;
            for i in 0..n {
                let (a, da) = (y[2 * i + 1], residual[2 * i + 1]);
                if a + da < 0.1 * a {
                    lambda = lambda.min(0.9 * a / -da);
                }
            }
            let mut update: f64 = 0.0;
            for r in 0..y.len() {
                y[r] += lambda * residual[r];
                let scale = if r % 2 == 1 { a_scale } else { q_scale };
                update = update.max((lambda * residual[r]).abs() / scale);
            }
            if !update.is_finite() {
                result = Err(VeinError::NotConverged {
                    iterations: iteration,
                    update,
                });
                break;
            }
            if update < self.settings.tolerance && lambda == 1.0 {
                result = Ok(iteration);
                break;
            }
            result = Err(VeinError::NotConverged {
                iterations: iteration,
                update,
            });
        }
        self.rates = rates;
        self.residual = residual;
        result
    }

    /// From `state` at `t0_s` to `t1_s`, in steps of at most `t1_s - t0_s`: a step Newton
    /// refuses is halved (down to 1e-6 of the interval), and the step grows back by doubling
    /// after one that converged in a few iterations. `external` writes the external pressure
    /// per cell at a time. On failure the state is where the last accepted step left it.
    pub fn advance(
        &mut self,
        state: &mut State,
        t0_s: f64,
        t1_s: f64,
        external: &mut dyn FnMut(f64, &mut [f64]),
    ) -> Result<Advance, VeinError> {
        let interval = t1_s - t0_s;
        let mut report = Advance::default();
        let (mut old, mut new) = (vec![0.0; self.cells], vec![0.0; self.cells]);
        external(t0_s, &mut old);
        let (mut t, mut dt) = (t0_s, interval);
        while t < t1_s {
            let h = dt.min(t1_s - t);
            let end = if h == t1_s - t { t1_s } else { t + h };
            external(end, &mut new);
            match self.step(state, end - t, &old, &new) {
                Ok(r) => {
                    report.steps += 1;
                    report.iterations += r.iterations;
                    report.inflow_m3 += r.inflow_m3;
                    report.outflow_m3 += r.outflow_m3;
                    t = end;
                    std::mem::swap(&mut old, &mut new);
                    if r.iterations <= 4 {
                        dt = (2.0 * h).min(interval);
                    }
                }
                Err(e) => {
                    report.rejected += 1;
                    dt = 0.5 * h;
                    if dt < 1e-6 * interval {
                        return Err(e);
                    }
                }
            }
        }
        Ok(report)
    }

    /// The steady state under constant external pressures `external_pa` (per cell), from
    /// `state`: backward Euler with steps doubling from 1 ms (a step refused is halved, and
    /// grows again after three that converged) until a
    /// step of at least 1000 s changes nothing beyond Newton's tolerance. Returns the steps.
    pub fn relax(&mut self, state: &mut State, external_pa: &[f64]) -> Result<usize, VeinError> {
        let theta = std::mem::replace(&mut self.settings.theta, 1.0);
        let (a_scale, q_scale) = self.scales;
        let mut dt_s = 1e-3;
        let mut result = Err(VeinError::NotConverged {
            iterations: 0,
            update: f64::INFINITY,
        });
        // Successes since the last refusal: the step grows again only after three.
        let mut settled = 3;
        for steps in 1..=400 {
            let before = state.clone();
            match self.step(state, dt_s, external_pa, external_pa) {
                Ok(_) => {
                    settled += 1;
                    let change = (before.unknowns.iter().zip(&state.unknowns).enumerate())
                        .map(|(r, (a, b))| {
                            (a - b).abs() / if r % 2 == 1 { a_scale } else { q_scale }
                        })
                        .fold(0.0, f64::max);
                    if dt_s >= 1e3 && change < 10.0 * self.settings.tolerance {
                        result = Ok(steps);
                        break;
                    }
                    if settled >= 3 {
                        dt_s = (2.0 * dt_s).min(1e6);
                    }
                }
                Err(e) => {
                    result = Err(e);
                    settled = 0;
                    dt_s *= 0.5;
                    if dt_s < 1e-9 {
                        break;
                    }
                }
            }
        }
        self.settings.theta = theta;
        result
    }

    /// The right-hand sides f(y) of the differential rows and g(y) of the two algebraic ones
    /// into `out`; with `jacobian`, the step's Jacobian into `self.jacobian` (identity / dt -
    /// theta df/dy on differential rows, dg/dy on algebraic ones).
    fn rates_into(&mut self, y: &[f64], external_pa: &[f64], out: &mut [f64], jacobian: bool) {
        let n = self.cells;
        let (dx, rho) = (self.dx_m, self.blood.density_kg_m3);
        let friction = 8.0 * std::f64::consts::PI * self.blood.kinematic_viscosity_m2_s;
        let weight = GRAVITY_M_S2 * self.vein.incline;
        let law = self.vein.law;
        let (area, flow) = (|i: usize| y[2 * i + 1], |f: usize| y[2 * f]);
        let mut scratch = std::mem::take(&mut self.scratch_pa);
        let (pressure, slope) = scratch.split_at_mut(n);
        for i in 0..n {
            let (p, dp) = law.transmural_and_slope(area(i));
            pressure[i] = external_pa[i] + p;
            slope[i] = dp;
        }
        let mut jac = std::mem::replace(&mut self.jacobian, Banded::zeros(0, 0, 0));
        jac.clear();
        // The differential rows' derivatives enter as -theta df/dy (the caller adds the
        // identity / dt); the algebraic rows' as dg/dy.
        let theta = self.settings.theta;
        let put = |jac: &mut Banded, r: usize, c: usize, d: f64| {
            if jacobian {
                jac.add(r, c, d);
            }
        };
        // Mass per cell.
        for i in 0..n {
            let r = 2 * i + 1;
            out[r] = -(flow(i + 1) - flow(i)) / dx;
            put(&mut jac, r, 2 * i, -theta / dx);
            put(&mut jac, r, 2 * i + 2, theta / dx);
        }
        // Momentum flux per cell, donor cell: F_i = Qbar Q_up / A_i and its derivatives, the
        // upstream face chosen smoothly (over UPWIND_SWITCH of A0 c0: a sharp switch where a
        // flow turns would leave Newton cycling between the two choices; there the flux,
        // of order Q^2, is negligible anyway).
        let switch = UPWIND_SWITCH * self.scales.1;
        let flux = |i: usize| {
            let (ql, qr, a) = (flow(i), flow(i + 1), area(i));
            let qbar = 0.5 * (ql + qr);
            let x = qbar / switch;
            // tanh is 1 to round-off beyond 19.
            let tanh = if x.abs() > 19.0 { x.signum() } else { x.tanh() };
            let w = 0.5 * (1.0 + tanh);
            let dw = 0.5 * (1.0 - tanh * tanh) / switch * 0.5; // per unit of ql or qr
            let up = w * ql + (1.0 - w) * qr;
            let f = qbar * up / a;
            let d_left = 0.5 * up / a + qbar / a * (w + (ql - qr) * dw);
            let d_right = 0.5 * up / a + qbar / a * ((1.0 - w) + (ql - qr) * dw);
            (f, d_left, d_right, -f / a)
        };
        let mut fluxes = std::mem::take(&mut self.scratch_flux);
        for (i, f) in fluxes.iter_mut().enumerate() {
            *f = flux(i);
        }
        for fc in 1..n {
            let (l, rr) = (fc - 1, fc);
            let r = 2 * fc;
            let q = flow(fc);
            let af = 0.5 * (area(l) + area(rr));
            let (valve_dp, valve_slope) = match self.valve_open[fc] {
                Some(open) => self.vein.valve.drop_pa(q, open),
                None => (0.0, 0.0),
            };
            let (fl, fl_ql, fl_qr, fl_a) = fluxes[l];
            let (fr, fr_ql, fr_qr, fr_a) = fluxes[rr];
            let dp = pressure[rr] - pressure[l] + valve_dp;
            out[r] = -(fr - fl) / dx - af / rho * dp / dx - friction * q / af - weight * af;
            // d/dA of the terms through A_f (each cell's share 1/2).
            let via_af = -0.5 / rho * dp / dx + 0.5 * friction * q / (af * af) - 0.5 * weight;
            put(&mut jac, r, 2 * l, -theta * (fl_ql / dx));
            put(
                &mut jac,
                r,
                2 * l + 1,
                -theta * (fl_a / dx + via_af + af / rho * slope[l] / dx),
            );
            put(
                &mut jac,
                r,
                2 * fc,
                -theta * ((-fr_ql + fl_qr) / dx - friction / af - af / rho * valve_slope / dx),
            );
            put(
                &mut jac,
                r,
                2 * rr + 1,
                -theta * (-fr_a / dx + via_af - af / rho * slope[rr] / dx),
            );
            put(&mut jac, r, 2 * rr + 2, -theta * (-fr_qr / dx));
        }
        // The ends, algebraic, as flows (m^3/s).
        match self.vein.inlet {
            Inlet::Pressure {
                pressure_pa,
                resistance_pa_s_m3,
            } => {
                out[0] = flow(0) - (pressure_pa - pressure[0]) / resistance_pa_s_m3;
                put(&mut jac, 0, 1, slope[0] / resistance_pa_s_m3);
            }
            Inlet::Flow { flow_m3_s } => out[0] = flow(0) - flow_m3_s,
        }
        put(&mut jac, 0, 0, 1.0);
        let outlet = self.vein.outlet;
        out[2 * n] = flow(n) - (pressure[n - 1] - outlet.pressure_pa) / outlet.resistance_pa_s_m3;
        put(&mut jac, 2 * n, 2 * n, 1.0);
        put(
            &mut jac,
            2 * n,
            2 * n - 1,
            -slope[n - 1] / outlet.resistance_pa_s_m3,
        );
        self.jacobian = jac;
        self.scratch_pa = scratch;
        self.scratch_flux = fluxes;
    }
}
