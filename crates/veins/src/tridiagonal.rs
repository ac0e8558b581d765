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
    /// After [`Tridiagonal::factor`], column k's elimination: its multiplier, and whether
    /// rows k and k + 1 were interchanged.
    multipliers: Vec<(f64, bool)>,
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
            multipliers: vec![(0.0, false); n],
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

    /// Solves `A x = b` in place (b becomes x), overwriting A with its factors: [`Self::factor`]
    /// then [`Self::solve`].
    pub fn solve_in_place(&mut self, b: &mut [f64]) -> Result<(), Singular> {
        self.factor()?;
        self.solve(b);
        Ok(())
    }

    /// Factors A in place, so that [`Self::solve`] solves for any number of right-hand sides
    /// at the cost of one substitution each (a network's line solves for its residual and for
    /// one sensitivity per joined end with one factorisation).
    ///
    /// Column k's pivot is the larger of rows k and k + 1 (only they reach it). After an
    /// interchange row k reaches column k + 2, kept in `lower[k]` (free by then); the pivots'
    /// reciprocals replace the diagonal so the back substitution multiplies; each column's
    /// multiplier and interchange are kept for the forward substitution.
    pub fn factor(&mut self) -> Result<(), Singular> {
        let n = self.order();
        let (lower, diagonal, upper) = (&mut self.lower, &mut self.diagonal, &mut self.upper);
        // Column k's pivot candidate, carried in a register from the elimination that made it.
        let mut pivot = diagonal[0];
        for k in 0..n - 1 {
            let (below, diagonal_next) = (lower[k + 1], diagonal[k + 1]);
            if pivot.abs() >= below.abs() {
                // No interchange: row k + 1 -= l row k.
                if pivot == 0.0 || !pivot.is_finite() {
                    return Err(Singular { column: k });
                }
                let inverse = 1.0 / pivot;
                let l = below * inverse;
                (diagonal[k], lower[k]) = (inverse, 0.0);
                self.multipliers[k] = (l, false);
                pivot = diagonal_next - l * upper[k];
            } else {
                // Rows k and k + 1 interchanged: the old row k + 1 (below, its diagonal, its
                // right) becomes the pivot row, reaching column k + 2.
                if !below.is_finite() {
                    return Err(Singular { column: k });
                }
                let inverse = 1.0 / below;
                let l = pivot * inverse;
                let right_k = upper[k];
                let far = if k + 2 < n { upper[k + 1] } else { 0.0 };
                diagonal[k] = inverse;
                upper[k] = diagonal_next;
                lower[k] = far;
                if k + 2 < n {
                    upper[k + 1] = -l * far;
                }
                self.multipliers[k] = (l, true);
                pivot = right_k - l * diagonal_next;
            }
        }
        if pivot == 0.0 || !pivot.is_finite() {
            return Err(Singular { column: n - 1 });
        }
        diagonal[n - 1] = 1.0 / pivot;
        Ok(())
    }

    /// Solves `A x = b` in place (b becomes x) with the factors of the last [`Self::factor`].
    pub fn solve(&self, b: &mut [f64]) {
        self.solve_lanes(b.as_chunks_mut::<1>().0);
    }

    /// Solves `A X = B` in place for `L` right-hand sides side by side (row i of every one in
    /// `b[i]`), with the factors of the last [`Self::factor`]. The substitutions are chains of
    /// dependent multiply-adds, so solving the lanes together costs about what one costs; each
    /// lane's arithmetic is exactly a lone solve's.
    pub fn solve_lanes<const L: usize>(&self, b: &mut [[f64; L]]) {
        let n = self.order();
        assert_eq!(b.len(), n, "one right-hand side row per matrix row");
        let (lower, diagonal, upper) = (&self.lower, &self.diagonal, &self.upper);
        // Forward: row k's value is carried in registers to the next column (through memory,
        // the store and reload would lengthen the dependent chain). The lanes are plain loops
        // over `L`: `array::from_fn`'s closure was not inlined.
        let mut carry = b[0];
        for (k, &(l, interchanged)) in self.multipliers[..n - 1].iter().enumerate() {
            let next = b[k + 1];
            let (top, bottom) = if interchanged {
                (next, carry)
            } else {
                (carry, next)
            };
            b[k] = top;
            for c in 0..L {
                carry[c] = bottom[c] - l * top[c];
            }
        }
        // Back: x_k = (b_k - upper_k x_{k+1} - lower_k x_{k+2}) / pivot_k, the two carried.
        let mut x1 = carry;
        for x in &mut x1 {
            *x *= diagonal[n - 1];
        }
        b[n - 1] = x1;
        if n < 2 {
            return;
        }
        let mut x2 = x1;
        for c in 0..L {
            x1[c] = (b[n - 2][c] - upper[n - 2] * x2[c]) * diagonal[n - 2];
        }
        b[n - 2] = x1;
        for k in (0..n - 2).rev() {
            let mut x = b[k];
            for c in 0..L {
                x[c] = (x[c] - upper[k] * x1[c] - lower[k] * x2[c]) * diagonal[k];
            }
            b[k] = x;
            (x2, x1) = (x1, x);
        }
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

    /// One factorisation serves several right-hand sides: three solved side by side are
    /// each, bit for bit, a lone solve's answer, and each satisfies the dense system.
    #[test]
    fn side_by_side_solves_are_lone_solves() {
        let n = 7;
        let mut m = Tridiagonal::zeros(n);
        let mut dense = vec![vec![0.0; n]; n];
        for i in 0..n {
            // Off-diagonals larger than the diagonal on odd rows: interchanges happen.
            let d = if i % 2 == 1 { 0.3 } else { 4.0 + i as f64 };
            let row = [1.0 + 0.1 * i as f64, d, -2.0 + 0.2 * i as f64];
            m.set_row(i, row);
            for j in i.saturating_sub(1)..=(i + 1).min(n - 1) {
                dense[i][j] = row[j + 1 - i];
            }
        }
        m.factor().unwrap();
        let columns: Vec<Vec<f64>> = (0..3)
            .map(|c| (0..n).map(|i| ((i + 3 * c) as f64).cos()).collect())
            .collect();
        let mut lanes: Vec<[f64; 3]> = (0..n)
            .map(|i| [columns[0][i], columns[1][i], columns[2][i]])
            .collect();
        m.solve_lanes(&mut lanes);
        for (c, b) in columns.iter().enumerate() {
            let mut x = b.clone();
            m.solve(&mut x);
            for i in 0..n {
                assert_eq!(x[i].to_bits(), lanes[i][c].to_bits(), "lane {c}, row {i}");
            }
            assert!(dense_residual(&dense, &x, b) < 1e-12, "lane {c}");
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
