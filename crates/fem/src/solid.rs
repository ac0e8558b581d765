//! The 3D tissue problem on a [`TetMesh`]: supports, assembly, footprint loads, one sparse
//! Cholesky factorisation, and the compliance matrix of the footprints (MODEL.md section 5).

use crate::FemError;
use crate::element::{self, Material};
use crate::quadrature::tri_collapsed;
use cuffsim_mesh::{FaceKind, TetMesh};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::SparseColMat;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::{Conj, Mat, Par, Side};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// How an end face of the limb is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EndCondition {
    /// Nothing holds it.
    Free,
    /// u_z = 0: the end slides in its plane (with a bone and both ends sliding: plane strain).
    #[default]
    Sliding,
    /// u = 0.
    Clamped,
}

/// Supports of the tissue.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Supports {
    /// The bone surface is fixed (only meaningful when the mesh has a bone).
    pub bone_fixed: bool,
    /// The end at z = 0.
    pub bottom: EndCondition,
    /// The end at z = L.
    pub top: EndCondition,
}

/// The fill-reducing ordering of the Cholesky factorisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Ordering {
    /// faer's approximate minimum degree.
    Amd,
    /// METIS nested dissection (the default: far less fill on 3D meshes than AMD), of the
    /// corner graph of quadratic elements ([`node_order`]).
    #[default]
    Metis,
    /// METIS nested dissection of the whole node graph: 7 % fewer factor values and 1.5 %
    /// fewer flops than [`Ordering::Metis`] on the default phantom, for ten times the
    /// ordering time (0.7 s against 0.06 s; `cargo bench --bench fe_compliance -- --nodes`).
    MetisNodes,
}

/// The ordering as the factorisation takes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fill {
    /// faer's AMD.
    Amd,
    /// A given permutation of the unknowns, `perm[new] = old`.
    Permutation(Vec<usize>),
}

/// METIS nested dissection of a mesh's nodes, `perm[new] = old`.
///
/// With `mid_edges` empty, METIS orders the node graph (nodes sharing an element). For
/// quadratic elements, `mid_edges[i]` names the two corners (local indices) of the element's
/// node `corners + i`, where `corners = element.len() - mid_edges.len()`. Then METIS orders
/// only the corner graph (6 510 of the 46 970 nodes of the default phantom, 12x faster), and
/// every mid-edge node goes just before the earlier-ordered of its two corners.
///
/// That keeps each nested-dissection separator a separator. An edge with one corner inside a
/// subdomain and one on its separator is eliminated with the subdomain, and its elements hold
/// only nodes of the subdomain and the separator. An edge on the separator goes with the
/// separator. The price is 5-7 % more factor values than ordering the node graph, and no
/// measurable numeric time (README, "Ordering and assembly").
pub fn node_order(
    elements: &[Vec<usize>],
    nodes: usize,
    mid_edges: &[(usize, usize)],
) -> Result<Vec<usize>, FemError> {
    if mid_edges.is_empty() {
        return metis_order(elements, nodes);
    }
    let corners = |e: &[usize]| e.len().saturating_sub(mid_edges.len());
    // Compress the corner nodes to 0..nv.
    let mut vertex = vec![usize::MAX; nodes];
    let mut nv = 0;
    for e in elements {
        for &a in &e[..corners(e)] {
            if vertex[a] == usize::MAX {
                vertex[a] = nv;
                nv += 1;
            }
        }
    }
    let corner_graph: Vec<Vec<usize>> = elements
        .iter()
        .map(|e| e[..corners(e)].iter().map(|&a| vertex[a]).collect())
        .collect();
    let vertex_perm = metis_order(&corner_graph, nv)?;
    let mut position = vec![0usize; nv];
    for (new, &old) in vertex_perm.iter().enumerate() {
        position[old] = new;
    }
    // Each node's place: (the earlier corner's position, the later one's) for a mid-edge node;
    // (its own position, after all those) for a corner. The edges of a corner come just
    // before it: eliminated first, they have the lower degree (on the default phantom 0.5 %
    // fewer factor values than after it).
    let mut key = vec![(usize::MAX, 0usize); nodes];
    for e in elements {
        let c = corners(e);
        for &a in &e[..c] {
            key[a] = (position[vertex[a]], usize::MAX);
        }
        for (i, &(a, b)) in mid_edges.iter().enumerate() {
            let (pa, pb) = (position[vertex[e[a]]], position[vertex[e[b]]]);
            key[e[c + i]] = (pa.min(pb), pa.max(pb));
        }
    }
    let mut perm: Vec<usize> = (0..nodes).collect();
    // Nodes in no element (none in a valid mesh) go last, where they cost no fill.
    perm.sort_by_key(|&n| (key[n], n));
    Ok(perm)
}

/// METIS nested dissection of the graph of nodes sharing an element.
fn metis_order(elements: &[Vec<usize>], nodes: usize) -> Result<Vec<usize>, FemError> {
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    for e in elements {
        for &a in e {
            for &b in e {
                if a != b {
                    pairs.push((a as u32, b as u32));
                }
            }
        }
    }
    pairs.par_sort_unstable();
    pairs.dedup();
    let mut xadj = vec![0usize; nodes + 1];
    for &(a, _) in &pairs {
        xadj[a as usize + 1] += 1;
    }
    for i in 0..nodes {
        xadj[i + 1] += xadj[i];
    }
    let adjncy: Vec<usize> = pairs.iter().map(|&(_, b)| b as usize).collect();
    cuffsim_ordering::nested_dissection(&xadj, &adjncy)
        .map_err(|e| FemError::Solver(format!("ordering: {e}")))
}

/// The fill-reducing ordering of unknowns numbered per node: with METIS the nodes are ordered
/// ([`node_order`], on the corner graph where `mid_edges` names the mid-edge nodes) and each
/// node's unknowns (`unknowns(n)`, free ones only) follow together.
pub fn fill_for<I: Iterator<Item = usize>>(
    ordering: Ordering,
    elements: &[Vec<usize>],
    nodes: usize,
    mid_edges: &[(usize, usize)],
    unknowns: impl Fn(usize) -> I,
) -> Result<Fill, FemError> {
    Ok(match ordering {
        Ordering::Amd => Fill::Amd,
        Ordering::Metis | Ordering::MetisNodes => {
            // The whole node graph: as if the elements had no mid-edge nodes.
            let mid_edges = if ordering == Ordering::MetisNodes {
                &[][..]
            } else {
                mid_edges
            };
            let order = node_order(elements, nodes, mid_edges)?;
            Fill::Permutation(order.into_iter().flat_map(unknowns).collect())
        }
    })
}

/// The numbering of the unknowns: `map[3 n + i]` is the free index of node n's component i,
/// or `None` where a support holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct Dofs {
    /// Free index per nodal component.
    pub map: Vec<Option<usize>>,
    /// Number of free unknowns.
    pub free: usize,
}

impl Supports {
    /// The bone fixed, both ends sliding: plane strain on a cylinder.
    pub fn plane_strain() -> Supports {
        Supports {
            bone_fixed: true,
            bottom: EndCondition::Sliding,
            top: EndCondition::Sliding,
        }
    }

    /// Whether the fixed bone holds the limb (given whether the mesh has one), or the error
    /// naming the missing constraint when nothing stops a rigid-body motion.
    pub fn check(&self, mesh_has_bone: bool) -> Result<bool, FemError> {
        let bone_holds = mesh_has_bone && self.bone_fixed;
        if !bone_holds && self.bottom != EndCondition::Clamped && self.top != EndCondition::Clamped
        {
            return Err(FemError::Unconstrained(
                "without a fixed bone, free or sliding ends leave rigid-body motions of the limb unconstrained: \
                 add a bone, or clamp an end"
                    .into(),
            ));
        }
        Ok(bone_holds)
    }
}

impl Dofs {
    /// Number the unknowns not marked fixed, in order.
    pub fn from_fixed(fixed: &[bool]) -> Dofs {
        let mut free = 0;
        let map = fixed
            .iter()
            .map(|&x| {
                if x {
                    None
                } else {
                    free += 1;
                    Some(free - 1)
                }
            })
            .collect();
        Dofs { map, free }
    }
}

/// Number the free unknowns, or say which constraint is missing.
pub fn number_dofs(mesh: &TetMesh, supports: &Supports) -> Result<Dofs, FemError> {
    let bone_holds = supports.check(mesh.faces.iter().any(|f| f.kind == FaceKind::Bone))?;
    let mut fixed = vec![false; 3 * mesh.nodes.len()];
    for f in &mesh.faces {
        let comps: &[usize] = match (f.kind, supports.bottom, supports.top) {
            (FaceKind::Bone, ..) if bone_holds => &[0, 1, 2],
            (FaceKind::EndBottom, EndCondition::Sliding, _)
            | (FaceKind::EndTop, _, EndCondition::Sliding) => &[2],
            (FaceKind::EndBottom, EndCondition::Clamped, _)
            | (FaceKind::EndTop, _, EndCondition::Clamped) => &[0, 1, 2],
            _ => &[],
        };
        for &n in &f.nodes {
            for &c in comps {
                fixed[3 * n + c] = true;
            }
        }
    }
    Ok(Dofs::from_fixed(&fixed))
}

/// Assemble the lower triangle of the stiffness matrix over the free unknowns, elements in
/// parallel. `materials[r]` is the material of region r.
pub fn assemble(
    mesh: &TetMesh,
    materials: &[Material],
    dofs: &Dofs,
) -> Result<SparseColMat<usize, f64>, FemError> {
    crate::system::assemble_system(&SolidSystem {
        mesh,
        materials,
        dofs: dofs.clone(),
    })
}

/// The displacement form of the 3D tissue on 10-node tetrahedra: three unknowns per node,
/// the element stiffness of [`element::stiffness`], L L^T.
pub struct SolidSystem<'a> {
    /// The mesh.
    pub mesh: &'a TetMesh,
    /// One material per region.
    pub materials: &'a [Material],
    /// The numbering of the unknowns.
    pub dofs: Dofs,
}

impl<'a> SolidSystem<'a> {
    /// The system of `mesh` held by `supports` (the error names a missing support).
    pub fn new(
        mesh: &'a TetMesh,
        materials: &'a [Material],
        supports: &Supports,
    ) -> Result<Self, FemError> {
        check_materials(mesh, materials)?;
        Ok(SolidSystem {
            mesh,
            materials,
            dofs: number_dofs(mesh, supports)?,
        })
    }
}

impl crate::system::ElementSystem for SolidSystem<'_> {
    fn node_count(&self) -> usize {
        self.mesh.nodes.len()
    }
    fn element_count(&self) -> usize {
        self.mesh.tets.len()
    }
    fn element_nodes(&self, e: usize) -> &[usize] {
        &self.mesh.tets[e]
    }
    fn mid_edges(&self) -> &[(usize, usize)] {
        &cuffsim_mesh::TET_EDGES
    }
    fn dofs(&self) -> &Dofs {
        &self.dofs
    }
    fn components(&self) -> usize {
        3
    }
    fn element_matrix(&self, e: usize) -> (Vec<Option<usize>>, Vec<f64>) {
        let t = &self.mesh.tets[e];
        let x: [[f64; 3]; 10] = std::array::from_fn(|i| self.mesh.nodes[t[i]]);
        let k = element::stiffness(&x, &self.materials[self.mesh.regions[e] as usize]);
        let idx = (0..30)
            .map(|d| self.dofs.map[3 * t[d / 3] + d % 3])
            .collect();
        (idx, k.to_vec())
    }
    fn footprint_vectors(&self) -> Vec<Vec<f64>> {
        footprint_vectors(self.mesh)
    }
    fn formulation(&self) -> Formulation {
        Formulation::Displacement
    }
}

/// Internal nodal forces K u (full length, 3 x nodes) of a full-length displacement `u`, by an
/// element loop: at supported unknowns these are the reactions.
pub fn internal_forces(mesh: &TetMesh, materials: &[Material], u: &[f64]) -> Vec<f64> {
    let mut f = vec![0.0; u.len()];
    for (e, t) in mesh.tets.iter().enumerate() {
        let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
        let k = element::stiffness(&x, &materials[mesh.regions[e] as usize]);
        for a in 0..30 {
            let ga = 3 * t[a / 3] + a % 3;
            f[ga] += (0..30)
                .map(|b| k[a * 30 + b] * u[3 * t[b / 3] + b % 3])
                .sum::<f64>();
        }
    }
    f
}

/// `int N_a n dS` over one curved 6-node face (outward normal), per face node, m^2.
pub fn face_normal_integrals(x: &[[f64; 3]; 6]) -> [[f64; 3]; 6] {
    let rule = tri_collapsed(3);
    let mut out = [[0.0; 3]; 6];
    for (p, w) in rule.points.iter().zip(&rule.weights) {
        let (c, n) = cuffsim_mesh::p2::tri6_normal(x, p[0], p[1]);
        for a in 0..6 {
            for i in 0..3 {
                out[a][i] += w * n[a] * c[i];
            }
        }
    }
    out
}

/// The vectors b_j = int over footprint j of N^T n dS, full length 3 x nodes (MODEL.md
/// section 5: a unit pressure on footprint j is the load -b_j).
pub fn footprint_vectors(mesh: &TetMesh) -> Vec<Vec<f64>> {
    let mut b = vec![vec![0.0; 3 * mesh.nodes.len()]; mesh.footprints];
    for f in &mesh.faces {
        if let FaceKind::Skin { footprint: Some(j) } = f.kind {
            let x: [[f64; 3]; 6] = std::array::from_fn(|a| mesh.nodes[f.nodes[a]]);
            let v = face_normal_integrals(&x);
            for a in 0..6 {
                for i in 0..3 {
                    b[j][3 * f.nodes[a] + i] += v[a][i];
                }
            }
        }
    }
    b
}

/// A Cholesky factorisation of the stiffness matrix.
pub struct Factorization {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    /// LL^T (positive definite) or LDL^T (quasi-definite: the mixed formulation).
    pub method: Method,
    /// Parallelism used.
    pub par: Par,
    /// Stored values of the factor L.
    pub factor_values: usize,
    /// Flops of the numeric factorisation on the stored pattern ([`factor_flops`]).
    pub factor_flops: f64,
    /// "supernodal" or "simplicial".
    pub kind: &'static str,
    /// Symbolic analysis time, s.
    pub symbolic_s: f64,
    /// Numeric factorisation time, s.
    pub numeric_s: f64,
}

/// The kind of Cholesky factorisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// L L^T of a symmetric positive definite matrix.
    Llt,
    /// L D L^T of a symmetric quasi-definite matrix (positive block, negative block).
    Ldlt,
}

/// Factorise the lower-triangle matrix `k` (symmetric positive definite) as L L^T.
pub fn factorize(
    k: &SparseColMat<usize, f64>,
    fill: &Fill,
    par: Par,
) -> Result<Factorization, FemError> {
    factorize_with(k, fill, par, Method::Llt)
}

/// Factorise the lower-triangle matrix `k` with the given method.
pub fn factorize_with(
    k: &SparseColMat<usize, f64>,
    fill: &Fill,
    par: Par,
    method: Method,
) -> Result<Factorization, FemError> {
    factorize_relaxed(k, fill, par, method, None)
}

/// [`factorize_with`] with faer's supernode relaxation thresholds `relax` (`None`: faer's
/// defaults, which are CHOLMOD's, [(4, 1.0), (16, 0.8), (48, 0.1), (inf, 0.05)]; see faer's
/// `SymbolicSupernodalParams`). Measured against other thresholds in
/// `cargo bench --bench factor_tuning`.
pub fn factorize_relaxed(
    k: &SparseColMat<usize, f64>,
    fill: &Fill,
    par: Par,
    method: Method,
    relax: Option<&[(usize, f64)]>,
) -> Result<Factorization, FemError> {
    let t0 = Instant::now();
    let n = k.nrows();
    let inverse: Vec<usize>;
    let ord = match fill {
        Fill::Amd => SymmetricOrdering::Amd,
        Fill::Permutation(p) => {
            let mut inv = vec![0usize; n];
            for (new, &old) in p.iter().enumerate() {
                inv[old] = new;
            }
            inverse = inv;
            SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(p, &inverse, n))
        }
    };
    let mut params = CholeskySymbolicParams::default();
    if let Some(relax) = relax {
        params.supernodal_params.relax = Some(relax);
    }
    let symbolic = factorize_symbolic_cholesky(k.symbolic(), Side::Lower, ord, params)
        .map_err(|e| FemError::Solver(format!("symbolic factorisation: {e:?}")))?;
    let symbolic_s = t0.elapsed().as_secs_f64();
    let mut values = vec![0.0; symbolic.len_val()];
    let numeric_s = factorize_numeric(&symbolic, &mut values, k, par, method)?;
    let kind = match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(_) => "simplicial",
        SymbolicCholeskyRaw::Supernodal(_) => "supernodal",
    };
    Ok(Factorization {
        factor_values: values.len(),
        factor_flops: factor_flops(symbolic.raw()),
        method,
        symbolic,
        values,
        par,
        kind,
        symbolic_s,
        numeric_s,
    })
}

/// The numeric factorisation of `k` into `values` on a symbolic analysis of its pattern;
/// returns its time, s.
fn factorize_numeric(
    symbolic: &SymbolicCholesky<usize>,
    values: &mut [f64],
    k: &SparseColMat<usize, f64>,
    par: Par,
    method: Method,
) -> Result<f64, FemError> {
    let t1 = Instant::now();
    let oom = |_| FemError::Solver("out of memory for the factorisation".into());
    match method {
        Method::Llt => {
            let mut mem = MemBuffer::try_new(
                symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
            )
            .map_err(oom)?;
            symbolic
                .factorize_numeric_llt(
                    values,
                    k.as_ref(),
                    Side::Lower,
                    LltRegularization::default(),
                    par,
                    MemStack::new(&mut mem),
                    Default::default(),
                )
                .map_err(|e| {
                    FemError::NotPositiveDefinite(format!(
                        "the stiffness matrix is not positive definite ({e:?}): a rigid-body motion is unconstrained \
                         or a material is not physical"
                    ))
                })?;
        }
        Method::Ldlt => {
            let mut mem = MemBuffer::try_new(
                symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default()),
            )
            .map_err(oom)?;
            symbolic
                .factorize_numeric_ldlt(
                    values,
                    k.as_ref(),
                    Side::Lower,
                    LdltRegularization::default(),
                    par,
                    MemStack::new(&mut mem),
                    Default::default(),
                )
                .map_err(|e| {
                    FemError::NotPositiveDefinite(format!(
                        "the mixed stiffness matrix could not be factorised ({e:?}): a rigid-body motion is unconstrained \
                         or a material is not physical"
                    ))
                })?;
        }
    }
    Ok(t1.elapsed().as_secs_f64())
}

/// Flops of a Cholesky factorisation with the stored pattern `symbolic`: sum over the
/// columns of L of c_j^2, c_j the column's stored entries including the diagonal (the count
/// CHOLMOD reports as `Common->fl`). In a supernode of width w with r rows below its diagonal
/// block, its k-th column (k = 0..w) stores w - k + r entries.
pub fn factor_flops(symbolic: &SymbolicCholeskyRaw<usize>) -> f64 {
    match symbolic {
        SymbolicCholeskyRaw::Simplicial(s) => s
            .col_ptr()
            .windows(2)
            .map(|w| ((w[1] - w[0]) as f64).powi(2))
            .sum(),
        SymbolicCholeskyRaw::Supernodal(s) => {
            let (begin, end, rows) = (
                s.supernode_begin(),
                s.supernode_end(),
                s.col_ptr_for_row_idx(),
            );
            (0..s.n_supernodes())
                .map(|sn| {
                    let width = end[sn] - begin[sn];
                    let below = rows[sn + 1] - rows[sn];
                    (0..width)
                        .map(|k| ((width - k + below) as f64).powi(2))
                        .sum::<f64>()
                })
                .sum()
        }
    }
}

impl Factorization {
    /// Factorise a new matrix with the pattern of the first one, reusing the symbolic
    /// analysis (the Newton iterations of the large-strain tissue). Returns the numeric
    /// factorisation's time, s.
    pub fn refactor(&mut self, k: &SparseColMat<usize, f64>) -> Result<f64, FemError> {
        // The pattern must be the first matrix's (the caller assembles the same elements).
        if k.nrows() != self.symbolic.nrows() {
            return Err(FemError::Solver(format!(
                "refactor: a {} x {} matrix for a factorisation of size {}",
                k.nrows(),
                k.ncols(),
                self.symbolic.nrows()
            )));
        }
        factorize_numeric(&self.symbolic, &mut self.values, k, self.par, self.method)
    }

    /// Solve K X = B in place for all columns of `rhs`.
    pub fn solve_in_place(&self, rhs: &mut Mat<f64>) {
        let mut mem = MemBuffer::new(
            self.symbolic
                .solve_in_place_scratch::<f64>(rhs.ncols(), self.par),
        );
        let stack = MemStack::new(&mut mem);
        match self.method {
            Method::Llt => LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
                Conj::No,
                rhs.as_mut(),
                self.par,
                stack,
            ),
            Method::Ldlt => LdltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
                Conj::No,
                rhs.as_mut(),
                self.par,
                stack,
            ),
        }
    }
}

/// Sizes and timings of a compliance computation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SolveStats {
    /// Nodes of the mesh.
    pub nodes: usize,
    /// Elements (tetrahedra, or triangles of the axisymmetric model).
    pub elements: usize,
    /// Unknowns before supports (3 per node).
    pub dofs: usize,
    /// Free unknowns.
    pub free_dofs: usize,
    /// Stored nonzeros of K (lower triangle).
    pub nnz_k_lower: usize,
    /// Stored values of the factor L.
    pub factor_values: usize,
    /// Flops of the numeric factorisation, sum over the factor's stored columns of
    /// (entries in the column)^2: CHOLMOD's `Common->fl` on the stored pattern (a supernodal
    /// factor stores the explicit zeros its amalgamation adds, so this is at least CHOLMOD's
    /// count on the exact pattern).
    pub factor_flops: f64,
    /// The ordering.
    pub ordering: Ordering,
    /// The formulation used (never `auto`).
    pub formulation: Formulation,
    /// "supernodal" or "simplicial".
    pub factor_kind: &'static str,
    /// Assembly, s.
    pub assemble_s: f64,
    /// Computing the ordering (METIS), s.
    pub ordering_s: f64,
    /// Symbolic factorisation (with AMD: including the ordering), s.
    pub symbolic_s: f64,
    /// Numeric factorisation, s.
    pub numeric_s: f64,
    /// Solves for all footprints, s.
    pub solve_s: f64,
}

/// The reduced tissue: compliance matrix and unit-load displacement fields.
pub struct TissueCompliance {
    /// C, row-major n x n, m^3/Pa.
    pub c_m3_pa: Vec<f64>,
    /// phi_j: displacement (per nodal component: 3 per node in 3D, (u_r, u_z) axisymmetric;
    /// zeros at supports) under unit pressure on footprint j, m/Pa.
    pub phi: Vec<Vec<f64>>,
    /// Sizes and timings.
    pub stats: SolveStats,
    /// The stiffness matrix over the free unknowns (lower triangle), if asked for.
    pub matrix: Option<SparseColMat<usize, f64>>,
    /// Mixed formulation: the pressure p = lambda div u at each vertex under unit pressure on
    /// each footprint, Pa/Pa (None for the displacement form).
    pub pressure: Option<Vec<Vec<f64>>>,
}

/// Which finite-element formulation of the tissue.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// Mixed when any region's nu is at least [`crate::mixed::MIXED_FROM_NU`], else displacement.
    #[default]
    Auto,
    /// Pure displacement, 10-node tetrahedra (L L^T).
    Displacement,
    /// Taylor-Hood P2-P1 displacement-pressure (L D L^T): no locking near nu = 0.5.
    Mixed,
}

/// Options of a compliance computation.
#[derive(Debug, Clone, Copy)]
pub struct ReductionOptions {
    /// Fill-reducing ordering.
    pub ordering: Ordering,
    /// The formulation.
    pub formulation: Formulation,
    /// Parallelism of the factorisation and solves.
    pub par: Par,
    /// Keep the stiffness matrix in the result (for export).
    pub keep_matrix: bool,
}

impl Default for ReductionOptions {
    fn default() -> Self {
        ReductionOptions {
            ordering: Ordering::Metis,
            formulation: Formulation::Auto,
            par: Par::rayon(0),
            keep_matrix: false,
        }
    }
}

/// Every region's material is physical and every region has one.
pub fn check_materials(mesh: &TetMesh, materials: &[Material]) -> Result<(), FemError> {
    for (r, m) in materials.iter().enumerate() {
        if let Err(FemError::Material(why)) = m.check() {
            return Err(FemError::Material(format!("region {r}: {why}")));
        }
    }
    match mesh
        .regions
        .iter()
        .find(|&&r| r as usize >= materials.len())
    {
        Some(r) => Err(FemError::Material(format!("region {r} has no material"))),
        None => Ok(()),
    }
}

impl Formulation {
    /// Whether this choice means the mixed form for these materials.
    pub fn is_mixed(self, materials: &[Material]) -> bool {
        match self {
            Formulation::Mixed => true,
            Formulation::Displacement => false,
            Formulation::Auto => materials
                .iter()
                .any(|m| m.poisson_ratio >= crate::mixed::MIXED_FROM_NU),
        }
    }
}

/// Everything from the mesh to C: assemble, factorise once, solve all footprints together,
/// `C_ij = -b_i . phi_j` with `K phi_j = -b_j`, in the formulation `options` choose for these
/// materials (the displacement form, or the mixed one: [`crate::mixed::MixedSystem`]).
pub fn compliance(
    mesh: &TetMesh,
    materials: &[Material],
    supports: &Supports,
    options: &ReductionOptions,
) -> Result<TissueCompliance, FemError> {
    check_materials(mesh, materials)?;
    if options.formulation.is_mixed(materials) {
        let system = crate::mixed::MixedSystem::new(mesh, materials, supports)?;
        return crate::system::reduce(&system, options);
    }
    crate::system::reduce(&SolidSystem::new(mesh, materials, supports)?, options)
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::sparse::Triplet;

    /// Block-diagonal SPD matrix of `blocks` dense blocks of size `b`, lower triangle.
    fn block_diagonal(blocks: usize, b: usize) -> SparseColMat<usize, f64> {
        let n = blocks * b;
        let mut t = Vec::new();
        for blk in 0..blocks {
            for j in 0..b {
                for i in j..b {
                    let v = if i == j { 2.0 * b as f64 } else { 1.0 };
                    t.push(Triplet::new(blk * b + i, blk * b + j, v));
                }
            }
        }
        SparseColMat::try_new_from_triplets(n, n, &t).unwrap()
    }

    /// The flop count against the closed form: a dense block of size b factorises in
    /// sum_{c=1..b} c^2 = b (b + 1) (2 b + 1) / 6 (column k of the block has b - k entries);
    /// disconnected blocks cannot be amalgamated, so the stored pattern is the exact one.
    #[test]
    fn the_flop_count_of_dense_blocks_is_the_sum_of_squared_column_counts() {
        for (blocks, b) in [(1, 60), (5, 24), (40, 3)] {
            let k = block_diagonal(blocks, b);
            let identity = Fill::Permutation((0..blocks * b).collect());
            let f = factorize_with(&k, &identity, Par::Seq, Method::Llt).unwrap();
            let bf = b as f64;
            let by_hand = blocks as f64 * bf * (bf + 1.0) * (2.0 * bf + 1.0) / 6.0;
            assert_eq!(
                f.factor_flops, by_hand,
                "{blocks} blocks of {b} ({})",
                f.kind
            );
        }
    }

    /// Column counts of L (diagonal included) by symbolic elimination, independent of faer:
    /// the pattern of column j is A's below j joined with its etree children's patterns.
    fn column_counts(n: usize, lower: &[(usize, usize)]) -> Vec<usize> {
        use std::collections::BTreeSet;
        let mut pattern: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
        for &(i, j) in lower {
            if i > j {
                pattern[j].insert(i);
            }
        }
        for j in 0..n {
            if let Some(&parent) = pattern[j].iter().next() {
                let inherited: Vec<usize> =
                    pattern[j].iter().copied().filter(|&i| i > parent).collect();
                pattern[parent].extend(inherited);
            }
        }
        pattern.iter().map(|p| p.len() + 1).collect()
    }

    /// Grid Laplacians in their natural order: a 30 x 30 one (faer factorises it simplicial)
    /// and a 14 x 14 x 14 one (supernodal, its supernodes with rows below their diagonal
    /// blocks). The count is the exact sum of squared column counts from the elimination tree
    /// for the simplicial factor, and above it only by the explicit zeros of faer's relaxed
    /// amalgamation for the supernodal one.
    #[test]
    fn the_flop_count_of_grids_bounds_the_exact_count_from_the_elimination_tree() {
        for (m, dims) in [(30, 2), (14, 3)] {
            check_grid(m, dims);
        }
    }

    fn check_grid(m: usize, dims: u32) {
        let n = m.pow(dims);
        let strides: Vec<usize> = (0..dims).map(|d| m.pow(d)).collect();
        let mut lower = Vec::new();
        for v in 0..n {
            lower.push((v, v));
            for &s in &strides {
                if (v / s) % m + 1 < m {
                    lower.push((v + s, v));
                }
            }
        }
        let t: Vec<Triplet<usize, usize, f64>> = lower
            .iter()
            .map(|&(i, j)| Triplet::new(i, j, if i == j { 6.5 } else { -1.0 }))
            .collect();
        let k = SparseColMat::try_new_from_triplets(n, n, &t).unwrap();
        let f = factorize_with(
            &k,
            &Fill::Permutation((0..n).collect()),
            Par::Seq,
            Method::Llt,
        )
        .unwrap();
        let exact: f64 = column_counts(n, &lower)
            .iter()
            .map(|&c| (c as f64).powi(2))
            .sum();
        let ratio = f.factor_flops / exact;
        println!(
            "{m}^{dims} grid, {} factor: {} flops, exact {exact}",
            f.kind, f.factor_flops
        );
        if f.kind == "simplicial" {
            assert_eq!(f.factor_flops, exact, "{m}^{dims}");
        }
        assert!(
            (1.0..1.3).contains(&ratio),
            "{m}^{dims} {} factor: {} flops against {exact} exact ({ratio})",
            f.kind,
            f.factor_flops
        );
    }
}
