//! One compliance driver for every discretisation of the tissue (docs/model.md section 5).
//!
//! An [`ElementSystem`] says what its elements are: their nodes, their unknowns and element
//! matrix, any unknowns beyond the nodal displacements (the mixed form's pressures), and the
//! footprints' load vectors. [`reduce`] does the rest, the same for all of them: assemble the
//! lower triangle in parallel, order the node graph (each node's unknowns together), factorise
//! once (L L^T, or L D L^T for a saddle-point form), solve every footprint at once and form
//! `C_ij = -b_i . phi_j`; in f64, or on an f32 factor refined to f64 answers
//! (`assembly::mixed`, [`Precision::Mixed`]). The 10-node tetrahedron ([`crate::small_strain::solid::SolidSystem`]), its
//! Taylor-Hood mixed form ([`crate::small_strain::mixed::MixedSystem`]) and the axisymmetric triangle in both
//! forms ([`crate::small_strain::axisym::AxisymSystem`]) implement it; a new element or formulation is one
//! more implementation, not a copy of this driver.

use crate::assembly::mixed::factorize_mixed;
use crate::assembly::reduction::{MixedPrecisionStats, Precision};
use crate::assembly::topology::Topology;
use crate::assembly::{
    Dofs, Factorization, Fill, Formulation, Method, ReductionOptions, SolveStats, TissueCompliance,
    factorize_with, fill_for,
};
use crate::error::FemError;
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use faer::{Mat, Par};
use rayon::prelude::*;
use std::time::Instant;

/// A discretised tissue problem, as the compliance driver needs it: its mesh's connectivity
/// ([`Topology`]; for quadratic elements the mid-edge nodes' corners, which the ordering
/// works on, [`crate::assembly::node_order`]) and what is assembled on it.
pub trait ElementSystem: Topology {
    /// The numbering of the nodal unknowns (`components()` per node).
    fn dofs(&self) -> &Dofs;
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

/// Each lower-triangle entry (row >= column) of an element matrix at the free unknowns `idx`
/// (`None`: held by a support), as (row, column, local index into the row-major matrix).
pub(crate) fn lower_entries(
    idx: &[Option<usize>],
) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
    let n = idx.len();
    (0..n).flat_map(move |a| {
        (0..n).filter_map(move |b| match (idx[a], idx[b]) {
            (Some(r), Some(c)) if r >= c => Some((r, c, a * n + b)),
            _ => None,
        })
    })
}

/// The lower triangle of a system's matrix over all its free unknowns.
///
/// The element matrices are computed in parallel; the pattern is every (column, row) pair
/// they touch, sorted once as packed 64-bit keys; the values are then summed into it element
/// by element, in element order, so the result does not depend on the thread count. This
/// takes a third of the time of faer's general `try_new_from_triplets` on the same entries
/// (0.5 s against 1.7 s for 13 M entries on the default phantom).
pub fn assemble_system(system: &impl ElementSystem) -> Result<SparseColMat<usize, f64>, FemError> {
    let total = system.dofs().free + system.extra_unknowns();
    if u32::try_from(total).is_err() {
        return Err(FemError::Solver(format!(
            "{total} unknowns do not fit the assembly's 32-bit indices"
        )));
    }
    // In blocks of elements, each block's matrices in one buffer: large buffers go back to
    // the system when freed, where a small allocation per element stays in the threads' heaps
    // and inflated the peak memory of the factorisation after it by 150 MB.
    let blocks: Vec<ElementBlock> = (0..system.element_count())
        .collect::<Vec<_>>()
        .par_chunks(ELEMENT_BLOCK)
        .map(|es| ElementBlock::new(system, es))
        .collect();
    let mut keys: Vec<u64> = blocks
        .par_iter()
        .flat_map_iter(|b| {
            b.elements().flat_map(|(idx, _)| {
                lower_entries(idx).map(|(r, c, _)| ((c as u64) << 32) | r as u64)
            })
        })
        .collect();
    keys.par_sort_unstable();
    keys.dedup();
    let mut col_ptr = vec![0usize; total + 1];
    for &key in &keys {
        col_ptr[(key >> 32) as usize + 1] += 1;
    }
    for c in 0..total {
        col_ptr[c + 1] += col_ptr[c];
    }
    let row_idx: Vec<usize> = keys
        .iter()
        .map(|&key| (key & 0xffff_ffff) as usize)
        .collect();
    drop(keys);
    let mut values = vec![0.0; row_idx.len()];
    for (idx, k) in blocks.iter().flat_map(ElementBlock::elements) {
        for (r, c, local) in lower_entries(idx) {
            let column = &row_idx[col_ptr[c]..col_ptr[c + 1]];
            // Every entry is in the pattern: it was built from these same entries.
            let at = column.binary_search(&r).expect("entry in the pattern");
            values[col_ptr[c] + at] += k[local];
        }
    }
    let symbolic = SymbolicSparseColMat::new_checked(total, total, col_ptr, None, row_idx);
    Ok(SparseColMat::new(symbolic, values))
}

/// Elements per assembly block.
pub(crate) const ELEMENT_BLOCK: usize = 512;

/// The unknowns and matrices of consecutive elements, each in one buffer.
struct ElementBlock {
    idx: Vec<Option<usize>>,
    k: Vec<f64>,
    /// Unknowns of each element (its matrix is the square of this).
    sizes: Vec<usize>,
}

impl ElementBlock {
    fn new(system: &impl ElementSystem, elements: &[usize]) -> ElementBlock {
        let mut block = ElementBlock {
            idx: Vec::new(),
            k: Vec::new(),
            sizes: Vec::with_capacity(elements.len()),
        };
        for &e in elements {
            let (idx, k) = system.element_matrix(e);
            block.sizes.push(idx.len());
            block.idx.extend_from_slice(&idx);
            block.k.extend_from_slice(&k);
        }
        block
    }

    /// Each element's unknowns and matrix, in element order.
    fn elements(&self) -> impl Iterator<Item = (&[Option<usize>], &[f64])> {
        let (mut i, mut k) = (0, 0);
        self.sizes.iter().map(move |&n| {
            let out = (&self.idx[i..i + n], &self.k[k..k + n * n]);
            (i, k) = (i + n, k + n * n);
            out
        })
    }
}

/// The right-hand sides `-b_j` of every footprint vector over the free unknowns (with `extra`
/// unloaded unknowns after the free nodal ones).
fn footprint_loads(dofs: &Dofs, extra: usize, b: &[Vec<f64>]) -> Mat<f64> {
    let mut rhs = Mat::<f64>::zeros(dofs.free + extra, b.len());
    for (j, bj) in b.iter().enumerate() {
        for (g, f) in dofs.map.iter().enumerate() {
            if let Some(f) = f {
                rhs[(*f, j)] = -bj[g];
            }
        }
    }
    rhs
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
    let mut rhs = footprint_loads(dofs, extra, b);
    fact.solve_in_place(&mut rhs);
    footprint_compliance(rhs, dofs, extra, b)
}

/// C, phi and the extra unknowns' values from the solved footprint loads `rhs`.
fn footprint_compliance(
    rhs: Mat<f64>,
    dofs: &Dofs,
    extra: usize,
    b: &[Vec<f64>],
) -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let n = b.len();
    let mut map = dofs.map.clone();
    let n_nodal = map.len();
    map.extend((0..extra).map(|v| Some(dofs.free + v)));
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
    let fill = fill_for(
        options.ordering,
        &elements,
        system.node_count(),
        system.mid_edges(),
        |n| {
            (0..comps)
                .filter_map(move |c| map[comps * n + c])
                .chain(system.extra_unknowns_at(n).iter().map(move |&p| free + p))
        },
    )?;
    let ordering_s = t_ord.elapsed().as_secs_f64();
    let method = match formulation {
        Formulation::Mixed => Method::Ldlt,
        _ => Method::Llt,
    };
    let footprints = system.footprint_vectors();
    let problem = FootprintProblem {
        k: &k,
        fill: &fill,
        par: options.par,
        method,
        dofs,
        extra,
        footprints: &footprints,
    };
    let Solved {
        factor,
        solve_s,
        compliance: (c, phi, extra_values),
        mixed_precision,
    } = match options.precision {
        Precision::Double => problem.solve_double(None)?,
        Precision::Mixed => problem.solve_mixed()?,
    };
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
            factor_values: factor.values,
            factor_flops: factor.flops,
            ordering: options.ordering,
            formulation,
            factor_kind: factor.kind,
            assemble_s,
            ordering_s,
            symbolic_s: factor.symbolic_s,
            numeric_s: factor.numeric_s,
            solve_s,
            mixed_precision,
        },
    })
}

/// What a reduction reports of the factor it solved with.
struct FactorSummary {
    values: usize,
    flops: f64,
    kind: &'static str,
    symbolic_s: f64,
    numeric_s: f64,
}

impl Factorization {
    fn factor_summary(&self) -> FactorSummary {
        FactorSummary {
            values: self.factor_values,
            flops: self.factor_flops,
            kind: self.kind,
            symbolic_s: self.symbolic_s,
            numeric_s: self.numeric_s,
        }
    }
}

/// The footprints' solve: the factor's summary, the solve's time, s, C with phi and the extra
/// unknowns' values, and how an f32 factor did.
struct Solved {
    factor: FactorSummary,
    solve_s: f64,
    compliance: (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>),
    mixed_precision: Option<MixedPrecisionStats>,
}

/// What the factorisation and the footprints' solve of a reduction take.
struct FootprintProblem<'a> {
    k: &'a SparseColMat<usize, f64>,
    fill: &'a Fill,
    par: Par,
    method: Method,
    dofs: &'a Dofs,
    extra: usize,
    footprints: &'a [Vec<f64>],
}

impl FootprintProblem<'_> {
    /// The footprints solved on an f64 factor; `mixed_precision`: what an f32 factor that
    /// stalled did first.
    fn solve_double(
        &self,
        mixed_precision: Option<MixedPrecisionStats>,
    ) -> Result<Solved, FemError> {
        let fact = factorize_with(self.k, self.fill, self.par, self.method)?;
        let t1 = Instant::now();
        let compliance = solve_footprints(&fact, self.dofs, self.extra, self.footprints);
        Ok(Solved {
            factor: fact.factor_summary(),
            solve_s: t1.elapsed().as_secs_f64(),
            compliance,
            mixed_precision,
        })
    }

    /// The footprints solved on an f32 factor refined to f64 (`assembly::mixed`), or on an f64
    /// factor when the refinement stalls.
    fn solve_mixed(&self) -> Result<Solved, FemError> {
        let mixed = factorize_mixed(self.k, self.fill, self.par, self.method)?;
        let t1 = Instant::now();
        let mut rhs = footprint_loads(self.dofs, self.extra, self.footprints);
        let mut stats = MixedPrecisionStats {
            refinement_steps: 0,
            fell_back_to_double: false,
            f32_numeric_s: mixed.factor.numeric_s,
            f32_factor_values: mixed.factor.factor_values,
        };
        match mixed.solve_in_place(&mut rhs) {
            Ok(steps) => {
                stats.refinement_steps = steps;
                Ok(Solved {
                    factor: FactorSummary {
                        values: mixed.factor.factor_values,
                        flops: mixed.factor.factor_flops,
                        kind: mixed.factor.kind,
                        symbolic_s: mixed.factor.symbolic_s,
                        numeric_s: mixed.factor.numeric_s,
                    },
                    compliance: footprint_compliance(rhs, self.dofs, self.extra, self.footprints),
                    solve_s: t1.elapsed().as_secs_f64(),
                    mixed_precision: Some(stats),
                })
            }
            Err(_) => {
                drop(mixed);
                stats.fell_back_to_double = true;
                self.solve_double(Some(stats))
            }
        }
    }
}
