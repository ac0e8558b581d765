//! The monolithic implicit stepping of gas and displacement field (see the crate docs).

use crate::pcg::{PcgError, pcg};
use crate::sdirk::{self, GAMMA, STAGES};
use cuffsim_dynamics::Bladder;
use cuffsim_dynamics::simulate::{BladderSeries, RunStats, Trajectory};
use cuffsim_dynamics::simulate::{FLAT_FRACTION, breakpoints, schedule_end_s};
use cuffsim_fem::assembly::mixed::Factor;
use cuffsim_fem::assembly::{Method, Ordering, Precision, fill_for};
use cuffsim_fem::small_strain::solid::{assemble, footprint_vectors, number_dofs};
use cuffsim_fem::{FemError, Material, Supports};
use cuffsim_mesh::TetMesh;
use cuffsim_pneumatics::{Air, GasError, IsoReference, Phase};
use faer::sparse::SparseColMat;
use faer::{Mat, Par};
use rayon::prelude::*;
use std::time::Instant;

/// What the direct stepper integrates: the mesh and its materials, the supports, the bladders
/// on the mesh's footprints (bladder k on footprint k), and one retardation time.
pub struct DirectProblem<'a> {
    /// The limb, with `footprints` equal to the number of bladders.
    pub mesh: &'a TetMesh,
    /// Material per region (the displacement form is used whatever nu is).
    pub materials: &'a [Material],
    /// Bone and end conditions.
    pub supports: &'a Supports,
    /// The bladders; their schedules and valves drive the run.
    pub bladders: &'a [Bladder],
    /// Air and ambient (isothermal: polytropic index 1).
    pub air: Air,
    /// ISO 6358 reference conditions.
    pub reference: IsoReference,
    /// Kelvin-Voigt retardation time tau of the tissue, s.
    pub retardation_s: f64,
}

/// Integration and output settings of the direct stepper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectSettings {
    /// Relative tolerance of the local error of gas masses and bladder volumes.
    pub rtol: f64,
    /// Spacing of the output samples, s; every sample (and every phase boundary) ends a step,
    /// as a general FE code lands its increments on requested output times.
    pub output_interval_s: f64,
    /// End of the simulation, s; `None` means the end of the last bladder's last cycle.
    pub end_time_s: Option<f64>,
    /// Largest number of attempted steps.
    pub max_steps: usize,
    /// Relative residual at which a PCG solve stops.
    pub pcg_tolerance: f64,
    /// Parallelism of assembly, factorisation and triangular solves.
    pub par: Par,
    /// The precision K is factorised in for the preconditioner: f64, or f32 (half the
    /// factor's memory; PCG reaches the same tolerance in a few more iterations).
    pub precision: Precision,
}

impl Default for DirectSettings {
    fn default() -> Self {
        DirectSettings {
            rtol: 1e-8,
            output_interval_s: 0.1,
            end_time_s: None,
            max_steps: 1_000_000,
            pcg_tolerance: 1e-10,
            par: Par::rayon(0),
            precision: Precision::default(),
        }
    }
}

/// Work counters and timings of a direct run.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct DirectStats {
    /// Free displacement unknowns.
    pub unknowns: usize,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (error too large, Newton not converging, a non-physical trial state).
    pub rejected_steps: usize,
    /// Newton iterations over all stages.
    pub newton_iterations: usize,
    /// PCG iterations over all Newton iterations.
    pub pcg_iterations: usize,
    /// Assembly, ordering and factorisation of the preconditioner, s.
    pub setup_s: f64,
    /// The time stepping, s.
    pub stepping_s: f64,
    /// Of which: applying the preconditioner (triangular solves with the factor of K), s.
    pub precondition_s: f64,
    /// Of which: products with the stiffness, s.
    pub stiffness_products_s: f64,
}

/// The result of [`simulate_direct`].
#[derive(Debug, Clone)]
pub struct DirectRun {
    /// Samples in the reduced path's format (same series, same units).
    pub trajectory: Trajectory,
    /// Counters.
    pub stats: DirectStats,
}

/// A failed direct run.
#[derive(Debug, thiserror::Error)]
pub enum DirectError {
    /// Assembly or the preconditioner's factorisation failed.
    #[error(transparent)]
    Fem(#[from] FemError),
    /// The problem uses something the direct stepper does not implement.
    #[error("the direct stepper does not handle this study: {0}")]
    Unsupported(String),
    /// The gas has no physical state at an accepted point.
    #[error("bladder {bladder} at t = {time_s:.6} s: {source}")]
    Gas {
        /// Bladder number, 1-based.
        bladder: usize,
        /// Time, s.
        time_s: f64,
        /// What went wrong.
        source: GasError,
    },
    /// A bladder's volume collapsed (the step size went to nothing trying to pass it).
    #[error(
        "bladder {bladder} squeezed flat near t = {time_s:.6} s: its gas volume falls under {FLAT_FRACTION} of its rest volume"
    )]
    SqueezedFlat {
        /// Bladder number, 1-based.
        bladder: usize,
        /// Time, s.
        time_s: f64,
    },
    /// The step size fell below round-off.
    #[error("step size underflow at t = {time_s:.6} s: {reason}")]
    StepTooSmall {
        /// Time, s.
        time_s: f64,
        /// The last reason a step failed.
        reason: String,
    },
    /// A tissue solve failed.
    #[error("tissue solve at t = {time_s:.6} s: {source}")]
    Pcg {
        /// Time, s.
        time_s: f64,
        /// The PCG failure.
        source: PcgError,
    },
    /// The step budget ran out.
    #[error("more than {0} steps")]
    TooManySteps(usize),
}

/// Why one trial step failed (it is retried with a smaller step).
enum StepFailure {
    Gas(usize, GasError),
    Flat(usize),
    Newton(String),
    Pcg(PcgError),
}

impl StepFailure {
    fn describe(&self) -> String {
        match self {
            StepFailure::Gas(k, e) => format!("bladder {}: {e}", k + 1),
            StepFailure::Flat(k) => format!("bladder {} squeezed flat", k + 1),
            StepFailure::Newton(s) => s.clone(),
            StepFailure::Pcg(e) => e.to_string(),
        }
    }
}

/// The stiffness over the free unknowns with both triangles stored by rows, so the product
/// splits over rows across threads.
struct Csr {
    row_ptr: Vec<usize>,
    col_idx: Vec<usize>,
    values: Vec<f64>,
}

impl Csr {
    /// From the lower triangle in compressed columns (faer's assembly output).
    fn from_lower(k: &SparseColMat<usize, f64>) -> Csr {
        let n = k.nrows();
        let (cp, ri, v) = (k.symbolic().col_ptr(), k.symbolic().row_idx(), k.val());
        let mut count = vec![0usize; n + 1];
        for j in 0..n {
            for &i in &ri[cp[j]..cp[j + 1]] {
                count[i + 1] += 1;
                if i != j {
                    count[j + 1] += 1;
                }
            }
        }
        for r in 0..n {
            count[r + 1] += count[r];
        }
        let mut next = count.clone();
        let mut col_idx = vec![0; count[n]];
        let mut values = vec![0.0; count[n]];
        for j in 0..n {
            for e in cp[j]..cp[j + 1] {
                let i = ri[e];
                // Row i gets (i, j); row j gets the mirror (j, i). Columns come out sorted
                // within a row because j runs in order.
                col_idx[next[i]] = j;
                values[next[i]] = v[e];
                next[i] += 1;
                if i != j {
                    col_idx[next[j]] = i;
                    values[next[j]] = v[e];
                    next[j] += 1;
                }
            }
        }
        Csr {
            row_ptr: count,
            col_idx,
            values,
        }
    }

    /// out = K v, rows in parallel.
    fn apply(&self, v: &[f64], out: &mut [f64]) {
        out.par_chunks_mut(4096).enumerate().for_each(|(c, chunk)| {
            for (o, r) in chunk.iter_mut().zip(c * 4096..) {
                let (a, b) = (self.row_ptr[r], self.row_ptr[r + 1]);
                *o = self.col_idx[a..b]
                    .iter()
                    .zip(&self.values[a..b])
                    .map(|(&j, &x)| x * v[j])
                    .sum();
            }
        });
    }
}

/// The gas of bladder k at a trial state.
#[derive(Clone, Copy, Default)]
struct GasState {
    p: f64,
    volume: f64,
    dp_dv: f64,
    dp_dm: f64,
    dv: f64,
    /// The skin has left the bladder (unilateral contact): no load on the tissue, and the gas
    /// balanced by the wall alone.
    lifted: bool,
}

/// Everything fixed during the run.
struct Setup<'a> {
    problem: &'a DirectProblem<'a>,
    k: Csr,
    fact: Factor,
    /// Footprint vectors over the free unknowns, dense.
    b: Vec<Vec<f64>>,
    w: Vec<f64>,
    c: Vec<f64>,
    /// Bladders in unilateral contact with the skin: as the reduced integrator takes them,
    /// those without a rate term (tau = 0, C_a = 0) and with a wall stiffness, when two or
    /// more such bladders share the tissue.
    unilateral: Vec<bool>,
    tau: f64,
    n: usize,
    dofs: usize,
    pcg_tolerance: f64,
    scales: Scales,
    /// Gas mass of each bladder at rest, kg.
    rest_kg: Vec<f64>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Which bladders touch the skin only in compression (the reduced integrator's rule,
/// `dynamics::simulate`).
fn unilateral_bladders(problem: &DirectProblem<'_>) -> Vec<bool> {
    let algebraic = |b: &Bladder| problem.retardation_s == 0.0 && b.wall_damping_pa_s_m == 0.0;
    let coupled = problem.bladders.iter().filter(|b| algebraic(b)).count() >= 2;
    (problem.bladders.iter())
        .map(|b| coupled && algebraic(b) && b.wall_stiffness_pa_m > 0.0)
        .collect()
}

impl Setup<'_> {
    /// Bladder k's gas at mass m on the displacement u: in contact its volume is
    /// V0 + dV; where the contact pressure p - w dV would turn tensile on a unilateral
    /// bladder, the skin has left it ([`Setup::lifted_gas`]).
    fn gas(&self, k: usize, m: f64, u: &[f64]) -> Result<GasState, StepFailure> {
        let g = self.contact_gas(k, m, u)?;
        if self.unilateral[k] && g.p - self.w[k] * g.dv < 0.0 {
            return self.lifted_gas(k, m, g);
        }
        Ok(g)
    }

    /// The gas of a bladder the skin has left: its wall alone holds it, p = w (V_base - V0),
    /// so V_base = V0 + p / w whatever the skin does; p solves p = P(m, V0 + p / w) by
    /// Newton's method from the contact state `g`. It does not depend on u (dp/dV = 0 here),
    /// and `dp/dm = P_m / (1 - P_V / w)`.
    fn lifted_gas(&self, k: usize, m: f64, g: GasState) -> Result<GasState, StepFailure> {
        let bl = &self.problem.bladders[k];
        let air = &self.problem.air;
        let (w, v0, shell) = (self.w[k], bl.initial_volume_m3, bl.shell_compliance_m3_pa);
        let mut p = g.p.max(0.0);
        for _ in 0..60 {
            let at = air
                .pressure(air.theta_isothermal(m), v0 + p / w, shell)
                .map_err(|e| StepFailure::Gas(k, e))?;
            let step = (at.gauge_pa - p) / (at.dp_dvolume_pa_m3 / w - 1.0);
            p -= step;
            if step.abs() <= 1e-13 * (p.abs() + air.p_atm_pa) {
                let at = air
                    .pressure(air.theta_isothermal(m), v0 + p / w, shell)
                    .map_err(|e| StepFailure::Gas(k, e))?;
                let big_p = air.p_atm_pa + at.gauge_pa;
                let p_m =
                    air.gas_constant_j_kg_k * air.temperature_k / (at.volume_m3 + big_p * shell);
                return Ok(GasState {
                    p: at.gauge_pa,
                    volume: at.volume_m3,
                    dp_dv: 0.0,
                    dp_dm: p_m / (1.0 - at.dp_dvolume_pa_m3 / w),
                    dv: g.dv,
                    lifted: true,
                });
            }
        }
        Err(StepFailure::Newton(format!(
            "the gas of lifted bladder {} did not converge",
            k + 1
        )))
    }

    fn contact_gas(&self, k: usize, m: f64, u: &[f64]) -> Result<GasState, StepFailure> {
        let bl = &self.problem.bladders[k];
        let air = &self.problem.air;
        let dv = -dot(&self.b[k], u);
        let base = bl.initial_volume_m3 + dv;
        if base < FLAT_FRACTION * bl.initial_volume_m3 {
            return Err(StepFailure::Flat(k));
        }
        let g = air
            .pressure(air.theta_isothermal(m), base, bl.shell_compliance_m3_pa)
            .map_err(|e| StepFailure::Gas(k, e))?;
        // Isothermal: P V = m R T with V = V_base + s (P - p_atm), so dP/dm = R T / (V + P s).
        let big_p = air.p_atm_pa + g.gauge_pa;
        let dp_dm = air.gas_constant_j_kg_k * air.temperature_k
            / (g.volume_m3 + big_p * bl.shell_compliance_m3_pa);
        Ok(GasState {
            p: g.gauge_pa,
            volume: g.volume_m3,
            dp_dv: g.dp_dvolume_pa_m3,
            dp_dm,
            dv,
            lifted: false,
        })
    }

    fn flow(&self, k: usize, phase: Phase, p: f64) -> f64 {
        let pr = self.problem;
        pr.bladders[k].valving.mass_flow(
            phase,
            true,
            p,
            pr.air.temperature_k,
            &pr.air,
            &pr.reference,
        )
    }

    /// dq/dp by a central difference (the Newton matrix only: convergence is judged on the
    /// increments, so an approximate derivative costs iterations, never accuracy).
    fn flow_slope(&self, k: usize, phase: Phase, p: f64) -> f64 {
        let d = 1e-4 * (p.abs() + self.problem.air.p_atm_pa) * 1e-3;
        (self.flow(k, phase, p + d) - self.flow(k, phase, p - d)) / (2.0 * d)
    }

    /// out = P^-1 v with P = alpha K (the factorised stiffness).
    fn precondition(&self, alpha: f64, v: &[f64], out: &mut [f64]) {
        let mut rhs = Mat::<f64>::from_fn(self.dofs, 1, |i, _| v[i]);
        self.fact.solve_approx(&mut rhs);
        for i in 0..self.dofs {
            out[i] = rhs[(i, 0)] / alpha;
        }
    }
}

/// A point of the solution: gas masses and displacements.
#[derive(Clone)]
struct State {
    m: Vec<f64>,
    u: Vec<f64>,
}

/// Refuse what the direct stepper does not integrate: a polytropic gas, set pressures
/// (events), a mesh whose footprints are not the bladders, a negative retardation time.
fn check_supported(problem: &DirectProblem<'_>) -> Result<(), DirectError> {
    if problem.air.polytropic_index != 1.0 {
        return Err(DirectError::Unsupported(format!(
            "polytropic index {} (it integrates the isothermal gas, n = 1)",
            problem.air.polytropic_index
        )));
    }
    if problem
        .bladders
        .iter()
        .any(|b| b.valving.set_pressure_pa.is_some())
    {
        return Err(DirectError::Unsupported(
            "pressure-controlled inflation (set pressure): it does not locate events".into(),
        ));
    }
    if problem.mesh.footprints != problem.bladders.len() {
        return Err(DirectError::Unsupported(format!(
            "{} bladders on a mesh with {} footprints",
            problem.bladders.len(),
            problem.mesh.footprints
        )));
    }
    if !(problem.retardation_s >= 0.0) {
        return Err(DirectError::Unsupported(format!(
            "retardation time {} s",
            problem.retardation_s
        )));
    }
    Ok(())
}

impl Scales {
    /// The error weights of a problem at relative tolerance `rtol`, the masses' absolute
    /// scale from the rest masses.
    fn new(problem: &DirectProblem<'_>, rtol: f64, rest_masses: &[f64]) -> Scales {
        Scales {
            rtol,
            m_abs: rest_masses.iter().map(|m| rtol * m).collect(),
            v_abs: problem
                .bladders
                .iter()
                .map(|b| rtol * b.initial_volume_m3)
                .collect(),
            // A displacement scale for Newton's increments: the thinnest bladder's thickness V0/A.
            u_abs: rtol
                * problem
                    .bladders
                    .iter()
                    .map(|b| b.initial_volume_m3 / b.area_m2)
                    .fold(f64::INFINITY, f64::min),
        }
    }
}

/// Simulate the bladders on the FE tissue by direct coupled stepping.
pub fn simulate_direct(
    problem: &DirectProblem<'_>,
    settings: &DirectSettings,
) -> Result<DirectRun, DirectError> {
    let n = problem.bladders.len();
    check_supported(problem)?;
    let t_setup = Instant::now();
    // 1. Element assembly (the only part shared with the reduced path) and the preconditioner.
    cuffsim_fem::small_strain::solid::check_materials(problem.mesh, problem.materials)?;
    let dofs = number_dofs(problem.mesh, problem.supports)?;
    let k = assemble(problem.mesh, problem.materials, &dofs)?;
    let elements: Vec<Vec<usize>> = problem.mesh.tets.iter().map(|t| t.to_vec()).collect();
    let map = &dofs.map;
    let fill = fill_for(
        Ordering::Metis,
        &elements,
        problem.mesh.nodes.len(),
        &cuffsim_mesh::TET_EDGES,
        |nd| (0..3).filter_map(move |c| map[3 * nd + c]),
    )?;
    let mut fact = Factor::new(&k, &fill, settings.par, Method::Llt, settings.precision)?;
    // One right-hand side at a time: sequential triangular solves were faster here than
    // threaded ones (5.3 ms against 9 ms at 12 000 unknowns, 2 cores).
    fact.set_par(Par::Seq);
    let b_full = footprint_vectors(problem.mesh);
    let b: Vec<Vec<f64>> = b_full
        .iter()
        .map(|bf| {
            let mut v = vec![0.0; dofs.free];
            for (g, f) in dofs.map.iter().enumerate() {
                if let Some(f) = f {
                    v[*f] = bf[g];
                }
            }
            v
        })
        .collect();
    let sym = Csr::from_lower(&k);
    let rest_masses: Vec<f64> = problem
        .bladders
        .iter()
        .map(|b| {
            problem.air.mass(
                problem.air.p_atm_pa,
                b.initial_volume_m3,
                problem.air.temperature_k,
            )
        })
        .collect();
    let scales = Scales::new(problem, settings.rtol, &rest_masses);
    let setup = Setup {
        problem,
        k: sym,
        fact,
        w: problem
            .bladders
            .iter()
            .map(|b| b.wall_stiffness_pa_m / b.area_m2)
            .collect(),
        c: problem
            .bladders
            .iter()
            .map(|b| b.wall_damping_pa_s_m / b.area_m2)
            .collect(),
        unilateral: unilateral_bladders(problem),
        b,
        tau: problem.retardation_s,
        n,
        dofs: dofs.free,
        pcg_tolerance: settings.pcg_tolerance,
        scales,
        rest_kg: rest_masses,
    };
    let mut stats = DirectStats {
        unknowns: dofs.free,
        setup_s: t_setup.elapsed().as_secs_f64(),
        ..DirectStats::default()
    };
    let t_run = Instant::now();
    let trajectory = integrate(&setup, settings, &mut stats)?;
    stats.stepping_s = t_run.elapsed().as_secs_f64();
    Ok(DirectRun { trajectory, stats })
}

/// The output and phase-boundary times, sorted and merged.
fn targets(problem: &DirectProblem<'_>, end: f64, dt: f64) -> Vec<f64> {
    let mut t: Vec<f64> = breakpoints(problem.bladders, end)
        .into_iter()
        .filter(|&t| t > 0.0)
        .collect();
    let samples = (end / dt).floor() as u64;
    t.extend((1..=samples).map(|i| i as f64 * dt).filter(|&x| x <= end));
    t.sort_by(f64::total_cmp);
    t.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * dt);
    t
}

/// Weighted error norms: gas masses against `rtol |m| + atol_m`, bladder volumes against
/// `rtol |dV| + rtol V0`.
struct Scales {
    rtol: f64,
    m_abs: Vec<f64>,
    v_abs: Vec<f64>,
    u_abs: f64,
}

/// Append the state `y` (with rate `rate`, in phases `phase`) at `t` to the trajectory.
fn record(
    s: &Setup<'_>,
    traj: &mut Trajectory,
    t: f64,
    (y, rate): (&State, &State),
    phase: &[Phase],
) {
    traj.time_s.push(t);
    for k in 0..s.n {
        let g = s.gas(k, y.m[k], &y.u).unwrap_or_default();
        let ddv = -dot(&s.b[k], &rate.u);
        let bl = &s.problem.bladders[k];
        let series = &mut traj.bladders[k];
        series.p_pa.push(g.p);
        series.pc_pa.push(if g.lifted {
            0.0
        } else {
            g.p - s.w[k] * g.dv - s.c[k] * ddv
        });
        series.y_m.push(g.dv / bl.area_m2);
        series.mass_kg.push(y.m[k]);
        series.flow_kg_s.push(s.flow(k, phase[k], g.p));
        series.volume_m3.push(g.volume);
    }
}

/// The stepper between output targets: the state, its rate, the time and the step size.
struct Stepping {
    y: State,
    /// The rate of the state at the last accepted point (for pc's damping terms and the
    /// predictor).
    rate: State,
    t: f64,
    h: f64,
    /// Why the last trial step was rejected.
    reason: String,
    /// The last failure of a trial step: reported if the step size runs out on it.
    last_failure: Option<StepFailure>,
}

impl Stepping {
    /// The error when the step size has run out at the current time.
    fn step_too_small(&self) -> DirectError {
        let t = self.t;
        match &self.last_failure {
            Some(StepFailure::Flat(k)) => DirectError::SqueezedFlat {
                bladder: k + 1,
                time_s: t,
            },
            Some(StepFailure::Gas(k, source)) => DirectError::Gas {
                bladder: k + 1,
                time_s: t,
                source: source.clone(),
            },
            _ => DirectError::StepTooSmall {
                time_s: t,
                reason: self.reason.clone(),
            },
        }
    }

    /// Step to `target` in the phases `phase`, choosing each step's size from the last
    /// one's error.
    fn advance(
        &mut self,
        s: &Setup<'_>,
        settings: &DirectSettings,
        stats: &mut DirectStats,
        (target, end): (f64, f64),
        phase: &[Phase],
    ) -> Result<(), DirectError> {
        // No one-iteration stages on the first step after a switching point.
        let mut contraction = 1.0;
        while self.t < target {
            // Land on the target; avoid leaving a sliver by halving the rest instead.
            let (t, h) = (self.t, self.h);
            let remaining = target - t;
            let step = if h >= remaining * (1.0 - 1e-9) {
                remaining
            } else if h > 0.5 * remaining {
                0.5 * remaining
            } else {
                h
            };
            let last = step == remaining;
            if stats.steps + stats.rejected_steps >= settings.max_steps {
                return Err(DirectError::TooManySteps(settings.max_steps));
            }
            if step <= 1e-12 * end.max(1.0) {
                return Err(self.step_too_small());
            }
            let res = try_step(s, phase, &self.y, &self.rate, step, &mut contraction, stats);
            match res {
                Ok((y_new, rate_new, err)) if err <= 1.0 => {
                    self.t = if last { target } else { t + step };
                    self.y = y_new;
                    self.rate = rate_new;
                    stats.steps += 1;
                    let grow = (0.9 * err.max(1e-10).powf(-0.25)).clamp(0.2, 4.0);
                    let proposed = step * grow;
                    // A step shortened to land on a target says nothing against the longer h.
                    self.h = if last && step < h && grow >= 1.0 {
                        h
                    } else if last && step < h {
                        proposed.min(h)
                    } else {
                        proposed
                    };
                }
                Ok((_, _, err)) => {
                    stats.rejected_steps += 1;
                    self.h = step * (0.9 * err.powf(-0.25)).clamp(0.2, 0.9);
                    self.reason = format!("local error {err:.2} times the tolerance");
                    self.last_failure = None;
                }
                Err(StepFailure::Pcg(e)) => {
                    return Err(DirectError::Pcg {
                        time_s: t,
                        source: e,
                    });
                }
                Err(f) => {
                    stats.rejected_steps += 1;
                    self.h = 0.25 * step;
                    self.reason = f.describe();
                    self.last_failure = Some(f);
                }
            }
        }
        Ok(())
    }
}

/// The accepted end state's gas is physical (`record` falls back to defaults otherwise).
fn check_gas(s: &Setup<'_>, y: &State, t: f64) -> Result<(), DirectError> {
    for k in 0..s.n {
        s.gas(k, y.m[k], &y.u).map_err(|f| match f {
            StepFailure::Gas(_, source) => DirectError::Gas {
                bladder: k + 1,
                time_s: t,
                source,
            },
            _ => DirectError::SqueezedFlat {
                bladder: k + 1,
                time_s: t,
            },
        })?;
    }
    Ok(())
}

fn integrate(
    s: &Setup<'_>,
    settings: &DirectSettings,
    stats: &mut DirectStats,
) -> Result<Trajectory, DirectError> {
    let pr = s.problem;
    let n = s.n;
    let end = settings
        .end_time_s
        .unwrap_or_else(|| schedule_end_s(pr.bladders));
    if !(end > 0.0) || !(settings.output_interval_s > 0.0) {
        return Err(DirectError::Unsupported(
            "a zero-length schedule or output interval".into(),
        ));
    }
    let mut run = Stepping {
        y: State {
            m: s.rest_kg.clone(),
            u: vec![0.0; s.dofs],
        },
        rate: State {
            m: vec![0.0; n],
            u: vec![0.0; s.dofs],
        },
        t: 0.0,
        h: (1e-3 * settings.output_interval_s).min(1e-3),
        reason: String::new(),
        last_failure: None,
    };
    let mut traj = Trajectory {
        bladders: vec![BladderSeries::default(); n],
        ..Trajectory::default()
    };
    let phase_at = |t: f64| -> Vec<Phase> {
        pr.bladders
            .iter()
            .map(|b| b.schedule.phase_at(t).0)
            .collect()
    };
    let tgt = targets(pr, end, settings.output_interval_s);
    record(
        s,
        &mut traj,
        0.0,
        (&run.y, &run.rate),
        &phase_at(0.5 * tgt[0]),
    );
    // Valve switchings inside the run: there the flow jumps, and the output has a second row
    // of the same time with the values after it, as the reduced path writes.
    let switchings: Vec<f64> = breakpoints(pr.bladders, end)
        .into_iter()
        .filter(|&b| b > 0.0 && b < end)
        .collect();
    let tol = 1e-9 * settings.output_interval_s;
    for (i, &target) in tgt.iter().enumerate() {
        let phase = phase_at(0.5 * (run.t + target));
        run.advance(s, settings, stats, (target, end), &phase)?;
        record(s, &mut traj, run.t, (&run.y, &run.rate), &phase);
        if let Some(&next) = tgt.get(i + 1)
            && switchings.iter().any(|b| (b - target).abs() <= tol)
        {
            let after = phase_at(0.5 * (target + next));
            record(s, &mut traj, run.t, (&run.y, &run.rate), &after);
        }
    }
    check_gas(s, &run.y, run.t)?;
    traj.stats = RunStats {
        steps: stats.steps,
        rejected_steps: stats.rejected_steps,
        rhs_evaluations: stats.newton_iterations,
        segments: tgt.len(),
    };
    Ok(traj)
}

/// Newton stops when its remaining error is this fraction of the integration tolerance.
const NEWTON_KAPPA: f64 = 1e-2;

/// Work vectors of a step's Newton iterations, one displacement length each.
struct StageWork {
    ku: Vec<f64>,
    gu: Vec<f64>,
    rhs: Vec<f64>,
    du: Vec<f64>,
    diff: Vec<f64>,
}

impl StageWork {
    fn new(nd: usize) -> StageWork {
        StageWork {
            ku: vec![0.0; nd],
            gu: vec![0.0; nd],
            rhs: vec![0.0; nd],
            du: vec![0.0; nd],
            diff: vec![0.0; nd],
        }
    }
}

/// One Newton iteration on a stage's `G(Y) = M (Y - Z) - h gamma F(Y) = 0` from `yi`: the
/// Schur-complement system for the displacement update solved by PCG, the masses' update
/// from it (the crate docs' blocks). Updates `yi` and returns the update's weighted norm.
fn newton_update(
    s: &Setup<'_>,
    phase: &[Phase],
    z: &State,
    yi: &mut State,
    (hg, alpha): (f64, f64),
    w: &mut StageWork,
    stats: &mut DirectStats,
) -> Result<f64, StepFailure> {
    let (n, nd) = (s.n, s.dofs);
    let sc = &s.scales;
    stats.newton_iterations += 1;
    let gas: Vec<GasState> = (0..n)
        .map(|k| s.gas(k, yi.m[k], &yi.u))
        .collect::<Result<_, _>>()?;
    for q in 0..nd {
        w.diff[q] = yi.u[q] - z.u[q];
        w.ku[q] = s.tau * w.diff[q] + hg * yi.u[q];
    }
    s.k.apply(&w.ku, &mut w.gu);
    let mut gm = vec![0.0; n];
    let mut sigma = vec![0.0; n];
    let mut dk = vec![0.0; n];
    let mut qp = vec![0.0; n];
    for k in 0..n {
        let g = gas[k];
        let q = s.flow(k, phase[k], g.p);
        gm[k] = yi.m[k] - z.m[k] - hg * q;
        qp[k] = s.flow_slope(k, phase[k], g.p);
        // Newton matrix blocks (crate docs): D_k, and sigma_k of the Schur operator.
        dk[k] = 1.0 - hg * qp[k] * g.dp_dm;
        if g.lifted {
            // No load on the tissue, and a gas that does not feel it.
            continue;
        }
        sigma[k] = s.c[k] + hg * (s.w[k] - g.dp_dv) - hg * hg * g.dp_dm * qp[k] * g.dp_dv / dk[k];
        let coef = s.c[k] * dot(&s.b[k], &w.diff) + hg * (g.p + s.w[k] * dot(&s.b[k], &yi.u));
        let bk = &s.b[k];
        for q in 0..nd {
            w.gu[q] += coef * bk[q];
        }
    }
    for q in 0..nd {
        w.rhs[q] = -w.gu[q];
    }
    for k in (0..n).filter(|&k| !gas[k].lifted) {
        let coef = hg * gas[k].dp_dm * gm[k] / dk[k];
        for q in 0..nd {
            w.rhs[q] += coef * s.b[k][q];
        }
    }
    w.du.fill(0.0);
    let (mut t_pre, mut t_op) = (0.0, 0.0);
    let out = pcg(
        |v, o| {
            let t0 = Instant::now();
            s.k.apply(v, o);
            t_op += t0.elapsed().as_secs_f64();
            for x in o.iter_mut() {
                *x *= alpha;
            }
            for k in 0..n {
                let d = sigma[k] * dot(&s.b[k], v);
                for q in 0..nd {
                    o[q] += d * s.b[k][q];
                }
            }
        },
        |v, o| {
            let t0 = Instant::now();
            s.precondition(alpha, v, o);
            t_pre += t0.elapsed().as_secs_f64();
        },
        &w.rhs,
        &mut w.du,
        s.pcg_tolerance,
        200,
    )
    .map_err(StepFailure::Pcg)?;
    stats.pcg_iterations += out.iterations;
    stats.precondition_s += t_pre;
    stats.stiffness_products_s += t_op;
    let mut norm: f64 = 0.0;
    for k in 0..n {
        let dm = (-gm[k] - hg * qp[k] * gas[k].dp_dv * dot(&s.b[k], &w.du)) / dk[k];
        yi.m[k] += dm;
        norm = norm.max(dm.abs() / (sc.m_abs[k] + sc.rtol * yi.m[k].abs()));
    }
    let mut umax: f64 = 0.0;
    let mut dmax: f64 = 0.0;
    for q in 0..nd {
        yi.u[q] += w.du[q];
        umax = umax.max(yi.u[q].abs());
        dmax = dmax.max(w.du[q].abs());
    }
    Ok(norm.max(dmax / (sc.u_abs + sc.rtol * umax)))
}

/// Newton's method on stage `stage` (from 0) from the predictor `yi`: its solution Y_i. The
/// contraction rate theta of the last stage lets a stage stop after one iteration when the
/// remaining error theta / (1 - theta) |dY| is already negligible (Hairer and Wanner, IV.8).
#[allow(clippy::too_many_arguments)]
fn solve_stage(
    s: &Setup<'_>,
    phase: &[Phase],
    z: &State,
    mut yi: State,
    (hg, alpha, stage): (f64, f64, usize),
    contraction: &mut f64,
    w: &mut StageWork,
    stats: &mut DirectStats,
) -> Result<State, StepFailure> {
    let mut last_norm = f64::INFINITY;
    for iter in 0..12 {
        let norm = newton_update(s, phase, z, &mut yi, (hg, alpha), w, stats)?;
        // Accept when the remaining error, estimated from the contraction rate, is 1 % of
        // the tolerance.
        let theta = if iter == 0 {
            *contraction
        } else {
            norm / last_norm
        };
        if iter > 0 {
            *contraction = theta;
        }
        if norm <= NEWTON_KAPPA || (theta < 0.5 && theta / (1.0 - theta) * norm <= NEWTON_KAPPA) {
            return Ok(yi);
        }
        if iter > 0 && theta >= 1.0 {
            break;
        }
        last_norm = norm;
    }
    Err(StepFailure::Newton(format!(
        "Newton's method did not converge in stage {}",
        stage + 1
    )))
}

/// The weighted local error of a step of size `h` from `y` to `yi` with stage derivatives
/// `kst`, from the embedded solution (accept when <= 1).
fn local_error(s: &Setup<'_>, y: &State, yi: &State, kst: &[State], h: f64) -> f64 {
    let (n, nd) = (s.n, s.dofs);
    let sc = &s.scales;
    let mut err: f64 = 0.0;
    let mut eu = vec![0.0; nd];
    let mut em = vec![0.0; n];
    for (j, kj) in kst.iter().enumerate() {
        let e = h * (sdirk::B[j] - sdirk::B_HAT[j]);
        for q in 0..n {
            em[q] += e * kj.m[q];
        }
        for q in 0..nd {
            eu[q] += e * kj.u[q];
        }
    }
    for k in 0..n {
        err = err.max(em[k].abs() / (sc.m_abs[k] + sc.rtol * yi.m[k].abs().max(y.m[k].abs())));
        // A volume without a rate term (tau = 0, C_a = 0) is algebraic: fixed by the masses at
        // every stage of a stiffly accurate method, while the embedded solution (not stiffly
        // accurate) is only of stage order there, so its estimate would measure the embedded
        // method, not the solution.
        if s.tau == 0.0 && s.c[k] == 0.0 {
            continue;
        }
        let dv_err = dot(&s.b[k], &eu).abs();
        let dv = dot(&s.b[k], &yi.u).abs().max(dot(&s.b[k], &y.u).abs());
        err = err.max(dv_err / (sc.v_abs[k] + sc.rtol * dv));
    }
    err
}

/// One SDIRK step of size h from `y`: the new state, its rate (the last stage derivative),
/// and the weighted local error estimate (accept when <= 1).
fn try_step(
    s: &Setup<'_>,
    phase: &[Phase],
    y: &State,
    rate: &State,
    h: f64,
    contraction: &mut f64,
    stats: &mut DirectStats,
) -> Result<(State, State, f64), StepFailure> {
    let (n, nd) = (s.n, s.dofs);
    let hg = h * GAMMA;
    let alpha = s.tau + hg;
    let mut kst: Vec<State> = Vec::with_capacity(STAGES);
    let mut work = StageWork::new(nd);
    for i in 0..STAGES {
        // Z_i = y_n + h sum_{j<i} a_ij K_j.
        let mut z = y.clone();
        for (j, kj) in kst.iter().enumerate() {
            let a = h * sdirk::A[i][j];
            for q in 0..n {
                z.m[q] += a * kj.m[q];
            }
            for q in 0..nd {
                z.u[q] += a * kj.u[q];
            }
        }
        // Predictor: continue with the latest known rate.
        let guess_rate = kst.last().unwrap_or(rate);
        let mut yi = z.clone();
        for q in 0..n {
            yi.m[q] += hg * guess_rate.m[q];
        }
        for q in 0..nd {
            yi.u[q] += hg * guess_rate.u[q];
        }
        let yi = solve_stage(
            s,
            phase,
            &z,
            yi,
            (hg, alpha, i),
            contraction,
            &mut work,
            stats,
        )?;
        // K_i = (Y_i - Z_i) / (h gamma).
        let ki = State {
            m: (0..n).map(|q| (yi.m[q] - z.m[q]) / hg).collect(),
            u: (0..nd).map(|q| (yi.u[q] - z.u[q]) / hg).collect(),
        };
        kst.push(ki);
        if i == STAGES - 1 {
            // Stiffly accurate: the last stage is the solution.
            let err = local_error(s, y, &yi, &kst, h);
            let rate_new = kst.pop().expect("five stages");
            return Ok((yi, rate_new, err));
        }
    }
    unreachable!("the loop returns at the last stage")
}
