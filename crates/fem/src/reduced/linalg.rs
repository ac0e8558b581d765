//! The small dense algebra the stages share: dot products, the projections `P^T K P` that
//! skip P's zero blocks, and a dense solve.

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(super) fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Phi's rows over the unknowns `idx` (zero where a support holds one), row-major, m columns.
pub(super) fn local_basis(phi: &[Vec<f64>], idx: &[Option<usize>]) -> Vec<f64> {
    let m = phi.len();
    let mut out = vec![0.0; idx.len() * m];
    for (r, g) in idx.iter().enumerate() {
        if let Some(g) = g {
            for (j, p) in phi.iter().enumerate() {
                out[r * m + j] = p[*g];
            }
        }
    }
    out
}

/// Each row's span of columns `[lo, hi)` outside which a d x m basis P is zero. In the mixed
/// form a row is a displacement's or a pressure's, and only that kind of mode has entries in
/// it: half of each row, which the projections below skip.
pub(super) fn row_spans(p: &[f64], d: usize, m: usize) -> Vec<(usize, usize)> {
    (0..d)
        .map(|r| {
            let row = &p[r * m..(r + 1) * m];
            match row.iter().position(|x| *x != 0.0) {
                Some(lo) => (
                    lo,
                    m - row.iter().rev().position(|x| *x != 0.0).unwrap_or(0),
                ),
                None => (0, 0),
            }
        })
        .collect()
}

/// `K P` (d x m) for a d x m basis P and a d x d matrix K (row-major), over P's row spans.
pub(super) fn times_basis(
    p: &[f64],
    k: &[f64],
    d: usize,
    m: usize,
    spans: &[(usize, usize)],
) -> Vec<f64> {
    let mut kp = vec![0.0; d * m];
    for r in 0..d {
        let out = &mut kp[r * m..(r + 1) * m];
        for (c, &(lo, hi)) in spans.iter().enumerate() {
            let krc = k[r * d + c];
            if krc == 0.0 {
                continue;
            }
            for (o, x) in out[lo..hi].iter_mut().zip(&p[c * m + lo..c * m + hi]) {
                *o += krc * x;
            }
        }
    }
    kp
}

/// `P^T K P` for a d x m basis P and a d x d matrix K (row-major), added into `out` (m x m) with
/// `scale`.
pub(super) fn project_matrix(
    p: &[f64],
    k: &[f64],
    d: usize,
    m: usize,
    scale: f64,
    out: &mut [f64],
) {
    let spans = row_spans(p, d, m);
    let kp = times_basis(p, k, d, m, &spans);
    for (r, &(lo, hi)) in spans.iter().enumerate() {
        for i in lo..hi {
            let pri = scale * p[r * m + i];
            if pri == 0.0 {
                continue;
            }
            axpy(pri, &kp[r * m..(r + 1) * m], &mut out[i * m..(i + 1) * m]);
        }
    }
}

/// [`project_matrix`] for a symmetric K (an element's tangent: the Hessian of its energy, in
/// the mixed form too): the upper triangle, mirrored, at about half the cost of the second
/// product.
pub(super) fn project_symmetric(
    p: &[f64],
    k: &[f64],
    d: usize,
    m: usize,
    scale: f64,
    out: &mut [f64],
) {
    let spans = row_spans(p, d, m);
    let kp = times_basis(p, k, d, m, &spans);
    let mut upper = vec![0.0; m * m];
    for (r, &(lo, hi)) in spans.iter().enumerate() {
        for i in lo..hi {
            let pri = scale * p[r * m + i];
            if pri == 0.0 {
                continue;
            }
            axpy(
                pri,
                &kp[r * m + i..(r + 1) * m],
                &mut upper[i * m + i..(i + 1) * m],
            );
        }
    }
    for i in 0..m {
        out[i * m + i] += upper[i * m + i];
        for j in i + 1..m {
            out[i * m + j] += upper[i * m + j];
            out[j * m + i] += upper[i * m + j];
        }
    }
}

/// `P^T f` for a d x m basis P, added into `out` with `scale`.
pub(super) fn project_vector(p: &[f64], f: &[f64], m: usize, scale: f64, out: &mut [f64]) {
    for (r, fr) in f.iter().enumerate() {
        let s = scale * fr;
        for j in 0..m {
            out[j] += s * p[r * m + j];
        }
    }
}
pub(super) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Solve `A X = B` in place for a dense m x m `a` (row-major) and `b` with `cols` columns
/// (row-major m x cols), by Gaussian elimination with partial pivoting.
pub(super) fn dense_solve(a: &[f64], m: usize, b: &mut [f64], cols: usize) -> Result<(), String> {
    let mut a = a.to_vec();
    let largest = a.iter().fold(0.0f64, |x, y| x.max(y.abs()));
    for c in 0..m {
        let p = (c..m)
            .max_by(|&i, &j| a[i * m + c].abs().total_cmp(&a[j * m + c].abs()))
            .unwrap_or(c);
        if !(a[p * m + c].abs() > 1e-14 * largest) {
            return Err("the reduced tangent is singular".into());
        }
        if p != c {
            for j in 0..m {
                a.swap(c * m + j, p * m + j);
            }
            for j in 0..cols {
                b.swap(c * cols + j, p * cols + j);
            }
        }
        for r in c + 1..m {
            let f = a[r * m + c] / a[c * m + c];
            if f == 0.0 {
                continue;
            }
            for j in c..m {
                a[r * m + j] -= f * a[c * m + j];
            }
            for j in 0..cols {
                b[r * cols + j] -= f * b[c * cols + j];
            }
        }
    }
    for c in (0..m).rev() {
        for j in 0..cols {
            let s: f64 = (c + 1..m).map(|i| a[c * m + i] * b[i * cols + j]).sum();
            b[c * cols + j] = (b[c * cols + j] - s) / a[c * m + c];
        }
    }
    Ok(())
}
#[cfg(test)]
mod tests {
    use super::*;

    /// `P^T K P` by its definition, one entry at a time.
    pub(super) fn by_definition(p: &[f64], k: &[f64], d: usize, m: usize) -> Vec<f64> {
        let mut out = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                for r in 0..d {
                    for c in 0..d {
                        out[i * m + j] += p[r * m + i] * k[r * d + c] * p[c * m + j];
                    }
                }
            }
        }
        out
    }

    /// The projections, which skip P's zero blocks (a mixed element's displacement rows have
    /// no pressure modes and its pressure rows no displacement modes) and, for a symmetric K,
    /// the lower triangle, against the product by its definition.
    #[test]
    pub(super) fn the_projections_skip_only_zeros() {
        let (d, m, split_row, split_col) = (34, 10, 30, 6);
        let mut next = crate::finite_strain::tet::tests::sequence(3);
        let mut p = vec![0.0; d * m];
        for r in 0..d {
            // A held unknown's row is zero.
            if r == 4 {
                continue;
            }
            for j in 0..m {
                if (r < split_row) == (j < split_col) {
                    p[r * m + j] = next();
                }
            }
        }
        let mut k = vec![0.0; d * d];
        for r in 0..d {
            for c in 0..=r {
                let v = next();
                k[r * d + c] = v;
                k[c * d + r] = v;
            }
        }
        let exact = by_definition(&p, &k, d, m);
        let scale = exact.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        for (name, f) in [
            (
                "general",
                project_matrix as fn(&[f64], &[f64], usize, usize, f64, &mut [f64]),
            ),
            ("symmetric", project_symmetric),
        ] {
            let mut out = vec![1.0; m * m];
            f(&p, &k, d, m, 2.0, &mut out);
            for (o, e) in out.iter().zip(&exact) {
                assert!(
                    (o - 1.0 - 2.0 * e).abs() <= 1e-13 * scale,
                    "{name}: {o} {e}"
                );
            }
        }
        // A non-symmetric K through the general one.
        k[3 * d + 7] += 0.5;
        let exact = by_definition(&p, &k, d, m);
        let mut out = vec![0.0; m * m];
        project_matrix(&p, &k, d, m, 1.0, &mut out);
        for (o, e) in out.iter().zip(&exact) {
            assert!((o - e).abs() <= 1e-13 * scale, "{o} {e}");
        }
    }
}
