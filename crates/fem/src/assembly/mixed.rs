//! A single-precision factor of K with double-precision answers (docs/model.md section 5,
//! "Mixed precision"): K is factorised in f32 (half the factor's memory, twice the vector
//! lanes), and each solve is refined in f64: x_0 = 0, r_k = b - K x_k with K in f64,
//! x_{k+1} = x_k + (L L^T)_{f32}^{-1} r_k. Each step multiplies the error by about
//! kappa(K) eps_f32, so refinement converges to the f64 answer when kappa(K) < 1 / eps_f32 ~
//! 1e7 and stalls otherwise; a stalled solve is reported, and the caller factorises in f64.

use crate::assembly::factor::{
    Factorization, Method, check_refactor, factor_flops, factorize_numeric, factorize_with,
    kind_of, solve_numeric, symbolic_for,
};
use crate::assembly::ordering::Fill;
use crate::assembly::reduction::Precision;
use crate::error::FemError;
use faer::sparse::SparseColMat;
use faer::sparse::linalg::cholesky::SymbolicCholesky;
use faer::{Mat, Par};
use rayon::prelude::*;

/// Refinement steps at most before a solve counts as stalled.
pub const MAX_REFINEMENT_STEPS: usize = 12;

/// Refinement stops when the last correction is at most this fraction of the answer (the
/// largest entry of each column). Each step costs a read of the whole factor (a solve with a
/// few right-hand sides is bound by memory), and each gains about three digits, so this stops
/// a step or two before the f64 rounding: a thousand times inside the 1e-9 of C_max the
/// compliance is held to, where the f64 answer itself is good to about kappa(K) eps_f64.
pub const REFINED: f64 = 1e-12;

/// Or when the corrections stop shrinking below this fraction: the f64 residual's own rounding
/// (about kappa(K) eps_f64, the accuracy of an f64 solve too) has been reached. Larger, when
/// the corrections stop shrinking, is a stall.
pub const ROUNDING_FLOOR: f64 = 1e-10;

/// A solve whose refinement did not converge: K is too ill-conditioned for an f32 factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stalled {
    /// Steps taken.
    pub steps: usize,
    /// The last correction relative to the answer.
    pub last_change: f64,
}

/// K factorised in f32: half the f64 factor's memory. Its solves are good to about
/// kappa(K) eps_f32 of the answer: a preconditioner as it stands ([`Self::solve_approx`],
/// the large-strain Newton's GMRES), or refined to f64 ([`MixedFactorization`]).
pub struct SingleFactorization {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f32>,
    method: Method,
    par: Par,
    /// Stored values of the factor L (f32).
    pub factor_values: usize,
    /// Flops of the numeric factorisation on the stored pattern.
    pub factor_flops: f64,
    /// "supernodal" or "simplicial".
    pub kind: &'static str,
    /// Symbolic analysis time, s.
    pub symbolic_s: f64,
    /// Numeric factorisation time (f32), s.
    pub numeric_s: f64,
}

impl SingleFactorization {
    /// Factorise the lower-triangle matrix `k` in f32 with `method`.
    pub fn new(
        k: &SparseColMat<usize, f64>,
        fill: &Fill,
        par: Par,
        method: Method,
    ) -> Result<SingleFactorization, FemError> {
        let (symbolic, symbolic_s) = symbolic_for(k, fill, None)?;
        Self::on_symbolic(symbolic, symbolic_s, k, par, method).map_err(|failed| failed.0)
    }

    /// Factorise `k` in f32 on its symbolic analysis; on failure the error, and the analysis
    /// back for an f64 factor.
    fn on_symbolic(
        symbolic: SymbolicCholesky<usize>,
        symbolic_s: f64,
        k: &SparseColMat<usize, f64>,
        par: Par,
        method: Method,
    ) -> Result<SingleFactorization, Box<(FemError, SymbolicCholesky<usize>)>> {
        let mut values = vec![0.0f32; symbolic.len_val()];
        let numeric_s = match single(k)
            .and_then(|k32| factorize_numeric(&symbolic, &mut values, &k32, par, method))
        {
            Ok(s) => s,
            Err(e) => return Err(Box::new((e, symbolic))),
        };
        Ok(SingleFactorization {
            factor_values: values.len(),
            factor_flops: factor_flops(symbolic.raw()),
            kind: kind_of(&symbolic),
            symbolic,
            values,
            method,
            par,
            symbolic_s,
            numeric_s,
        })
    }

    /// Factorise a new matrix of the first one's pattern on its symbolic analysis (the
    /// Newton iterations' tangents); the numeric factorisation's time, s.
    pub fn refactor(&mut self, k: &SparseColMat<usize, f64>) -> Result<f64, FemError> {
        check_refactor(&self.symbolic, k)?;
        factorize_numeric(
            &self.symbolic,
            &mut self.values,
            &single(k)?,
            self.par,
            self.method,
        )
    }

    /// X ~ K^-1 B for every column of `rhs`, in place, to about kappa(K) eps_f32 of each
    /// column's answer: each column is scaled to a largest entry of 1 first, so that the f32
    /// solve sees numbers far from its under- and overflow whatever the units.
    pub fn solve_approx(&self, rhs: &mut Mat<f64>) {
        let (n, m) = (rhs.nrows(), rhs.ncols());
        let scale: Vec<f64> = (0..m)
            .map(|j| column_max(rhs, j).max(f64::MIN_POSITIVE))
            .collect();
        let mut d = Mat::<f32>::from_fn(n, m, |i, j| (rhs[(i, j)] / scale[j]) as f32);
        solve_numeric(&self.symbolic, &self.values, self.method, &mut d, self.par);
        for j in 0..m {
            for i in 0..n {
                rhs[(i, j)] = d[(i, j)] as f64 * scale[j];
            }
        }
    }
}

/// `k` rounded to f32, on a copy of its pattern.
fn single(k: &SparseColMat<usize, f64>) -> Result<SparseColMat<usize, f32>, FemError> {
    Ok(SparseColMat::<usize, f32>::new(
        k.symbolic()
            .to_owned()
            .map_err(|_| FemError::Solver("out of memory".into()))?,
        k.val().iter().map(|&v| v as f32).collect(),
    ))
}

/// K factorised in f32, with K in f64 kept for the residuals.
pub struct MixedFactorization<'k> {
    /// The f32 factor.
    pub factor: SingleFactorization,
    k: &'k SparseColMat<usize, f64>,
}

/// Factorise the lower-triangle matrix `k` in f32 with `method`.
pub fn factorize_mixed<'k>(
    k: &'k SparseColMat<usize, f64>,
    fill: &Fill,
    par: Par,
    method: Method,
) -> Result<MixedFactorization<'k>, FemError> {
    Ok(MixedFactorization {
        factor: SingleFactorization::new(k, fill, par, method)?,
        k,
    })
}

impl MixedFactorization<'_> {
    /// Solve K X = B for every column of `rhs` in place, refined to f64: the steps taken, or
    /// [`Stalled`] (then `rhs` is unchanged).
    pub fn solve_in_place(&self, rhs: &mut Mat<f64>) -> Result<usize, Stalled> {
        let (n, m) = (rhs.nrows(), rhs.ncols());
        let mut x = Mat::<f64>::zeros(n, m);
        let mut r = rhs.clone();
        let mut last = f64::INFINITY;
        for step in 1..=MAX_REFINEMENT_STEPS {
            let mut d = r.clone();
            self.factor.solve_approx(&mut d);
            let mut change: f64 = 0.0;
            for j in 0..m {
                let mut dx_max: f64 = 0.0;
                for i in 0..n {
                    let dx = d[(i, j)];
                    x[(i, j)] += dx;
                    dx_max = dx_max.max(dx.abs());
                }
                change = change.max(dx_max / column_max(&x, j).max(f64::MIN_POSITIVE));
            }
            // Converging corrections shrink by kappa eps_f32 a step; once they shrink by less
            // than half, either the f64 rounding floor is reached or the refinement stalls.
            let contracting = change <= 0.5 * last;
            if change <= REFINED || (!contracting && change <= ROUNDING_FLOOR) {
                *rhs = x;
                return Ok(step);
            }
            if !contracting {
                return Err(Stalled {
                    steps: step,
                    last_change: change,
                });
            }
            residual(self.k, &x, rhs, &mut r);
            last = change;
        }
        Err(Stalled {
            steps: MAX_REFINEMENT_STEPS,
            last_change: last,
        })
    }
}

/// A factor of K in the precision asked for, as a solver that needs only an approximate
/// inverse uses it: a preconditioner (the large-strain Newton's GMRES, which reaches the f64
/// answer on either, in a few more iterations on the f32 one).
pub enum Factor {
    /// f64.
    Double(Factorization),
    /// f32.
    Single(SingleFactorization),
}

impl Factor {
    /// Factorise the lower-triangle matrix `k` with `method` in `precision`.
    pub fn new(
        k: &SparseColMat<usize, f64>,
        fill: &Fill,
        par: Par,
        method: Method,
        precision: Precision,
    ) -> Result<Factor, FemError> {
        if precision == Precision::Double {
            return Ok(Factor::Double(factorize_with(k, fill, par, method)?));
        }
        let (symbolic, symbolic_s) = symbolic_for(k, fill, None)?;
        Ok(
            match SingleFactorization::on_symbolic(symbolic, symbolic_s, k, par, method) {
                Ok(f) => Factor::Single(f),
                // f32 cannot factorise what is definite in f64 when K is too ill-conditioned.
                Err(failed) => Factor::Double(Factorization::on_symbolic(
                    failed.1, k, par, method, symbolic_s,
                )?),
            },
        )
    }

    /// The precision this factor is in: `Mixed` for the f32 factor (its solves refined to
    /// f64), `Double` for an f64 one (asked for, or fallen back to).
    pub fn precision(&self) -> Precision {
        match self {
            Factor::Single(_) => Precision::Mixed,
            Factor::Double(_) => Precision::Double,
        }
    }

    /// A new matrix of the first one's pattern factorised on its symbolic analysis. An f32
    /// factor that cannot factorise it becomes an f64 one.
    pub fn refactor(self, k: &SparseColMat<usize, f64>) -> Result<Factor, FemError> {
        match self {
            Factor::Double(mut f) => {
                f.refactor(k)?;
                Ok(Factor::Double(f))
            }
            Factor::Single(mut f) => match f.refactor(k) {
                Ok(_) => Ok(Factor::Single(f)),
                Err(_) => Factor::Single(f).to_double(k),
            },
        }
    }

    /// `k` factorised in f64 on this factor's symbolic analysis (a Krylov method that did not
    /// converge on the f32 factor); an f64 factor stays as it is.
    pub fn to_double(self, k: &SparseColMat<usize, f64>) -> Result<Factor, FemError> {
        match self {
            Factor::Single(f) => Ok(Factor::Double(Factorization::on_symbolic(
                f.symbolic,
                k,
                f.par,
                f.method,
                f.symbolic_s,
            )?)),
            double => Ok(double),
        }
    }

    /// The parallelism of its solves from now on.
    pub fn set_par(&mut self, par: Par) {
        match self {
            Factor::Double(f) => f.par = par,
            Factor::Single(f) => f.par = par,
        }
    }

    /// X ~ K^-1 B in place: exact to rounding on the f64 factor, to about kappa(K) eps_f32 on
    /// the f32 one.
    pub fn solve_approx(&self, rhs: &mut Mat<f64>) {
        match self {
            Factor::Double(f) => f.solve_in_place(rhs),
            Factor::Single(f) => f.solve_approx(rhs),
        }
    }
}

/// Solves with K to the f64 answer on a factor in the precision asked for: an f32 factor
/// refined, replaced by an f64 factor the first time its refinement stalls (the rule the
/// compliance follows too, `system::reduce`).
pub struct DoubleAnswers<'k> {
    k: &'k SparseColMat<usize, f64>,
    fill: &'k Fill,
    par: Par,
    method: Method,
    mixed: Option<MixedFactorization<'k>>,
    double: Option<Factorization>,
}

impl<'k> DoubleAnswers<'k> {
    /// Factorise the lower-triangle matrix `k` with `method` in `precision`.
    pub fn new(
        k: &'k SparseColMat<usize, f64>,
        fill: &'k Fill,
        par: Par,
        method: Method,
        precision: Precision,
    ) -> Result<DoubleAnswers<'k>, FemError> {
        let (mixed, double) = match precision {
            Precision::Mixed => (Some(factorize_mixed(k, fill, par, method)?), None),
            Precision::Double => (None, Some(factorize_with(k, fill, par, method)?)),
        };
        Ok(DoubleAnswers {
            k,
            fill,
            par,
            method,
            mixed,
            double,
        })
    }

    /// Solve K X = B for every column of `rhs` in place: the refinement steps taken on the
    /// f32 factor, or None when the f64 factor solved.
    pub fn solve_in_place(&mut self, rhs: &mut Mat<f64>) -> Result<Option<usize>, FemError> {
        if let Some(mixed) = &self.mixed {
            match mixed.solve_in_place(rhs) {
                Ok(steps) => return Ok(Some(steps)),
                Err(_) => self.mixed = None,
            }
        }
        if self.double.is_none() {
            self.double = Some(factorize_with(self.k, self.fill, self.par, self.method)?);
        }
        self.double
            .as_ref()
            .expect("factorised")
            .solve_in_place(rhs);
        Ok(None)
    }
}

fn column_max(a: &Mat<f64>, j: usize) -> f64 {
    (0..a.nrows()).map(|i| a[(i, j)].abs()).fold(0.0, f64::max)
}

/// r = b - K x, K symmetric and stored as its lower triangle: a column per thread, each in a
/// fixed order (the same bits on any number of threads).
fn residual(k: &SparseColMat<usize, f64>, x: &Mat<f64>, b: &Mat<f64>, r: &mut Mat<f64>) {
    let n = x.nrows();
    let columns: Vec<Vec<f64>> = (0..x.ncols())
        .into_par_iter()
        .map(|c| {
            let xc: Vec<f64> = (0..n).map(|i| x[(i, c)]).collect();
            let mut rc: Vec<f64> = (0..n).map(|i| b[(i, c)]).collect();
            for j in 0..k.ncols() {
                let mut below = 0.0;
                for (&i, &a) in k.row_idx_of_col_raw(j).iter().zip(k.val_of_col(j)) {
                    rc[i] -= a * xc[j];
                    if i != j {
                        below += a * xc[i];
                    }
                }
                rc[j] -= below;
            }
            rc
        })
        .collect();
    for (c, rc) in columns.iter().enumerate() {
        for (i, v) in rc.iter().enumerate() {
            r[(i, c)] = *v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assembly::factor::factorize_with;
    use faer::sparse::Triplet;

    /// A 1D Laplacian with a spring to ground, lower triangle: kappa grows as (n / pi)^2 /
    /// ground, so `ground` sets how hard it is for an f32 factor.
    fn laplacian(n: usize, ground: f64) -> SparseColMat<usize, f64> {
        let mut t = Vec::new();
        for i in 0..n {
            t.push(Triplet::new(i, i, 2.0 + ground));
            if i + 1 < n {
                t.push(Triplet::new(i + 1, i, -1.0));
            }
        }
        SparseColMat::try_new_from_triplets(n, n, &t).unwrap()
    }

    /// A well-conditioned matrix refines to the f64 solve within a few ulps of its largest
    /// entry, in a handful of steps.
    #[test]
    fn refinement_reaches_the_double_precision_solve() {
        let n = 400;
        let k = laplacian(n, 1e-2);
        let fill = Fill::Permutation((0..n).collect());
        let exact = factorize_with(&k, &fill, Par::Seq, Method::Llt).unwrap();
        let mixed = factorize_mixed(&k, &fill, Par::Seq, Method::Llt).unwrap();
        let b = Mat::<f64>::from_fn(n, 3, |i, j| ((i * (j + 3)) % 17) as f64 - 8.0);
        let (mut x64, mut x32) = (b.clone(), b.clone());
        exact.solve_in_place(&mut x64);
        let steps = mixed
            .solve_in_place(&mut x32)
            .unwrap_or_else(|s| panic!("{s:?}"));
        assert!((2..=6).contains(&steps), "{steps} steps");
        for j in 0..3 {
            let scale = column_max(&x64, j);
            for i in 0..n {
                let e = (x32[(i, j)] - x64[(i, j)]).abs() / scale;
                assert!(e < 1e-13, "column {j} row {i}: {e:e}");
            }
        }
    }

    /// `DoubleAnswers` on a matrix an f32 factor cannot refine falls back to an f64 factor and
    /// gives its answer to the bit; on one it can, the refined answer, with its steps.
    #[test]
    fn double_answers_fall_back_to_an_f64_factor_when_refinement_stalls() {
        for (n, ground, refines) in [(400, 1e-2, true), (20_000, 1e-14, false)] {
            let k = laplacian(n, ground);
            let fill = Fill::Permutation((0..n).collect());
            let b = Mat::<f64>::from_fn(n, 2, |i, j| ((i + 7 * j) % 5) as f64 - 2.0);
            let mut exact = b.clone();
            factorize_with(&k, &fill, Par::Seq, Method::Llt)
                .unwrap()
                .solve_in_place(&mut exact);
            let mut answers =
                DoubleAnswers::new(&k, &fill, Par::Seq, Method::Llt, Precision::Mixed).unwrap();
            let mut x = b.clone();
            let steps = answers.solve_in_place(&mut x).unwrap();
            assert_eq!(steps.is_some(), refines, "n {n}: {steps:?}");
            if refines {
                let scale = column_max(&exact, 0).max(column_max(&exact, 1));
                let e = (0..2)
                    .flat_map(|j| (0..n).map(move |i| (i, j)))
                    .map(|(i, j)| (x[(i, j)] - exact[(i, j)]).abs())
                    .fold(0.0, f64::max);
                assert!(e < 1e-13 * scale, "n {n}: {e:e}");
            } else {
                assert!(x == exact, "the fall-back is the f64 solve itself");
                // Once fallen back, it stays on the f64 factor.
                let mut again = b.clone();
                assert_eq!(answers.solve_in_place(&mut again).unwrap(), None);
                assert!(again == exact);
            }
        }
    }

    /// A matrix definite in f64 whose f32 rounding is singular, [[1, 1], [1, 1 + 1e-9]]: the
    /// f32 factorisation fails, and `Factor` (at its first factorisation and at a refactor
    /// of a matrix that f32 handled) falls back to an f64 factor, whose solve is exact.
    #[test]
    fn a_factor_f32_cannot_make_is_made_in_f64() {
        let matrix = |corner: f64| {
            let t = [
                Triplet::new(0, 0, 1.0),
                Triplet::new(1, 0, 1.0),
                Triplet::new(1, 1, corner),
            ];
            SparseColMat::try_new_from_triplets(2, 2, &t).unwrap()
        };
        let (good, bad) = (matrix(2.0), matrix(1.0 + 1e-9));
        let fill = Fill::Permutation(vec![0, 1]);
        assert!(SingleFactorization::new(&bad, &fill, Par::Seq, Method::Llt).is_err());
        let solve = |f: &Factor| {
            let mut x = Mat::<f64>::from_fn(2, 1, |i, _| [2.0, 2.0 + 1e-9][i]);
            f.solve_approx(&mut x);
            (x[(0, 0)], x[(1, 0)])
        };
        let first = Factor::new(&bad, &fill, Par::Seq, Method::Llt, Precision::Mixed).unwrap();
        assert_eq!(first.precision(), Precision::Double);
        let later = Factor::new(&good, &fill, Par::Seq, Method::Llt, Precision::Mixed).unwrap();
        assert_eq!(later.precision(), Precision::Mixed);
        let later = later.refactor(&bad).unwrap();
        assert_eq!(later.precision(), Precision::Double);
        // x = (1, 1) solves it; the f64 factor of a matrix of condition 4e9 gets it to ~1e-7.
        for f in [&first, &later] {
            let (x0, x1) = solve(f);
            assert!(
                (x0 - 1.0).abs() < 1e-6 && (x1 - 1.0).abs() < 1e-6,
                "{x0} {x1}"
            );
        }
    }

    /// kappa beyond 1 / eps_f32 (here 4 n^2 / pi^2 = 1.6e9): the refinement stalls and says
    /// so, leaving the right-hand side as it was.
    #[test]
    fn refinement_of_an_ill_conditioned_matrix_stalls() {
        let n = 20_000;
        let k = laplacian(n, 1e-14);
        let fill = Fill::Permutation((0..n).collect());
        let mixed = factorize_mixed(&k, &fill, Par::Seq, Method::Llt).unwrap();
        let b = Mat::<f64>::from_fn(n, 1, |i, _| (i % 5) as f64);
        let mut x = b.clone();
        let stalled = mixed.solve_in_place(&mut x).unwrap_err();
        assert!(stalled.steps <= MAX_REFINEMENT_STEPS);
        assert!(x == b);
    }
}
