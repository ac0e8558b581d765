//! The section's geometry, shared by the small-strain ([`crate::small_strain::axisym`]) and the finite-strain
//! ([`crate::finite_strain::axisym`]) elements: the 6-node triangle's shape functions mapped to (r, z)
//! at a point, and a 3-node skin edge's shape functions, radius and tangent.

use cuffsim_mesh::p2::tri6;

/// Radius, det J and the (r, z) gradients of the 6 shape functions at a local point.
pub(crate) fn geometry_at(x: &[[f64; 2]; 6], p: [f64; 2]) -> ([f64; 6], [[f64; 2]; 6], f64, f64) {
    let (n, dn) = tri6(p[0], p[1]);
    let mut j = [[0.0; 2]; 2];
    let mut r = 0.0;
    for a in 0..6 {
        r += n[a] * x[a][0];
        for i in 0..2 {
            for k in 0..2 {
                j[i][k] += x[a][i] * dn[a][k];
            }
        }
    }
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let inv = [
        [j[1][1] / det, -j[0][1] / det],
        [-j[1][0] / det, j[0][0] / det],
    ];
    let g: [[f64; 2]; 6] = std::array::from_fn(|a| {
        [
            dn[a][0] * inv[0][0] + dn[a][1] * inv[1][0],
            dn[a][0] * inv[0][1] + dn[a][1] * inv[1][1],
        ]
    });
    (n, g, r, det)
}

/// The 3-node line's shape functions and their derivatives at s in [0, 1], in the edge's
/// node order (end, end, middle), as [`crate::small_strain::axisym::footprint_vectors`] integrates them.
fn line3(s: f64) -> ([f64; 3], [f64; 3]) {
    (
        [
            (1.0 - s) * (1.0 - 2.0 * s),
            s * (2.0 * s - 1.0),
            4.0 * s * (1.0 - s),
        ],
        [4.0 * s - 3.0, 4.0 * s - 1.0, 4.0 - 8.0 * s],
    )
}

/// A point s of a 3-node edge with nodes `x`: the shape functions, their derivatives, the
/// radius r and the tangent (dr/ds, dz/ds).
pub(crate) fn edge_point(x: &[[f64; 2]; 3], s: f64) -> ([f64; 3], [f64; 3], f64, [f64; 2]) {
    let (n, dn) = line3(s);
    let r: f64 = (0..3).map(|a| n[a] * x[a][0]).sum();
    let t: [f64; 2] = std::array::from_fn(|i| (0..3).map(|a| dn[a] * x[a][i]).sum());
    (n, dn, r, t)
}
