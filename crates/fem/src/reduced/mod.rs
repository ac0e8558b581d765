//! A reduced-order model of the large-strain tissue (issue 18; MODEL.md section 5): the
//! footprint volumes V(z) under elastic loads z and their Jacobian dV/dz at the cost of a small
//! dense Newton solve, built once per tissue from the full-order problem of [`crate::finite_strain::newton`].
//!
//! 1. **Basis.** The linear responses `psi_k = K0^-1 (-b_k(X))` to a unit pressure on each
//!    footprint, and their static derivatives `theta_ij`, the second-order terms of the static
//!    map `u(z) = sum_k z_k psi_k + 1/2 sum_ij z_i z_j theta_ij + ...`. Differentiating
//!    `R(u(z), z) = f_int(u) + sum_k z_k b_k(u) = 0` twice at rest gives
//!    `K0 theta_ij = -(D2 f_int[psi_i, psi_j] + Db_i psi_j + Db_j psi_i)`: n + n(n+1)/2 solves
//!    with the one factorisation of the tangent at rest, `D2 f_int` by central differences of
//!    the element tangents along each `psi_j`. Orthonormalised to Phi (m columns; the mixed
//!    form's pressures weighted into metres, as the Newton norm weights them into newtons).
//! 2. **Galerkin projection** of R onto `u = Phi q`:
//!    - the linear internal force `K0 u` exactly, `Phi^T K0 Phi`;
//!    - the remainder `f_int(u) - K0 u` hyper-reduced by energy-conserving sampling and
//!      weighting (ECSW, Farhat, Avery, Chapman and Cortial 2014): a few elements with weights
//!      `w_e >= 0`, from a non-negative least-squares fit of the elements' projected remainders
//!      to their sum over training states (the basis' own second-order states at pressures
//!      across the range). At a vanishing load the model is the linear Galerkin model, which
//!      reproduces the compliance exactly since every `psi_k` is in the basis;
//!    - the follower load: `b_k(x)` is quadratic in the deformed coordinates, so
//!      `Phi^T b_k(Phi q) = c_k + D_k q + 1/2 E_k[q, q]` exactly, from the skin faces once.
//! 3. **Volumes.** [`Domain::footprint_volumes`] is exactly cubic in the nodal displacements,
//!    so `V_k(Phi q) = a_k . q + 1/2 q^T B_k q + 1/6 T_k[q, q, q]` exactly; the coefficients
//!    come from its values at the points `h (e_a + e_b + e_c)` by mixed differences, which are
//!    exact for a cubic.
//! 4. **Online**, Newton on the m reduced unknowns gives q(z), and
//!    `dV/dz = -G^T T^-1 L` with `G` the volumes' gradients in q, `T` the reduced tangent and
//!    `L = dR/dz` (the projected loads).
//! 5. **Stress at a point** (a vein's stations, issue 19): F at a point is affine in the
//!    element's displacements, so a [`StressProbe`] keeps `F(q) = F0 + dF/dq q` (9 x m, from
//!    Phi's rows over the element) and, in the mixed form, the pressure's row there: the
//!    Cauchy stress at q costs 10 dot products and the law, not the state on the whole mesh.

mod nnls;
pub mod response_surface;

use crate::assembly::system::assemble_system;
use crate::assembly::{Supports, factorize_with};
use crate::finite_strain::domain::{Domain, PointInElement};
use crate::finite_strain::hyperelastic::HyperelasticMaterial;
use crate::finite_strain::newton::{
    Discrete, LargeStrainTissue, LoadError, LoadSolution, NodalFields, TangentSystem, nodal_fields,
    problem_fill,
};
use crate::{FemError, Formulation};
use faer::{Mat, Par};
use nnls::nnls;
use rayon::prelude::*;
use std::sync::Arc;

/// How the reduced model is built. Defaults declared once, here.
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedSettings {
    /// The load range it is trained on and answers in: every footprint's elastic load in
    /// `[0, range_pa]`, Pa.
    pub range_pa: f64,
    /// Training states of the hyper-reduction (pressure combinations across the range).
    pub training_states: usize,
    /// The hyper-reduction's tolerance: the sampled elements' projected forces match their
    /// sum over all elements to this fraction over the training states.
    pub ecsw_tolerance: f64,
}

impl Default for ReducedSettings {
    fn default() -> Self {
        ReducedSettings {
            range_pa: 20e3,
            training_states: 24,
            ecsw_tolerance: 1e-4,
        }
    }
}

/// What a reduced model is and what it cost.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReducedReport {
    /// Reduced unknowns m.
    pub basis_size: usize,
    /// Of them, the linear footprint responses.
    pub linear_modes: usize,
    /// Of them, static derivatives (after dropping those the others already span).
    pub derivative_modes: usize,
    /// Of them, the mixed form's pressure modes (the pressure parts of the same vectors; 0 in
    /// the displacement form).
    pub pressure_modes: usize,
    /// Elements of the full mesh.
    pub elements: usize,
    /// Elements the hyper-reduction samples.
    pub sampled_elements: usize,
    /// Training states of the hyper-reduction.
    pub training_states: usize,
    /// The sampled forces' relative misfit over the training states.
    pub ecsw_residual: f64,
    /// The load range, Pa: each footprint in `[0, range_pa]`.
    pub range_pa: f64,
    /// Full-order unknowns.
    pub full_unknowns: usize,
    /// Wall-clock time to build it, s.
    pub offline_s: f64,
    /// That time by stage, s.
    pub offline_stages: OfflineStages,
}

/// The offline time by stage, s (wall clock).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct OfflineStages {
    /// The tangent at rest, its factorisation and the n + n(n+1)/2 solves of the basis.
    pub basis_s: f64,
    /// The follower loads' quadratic and the volumes' cubic in the reduced unknowns.
    pub projection_s: f64,
    /// The first ECSW fit, over the basis' own second-order states.
    pub first_fit_s: f64,
    /// The first model's equilibria at the training pressures.
    pub training_s: f64,
    /// The final ECSW fit over both sets of states.
    pub final_fit_s: f64,
}

/// Why the reduced model cannot answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReducedError {
    /// A load outside the trained range.
    #[error(
        "footprint {footprint}'s load {load_pa:.0} Pa is outside the reduced model's range, 0 to {range_pa:.0} Pa \
         (it was trained and checked there; build it with a larger range)"
    )]
    OutOfRange {
        /// 1-based footprint.
        footprint: usize,
        /// The load asked for, Pa.
        load_pa: f64,
        /// The range's top, Pa.
        range_pa: f64,
    },
    /// Newton on the reduced unknowns did not converge, or a sampled element inverted.
    #[error("the reduced model's Newton iteration did not converge ({0})")]
    NotConverged(String),
}

/// One sampled element of the hyper-reduction.
#[derive(Debug, Clone)]
struct Sample {
    element: usize,
    weight: f64,
    /// The state indices of its nodal unknowns, `components()` per node in node order.
    nodal_rows: Vec<usize>,
    /// Its mixed-form corner pressures and the region's Lame lambda (None: displacement form).
    corners: Option<(usize, f64)>,
    /// Phi's rows over the element's unknowns (nodal, then corner pressures), row-major, m
    /// columns; zero rows where a support holds the unknown.
    phi: Vec<f64>,
}

/// The stress at one reference point from reduced coordinates ([`ReducedModel::probes`]).
#[derive(Debug, Clone)]
pub struct StressProbe {
    at: PointInElement,
    region: usize,
    /// The deformation gradient at rest (the element's frame) and its derivative in q, row
    /// (ij) by column j, 9 x m.
    f0: crate::finite_strain::hyperelastic::Mat3,
    df_dq: Vec<f64>,
    /// The mixed form's pressure there as a function of q (m), and the region's Lame lambda.
    mixed: Option<(Vec<f64>, f64)>,
}

impl StressProbe {
    /// Where the point is.
    pub fn location(&self) -> &PointInElement {
        &self.at
    }
}

/// The relative residual (to the load's) at which a reduced equilibrium stops.
const EQUILIBRIUM_TOLERANCE: f64 = 1e-11;
/// The same for the response surface's samples and checks. The surface is 7e-3 of the
/// largest volume from the model (its polynomial's error), so a sample 1e-7 from equilibrium
/// (its volumes about as near) changes nothing it reports; and Newton reaches 1e-8 to 1e-9
/// one iteration before 1e-14 on most samples (3D default phantom, 2026-12-22: 5-9
/// iterations a sample, the last from 1e-8), so this spares about one in six.
const SAMPLE_TOLERANCE: f64 = 1e-7;

/// Of the response surface's sample points, one in this many is solved from rest; the others
/// start from the nearest of those.
const SEED_EVERY: usize = 3;

/// The reduced model of one large-strain tissue.
pub struct ReducedModel {
    domain: Arc<dyn Domain + Send>,
    materials: Vec<Arc<dyn HyperelasticMaterial>>,
    m: usize,
    n: usize,
    nodal_len: usize,
    /// `Phi^T K0 Phi - sum_e w_e Phi_e^T K0_e Phi_e`, m x m: the exact linear part less the
    /// samples' own linear part (the samples carry the full element force).
    linear: Vec<f64>,
    /// `Phi^T K0 Phi`, m x m: the reduced tangent at rest, exactly (the samples' tangents
    /// there are their linear part), so a solve from rest needs no evaluation of them first.
    tangent_at_rest: Vec<f64>,
    samples: Vec<Sample>,
    /// Projected loads: c (n x m), D (n x m x m, [k][i][l]), E (n x m x m x m, [k][i][l][j]).
    load_c: Vec<f64>,
    load_d: Vec<f64>,
    load_e: Vec<f64>,
    /// Volume cubic: a (n x m), B (n x m x m), T (n x m x m x m).
    vol_a: Vec<f64>,
    vol_b: Vec<f64>,
    vol_t: Vec<f64>,
    /// The basis over the unknowns (free displacements, then pressures), with what it takes
    /// to set a state on the whole mesh from its coordinates ([`ReducedModel::solution`]):
    /// each nodal unknown's free index, the free count, the supports and the form.
    basis: Vec<Vec<f64>>,
    dof_map: Vec<Option<usize>>,
    free: usize,
    supports: Supports,
    formulation: Formulation,
    /// What it is and what it cost.
    pub report: ReducedReport,
}

/// The reduced model's answer at one load.
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedState {
    /// The reduced unknowns.
    pub q: Vec<f64>,
    /// Footprint volumes, m^3.
    pub volumes_m3: Vec<f64>,
    /// dV/dz, row-major n x n, m^3/Pa.
    pub jacobian_m3_pa: Vec<f64>,
    /// dq/dz, row-major m x n, 1/Pa (the reduced coordinates' response to the loads).
    pub dq_dz: Vec<f64>,
    /// Newton iterations taken.
    pub iterations: usize,
}

impl std::fmt::Debug for ReducedModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReducedModel")
            .field("report", &self.report)
            .finish()
    }
}

/// Build the reduced model of the tissue on `mesh`.
pub fn build<M: Domain + Send + 'static>(
    mesh: Arc<M>,
    materials: Vec<Arc<dyn HyperelasticMaterial>>,
    supports: Supports,
    formulation: Formulation,
    settings: &ReducedSettings,
) -> Result<ReducedModel, LoadError> {
    let started = std::time::Instant::now();
    if !(settings.range_pa > 0.0 && settings.range_pa.is_finite()) {
        return Err(FemError::Solver(format!(
            "the reduced model's range must be a positive pressure, not {} Pa",
            settings.range_pa
        ))
        .into());
    }
    let tissue = LargeStrainTissue {
        mesh: mesh.as_ref(),
        materials: materials.clone(),
        supports,
        formulation,
    };
    if tissue.materials.len() < mesh.regions().max(1) {
        return Err(FemError::Material("a region has no material".into()).into());
    }
    let problem = Discrete::new(&tissue)?;
    let n = mesh.footprints();
    let mut stages = OfflineStages::default();
    let mut clock = std::time::Instant::now();
    let mut lap = || {
        let s = clock.elapsed().as_secs_f64();
        clock = std::time::Instant::now();
        s
    };
    let basis = Basis::new(&problem)?;
    stages.basis_s = lap();
    let phi = &basis.phi;
    let m = basis.m;
    let (load_c, load_d, load_e) = projected_loads(&problem, phi, m, basis.u_modes);
    let (vol_a, vol_b, vol_t) = volume_cubic(&problem, phi, m, basis.u_modes);
    stages.projection_s = lap();
    let pressures = training_pressures(n, settings.training_states, settings.range_pa);
    // Stage 1: the basis' own second-order states at a third of the training pressures,
    // where they lie near equilibrium and invert no element.
    let taylor: Vec<Vec<f64>> = pressures
        .iter()
        .map(|z| {
            let third: Vec<f64> = z.iter().map(|p| p / 3.0).collect();
            basis.coordinates(&basis.taylor_state(&third))
        })
        .collect();
    let mut columns = Columns::new(&problem, phi, &taylor)?;
    let first = hyper_reduce(&problem, phi, &columns, settings.ecsw_tolerance, &[]);
    stages.first_fit_s = lap();
    let domain: Arc<dyn Domain + Send> = mesh.clone();
    let mut model = ReducedModel {
        domain,
        materials,
        m,
        n,
        nodal_len: problem.nodal_len(),
        linear: first.linear,
        tangent_at_rest: columns.linear.clone(),
        samples: first.samples,
        load_c,
        load_d,
        load_e,
        vol_a,
        vol_b,
        vol_t,
        basis: Vec::new(),
        dof_map: problem.dofs.map.clone(),
        free: problem.dofs.free,
        supports,
        formulation,
        report: ReducedReport {
            basis_size: m,
            linear_modes: n,
            derivative_modes: basis.u_modes - n,
            pressure_modes: m - basis.u_modes,
            elements: mesh.element_count(),
            sampled_elements: 0,
            training_states: 0,
            ecsw_residual: first.residual,
            range_pa: settings.range_pa,
            full_unknowns: problem.unknowns(),
            offline_s: 0.0,
            offline_stages: OfflineStages::default(),
        },
    };
    // Stage 2: that first model's own equilibria at the training pressures (through two
    // thirds of each), and the final fit over both sets of states.
    let own: Vec<Vec<f64>> = pressures
        .par_iter()
        .filter_map(|z| {
            let two_thirds: Vec<f64> = z.iter().map(|p| 2.0 * p / 3.0).collect();
            let on_the_way = model.equilibrium(&two_thirds, None).ok()?;
            model.equilibrium(z, Some(&on_the_way.q)).ok().map(|s| s.q)
        })
        .collect();
    stages.training_s = lap();
    // From the first fit's elements: most of them stay, so most of the active-set changes
    // (a least-squares solve each) are not repeated.
    let start: Vec<usize> = model.samples.iter().map(|s| s.element).collect();
    columns.extend(&problem, phi, &own, false);
    let last = hyper_reduce(&problem, phi, &columns, settings.ecsw_tolerance, &start);
    stages.final_fit_s = lap();
    model.linear = last.linear;
    model.samples = last.samples;
    model.report.sampled_elements = model.samples.len();
    model.report.training_states = columns.states.len();
    model.report.ecsw_residual = last.residual;
    model.report.offline_s = started.elapsed().as_secs_f64();
    model.report.offline_stages = stages;
    model.basis = basis.phi;
    Ok(model)
}

/// The orthonormal basis Phi over the unknowns (free displacements, then pressures), column
/// j at `phi[j * len..]`, and the raw responses it was made from.
struct Basis {
    phi: Vec<Vec<f64>>,
    m: usize,
    /// The first `u_modes` columns move the tissue; the rest (the mixed form's) are pressures.
    u_modes: usize,
    /// psi_k, over the unknowns.
    psi: Vec<Vec<f64>>,
    /// theta_ij for i <= j, in the order (0,0), (0,1), .., (1,1), ..
    theta: Vec<Vec<f64>>,
    /// The inner product's weight on each unknown.
    weights: Vec<f64>,
}

impl Basis {
    fn new<M: Domain + ?Sized>(problem: &Discrete<M>) -> Result<Basis, LoadError> {
        let mesh = problem.tissue.mesh;
        let n = mesh.footprints();
        let rest = vec![0.0; problem.state_len()];
        let system = TangentSystem {
            problem,
            state: &rest,
            loaded: &[],
        };
        let k = assemble_system(&system)?;
        let fill = problem_fill(problem)?;
        let fact = factorize_with(&k, &fill, Par::rayon(0), problem.method())?;
        let solve = |rhs: Vec<Vec<f64>>| -> Vec<Vec<f64>> {
            let len = problem.unknowns();
            let mut b = Mat::<f64>::from_fn(len, rhs.len(), |i, j| rhs[j][i]);
            fact.solve_in_place(&mut b);
            (0..rhs.len())
                .map(|j| (0..len).map(|i| b[(i, j)]).collect())
                .collect()
        };
        // psi_k: the load -b_k(X) over the free displacements.
        let b = mesh.footprint_vectors();
        let rhs: Vec<Vec<f64>> = (0..n)
            .map(|k| {
                let mut r = vec![0.0; problem.unknowns()];
                for (g, f) in problem.dofs.map.iter().enumerate() {
                    if let Some(f) = f {
                        r[*f] = -b[k][g];
                    }
                }
                r
            })
            .collect();
        let psi = solve(rhs);
        let rhs = derivative_loads(problem, &psi)?;
        let theta = solve(rhs);
        let weight = problem.mixed.as_ref().map_or(1.0, |m| m.weight);
        let weights: Vec<f64> = (0..problem.unknowns())
            .map(|i| {
                if i < problem.dofs.free {
                    1.0
                } else {
                    1.0 / (weight * weight)
                }
            })
            .collect();
        // In the mixed form the displacements and the pressures take separate modes (the
        // displacement and pressure parts of the same vectors): the reduced system then keeps
        // the saddle point's blocks [[A, B^T], [B, -C]], A and C positive definite, which no
        // choice of modes makes singular; one mode over both can (measured: the reduced Newton
        // met a singular tangent at 33 kPa on a three-band section).
        let free = problem.dofs.free;
        let part = |v: &Vec<f64>, pressures: bool| -> Vec<f64> {
            (v.iter().enumerate())
                .map(|(i, x)| if (i >= free) == pressures { *x } else { 0.0 })
                .collect()
        };
        let displacement: Vec<Vec<f64>> =
            psi.iter().chain(&theta).map(|v| part(v, false)).collect();
        let mut phi = orthonormalise(displacement.iter(), &weights, n);
        let u_modes = phi.len();
        if problem.mixed.is_some() {
            let pressure: Vec<Vec<f64>> = psi.iter().chain(&theta).map(|v| part(v, true)).collect();
            phi.extend(orthonormalise(pressure.iter(), &weights, n));
        }
        let m = phi.len();
        Ok(Basis {
            phi,
            m,
            u_modes,
            psi,
            theta,
            weights,
        })
    }

    /// The basis' own second-order state at loads z, over the unknowns.
    fn taylor_state(&self, z: &[f64]) -> Vec<f64> {
        let mut u = vec![0.0; self.psi[0].len()];
        for (k, p) in self.psi.iter().enumerate() {
            axpy(z[k], p, &mut u);
        }
        let n = self.psi.len();
        let mut idx = 0;
        for i in 0..n {
            for j in i..n {
                // 1/2 sum_ij z_i z_j theta_ij, with theta_ij = theta_ji counted twice off the diagonal.
                let c = if i == j { 0.5 } else { 1.0 } * z[i] * z[j];
                axpy(c, &self.theta[idx], &mut u);
                idx += 1;
            }
        }
        u
    }

    /// The coordinates q of a state in the basis (its W-orthogonal projection).
    fn coordinates(&self, u: &[f64]) -> Vec<f64> {
        self.phi
            .iter()
            .map(|p| {
                (p.iter().zip(u).zip(&self.weights))
                    .map(|((a, b), w)| a * b * w)
                    .sum()
            })
            .collect()
    }
}

/// `sum_i a_i b_i`, in order (not [`crate::reduced::nnls::dot`]'s four sums: the ECSW columns keep
/// the rounding they had).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The state `sum_j q_j phi_j` (free displacements scattered to the nodes, then the
/// pressures): expanding rest by each `q_j phi_j` in turn, in one pass.
fn state_of<M: Domain + ?Sized>(problem: &Discrete<M>, phi: &[Vec<f64>], q: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; problem.state_len()];
    let combine = |f: usize| {
        let mut v = 0.0;
        for (p, qj) in phi.iter().zip(q) {
            v += qj * p[f];
        }
        v
    };
    for (g, f) in problem.dofs.map.iter().enumerate() {
        if let Some(f) = f {
            out[g] = combine(*f);
        }
    }
    let (base, free) = (problem.nodal_len(), problem.dofs.free);
    for (k, f) in (free..problem.unknowns()).enumerate() {
        out[base + k] = combine(f);
    }
    out
}

fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Modified Gram-Schmidt (twice) in the inner product `sum w_i a_i b_i`. The first `keep`
/// vectors are kept whatever their size; a later one is dropped when less than 1e-8 of it is
/// left after removing the others (the span already holds it).
fn orthonormalise<'a>(
    vectors: impl Iterator<Item = &'a Vec<f64>>,
    weights: &[f64],
    keep: usize,
) -> Vec<Vec<f64>> {
    let dot = |a: &[f64], b: &[f64]| -> f64 {
        a.iter()
            .zip(b)
            .zip(weights)
            .map(|((x, y), w)| x * y * w)
            .sum()
    };
    let mut out: Vec<Vec<f64>> = Vec::new();
    for (i, v) in vectors.enumerate() {
        let mut v = v.clone();
        let before = dot(&v, &v).sqrt();
        for _pass in 0..2 {
            for o in &out {
                let c = dot(&v, o);
                axpy(-c, o, &mut v);
            }
        }
        let after = dot(&v, &v).sqrt();
        if after == 0.0 || (i >= keep && after < 1e-8 * before) {
            continue;
        }
        v.iter_mut().for_each(|x| *x /= after);
        out.push(v);
    }
    out
}

/// An element's unknowns and `D2 f_e[psi_i, psi_j]` over them, at `j * n + i`.
type ElementDerivatives = (Vec<Option<usize>>, Vec<Vec<f64>>);

/// The right-hand sides of the static derivatives, `-(D2 f_int[psi_i, psi_j] + Db_i psi_j +
/// Db_j psi_i)` for i <= j, over the unknowns.
fn derivative_loads<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    psi: &[Vec<f64>],
) -> Result<Vec<Vec<f64>>, LoadError> {
    let mesh = problem.tissue.mesh;
    let n = psi.len();
    let len = problem.unknowns();
    let rest = vec![0.0; problem.state_len()];
    // d2[j][i] = D2 f_int[psi_i, psi_j] = (K(eps psi_j) - K(0)) psi_i / eps + O(eps): one
    // tangent per element and direction, not two, beside the one at rest (measured on the 3D
    // default phantom: central differences were 11.6 s of the basis' 22). A step that moves
    // the skin by 1e-5 of an element leaves 1e-5 of truncation (a strain's worth) and about
    // 1e-11 of rounding; the basis spans the derivatives' directions, which that moves by as
    // little.
    let size = (mesh.volume_m3() / mesh.element_count().max(1) as f64).cbrt();
    let states: Vec<(f64, Vec<f64>)> = psi
        .iter()
        .map(|p| {
            let largest = p[..problem.dofs.free]
                .iter()
                .fold(0.0f64, |a, b| a.max(b.abs()));
            let eps = 1e-5 * size / largest.max(f64::MIN_POSITIVE);
            (eps, problem.expand(p, eps, &rest))
        })
        .collect();
    // Rest, then each direction's state.
    let at: Vec<&[f64]> = std::iter::once(rest.as_slice())
        .chain(states.iter().map(|(_, s)| s.as_slice()))
        .collect();
    let parts: Vec<ElementDerivatives> = (0..mesh.element_count())
        .into_par_iter()
        .map(|e| {
            let idx = problem.element_unknowns(e);
            let d = idx.len();
            // A 1e-5 strain inverts no sound element; one that inverts is reported, not assumed.
            let tangents: Vec<Vec<f64>> = (problem.element_at(e, &at, true).into_iter())
                .map(|response| {
                    response.map(|(_, k)| k).map_err(|inv| LoadError::Inverted {
                        element: e,
                        point: inv.point,
                        det_f: inv.det_f,
                        attempted: 0.0,
                        converged: 0.0,
                    })
                })
                .collect::<Result<_, _>>()?;
            let (k0, along) = tangents.split_first().expect("rest is among the states");
            let v: Vec<Vec<f64>> = (0..n)
                .map(|i| idx.iter().map(|g| g.map_or(0.0, |g| psi[i][g])).collect())
                .collect();
            // local[j * n + i] = D2 f_e[psi_i, psi_j].
            let mut local = Vec::with_capacity(n * n);
            for ((eps, _), kj) in states.iter().zip(along) {
                for vi in &v {
                    local.push(
                        (0..d)
                            .map(|r| {
                                (0..d)
                                    .map(|c| (kj[r * d + c] - k0[r * d + c]) * vi[c])
                                    .sum::<f64>()
                                    / eps
                            })
                            .collect(),
                    );
                }
            }
            Ok::<_, LoadError>((idx, local))
        })
        .collect::<Result<_, _>>()?;
    let mut d2 = vec![vec![vec![0.0; len]; n]; n];
    for (idx, local) in parts {
        for (ji, li) in local.iter().enumerate() {
            let (j, i) = (ji / n, ji % n);
            for (g, x) in idx.iter().zip(li) {
                if let Some(g) = g {
                    d2[j][i][*g] += x;
                }
            }
        }
    }
    // Db_i psi_j: the load stiffness at rest of footprint i's skin applied to psi_j.
    let mut db = vec![vec![vec![0.0; len]; n]; n];
    for (i, dbi) in db.iter_mut().enumerate() {
        let mut unit = vec![0.0; n];
        unit[i] = 1.0;
        for (piece, _) in mesh.loaded(&unit) {
            let k = mesh.boundary_stiffness(piece, &rest);
            let idx = problem.free_indices(mesh.boundary_nodes(piece));
            let d = idx.len();
            for (j, out) in dbi.iter_mut().enumerate() {
                let v: Vec<f64> = idx.iter().map(|g| g.map_or(0.0, |g| psi[j][g])).collect();
                for r in 0..d {
                    let Some(g) = idx[r] else { continue };
                    out[g] += (0..d).map(|c| k[r * d + c] * v[c]).sum::<f64>();
                }
            }
        }
    }
    let mut rhs = Vec::new();
    for i in 0..n {
        for j in i..n {
            // D2 f_int is symmetric; the mean of the two differences.
            rhs.push(
                (0..len)
                    .map(|g| -(0.5 * (d2[j][i][g] + d2[i][j][g]) + db[i][j][g] + db[j][i][g]))
                    .collect(),
            );
        }
    }
    Ok(rhs)
}

/// Phi's rows over the unknowns `idx` (zero where a support holds one), row-major, m columns.
fn local_basis(phi: &[Vec<f64>], idx: &[Option<usize>]) -> Vec<f64> {
    let m = phi.len();
    let mut out = vec![0.0; idx.len() * m];
    for (r, g) in idx.iter().enumerate() {
        if let Some(g) = g {
            for (j, p) in phi.iter().enumerate() {
                out[r * m + j] = p[*g];
            }
        }
    }
    out
}

/// Each row's span of columns `[lo, hi)` outside which a d x m basis P is zero. In the mixed
/// form a row is a displacement's or a pressure's, and only that kind of mode has entries in
/// it: half of each row, which the projections below skip.
fn row_spans(p: &[f64], d: usize, m: usize) -> Vec<(usize, usize)> {
    (0..d)
        .map(|r| {
            let row = &p[r * m..(r + 1) * m];
            match row.iter().position(|x| *x != 0.0) {
                Some(lo) => (
                    lo,
                    m - row.iter().rev().position(|x| *x != 0.0).unwrap_or(0),
                ),
                None => (0, 0),
            }
        })
        .collect()
}

/// `K P` (d x m) for a d x m basis P and a d x d matrix K (row-major), over P's row spans.
fn times_basis(p: &[f64], k: &[f64], d: usize, m: usize, spans: &[(usize, usize)]) -> Vec<f64> {
    let mut kp = vec![0.0; d * m];
    for r in 0..d {
        let out = &mut kp[r * m..(r + 1) * m];
        for (c, &(lo, hi)) in spans.iter().enumerate() {
            let krc = k[r * d + c];
            if krc == 0.0 {
                continue;
            }
            for (o, x) in out[lo..hi].iter_mut().zip(&p[c * m + lo..c * m + hi]) {
                *o += krc * x;
            }
        }
    }
    kp
}

/// `P^T K P` for a d x m basis P and a d x d matrix K (row-major), added into `out` (m x m) with
/// `scale`.
fn project_matrix(p: &[f64], k: &[f64], d: usize, m: usize, scale: f64, out: &mut [f64]) {
    let spans = row_spans(p, d, m);
    let kp = times_basis(p, k, d, m, &spans);
    for (r, &(lo, hi)) in spans.iter().enumerate() {
        for i in lo..hi {
            let pri = scale * p[r * m + i];
            if pri == 0.0 {
                continue;
            }
            axpy(pri, &kp[r * m..(r + 1) * m], &mut out[i * m..(i + 1) * m]);
        }
    }
}

/// [`project_matrix`] for a symmetric K (an element's tangent: the Hessian of its energy, in
/// the mixed form too): the upper triangle, mirrored, at about half the cost of the second
/// product.
fn project_symmetric(p: &[f64], k: &[f64], d: usize, m: usize, scale: f64, out: &mut [f64]) {
    let spans = row_spans(p, d, m);
    let kp = times_basis(p, k, d, m, &spans);
    let mut upper = vec![0.0; m * m];
    for (r, &(lo, hi)) in spans.iter().enumerate() {
        for i in lo..hi {
            let pri = scale * p[r * m + i];
            if pri == 0.0 {
                continue;
            }
            axpy(
                pri,
                &kp[r * m + i..(r + 1) * m],
                &mut upper[i * m + i..(i + 1) * m],
            );
        }
    }
    for i in 0..m {
        out[i * m + i] += upper[i * m + i];
        for j in i + 1..m {
            out[i * m + j] += upper[i * m + j];
            out[j * m + i] += upper[i * m + j];
        }
    }
}

/// `P^T f` for a d x m basis P, added into `out` with `scale`.
fn project_vector(p: &[f64], f: &[f64], m: usize, scale: f64, out: &mut [f64]) {
    for (r, fr) in f.iter().enumerate() {
        let s = scale * fr;
        for j in 0..m {
            out[j] += s * p[r * m + j];
        }
    }
}

/// The projected follower loads `Phi^T b_k(Phi q) = c_k + D_k q + 1/2 E_k[q, q]`, exact since
/// `b_k` is quadratic in the coordinates (so `db_k/dx` is linear and
/// `E_k[., ., j] = (D_k(h e_j) - D_k(0)) / h` for any h).
fn projected_loads<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    phi: &[Vec<f64>],
    m: usize,
    u_modes: usize,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mesh = problem.tissue.mesh;
    let n = mesh.footprints();
    let rest = vec![0.0; problem.state_len()];
    let h = step_along(problem, phi);
    let states: Vec<Vec<f64>> = (0..u_modes)
        .map(|j| problem.expand(&phi[j], h, &rest))
        .collect();
    let (mut c, mut d, mut e) = (
        vec![0.0; n * m],
        vec![0.0; n * m * m],
        vec![0.0; n * m * m * m],
    );
    for k in 0..n {
        let mut unit = vec![0.0; n];
        unit[k] = 1.0;
        let pieces = mesh.loaded(&unit);
        let parts: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = pieces
            .par_iter()
            .map(|&(piece, _)| {
                let idx = problem.free_indices(mesh.boundary_nodes(piece));
                let p = local_basis(phi, &idx);
                let dl = idx.len();
                let mut ck = vec![0.0; m];
                project_vector(&p, &mesh.boundary_load(piece, &rest), m, 1.0, &mut ck);
                let k0 = mesh.boundary_stiffness(piece, &rest);
                let mut dk = vec![0.0; m * m];
                project_matrix(&p, &k0, dl, m, 1.0, &mut dk);
                let mut ek = vec![0.0; m * m * m];
                // The pressure modes do not move the skin: their E is zero.
                for (j, s) in states.iter().enumerate().take(u_modes) {
                    let kj = mesh.boundary_stiffness(piece, s);
                    let diff: Vec<f64> = kj.iter().zip(&k0).map(|(a, b)| (a - b) / h).collect();
                    let mut dj = vec![0.0; m * m];
                    project_matrix(&p, &diff, dl, m, 1.0, &mut dj);
                    for (il, x) in dj.iter().enumerate() {
                        ek[il * m + j] += x;
                    }
                }
                (ck, dk, ek)
            })
            .collect();
        for (ck, dk, ek) in parts {
            axpy(1.0, &ck, &mut c[k * m..(k + 1) * m]);
            axpy(1.0, &dk, &mut d[k * m * m..(k + 1) * m * m]);
            axpy(1.0, &ek, &mut e[k * m * m * m..(k + 1) * m * m * m]);
        }
    }
    (c, d, e)
}

/// A step along a basis vector that moves the skin by a tenth of an element: the volume and
/// load coefficients are exact polynomials, so any step serves in exact arithmetic, and this
/// one keeps rounding far below the terms it measures.
fn step_along<M: Domain + ?Sized>(problem: &Discrete<M>, phi: &[Vec<f64>]) -> f64 {
    let mesh = problem.tissue.mesh;
    let size = (mesh.volume_m3() / mesh.element_count().max(1) as f64).cbrt();
    let largest = phi
        .iter()
        .flat_map(|p| p[..problem.dofs.free].iter())
        .fold(0.0f64, |a, b| a.max(b.abs()));
    0.1 * size / largest.max(f64::MIN_POSITIVE)
}

/// The footprint volumes' cubic in q: from the values at `h (e_a + e_b + e_c)`, `0 <= a <= b
/// <= c <= m` (`e_0 = 0`), by mixed forward differences, which a cubic's are exactly.
fn volume_cubic<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    phi: &[Vec<f64>],
    m: usize,
    u_modes: usize,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mesh = problem.tissue.mesh;
    let n = mesh.footprints();
    let h = step_along(problem, phi);
    let mut points = Vec::new();
    // The volumes depend on the displacement modes alone (the pressure modes' coefficients
    // are zero).
    let mu = u_modes;
    for a in 0..=mu {
        for b in a..=mu {
            for c in b..=mu {
                points.push([a, b, c]);
            }
        }
    }
    // The volumes read the displacements of the footprints' nodes alone: only those are
    // set (as `problem.expand` would, in the same order), in one buffer per thread rather
    // than three copies of the whole state per point (4060 points in 3D).
    let c = mesh.components();
    let all = vec![1.0; n];
    let skin: std::collections::BTreeSet<usize> = (mesh.loaded(&all).iter())
        .flat_map(|&(piece, _)| mesh.boundary_nodes(piece).iter().copied())
        .collect();
    let touched: Vec<(usize, usize)> = (skin.iter())
        .flat_map(|&node| {
            (c * node..c * (node + 1)).filter_map(|g| Some((g, problem.dofs.map[g]?)))
        })
        .collect();
    let nodal = problem.nodal_len();
    let values: Vec<Vec<f64>> = points
        .par_iter()
        .map_init(
            || vec![0.0; nodal],
            |u, abc| {
                for &(g, f) in &touched {
                    let mut v = 0.0;
                    for &a in abc.iter().filter(|&&a| a > 0) {
                        v += h * phi[a - 1][f];
                    }
                    u[g] = v;
                }
                mesh.footprint_volumes(u)
            },
        )
        .collect();
    let index: std::collections::HashMap<[usize; 3], usize> =
        points.iter().enumerate().map(|(i, p)| (*p, i)).collect();
    // f(point) for a multiset of 1-based directions (0 = none).
    let f = |mut abc: [usize; 3], k: usize| -> f64 {
        abc.sort_unstable();
        values[index[&abc]][k]
    };
    let (mut va, mut vb, mut vt) = (
        vec![0.0; n * m],
        vec![0.0; n * m * m],
        vec![0.0; n * m * m * m],
    );
    let h3 = h * h * h;
    for k in 0..n {
        let t = &mut vt[k * m * m * m..(k + 1) * m * m * m];
        for a in 1..=mu {
            for b in a..=mu {
                for c in b..=mu {
                    // Delta_a Delta_b Delta_c f(0) over the subsets of {a, b, c}.
                    let mut s = 0.0;
                    for mask in 0..8u32 {
                        let mut pick = [0usize; 3];
                        for (bit, dir) in [a, b, c].into_iter().enumerate() {
                            if mask & (1 << bit) != 0 {
                                pick[bit] = dir;
                            }
                        }
                        let sign = if (3 - mask.count_ones()) % 2 == 0 {
                            1.0
                        } else {
                            -1.0
                        };
                        s += sign * f(pick, k);
                    }
                    let v = s / h3;
                    let (i, j, l) = (a - 1, b - 1, c - 1);
                    for (x, y, z) in [
                        (i, j, l),
                        (i, l, j),
                        (j, i, l),
                        (j, l, i),
                        (l, i, j),
                        (l, j, i),
                    ] {
                        t[(x * m + y) * m + z] = v;
                    }
                }
            }
        }
        let tt = |i: usize, j: usize, l: usize| t[(i * m + j) * m + l];
        let bk = &mut vb[k * m * m..(k + 1) * m * m];
        let f0 = f([0, 0, 0], k);
        for a in 1..=mu {
            for b in a..=mu {
                let second = f([0, a, b], k) - f([0, 0, a], k) - f([0, 0, b], k) + f0;
                let (i, j) = (a - 1, b - 1);
                let v = second / (h * h) - 0.5 * h * (tt(i, i, j) + tt(i, j, j));
                bk[i * m + j] = v;
                bk[j * m + i] = v;
            }
        }
        for a in 1..=mu {
            let i = a - 1;
            va[k * m + i] =
                (f([0, 0, a], k) - f0) / h - 0.5 * h * bk[i * m + i] - h * h / 6.0 * tt(i, i, i);
        }
    }
    (va, vb, vt)
}

/// Training pressures across the range: each footprint alone and all together at the top,
/// then combinations drawn at loads from a quarter of the range to all of it (a fixed
/// sequence: the model is the same every build).
fn training_pressures(n: usize, count: usize, range_pa: f64) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            let mut z = vec![0.0; n];
            z[k] = range_pa;
            z
        })
        .collect();
    out.push(vec![range_pa; n]);
    let mut seed: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut uniform = || {
        // SplitMix64.
        seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut x = seed;
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        x ^= x >> 31;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut i = 0;
    while out.len() < count.max(n + 1) {
        let level = 0.25 * (1 + i % 4) as f64;
        out.push((0..n).map(|_| level * range_pa * uniform()).collect());
        i += 1;
    }
    out
}

/// The hyper-reduction's result.
struct Fit {
    samples: Vec<Sample>,
    linear: Vec<f64>,
    residual: f64,
}

/// ECSW's columns: each element's projected force remainders `Phi_e^T (f_e(Phi_e q_s) - K0_e
/// Phi_e q_s)` over the training states kept so far (block s of m rows for state s), and the
/// exact linear part `Phi^T K0 Phi`. Built once and extended by later states, so a refit
/// evaluates no element force twice.
struct Columns {
    m: usize,
    /// The training states kept (none inverts an element of the full mesh).
    states: Vec<Vec<f64>>,
    per_element: Vec<Vec<f64>>,
    linear: Vec<f64>,
}

impl Columns {
    /// The columns over `training`. A state that inverts an element of the full mesh is left
    /// out (a reduced equilibrium is one only in the reduced sense).
    fn new<M: Domain + ?Sized>(
        problem: &Discrete<M>,
        phi: &[Vec<f64>],
        training: &[Vec<f64>],
    ) -> Result<Columns, LoadError> {
        let m = phi.len();
        let mut columns = Columns {
            m,
            states: Vec::new(),
            per_element: vec![Vec::new(); problem.tissue.mesh.element_count()],
            linear: vec![0.0; m * m],
        };
        let linear = columns.extend(problem, phi, training, true);
        columns.linear = linear;
        if columns.states.is_empty() {
            return Err(FemError::Solver(
                "every training state of the reduced model inverts an element; lower its range"
                    .into(),
            )
            .into());
        }
        Ok(columns)
    }

    /// Append the rows of `training`'s states that invert no element; with `linear`, also
    /// return the exact linear part (else zeros).
    fn extend<M: Domain + ?Sized>(
        &mut self,
        problem: &Discrete<M>,
        phi: &[Vec<f64>],
        training: &[Vec<f64>],
        linear: bool,
    ) -> Vec<f64> {
        let m = self.m;
        let rest = vec![0.0; problem.state_len()];
        let states: Vec<Vec<f64>> = training.iter().map(|q| state_of(problem, phi, q)).collect();
        let state_refs: Vec<&[f64]> = states.iter().map(|s| s.as_slice()).collect();
        let rows = training.len() * m;
        // Column e over the new states (NaN where it inverts), and its linear part.
        let new: Vec<(Vec<f64>, Vec<f64>)> = (0..self.per_element.len())
            .into_par_iter()
            .map(|e| {
                let idx = problem.element_unknowns(e);
                let p = local_basis(phi, &idx);
                let d = idx.len();
                let (_, k0) = (problem.element(e, &rest, true))
                    .unwrap_or_else(|_| unreachable!("no element inverts at rest"));
                let mut lin = vec![0.0; if linear { m * m } else { 0 }];
                if linear {
                    project_symmetric(&p, &k0, d, m, 1.0, &mut lin);
                }
                let mut col = vec![0.0; rows];
                let responses = problem.element_at(e, &state_refs, false);
                for (s, (q, response)) in training.iter().zip(responses).enumerate() {
                    let Ok((f, _)) = response else {
                        col[s * m] = f64::NAN;
                        continue;
                    };
                    // f - K0 u_e, with u_e = P q.
                    let ue: Vec<f64> = p.chunks_exact(m).map(|row| dot(row, q)).collect();
                    let rem: Vec<f64> = (k0.chunks_exact(d).zip(&f))
                        .map(|(row, fr)| fr - dot(row, &ue))
                        .collect();
                    project_vector(&p, &rem, m, 1.0, &mut col[s * m..(s + 1) * m]);
                }
                (col, lin)
            })
            .collect();
        let kept: Vec<usize> = (0..training.len())
            .filter(|&s| new.iter().all(|(c, _)| !c[s * m].is_nan()))
            .collect();
        let mut sum = vec![0.0; if linear { m * m } else { 0 }];
        for ((col, lin), out) in new.iter().zip(&mut self.per_element) {
            for &s in &kept {
                out.extend_from_slice(&col[s * m..(s + 1) * m]);
            }
            axpy(1.0, lin, &mut sum);
        }
        self.states
            .extend(kept.iter().map(|&s| training[s].clone()));
        sum
    }
}

/// ECSW's fit of element weights to the columns: each state's block scaled by its sum's size,
/// fitted by non-negative least squares to their sum, from the elements `start` ([`nnls`]).
fn hyper_reduce<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    phi: &[Vec<f64>],
    columns: &Columns,
    tolerance: f64,
    start: &[usize],
) -> Fit {
    let mesh = problem.tissue.mesh;
    let m = columns.m;
    let rest = vec![0.0; problem.state_len()];
    let rows = columns.states.len() * m;
    let mut target = vec![0.0; rows];
    for col in &columns.per_element {
        axpy(1.0, col, &mut target);
    }
    let mut linear = columns.linear.clone();
    // Each state counts alike: scale its block by its target's size.
    let scales: Vec<f64> = (0..columns.states.len())
        .map(|s| {
            let b = &target[s * m..(s + 1) * m];
            let norm = b.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm > 0.0 { 1.0 / norm } else { 0.0 }
        })
        .collect();
    let scaled = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .enumerate()
            .map(|(r, x)| x * scales[r / m])
            .collect()
    };
    let g: Vec<Vec<f64>> = columns.per_element.iter().map(|c| scaled(c)).collect();
    let b = scaled(&target);
    let (weights, residual) = nnls(&g, &b, tolerance, start);
    let mut samples = Vec::new();
    for (e, w) in weights {
        let idx = problem.element_unknowns(e);
        let p = local_basis(phi, &idx);
        // The samples carry the whole element force; take their linear part back out.
        let (_, k0) = (problem.element(e, &rest, true))
            .unwrap_or_else(|_| unreachable!("no element inverts at rest"));
        project_symmetric(&p, &k0, idx.len(), m, -w, &mut linear);
        let c = mesh.components();
        let nodal_rows = mesh
            .element_nodes(e)
            .iter()
            .flat_map(|&node| (0..c).map(move |i| c * node + i))
            .collect();
        let corners = problem
            .mixed
            .as_ref()
            .map(|mx| (mx.pressures.corners, mx.lambda_pa[mesh.region(e)]));
        samples.push(Sample {
            element: e,
            weight: w,
            nodal_rows,
            corners,
            phi: p,
        });
    }
    Fit {
        samples,
        linear,
        residual,
    }
}

impl ReducedModel {
    /// Footprints.
    pub fn footprints(&self) -> usize {
        self.n
    }

    /// The load range's top, Pa.
    pub fn range_pa(&self) -> f64 {
        self.report.range_pa
    }

    /// The loads it answers for: each footprint's in `[0, range_pa]`.
    pub fn load_range(&self) -> cuffsim_dynamics::LoadRange {
        cuffsim_dynamics::LoadRange {
            top_pa: self.report.range_pa,
        }
    }

    /// The reduced coordinates' count m.
    pub fn reduced_size(&self) -> usize {
        self.m
    }

    /// The state on the whole mesh at coordinates q: `Phi q`, nodal displacements (zero where
    /// a support holds them) and the mixed form's pressures.
    pub fn solution(&self, q: &[f64]) -> LoadSolution {
        let mut unknowns = vec![0.0; self.basis.first().map_or(0, Vec::len)];
        for (phi, qj) in self.basis.iter().zip(q) {
            axpy(*qj, phi, &mut unknowns);
        }
        let u_m = (self.dof_map.iter())
            .map(|f| f.map_or(0.0, |f| unknowns[f]))
            .collect();
        LoadSolution {
            u_m,
            pressures_pa: unknowns[self.free..].to_vec(),
            steps: Vec::new(),
        }
    }

    /// Strain and stress over the whole mesh at coordinates q ([`crate::finite_strain::newton::nodal_fields`]).
    pub fn fields(&self, q: &[f64]) -> Result<NodalFields, LoadError> {
        let tissue = LargeStrainTissue {
            mesh: self.domain.as_ref(),
            materials: self.materials.clone(),
            supports: self.supports,
            formulation: self.formulation,
        };
        nodal_fields(&tissue, &self.solution(q))
    }

    /// A probe of the stress at each reference point of `points` (None: outside the tissue).
    pub fn probes(&self, points: &[[f64; 3]]) -> Result<Vec<Option<StressProbe>>, LoadError> {
        let tissue = LargeStrainTissue {
            mesh: self.domain.as_ref(),
            materials: self.materials.clone(),
            supports: self.supports,
            formulation: self.formulation,
        };
        let problem = Discrete::new(&tissue)?;
        let mesh = self.domain.as_ref();
        Ok(points
            .iter()
            .map(|&p| {
                let at = mesh.locate(p)?;
                let e = at.element;
                let m = self.m;
                let phi = local_basis(&self.basis, &problem.element_unknowns(e));
                let nodal = mesh.components() * mesh.element_nodes(e).len();
                // F is affine in the element's displacements (the hoop stretch u_r / r too), so
                // F(q) = F(0) + sum_j q_j dF/dq_j: each column from F of a unit displacement.
                let mut unit = vec![0.0; nodal];
                let f0 = mesh.point_deformation_gradient(&at, &unit);
                let mut df_dq = vec![0.0; 9 * m];
                for r in 0..nodal {
                    unit[r] = 1.0;
                    let f = mesh.point_deformation_gradient(&at, &unit);
                    unit[r] = 0.0;
                    for (a, (fr, f0)) in f.iter().flatten().zip(f0.iter().flatten()).enumerate() {
                        let g = fr - f0;
                        if g != 0.0 {
                            axpy(g, &phi[r * m..(r + 1) * m], &mut df_dq[a * m..(a + 1) * m]);
                        }
                    }
                }
                let mixed = problem.mixed.as_ref().map(|mx| {
                    let mut dp_dq = vec![0.0; m];
                    for (c, w) in at
                        .corner_weights
                        .iter()
                        .take(mx.pressures.corners)
                        .enumerate()
                    {
                        axpy(*w, &phi[(nodal + c) * m..(nodal + c + 1) * m], &mut dp_dq);
                    }
                    (dp_dq, mx.lambda_pa[mesh.region(e)])
                });
                Some(StressProbe {
                    at,
                    region: mesh.region(e),
                    f0,
                    df_dq,
                    mixed,
                })
            })
            .collect())
    }

    /// The Cauchy stress (Voigt xx, yy, zz, yz, xz, xy, Pa) at `probe`'s point in the state at
    /// reduced coordinates q: the same value as [`crate::finite_strain::newton::stress_at`] on
    /// [`ReducedModel::solution`]`(q)`, from the element's rows alone.
    pub fn stress_at(&self, probe: &StressProbe, q: &[f64]) -> Result<[f64; 6], ReducedError> {
        let m = self.m;
        let dot = |row: &[f64]| row.iter().zip(q).map(|(a, b)| a * b).sum::<f64>();
        let f = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let a = 3 * i + j;
                probe.f0[i][j] + dot(&probe.df_dq[a * m..(a + 1) * m])
            })
        });
        let mixed = (probe.mixed.as_ref()).map(|(dp_dq, lambda)| (dot(dp_dq), *lambda));
        let material = self.materials[probe.region].as_ref();
        crate::finite_strain::newton::cauchy_turned(&f, mixed, material, probe.at.angle_rad)
            .map_err(|det_f| {
                ReducedError::NotConverged(format!(
                    "element {} inverts at a stress probe (det F {det_f:.3e})",
                    probe.at.element
                ))
            })
    }

    /// The samples' projected force and (if asked) tangent at q, with the exact linear part.
    fn internal(&self, q: &[f64], with_tangent: bool) -> Result<(Vec<f64>, Vec<f64>), String> {
        let m = self.m;
        let mut state = vec![0.0; self.nodal_len];
        let locals: Vec<Vec<f64>> = self
            .samples
            .iter()
            .map(|s| {
                let d = s.phi.len() / m;
                (0..d)
                    .map(|r| (0..m).map(|j| s.phi[r * m + j] * q[j]).sum())
                    .collect()
            })
            .collect();
        for (s, local) in self.samples.iter().zip(&locals) {
            for (row, v) in s.nodal_rows.iter().zip(local) {
                state[*row] = *v;
            }
        }
        let parts: Vec<(Vec<f64>, Vec<f64>)> = (self.samples.par_iter().zip(&locals))
            .map(|(s, local)| {
                let material = self.materials[self.domain.region(s.element)].as_ref();
                let nodal = s.nodal_rows.len();
                let mixed = s.corners.map(|(_, lambda)| (&local[nodal..], lambda));
                let (f, k) = self
                    .domain
                    .element_response(s.element, &state, mixed, material, with_tangent)
                    .map_err(|inv| {
                        format!(
                            "sampled element {} inverts (det F {:.3e})",
                            s.element, inv.det_f
                        )
                    })?;
                let d = f.len();
                let mut fr = vec![0.0; m];
                project_vector(&s.phi, &f, m, s.weight, &mut fr);
                let mut kr = vec![0.0; if with_tangent { m * m } else { 0 }];
                if with_tangent {
                    project_symmetric(&s.phi, &k, d, m, s.weight, &mut kr);
                }
                Ok((fr, kr))
            })
            .collect::<Result<_, String>>()?;
        let mut f = vec![0.0; m];
        for i in 0..m {
            f[i] = (0..m).map(|j| self.linear[i * m + j] * q[j]).sum();
        }
        let mut k = if with_tangent {
            self.linear.clone()
        } else {
            Vec::new()
        };
        for (fr, kr) in parts {
            axpy(1.0, &fr, &mut f);
            axpy(1.0, &kr, &mut k);
        }
        Ok((f, k))
    }

    /// The projected load of footprint k at q, `c_k + D_k q + 1/2 E_k[q, q]`, and its
    /// derivative `D_k + E_k[q]` (m x m).
    fn load(&self, k: usize, q: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let m = self.m;
        let c = &self.load_c[k * m..(k + 1) * m];
        let d = &self.load_d[k * m * m..(k + 1) * m * m];
        let e = &self.load_e[k * m * m * m..(k + 1) * m * m * m];
        let mut derivative = d.to_vec();
        for il in 0..m * m {
            derivative[il] += (0..m).map(|j| e[il * m + j] * q[j]).sum::<f64>();
        }
        let value = (0..m)
            .map(|i| {
                c[i] + (0..m)
                    .map(|l| 0.5 * (d[i * m + l] + derivative[i * m + l]) * q[l])
                    .sum::<f64>()
            })
            .collect();
        (value, derivative)
    }

    /// Footprint k's volume at q and its gradient in q.
    fn volume(&self, k: usize, q: &[f64]) -> (f64, Vec<f64>) {
        let m = self.m;
        let a = &self.vol_a[k * m..(k + 1) * m];
        let b = &self.vol_b[k * m * m..(k + 1) * m * m];
        let t = &self.vol_t[k * m * m * m..(k + 1) * m * m * m];
        // tq = T[q] (m x m), then the gradient a + B q + 1/2 T[q, q] and the value
        // a.q + 1/2 q.B q + 1/6 T[q, q, q].
        let mut grad = a.to_vec();
        let mut value = 0.0;
        for i in 0..m {
            let mut bq = 0.0;
            let mut tqq = 0.0;
            for l in 0..m {
                bq += b[i * m + l] * q[l];
                let tq: f64 = (0..m).map(|j| t[(i * m + l) * m + j] * q[j]).sum();
                tqq += tq * q[l];
            }
            grad[i] += bq + 0.5 * tqq;
            value += q[i] * (a[i] + 0.5 * bq + tqq / 6.0);
        }
        (value, grad)
    }

    /// The reduced equilibrium under elastic loads `z_pa` (one per footprint), by Newton from
    /// `start` (a previous answer's q, or rest): the volumes and dV/dz there. Where Newton fails
    /// from rest, the load is carried in 2, 4, .. 32 equal steps.
    pub fn equilibrium(
        &self,
        z_pa: &[f64],
        start: Option<&[f64]>,
    ) -> Result<ReducedState, ReducedError> {
        self.equilibrium_within(z_pa, start, EQUILIBRIUM_TOLERANCE)
    }

    /// [`ReducedModel::equilibrium`] to a relative residual of `tolerance`.
    fn equilibrium_within(
        &self,
        z_pa: &[f64],
        start: Option<&[f64]>,
        tolerance: f64,
    ) -> Result<ReducedState, ReducedError> {
        let first = self.newton(z_pa, start, tolerance);
        if start.is_some() || !matches!(first, Err(ReducedError::NotConverged(_))) {
            return first;
        }
        let mut error = first;
        for steps in [2usize, 4, 8, 16, 32] {
            let mut q: Option<Vec<f64>> = None;
            let mut reached = None;
            for s in 1..=steps {
                let f = s as f64 / steps as f64;
                let part: Vec<f64> = z_pa.iter().map(|z| z * f).collect();
                match self.newton(&part, q.as_deref(), tolerance) {
                    Ok(state) => {
                        q = Some(state.q.clone());
                        reached = Some(state);
                    }
                    Err(e) => {
                        reached = None;
                        error = Err(e);
                        break;
                    }
                }
            }
            if let Some(state) = reached {
                return Ok(state);
            }
        }
        error
    }

    /// [`ReducedModel::equilibrium`]'s Newton iteration, from `start` or rest.
    fn newton(
        &self,
        z_pa: &[f64],
        start: Option<&[f64]>,
        tolerance: f64,
    ) -> Result<ReducedState, ReducedError> {
        let (m, n) = (self.m, self.n);
        let range = self.report.range_pa;
        for (k, &z) in z_pa.iter().enumerate() {
            if !self.load_range().contains(z) {
                return Err(ReducedError::OutOfRange {
                    footprint: k + 1,
                    load_pa: z,
                    range_pa: range,
                });
            }
        }
        let mut q = start.map_or_else(|| vec![0.0; m], |s| s.to_vec());
        // The residual's scale: the load at rest.
        let mut at_rest = vec![0.0; m];
        for k in 0..n {
            axpy(z_pa[k], &self.load_c[k * m..(k + 1) * m], &mut at_rest);
        }
        let scale = norm(&at_rest).max(f64::MIN_POSITIVE);
        // The internal force (and tangent) `r`, `t` at q with the loads added.
        let with_loads = |q: &[f64], mut r: Vec<f64>, mut t: Vec<f64>, with_tangent: bool| {
            let mut loads = Vec::with_capacity(n);
            for k in 0..n {
                let (l, dl) = self.load(k, q);
                axpy(z_pa[k], &l, &mut r);
                if with_tangent {
                    axpy(z_pa[k], &dl, &mut t);
                }
                loads.push(l);
            }
            (r, t, loads)
        };
        let residual = |q: &[f64], with_tangent: bool| -> Result<Evaluated, String> {
            let (r, t) = self.internal(q, with_tangent)?;
            Ok(with_loads(q, r, t, with_tangent))
        };
        let (mut r, mut t, mut loads) = match start {
            Some(_) => residual(&q, true).map_err(ReducedError::NotConverged)?,
            // At rest the internal force is zero and its tangent Phi^T K0 Phi: the loads alone.
            None => with_loads(&q, vec![0.0; m], self.tangent_at_rest.clone(), true),
        };
        let mut iterations = 0;
        while norm(&r) > tolerance * scale {
            if iterations == 40 {
                return Err(ReducedError::NotConverged(format!(
                    "relative residual {:.2e} after 40 iterations",
                    norm(&r) / scale
                )));
            }
            let mut dq: Vec<f64> = r.iter().map(|x| -x).collect();
            dense_solve(&t, m, &mut dq, 1).map_err(ReducedError::NotConverged)?;
            let mut alpha = 1.0;
            let mut accepted = None;
            for attempt in 0..10 {
                let trial: Vec<f64> = q.iter().zip(&dq).map(|(a, b)| a + alpha * b).collect();
                // The full step is nearly always taken: it is evaluated with the tangent the
                // next iteration needs (one evaluation of the samples, not two; the force is
                // the same either way), a shortened one without.
                let full = attempt == 0;
                if let Ok(evaluated) = residual(&trial, full)
                    && norm(&evaluated.0) < norm(&r)
                {
                    accepted = Some((trial, full.then_some(evaluated)));
                    break;
                }
                alpha *= 0.5;
            }
            let Some((trial, evaluated)) = accepted else {
                // No step lowers the residual: rounding, once it is this small, relative to
                // the load or, at a load near zero (a bladder lifting off), to the range's:
                // the deformation gradient's rounding is absolute, so a strain of 1e-8 holds
                // only 1e-7 of itself (measured: 3.3e-7 at 3.5e-4 Pa on a 20 kPa range).
                let range_load = (0..n)
                    .map(|k| range * norm(&self.load_c[k * m..(k + 1) * m]))
                    .fold(0.0, f64::max);
                if norm(&r) <= 1e-8 * scale || norm(&r) <= 1e-12 * range_load {
                    break;
                }
                return Err(ReducedError::NotConverged(format!(
                    "the line search found no descent at relative residual {:.2e}",
                    norm(&r) / scale
                )));
            };
            q = trial;
            (r, t, loads) = match evaluated {
                Some(evaluated) => evaluated,
                None => residual(&q, true).map_err(ReducedError::NotConverged)?,
            };
            iterations += 1;
        }
        // dV/dz = G^T dq/dz, with T dq/dz_k = -L_k.
        let mut dqdz: Vec<f64> = (0..m)
            .flat_map(|i| (0..n).map(move |k| (i, k)))
            .map(|(i, k)| -loads[k][i])
            .collect();
        dense_solve(&t, m, &mut dqdz, n).map_err(ReducedError::NotConverged)?;
        let mut volumes_m3 = vec![0.0; n];
        let mut jacobian_m3_pa = vec![0.0; n * n];
        for k in 0..n {
            let (v, g) = self.volume(k, &q);
            volumes_m3[k] = v;
            for j in 0..n {
                jacobian_m3_pa[k * n + j] = (0..m).map(|i| g[i] * dqdz[i * n + j]).sum();
            }
        }
        Ok(ReducedState {
            q,
            volumes_m3,
            jacobian_m3_pa,
            dq_dz: dqdz,
            iterations,
        })
    }
}

/// The reduced residual, its tangent (if asked) and the projected loads L_k at a state.
type Evaluated = (Vec<f64>, Vec<f64>, Vec<Vec<f64>>);

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Solve `A X = B` in place for a dense m x m `a` (row-major) and `b` with `cols` columns
/// (row-major m x cols), by Gaussian elimination with partial pivoting.
fn dense_solve(a: &[f64], m: usize, b: &mut [f64], cols: usize) -> Result<(), String> {
    let mut a = a.to_vec();
    let largest = a.iter().fold(0.0f64, |x, y| x.max(y.abs()));
    for c in 0..m {
        let p = (c..m)
            .max_by(|&i, &j| a[i * m + c].abs().total_cmp(&a[j * m + c].abs()))
            .unwrap_or(c);
        if !(a[p * m + c].abs() > 1e-14 * largest) {
            return Err("the reduced tangent is singular".into());
        }
        if p != c {
            for j in 0..m {
                a.swap(c * m + j, p * m + j);
            }
            for j in 0..cols {
                b.swap(c * cols + j, p * cols + j);
            }
        }
        for r in c + 1..m {
            let f = a[r * m + c] / a[c * m + c];
            if f == 0.0 {
                continue;
            }
            for j in c..m {
                a[r * m + j] -= f * a[c * m + j];
            }
            for j in 0..cols {
                b[r * cols + j] -= f * b[c * cols + j];
            }
        }
    }
    for c in (0..m).rev() {
        for j in 0..cols {
            let s: f64 = (c + 1..m).map(|i| a[c * m + i] * b[i * cols + j]).sum();
            b[c * cols + j] = (b[c * cols + j] - s) / a[c * m + c];
        }
    }
    Ok(())
}

/// How well a response surface stands for the reduced model it was fitted to.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SurfaceReport {
    /// Its total degree in the loads.
    pub degree: usize,
    /// Its monomials.
    pub terms: usize,
    /// Reduced equilibria it was fitted to.
    pub fit_points: usize,
    /// Further equilibria it was checked against.
    pub check_points: usize,
    /// The largest volume error at the check points, over the largest volume there.
    pub volume_error: f64,
    /// The largest Jacobian error there, over the Jacobian's largest entry.
    pub jacobian_error: f64,
    /// Wall-clock time of the fit and the check, s.
    pub build_s: f64,
}

impl ReducedModel {
    /// The reduced equilibria at `points` to [`SAMPLE_TOLERANCE`]. Without `known` solutions,
    /// every [`SEED_EVERY`]th point is solved from rest first; each other point starts from the
    /// nearest solved one (of `known`, else of those seeds), moved along its dq/dz to the
    /// point's loads, and from rest again if Newton fails from there.
    fn samples(
        &self,
        points: Vec<Vec<f64>>,
        known: &[(Vec<f64>, ReducedState)],
    ) -> Result<Vec<(Vec<f64>, ReducedState)>, ReducedError> {
        let at_loads = |z: &[f64], e: ReducedError| match e {
            ReducedError::NotConverged(why) => {
                let kpa: Vec<String> = z.iter().map(|p| format!("{:.2}", p * 1e-3)).collect();
                ReducedError::NotConverged(format!("{why}, at loads [{}] kPa", kpa.join(", ")))
            }
            other => other,
        };
        let cold = |z: &[f64]| {
            (self.equilibrium_within(z, None, SAMPLE_TOLERANCE)).map_err(|e| at_loads(z, e))
        };
        let seeds: Vec<(Vec<f64>, ReducedState)> = if known.is_empty() {
            (points
                .iter()
                .step_by(SEED_EVERY)
                .collect::<Vec<_>>()
                .into_par_iter())
            .map(|z| Ok((z.clone(), cold(z)?)))
            .collect::<Result<_, ReducedError>>()?
        } else {
            Vec::new()
        };
        let from: &[(Vec<f64>, ReducedState)] = if known.is_empty() { &seeds } else { known };
        let (m, n) = (self.m, self.n);
        let solved: Vec<Option<ReducedState>> = (points.par_iter().enumerate())
            .map(|(i, z)| {
                if known.is_empty() && i % SEED_EVERY == 0 {
                    return Ok(None);
                }
                let distance = |(z0, _): &&(Vec<f64>, ReducedState)| -> f64 {
                    z.iter().zip(z0).map(|(a, b)| (a - b) * (a - b)).sum()
                };
                let nearest = from
                    .iter()
                    .min_by(|a, b| distance(a).total_cmp(&distance(b)));
                let Some((z0, s0)) = nearest else {
                    return cold(z).map(Some);
                };
                let q: Vec<f64> = (0..m)
                    .map(|r| {
                        let row = &s0.dq_dz[r * n..(r + 1) * n];
                        s0.q[r]
                            + (row.iter().zip(z.iter().zip(z0)))
                                .map(|(d, (a, b))| d * (a - b))
                                .sum::<f64>()
                    })
                    .collect();
                match self.newton(z, Some(&q), SAMPLE_TOLERANCE) {
                    Ok(state) => Ok(Some(state)),
                    Err(_) => cold(z).map(Some),
                }
            })
            .collect::<Result<_, ReducedError>>()?;
        let mut seeded = seeds.into_iter().map(|(_, s)| s);
        Ok((points.into_iter().zip(solved))
            .map(|(z, s)| {
                let s = s.or_else(|| seeded.next());
                (
                    z,
                    s.unwrap_or_else(|| unreachable!("a seed for every point left")),
                )
            })
            .collect())
    }

    /// Fit a response surface of total degree `degree` over the model's range to its
    /// equilibria (twice as many equations as coefficients), and check it at a further 20.
    pub fn tabulate(
        &self,
        degree: usize,
    ) -> Result<
        (
            crate::reduced::response_surface::ResponseSurface,
            SurfaceReport,
        ),
        ReducedError,
    > {
        self.tabulate_with_state(degree)
            .map(|(volumes, _, report)| (volumes, report))
    }

    /// [`ReducedModel::tabulate`], with the surface of the reduced coordinates q(z) fitted to
    /// the same equilibria (their values and dq/dz): a state at any load in microseconds,
    /// whose stress [`ReducedModel::stress_at`] reads at a point.
    pub fn tabulate_with_state(
        &self,
        degree: usize,
    ) -> Result<
        (
            crate::reduced::response_surface::ResponseSurface,
            crate::reduced::response_surface::ResponseSurface,
            SurfaceReport,
        ),
        ReducedError,
    > {
        use crate::reduced::response_surface::ResponseSurface;
        let started = std::time::Instant::now();
        let (n, range) = (self.n, self.report.range_pa);
        let terms = ResponseSurface::terms(n, degree);
        let interior = (2 * terms).div_ceil(n + 1) + 10;
        let states = self.samples(ResponseSurface::points(n, range, interior, 0), &[])?;
        let volumes = |(z, s): &(Vec<f64>, ReducedState)| {
            (z.clone(), s.volumes_m3.clone(), s.jacobian_m3_pa.clone())
        };
        let fit: Vec<_> = states.iter().map(volumes).collect();
        let at_rest = self.equilibrium(&vec![0.0; n], None)?;
        let surface = ResponseSurface::fit(n, range, degree, &at_rest.jacobian_m3_pa, &fit);
        let checks: Vec<_> = (self
            .samples(ResponseSurface::points(n, range, 20, 10_000), &states)?)
        .iter()
        .map(volumes)
        .collect();
        let of_q: Vec<_> = (states.into_iter())
            .map(|(z, s)| (z, s.q, s.dq_dz))
            .collect();
        let state = ResponseSurface::fit_outputs(n, self.m, range, degree, at_rest.dq_dz, &of_q);
        let (mut dv, mut dj, mut vmax, mut jmax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut v, mut j) = (vec![0.0; n], vec![0.0; n * n]);
        for (z, vr, jr) in &checks {
            surface.evaluate(z, &mut v, Some(&mut j));
            for k in 0..n {
                dv = dv.max((v[k] - vr[k]).abs());
                vmax = vmax.max(vr[k].abs());
            }
            for i in 0..n * n {
                dj = dj.max((j[i] - jr[i]).abs());
                jmax = jmax.max(jr[i].abs());
            }
        }
        let report = SurfaceReport {
            degree,
            terms,
            fit_points: fit.len(),
            check_points: checks.len(),
            volume_error: dv / vmax.max(f64::MIN_POSITIVE),
            jacobian_error: dj / jmax.max(f64::MIN_POSITIVE),
            build_s: started.elapsed().as_secs_f64(),
        };
        Ok((surface, state, report))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `P^T K P` by its definition, one entry at a time.
    fn by_definition(p: &[f64], k: &[f64], d: usize, m: usize) -> Vec<f64> {
        let mut out = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                for r in 0..d {
                    for c in 0..d {
                        out[i * m + j] += p[r * m + i] * k[r * d + c] * p[c * m + j];
                    }
                }
            }
        }
        out
    }

    /// The projections, which skip P's zero blocks (a mixed element's displacement rows have
    /// no pressure modes and its pressure rows no displacement modes) and, for a symmetric K,
    /// the lower triangle, against the product by its definition.
    #[test]
    fn the_projections_skip_only_zeros() {
        let (d, m, split_row, split_col) = (34, 10, 30, 6);
        let mut next = crate::finite_strain::tet::tests::sequence(3);
        let mut p = vec![0.0; d * m];
        for r in 0..d {
            // A held unknown's row is zero.
            if r == 4 {
                continue;
            }
            for j in 0..m {
                if (r < split_row) == (j < split_col) {
                    p[r * m + j] = next();
                }
            }
        }
        let mut k = vec![0.0; d * d];
        for r in 0..d {
            for c in 0..=r {
                let v = next();
                k[r * d + c] = v;
                k[c * d + r] = v;
            }
        }
        let exact = by_definition(&p, &k, d, m);
        let scale = exact.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        for (name, f) in [
            (
                "general",
                project_matrix as fn(&[f64], &[f64], usize, usize, f64, &mut [f64]),
            ),
            ("symmetric", project_symmetric),
        ] {
            let mut out = vec![1.0; m * m];
            f(&p, &k, d, m, 2.0, &mut out);
            for (o, e) in out.iter().zip(&exact) {
                assert!(
                    (o - 1.0 - 2.0 * e).abs() <= 1e-13 * scale,
                    "{name}: {o} {e}"
                );
            }
        }
        // A non-symmetric K through the general one.
        k[3 * d + 7] += 0.5;
        let exact = by_definition(&p, &k, d, m);
        let mut out = vec![0.0; m * m];
        project_matrix(&p, &k, d, m, 1.0, &mut out);
        for (o, e) in out.iter().zip(&exact) {
            assert!((o - e).abs() <= 1e-13 * scale, "{o} {e}");
        }
    }
}
