//! Quadrature on the reference tetrahedron {xi, eta, zeta >= 0, xi + eta + zeta <= 1} and the
//! reference triangle {xi, eta >= 0, xi + eta <= 1}.
//!
//! Besides the classical 4-point tetrahedron rule (degree 2: exact for the stiffness of a
//! straight-sided 10-node tetrahedron), collapsed Gauss-Legendre product rules of any order
//! (the Duffy map of a cube or square onto the simplex) for curved elements, loads on curved
//! faces, and error norms.

/// A rule: points and weights (weights sum to the reference measure).
#[derive(Debug, Clone)]
pub struct Rule<const D: usize> {
    /// Points in local coordinates.
    pub points: Vec<[f64; D]>,
    /// Weights.
    pub weights: Vec<f64>,
}

/// Gauss-Legendre points and weights on [0, 1], by Newton's method on P_n.
pub fn gauss_legendre_01(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        // Chebyshev-like start, then Newton on the Legendre recurrence.
        let mut t = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, t);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * t * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 {
                1.0
            } else if n == 1 {
                t
            } else {
                p1
            };
            let pn1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (t * pn - pn1) / (t * t - 1.0);
            let dt = pn / dp;
            t -= dt;
            if dt.abs() < 1e-16 {
                break;
            }
        }
        x[i] = 0.5 * (1.0 - t);
        w[i] = 1.0 / ((1.0 - t * t) * dp * dp);
    }
    (x, w)
}

/// The 4-point, degree-2 rule (weights 1/24).
pub fn tet4() -> Rule<3> {
    let a = 0.585_410_196_624_968_5;
    let b = 0.138_196_601_125_010_5;
    Rule {
        points: vec![[b, b, b], [a, b, b], [b, a, b], [b, b, a]],
        weights: vec![1.0 / 24.0; 4],
    }
}

/// Collapsed Gauss rule with n points per direction on the tetrahedron (exact for polynomials
/// of degree 2n - 3).
pub fn tet_collapsed(n: usize) -> Rule<3> {
    let (x, w) = gauss_legendre_01(n);
    let mut r = Rule {
        points: Vec::new(),
        weights: Vec::new(),
    };
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let (u, v, s) = (x[i], x[j], x[k]);
                r.points.push([u, v * (1.0 - u), s * (1.0 - u) * (1.0 - v)]);
                r.weights
                    .push(w[i] * w[j] * w[k] * (1.0 - u) * (1.0 - u) * (1.0 - v));
            }
        }
    }
    r
}

/// Collapsed Gauss rule with n points per direction on the triangle (exact to degree 2n - 2).
pub fn tri_collapsed(n: usize) -> Rule<2> {
    let (x, w) = gauss_legendre_01(n);
    let mut r = Rule {
        points: Vec::new(),
        weights: Vec::new(),
    };
    for i in 0..n {
        for j in 0..n {
            let (u, v) = (x[i], x[j]);
            r.points.push([u, v * (1.0 - u)]);
            r.weights.push(w[i] * w[j] * (1.0 - u));
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fact(n: u32) -> f64 {
        (1..=n).map(f64::from).product()
    }

    #[test]
    fn rules_integrate_monomials_exactly() {
        // Integral over the tetrahedron of xi^a eta^b zeta^c = a! b! c! / (a + b + c + 3)!.
        for (rule, degree) in [(tet4(), 2), (tet_collapsed(3), 3), (tet_collapsed(4), 5)] {
            for a in 0..=degree {
                for b in 0..=degree - a {
                    for c in 0..=degree - a - b {
                        let exact = fact(a) * fact(b) * fact(c) / fact(a + b + c + 3);
                        let q: f64 = rule
                            .points
                            .iter()
                            .zip(&rule.weights)
                            .map(|(p, w)| {
                                w * p[0].powi(a as i32) * p[1].powi(b as i32) * p[2].powi(c as i32)
                            })
                            .sum();
                        assert!(
                            (q - exact).abs() < 1e-14,
                            "degree {degree}: {a} {b} {c}: {q} vs {exact}"
                        );
                    }
                }
            }
        }
        // Triangle: xi^a eta^b -> a! b! / (a + b + 2)!, exact to degree 2n - 2.
        let rule = tri_collapsed(3);
        for a in 0..=4u32 {
            for b in 0..=4 - a {
                let exact = fact(a) * fact(b) / fact(a + b + 2);
                let q: f64 = rule
                    .points
                    .iter()
                    .zip(&rule.weights)
                    .map(|(p, w)| w * p[0].powi(a as i32) * p[1].powi(b as i32))
                    .sum();
                assert!((q - exact).abs() < 1e-15, "{a} {b}");
            }
        }
    }
}
