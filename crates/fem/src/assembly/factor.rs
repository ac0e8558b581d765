//! One sparse Cholesky factorisation with faer, L L^T or L D L^T, symbolic and numeric, its
//! flop count, and solves with it.

use crate::assembly::ordering::Fill;
use crate::error::FemError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::SparseColMat;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::traits::ComplexField;
use faer::{Conj, Mat, Par, Side};
use serde::Serialize;
use std::time::Instant;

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
    let (symbolic, symbolic_s) = symbolic_for(k, fill, relax)?;
    Factorization::on_symbolic(symbolic, k, par, method, symbolic_s)
}

/// A matrix to refactorise must be of the size (and, the caller's part, the pattern) the
/// symbolic analysis was made for.
pub(crate) fn check_refactor(
    symbolic: &SymbolicCholesky<usize>,
    k: &SparseColMat<usize, f64>,
) -> Result<(), FemError> {
    if k.nrows() == symbolic.nrows() {
        return Ok(());
    }
    Err(FemError::Solver(format!(
        "refactor: a {} x {} matrix for a factorisation of size {}",
        k.nrows(),
        k.ncols(),
        symbolic.nrows()
    )))
}

/// "supernodal" or "simplicial".
pub(crate) fn kind_of(symbolic: &SymbolicCholesky<usize>) -> &'static str {
    match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(_) => "simplicial",
        SymbolicCholeskyRaw::Supernodal(_) => "supernodal",
    }
}

/// The symbolic analysis of `k`'s pattern under `fill` (and supernode relaxation `relax`), and
/// its time, s: what a factorisation in either precision starts from.
pub(crate) fn symbolic_for(
    k: &SparseColMat<usize, f64>,
    fill: &Fill,
    relax: Option<&[(usize, f64)]>,
) -> Result<(SymbolicCholesky<usize>, f64), FemError> {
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
    Ok((symbolic, t0.elapsed().as_secs_f64()))
}

/// The numeric factorisation of `k` into `values` on a symbolic analysis of its pattern, in
/// the precision of `T` (f64, or f32 for [`crate::assembly::mixed`]); returns its time, s.
pub fn factorize_numeric<T: ComplexField>(
    symbolic: &SymbolicCholesky<usize>,
    values: &mut [T],
    k: &SparseColMat<usize, T>,
    par: Par,
    method: Method,
) -> Result<f64, FemError> {
    let t1 = Instant::now();
    let oom = |_| FemError::Solver("out of memory for the factorisation".into());
    match method {
        Method::Llt => {
            let mut mem = MemBuffer::try_new(
                symbolic.factorize_numeric_llt_scratch::<T>(par, Default::default()),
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
                symbolic.factorize_numeric_ldlt_scratch::<T>(par, Default::default()),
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
    /// Factorise `k` in f64 on a symbolic analysis already made of its pattern (its own, or an
    /// f32 factor's that could not factorise it, [`crate::assembly::mixed::Factor`]).
    pub(crate) fn on_symbolic(
        symbolic: SymbolicCholesky<usize>,
        k: &SparseColMat<usize, f64>,
        par: Par,
        method: Method,
        symbolic_s: f64,
    ) -> Result<Factorization, FemError> {
        let mut values = vec![0.0; symbolic.len_val()];
        let numeric_s = factorize_numeric(&symbolic, &mut values, k, par, method)?;
        Ok(Factorization {
            factor_values: values.len(),
            factor_flops: factor_flops(symbolic.raw()),
            method,
            kind: kind_of(&symbolic),
            symbolic,
            values,
            par,
            symbolic_s,
            numeric_s,
        })
    }

    /// Factorise a new matrix with the pattern of the first one, reusing the symbolic
    /// analysis (the Newton iterations of the large-strain tissue). Returns the numeric
    /// factorisation's time, s.
    pub fn refactor(&mut self, k: &SparseColMat<usize, f64>) -> Result<f64, FemError> {
        // The pattern must be the first matrix's (the caller assembles the same elements).
        check_refactor(&self.symbolic, k)?;
        factorize_numeric(&self.symbolic, &mut self.values, k, self.par, self.method)
    }

    /// Solve K X = B in place for all columns of `rhs`.
    pub fn solve_in_place(&self, rhs: &mut Mat<f64>) {
        solve_numeric(&self.symbolic, &self.values, self.method, rhs, self.par);
    }
}

/// Solve K X = B in place for all columns of `rhs` with the numeric factor `values` (of
/// either precision) on `symbolic`.
pub fn solve_numeric<T: ComplexField>(
    symbolic: &SymbolicCholesky<usize>,
    values: &[T],
    method: Method,
    rhs: &mut Mat<T>,
    par: Par,
) {
    let mut mem = MemBuffer::new(symbolic.solve_in_place_scratch::<T>(rhs.ncols(), par));
    let stack = MemStack::new(&mut mem);
    let rhs = rhs.as_mut();
    match method {
        Method::Llt => {
            LltRef::new(symbolic, values).solve_in_place_with_conj(Conj::No, rhs, par, stack)
        }
        Method::Ldlt => {
            LdltRef::new(symbolic, values).solve_in_place_with_conj(Conj::No, rhs, par, stack)
        }
    }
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
