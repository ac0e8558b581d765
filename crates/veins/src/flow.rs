//! The vein's flow on a staggered finite-volume grid, stepped implicitly (docs/model.md section 9).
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
//! Newton solve of all 2N + 1 unknowns. A cell's mass row couples its area only to its two
//! faces' flows (with the constant slopes -+theta/dx), so each Newton update eliminates the areas
//! first: the flows' N + 1 unknowns are left with a tridiagonal system (each face's momentum row
//! reaches its neighbours through the two cells' areas), solved by elimination with partial
//! pivoting ([`Tridiagonal`]), and the areas follow from the mass rows. Mass is
//! conserved to Newton's tolerance: the cells' volume changes sum to the end faces' flows over
//! the step, weighted as the scheme weights them ([`StepReport`]).

use crate::blood::Blood;
use crate::error::VeinError;
use crate::line::{Inlet, Vein};
use crate::stepping;
use crate::tridiagonal::{Singular, Tridiagonal};

/// Acceleration of gravity, m/s^2.
pub const GRAVITY_M_S2: f64 = 9.81;

/// The flow, relative to A0 c0, over which the momentum flux's upstream face turns (its weight
/// goes from 0 to 1 between mean flows of -2 and +2 of these).
pub const UPWIND_SWITCH: f64 = 1e-3;

/// The collapsed tube's friction factor g(x) at x = A0 / A and its derivative dg/dx
/// (docs/model.md section 9): 1 where the tube is round (x <= 1), x - COLLAPSE_BLEND / 2 once
/// it has collapsed by more than COLLAPSE_BLEND, and a quadratic between, so that g and its
/// derivative are continuous (a kink at A0 would leave Newton and the optimiser's gradients a
/// corner). A flattened tube's Poiseuille resistance grows as A^-3 where a round one's grows as
/// A^-2: the factor A0 / A.
pub fn collapse_factor(x: f64) -> (f64, f64) {
    let w = COLLAPSE_BLEND;
    let e = x - 1.0;
    if e <= 0.0 {
        (1.0, 0.0)
    } else if e < w {
        (1.0 + e * e / (2.0 * w), e / w)
    } else {
        (x - 0.5 * w, 1.0)
    }
}

/// The width in A0 / A - 1 over which the collapsed tube's friction factor turns on.
pub const COLLAPSE_BLEND: f64 = 0.05;

/// How the steps are solved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// The theta of the theta method, in [1/2, 1].
    pub theta: f64,
    /// Newton's tolerance on the update, relative to A0 and to A0 c0 (c0 the wave speed at A0):
    /// the iteration is quadratic, so the state after an update of 1e-9 is exact to rounding
    /// (mass is conserved to 1e-15 either way; 1e-11 cost 12 % more iterations). A network's
    /// Newton also stops when the error an update leaves, estimated from the last two updates'
    /// contraction, is under it (docs/model.md section 9).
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

    /// `b + r (b - a)` into self, each area kept above half of b's.
    pub(crate) fn extrapolate(&mut self, a: &State, b: &State, r: f64) {
        for (k, (g, (x, y))) in (self.unknowns.iter_mut())
            .zip(a.unknowns.iter().zip(&b.unknowns))
            .enumerate()
        {
            *g = y + r * (y - x);
            if k % 2 == 1 {
                *g = g.max(0.5 * y);
            }
        }
    }

    /// Add `lambda` times the update `d` (interleaved as the unknowns); the largest change
    /// relative to `scales` (A0, m^2; A0 c0, m^3/s), infinite when it is not finite.
    pub(crate) fn add(&mut self, d: &[f64], lambda: f64, (a_scale, q_scale): (f64, f64)) -> f64 {
        let mut largest: f64 = 0.0;
        for (r, (y, d)) in self.unknowns.iter_mut().zip(d).enumerate() {
            let step = lambda * d;
            *y += step;
            let scaled = step.abs() / if r % 2 == 1 { a_scale } else { q_scale };
            largest = if scaled.is_finite() {
                largest.max(scaled)
            } else {
                f64::INFINITY
            };
        }
        largest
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
    pub(crate) settings: Settings,
    cells: usize,
    dx_m: f64,
    /// Per face: whether a valve there is open (None: no valve).
    pub(crate) valve_open: Vec<Option<bool>>,
    /// The distal and the proximal end when it is joined to a node of a network
    /// ([`crate::network`]): the node's pressure, Pa, and the resistance between it and the end
    /// cell's centre, Pa s/m^3 (None: the vein's own inlet or outlet).
    pub(crate) node_ends: [Option<(f64, f64)>; 2],
    /// Per face: the derivatives of its row's right-hand side (the momentum rate inside, the
    /// end's algebraic flow at 0 and N) by Q_{f-1}, A_{f-1}, Q_f, A_f and Q_{f+1} (zero where the
    /// neighbour does not exist).
    derivatives: Vec<[f64; 5]>,
    /// The flows' tridiagonal system of a Newton update (the areas eliminated).
    faces: Tridiagonal,
    /// Its right-hand side, one entry per face.
    faces_rhs: Vec<f64>,
    /// Three right-hand sides of it side by side ([`Self::apply_updates`]).
    faces_lanes: Vec<[f64; 3]>,
    /// Per face, its row's Jacobian entries on the areas of the cells left and right of it
    /// (the right-hand side's terms in the cells' mass residuals).
    area_coefficients: Vec<(f64, f64)>,
    rates_old: Vec<f64>,
    rates: Vec<f64>,
    residual: Vec<f64>,
    scratch_pa: Vec<f64>,
    /// Each cell's momentum flux and its derivatives, computed once per evaluation (every
    /// face but the ends reads two cells').
    scratch_flux: Vec<(f64, f64, f64, f64)>,
    /// The scales of Newton's test: A0, m^2, and A0 c0, m^3/s (c0 the wave speed at A0; the
    /// law does not change after construction).
    pub(crate) scales: (f64, f64),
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
            node_ends: [None, None],
            derivatives: vec![[0.0; 5]; cells + 1],
            faces: Tridiagonal::zeros(cells + 1),
            area_coefficients: vec![(0.0, 0.0); cells + 1],
            faces_rhs: vec![0.0; cells + 1],
            faces_lanes: vec![[0.0; 3]; cells + 1],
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

    /// A state of the given areas, one per cell (m^2), and flows, one per face (m^3/s).
    pub fn state(&self, areas_m2: &[f64], flows_m3_s: &[f64]) -> Result<State, VeinError> {
        if areas_m2.len() != self.cells || flows_m3_s.len() != self.cells + 1 {
            return Err(VeinError::Invalid(format!(
                "a state of {} cells takes {} areas and {} flows, got {} and {}",
                self.cells,
                self.cells,
                self.cells + 1,
                areas_m2.len(),
                flows_m3_s.len()
            )));
        }
        let mut unknowns = vec![0.0; 2 * self.cells + 1];
        for (f, q) in flows_m3_s.iter().enumerate() {
            unknowns[2 * f] = *q;
        }
        for (i, a) in areas_m2.iter().enumerate() {
            unknowns[2 * i + 1] = *a;
        }
        Ok(State { unknowns })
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

    /// The backward-Euler step's residual at `y` from `old`, negated (the right-hand side of
    /// [`Self::solve_update`]), with the row derivatives left for that solve: on the
    /// differential rows `f(y) - (y - y_old) / dt`, on the two algebraic ones `-g(y)`.
    pub(crate) fn residual(
        &mut self,
        old: &State,
        y: &State,
        dt_s: f64,
        external_pa: &[f64],
    ) -> Vec<f64> {
        let rows = 2 * self.cells + 1;
        let mut out = vec![0.0; rows];
        self.rates_into(&y.unknowns, external_pa, &mut out, true);
        let inv_dt = 1.0 / dt_s;
        for r in 1..rows - 1 {
            out[r] -= (y.unknowns[r] - old.unknowns[r]) * inv_dt;
        }
        out[0] = -out[0];
        out[rows - 1] = -out[rows - 1];
        out
    }

    /// Newton's method on the step's equations from `y` (the valves as they are), into `y`;
    /// the iterations it took.
    pub(crate) fn newton(
        &mut self,
        old: &[f64],
        y: &mut [f64],
        dt_s: f64,
        external_pa: &[f64],
        rates_old: &[f64],
    ) -> Result<usize, VeinError> {
        let n = self.cells;
        let theta = self.settings.theta;
        let (inv_a_scale, inv_q_scale) = (1.0 / self.scales.0, 1.0 / self.scales.1);
        let inv_dt = 1.0 / dt_s;
        let mut rates = std::mem::take(&mut self.rates);
        let mut residual = std::mem::take(&mut self.residual);
        let mut result = Err(VeinError::NotConverged {
            iterations: 0,
            update: f64::INFINITY,
        });
        for iteration in 1..=self.settings.max_iterations {
            self.rates_into(y, external_pa, &mut rates, true);
            // Differential rows: -((y - y_old)/dt - theta f - (1 - theta) f_old), algebraic
            // rows (the end faces): -g.
            for r in 1..2 * n {
                residual[r] =
                    theta * rates[r] + (1.0 - theta) * rates_old[r] - (y[r] - old[r]) * inv_dt;
            }
            residual[0] = -rates[0];
            residual[2 * n] = -rates[2 * n];
            if let Err(s) = self.solve_update(&mut residual, dt_s) {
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
            // (max drops a NaN: a non-finite step is caught on its own.)
            let (mut update_a, mut update_q, mut finite): (f64, f64, bool) = (0.0, 0.0, true);
            for (r, (y, d)) in y.iter_mut().zip(residual.iter()).enumerate() {
                let step = lambda * d;
                *y += step;
                finite &= step.is_finite();
                if r % 2 == 1 {
                    update_a = update_a.max(step.abs());
                } else {
                    update_q = update_q.max(step.abs());
                }
            }
            let update = if finite {
                (update_a * inv_a_scale).max(update_q * inv_q_scale)
            } else {
                f64::INFINITY
            };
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
        let mut report = Advance::default();
        let (mut old, mut new) = (vec![0.0; self.cells], vec![0.0; self.cells]);
        external(t0_s, &mut old);
        let (steps, rejected) = stepping::over_interval(t0_s, t1_s, &mut |t, end| {
            external(end, &mut new);
            let r = self.step(state, end - t, &old, &new)?;
            report.iterations += r.iterations;
            report.inflow_m3 += r.inflow_m3;
            report.outflow_m3 += r.outflow_m3;
            std::mem::swap(&mut old, &mut new);
            Ok(r.iterations)
        })?;
        (report.steps, report.rejected) = (steps, rejected);
        Ok(report)
    }

    /// The steady state under constant external pressures `external_pa` (per cell), from
    /// `state`: backward Euler with steps doubling from 1 ms (a step refused is halved, and
    /// grows again after three that converged) until a
    /// step of at least 1000 s changes nothing beyond Newton's tolerance. Returns the steps.
    pub fn relax(&mut self, state: &mut State, external_pa: &[f64]) -> Result<usize, VeinError> {
        let theta = std::mem::replace(&mut self.settings.theta, 1.0);
        let (a_scale, q_scale) = self.scales;
        let tolerance = self.settings.tolerance;
        let result = stepping::to_rest(tolerance, &mut |dt_s| {
            let before = state.clone();
            self.step(state, dt_s, external_pa, external_pa)?;
            Ok((before.unknowns.iter().zip(&state.unknowns).enumerate())
                .map(|(r, (a, b))| (a - b).abs() / if r % 2 == 1 { a_scale } else { q_scale })
                .fold(0.0, f64::max))
        });
        self.settings.theta = theta;
        result
    }

    /// The Newton update from the step's residuals (`residual`, interleaved as the unknowns),
    /// into `residual`, with the Jacobian rows of [`Self::rates_into`]'s derivatives: identity
    /// / dt - theta df/dy on the differential rows, dg/dy on the two algebraic ones.
    ///
    /// Cell i's mass row, `dA_i / dt + (theta / dx) (dQ_{i+1} - dQ_i) = r_i`, gives
    /// `dA_i = dt r_i + k (dQ_i - dQ_{i+1})` with k = theta dt / dx; put into face f's row
    /// (coefficients j_q-, j_a-, j_q, j_a+, j_q+ on Q_{f-1}, A_{f-1}, Q_f, A_f, Q_{f+1}) it leaves
    /// `(j_q- + k j_a-) dQ_{f-1} + (j_q + k (j_a+ - j_a-)) dQ_f + (j_q+ - k j_a+) dQ_{f+1}
    /// = r_f - dt (j_a- r_{f-1} + j_a+ r_f)` (the r on the right the two cells' mass residuals).
    pub(crate) fn solve_update(&mut self, residual: &mut [f64], dt_s: f64) -> Result<(), Singular> {
        self.factor_update(dt_s)?;
        self.apply_update(residual, dt_s);
        Ok(())
    }

    /// The flows' tridiagonal matrix of [`Self::solve_update`], built from the present row
    /// derivatives and factored, with the coefficients its right-hand sides need.
    pub(crate) fn factor_update(&mut self, dt_s: f64) -> Result<(), Singular> {
        let n = self.cells;
        let theta = self.settings.theta;
        let (k, inv_dt) = (theta * dt_s / self.dx_m, 1.0 / dt_s);
        for f in 0..=n {
            let d = self.derivatives[f];
            // The row's Jacobian: dg/dy at the ends, identity / dt - theta df/dy inside.
            let j = if f == 0 || f == n {
                d
            } else {
                let mut j = d.map(|x| -theta * x);
                j[2] += inv_dt;
                j
            };
            let mut row = [0.0, j[2], 0.0];
            if f > 0 {
                row[0] = j[0] + k * j[1];
                row[1] -= k * j[1];
            }
            if f < n {
                row[2] = j[4] - k * j[3];
                row[1] += k * j[3];
            }
            self.faces.set_row(f, row);
            self.area_coefficients[f] = (j[1], j[3]);
        }
        self.faces.factor()
    }

    /// The Newton update for `residual` (into it) with the matrix of the last
    /// [`Self::factor_update`] at the same `dt_s`.
    pub(crate) fn apply_update(&mut self, residual: &mut [f64], dt_s: f64) {
        for f in 0..=self.cells {
            self.faces_rhs[f] = self.face_rhs(residual, f, dt_s);
        }
        self.faces.solve(&mut self.faces_rhs);
        for f in 0..=self.cells {
            residual[2 * f] = self.faces_rhs[f];
        }
        self.areas_from_flows(residual, dt_s);
    }

    /// [`Self::apply_update`] for three residuals at once, solved side by side (a network's
    /// line: its residual and its two ends' sensitivities).
    pub(crate) fn apply_updates(&mut self, residuals: [&mut [f64]; 3], dt_s: f64) {
        let mut lanes = std::mem::take(&mut self.faces_lanes);
        for (f, lane) in lanes.iter_mut().enumerate() {
            for (x, residual) in lane.iter_mut().zip(&residuals) {
                *x = self.face_rhs(residual, f, dt_s);
            }
        }
        self.faces.solve_lanes(&mut lanes);
        for (c, residual) in residuals.into_iter().enumerate() {
            for (f, lane) in lanes.iter().enumerate() {
                residual[2 * f] = lane[c];
            }
            self.areas_from_flows(residual, dt_s);
        }
        self.faces_lanes = lanes;
    }

    /// Face f's right-hand side in the flows' system: its residual less the two cells' mass
    /// residuals through its row's area entries.
    #[inline]
    fn face_rhs(&self, residual: &[f64], f: usize, dt_s: f64) -> f64 {
        let (j_left, j_right) = self.area_coefficients[f];
        let mut rhs = residual[2 * f];
        if f > 0 {
            rhs -= dt_s * j_left * residual[2 * f - 1];
        }
        if f < self.cells {
            rhs -= dt_s * j_right * residual[2 * f + 1];
        }
        rhs
    }

    /// The areas' updates from the cells' mass residuals and the flows' updates (in place).
    fn areas_from_flows(&self, residual: &mut [f64], dt_s: f64) {
        let k = self.settings.theta * dt_s / self.dx_m;
        for i in 0..self.cells {
            let r = 2 * i + 1;
            residual[r] = dt_s * residual[r] + k * (residual[r - 1] - residual[r + 1]);
        }
    }

    /// The right-hand sides f(y) of the differential rows and g(y) of the two algebraic ones
    /// into `out`; with `jacobian`, each face row's derivatives into `self.derivatives` (a
    /// mass row's are the constants -+1/dx, used where they are needed).
    pub(crate) fn rates_into(
        &mut self,
        y: &[f64],
        external_pa: &[f64],
        out: &mut [f64],
        jacobian: bool,
    ) {
        let n = self.cells;
        let inv_dx = 1.0 / self.dx_m;
        let inv_rho_dx = inv_dx / self.blood.density_kg_m3;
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
        let mut derivatives = std::mem::take(&mut self.derivatives);
        // Mass per cell.
        for i in 0..n {
            out[2 * i + 1] = -(flow(i + 1) - flow(i)) * inv_dx;
        }
        // Momentum flux per cell, donor cell: F_i = Qbar Q_up / A_i and its derivatives, the
        // upstream face chosen smoothly (over UPWIND_SWITCH of A0 c0: a sharp switch where a
        // flow turns would leave Newton cycling between the two choices; there the flux,
        // of order Q^2, is negligible anyway). The weight of the left face is the cubic
        // smoothstep w = 1/2 + s (3 - s^2) / 4 of s = Qbar / (2 switch) on [-1, 1], 0 or 1
        // beyond: once differentiable, all Newton needs, and far cheaper than the tanh it
        // replaced (11 % of the vein cycle).
        let half_width = 2.0 * UPWIND_SWITCH * self.scales.1;
        let flux = |i: usize| {
            let (ql, qr, a) = (flow(i), flow(i + 1), area(i));
            let qbar = 0.5 * (ql + qr);
            let s = (qbar / half_width).clamp(-1.0, 1.0);
            let w = 0.5 + 0.25 * s * (3.0 - s * s);
            // dw/dQbar, times dQbar/dq = 1/2 for either face.
            let dw = 0.75 * (1.0 - s * s) / half_width * 0.5;
            let inv_a = 1.0 / a;
            let up = w * ql + (1.0 - w) * qr;
            let f = qbar * up * inv_a;
            let d_left = (0.5 * up + qbar * (w + (ql - qr) * dw)) * inv_a;
            let d_right = (0.5 * up + qbar * ((1.0 - w) + (ql - qr) * dw)) * inv_a;
            (f, d_left, d_right, -f * inv_a)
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
            // A_f / (rho dx), the pressure gradient's factor, and the friction per flow: 8 pi nu
            // / A_f, times the collapsed tube's factor g(A0 / A_f) (docs/model.md section 9).
            let (g, dg) = collapse_factor(law.area0_m2 / af);
            let drag = friction * g / af;
            let push = af * inv_rho_dx;
            out[r] = -(fr - fl) * inv_dx - push * dp - drag * q - weight * af;
            // d/dA of the terms through A_f (each cell's share 1/2); dg/dA_f = g'(x) (-x / A_f).
            let d_drag = friction * (dg * (-law.area0_m2 / (af * af)) / af - g / (af * af));
            let via_af = 0.5 * (-inv_rho_dx * dp - d_drag * q - weight);
            if jacobian {
                derivatives[fc] = [
                    fl_ql * inv_dx,
                    fl_a * inv_dx + via_af + push * slope[l],
                    (fl_qr - fr_ql) * inv_dx - drag - push * valve_slope,
                    -fr_a * inv_dx + via_af - push * slope[rr],
                    -fr_qr * inv_dx,
                ];
            }
        }
        self.end_rows(y, (pressure, slope), out, &mut derivatives, jacobian);
        self.derivatives = derivatives;
        self.scratch_pa = scratch;
        self.scratch_flux = fluxes;
    }

    /// The two end faces' rows into `out` (and their derivatives with `jacobian`), from the
    /// end cells' `pressure` and its `slope` dp/dA: the ends are algebraic, as flows (m^3/s)
    /// at the vein's own inlet and outlet, as pressures (Pa) where a network's node joins.
    fn end_rows(
        &self,
        y: &[f64],
        (pressure, slope): (&[f64], &[f64]),
        out: &mut [f64],
        derivatives: &mut [[f64; 5]],
        jacobian: bool,
    ) {
        let n = self.cells;
        let flow = |f: usize| y[2 * f];
        let inlet_slope = match self.vein.inlet {
            Inlet::Pressure {
                pressure_pa,
                resistance_pa_s_m3,
            } => {
                out[0] = flow(0) - (pressure_pa - pressure[0]) / resistance_pa_s_m3;
                slope[0] / resistance_pa_s_m3
            }
            Inlet::Flow { flow_m3_s } => {
                out[0] = flow(0) - flow_m3_s;
                0.0
            }
        };
        let outlet = self.vein.outlet;
        out[2 * n] = flow(n) - (pressure[n - 1] - outlet.pressure_pa) / outlet.resistance_pa_s_m3;
        if jacobian {
            derivatives[0] = [0.0, 0.0, 1.0, inlet_slope, 0.0];
            derivatives[n] = [
                0.0,
                -slope[n - 1] / outlet.resistance_pa_s_m3,
                1.0,
                0.0,
                0.0,
            ];
        }
        // An end joined to a network's node, as a pressure (Pa): the node's pressure less the
        // end cell's is the resistance's drop, so a resistance of zero (static pressure
        // continuity) is allowed. The node's pressure is a constant of these rows; the network
        // linearises in it (its derivative is +1 at the distal end, -1 at the proximal).
        if let Some((p_node, r)) = self.node_ends[0] {
            out[0] = p_node - pressure[0] - r * flow(0);
            if jacobian {
                derivatives[0] = [0.0, 0.0, -r, -slope[0], 0.0];
            }
        }
        if let Some((p_node, r)) = self.node_ends[1] {
            out[2 * n] = pressure[n - 1] - p_node - r * flow(n);
            if jacobian {
                derivatives[n] = [0.0, slope[n - 1], -r, 0.0, 0.0];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::line::{Outlet, ValveLaw};
    use crate::tube_law::TubeLaw;

    /// The step's equations G(y) (differential rows (y - y_old)/dt - theta f - (1 - theta)
    /// f_old, algebraic rows g), evaluated through `rates_into` without its derivatives.
    fn equations(flow: &mut VeinFlow, y: &[f64], old: &[f64], dt: f64, ext: &[f64]) -> Vec<f64> {
        let (n, theta) = (y.len(), flow.settings.theta);
        let (mut now, mut before) = (vec![0.0; n], vec![0.0; n]);
        flow.rates_into(y, ext, &mut now, false);
        flow.rates_into(old, ext, &mut before, false);
        (0..n)
            .map(|r| {
                if r == 0 || r == n - 1 {
                    now[r]
                } else {
                    (y[r] - old[r]) / dt - theta * now[r] - (1.0 - theta) * before[r]
                }
            })
            .collect()
    }

    /// The Newton update (the areas eliminated, the flows' tridiagonal solve, the areas
    /// recovered) solves the step's linear system: J d = -G, with J d taken by central
    /// differences of G along d, not from the code's derivatives. Valves open and closed,
    /// flowing and reversed faces, squeezed and distended cells, both ends' kinds, theta 1 and
    /// 1/2.
    #[test]
    fn the_update_solves_the_steps_linear_system() {
        for (theta, pressure_inlet) in [(1.0, true), (0.5, false)] {
            let vein = Vein {
                length_m: 0.3,
                law: TubeLaw::shapiro(4e-3, 60.0),
                valves_m: vec![0.1, 0.2],
                valve: ValveLaw {
                    open_resistance_pa_s_m3: 1e5,
                    leak_conductance_m3_s_pa: 1e-11,
                },
                incline: 0.3,
                inlet: if pressure_inlet {
                    Inlet::Pressure {
                        pressure_pa: 2000.0,
                        resistance_pa_s_m3: 5e8,
                    }
                } else {
                    Inlet::Flow { flow_m3_s: 4e-7 }
                },
                outlet: Outlet {
                    pressure_pa: 1300.0,
                    resistance_pa_s_m3: 2e8,
                },
            };
            let cells = 30;
            let settings = Settings {
                theta,
                ..Settings::default()
            };
            let mut flow = VeinFlow::try_new(vein, Blood::default(), cells, settings).unwrap();
            let a0 = flow.vein.law.area0_m2;
            let (q0, dt) = (flow.scales.1, 0.02);
            let mut y = vec![0.0; 2 * cells + 1];
            for (r, y) in y.iter_mut().enumerate() {
                let x = r as f64 / (2 * cells) as f64;
                *y = if r % 2 == 1 {
                    a0 * (0.6 + 0.9 * (7.0 * x).sin().powi(2))
                } else {
                    q0 * 0.02 * (5.0 * x - 1.0).cos()
                };
            }
            let old: Vec<f64> = (y.iter().enumerate())
                .map(|(r, v)| v * (1.0 + 0.05 * ((r % 5) as f64 - 2.0)))
                .collect();
            let ext: Vec<f64> = (0..cells)
                .map(|i| 3000.0 * (i as f64 * 0.4).sin().abs())
                .collect();
            // One valve open with forward flow, the other closed against reverse flow.
            for f in 0..=cells {
                if let Some(open) = flow.valve_open[f].as_mut() {
                    *open = y[2 * f] >= 0.0;
                }
            }
            assert!(flow.valve_open.iter().flatten().any(|&o| o));
            assert!(flow.valve_open.iter().flatten().any(|&o| !o));
            let g = equations(&mut flow, &y, &old, dt, &ext);
            let mut rates = vec![0.0; y.len()];
            flow.rates_into(&y, &ext, &mut rates, true);
            let mut d: Vec<f64> = g.iter().map(|v| -v).collect();
            flow.solve_update(&mut d, dt).unwrap();
            let h = 1e-6;
            let along = |s: f64| -> Vec<f64> { y.iter().zip(&d).map(|(y, d)| y + s * d).collect() };
            let (plus, minus) = (along(h), along(-h));
            let (gp, gm) = (
                equations(&mut flow, &plus, &old, dt, &ext),
                equations(&mut flow, &minus, &old, dt, &ext),
            );
            // Row by row, against the row's own scale (its terms' sizes differ by decades):
            // 1.1e-7 at most measured (the differences' truncation), held to 3e-7; a sign
            // slip in the elimination gives 1.7.
            for r in 0..y.len() {
                let jd = (gp[r] - gm[r]) / (2.0 * h);
                let scale = g[r].abs().max(jd.abs()).max(1e-300);
                let error = (jd + g[r]).abs() / scale;
                assert!(
                    error < 3e-7,
                    "theta {theta}, row {r}: J d = {jd:e}, -G = {:e}",
                    -g[r]
                );
            }
        }
    }
}
