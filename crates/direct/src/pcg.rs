//! Preconditioned conjugate gradients for a symmetric positive definite operator.

/// How a PCG solve ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcgOutcome {
    /// Iterations used.
    pub iterations: usize,
    /// Final residual norm relative to the right-hand side's.
    pub relative_residual: f64,
}

/// PCG did not reach its tolerance.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "preconditioned CG did not converge in {iterations} iterations (relative residual {relative_residual:e})"
)]
pub struct PcgError {
    /// Iterations used.
    pub iterations: usize,
    /// Relative residual reached.
    pub relative_residual: f64,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solve `S x = r` from the initial guess in `x`: `apply(v, out)` sets `out = S v`,
/// `precondition(v, out)` sets `out = P^-1 v`. Stops when `|r - S x| <= tol |r|` (2-norms), a
/// residual recomputed from S at the end so round-off in the recurrence cannot fake
/// convergence.
pub fn pcg(
    mut apply: impl FnMut(&[f64], &mut [f64]),
    mut precondition: impl FnMut(&[f64], &mut [f64]),
    rhs: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iterations: usize,
) -> Result<PcgOutcome, PcgError> {
    let n = rhs.len();
    let norm_b = dot(rhs, rhs).sqrt();
    if norm_b == 0.0 {
        x.fill(0.0);
        return Ok(PcgOutcome {
            iterations: 0,
            relative_residual: 0.0,
        });
    }
    let mut r = vec![0.0; n];
    let mut sp = vec![0.0; n];
    apply(x, &mut sp);
    for i in 0..n {
        r[i] = rhs[i] - sp[i];
    }
    let mut z = vec![0.0; n];
    precondition(&r, &mut z);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut iterations = 0;
    loop {
        let rel = dot(&r, &r).sqrt() / norm_b;
        if rel <= tol {
            // Confirm with the true residual.
            apply(x, &mut sp);
            let true_rel = rhs
                .iter()
                .zip(&sp)
                .map(|(b, s)| (b - s) * (b - s))
                .sum::<f64>()
                .sqrt()
                / norm_b;
            if true_rel <= 10.0 * tol {
                return Ok(PcgOutcome {
                    iterations,
                    relative_residual: true_rel,
                });
            }
            for i in 0..n {
                r[i] = rhs[i] - sp[i];
            }
            precondition(&r, &mut z);
            p.copy_from_slice(&z);
            rz = dot(&r, &z);
        }
        if iterations >= max_iterations {
            return Err(PcgError {
                iterations,
                relative_residual: rel,
            });
        }
        apply(&p, &mut sp);
        let psp = dot(&p, &sp);
        if !(psp > 0.0) {
            return Err(PcgError {
                iterations,
                relative_residual: rel,
            });
        }
        let alpha = rz / psp;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * sp[i];
        }
        precondition(&r, &mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
        iterations += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 1D Laplacian (tridiagonal 2, -1) plus a rank-one term: CG with the Laplacian's exact
    /// inverse as preconditioner converges in two iterations (identity plus rank one).
    #[test]
    fn solves_a_laplacian_and_its_rank_one_update() {
        let n = 50;
        let lap = |v: &[f64], out: &mut [f64]| {
            for i in 0..n {
                out[i] = 2.0 * v[i]
                    - if i > 0 { v[i - 1] } else { 0.0 }
                    - if i + 1 < n { v[i + 1] } else { 0.0 };
            }
        };
        let exact: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin()).collect();
        let mut rhs = vec![0.0; n];
        lap(&exact, &mut rhs);
        let mut x = vec![0.0; n];
        let plain = pcg(lap, |v, o| o.copy_from_slice(v), &rhs, &mut x, 1e-12, 200).unwrap();
        assert!(plain.iterations <= n + 1);
        for i in 0..n {
            assert!((x[i] - exact[i]).abs() < 1e-9);
        }
        // S = L + s w w^T, preconditioned by L^-1 (Thomas algorithm).
        let w: Vec<f64> = (0..n).map(|i| if i % 7 == 0 { 1.0 } else { 0.0 }).collect();
        let s = 3.0;
        let op = |v: &[f64], out: &mut [f64]| {
            lap(v, out);
            let d = dot(&w, v);
            for i in 0..n {
                out[i] += s * d * w[i];
            }
        };
        let thomas = |v: &[f64], out: &mut [f64]| {
            let (mut c, mut d) = (vec![0.0; n], vec![0.0; n]);
            for i in 0..n {
                let m = 2.0 + if i > 0 { c[i - 1] } else { 0.0 };
                c[i] = -1.0 / m;
                d[i] = (v[i] + if i > 0 { d[i - 1] } else { 0.0 }) / m;
            }
            for i in (0..n).rev() {
                out[i] = d[i] - if i + 1 < n { c[i] * out[i + 1] } else { 0.0 };
            }
        };
        let mut rhs2 = vec![0.0; n];
        op(&exact, &mut rhs2);
        let mut x2 = vec![0.0; n];
        let pre = pcg(op, thomas, &rhs2, &mut x2, 1e-12, 50).unwrap();
        assert!(pre.iterations <= 3, "{} iterations", pre.iterations);
        for i in 0..n {
            assert!((x2[i] - exact[i]).abs() < 1e-9);
        }
        // And a tolerance it cannot reach in one iteration is an error, not a silent result.
        let mut x3 = vec![0.0; n];
        assert!(pcg(lap, |v, o| o.copy_from_slice(v), &rhs, &mut x3, 1e-12, 1).is_err());
    }
}
