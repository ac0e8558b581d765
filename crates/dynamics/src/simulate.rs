//! Time integration of a [`Network`] over its schedule (docs/model.md sections 4 and 5).
//!
//! State per bladder k: the gas mass m_k; for a polytropic gas also theta_k = P_k V_k^n; and,
//! where the mechanics has a rate term (tau_k > 0 or C_a,k > 0), the tissue load z_k. Writing
//! `r = p - z - D_w dV(z)` (D_w = diag(K_w/A); dV = C z for a linear tissue, any
//! [`TissueResponse`] otherwise), the mechanics of docs/model.md section 5 is
//!
//! ```text
//!     (T + D_a C) dz/dt = r          for the differential bladders  (T = diag tau, D_a = diag C_a/A)
//!                     0 = r          for the algebraic ones (tau = 0, C_a = 0: the paper's case)
//! ```
//!
//! The algebraic loads are found by Newton's method inside every right-hand-side evaluation (an
//! index-1 system), warm-started from the last solution. Then `pc = z + tau dz/dt`,
//! `dV = dV(z)`, `y = dV / A`, and the gas law gives p from (m or theta, dV). A nonlinear
//! tissue gives its Jacobian dV/dz at every Newton iteration; its bladders must be algebraic.
//!
//! Contact (docs/model.md section 8), for the algebraic bladders coupled to others through the tissue:
//! - unilateral: the unknown is a contact variable w, the contact pressure max(w, 0); where
//!   w < 0 the skin has left the wall by the gap -w / K_w (lift-off and touch-down events);
//! - wall contact: a venting bladder whose base volume V0 + dV falls to its contact volume
//!   V_c ([`FLAT_FRACTION`] V0) is flat. Its row becomes the constraint `V0 + dV = V_c`, its
//!   load the pressure its walls pass to the skin, and the gas between them is vented to
//!   atmospheric pressure at the event (squeezed-flat and reopened events).
//!
//! Integration runs segment by segment between the breakpoints of all schedules, so no step
//! straddles a valve switching; a pressure-controlled inflation ends at an event located on the
//! dense output.

use crate::network::{Bladder, Network, NetworkError};
use crate::small_dense::SmallLu;
use crate::tissue::TissueResponse;
use cuffsim_ode::{Dopri5, End, Settings, Stats, System};
use cuffsim_pneumatics::{GasError, Phase};
use serde::{Deserialize, Serialize};

/// A bladder whose base volume V0 + dV falls to this fraction of its rest volume V0 is flat:
/// its walls touch (the fraction is the gap textures and seams leave, 3 um of a 3 mm bladder).
/// A bladder coupled to its neighbours through the tissue then carries the skin's load on its
/// walls (docs/model.md section 1's contact event, module docs); any other one stops the run.
pub const FLAT_FRACTION: f64 = 1e-3;

/// The chord method keeps its factored Jacobian while each iteration shrinks the step by this
/// factor or more. Measured on the bundled large-strain cycle (coarse section, its response
/// surface; `cargo test --release --bench large_strain_cycle -- --mesh coarse --online 10`):
/// at 0.2 the stale Jacobians contracted by only 0.15 per iteration, up to 12 iterations a
/// solve, 61 100 iterations and 684 Jacobians a cycle; at 0.01, 33 900 and 2 850, and the
/// cycle 27 % faster (0.1: 14 %, 0.005 the same, 0.002 and below slower again: a surface's
/// Jacobian costs about six volume evaluations).
const CHORD_CONTRACTION: f64 = 0.01;

/// How far the contact variable w must cross zero before a lift-off or touch-down event
/// fires, Pa.
const CONTACT_MARGIN_PA: f64 = 1e-6;

/// Integration and output settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IntegrationSettings {
    /// Relative tolerance of the integrator (verification runs use <= 1e-9).
    pub rtol: f64,
    /// Spacing of the uniform output samples, s (phase boundaries and events are added).
    pub output_interval_s: f64,
    /// Largest integration step, s.
    pub max_step_s: f64,
    /// End of the simulation, s; `None` means the end of the last bladder's last cycle.
    pub end_time_s: Option<f64>,
    /// Largest number of attempted steps over the whole run (a guard against runaway runs).
    pub max_steps: usize,
}

impl Default for IntegrationSettings {
    fn default() -> Self {
        IntegrationSettings {
            rtol: 1e-8,
            output_interval_s: 0.01,
            max_step_s: f64::INFINITY,
            end_time_s: None,
            max_steps: 10_000_000,
        }
    }
}

/// A failed simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The network is structurally wrong.
    #[error(transparent)]
    Network(#[from] NetworkError),
    /// The gas in a bladder has no physical pressure.
    #[error("bladder {bladder} at t = {time_s:.6} s: {source}")]
    Gas {
        /// Bladder number, 1-based.
        bladder: usize,
        /// Time, s.
        time_s: f64,
        /// What went wrong.
        source: GasError,
    },
    /// A neighbour's load pushed the skin under a bladder so far out that the bladder is flat.
    #[error(
        "bladder {bladder} squeezed flat at t = {time_s:.6} s: its gas volume fell to {volume_m3:e} m^3, \
         under {FLAT_FRACTION} of its rest volume (the neighbours' cross-talk pushes its skin outward; \
         the contact of its walls is modelled only for bladders coupled to others through the tissue \
         whose mechanics has no rate term)"
    )]
    SqueezedFlat {
        /// Bladder number, 1-based.
        bladder: usize,
        /// Time, s.
        time_s: f64,
        /// The remaining gas volume, m^3.
        volume_m3: f64,
    },
    /// A footprint's load left the range the tissue model answers for (a reduced model's
    /// training range).
    #[error(
        "bladder {bladder} at t = {time_s:.6} s: its tissue load reached {load_pa:.0} Pa, outside the \
         0 to {range_pa:.0} Pa the tissue model was trained and checked on (a load above it needs a \
         larger range; one below 0 pulls the skin outward, where the model does not answer)"
    )]
    TissueRange {
        /// Bladder number, 1-based.
        bladder: usize,
        /// Time, s.
        time_s: f64,
        /// The load, Pa.
        load_pa: f64,
        /// The model's range, Pa.
        range_pa: f64,
    },
    /// The integrator stopped.
    #[error("integration failed: {0}")]
    Integration(String),
}

/// What happened at an event.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EventRecord {
    /// Bladder number, 1-based.
    pub bladder: usize,
    /// Event time, s.
    pub time_s: f64,
    /// Gauge pressure of the bladder at the event, Pa.
    pub pressure_pa: f64,
    /// What the event was.
    pub kind: EventKind,
    /// The gas mass vented at once at a `squeezed_flat` event, kg (None at the others): the
    /// mass column steps down by it between the event's two rows, where the flow column has
    /// no share, so `mass = m0 + integral(flow) - sum(vented)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vented_mass_kg: Option<f64>,
}

/// Kinds of events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A pressure-controlled inflation reached its set pressure and the inflation valve closed.
    SetPressureReached,
    /// The contact pressure fell to zero and the skin left the bladder (unilateral contact).
    LiftOff,
    /// The skin met the bladder's wall again.
    TouchDown,
    /// The neighbours' load pushed the skin out until the bladder's walls touched: the walls
    /// carry the skin's load and the gas left between them vents at once to atmospheric
    /// pressure (its time constant, under a millisecond, is far below the integrator's steps).
    SqueezedFlat,
    /// The walls of a flat bladder parted again: its gas takes the load.
    Reopened,
}

/// An event function armed for the current segment.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Armed {
    /// Bladder k's gauge pressure reaching its set pressure.
    SetPressure(usize),
    /// Bladder k's contact variable w falling through zero (w > 0: in contact).
    LiftOff(usize),
    /// Bladder k's contact variable w rising through zero (w < 0: lifted, the gap is -w / K_w).
    TouchDown(usize),
    /// Bladder k's base volume falling to its contact volume (the walls touch).
    Flatten(usize),
    /// Bladder k's wall-contact pressure falling through zero (its gas takes the load again).
    Reopen(usize),
}

/// Sampled results of one bladder.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BladderSeries {
    /// Gauge pressure p, Pa.
    pub p_pa: Vec<f64>,
    /// Contact pressure on the skin pc, Pa.
    pub pc_pa: Vec<f64>,
    /// Mean inward skin displacement under the footprint y = dV / A, m.
    pub y_m: Vec<f64>,
    /// Gas mass, kg.
    pub mass_kg: Vec<f64>,
    /// Mass flow into the bladder, kg/s (at a valve switching or an event two samples of the
    /// same time: the left limit, then the right one).
    pub flow_kg_s: Vec<f64>,
    /// Gas volume V = V0 + dV + V_shell, m^3.
    pub volume_m3: Vec<f64>,
}

/// Counters of one run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RunStats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected_steps: usize,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: usize,
    /// Integration segments (between breakpoints and events).
    pub segments: usize,
}

/// The result of [`simulate`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Sample times, s (uniform samples plus every breakpoint and event, those twice: before
    /// and after the switching).
    pub time_s: Vec<f64>,
    /// Per-bladder series.
    pub bladders: Vec<BladderSeries>,
    /// Events in time order.
    pub events: Vec<EventRecord>,
    /// Work counters.
    pub stats: RunStats,
}

#[derive(Debug)]
enum ModelError {
    Gas {
        bladder: usize,
        source: GasError,
    },
    Flat {
        bladder: usize,
        volume_m3: f64,
    },
    Newton {
        residual_pa: f64,
    },
    Range {
        bladder: usize,
        load_pa: f64,
        range_pa: f64,
    },
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ModelError::Gas { bladder, source } => write!(f, "bladder {}: {source}", bladder + 1),
            ModelError::Flat { bladder, volume_m3 } => {
                write!(
                    f,
                    "bladder {} squeezed flat (gas volume {volume_m3:e} m^3)",
                    bladder + 1
                )
            }
            ModelError::Newton { residual_pa } => write!(
                f,
                "the algebraic tissue loads did not converge (residual {residual_pa:e} Pa)"
            ),
            ModelError::Range {
                bladder,
                load_pa,
                range_pa,
            } => write!(
                f,
                "bladder {}'s tissue load {load_pa:.0} Pa is outside the tissue model's range (0 to {range_pa:.0} Pa)",
                bladder + 1
            ),
        }
    }
}
impl std::error::Error for ModelError {}

/// The right-hand side: the network on its tissue plus the valve state of the current segment.
struct Model<'a> {
    net: &'a Network,
    tissue: &'a dyn TissueResponse,
    /// dV/dz, row-major n x n: read once for a linear tissue (C), at every Newton iteration of
    /// the algebraic loads otherwise.
    c: Vec<f64>,
    n: usize,
    polytropic: bool,
    /// Bladders whose load z is a state, and their position in the state vector.
    differential: Vec<usize>,
    algebraic: Vec<usize>,
    z_offset: usize,
    /// LU of (T + D_a C) restricted to the differential bladders.
    rate_matrix: Option<SmallLu>,
    /// Whether the algebraic bladders are coupled to each other through C.
    algebraic_coupled: bool,
    /// Bladders in unilateral contact with the skin (module docs): the algebraic ones coupled
    /// to others through the tissue, with a wall stiffness. Their unknown in `z` is then the
    /// contact variable w: the contact pressure is max(w, 0), and the skin has left the wall
    /// by the gap -min(w, 0) / K_w.
    unilateral: Vec<bool>,
    /// The loads on the tissue, max(w, 0) for the unilateral bladders (z otherwise).
    loads: Vec<f64>,
    /// Bladders whose walls may touch under the neighbours' load (the algebraic ones coupled to
    /// others through the tissue) and those whose walls touch now (set by the events). A flat
    /// bladder's row is the contact constraint `V0 + dV = V_c` and its load z the pressure the
    /// walls pass to the skin.
    may_flatten: Vec<bool>,
    flat: Vec<bool>,
    /// Each bladder's contact volume V_c = [`FLAT_FRACTION`] V0, m^3, and its rest compliance
    /// C_kk (the flat row's scale, m^3/Pa).
    contact_volume_m3: Vec<f64>,
    rest_compliance_m3_pa: Vec<f64>,
    phase: Vec<Phase>,
    supplying: Vec<bool>,
    /// The event functions armed in this segment.
    armed: Vec<Armed>,
    // Work arrays, length n unless noted.
    z: Vec<f64>,
    dv: Vec<f64>,
    p: Vec<f64>,
    volume: Vec<f64>,
    dpdv: Vec<f64>,
    t_gas: Vec<f64>,
    q: Vec<f64>,
    zdot: Vec<f64>,
    rate_rhs: Vec<f64>,
    resid: Vec<f64>,
    step: Vec<f64>,
    z_old: Vec<f64>,
    jac: Vec<f64>,
    jac_lu: SmallLu,
    /// Where the tissue asks for it ([`TissueResponse::reuse_jacobian`]), Newton's iterations
    /// keep the factored Jacobian while they contract (a chord method: the residual is exact,
    /// so the answer is the same to the tolerance). `chord_set` is
    /// the contact state (lifted, flat) it was formed in; `chord_fresh` asks for a new one.
    chord_valid: bool,
    chord_fresh: bool,
    chord_set: Vec<(bool, bool)>,
}

impl<'a> Model<'a> {
    fn new(net: &'a Network, tissue: &'a dyn TissueResponse) -> Result<Self, SimError> {
        net.validate_with(tissue)?;
        let n = net.len();
        let polytropic = net.air.polytropic_index != 1.0;
        let retardation = tissue.retardation_s();
        let (algebraic, differential): (Vec<usize>, Vec<usize>) = (0..n)
            .partition(|&k| retardation[k] == 0.0 && net.bladders[k].wall_damping_pa_s_m == 0.0);
        let mut c = vec![0.0; n * n];
        tissue.jacobian(&vec![0.0; n], &mut c);
        if !tissue.is_linear() && !differential.is_empty() {
            // The rate matrix (T + D_a dV/dz) would change with the load.
            return Err(SimError::Network(NetworkError::Unsupported(
                "a nonlinear tissue needs bladders whose mechanics has no rate term (no tissue \
                 retardation, no wall damping)"
                    .into(),
            )));
        }
        let compliance = |i: usize, j: usize| c[i * n + j];
        let z_offset = if polytropic { 2 * n } else { n };
        let d = differential.len();
        let rate_matrix = if d > 0 {
            let mut m = vec![0.0; d * d];
            for (a, &i) in differential.iter().enumerate() {
                let b = &net.bladders[i];
                let da = b.wall_damping_pa_s_m / b.area_m2;
                for (c, &j) in differential.iter().enumerate() {
                    m[a * d + c] = da * compliance(i, j);
                }
                m[a * d + a] += retardation[i];
            }
            Some(SmallLu::factor(&m, d).map_err(|_| {
                SimError::Network(NetworkError::Unsupported(
                    "the rate matrix (tau + C_a C / A) is singular".into(),
                ))
            })?)
        } else {
            None
        };
        let algebraic_coupled = algebraic
            .iter()
            .any(|&i| algebraic.iter().any(|&j| i != j && compliance(i, j) != 0.0));
        let na = algebraic.len();
        let rest_compliance_m3_pa = (0..n).map(|k| c[k * n + k]).collect();
        let may_flatten = (0..n)
            .map(|k| algebraic_coupled && algebraic.contains(&k))
            .collect();
        let unilateral = (0..n)
            .map(|k| {
                algebraic_coupled
                    && algebraic.contains(&k)
                    && net.bladders[k].wall_stiffness_pa_m > 0.0
            })
            .collect();
        Ok(Model {
            net,
            tissue,
            c,
            n,
            polytropic,
            differential,
            algebraic,
            z_offset,
            rate_matrix,
            algebraic_coupled,
            unilateral,
            loads: vec![0.0; n],
            may_flatten,
            flat: vec![false; n],
            contact_volume_m3: (net.bladders.iter())
                .map(|b| FLAT_FRACTION * b.initial_volume_m3)
                .collect(),
            rest_compliance_m3_pa,
            phase: vec![Phase::Idle; n],
            supplying: vec![true; n],
            armed: Vec::new(),
            z: vec![0.0; n],
            dv: vec![0.0; n],
            p: vec![0.0; n],
            volume: vec![0.0; n],
            dpdv: vec![0.0; n],
            t_gas: vec![net.air.temperature_k; n],
            q: vec![0.0; n],
            zdot: vec![0.0; n],
            rate_rhs: vec![0.0; d],
            resid: vec![0.0; na],
            step: vec![0.0; na],
            z_old: vec![0.0; na],
            jac: vec![0.0; na * na],
            jac_lu: SmallLu::factor(&identity(na), na).expect("identity"),
            chord_valid: false,
            chord_fresh: false,
            chord_set: vec![(false, false); n],
        })
    }

    fn dim(&self) -> usize {
        self.z_offset + self.differential.len()
    }

    fn theta(&self, y: &[f64], k: usize) -> f64 {
        if self.polytropic {
            y[self.n + k]
        } else {
            self.net.air.theta_isothermal(y[k])
        }
    }

    /// Whether the skin has left unilateral bladder k (its contact variable is negative). A
    /// flat bladder's load is the walls' pressure, never clipped: Newton's iterates may take it
    /// below zero on their way, and the reopening event ends the flat state before it is.
    fn is_lifted(&self, k: usize) -> bool {
        self.unilateral[k] && !self.flat[k] && self.z[k] < 0.0
    }

    /// The gas volume without the shell's share: V0 + dV in contact, less the gap's volume
    /// `A min(w, 0) / K_w` where the skin has left a unilateral bladder.
    fn base_volume(&self, k: usize) -> f64 {
        let b = &self.net.bladders[k];
        if self.is_lifted(k) {
            b.initial_volume_m3 + self.dv[k] + b.area_m2 * self.z[k] / b.wall_stiffness_pa_m
        } else {
            b.initial_volume_m3 + self.dv[k]
        }
    }

    /// p, V, dp/dV for bladder k (after [`Model::update_dv`]).
    fn gas(&mut self, y: &[f64], k: usize) -> Result<(), ModelError> {
        self.gas_at(y, k, self.base_volume(k))
    }

    /// p, V, dp/dV for bladder k at the base volume `base_m3`.
    fn gas_at(&mut self, y: &[f64], k: usize, base_m3: f64) -> Result<(), ModelError> {
        let b = &self.net.bladders[k];
        let g = (self.net.air)
            .pressure(self.theta(y, k), base_m3, b.shell_compliance_m3_pa)
            .map_err(|source| ModelError::Gas { bladder: k, source })?;
        self.p[k] = g.gauge_pa;
        self.volume[k] = g.volume_m3;
        self.dpdv[k] = g.dp_dvolume_pa_m3;
        Ok(())
    }

    /// dV of the loads: z, with the unilateral bladders' contact variables clipped at zero.
    fn update_dv(&mut self) {
        self.update_loads();
        if self.unilateral.iter().any(|u| *u) {
            self.tissue.volumes(&self.loads, &mut self.dv);
        } else {
            self.tissue.volumes(&self.z, &mut self.dv);
        }
    }

    /// The loads the tissue sees (z, the unilateral bladders' clipped at zero) into `loads`.
    fn update_loads(&mut self) {
        for k in 0..self.n {
            self.loads[k] = if self.unilateral[k] && !self.flat[k] {
                self.z[k].max(0.0)
            } else {
                self.z[k]
            };
        }
    }

    /// The converged loads against the tissue's range (Newton's iterates may pass beyond it on
    /// their way; the tissue model answers there, less accurately, and the state is checked).
    fn check_range(&self) -> Result<(), ModelError> {
        if let Some(range) = self.tissue.load_range()
            && let Some(bladder) = (0..self.n).find(|&k| !range.contains(self.loads[k]))
        {
            return Err(ModelError::Range {
                bladder,
                load_pa: self.loads[bladder],
                range_pa: range.top_pa,
            });
        }
        Ok(())
    }

    /// Residuals r_i = p_i - z_i - K_w,i dV_i / A_i of the algebraic bladders at the current z,
    /// with the gas pressures and sensitivities they need; a flat bladder's is its contact
    /// constraint `(V0 + dV - V_c) / C_kk`, in Pa like the others.
    fn algebraic_residuals(&mut self, y: &[f64]) -> Result<(), ModelError> {
        self.update_dv();
        for a in 0..self.algebraic.len() {
            let k = self.algebraic[a];
            if self.flat[k] {
                self.resid[a] = (self.base_volume(k) - self.contact_volume_m3[k])
                    / self.rest_compliance_m3_pa[k];
                // The gas between the walls: its pressure is read, not balanced.
                self.gas_or_contact(y, k)?;
                continue;
            }
            self.gas(y, k)?;
            let b = &self.net.bladders[k];
            self.resid[a] = self.p[k] - self.z[k] - b.wall_stiffness_pa_m / b.area_m2 * self.dv[k];
        }
        Ok(())
    }

    /// [`Model::gas`] for a flat bladder, whose Newton iterates may pass its walls: the gas is
    /// read at no less than its contact volume (at convergence it is exactly there).
    fn gas_or_contact(&mut self, y: &[f64], k: usize) -> Result<(), ModelError> {
        self.gas_at(y, k, self.base_volume(k).max(self.contact_volume_m3[k]))
    }

    /// The pressure bladder k's walls pass to the skin beyond its gas's share,
    /// `z - (p - K_w dV / A)` (positive while a flat bladder's walls carry load).
    fn wall_contact_pa(&self, k: usize) -> f64 {
        let b = &self.net.bladders[k];
        self.z[k] - (self.p[k] - b.wall_stiffness_pa_m / b.area_m2 * self.dv[k])
    }

    /// A bladder whose base volume V0 + dV is below [`FLAT_FRACTION`] of V0 is flat: an error
    /// where wall contact is not modelled. Where it is, the events stop a step at the contact
    /// volume, so only a trial state far past it (half of it) is refused.
    fn check_flat(&self) -> Result<(), ModelError> {
        for (k, b) in self.net.bladders.iter().enumerate() {
            let v = self.base_volume(k);
            let limit = if self.may_flatten[k] { 0.5 } else { 1.0 };
            if v < limit * FLAT_FRACTION * b.initial_volume_m3 {
                return Err(ModelError::Flat {
                    bladder: k,
                    volume_m3: v,
                });
            }
        }
        Ok(())
    }

    /// True when the algebraic loads are found by the chord method: a nonlinear tissue whose
    /// Jacobian costs several volume evaluations ([`TissueResponse::reuse_jacobian`]).
    fn chord(&self) -> bool {
        !self.tissue.is_linear() && self.tissue.reuse_jacobian() && self.algebraic_coupled
    }

    /// The Newton step for the algebraic loads (into `resid`), from the residuals in `resid`.
    /// J_ij = (dp_i/dV_i - K_w,i/A_i) C_ij - delta_ij is -(I + D C) with D > 0, never singular.
    /// Where a unilateral bladder is lifted (w_j < 0) its load is 0, so column j loses its C
    /// term, and its own gas volume moves with the gap: J_jj = dp_j/dV_j A_j / K_w,j - 1 (the
    /// generalised Jacobian of the semismooth equations; at w = 0 the contact side).
    fn newton_step(&mut self) -> Result<(), ModelError> {
        let na = self.algebraic.len();
        let n = self.n;
        if self.chord() {
            let same_set = (0..n).all(|k| self.chord_set[k] == (self.is_lifted(k), self.flat[k]));
            if self.chord_valid && !self.chord_fresh && same_set {
                for r in self.resid.iter_mut() {
                    *r = -*r;
                }
                self.jac_lu.solve(&mut self.resid);
                return Ok(());
            }
            for k in 0..n {
                self.chord_set[k] = (self.is_lifted(k), self.flat[k]);
            }
            self.chord_valid = true;
            self.chord_fresh = false;
        }
        if !self.tissue.is_linear() {
            // At the loads the volumes were read at (the lifted bladders' clipped).
            self.update_loads();
            self.tissue.jacobian(&self.loads, &mut self.c);
        }
        if !self.algebraic_coupled {
            for a in 0..na {
                let k = self.algebraic[a];
                let b = &self.net.bladders[k];
                let dr =
                    (self.dpdv[k] - b.wall_stiffness_pa_m / b.area_m2) * self.c[k * n + k] - 1.0;
                self.resid[a] = -self.resid[a] / dr;
            }
            return Ok(());
        }
        for (a, &i) in self.algebraic.iter().enumerate() {
            let b = &self.net.bladders[i];
            let kw_a = b.wall_stiffness_pa_m / b.area_m2;
            for (c, &j) in self.algebraic.iter().enumerate() {
                let delta = if a == c { 1.0 } else { 0.0 };
                let lifted_j = self.is_lifted(j);
                self.jac[a * na + c] = if self.flat[i] {
                    // d(V0 + dV_i - V_c)/dz_j / C_ii
                    if lifted_j {
                        0.0
                    } else {
                        self.c[i * n + j] / self.rest_compliance_m3_pa[i]
                    }
                } else if !lifted_j {
                    (self.dpdv[i] - kw_a) * self.c[i * n + j] - delta
                } else if a == c {
                    self.dpdv[i] * b.area_m2 / b.wall_stiffness_pa_m - 1.0
                } else {
                    0.0
                };
            }
        }
        if self.jac_lu.factor_in_place(&self.jac).is_err() {
            self.chord_valid = false;
            self.check_flat()?;
            return Err(ModelError::Newton {
                residual_pa: f64::INFINITY,
            });
        }
        for r in self.resid.iter_mut() {
            *r = -*r;
        }
        self.jac_lu.solve(&mut self.resid);
        Ok(())
    }

    /// Fill z, dV, p, V, T_gas from the state: differential loads are read, algebraic ones
    /// solved by Newton's method, warm-started from the last solution. A trial point where a
    /// bladder has no physical volume halves the step (the exact solution always has one).
    fn solve_state(&mut self, y: &[f64]) -> Result<(), ModelError> {
        for (a, &k) in self.differential.iter().enumerate() {
            self.z[k] = y[self.z_offset + a];
        }
        let na = self.algebraic.len();
        if na > 0 {
            let p_scale = self.net.air.p_atm_pa;
            self.algebraic_residuals(y)?;
            let mut converged = false;
            let mut last_rel = f64::INFINITY;
            for _iter in 0..60 {
                self.newton_step()?;
                let mut step = std::mem::take(&mut self.step);
                let mut z_old = std::mem::take(&mut self.z_old);
                step.copy_from_slice(&self.resid);
                for (a, &k) in self.algebraic.iter().enumerate() {
                    z_old[a] = self.z[k];
                }
                let mut lambda = 1.0;
                loop {
                    for (a, &k) in self.algebraic.iter().enumerate() {
                        self.z[k] = z_old[a] + lambda * step[a];
                    }
                    match self.algebraic_residuals(y) {
                        Ok(()) => break,
                        Err(e) if lambda < 1e-12 => return Err(e),
                        Err(_) => lambda *= 0.5,
                    }
                }
                let rel = self
                    .algebraic
                    .iter()
                    .enumerate()
                    .map(|(a, &k)| (lambda * step[a]).abs() / (self.z[k].abs() + p_scale))
                    .fold(0.0, f64::max);
                self.step = step;
                self.z_old = z_old;
                // Quadratic convergence: a step of 1e-13 of the scale leaves round-off behind it.
                // (Stopping the chord once theta / (1 - theta) of its step, theta its last
                // contraction, is below that, as Hairer and Wanner's simplified Newton does,
                // saves 15 % of its iterations but moves events by 4e-5 s: the loads it leaves
                // are 1e-8 Pa off, and a slow event function turns that into time.)
                if lambda == 1.0 && rel <= 1e-13 {
                    converged = true;
                    break;
                }
                // A chord step that needed damping or contracted by less than CHORD_CONTRACTION:
                // the next iteration takes a fresh Jacobian.
                if lambda < 1.0 || rel > CHORD_CONTRACTION * last_rel {
                    self.chord_fresh = true;
                }
                last_rel = rel;
            }
            if !converged {
                self.check_flat()?;
                let residual_pa = self.resid.iter().fold(0.0f64, |m, r| m.max(r.abs()));
                return Err(ModelError::Newton { residual_pa });
            }
        } else {
            self.update_dv();
        }
        self.check_flat()?;
        self.check_range()?;
        for k in 0..self.n {
            self.gas(y, k)?;
            self.t_gas[k] = self.net.air.gas_temperature(
                self.net.air.p_atm_pa + self.p[k],
                self.volume[k],
                y[k],
            );
        }
        Ok(())
    }

    /// Everything at (t, y): loads, pressures, flows and the rates of the loads.
    fn evaluate(&mut self, y: &[f64]) -> Result<(), ModelError> {
        self.solve_state(y)?;
        let net = self.net;
        for k in 0..self.n {
            self.q[k] = net.bladders[k].valving.mass_flow(
                self.phase[k],
                self.supplying[k],
                self.p[k],
                self.t_gas[k],
                &net.air,
                &net.reference,
            );
            if self.flat[k] && !(self.phase[k] == Phase::Inflate && self.supplying[k]) {
                // The gas between touching walls is at the vent's pressure (module docs).
                self.q[k] = 0.0;
            }
        }
        if let Some(lu) = &self.rate_matrix {
            let r = &mut self.rate_rhs;
            for (a, &k) in self.differential.iter().enumerate() {
                let b = &net.bladders[k];
                r[a] = self.p[k] - self.z[k] - b.wall_stiffness_pa_m / b.area_m2 * self.dv[k];
            }
            lu.solve(r);
            for (a, &k) in self.differential.iter().enumerate() {
                self.zdot[k] = r[a];
            }
        }
        Ok(())
    }

    /// Arm the segment's event functions (after `solve_state`): each supplied inflation's set
    /// pressure (a bladder already at it stops at once), and for each contact the one event
    /// that can come next (an event just located sits on its own threshold, where re-solving
    /// the state could fire it again). Lift-off and touch-down end a step where the contact
    /// law has its kink; `lifted` is which bladders the events left lifted.
    fn arm(&mut self, lifted: &[bool]) {
        self.armed.clear();
        for k in 0..self.n {
            if self.phase[k] == Phase::Inflate
                && self.supplying[k]
                && let Some(set) = self.net.bladders[k].valving.set_pressure_pa
            {
                if self.p[k] >= set {
                    self.supplying[k] = false;
                } else {
                    self.armed.push(Armed::SetPressure(k));
                }
            }
        }
        for k in (0..self.n).filter(|&k| self.unilateral[k] && !self.flat[k]) {
            self.armed.push(if lifted[k] {
                Armed::TouchDown(k)
            } else {
                Armed::LiftOff(k)
            });
        }
        // Wall contact of a bladder squeezed flat, and its walls parting.
        for k in (0..self.n).filter(|&k| self.may_flatten[k] && !lifted[k]) {
            self.armed.push(if self.flat[k] {
                Armed::Reopen(k)
            } else {
                Armed::Flatten(k)
            });
        }
    }

    /// The armed event `index` has fired: switch the valve or contact state (and vent a flat
    /// bladder's gas in `y`); the bladder and what happened.
    fn fire(&mut self, index: usize, lifted: &mut [bool], y: &mut [f64]) -> (usize, EventKind) {
        match self.armed[index] {
            Armed::SetPressure(k) => {
                self.supplying[k] = false;
                (k, EventKind::SetPressureReached)
            }
            Armed::LiftOff(k) => {
                lifted[k] = true;
                (k, EventKind::LiftOff)
            }
            Armed::TouchDown(k) => {
                lifted[k] = false;
                (k, EventKind::TouchDown)
            }
            Armed::Flatten(k) => {
                self.flat[k] = true;
                vent_to_contact_volume(self.net, self, y, k);
                (k, EventKind::SqueezedFlat)
            }
            Armed::Reopen(k) => {
                self.flat[k] = false;
                (k, EventKind::Reopened)
            }
        }
    }

    /// Contact pressure pc_k = z_k + tau_k dz_k/dt (valid after `evaluate`).
    fn contact_pressure(&self, k: usize) -> f64 {
        let tau = self.tissue.retardation_s()[k];
        if self.flat[k] {
            self.z[k]
        } else if self.unilateral[k] {
            self.z[k].max(0.0)
        } else if tau == 0.0 && self.net.bladders[k].wall_damping_pa_s_m == 0.0 {
            self.z[k]
        } else {
            self.z[k] + tau * self.zdot[k]
        }
    }
}

fn identity(n: usize) -> Vec<f64> {
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        m[i * n + i] = 1.0;
    }
    m
}

impl System for Model<'_> {
    type Error = ModelError;

    fn dim(&self) -> usize {
        Model::dim(self)
    }

    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), ModelError> {
        self.evaluate(y)?;
        let n = self.n;
        dy[..n].copy_from_slice(&self.q);
        if self.polytropic {
            for k in 0..n {
                dy[n + k] = self
                    .net
                    .air
                    .theta_rate(self.q[k], self.volume[k], self.t_gas[k]);
            }
        }
        for (a, &k) in self.differential.iter().enumerate() {
            dy[self.z_offset + a] = self.zdot[k];
        }
        Ok(())
    }

    fn event_count(&self) -> usize {
        self.armed.len()
    }

    fn events(&mut self, _t: f64, y: &[f64], g: &mut [f64]) -> Result<(), ModelError> {
        self.solve_state(y)?;
        for (e, armed) in self.armed.iter().enumerate() {
            g[e] = match *armed {
                Armed::SetPressure(k) => {
                    let set = self.net.bladders[k]
                        .valving
                        .set_pressure_pa
                        .unwrap_or(f64::INFINITY);
                    self.p[k] - set
                }
                // A margin far above the loads' round-off (1e-11 Pa at rest) and far below
                // any contact pressure of interest keeps round-off from firing them.
                Armed::LiftOff(k) => -self.z[k] - CONTACT_MARGIN_PA,
                Armed::TouchDown(k) => self.z[k] - CONTACT_MARGIN_PA,
                Armed::Flatten(k) => self.contact_volume_m3[k] - self.base_volume(k),
                Armed::Reopen(k) => -self.wall_contact_pa(k) - CONTACT_MARGIN_PA,
            };
        }
        Ok(())
    }
}

/// The end of the last bladder's last cycle, s.
pub fn schedule_end_s(bladders: &[Bladder]) -> f64 {
    bladders
        .iter()
        .map(|b| b.schedule.end_s())
        .fold(0.0, f64::max)
}

/// Sorted, merged breakpoints (valve switchings) of all schedules inside [0, end], with 0 and
/// end themselves.
pub fn breakpoints(bladders: &[Bladder], end: f64) -> Vec<f64> {
    let mut t: Vec<f64> = bladders
        .iter()
        .flat_map(|b| b.schedule.boundaries())
        .chain([0.0, end])
        .filter(|&t| (0.0..=end).contains(&t))
        .collect();
    t.sort_by(f64::total_cmp);
    t.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * end.max(1.0));
    t
}

/// The gas left between a flat bladder's walls at atmospheric pressure: its mass (and
/// polytropic state) in `y` at the contact volume. The excess vents at the event; the flow
/// column does not show that impulse, the mass column's step does.
fn vent_to_contact_volume(net: &Network, model: &Model<'_>, y: &mut [f64], k: usize) {
    let air = &net.air;
    let v_c = model.contact_volume_m3[k];
    y[k] = air.mass(air.p_atm_pa, v_c, air.temperature_k);
    if model.polytropic {
        y[model.n + k] = air.theta(0.0, v_c);
    }
}

/// Simulate the network over its schedule and return the sampled trajectory.
pub fn simulate(net: &Network, solver: &IntegrationSettings) -> Result<Trajectory, SimError> {
    simulate_on(net, &net.tissue, solver)
}

/// The integrator's error `e` in a segment starting at `t` as the run's error, the bladder
/// numbered from 1.
fn sim_error(t: f64, e: cuffsim_ode::Error<ModelError>) -> SimError {
    match e {
        cuffsim_ode::Error::System {
            t,
            source: ModelError::Gas { bladder, source },
        } => SimError::Gas {
            bladder: bladder + 1,
            time_s: t,
            source,
        },
        cuffsim_ode::Error::System {
            t,
            source: ModelError::Flat { bladder, volume_m3 },
        } => SimError::SqueezedFlat {
            bladder: bladder + 1,
            time_s: t,
            volume_m3,
        },
        cuffsim_ode::Error::System {
            t,
            source:
                ModelError::Range {
                    bladder,
                    load_pa,
                    range_pa,
                },
        } => SimError::TissueRange {
            bladder: bladder + 1,
            time_s: t,
            load_pa,
            range_pa,
        },
        other => SimError::Integration(format!("{other} (segment starting at t = {t:.6} s)")),
    }
}

/// The model's error at time `t` as the run's error.
fn model_error(t: f64, e: ModelError) -> SimError {
    sim_error(t, cuffsim_ode::Error::System { t, source: e })
}

/// The initial state, every bladder at rest at atmospheric pressure with no load on the
/// tissue, and the absolute tolerances of its components.
fn initial_state(net: &Network, model: &Model, rtol: f64) -> (Vec<f64>, Vec<f64>) {
    let n = net.len();
    let dim = model.dim();
    let mut y = vec![0.0; dim];
    let mut atol = vec![0.0; dim];
    for k in 0..n {
        let m0 = net.rest_mass_kg(k);
        y[k] = m0;
        atol[k] = rtol * m0;
        if model.polytropic {
            let th = net.air.theta(0.0, net.bladders[k].initial_volume_m3);
            y[n + k] = th;
            atol[n + k] = rtol * th;
        }
    }
    for a in 0..model.differential.len() {
        // Loads are pressures: an absolute scale of 1 kPa.
        atol[model.z_offset + a] = rtol * 1e3;
    }
    (y, atol)
}

/// Append the state `y` at `t` to the trajectory, the model evaluated there.
fn record_state(
    model: &mut Model<'_>,
    net: &Network,
    traj: &mut Trajectory,
    t: f64,
    y: &[f64],
) -> Result<(), SimError> {
    model.evaluate(y).map_err(|e| model_error(t, e))?;
    traj.time_s.push(t);
    for k in 0..model.n {
        let b = &mut traj.bladders[k];
        b.p_pa.push(model.p[k]);
        b.pc_pa.push(model.contact_pressure(k));
        b.y_m.push(model.dv[k] / net.bladders[k].area_m2);
        b.mass_kg.push(y[k]);
        b.flow_kg_s.push(model.q[k]);
        b.volume_m3.push(model.volume[k]);
    }
    Ok(())
}

/// A run while it integrates: the model, the integrator, the state and what has been recorded.
struct Run<'n, 'm> {
    net: &'n Network,
    model: Model<'m>,
    ig: Dopri5,
    solver: &'n IntegrationSettings,
    y: Vec<f64>,
    traj: Trajectory,
    /// Output interval, s, and the rounding allowed at a sample time.
    dt: f64,
    eps: f64,
    /// The next output sample (sample 0 is t = 0).
    next_sample: u64,
    /// Each bladder's inflation cycle whose supply has been opened.
    inflation_cycle: Vec<Option<u32>>,
    /// Which unilateral bladders the skin has left, as the events found (all touch at rest).
    lifted: Vec<bool>,
}

impl Run<'_, '_> {
    /// Append the state `y` at `t` to the trajectory.
    fn record(&mut self, t: f64, y: &[f64]) -> Result<(), SimError> {
        record_state(&mut self.model, self.net, &mut self.traj, t, y)
    }

    /// Append the current state at `t` to the trajectory.
    fn record_current(&mut self, t: f64) -> Result<(), SimError> {
        record_state(&mut self.model, self.net, &mut self.traj, t, &self.y)
    }

    /// Set each bladder's phase for the segment around `mid`; a new inflation opens the
    /// supply again.
    fn enter_phases(&mut self, mid: f64) {
        for k in 0..self.net.len() {
            let (phase, cycle) = self.net.bladders[k].schedule.phase_at(mid);
            self.model.phase[k] = phase;
            if phase == Phase::Inflate && self.inflation_cycle[k] != Some(cycle) {
                self.inflation_cycle[k] = Some(cycle);
                self.model.supplying[k] = true;
            }
        }
    }

    /// Integrate from `t` towards `b` until `b` or the first event, recording the output
    /// samples passed and the state where it stopped.
    fn integrate_to(&mut self, t: f64, b: f64) -> Result<End, SimError> {
        let used = self.ig.stats.steps + self.ig.stats.rejected;
        self.ig
            .set_max_steps(self.solver.max_steps.saturating_sub(used).max(1));
        let (dt, eps, dim) = (self.dt, self.eps, self.model.dim());
        let mut buffered: Vec<(f64, Vec<f64>)> = Vec::new();
        let next_sample = &mut self.next_sample;
        let end_of_call = self
            .ig
            .integrate(&mut self.model, t, b, &mut self.y, |step| {
                loop {
                    let ts = *next_sample as f64 * dt;
                    if ts >= step.t1 - eps {
                        break;
                    }
                    let mut ys = vec![0.0; dim];
                    step.interpolate(ts, &mut ys);
                    buffered.push((ts, ys));
                    *next_sample += 1;
                }
            })
            .map_err(|e| sim_error(t, e))?;
        self.traj.stats.segments += 1;
        let t_stop = match end_of_call {
            End::Reached => b,
            End::Event { t, .. } => t,
        };
        for (ts, ys) in buffered {
            self.record(ts, &ys)?;
        }
        self.record_current(t_stop)?;
        while (self.next_sample as f64 * dt) <= t_stop + eps {
            self.next_sample += 1;
        }
        Ok(end_of_call)
    }

    /// One segment between valve switchings `a` and `b`: integrate, and at each event fire
    /// it, record it and go on from it.
    fn segment(&mut self, a: f64, b: f64) -> Result<(), SimError> {
        self.enter_phases(0.5 * (a + b));
        if a == 0.0 {
            self.record_current(0.0)?;
        }
        let mut t = a;
        loop {
            // Arm the set-pressure events; a bladder already at its set pressure stops at once.
            self.model
                .solve_state(&self.y)
                .map_err(|e| model_error(t, e))?;
            self.model.arm(&self.lifted);
            // At a valve switching or an event the flow jumps: the row just recorded at t holds
            // the values before it, this one those after (Modelica and FMI result files do the
            // same), so integrating the flow column with the trapezoid rule is exact there.
            if t > 0.0 {
                self.record_current(t)?;
            }
            match self.integrate_to(t, b)? {
                End::Reached => return Ok(()),
                End::Event { index, t: te } => {
                    let before = self.y.clone();
                    let (k, kind) = self.model.fire(index, &mut self.lifted, &mut self.y);
                    self.traj.events.push(EventRecord {
                        bladder: k + 1,
                        time_s: te,
                        pressure_pa: *self.traj.bladders[k].p_pa.last().unwrap(),
                        kind,
                        vented_mass_kg: (kind == EventKind::SqueezedFlat)
                            .then(|| before[k] - self.y[k]),
                    });
                    t = te;
                    if b - t <= 1e-12 * b.max(1.0) {
                        return Ok(());
                    }
                }
            }
        }
    }
}

/// [`simulate`] with the bladders on `tissue` in place of [`Network::tissue`]: the same gas,
/// valves, schedule, events and integrator on any [`TissueResponse`].
pub fn simulate_on(
    net: &Network,
    tissue: &dyn TissueResponse,
    solver: &IntegrationSettings,
) -> Result<Trajectory, SimError> {
    let model = Model::new(net, tissue)?;
    let n = net.len();
    let end = solver
        .end_time_s
        .unwrap_or_else(|| schedule_end_s(&net.bladders));
    if !(end > 0.0) {
        return Err(SimError::Integration("the schedule has zero length".into()));
    }
    let (y, atol) = initial_state(net, &model, solver.rtol);
    let ig = Dopri5::new(Settings {
        rtol: solver.rtol,
        atol,
        max_step: solver.max_step_s,
        max_steps: solver.max_steps,
    });
    let dt = solver.output_interval_s;
    let mut run = Run {
        net,
        model,
        ig,
        solver,
        y,
        traj: Trajectory {
            bladders: vec![BladderSeries::default(); n],
            ..Trajectory::default()
        },
        dt,
        eps: 1e-9 * dt,
        next_sample: 1,
        inflation_cycle: vec![None; n],
        lifted: vec![false; n],
    };
    for seg in breakpoints(&net.bladders, end).windows(2) {
        run.segment(seg[0], seg[1])?;
    }
    let Stats {
        steps,
        rejected,
        rhs_evals,
    } = run.ig.stats;
    let mut traj = run.traj;
    traj.stats.steps = steps;
    traj.stats.rejected_steps = rejected;
    traj.stats.rhs_evaluations = rhs_evals;
    Ok(traj)
}
