//! One compliance driver for every discretisation of the tissue (MODEL.md section 5).
//!
//! An [`ElementSystem`] says what its elements are: their nodes, their unknowns and element
//! matrix, any unknowns beyond the nodal displacements (the mixed form's pressures), and the
//! footprints' load vectors. [`reduce`] does the rest, the same for all of them: assemble the
//! lower triangle in parallel, order the node graph (each node's unknowns together), factorise
//! once (L L^T, or L D L^T for a saddle-point form), solve every footprint at once and form
//! `C_ij = -b_i . phi_j`. The 10-node tetrahedron ([`crate::solid::SolidSystem`]), its
//! Taylor-Hood mixed form ([`crate::mixed::MixedSystem`]) and the axisymmetric triangle in both
//! forms ([`crate::axisym::AxisymSystem`]) implement it; a new element or formulation is one
//! more implementation, not a copy of this driver.

use crate::FemError;
use crate::solid::{
    Dofs, Factorization, Formulation, Method, ReductionOptions, SolveStats, TissueCompliance,
    factorize_with, fill_for,
};
use faer::Mat;
use faer::sparse::{SparseColMat, Triplet};
use rayon::prelude::*;
use std::time::Instant;

/// A discretised tissue problem, as the compliance driver needs it.
pub trait ElementSystem: Sync {
    /// Nodes of the mesh.
    fn node_count(&self) -> usize;
    /// Elements of the mesh.
    fn element_count(&self) -> usize;
    /// The nodes of element `e` (its connectivity: the ordering works on the node graph).
    fn element_nodes(&self, e: usize) -> &[usize];
    /// The numbering of the nodal unknowns (`components()` per node).
    fn dofs(&self) -> &Dofs;
    /// Nodal unknowns per node: 3 in 3D, 2 (u_r, u_z) axisymmetric.
    fn components(&self) -> usize;
    /// Unknowns after the free nodal ones that carry no load (the mixed form's pressures).
    fn extra_unknowns(&self) -> usize {
        0
    }
    /// The extra unknowns (0-based, counted after the free nodal ones) ordered with node `n`.
    fn extra_unknowns_at(&self, _n: usize) -> &[usize] {
        &[]
    }
    /// Element `e`'s unknowns (global indices; `None` where a support holds one) and its
    /// square element matrix over them, row-major.
    fn element_matrix(&self, e: usize) -> (Vec<Option<usize>>, Vec<f64>);
    /// The footprint vectors b_j over the nodal unknowns (`components()` per node).
    fn footprint_vectors(&self) -> Vec<Vec<f64>>;
    /// The formulation this system is (never `Auto`): the factorisation follows from it.
    fn formulation(&self) -> Formulation;
}

/// The lower-triangle entries of an element matrix (row-major, square of `idx.len()`) at the
/// free unknowns `idx` (`None`: held by a support).
pub(crate) fn lower_triplets(idx: &[Option<usize>], k: &[f64]) -> Vec<Triplet<usize, usize, f64>> {
    let n = idx.len();
    let mut out = Vec::with_capacity(n * (n + 1) / 2);
    for a in 0..n {
        let Some(r) = idx[a] else { continue };
        for b in 0..n {
            if let Some(c) = idx[b]
                && r >= c
            {
                out.push(Triplet::new(r, c, k[a * n + b]));
            }
        }
    }
    out
}

/// The lower triangle of a system's matrix over all its free unknowns, elements in parallel.
pub fn assemble_system(system: &impl ElementSystem) -> Result<SparseColMat<usize, f64>, FemError> {
    let total = system.dofs().free + system.extra_unknowns();
    let triplets: Vec<Triplet<usize, usize, f64>> = (0..system.element_count())
        .into_par_iter()
        .flat_map_iter(|e| {
            let (idx, k) = system.element_matrix(e);
            lower_triplets(&idx, &k)
        })
        .collect();
    SparseColMat::try_new_from_triplets(total, total, &triplets)
        .map_err(|e| FemError::Solver(format!("assembling the stiffness matrix: {e:?}")))
}

/// Solve `K phi_j = -b_j` for every footprint vector at once (with `extra` unloaded unknowns
/// after the free nodal ones) and form `C_ij = -b_i . phi_j`. Returns C, phi full length over
/// the nodal unknowns (zero at supports), and the extra unknowns' values per footprint.
pub(crate) fn solve_footprints(
    fact: &Factorization,
    dofs: &Dofs,
    extra: usize,
    b: &[Vec<f64>],
) -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let n = b.len();
    let mut map = dofs.map.clone();
    let n_nodal = map.len();
    map.extend((0..extra).map(|v| Some(dofs.free + v)));
    let mut rhs = Mat::<f64>::zeros(dofs.free + extra, n);
    for (j, bj) in b.iter().enumerate() {
        for (g, f) in dofs.map.iter().enumerate() {
            if let Some(f) = f {
                rhs[(*f, j)] = -bj[g];
            }
        }
    }
    fact.solve_in_place(&mut rhs);
    let mut phi: Vec<Vec<f64>> = (0..n)
        .map(|j| map.iter().map(|f| f.map_or(0.0, |f| rhs[(f, j)])).collect())
        .collect();
    let mut c = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            // b carries no load on the extra unknowns: the sum runs over the nodal ones.
            c[i * n + j] = -b[i].iter().zip(&phi[j]).map(|(a, p)| a * p).sum::<f64>();
        }
    }
    let extra_values = phi.iter_mut().map(|p| p.split_off(n_nodal)).collect();
    (c, phi, extra_values)
}

/// Everything from an element system to C: assemble, order, factorise once, solve all
/// footprints together.
pub fn reduce(
    system: &impl ElementSystem,
    options: &ReductionOptions,
) -> Result<TissueCompliance, FemError> {
    let dofs = system.dofs();
    let extra = system.extra_unknowns();
    let formulation = system.formulation();
    let t0 = Instant::now();
    let k = assemble_system(system)?;
    let assemble_s = t0.elapsed().as_secs_f64();
    let t_ord = Instant::now();
    let elements: Vec<Vec<usize>> = (0..system.element_count())
        .map(|e| system.element_nodes(e).to_vec())
        .collect();
    let (map, free, comps) = (&dofs.map, dofs.free, system.components());
    // Each node's unknowns together: its free components, then its extra unknowns.
    let fill = fill_for(options.ordering, &elements, system.node_count(), |n| {
        (0..comps)
            .filter_map(move |c| map[comps * n + c])
            .chain(system.extra_unknowns_at(n).iter().map(move |&p| free + p))
    })?;
    let ordering_s = t_ord.elapsed().as_secs_f64();
    let method = match formulation {
        Formulation::Mixed => Method::Ldlt,
        _ => Method::Llt,
    };
    let fact = factorize_with(&k, &fill, options.par, method)?;
    let t1 = Instant::now();
    let (c, phi, extra_values) = solve_footprints(&fact, dofs, extra, &system.footprint_vectors());
    let solve_s = t1.elapsed().as_secs_f64();
    let nnz_k_lower = k.compute_nnz();
    Ok(TissueCompliance {
        c_m3_pa: c,
        phi,
        matrix: options.keep_matrix.then_some(k),
        pressure: (formulation == Formulation::Mixed).then_some(extra_values),
        stats: SolveStats {
            nodes: system.node_count(),
            elements: system.element_count(),
            dofs: comps * system.node_count() + extra,
            free_dofs: free + extra,
            nnz_k_lower,
            factor_values: fact.factor_values,
            factor_flops: fact.factor_flops,
            ordering: options.ordering,
            formulation,
            factor_kind: fact.kind,
            assemble_s,
            ordering_s,
            symbolic_s: fact.symbolic_s,
            numeric_s: fact.numeric_s,
            solve_s,
        },
    })
}
