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
        let w = Self::width(self.lower, self.upper);
        // Row i's column j is at i * w + (j + kl - i): column k of row k + m at kl - m, and
        // row k's columns k..=k + reach at kl..=kl + reach.
        for k in 0..n {
            let rows = (k + kl).min(n - 1) - k;
            let cols = (k + reach).min(n - 1) - k;
            let mut pivot = 0;
            for m in 1..=rows {
                if self.data[(k + m) * w + kl - m].abs()
                    > self.data[(k + pivot) * w + kl - pivot].abs()
                {
                    pivot = m;
                }
            }
            let a_kk = self.data[(k + pivot) * w + kl - pivot];
            if a_kk == 0.0 || !a_kk.is_finite() {
                return Err(Singular { column: k });
            }
            if pivot != 0 {
                let (top, rest) = self.data.split_at_mut((k + pivot) * w);
                let row_k = &mut top[k * w + kl..k * w + kl + cols + 1];
                let row_p = &mut rest[kl - pivot..kl - pivot + cols + 1];
                row_k.swap_with_slice(row_p);
                b.swap(k + pivot, k);
            }
            let (top, rest) = self.data.split_at_mut((k + 1) * w);
            let row_k = &top[k * w + kl..k * w + kl + cols + 1];
            for m in 1..=rows {
                let row_r = &mut rest[(m - 1) * w + kl - m..(m - 1) * w + kl - m + cols + 1];
                let l = row_r[0] / a_kk;
                if l == 0.0 {
                    continue;
                }
                row_r[0] = 0.0;
                for (x, y) in row_r[1..].iter_mut().zip(&row_k[1..]) {
                    *x -= l * y;
                }
                b[k + m] -= l * b[k];
            }
        }
        for k in (0..n).rev() {
            let cols = (k + reach).min(n - 1) - k;
            let row = &self.data[k * w + kl..k * w + kl + cols + 1];
            let s: f64 = (row[1..].iter().zip(&b[k + 1..k + 1 + cols]))
                .map(|(a, x)| a * x)
                .sum();
            b[k] = (b[k] - s) / row[0];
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
