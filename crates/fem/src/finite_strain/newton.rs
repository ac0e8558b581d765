//! The large-strain static problem of the 3D tissue (docs/model.md section 7): pressures on the footprints
//! as follower loads on the deformed skin, Newton's method with a line search and adaptive
//! load steps, and the inward volume under each footprint on the deformed skin.
//!
//! Equilibrium is `R(u) = f_int(u) + sum_j p_j b_j(x) = 0` over the free unknowns, with the
//! element forces of [`crate::finite_strain::tet::tet10`] and the follower loads `-p_j b_j(x)` on the
//! deformed footprints ([`crate::small_strain::solid::face_normal_integrals`]). Its Jacobian is
//! `K_T = K_int + sum_j p_j db_j/dx`. The load stiffness is unsymmetric where a footprint's
//! edge is free; the step solves `K_T d = -R` by GMRES preconditioned with the factorisation
//! of K_T's symmetric part (L L^T, or L D L^T in the mixed form; the symbolic analysis made
//! once, reused by every iteration), so Newton keeps its quadratic convergence with a
//! symmetric factorisation.

pub use crate::finite_strain::domain::Domain;
use crate::finite_strain::domain::PressureNumbering;
use crate::finite_strain::hyperelastic::HyperelasticMaterial;
pub use crate::finite_strain::skin_volume::footprint_volumes;
use crate::finite_strain::tet::Inversion;

use crate::assembly::Formulation;
use crate::assembly::mixed::{DoubleAnswers, Factor};
use crate::assembly::system::{ElementSystem, assemble_system};
use crate::assembly::topology::Topology;
use crate::assembly::{Dofs, Method, Ordering, Precision, Supports, fill_for};
use crate::error::FemError;
use cuffsim_mesh::TetMesh;
use faer::{Mat, Par};
use rayon::prelude::*;

/// The tissue of a large-strain problem, on the 3D tetrahedra or, with an
/// [`cuffsim_mesh::axisym::AxisymMesh`], on the axisymmetric half-section.
pub struct LargeStrainTissue<'a, M: Domain + ?Sized = TetMesh> {
    /// The mesh.
    pub mesh: &'a M,
    /// One material per region.
    pub materials: Vec<std::sync::Arc<dyn HyperelasticMaterial>>,
    /// How it is held.
    pub supports: Supports,
    /// The discretisation: `Auto` takes the mixed form where a region's small-strain nu is
    /// 0.4 or more, as the linear solver does.
    pub formulation: Formulation,
}

/// How Newton's method runs. Defaults declared once, here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    /// Load steps to begin with (equal fractions of the load); a step is halved on failure and
    /// doubled again after a success, up to this size. One: Newton with its line search carries
    /// 30 kPa on the phantom after one split (`cargo bench --bench large_strain`).
    pub steps: usize,
    /// Newton iterations allowed per load step.
    pub max_iterations: usize,
    /// Converged when |R| <= tolerance |f_ext| and |d| <= tolerance |u| (2-norms).
    pub tolerance: f64,
    /// The smallest load step, as a fraction of the load, before giving up.
    pub min_step: f64,
    /// The precision the tangent is factorised in: f64, or f32 (half the factor's memory; the
    /// GMRES it preconditions reaches the same Newton step, docs/model.md section 5).
    pub precision: Precision,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        NewtonSettings {
            steps: 1,
            max_iterations: 20,
            tolerance: 1e-10,
            min_step: 1.0 / 256.0,
            precision: Precision::default(),
        }
    }
}

/// One converged load step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// The fraction of the load, in (0, 1].
    pub load_factor: f64,
    /// |R| / |f_ext| before each Newton iteration and after the last.
    pub residuals: Vec<f64>,
    /// The footprints' inward volumes at the converged state, m^3.
    pub volumes_m3: Vec<f64>,
}

/// The solution of the static problem.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadSolution {
    /// Displacement, `components()` per node (3 in 3D; u_r, u_z axisymmetric), m.
    pub u_m: Vec<f64>,
    /// The mixed form's pressure unknowns (`mixed::pressure_dofs`' numbering), Pa; empty in
    /// the displacement form.
    pub pressures_pa: Vec<f64>,
    /// The converged load steps, in order of load.
    pub steps: Vec<StepReport>,
    /// The precision the last tangent was factorised in: the one asked for, or f64 after a
    /// fall-back ([`crate::assembly::mixed::Factor`]); None when nothing was factorised
    /// (unloaded, or a reduced model's state).
    pub factor_precision: Option<Precision>,
}

/// Why a load could not be carried.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoadError {
    /// An element inverted at every step size tried.
    #[error(
        "element {element} inverts (det F = {det_f:.3e} at its quadrature point {point}) at {:.1} % of the load; \
         the last converged state carried {:.1} %",
        100.0 * attempted, 100.0 * converged
    )]
    Inverted {
        /// 0-based element.
        element: usize,
        /// Its quadrature point.
        point: usize,
        /// det F there.
        det_f: f64,
        /// The load fraction tried.
        attempted: f64,
        /// The last converged load fraction.
        converged: f64,
    },
    /// Newton did not converge at the smallest step allowed.
    #[error(
        "Newton's method did not converge at {:.1} % of the load (relative residual {residual:.2e}); \
         the last converged state carried {:.1} %",
        100.0 * attempted, 100.0 * converged
    )]
    NotConverged {
        /// The load fraction tried.
        attempted: f64,
        /// The last converged load fraction.
        converged: f64,
        /// |R| / |f_ext| at the end.
        residual: f64,
    },
    /// The tangent stiffness lost positive definiteness at the smallest step allowed.
    #[error(
        "the tangent stiffness is not positive definite at {:.1} % of the load (the tissue buckles, or the \
         load step is too large); the last converged state carried {:.1} %",
        100.0 * attempted, 100.0 * converged
    )]
    Unstable {
        /// The load fraction tried.
        attempted: f64,
        /// The last converged load fraction.
        converged: f64,
    },
    /// The problem itself is not solvable (supports, materials, factorisation).
    #[error(transparent)]
    Fem(#[from] FemError),
}

/// The tangent system at a state: the elements' tangents, then each loaded face's (or
/// edge's) symmetrised load stiffness, as elements of one [`ElementSystem`] for the assembly.
pub(crate) struct TangentSystem<'a, M: Domain + ?Sized> {
    pub(crate) problem: &'a Discrete<'a, M>,
    pub(crate) state: &'a [f64],
    /// (face index, pressure) of every loaded face.
    pub(crate) loaded: &'a [(usize, f64)],
}

/// The mixed form's pressure unknowns ([`crate::small_strain::mixed::pressure_dofs`], the linear mixed
/// form's numbering) and each region's Lame lambda.
pub(crate) struct MixedPart {
    pub(crate) pressures: PressureNumbering,
    pub(crate) lambda_pa: Vec<f64>,
    /// The pressure equations' weight in the residual norm, 1/m: lambda over a typical
    /// element size turns their m^3 into newtons.
    pub(crate) weight: f64,
}

/// The discrete problem: the tissue, its free displacement unknowns, and in the mixed form
/// its pressures. The state is `components()` displacements per node, then the pressures;
/// the unknowns are the free displacements, then the pressures.
pub(crate) struct Discrete<'a, M: Domain + ?Sized> {
    pub(crate) tissue: &'a LargeStrainTissue<'a, M>,
    pub(crate) dofs: Dofs,
    pub(crate) mixed: Option<MixedPart>,
}

impl<'a, M: Domain + ?Sized> Discrete<'a, M> {
    pub(crate) fn new(tissue: &'a LargeStrainTissue<'a, M>) -> Result<Self, FemError> {
        let mesh = tissue.mesh;
        let dofs = mesh.number_dofs(&tissue.supports)?;
        let small: Vec<crate::material::Material> =
            tissue.materials.iter().map(|m| m.small_strain()).collect();
        let mixed = if tissue.formulation.is_mixed(&small) {
            crate::small_strain::mixed::check_mixed_materials(&small)?;
            // A typical element size for the norm's weight: the cube root of the mean element
            // volume (of revolution, in axisymmetry; any consistent length serves).
            let size = (mesh.volume_m3() / mesh.element_count().max(1) as f64).cbrt();
            let lambda_pa: Vec<f64> = small.iter().map(|m| m.lambda()).collect();
            let largest = lambda_pa.iter().fold(0.0f64, |a, b| a.max(*b));
            Some(MixedPart {
                pressures: mesh.pressure_dofs(&small),
                lambda_pa,
                weight: largest / size,
            })
        } else {
            None
        };
        Ok(Discrete {
            tissue,
            dofs,
            mixed,
        })
    }

    /// The factorisation of the tangent's symmetric part: L D L^T for the mixed form's
    /// saddle point, L L^T otherwise.
    pub(crate) fn method(&self) -> Method {
        if self.mixed.is_some() {
            Method::Ldlt
        } else {
            Method::Llt
        }
    }

    /// Unknowns: free displacements, then pressures.
    pub(crate) fn unknowns(&self) -> usize {
        self.dofs.free + self.mixed.as_ref().map_or(0, |m| m.pressures.count)
    }

    /// Nodal unknowns: `components()` per node.
    pub(crate) fn nodal_len(&self) -> usize {
        self.tissue.mesh.components() * self.tissue.mesh.node_count()
    }

    /// The state's length: the nodal unknowns, then the pressures.
    pub(crate) fn state_len(&self) -> usize {
        self.nodal_len() + self.mixed.as_ref().map_or(0, |m| m.pressures.count)
    }

    /// The free unknowns of `nodes` (`None`: held by a support).
    pub(crate) fn free_indices(&self, nodes: &[usize]) -> Vec<Option<usize>> {
        let c = self.tissue.mesh.components();
        (nodes.iter())
            .flat_map(|&n| (0..c).map(move |i| self.dofs.map[c * n + i]))
            .collect()
    }

    /// Element `e`'s unknowns (`None`: held by a support): its nodal displacements, then in
    /// the mixed form its corner pressures.
    pub(crate) fn element_unknowns(&self, e: usize) -> Vec<Option<usize>> {
        let mut idx = self.free_indices(self.tissue.mesh.element_nodes(e));
        if let Some(m) = &self.mixed {
            idx.extend(m.pressures.of(e).iter().map(|&p| Some(self.dofs.free + p)));
        }
        idx
    }

    /// Element `e`'s residual and (if asked) tangent over [`Discrete::element_unknowns`] at
    /// the state.
    pub(crate) fn element(
        &self,
        e: usize,
        state: &[f64],
        with_tangent: bool,
    ) -> crate::finite_strain::domain::ElementResponse {
        let mesh = self.tissue.mesh;
        let region = mesh.region(e);
        let material = self.tissue.materials[region].as_ref();
        let corners = self.corners(e, state);
        let mixed = corners.as_ref().map(|(p, l)| (p.as_slice(), *l));
        mesh.element_response(e, state, mixed, material, with_tangent)
    }

    /// [`Discrete::element`] at each of `states`, the element's geometry computed once
    /// ([`Domain::element_responses`]).
    pub(crate) fn element_at(
        &self,
        e: usize,
        states: &[&[f64]],
        with_tangent: bool,
    ) -> Vec<crate::finite_strain::domain::ElementResponse> {
        let mesh = self.tissue.mesh;
        let material = self.tissue.materials[mesh.region(e)].as_ref();
        let corners: Vec<_> = states.iter().map(|s| self.corners(e, s)).collect();
        let inputs: Vec<crate::finite_strain::domain::ElementState> = (states.iter().zip(&corners))
            .map(|(s, c)| (*s, c.as_ref().map(|(p, l)| (p.as_slice(), *l))))
            .collect();
        mesh.element_responses(e, &inputs, material, with_tangent)
    }

    /// Element `e`'s corner pressures in `state` and its region's lambda (mixed form only).
    fn corners(&self, e: usize, state: &[f64]) -> Option<(Vec<f64>, f64)> {
        let base = self.nodal_len();
        let region = self.tissue.mesh.region(e);
        self.mixed.as_ref().map(|m| {
            let p = m.pressures.of(e).iter().map(|&k| state[base + k]).collect();
            (p, m.lambda_pa[region])
        })
    }

    /// The residual norm: displacement rows in N, pressure rows weighted into N.
    fn norm(&self, r: &[f64]) -> f64 {
        let free = self.dofs.free;
        let w = self.mixed.as_ref().map_or(0.0, |m| m.weight);
        let (u, p) = r.split_at(free.min(r.len()));
        (norm(u).powi(2) + (w * norm(p)).powi(2)).sqrt()
    }

    /// state + alpha d, d over the unknowns.
    pub(crate) fn expand(&self, d: &[f64], alpha: f64, state: &[f64]) -> Vec<f64> {
        let mut out = state.to_vec();
        for (g, f) in self.dofs.map.iter().enumerate() {
            if let Some(f) = f {
                out[g] += alpha * d[*f];
            }
        }
        let base = self.nodal_len();
        for (k, dk) in d[self.dofs.free..].iter().enumerate() {
            out[base + k] += alpha * dk;
        }
        out
    }
}

impl<M: Domain + ?Sized> Topology for TangentSystem<'_, M> {
    fn node_count(&self) -> usize {
        self.problem.tissue.mesh.node_count()
    }
    fn element_count(&self) -> usize {
        self.problem.tissue.mesh.element_count() + self.loaded.len()
    }
    fn element_nodes(&self, e: usize) -> &[usize] {
        let mesh = self.problem.tissue.mesh;
        let elements = mesh.element_count();
        if e < elements {
            mesh.element_nodes(e)
        } else {
            mesh.boundary_nodes(self.loaded[e - elements].0)
        }
    }
    fn mid_edges(&self) -> &[(usize, usize)] {
        self.problem.tissue.mesh.mid_edges()
    }
    fn components(&self) -> usize {
        self.problem.tissue.mesh.components()
    }
}

impl<M: Domain + ?Sized> ElementSystem for TangentSystem<'_, M> {
    fn dofs(&self) -> &Dofs {
        &self.problem.dofs
    }
    fn extra_unknowns(&self) -> usize {
        self.problem.mixed.as_ref().map_or(0, |m| m.pressures.count)
    }
    fn extra_unknowns_at(&self, n: usize) -> &[usize] {
        self.problem
            .mixed
            .as_ref()
            .and_then(|m| m.pressures.at_vertex.get(n))
            .map_or(&[], |p| p.as_slice())
    }
    fn element_matrix(&self, e: usize) -> (Vec<Option<usize>>, Vec<f64>) {
        let mesh = self.problem.tissue.mesh;
        let elements = mesh.element_count();
        if e < elements {
            // The residual pass checked every element at this state, so none inverts.
            let tangent = (self.problem.element(e, self.state, true))
                .unwrap_or_else(|_| unreachable!("checked by the residual pass"))
                .tangent;
            return (self.problem.element_unknowns(e), tangent);
        }
        let (piece, p) = self.loaded[e - elements];
        let k = mesh.boundary_stiffness(piece, self.state);
        let n = mesh.components() * mesh.boundary_nodes(piece).len();
        // The symmetric part; the rest is GMRES's (module docs).
        let sym: Vec<f64> = (0..n * n)
            .map(|rc| 0.5 * p * (k[rc] + k[(rc % n) * n + rc / n]))
            .collect();
        (self.problem.free_indices(mesh.boundary_nodes(piece)), sym)
    }
    fn footprint_vectors(&self) -> Vec<Vec<f64>> {
        Vec::new()
    }
    fn formulation(&self) -> crate::assembly::Formulation {
        if self.problem.mixed.is_some() {
            crate::assembly::Formulation::Mixed
        } else {
            crate::assembly::Formulation::Displacement
        }
    }
}

/// The residual R over the free unknowns at the state `u`, and |f_ext|; the first element
/// that inverts if one does.
fn residual<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    u: &[f64],
    loaded: &[(usize, f64)],
) -> Result<(Vec<f64>, f64), (usize, Inversion)> {
    let (mesh, dofs) = (problem.tissue.mesh, &problem.dofs);
    let forces: Vec<Vec<f64>> = (0..mesh.element_count())
        .into_par_iter()
        .map(|e| {
            (problem.element(e, u, false))
                .map(|f| f.residual)
                .map_err(|inv| (e, inv))
        })
        .collect::<Result<_, _>>()?;
    let mut r = vec![0.0; problem.unknowns()];
    for (e, f) in forces.iter().enumerate() {
        for (d, fi) in problem.element_unknowns(e).into_iter().zip(f) {
            if let Some(d) = d {
                r[d] += fi;
            }
        }
    }
    let mut external = vec![0.0; dofs.free];
    for &(piece, p) in loaded {
        let b = mesh.boundary_load(piece, u);
        for (d, bi) in problem
            .free_indices(mesh.boundary_nodes(piece))
            .into_iter()
            .zip(&b)
        {
            if let Some(d) = d {
                external[d] -= p * bi;
            }
        }
    }
    for (ri, fi) in r.iter_mut().zip(&external) {
        *ri -= fi;
    }
    Ok((r, norm(&external)))
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// y += K_T x over the free unknowns with the full (unsymmetric) load stiffness: the
/// symmetric lower-stored matrix `k_sym` plus the load stiffness's antisymmetric part.
fn full_tangent_product<M: Domain + ?Sized>(
    k_sym: &faer::sparse::SparseColMat<usize, f64>,
    problem: &Discrete<M>,
    u: &[f64],
    loaded: &[(usize, f64)],
    x: &[f64],
) -> Vec<f64> {
    let mesh = problem.tissue.mesh;
    let mut y = vec![0.0; x.len()];
    let (cp, ri, v) = (
        k_sym.symbolic().col_ptr(),
        k_sym.symbolic().row_idx(),
        k_sym.val(),
    );
    for c in 0..x.len() {
        for idx in cp[c]..cp[c + 1] {
            let r = ri[idx];
            y[r] += v[idx] * x[c];
            if r != c {
                y[c] += v[idx] * x[r];
            }
        }
    }
    for &(piece, p) in loaded {
        let k = mesh.boundary_stiffness(piece, u);
        let idx = problem.free_indices(mesh.boundary_nodes(piece));
        let n = idx.len();
        for a in 0..n {
            let Some(ra) = idx[a] else { continue };
            for b in 0..n {
                let Some(cb) = idx[b] else { continue };
                // The antisymmetric part p (k - k^T) / 2.
                y[ra] += 0.5 * p * (k[a * n + b] - k[b * n + a]) * x[cb];
            }
        }
    }
    y
}

/// Solve K_T d = rhs by GMRES, right-preconditioned by the factorisation of K_T's symmetric
/// part M: GMRES on K_T M^-1 y = rhs, d = M^-1 y. K_T M^-1 is the identity plus the load
/// stiffness's antisymmetric part through M^-1, so a few iterations reach rounding where that
/// part is small; where it is not (one band bulging its free edges at tens of kPa) plain
/// iterative refinement, x += M^-1 (rhs - K_T x), stalls or diverges, and Newton falls to a
/// linear rate, while GMRES still converges. Also returns whether it reached 1e-13 of |rhs|.
fn refined_solve(
    fact: &Factor,
    product: impl Fn(&[f64]) -> Vec<f64>,
    rhs: &[f64],
) -> (Vec<f64>, bool) {
    let n = rhs.len();
    let precondition = |b: &[f64]| {
        let mut m = Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
        fact.solve_approx(&mut m);
        (0..n).map(|i| m[(i, 0)]).collect::<Vec<f64>>()
    };
    let scale = norm(rhs);
    let mut x = vec![0.0; n];
    if scale == 0.0 {
        return (x, true);
    }
    const KRYLOV: usize = 30;
    let mut converged = false;
    for _restart in 0..4 {
        let kx = product(&x);
        let r: Vec<f64> = rhs.iter().zip(&kx).map(|(b, k)| b - k).collect();
        let beta = norm(&r);
        if beta <= 1e-13 * scale {
            converged = true;
            break;
        }
        // Arnoldi with modified Gram-Schmidt; Givens rotations keep the least-squares problem
        // triangular, so its residual is known at every step.
        let mut v: Vec<Vec<f64>> = vec![r.iter().map(|ri| ri / beta).collect()];
        let mut z: Vec<Vec<f64>> = Vec::new();
        let mut h = vec![vec![0.0; KRYLOV]; KRYLOV + 1];
        let (mut cs, mut sn) = (vec![0.0; KRYLOV], vec![0.0; KRYLOV]);
        let mut g = vec![0.0; KRYLOV + 1];
        g[0] = beta;
        let mut k_used = 0;
        for k in 0..KRYLOV {
            let zk = precondition(&v[k]);
            let mut w = product(&zk);
            z.push(zk);
            for (i, vi) in v.iter().enumerate() {
                let hik: f64 = w.iter().zip(vi).map(|(a, b)| a * b).sum();
                h[i][k] = hik;
                for (wj, vj) in w.iter_mut().zip(vi) {
                    *wj -= hik * vj;
                }
            }
            let hn = norm(&w);
            h[k + 1][k] = hn;
            for i in 0..k {
                let t = cs[i] * h[i][k] + sn[i] * h[i + 1][k];
                h[i + 1][k] = -sn[i] * h[i][k] + cs[i] * h[i + 1][k];
                h[i][k] = t;
            }
            let d = (h[k][k] * h[k][k] + h[k + 1][k] * h[k + 1][k]).sqrt();
            (cs[k], sn[k]) = if d == 0.0 {
                (1.0, 0.0)
            } else {
                (h[k][k] / d, h[k + 1][k] / d)
            };
            h[k][k] = d;
            h[k + 1][k] = 0.0;
            g[k + 1] = -sn[k] * g[k];
            g[k] *= cs[k];
            k_used = k + 1;
            if g[k + 1].abs() <= 1e-13 * scale || hn == 0.0 {
                break;
            }
            v.push(w.iter().map(|wi| wi / hn).collect());
        }
        // y from the triangular system, then x += Z y.
        let mut y = vec![0.0; k_used];
        for i in (0..k_used).rev() {
            let s: f64 = (i + 1..k_used).map(|j| h[i][j] * y[j]).sum();
            y[i] = (g[i] - s) / h[i][i];
        }
        for (yi, zi) in y.iter().zip(&z) {
            for (xj, zj) in x.iter_mut().zip(zi) {
                *xj += yi * zj;
            }
        }
        if g[k_used].abs() <= 1e-13 * scale {
            converged = true;
            break;
        }
    }
    (x, converged)
}

/// Strain and stress at the nodes of a deformed tissue, each the mean over the elements that
/// share the node of the element's own value there. Voigt order xx, yy, zz, yz, xz, xy; the
/// strain's shear entries are tensor components (E_yz, not 2 E_yz).
#[derive(Debug, Clone, PartialEq)]
pub struct NodalFields {
    /// Green-Lagrange strain E = (F^T F - I) / 2, in the reference frame.
    pub green_lagrange: Vec<[f64; 6]>,
    /// Cauchy stress, Pa, in the deformed frame.
    pub cauchy_pa: Vec<[f64; 6]>,
    /// The principal Green-Lagrange strain of largest magnitude (with its sign) over the nodes
    /// of every element (not averaged), and the element it is in.
    pub peak_principal_strain: (f64, usize),
}

/// The nodal strain and stress of the tissue in the state `solution` ([`solve`]'s), with the
/// element that inverts located, as [`solve`] does. An axisymmetric section's tensors are
/// given in the x-z plane (x = r, y = theta, z = z).
///
/// The Cauchy stress is `sigma = J^-1 (dPi/dF) F^T`: from the law alone in the displacement
/// form; in the mixed form with the solved pressure field in place of the law's volumetric
/// stress ([`crate::finite_strain::tet::mixed_point`]), as the linear mixed form takes its stresses from
/// its pressures: near incompressibility lambda g(J) is lambda times a small, noisy volume
/// change, while the pressure unknowns carry the converged value.
pub fn nodal_fields<M: Domain + ?Sized>(
    tissue: &LargeStrainTissue<M>,
    solution: &LoadSolution,
) -> Result<NodalFields, LoadError> {
    let mesh = tissue.mesh;
    let u_m = &solution.u_m;
    let problem = Discrete::new(tissue)?;
    // Each local node's weights over the corners: its own corner, or the two of its edge.
    let corners = |e: usize| mesh.element_nodes(e).len() - mesh.mid_edges().len();
    let pressure_at = |e: usize, a: usize| -> Option<(f64, f64)> {
        let m = problem.mixed.as_ref()?;
        let p = |c: usize| solution.pressures_pa[m.pressures.of(e)[c]];
        let value = if a < corners(e) {
            p(a)
        } else {
            let (c0, c1) = mesh.mid_edges()[a - corners(e)];
            0.5 * (p(c0) + p(c1))
        };
        Some((value, m.lambda_pa[mesh.region(e)]))
    };
    let voigt = |m: &crate::finite_strain::hyperelastic::Mat3| {
        [m[0][0], m[1][1], m[2][2], m[1][2], m[0][2], m[0][1]]
    };
    // Per element, per node: (strain, stress).
    type NodeValues = Vec<([f64; 6], [f64; 6])>;
    let per_element: Vec<Result<NodeValues, LoadError>> = (0..mesh.element_count())
        .into_par_iter()
        .map(|e| {
            let material = &tissue.materials[mesh.region(e)];
            (0..mesh.element_nodes(e).len())
                .map(|a| {
                    let f = mesh.nodal_deformation_gradient(e, a, u_m);
                    let det_f = cuffsim_mesh::p2::det3(&f);
                    if !(det_f > 0.0) {
                        return Err(LoadError::Inverted {
                            element: e,
                            point: a,
                            det_f,
                            attempted: 1.0,
                            converged: 1.0,
                        });
                    }
                    let mut c = [[0.0; 3]; 3];
                    for i in 0..3 {
                        for j in 0..3 {
                            c[i][j] = 0.5
                                * ((0..3).map(|k| f[k][i] * f[k][j]).sum::<f64>()
                                    - if i == j { 1.0 } else { 0.0 });
                        }
                    }
                    let sigma = cauchy(&f, det_f, pressure_at(e, a), material.as_ref());
                    Ok((voigt(&c), voigt(&sigma)))
                })
                .collect()
        })
        .collect();
    let n = mesh.node_count();
    let (mut strain, mut stress, mut count) = (vec![[0.0; 6]; n], vec![[0.0; 6]; n], vec![0u32; n]);
    let mut peak = (0.0f64, 0);
    for (e, values) in per_element.into_iter().enumerate() {
        for (a, (eps, sigma)) in values?.into_iter().enumerate() {
            let node = mesh.element_nodes(e)[a];
            for k in 0..6 {
                strain[node][k] += eps[k];
                stress[node][k] += sigma[k];
            }
            count[node] += 1;
            // principal_strains takes engineering shears.
            let engineering = [
                eps[0],
                eps[1],
                eps[2],
                2.0 * eps[3],
                2.0 * eps[4],
                2.0 * eps[5],
            ];
            for principal in crate::small_strain::strain::principal_strains(&engineering) {
                if principal.abs() > peak.0.abs() {
                    peak = (principal, e);
                }
            }
        }
    }
    for node in 0..n {
        let w = 1.0 / f64::from(count[node].max(1));
        for k in 0..6 {
            strain[node][k] *= w;
            stress[node][k] *= w;
        }
    }
    Ok(NodalFields {
        green_lagrange: strain,
        cauchy_pa: stress,
        peak_principal_strain: peak,
    })
}

/// The Cauchy stress at deformation `f` (det F = `det_f` > 0), Pa: `J^-1 (dPi/dF) F^T` from
/// the law alone, or with `mixed` = (the mixed form's pressure there, the region's Lame
/// lambda) that pressure in place of the law's volumetric stress ([`nodal_fields`]).
fn cauchy(
    f: &crate::finite_strain::hyperelastic::Mat3,
    det_f: f64,
    mixed: Option<(f64, f64)>,
    material: &dyn HyperelasticMaterial,
) -> crate::finite_strain::hyperelastic::Mat3 {
    match mixed {
        None => material.cauchy(f),
        Some((p, lambda)) => {
            let s = crate::finite_strain::tet::mixed_point(f, p, material, lambda, false).stress;
            std::array::from_fn(|i| {
                std::array::from_fn(|j| (0..3).map(|k| s[i][k] * f[j][k]).sum::<f64>() / det_f)
            })
        }
    }
}

/// The Cauchy stress (Voigt xx, yy, zz, yz, xz, xy, Pa, Cartesian at the point) at the located
/// reference point `at` of a deformed tissue, from its element's nodal displacements
/// `element_u` and, in the mixed form, its corner pressures `corner_pa` with the region's
/// Lame lambda. An axisymmetric section's stress is turned from its x-z plane to the point's
/// angle. Err: det F there (the element inverts at the point).
pub fn cauchy_at_point<M: Domain + ?Sized>(
    mesh: &M,
    material: &dyn HyperelasticMaterial,
    at: &crate::finite_strain::domain::PointInElement,
    element_u: &[f64],
    corner_pa: Option<(&[f64], f64)>,
) -> Result<[f64; 6], f64> {
    let f = mesh.point_deformation_gradient(at, element_u);
    let mixed = corner_pa.map(|(p, lambda)| {
        let value = (p.iter().zip(at.corner_weights)).map(|(p, w)| w * p).sum();
        (value, lambda)
    });
    cauchy_turned(&f, mixed, material, at.angle_rad)
}

/// The Cauchy stress at deformation gradient `f` (an element's frame) with the mixed form's
/// (pressure, lambda) there, turned by `angle_rad` about z ([`cauchy_at_point`]), Voigt, Pa.
/// Err: det F.
pub fn cauchy_turned(
    f: &crate::finite_strain::hyperelastic::Mat3,
    mixed: Option<(f64, f64)>,
    material: &dyn HyperelasticMaterial,
    angle_rad: f64,
) -> Result<[f64; 6], f64> {
    let det_f = cuffsim_mesh::p2::det3(f);
    if !(det_f > 0.0) {
        return Err(det_f);
    }
    let s = cauchy(f, det_f, mixed, material);
    // sigma' = R sigma R^T, R the rotation by the point's angle about z.
    let (sin, cos) = angle_rad.sin_cos();
    let r = [[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]];
    let t: crate::finite_strain::hyperelastic::Mat3 = if angle_rad == 0.0 {
        s
    } else {
        std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                (0..3)
                    .map(|k| (0..3).map(|l| r[i][k] * s[k][l] * r[j][l]).sum::<f64>())
                    .sum()
            })
        })
    };
    Ok([t[0][0], t[1][1], t[2][2], t[1][2], t[0][2], t[0][1]])
}

/// The Cauchy stress at reference point `p` of the tissue in the state `solution`
/// ([`solve`]'s or a reduced model's), Voigt, Pa ([`cauchy_at_point`]); None outside the
/// tissue.
pub fn stress_at<M: Domain + ?Sized>(
    tissue: &LargeStrainTissue<M>,
    solution: &LoadSolution,
    p: [f64; 3],
) -> Result<Option<[f64; 6]>, LoadError> {
    let mesh = tissue.mesh;
    let Some(at) = mesh.locate(p) else {
        return Ok(None);
    };
    let problem = Discrete::new(tissue)?;
    let e = at.element;
    let c = mesh.components();
    let element_u: Vec<f64> = (mesh.element_nodes(e).iter())
        .flat_map(|&n| (0..c).map(move |i| solution.u_m[c * n + i]))
        .collect();
    let corners: Option<(Vec<f64>, f64)> = problem.mixed.as_ref().map(|m| {
        let p = m.pressures.of(e).iter().map(|&k| solution.pressures_pa[k]);
        (p.collect(), m.lambda_pa[mesh.region(e)])
    });
    let material = tissue.materials[mesh.region(e)].as_ref();
    cauchy_at_point(
        mesh,
        material,
        &at,
        &element_u,
        corners.as_ref().map(|(p, l)| (p.as_slice(), *l)),
    )
    .map(Some)
    .map_err(|det_f| LoadError::Inverted {
        element: e,
        point: 0,
        det_f,
        attempted: 1.0,
        converged: 1.0,
    })
}

/// The linear response to `pressures_pa` in the same discretisation: the footprint volumes
/// C p of the linear material each law reduces to (the tangent at rest, without the load
/// stiffness; the mixed form where [`solve`] takes it), m^3. One more factorisation of the
/// tangent's size; what the large-strain volumes compare against.
pub fn linear_volumes<M: Domain + ?Sized>(
    tissue: &LargeStrainTissue<M>,
    pressures_pa: &[f64],
    precision: Precision,
) -> Result<Vec<f64>, LoadError> {
    let mesh = tissue.mesh;
    let problem = Discrete::new(tissue)?;
    let rest = vec![0.0; problem.state_len()];
    let system = TangentSystem {
        problem: &problem,
        state: &rest,
        loaded: &[],
    };
    let k = assemble_system(&system)?;
    let fill = problem_fill(&problem)?;
    // The load at rest, -sum_j p_j b_j(X), over the free displacements.
    let b = mesh.footprint_vectors();
    let mut rhs = vec![0.0; problem.unknowns()];
    for (bj, p) in b.iter().zip(pressures_pa) {
        for (g, f) in problem.dofs.map.iter().enumerate() {
            if let Some(f) = f {
                rhs[*f] -= p * bj[g];
            }
        }
    }
    let mut m = Mat::<f64>::from_fn(rhs.len(), 1, |i, _| rhs[i]);
    DoubleAnswers::new(&k, &fill, Par::rayon(0), problem.method(), precision)?
        .solve_in_place(&mut m)?;
    let d: Vec<f64> = (0..rhs.len()).map(|i| m[(i, 0)]).collect();
    let u = problem.expand(&d, 1.0, &rest);
    // The linear footprint volume -b_j . u (docs/model.md section 5).
    Ok(b.iter()
        .map(|bj| -bj.iter().zip(&u).map(|(a, x)| a * x).sum::<f64>())
        .collect())
}

/// The fill-reducing ordering of a problem's tangent: METIS on the corner graph, each
/// node's displacements then its pressures together (the linear solver's, `system::reduce`).
pub(crate) fn problem_fill<M: Domain + ?Sized>(
    problem: &Discrete<M>,
) -> Result<crate::assembly::Fill, FemError> {
    let mesh = problem.tissue.mesh;
    let elements: Vec<Vec<usize>> = (0..mesh.element_count())
        .map(|e| mesh.element_nodes(e).to_vec())
        .collect();
    let (map, free) = (&problem.dofs.map, problem.dofs.free);
    let at_vertex = problem.mixed.as_ref().map(|m| &m.pressures.at_vertex);
    let c = mesh.components();
    fill_for(
        Ordering::Metis,
        &elements,
        mesh.node_count(),
        mesh.mid_edges(),
        |n| {
            let pressures: &[usize] = at_vertex.and_then(|a| a.get(n)).map_or(&[], |p| p);
            (0..c)
                .filter_map(move |i| map[c * n + i])
                .chain(pressures.iter().map(move |&p| free + p))
        },
    )
}

/// What [`solve_observed`] reports as it goes (for a progress display).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress {
    /// A Newton iteration finished at `load_factor`: its number (1-based) and |R| / |f_ext|.
    Iteration {
        /// The load fraction being solved for.
        load_factor: f64,
        /// The iteration, 1-based.
        iteration: usize,
        /// The relative residual after it.
        residual: f64,
    },
    /// A load step converged.
    Converged {
        /// The load fraction carried now.
        load_factor: f64,
    },
    /// A load step failed and is retried at a smaller one.
    Retry {
        /// The load fraction that failed.
        load_factor: f64,
    },
}

/// Solve the static problem under `pressures_pa` (one per footprint, Pa) by load steps.
pub fn solve<M: Domain + ?Sized>(
    tissue: &LargeStrainTissue<M>,
    pressures_pa: &[f64],
    settings: &NewtonSettings,
) -> Result<LoadSolution, LoadError> {
    solve_observed(tissue, pressures_pa, settings, &mut |_| {})
}

/// [`solve`], reporting each Newton iteration and load step to `observe`.
pub fn solve_observed<M: Domain + ?Sized>(
    tissue: &LargeStrainTissue<M>,
    pressures_pa: &[f64],
    settings: &NewtonSettings,
    observe: &mut dyn FnMut(Progress),
) -> Result<LoadSolution, LoadError> {
    solve_between(tissue, None, pressures_pa, settings, observe)
}

/// The state Newton's method starts from, and the pressures it holds, Pa: `start`'s, or rest
/// under `zero`.
fn starting_state<'a, M: Domain + ?Sized>(
    problem: &Discrete<M>,
    start: Option<(&LoadSolution, &'a [f64])>,
    zero: &'a [f64],
) -> Result<(Vec<f64>, &'a [f64]), LoadError> {
    let mut u = vec![0.0; problem.state_len()];
    let Some((solution, p)) = start else {
        return Ok((u, zero));
    };
    if solution.u_m.len() + solution.pressures_pa.len() != u.len() {
        return Err(FemError::Solver("the start state is of another problem".into()).into());
    }
    u[..solution.u_m.len()].copy_from_slice(&solution.u_m);
    u[solution.u_m.len()..].copy_from_slice(&solution.pressures_pa);
    Ok((u, p))
}

/// [`solve_observed`] from the equilibrium `start` (its solution and its pressures, Pa) in
/// place of the undeformed state: the load steps go from `start`'s pressures to
/// `pressures_pa` (a load factor t is the load `p_start + t (p - p_start)`). A full-order
/// tissue that follows a cycle starts each solve from the last one (`cuffsim_direct::
/// large_strain`).
pub fn solve_between<M: Domain + ?Sized>(
    tissue: &LargeStrainTissue<M>,
    start: Option<(&LoadSolution, &[f64])>,
    pressures_pa: &[f64],
    settings: &NewtonSettings,
    observe: &mut dyn FnMut(Progress),
) -> Result<LoadSolution, LoadError> {
    let mesh = tissue.mesh;
    if pressures_pa.len() != mesh.footprints()
        || start.is_some_and(|(_, p)| p.len() != pressures_pa.len())
    {
        return Err(FemError::Solver(format!(
            "{} pressures for {} footprints",
            pressures_pa.len(),
            mesh.footprints()
        ))
        .into());
    }
    if tissue.materials.len() < mesh.regions().max(1) {
        return Err(FemError::Material("a region has no material".into()).into());
    }
    let problem = Discrete::new(tissue)?;
    let fill = problem_fill(&problem)?;
    let zero = vec![0.0; pressures_pa.len()];
    let (mut u, from_pa) = starting_state(&problem, start, &zero)?;
    if pressures_pa.iter().all(|p| *p == 0.0) {
        // Unloaded, the tissue is at rest (Newton's relative test has no load to measure by).
        let pressures_pa = u.split_off(problem.nodal_len());
        return Ok(LoadSolution {
            u_m: u,
            pressures_pa,
            steps: vec![StepReport {
                load_factor: 1.0,
                residuals: vec![0.0],
                volumes_m3: vec![0.0; mesh.footprints()],
            }],
            factor_precision: None,
        });
    }
    let mut fact: Option<Factor> = None;
    let mut steps = Vec::new();
    let (mut done, mut step) = (0.0f64, 1.0 / settings.steps.max(1) as f64);
    while done < 1.0 {
        // Snapped to the full load where rounding leaves a sliver (three steps of 1/3).
        let target = if done + step > 1.0 - 1e-9 * step {
            1.0
        } else {
            done + step
        };
        // From rest, `0 + t (p - 0)` is `p t` to the bit.
        let scaled: Vec<f64> = (pressures_pa.iter().zip(from_pa))
            .map(|(p, p0)| p0 + (p - p0) * target)
            .collect();
        let loaded = mesh.loaded(&scaled);
        let mut iteration = |iteration, residual| {
            observe(Progress::Iteration {
                load_factor: target,
                iteration,
                residual,
            })
        };
        match newton(
            &problem,
            &fill,
            &mut fact,
            &u,
            &loaded,
            settings,
            &mut iteration,
        ) {
            Ok((u_new, residuals)) => {
                observe(Progress::Converged {
                    load_factor: target,
                });
                u = u_new;
                done = target;
                steps.push(StepReport {
                    load_factor: target,
                    residuals,
                    volumes_m3: mesh.footprint_volumes(&u),
                });
                // After a split step, grow back to the requested step (never beyond: the
                // requested steps are the rows of a load curve).
                step = (2.0 * step).min(1.0 / settings.steps.max(1) as f64);
            }
            Err(failure) => {
                observe(Progress::Retry {
                    load_factor: target,
                });
                step *= 0.5;
                if step < settings.min_step {
                    return Err(failure.at(target, done));
                }
            }
        }
    }
    let pressures_pa = u.split_off(problem.nodal_len());
    Ok(LoadSolution {
        u_m: u,
        pressures_pa,
        steps,
        factor_precision: fact.map(|f| f.precision()),
    })
}

/// Why one load step failed (the caller retries with a smaller one).
enum Failure {
    Inverted(usize, Inversion),
    Stalled(f64),
    Indefinite,
    Fem(FemError),
}

impl Failure {
    /// The error of a solve that failed this way at load factor `attempted`, the last
    /// converged one being `converged`.
    fn at(self, attempted: f64, converged: f64) -> LoadError {
        match self {
            Failure::Inverted(element, inv) => LoadError::Inverted {
                element,
                point: inv.point,
                det_f: inv.det_f,
                attempted,
                converged,
            },
            Failure::Stalled(residual) => LoadError::NotConverged {
                attempted,
                converged,
                residual,
            },
            Failure::Indefinite => LoadError::Unstable {
                attempted,
                converged,
            },
            Failure::Fem(e) => LoadError::Fem(e),
        }
    }
}

/// Newton's method for one load level from `u0`, with a backtracking line search on |R|.
/// Returns the converged displacement and the relative residuals.
fn newton<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    fill: &crate::assembly::Fill,
    fact: &mut Option<Factor>,
    u0: &[f64],
    loaded: &[(usize, f64)],
    settings: &NewtonSettings,
    observe: &mut dyn FnMut(usize, f64),
) -> Result<(Vec<f64>, Vec<f64>), Failure> {
    let mut u = u0.to_vec();
    let (mut r, f_ext) = residual(problem, &u, loaded).map_err(|(e, i)| Failure::Inverted(e, i))?;
    let scale = f_ext.max(f64::MIN_POSITIVE);
    let norm = |r: &[f64]| problem.norm(r);
    let mut residuals = vec![norm(&r) / scale];
    let method = problem.method();
    for _ in 0..settings.max_iterations {
        let system = TangentSystem {
            problem,
            state: &u,
            loaded,
        };
        let k = assemble_system(&system).map_err(Failure::Fem)?;
        // A tangent that is not positive definite fails the step (a buckling tissue, or a step
        // too large); the caller retries a smaller one.
        let indefinite = |e: FemError| match e {
            FemError::NotPositiveDefinite(_) => Failure::Indefinite,
            other => Failure::Fem(other),
        };
        let mut f = match fact.take() {
            Some(f) => f.refactor(&k).map_err(indefinite)?,
            None => Factor::new(&k, fill, Par::rayon(0), method, settings.precision)
                .map_err(indefinite)?,
        };
        let minus_r: Vec<f64> = r.iter().map(|v| -v).collect();
        let product = |x: &[f64]| full_tangent_product(&k, problem, &u, loaded, x);
        let (mut d, converged) = refined_solve(&f, product, &minus_r);
        if !converged && f.precision() == Precision::Mixed {
            // The f32 preconditioner is too coarse for this tangent: f64 from here on.
            f = f.to_double(&k).map_err(indefinite)?;
            d = refined_solve(&f, product, &minus_r).0;
        }
        *fact = Some(f);
        // Backtracking: the full step unless it inverts an element or raises |R|; halved
        // at most six times. A step none of whose trials is better fails, as an inversion if
        // one of them inverted an element.
        let (mut alpha, mut accepted, mut inverted) = (1.0, None, None);
        for _ in 0..7 {
            let trial: Vec<f64> = problem.expand(&d, alpha, &u);
            match residual(problem, &trial, loaded) {
                Ok((rt, _)) if norm(&rt) < norm(&r) => {
                    accepted = Some((trial, rt));
                    break;
                }
                Err(located) => inverted = inverted.or(Some(located)),
                Ok(_) => {}
            }
            alpha *= 0.5;
        }
        let Some((u_new, r_new)) = accepted else {
            // No trial beats a residual already within the tolerance: it is rounding (a
            // start at or next to the solution, as the full-order tissue's warm starts are).
            if inverted.is_none() && norm(&r) / scale <= settings.tolerance {
                return Ok((u, residuals));
            }
            return Err(match inverted {
                Some((e, inv)) => Failure::Inverted(e, inv),
                None => Failure::Stalled(norm(&r) / scale),
            });
        };
        let du = alpha * crate::finite_strain::newton::norm(&d[..problem.dofs.free]);
        u = u_new;
        r = r_new;
        residuals.push(norm(&r) / scale);
        observe(residuals.len() - 1, norm(&r) / scale);
        let u_norm =
            crate::finite_strain::newton::norm(&u[..problem.nodal_len()]).max(f64::MIN_POSITIVE);
        let (before, now) = (
            residuals[residuals.len() - 2],
            residuals[residuals.len() - 1],
        );
        // Converged: the residual is small and the update with it; or the residual has
        // stopped falling below 1e-6 of the load, which is rounding: the stresses carry the
        // rounding of their O(mu) terms, eps mu, which a load p << mu cannot beat (a 1e-6
        // strain leaves a floor near 1e-9).
        if (now <= settings.tolerance && du <= settings.tolerance.sqrt() * u_norm)
            || (now <= 1e-6 && now > 0.5 * before)
        {
            return Ok((u, residuals));
        }
    }
    Err(Failure::Stalled(
        residuals.last().copied().unwrap_or(f64::NAN),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::finite_strain::hyperelastic::NeoHookean;
    use cuffsim_mesh::{Bone, Footprint, LimbGeometry, mesh_limb};

    /// The residual names the element that inverts: squash one element's apex through its
    /// base and the error points at it (or at a neighbour sharing the moved nodes, which
    /// inverts with it).
    #[test]
    fn the_residual_locates_an_inverted_element() {
        let g = LimbGeometry::cylinder(
            0.05,
            0.02,
            Some(Bone {
                radius_m: 0.015,
                offset_m: [0.0, 0.0],
            }),
        );
        let mesh = mesh_limb(&g, &Footprint::tile(0.02, 1), 0.012).unwrap();
        let tissue = LargeStrainTissue {
            mesh: &mesh,
            materials: vec![std::sync::Arc::new(NeoHookean {
                mu_pa: 1e4,
                lambda_pa: 1e5,
            })],
            supports: Supports::plane_strain(),
            formulation: Formulation::Displacement,
        };
        let problem = Discrete::new(&tissue).unwrap();
        let e = mesh.tets.len() / 2;
        let t = mesh.tets[e];
        // Move corner 3 onto the far side of the plane of corners 0, 1, 2, with its edges.
        let x: Vec<[f64; 3]> = t.iter().map(|&n| mesh.nodes[n]).collect();
        let centroid: [f64; 3] = std::array::from_fn(|i| (x[0][i] + x[1][i] + x[2][i]) / 3.0);
        let mut u = vec![0.0; 3 * mesh.nodes.len()];
        for i in 0..3 {
            let through = 2.0 * (centroid[i] - x[3][i]);
            u[3 * t[3] + i] = through;
            for (k, (a, b)) in cuffsim_mesh::TET_EDGES.iter().enumerate() {
                if *a == 3 || *b == 3 {
                    u[3 * t[4 + k] + i] = 0.5 * through;
                }
            }
        }
        let Err((element, inversion)) = residual(&problem, &u, &[]) else {
            panic!("no element inverted");
        };
        assert!(inversion.det_f <= 0.0);
        let shares_the_apex = mesh.tets[element].contains(&t[3]);
        assert!(
            element == e || shares_the_apex,
            "element {element}, moved {e}"
        );
        let zero = vec![0.0; 3 * mesh.nodes.len()];
        assert!(residual(&problem, &zero, &[]).is_ok());
    }
}
