//! A tridiagonal matrix and its solution by Gaussian elimination with partial pivoting (the
//! scheme of LAPACK's `dgtsv`): the vein's Newton update, its areas eliminated, couples each
//! face's flow to its two neighbours only ([`crate::flow`]), so a line of N cells costs O(N)
//! per iteration.

/// An n x n tridiagonal matrix, row by row.
#[derive(Debug, Clone)]
pub struct Tridiagonal {
    /// Row i's entry left of the diagonal (column i - 1; `lower[0]` unused); after a solve,
    /// the fill of row i in column i + 2 where rows i and i + 1 were interchanged (else 0).
    lower: Vec<f64>,
    diagonal: Vec<f64>,
    /// Row i's entry right of the diagonal (column i + 1; the last unused).
    upper: Vec<f64>,
}

/// A zero pivot: the matrix is singular (to working precision).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Singular {
    /// The column with no pivot.
    pub column: usize,
}

impl Tridiagonal {
    /// A zero matrix of order `n` (at least 1).
    pub fn zeros(n: usize) -> Self {
        assert!(n >= 1, "a matrix of order at least 1");
        Tridiagonal {
            lower: vec![0.0; n],
            diagonal: vec![0.0; n],
            upper: vec![0.0; n],
        }
    }

    /// Order n.
    pub fn order(&self) -> usize {
        self.diagonal.len()
    }

    /// Row `i`: its entries in columns i - 1, i and i + 1 (those outside the matrix ignored).
    pub fn set_row(&mut self, i: usize, [left, diagonal, right]: [f64; 3]) {
        self.lower[i] = left;
        self.diagonal[i] = diagonal;
        self.upper[i] = right;
    }

    /// Solves `A x = b` in place (b becomes x), overwriting A with its factors.
    ///
    /// Column k's pivot is the larger of rows k and k + 1 (only they reach it). After an
    /// interchange row k reaches column k + 2, kept in `lower[k]` (free by then); the pivots'
    /// reciprocals replace the diagonal so the back substitution multiplies.
    pub fn solve_in_place(&mut self, b: &mut [f64]) -> Result<(), Singular> {
        let n = self.order();
        assert_eq!(b.len(), n, "one right-hand side entry per row");
        let (lower, diagonal, upper) = (&mut self.lower, &mut self.diagonal, &mut self.upper);
        for k in 0..n - 1 {
            let below = lower[k + 1];
            if diagonal[k].abs() >= below.abs() {
                // No interchange: row k + 1 -= l row k.
                if diagonal[k] == 0.0 || !diagonal[k].is_finite() {
                    return Err(Singular { column: k });
                }
                let inverse = 1.0 / diagonal[k];
                let l = below * inverse;
                diagonal[k + 1] -= l * upper[k];
                b[k + 1] -= l * b[k];
                (diagonal[k], lower[k]) = (inverse, 0.0);
            } else {
                // Rows k and k + 1 interchanged: the old row k + 1 (below, its diagonal, its
                // right) becomes the pivot row, reaching column k + 2.
                if !below.is_finite() {
                    return Err(Singular { column: k });
                }
                let inverse = 1.0 / below;
                let l = diagonal[k] * inverse;
                let (right_k, diagonal_next) = (upper[k], diagonal[k + 1]);
                let far = if k + 2 < n { upper[k + 1] } else { 0.0 };
                diagonal[k] = inverse;
                upper[k] = diagonal_next;
                lower[k] = far;
                diagonal[k + 1] = right_k - l * diagonal_next;
                if k + 2 < n {
                    upper[k + 1] = -l * far;
                }
                b.swap(k, k + 1);
                b[k + 1] -= l * b[k];
            }
        }
        let last = diagonal[n - 1];
        if last == 0.0 || !last.is_finite() {
            return Err(Singular { column: n - 1 });
        }
        diagonal[n - 1] = 1.0 / last;
        b[n - 1] *= diagonal[n - 1];
        if n >= 2 {
            b[n - 2] = (b[n - 2] - upper[n - 2] * b[n - 1]) * diagonal[n - 2];
        }
        for k in (0..n.saturating_sub(2)).rev() {
            b[k] = (b[k] - upper[k] * b[k + 1] - lower[k] * b[k + 2]) * diagonal[k];
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense_residual(a: &[Vec<f64>], x: &[f64], b: &[f64]) -> f64 {
        (0..b.len())
            .map(|i| ((0..b.len()).map(|j| a[i][j] * x[j]).sum::<f64>() - b[i]).abs())
            .fold(0.0, f64::max)
    }

    /// The solution satisfies the dense system, for matrices that need interchanges (a zero
    /// first diagonal, off-diagonals larger than the diagonal) and ones that do not, at every
    /// order from 1 to 9.
    #[test]
    fn solves_the_dense_system() {
        for n in 1..=9 {
            for dominant in [false, true] {
                let mut m = Tridiagonal::zeros(n);
                let mut dense = vec![vec![0.0; n]; n];
                for i in 0..n {
                    let entry = |j: usize| {
                        let v = ((i * 7 + j * 3) % 11) as f64 - 4.5;
                        if i == j {
                            if dominant {
                                12.0 + v
                            } else if i == 0 {
                                0.0
                            } else {
                                v
                            }
                        } else {
                            v
                        }
                    };
                    let row = [
                        if i > 0 { entry(i - 1) } else { 0.0 },
                        entry(i),
                        if i + 1 < n { entry(i + 1) } else { 0.0 },
                    ];
                    m.set_row(i, row);
                    for j in i.saturating_sub(1)..=(i + 1).min(n - 1) {
                        dense[i][j] = row[j + 1 - i];
                    }
                }
                if n == 1 && !dominant {
                    continue; // the 1 x 1 zero matrix: singular, below
                }
                let b: Vec<f64> = (0..n).map(|i| (i as f64).sin() + 1.0).collect();
                let mut x = b.clone();
                m.solve_in_place(&mut x).unwrap();
                let r = dense_residual(&dense, &x, &b);
                assert!(r < 1e-12, "order {n}, dominant {dominant}: residual {r}");
            }
        }
    }

    #[test]
    fn a_zero_column_is_singular() {
        let mut m = Tridiagonal::zeros(3);
        m.set_row(0, [0.0, 1.0, 0.0]);
        m.set_row(2, [0.0, 1.0, 0.0]);
        assert_eq!(m.solve_in_place(&mut [1.0; 3]), Err(Singular { column: 1 }));
        let mut zero = Tridiagonal::zeros(1);
        assert_eq!(zero.solve_in_place(&mut [1.0]), Err(Singular { column: 0 }));
    }
}
