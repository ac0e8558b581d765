//! Lawson and Hanson's non-negative least squares, the fit of the hyper-reduction's element
//! weights (energy-conserving sampling and weighting, [`crate::reduced`]).
//!
//! Each step adds one column to the active set or drops some, and needs the least-squares
//! solution on the active columns. It keeps their QR factorisation and updates it: a column
//! is appended by classical Gram-Schmidt with one reorthogonalisation (CGS2, orthogonal to
//! rounding; Giraud, Langou and Rozloznik, Comput. Math. Appl. 50, 2005) and removed by Givens
//! rotations on R and Q (Golub and Van Loan, Matrix Computations, 4th ed., section 6.5.2).
//! A step then costs O(rows k) for k active columns instead of the O(rows k^2) of a fresh
//! QR: on the 3D default phantom (2592 rows, about 500 columns kept of 31 500) a fresh QR per
//! step was most of the fit's time.

use rayon::prelude::*;

/// `a . b` in four independent sums (the compiler vectorises them; one running sum it cannot).
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = (ca.remainder().iter())
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            lanes[l] += x[l] * y[l];
        }
    }
    lanes.iter().sum::<f64>() + tail
}

fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

fn norm(v: &[f64]) -> f64 {
    dot(v, v).sqrt()
}

/// The QR factorisation `G_A = Q R` of the active columns in their order, with `Q^T b`.
struct ActiveQr {
    /// Q's orthonormal columns, each `rows` long.
    q: Vec<Vec<f64>>,
    /// R by columns: column c holds its c + 1 entries on and above the diagonal.
    r: Vec<Vec<f64>>,
    /// `Q^T b`.
    qtb: Vec<f64>,
}

impl ActiveQr {
    fn new() -> Self {
        ActiveQr {
            q: Vec::new(),
            r: Vec::new(),
            qtb: Vec::new(),
        }
    }

    /// Append column `a` (right-hand side `b`): false, and nothing changed, when less than
    /// 1e-12 of it lies outside the span of the others (it adds nothing to the fit).
    fn push(&mut self, a: &[f64], b: &[f64]) -> bool {
        let k = self.q.len();
        let mut v = a.to_vec();
        let mut column = vec![0.0; k + 1];
        for _pass in 0..2 {
            let h: Vec<f64> = self.q.iter().map(|q| dot(q, &v)).collect();
            for (i, hi) in h.iter().enumerate() {
                axpy(-hi, &self.q[i], &mut v);
                column[i] += hi;
            }
        }
        let left = norm(&v);
        if !(left > 1e-12 * norm(a)) {
            return false;
        }
        v.iter_mut().for_each(|x| *x /= left);
        column[k] = left;
        self.qtb.push(dot(&v, b));
        self.q.push(v);
        self.r.push(column);
        true
    }

    /// Remove the column at position `i`: the columns after it move one to the left, which
    /// leaves R upper Hessenberg from column i; a Givens rotation of rows (c, c + 1) per column
    /// c >= i restores it, the same rotations applied to Q's columns and to `Q^T b`, and Q's
    /// last column (R's last row, now zero) goes.
    fn remove(&mut self, i: usize) {
        self.r.remove(i);
        for c in i..self.r.len() {
            let (x, y) = (self.r[c][c], self.r[c][c + 1]);
            let h = x.hypot(y);
            let (cs, sn) = if h > 0.0 { (x / h, y / h) } else { (1.0, 0.0) };
            self.r[c][c] = h;
            self.r[c].truncate(c + 1);
            for later in &mut self.r[c + 1..] {
                let (a, b) = (later[c], later[c + 1]);
                later[c] = cs * a + sn * b;
                later[c + 1] = -sn * a + cs * b;
            }
            let (left, right) = self.q.split_at_mut(c + 1);
            for (a, b) in left[c].iter_mut().zip(right[0].iter_mut()) {
                (*a, *b) = (cs * *a + sn * *b, -sn * *a + cs * *b);
            }
            let (a, b) = (self.qtb[c], self.qtb[c + 1]);
            self.qtb[c] = cs * a + sn * b;
            self.qtb[c + 1] = -sn * a + cs * b;
        }
        self.q.pop();
        self.qtb.pop();
    }

    /// The least-squares solution on the active columns: `R z = Q^T b` by back-substitution.
    fn solve(&self) -> Vec<f64> {
        let k = self.r.len();
        let mut z = self.qtb.clone();
        for c in (0..k).rev() {
            z[c] /= self.r[c][c];
            let zc = z[c];
            for (row, zr) in z[..c].iter_mut().enumerate() {
                *zr -= self.r[c][row] * zc;
            }
        }
        z
    }
}

/// A weight at or below it is zero: the fit takes no element for it (the elements' weights
/// are of order one and more; a rounding-sized one would cost an element's evaluation).
const WEIGHT_FLOOR: f64 = 1e-14;

/// The active columns in their QR's order, with membership by column (a scan over every
/// column per step reads it).
struct Active {
    qr: ActiveQr,
    columns: Vec<usize>,
    member: Vec<bool>,
}

impl Active {
    /// Take column j: false, and nothing changed, when it lies in the span of the others.
    fn take(&mut self, j: usize, g: &[Vec<f64>], b: &[f64]) -> bool {
        if !self.qr.push(&g[j], b) {
            return false;
        }
        self.columns.push(j);
        self.member[j] = true;
        true
    }

    /// The least-squares weights on the active columns, written into `w` when every one is
    /// above the floor (`Ok`); otherwise `w` is left and the solution returned (`Err`).
    fn feasible(&self, w: &mut [f64]) -> Result<(), Vec<f64>> {
        let z = self.qr.solve();
        if !z.iter().all(|&x| x > WEIGHT_FLOOR) {
            return Err(z);
        }
        for (&j, &x) in self.columns.iter().zip(&z) {
            w[j] = x;
        }
        Ok(())
    }

    /// Drop the columns `pick(position, weight)` picks, their weights set to zero.
    fn drop_where(&mut self, w: &mut [f64], pick: impl Fn(usize, f64) -> bool) {
        for pos in (0..self.columns.len()).rev() {
            let j = self.columns[pos];
            if pick(pos, w[j]) {
                self.qr.remove(pos);
                self.columns.remove(pos);
                self.member[j] = false;
                w[j] = 0.0;
            }
        }
    }
}

/// Steps between two scans of every column's gradient.
const SCAN_EVERY: usize = 8;
/// Columns a scan keeps as the next steps' candidates.
const CANDIDATES: usize = 64;

/// The choice of the column to take: the largest gradient `G_j^T r` among the inactive ones.
///
/// Lawson and Hanson scan every column at every step. On the 3D default phantom that scan
/// (31 500 columns of up to 2592 rows, 0.3-0.65 GB read per step, memory-bound) was most of
/// the fits' time, and the gradients are flat: the largest is 1e-3 to 0.2 of `|G_j| |r|`,
/// and Cauchy-Schwarz bounds on its change from step to step prune nothing. So a scan keeps
/// its `CANDIDATES` largest, and the next `SCAN_EVERY - 1` steps take the best of those at
/// their own residual (cheap: 64 dot products). Any column with a positive gradient is a
/// valid Lawson-Hanson step, so this changes which columns are taken, not what the fit
/// meets: it stops at the residual tolerance, or when a full scan finds no positive
/// gradient (the optimality conditions), never on the candidates alone.
#[derive(Default)]
struct Screen {
    candidates: Vec<usize>,
    steps_since_scan: usize,
}

impl Screen {
    fn best(
        &mut self,
        g: &[Vec<f64>],
        r: &[f64],
        active: &Active,
        in_span: &[bool],
    ) -> Option<(usize, f64)> {
        let open = |j: usize| !active.member[j] && !in_span[j];
        // The largest gradient, ties to the lower column.
        let larger = |a: &(usize, f64), b: &(usize, f64)| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0));
        if self.steps_since_scan + 1 < SCAN_EVERY {
            self.steps_since_scan += 1;
            let best = (self.candidates.iter().copied())
                .filter(|&j| open(j))
                .map(|j| (j, dot(&g[j], r)))
                .max_by(larger);
            if best.is_some_and(|b| b.1 > 0.0) {
                return best;
            }
        }
        // The full scan, in parallel and in four lanes.
        self.steps_since_scan = 0;
        let mut all: Vec<(usize, f64)> = (0..g.len())
            .into_par_iter()
            .filter(|&j| open(j))
            .map(|j| (j, dot(&g[j], r)))
            .collect();
        let keep = CANDIDATES.min(all.len());
        if keep == 0 {
            return None;
        }
        all.select_nth_unstable_by(keep - 1, |a, b| larger(b, a));
        all.truncate(keep);
        self.candidates = all.iter().map(|c| c.0).collect();
        all.into_iter().max_by(larger)
    }
}

/// Lawson-Hanson non-negative least squares, `min |G w - b|, w >= 0` (columns `g`), to a
/// residual of `tolerance |b|`: the weights and the relative residual. It may start from the
/// columns `start` (a previous fit's): their least-squares solution, less the columns it
/// makes non-positive, until all are positive; Lawson-Hanson goes on from that feasible point
/// and meets the same optimality conditions.
pub(crate) fn nnls(
    g: &[Vec<f64>],
    b: &[f64],
    tolerance: f64,
    start: &[usize],
) -> (Vec<(usize, f64)>, f64) {
    let rows = b.len();
    let bnorm = norm(b);
    let mut w = vec![0.0; g.len()];
    let mut active = Active {
        qr: ActiveQr::new(),
        columns: Vec::new(),
        member: vec![false; g.len()],
    };
    // A column in the span of the active ones is never taken again.
    let mut in_span = vec![false; g.len()];
    let residual_of = |w: &[f64], active: &Active| -> Vec<f64> {
        let mut r = b.to_vec();
        for &j in &active.columns {
            axpy(-w[j], &g[j], &mut r);
        }
        r
    };
    // The warm start: the previous columns' solution, less those it makes non-positive.
    for &j in start
        .iter()
        .filter(|&&j| j < g.len())
        .take(rows.saturating_sub(1))
    {
        if !active.member[j] {
            active.take(j, g, b);
        }
    }
    while let Err(z) = active.feasible(&mut w) {
        active.drop_where(&mut w, |pos, _| !(z[pos] > WEIGHT_FLOOR));
    }
    let mut r = residual_of(&w, &active);
    let mut screen = Screen::default();
    for _outer in 0..3 * rows.max(1) {
        if norm(&r) <= tolerance * bnorm || active.columns.len() >= rows {
            break;
        }
        let Some((j, gradient)) = screen.best(g, &r, &active, &in_span) else {
            break;
        };
        if gradient <= 0.0 {
            break;
        }
        if !active.take(j, g, b) {
            in_span[j] = true;
            continue;
        }
        while let Err(z) = active.feasible(&mut w) {
            // Step from w toward z until a weight reaches zero; drop it.
            let mut alpha = f64::INFINITY;
            for (&j, &x) in active.columns.iter().zip(&z) {
                if x <= WEIGHT_FLOOR {
                    alpha = alpha.min(if w[j] > x { w[j] / (w[j] - x) } else { 0.0 });
                }
            }
            for (&j, &x) in active.columns.iter().zip(&z) {
                w[j] += alpha * (x - w[j]);
            }
            active.drop_where(&mut w, |_, wj| !(wj > WEIGHT_FLOOR));
            if active.columns.is_empty() {
                break;
            }
        }
        // A column that leaves in the step it entered adds nothing (Lawson and Hanson show
        // it cannot in exact arithmetic); it is not taken again, so the fit cannot cycle.
        if !active.member[j] {
            in_span[j] = true;
        }
        r = residual_of(&w, &active);
    }
    let mut out: Vec<(usize, f64)> = active.columns.iter().map(|&j| (j, w[j])).collect();
    out.sort_by_key(|x| x.0);
    (out, if bnorm > 0.0 { norm(&r) / bnorm } else { 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random(seed: u64) -> impl FnMut() -> f64 {
        let mut x = seed;
        move || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// The updated factorisation, after columns appended and removed in any order, solves the
    /// least-squares problem of the columns left: its normal equations `G_A^T (b - G_A z) = 0`
    /// hold (formed here from the columns themselves, not from Q or R), and Q stays orthonormal.
    #[test]
    fn the_updated_qr_solves_the_remaining_columns() {
        let (rows, cols) = (40, 25);
        let mut next = random(11);
        let g: Vec<Vec<f64>> = (0..cols)
            .map(|_| (0..rows).map(|_| next()).collect())
            .collect();
        let b: Vec<f64> = (0..rows).map(|_| next()).collect();
        let mut qr = ActiveQr::new();
        let mut order: Vec<usize> = Vec::new();
        for j in 0..cols {
            assert!(qr.push(&g[j], &b));
            order.push(j);
            // Remove one column every third append, from the front, the middle or the end.
            if j % 3 == 2 {
                let pos = [0, order.len() / 2, order.len() - 1][j % 9 / 3];
                qr.remove(pos);
                order.remove(pos);
            }
        }
        let z = qr.solve();
        let mut residual = b.clone();
        for (&j, zj) in order.iter().zip(&z) {
            axpy(-zj, &g[j], &mut residual);
        }
        let worst = (order.iter())
            .map(|&j| dot(&g[j], &residual).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-13, "normal equations {worst:.2e}");
        for a in 0..qr.q.len() {
            for c in 0..qr.q.len() {
                let expected = if a == c { 1.0 } else { 0.0 };
                let e = (dot(&qr.q[a], &qr.q[c]) - expected).abs();
                assert!(e < 1e-14, "Q^T Q at ({a}, {c}) off by {e:.2e}");
            }
        }
        // A column in the span of the others is refused and changes nothing.
        let mut twice = g[order[0]].clone();
        axpy(2.0, &g[order[1]], &mut twice);
        assert!(!qr.push(&twice, &b));
        assert_eq!(qr.solve(), z);
    }

    /// NNLS run to optimality meets the Karush-Kuhn-Tucker conditions of `min |G w - b|^2,
    /// w >= 0`: the gradient `G^T (b - G w)` vanishes on the positive weights and is not
    /// positive on the zero ones; and a b inside the cone of two columns is met exactly.
    /// Assert the Karush-Kuhn-Tucker conditions of `min |G w - b|, w >= 0` at `weights`
    /// (positive weights, the gradient `G^T (b - G w)` zero on them and not positive
    /// elsewhere, to rounding); the residual `b - G w`.
    fn assert_optimal(g: &[Vec<f64>], b: &[f64], weights: &[(usize, f64)]) -> Vec<f64> {
        let mut w = vec![0.0; g.len()];
        for (j, wj) in weights {
            assert!(*wj > 0.0);
            w[*j] = *wj;
        }
        let mut r = b.to_vec();
        for (wj, gj) in w.iter().zip(g) {
            axpy(-wj, gj, &mut r);
        }
        let scale = norm(b) * g.iter().map(|c| norm(c)).fold(0.0, f64::max);
        for (j, gj) in g.iter().enumerate() {
            let gradient: f64 = gj.iter().zip(&r).map(|(a, b)| a * b).sum();
            if w[j] > 0.0 {
                assert!(gradient.abs() < 1e-10 * scale, "{j}: {gradient}");
            } else {
                assert!(gradient < 1e-10 * scale, "{j}: {gradient}");
            }
        }
        r
    }

    /// With far more columns than the screen's candidates (3000 against 64), so most steps
    /// choose among candidates: the fit still ends at the optimality conditions (a full scan
    /// finds no positive gradient), and at a tolerance it stops at that residual.
    #[test]
    fn the_screened_fit_meets_the_optimality_conditions() {
        let (rows, cols) = (40, 3000);
        let mut next = random(11);
        let g: Vec<Vec<f64>> = (0..cols)
            .map(|_| (0..rows).map(|_| next()).collect())
            .collect();
        let b: Vec<f64> = (0..rows).map(|_| next() + 0.5).collect();
        let (weights, residual) = nnls(&g, &b, 0.0, &[]);
        assert!(weights.len() > SCAN_EVERY, "{} columns", weights.len());
        let r = assert_optimal(&g, &b, &weights);
        assert!((norm(&r) / norm(&b) - residual).abs() < 1e-12);
        let (_, at_tolerance) = nnls(&g, &b, 0.1, &[]);
        assert!(
            at_tolerance <= 0.1 && at_tolerance > residual,
            "{at_tolerance}"
        );
    }

    #[test]
    fn nnls_meets_the_optimality_conditions() {
        let (rows, cols) = (30, 80);
        let mut next = random(7);
        let g: Vec<Vec<f64>> = (0..cols)
            .map(|_| (0..rows).map(|_| next()).collect())
            .collect();
        let b: Vec<f64> = (0..rows).map(|_| next()).collect();
        let (weights, _) = nnls(&g, &b, 0.0, &[]);
        assert_optimal(&g, &b, &weights);
        // b = 2 g_3 + 0.5 g_17: met to rounding.
        let b: Vec<f64> = (0..rows).map(|i| 2.0 * g[3][i] + 0.5 * g[17][i]).collect();
        let (_, residual) = nnls(&g, &b, 0.0, &[]);
        assert!(residual < 1e-10, "{residual}");
        // Started from columns that are not the answer, the same answer.
        let (warm, residual) = nnls(&g, &b, 0.0, &[1, 3, 5, 8]);
        assert!(residual < 1e-10, "{residual}");
        let cold = nnls(&g, &b, 0.0, &[]).0;
        assert_eq!(
            warm.iter().map(|w| w.0).collect::<Vec<_>>(),
            cold.iter().map(|w| w.0).collect::<Vec<_>>()
        );
    }
}
