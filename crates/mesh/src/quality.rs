//! Element quality: dihedral angles of the straight tetrahedra and the Jacobian ratio of the
//! curved (isoparametric) ones. An inverted or degenerate element is an error, never a result.

use crate::{MeshError, TET_EDGES, TetMesh, p2};
use serde::Serialize;

/// Smallest dihedral angle an element may have, degrees (below it the element is a sliver).
pub const MIN_DIHEDRAL_DEG: f64 = 2.0;
/// Smallest ratio of the Jacobian determinant inside one element to its largest.
pub const MIN_JACOBIAN_RATIO: f64 = 0.05;

/// Quality figures of a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quality {
    /// Smallest dihedral angle over all elements, degrees.
    pub min_dihedral_deg: f64,
    /// Largest dihedral angle, degrees.
    pub max_dihedral_deg: f64,
    /// Smallest (min det J / max det J) within an element, over all elements.
    pub min_jacobian_ratio: f64,
    /// The element where the Jacobian ratio is smallest.
    pub worst_element: usize,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Dihedral angles (degrees) at the six edges of the straight tetrahedron on the corners.
pub fn dihedral_angles(x: [[f64; 3]; 4]) -> [f64; 6] {
    let mut out = [0.0; 6];
    for (e, (a, b)) in TET_EDGES.iter().enumerate() {
        let others: Vec<usize> = (0..4).filter(|i| i != a && i != b).collect();
        let (c, d) = (others[0], others[1]);
        let axis = sub(x[*b], x[*a]);
        // Normals of the two faces through the edge, each pointing towards the other vertex.
        let u = sub(x[c], x[*a]);
        let v = sub(x[d], x[*a]);
        let pu = sub(u, scale(axis, dot(u, axis) / dot(axis, axis)));
        let pv = sub(v, scale(axis, dot(v, axis) / dot(axis, axis)));
        let cosang = dot(pu, pv) / (dot(pu, pu) * dot(pv, pv)).sqrt();
        out[e] = cosang.clamp(-1.0, 1.0).acos().to_degrees();
    }
    out
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Points where the Jacobian of a curved element is sampled: its nodes and its centroid.
fn sample_points() -> impl Iterator<Item = [f64; 3]> {
    p2::NODES
        .into_iter()
        .chain(std::iter::once([0.25, 0.25, 0.25]))
}

/// Element coordinates.
pub fn element_nodes(m: &TetMesh, e: usize) -> [[f64; 3]; 10] {
    std::array::from_fn(|i| m.nodes[m.tets[e][i]])
}

/// Quality figures of every element.
pub fn quality(m: &TetMesh) -> Quality {
    let mut q = Quality {
        min_dihedral_deg: 180.0,
        max_dihedral_deg: 0.0,
        min_jacobian_ratio: f64::INFINITY,
        worst_element: 0,
    };
    for e in 0..m.tets.len() {
        let x = element_nodes(m, e);
        for a in dihedral_angles([x[0], x[1], x[2], x[3]]) {
            q.min_dihedral_deg = q.min_dihedral_deg.min(a);
            q.max_dihedral_deg = q.max_dihedral_deg.max(a);
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for xi in sample_points() {
            let (_, d) = p2::jacobian(&x, xi);
            lo = lo.min(d);
            hi = hi.max(d);
        }
        let ratio = if hi > 0.0 { lo / hi } else { f64::NEG_INFINITY };
        if ratio < q.min_jacobian_ratio {
            q.min_jacobian_ratio = ratio;
            q.worst_element = e;
        }
    }
    q
}

/// Reject a mesh with an inverted or degenerate element.
pub fn check(m: &TetMesh) -> Result<Quality, MeshError> {
    for e in 0..m.tets.len() {
        let x = element_nodes(m, e);
        if sample_points().any(|xi| !(p2::jacobian(&x, xi).1 > 0.0)) {
            return Err(MeshError::BadElement {
                element: e,
                what: "inverted (its Jacobian determinant is not positive everywhere)".into(),
            });
        }
        let min_dihedral = dihedral_angles([x[0], x[1], x[2], x[3]])
            .into_iter()
            .fold(180.0, f64::min);
        if min_dihedral < MIN_DIHEDRAL_DEG {
            return Err(MeshError::BadElement {
                element: e,
                what: format!(
                    "degenerate (dihedral angle {min_dihedral:.3} degrees < {MIN_DIHEDRAL_DEG})"
                ),
            });
        }
    }
    let q = quality(m);
    if q.min_jacobian_ratio < MIN_JACOBIAN_RATIO {
        return Err(MeshError::BadElement {
            element: q.worst_element,
            what: format!(
                "too distorted (Jacobian ratio {:.3} < {MIN_JACOBIAN_RATIO})",
                q.min_jacobian_ratio
            ),
        });
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regular_tetrahedron_angles_and_an_inverted_element_is_refused() {
        let x = [
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ];
        for a in dihedral_angles(x) {
            assert!((a - (1.0f64 / 3.0).acos().to_degrees()).abs() < 1e-9);
        }
        let mut nodes: Vec<[f64; 3]> = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        for (a, b) in TET_EDGES {
            let (p, q) = (nodes[a], nodes[b]);
            nodes.push([
                (p[0] + q[0]) / 2.0,
                (p[1] + q[1]) / 2.0,
                (p[2] + q[2]) / 2.0,
            ]);
        }
        let mut m = TetMesh {
            nodes,
            tets: vec![[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]],
            regions: vec![0],
            faces: vec![],
            footprints: 0,
            vertices: 4,
        };
        assert!(check(&m).is_ok());
        m.tets[0].swap(1, 2);
        m.tets[0].swap(4, 6); // keep the mid-side nodes consistent with the swapped corners
        m.tets[0].swap(8, 9);
        assert!(matches!(check(&m), Err(MeshError::BadElement { .. })));
    }
}
