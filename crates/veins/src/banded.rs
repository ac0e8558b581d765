//! A banded matrix and its LU factorisation with partial pivoting (the scheme of LAPACK's
//! `dgbtrf`/`dgbtrs`, for one right-hand side): the vein's implicit system couples each unknown
//! to its two neighbours on either side, so a line of N cells costs O(N) per Newton iteration.

/// An n x n matrix with `lower` sub- and `upper` super-diagonals, room left for the fill of
/// pivoting (`lower` more super-diagonals).
#[derive(Debug, Clone)]
pub struct Banded {
    n: usize,
    lower: usize,
    upper: usize,
    /// Row i holds columns i - lower ..= i + lower + upper.
    data: Vec<f64>,
}

/// A zero pivot: the matrix is singular (to working precision).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Singular {
    /// The column with no pivot.
    pub column: usize,
}

impl Banded {
    /// A zero matrix.
    pub fn zeros(n: usize, lower: usize, upper: usize) -> Self {
        Banded {
            n,
            lower,
            upper,
            data: vec![0.0; n * Self::width(lower, upper)],
        }
    }

    fn width(lower: usize, upper: usize) -> usize {
        2 * lower + upper + 1
    }

    /// Order n.
    pub fn order(&self) -> usize {
        self.n
    }

    /// Every entry to zero, keeping the storage.
    pub fn clear(&mut self) {
        self.data.fill(0.0);
    }

    fn index(&self, i: usize, j: usize) -> usize {
        debug_assert!(j + self.lower >= i && j <= i + self.lower + self.upper);
        i * Self::width(self.lower, self.upper) + (j + self.lower - i)
    }

    /// Entry (i, j); zero outside the band.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        if j + self.lower < i || j > i + self.upper {
            0.0
        } else {
            self.data[self.index(i, j)]
        }
    }

    /// Adds `value` to entry (i, j), which must lie in the band.
    pub fn add(&mut self, i: usize, j: usize, value: f64) {
        assert!(
            j + self.lower >= i && j <= i + self.upper,
            "({i}, {j}) outside the band"
        );
        let k = self.index(i, j);
        self.data[k] += value;
    }

    /// Solves `A x = b` in place (b becomes x), overwriting A with its factors.
    pub fn solve_in_place(&mut self, b: &mut [f64]) -> Result<(), Singular> {
        let (n, kl) = (self.n, self.lower);
        let reach = self.lower + self.upper;
        for k in 0..n {
            let last_row = (k + kl).min(n - 1);
            let last_col = (k + reach).min(n - 1);
            let pivot = (k..=last_row)
                .max_by(|&r, &s| {
                    let (x, y) = (self.data[self.index(r, k)], self.data[self.index(s, k)]);
                    x.abs().total_cmp(&y.abs())
                })
                .expect("a row");
            let a_kk = self.data[self.index(pivot, k)];
            if a_kk == 0.0 || !a_kk.is_finite() {
                return Err(Singular { column: k });
            }
            if pivot != k {
                for j in k..=last_col {
                    let (p, q) = (self.index(pivot, j), self.index(k, j));
                    self.data.swap(p, q);
                }
                b.swap(pivot, k);
            }
            for r in k + 1..=last_row {
                let rk = self.index(r, k);
                let l = self.data[rk] / a_kk;
                if l == 0.0 {
                    continue;
                }
                self.data[rk] = 0.0;
                for j in k + 1..=last_col {
                    let kj = self.data[self.index(k, j)];
                    let rj = self.index(r, j);
                    self.data[rj] -= l * kj;
                }
                b[r] -= l * b[k];
            }
        }
        for k in (0..n).rev() {
            let last_col = (k + reach).min(n - 1);
            let mut s = b[k];
            for j in k + 1..=last_col {
                s -= self.data[self.index(k, j)] * b[j];
            }
            b[k] = s / self.data[self.index(k, k)];
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against a dense Gaussian elimination of the same matrix, one that needs pivoting (a zero
    /// first diagonal).
    #[test]
    fn solves_as_dense_elimination_does() {
        let n = 9;
        let (kl, ku) = (2, 2);
        let mut band = Banded::zeros(n, kl, ku);
        let mut dense = vec![vec![0.0; n]; n];
        for i in 0..n {
            for j in i.saturating_sub(kl)..=(i + ku).min(n - 1) {
                let v = if i == j && i == 0 {
                    0.0
                } else {
                    ((i * 7 + j * 3) % 11) as f64 - 4.5 + if i == j { 1.0 } else { 0.0 }
                };
                band.add(i, j, v);
                dense[i][j] = v;
            }
        }
        let b: Vec<f64> = (0..n).map(|i| (i as f64).sin() + 1.0).collect();
        let mut x = b.clone();
        band.solve_in_place(&mut x).unwrap();
        for i in 0..n {
            let r: f64 = (0..n).map(|j| dense[i][j] * x[j]).sum::<f64>() - b[i];
            assert!(r.abs() < 1e-12, "row {i}: {r}");
        }
    }

    #[test]
    fn a_zero_column_is_singular() {
        let mut band = Banded::zeros(3, 1, 1);
        band.add(0, 0, 1.0);
        band.add(2, 2, 1.0);
        assert_eq!(
            band.solve_in_place(&mut [1.0; 3]),
            Err(Singular { column: 1 })
        );
    }
}
