//! Which design variables the residuals determine, and how well: singular values of the
//! column-normalised Jacobian, undetermined combinations, and (for calibration) confidence
//! intervals from the Gauss-Newton covariance.
//!
//! Two variables that enter the model only together (K_a and K_sh in the laminated reading,
//! where only K_w = K_a + K_sh acts) give parallel Jacobian columns: moving them along the null
//! direction changes no residual, and only the combination orthogonal to it is determined.

use crate::variables::Variable;
use serde::Serialize;

/// A direction in which the residuals do not change.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Undetermined {
    /// The variables involved.
    pub variables: Vec<String>,
    /// The direction in SI (one entry per involved variable, largest magnitude 1).
    pub null_direction_si: Vec<f64>,
    /// The combination the residuals do determine (for two variables), as text, e.g.
    /// `1 * bladders.wall_stiffness + 1 * bladders.shell_stiffness`.
    pub determined: Option<String>,
    /// |cos| of the angle between the two Jacobian columns (1: exactly parallel).
    pub column_cosine: f64,
}

/// The identifiability report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identifiability {
    /// Singular values of the column-normalised Jacobian, largest first.
    pub singular_values: Vec<f64>,
    /// Their ratio, largest / smallest.
    pub condition_number: f64,
    /// Variables that change no residual at all.
    pub without_effect: Vec<String>,
    /// Pairs that enter only together.
    pub undetermined: Vec<Undetermined>,
    /// Directions the residuals hardly see (singular value below [`NULL_SINGULAR_VALUE`] of the
    /// largest), each as relative changes d ln x of the variables involved (largest magnitude
    /// 1, components under 1e-3 left out). Repeated tiny singular values make the basis of
    /// their subspace arbitrary: read them together.
    pub weak_directions: Vec<WeakDirection>,
}

/// A direction of the design the residuals hardly change along.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WeakDirection {
    /// Its singular value relative to the largest.
    pub relative_singular_value: f64,
    /// (variable, relative change) pairs.
    pub relative_change: Vec<(String, f64)>,
}

/// Two normalised columns count as parallel above this |cos| (forward differences of one
/// function with different steps differ by O(step) = 1e-6, so exactly coupled variables reach
/// 1 - 1e-12).
pub const PARALLEL_COSINE: f64 = 1.0 - 1e-9;

/// Relative singular value below which a direction is reported as weakly determined.
pub const NULL_SINGULAR_VALUE: f64 = 1e-3;

fn columns(jac: &[Vec<f64>], n: usize) -> Vec<Vec<f64>> {
    let mut cols = vec![Vec::new(); n];
    for j in jac {
        for row in j.chunks(n) {
            for k in 0..n {
                cols[k].push(row[k]);
            }
        }
    }
    cols
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Analyse the Jacobians (one per scenario, row-major m_s x n) at xi.
pub fn analyse(jac: &[Vec<f64>], variables: &[Variable], xi: &[f64]) -> Identifiability {
    let n = variables.len();
    let cols = columns(jac, n);
    let norms: Vec<f64> = cols.iter().map(|c| dot(c, c).sqrt()).collect();
    let largest = norms.iter().copied().fold(0.0, f64::max);
    let mut without_effect = Vec::new();
    let mut undetermined = Vec::new();
    for a in 0..n {
        if norms[a] <= 1e-12 * largest.max(f64::MIN_POSITIVE) {
            without_effect.push(variables[a].name.clone());
            continue;
        }
        for b in a + 1..n {
            if norms[b] <= 1e-12 * largest {
                continue;
            }
            let cos = dot(&cols[a], &cols[b]) / (norms[a] * norms[b]);
            if cos.abs() >= PARALLEL_COSINE {
                // J_a dxi_a + J_b dxi_b = 0 along dxi = (norm_b, -sign(cos) norm_a) / ...
                let (da, db) = (1.0 / norms[a], -cos.signum() / norms[b]);
                let (sa, sb) = (
                    da * variables[a].dx_dxi(xi[a]),
                    db * variables[b].dx_dxi(xi[b]),
                );
                let m = sa.abs().max(sb.abs());
                let dir = vec![sa / m, sb / m];
                // The determined combination c . x has c orthogonal to the null direction.
                let (ca, cb) = (
                    dir[1].abs(),
                    dir[0].abs() * if dir[0] * dir[1] > 0.0 { -1.0 } else { 1.0 },
                );
                let cm = ca.abs().max(cb.abs());
                let determined = Some(format!(
                    "{:.3e} * {} {} {:.3e} * {}",
                    ca / cm,
                    variables[a].name,
                    if cb >= 0.0 { "+" } else { "-" },
                    (cb / cm).abs(),
                    variables[b].name
                ));
                undetermined.push(Undetermined {
                    variables: vec![variables[a].name.clone(), variables[b].name.clone()],
                    null_direction_si: dir,
                    determined,
                    column_cosine: cos.abs(),
                });
            }
        }
    }
    let (singular_values, weak_directions) = svd_report(&cols, &norms, variables, xi);
    let condition_number = match (singular_values.first(), singular_values.last()) {
        (Some(a), Some(b)) if *b > 0.0 => a / b,
        _ => f64::INFINITY,
    };
    Identifiability {
        singular_values,
        condition_number,
        without_effect,
        undetermined,
        weak_directions,
    }
}

fn svd_report(
    cols: &[Vec<f64>],
    norms: &[f64],
    variables: &[Variable],
    xi: &[f64],
) -> (Vec<f64>, Vec<WeakDirection>) {
    let n = cols.len();
    let m = cols.first().map_or(0, Vec::len);
    if n == 0 || m == 0 {
        return (Vec::new(), Vec::new());
    }
    let a = faer::Mat::<f64>::from_fn(m.max(n), n, |i, k| {
        if i < m && norms[k] > 0.0 {
            cols[k][i] / norms[k]
        } else {
            0.0
        }
    });
    let Ok(svd) = a.thin_svd() else {
        return (Vec::new(), Vec::new());
    };
    let s: Vec<f64> = (0..n).map(|i| svd.S().column_vector()[i]).collect();
    let smax = s.iter().copied().fold(0.0, f64::max);
    let v = svd.V();
    let mut weak = Vec::new();
    for i in 0..n {
        if s[i] > NULL_SINGULAR_VALUE * smax {
            continue;
        }
        // Column-normalised coordinates -> xi -> relative change d ln x.
        let rel: Vec<f64> = (0..n)
            .map(|k| {
                let dxi = if norms[k] > 0.0 {
                    v[(k, i)] / norms[k]
                } else {
                    0.0
                };
                let x = variables[k].from_xi(xi[k]);
                if x != 0.0 {
                    dxi * variables[k].dx_dxi(xi[k]) / x
                } else {
                    dxi
                }
            })
            .collect();
        let big = rel.iter().fold(0.0, |m: f64, r| m.max(r.abs()));
        weak.push(WeakDirection {
            relative_singular_value: s[i] / smax,
            relative_change: rel
                .iter()
                .enumerate()
                .filter(|(_, r)| r.abs() >= 1e-3 * big)
                .map(|(k, r)| (variables[k].name.clone(), r / big))
                .collect(),
        });
    }
    let mut sorted = s;
    sorted.sort_by(|x, y| y.total_cmp(x));
    (sorted, weak)
}

/// 95 % confidence interval of each variable from the Gauss-Newton covariance
/// `s^2 (J^T J)^-1` with `s^2 = ||r||^2 / (m - n)` (in xi, mapped through the scaling). Assumes
/// independent, equal-variance errors: for a densely sampled record whose errors are correlated
/// in time the intervals are too narrow. None for a variable in an undetermined direction.
pub fn intervals(
    jac: &[Vec<f64>],
    residuals: &[Vec<f64>],
    variables: &[Variable],
    xi: &[f64],
) -> Vec<Option<[f64; 2]>> {
    let n = variables.len();
    let cols = columns(jac, n);
    let m = cols.first().map_or(0, Vec::len);
    let ssr: f64 = residuals.iter().flatten().map(|r| r * r).sum();
    if m <= n {
        return vec![None; n];
    }
    let s2 = ssr / (m - n) as f64;
    let g = faer::Mat::<f64>::from_fn(n, n, |a, b| dot(&cols[a], &cols[b]));
    let Ok(eig) = g.self_adjoint_eigen(faer::Side::Lower) else {
        return vec![None; n];
    };
    let vals: Vec<f64> = (0..n).map(|i| eig.S().column_vector()[i]).collect();
    let vmax = vals.iter().copied().fold(0.0, f64::max);
    let v = eig.U();
    (0..n)
        .map(|k| {
            let mut var = 0.0;
            for i in 0..n {
                let w = v[(k, i)];
                if vals[i] <= 1e-12 * vmax {
                    if w.abs() > 1e-6 {
                        return None;
                    }
                    continue;
                }
                var += w * w / vals[i];
            }
            let sd_xi = (s2 * var).sqrt();
            let x = variables[k].from_xi(xi[k]);
            let half = 1.959_963_984_540_054 * sd_xi;
            Some(match variables[k].scale {
                crate::variables::Scale::Log => {
                    let l = (variables[k].upper / variables[k].lower).ln();
                    [x * (-half * l).exp(), x * (half * l).exp()]
                }
                crate::variables::Scale::Linear => {
                    let d = half * (variables[k].upper - variables[k].lower);
                    [x - d, x + d]
                }
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::Scale;

    fn var(name: &str) -> Variable {
        Variable {
            name: name.into(),
            paths: vec![],
            lower: 1.0,
            upper: 100.0,
            start: 10.0,
            unit: "Pa/m",
            scale: Scale::Linear,
        }
    }

    /// r depends on a + b only: the pair is reported with the null direction (1, -1) and the
    /// determined combination a + b.
    #[test]
    fn a_sum_is_recognised() {
        let vars = [var("a"), var("b"), var("c")];
        // Linear scale, dx/dxi = 99 for all: J columns for a and b equal.
        let jac = vec![vec![1.0, 1.0, 0.0, 2.0, 2.0, 1.0, 0.5, 0.5, 3.0]];
        let id = analyse(&jac, &vars, &[0.5, 0.5, 0.5]);
        assert_eq!(id.undetermined.len(), 1);
        let u = &id.undetermined[0];
        assert_eq!(u.variables, ["a", "b"]);
        assert!((u.null_direction_si[0] + u.null_direction_si[1]).abs() < 1e-12);
        assert_eq!(u.determined.as_deref(), Some("1.000e0 * a + 1.000e0 * b"));
        assert!(id.condition_number > 1e12);
    }

    /// Linear least squares y = x0 + x1 t with known noise: the interval is the textbook one.
    #[test]
    fn intervals_match_linear_regression() {
        let t: Vec<f64> = (0..20).map(|i| i as f64 / 19.0).collect();
        let noise: Vec<f64> = (0..20)
            .map(|i| 0.01 * ((i * 7919) % 13) as f64 - 0.06)
            .collect();
        let vars = [
            Variable {
                lower: -10.0,
                upper: 10.0,
                scale: Scale::Linear,
                ..var("x0")
            },
            Variable {
                lower: -10.0,
                upper: 10.0,
                scale: Scale::Linear,
                ..var("x1")
            },
        ];
        // Residual Jacobian in xi: dx/dxi = 20.
        let jac: Vec<f64> = t.iter().flat_map(|&ti| [20.0, 20.0 * ti]).collect();
        let res = vec![noise.clone()];
        let iv = intervals(&[jac], &res, &vars, &[0.5, 0.5]);
        // Textbook: var(x0) = s^2 sum t^2 / (n sum t^2 - (sum t)^2).
        let nn = 20.0;
        let (st, st2) = (t.iter().sum::<f64>(), t.iter().map(|x| x * x).sum::<f64>());
        let s2 = noise.iter().map(|x| x * x).sum::<f64>() / 18.0;
        let sd0 = (s2 * st2 / (nn * st2 - st * st)).sqrt();
        let [lo, hi] = iv[0].unwrap();
        assert!(((hi - lo) / 2.0 - 1.959_963_984_540_054 * sd0).abs() < 1e-12);
    }
}
