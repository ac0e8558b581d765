//! The 10-node tetrahedron: shape functions and their derivatives in local coordinates
//! (xi, eta, zeta), with barycentrics L0 = 1 - xi - eta - zeta, L1 = xi, L2 = eta, L3 = zeta.
//! Node order as [`crate::TET_EDGES`].

use crate::TET_EDGES;

/// d L_c / d xi_d.
const DL: [[f64; 3]; 4] = [
    [-1.0, -1.0, -1.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
];

/// Barycentric coordinates of a local point.
pub fn barycentric(xi: [f64; 3]) -> [f64; 4] {
    [1.0 - xi[0] - xi[1] - xi[2], xi[0], xi[1], xi[2]]
}

/// Shape function values at a local point.
pub fn shape(xi: [f64; 3]) -> [f64; 10] {
    let l = barycentric(xi);
    let mut n = [0.0; 10];
    for c in 0..4 {
        n[c] = l[c] * (2.0 * l[c] - 1.0);
    }
    for (e, (a, b)) in TET_EDGES.iter().enumerate() {
        n[4 + e] = 4.0 * l[*a] * l[*b];
    }
    n
}

/// Shape function derivatives d N_n / d xi_d at a local point.
pub fn shape_derivatives(xi: [f64; 3]) -> [[f64; 3]; 10] {
    let l = barycentric(xi);
    let mut d = [[0.0; 3]; 10];
    for c in 0..4 {
        for k in 0..3 {
            d[c][k] = (4.0 * l[c] - 1.0) * DL[c][k];
        }
    }
    for (e, (a, b)) in TET_EDGES.iter().enumerate() {
        for k in 0..3 {
            d[4 + e][k] = 4.0 * (l[*a] * DL[*b][k] + l[*b] * DL[*a][k]);
        }
    }
    d
}

/// Local coordinates of the 10 nodes.
pub const NODES: [[f64; 3]; 10] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.5, 0.0, 0.0],
    [0.5, 0.5, 0.0],
    [0.0, 0.5, 0.0],
    [0.0, 0.0, 0.5],
    [0.5, 0.0, 0.5],
    [0.0, 0.5, 0.5],
];

/// Jacobian J[i][d] = d x_i / d xi_d of the isoparametric map at a local point, and its
/// determinant.
pub fn jacobian(x: &[[f64; 3]; 10], xi: [f64; 3]) -> ([[f64; 3]; 3], f64) {
    let d = shape_derivatives(xi);
    let mut j = [[0.0; 3]; 3];
    for n in 0..10 {
        for i in 0..3 {
            for k in 0..3 {
                j[i][k] += x[n][i] * d[n][k];
            }
        }
    }
    (j, det3(&j))
}

/// Determinant of a 3x3 matrix.
pub fn det3(j: &[[f64; 3]; 3]) -> f64 {
    j[0][0] * (j[1][1] * j[2][2] - j[1][2] * j[2][1])
        - j[0][1] * (j[1][0] * j[2][2] - j[1][2] * j[2][0])
        + j[0][2] * (j[1][0] * j[2][1] - j[1][1] * j[2][0])
}

/// Inverse of a 3x3 matrix with determinant `det`.
pub fn inv3(j: &[[f64; 3]; 3], det: f64) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for k in 0..3 {
            let (i1, i2) = ((k + 1) % 3, (k + 2) % 3);
            let (k1, k2) = ((i + 1) % 3, (i + 2) % 3);
            r[i][k] = (j[i1][k1] * j[i2][k2] - j[i1][k2] * j[i2][k1]) / det;
        }
    }
    r
}

/// Shape functions of the 6-node triangle at (xi, eta) and their derivatives
/// (corners, then mid-sides of (0,1), (1,2), (2,0)).
pub fn tri6(xi: f64, eta: f64) -> ([f64; 6], [[f64; 2]; 6]) {
    let l = [1.0 - xi - eta, xi, eta];
    let dl = [[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]];
    let mut n = [0.0; 6];
    let mut d = [[0.0; 2]; 6];
    for c in 0..3 {
        n[c] = l[c] * (2.0 * l[c] - 1.0);
        for k in 0..2 {
            d[c][k] = (4.0 * l[c] - 1.0) * dl[c][k];
        }
    }
    for (e, (a, b)) in [(0, 1), (1, 2), (2, 0)].into_iter().enumerate() {
        n[3 + e] = 4.0 * l[a] * l[b];
        for k in 0..2 {
            d[3 + e][k] = 4.0 * (l[a] * dl[b][k] + l[b] * dl[a][k]);
        }
    }
    (n, d)
}

/// x_xi cross x_eta of a curved 6-node triangle at (xi, eta): the normal, m^2 per unit
/// reference area (right-hand, from the corner order), and the shape functions there.
pub fn tri6_normal(x: &[[f64; 3]; 6], xi: f64, eta: f64) -> ([f64; 3], [f64; 6]) {
    let (n, d) = tri6(xi, eta);
    let mut t = [[0.0; 3]; 2];
    for a in 0..6 {
        for k in 0..2 {
            for i in 0..3 {
                t[k][i] += x[a][i] * d[a][k];
            }
        }
    }
    (
        [
            t[0][1] * t[1][2] - t[0][2] * t[1][1],
            t[0][2] * t[1][0] - t[0][0] * t[1][2],
            t[0][0] * t[1][1] - t[0][1] * t[1][0],
        ],
        n,
    )
}

/// Area of a curved 6-node triangle, m^2: |x_xi cross x_eta| by the degree-4, 6-point rule
/// of Dunavant (1985).
pub fn tri6_area(x: &[[f64; 3]; 6]) -> f64 {
    const A: [(f64, f64); 2] = [
        (0.445_948_490_915_965, 0.223_381_589_678_011),
        (0.091_576_213_509_771, 0.109_951_743_655_322),
    ];
    let mut area = 0.0;
    for (a, w) in A {
        for (xi, eta) in [(a, a), (1.0 - 2.0 * a, a), (a, 1.0 - 2.0 * a)] {
            let (c, _) = tri6_normal(x, xi, eta);
            area += 0.5 * w * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        }
    }
    area
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_functions_are_nodal_and_derivatives_match_finite_differences() {
        for (a, p) in NODES.iter().enumerate() {
            let n = shape(*p);
            for (b, v) in n.iter().enumerate() {
                assert!((v - if a == b { 1.0 } else { 0.0 }).abs() < 1e-15);
            }
        }
        let xi = [0.21, 0.17, 0.33];
        let d = shape_derivatives(xi);
        for k in 0..3 {
            let mut p = xi;
            let mut m = xi;
            p[k] += 1e-6;
            m[k] -= 1e-6;
            let (np, nm) = (shape(p), shape(m));
            for n in 0..10 {
                assert!(((np[n] - nm[n]) / 2e-6 - d[n][k]).abs() < 1e-8);
            }
        }
        let j = [[2.0, 0.3, 0.1], [0.2, 1.5, -0.4], [0.0, 0.7, 3.0]];
        let inv = inv3(&j, det3(&j));
        for i in 0..3 {
            for k in 0..3 {
                let v: f64 = (0..3).map(|m| j[i][m] * inv[m][k]).sum();
                assert!((v - if i == k { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
    }
}
