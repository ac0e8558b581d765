//! LU factorisation with partial pivoting for the few-by-few matrices of the reduced system
//! (n = number of bladders). Written out because it runs inside every right-hand-side evaluation,
//! where a general dense library's per-call overhead would cost more than the arithmetic.

/// A factorised n x n matrix (row-major LU with row pivots).
#[derive(Debug, Clone, Default)]
pub struct SmallLu {
    n: usize,
    lu: Vec<f64>,
    piv: Vec<usize>,
}

/// The matrix is singular to working precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Singular;

impl SmallLu {
    /// Factorise the row-major `a` (n x n).
    pub fn factor(a: &[f64], n: usize) -> Result<SmallLu, Singular> {
        let mut s = SmallLu {
            n,
            lu: a.to_vec(),
            piv: vec![0; n],
        };
        s.refactor()?;
        Ok(s)
    }

    /// Factorise in place the matrix currently in `self.lu`.
    fn refactor(&mut self) -> Result<(), Singular> {
        let n = self.n;
        let lu = &mut self.lu;
        let scale = lu.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for col in 0..n {
            let mut p = col;
            for r in col + 1..n {
                if lu[r * n + col].abs() > lu[p * n + col].abs() {
                    p = r;
                }
            }
            self.piv[col] = p;
            if !(lu[p * n + col].abs() > 1e-14 * scale) {
                return Err(Singular);
            }
            if p != col {
                for c in 0..n {
                    lu.swap(p * n + c, col * n + c);
                }
            }
            let d = lu[col * n + col];
            for r in col + 1..n {
                let f = lu[r * n + col] / d;
                lu[r * n + col] = f;
                for c in col + 1..n {
                    lu[r * n + c] -= f * lu[col * n + c];
                }
            }
        }
        Ok(())
    }

    /// Overwrite with a new matrix of the same size and factorise it.
    pub fn factor_in_place(&mut self, a: &[f64]) -> Result<(), Singular> {
        self.lu.copy_from_slice(a);
        self.refactor()
    }

    /// Solve `A x = b` in place.
    pub fn solve(&self, b: &mut [f64]) {
        let n = self.n;
        for col in 0..n {
            b.swap(col, self.piv[col]);
        }
        for r in 0..n {
            let mut acc = b[r];
            for c in 0..r {
                acc -= self.lu[r * n + c] * b[c];
            }
            b[r] = acc;
        }
        for r in (0..n).rev() {
            let mut acc = b[r];
            for c in r + 1..n {
                acc -= self.lu[r * n + c] * b[c];
            }
            b[r] = acc / self.lu[r * n + r];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_pivoting_system_and_flags_singular() {
        let a = [0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0];
        let x = [1.0, -2.0, 0.5];
        let mut b: Vec<f64> = (0..3)
            .map(|r| (0..3).map(|c| a[r * 3 + c] * x[c]).sum())
            .collect();
        SmallLu::factor(&a, 3).unwrap().solve(&mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14, "{b:?}");
        }
        assert_eq!(
            SmallLu::factor(&[1.0, 2.0, 2.0, 4.0], 2).unwrap_err(),
            Singular
        );
    }
}
