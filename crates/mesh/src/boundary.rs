//! The boundary of a mesh of 10-node tetrahedra: the faces that belong to one element only.

use std::collections::HashMap;

/// Corner triples of each tetrahedron's faces, ordered so the right-hand normal points out of
/// a positively oriented element.
const FACES: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// The boundary faces of `tets` as 6-node triangles (corners outward, then the mid-side nodes
/// of (0,1), (1,2), (2,0), taken from the elements), sorted by their corners so the order is
/// deterministic.
pub(crate) fn boundary_faces(tets: &[[usize; 10]]) -> Vec<[usize; 6]> {
    let mut count: HashMap<[usize; 3], (u8, [usize; 3])> = HashMap::with_capacity(tets.len() * 2);
    let mut edge_mid: HashMap<(usize, usize), usize> = HashMap::with_capacity(tets.len() * 2);
    for e in tets {
        for (k, (a, b)) in crate::TET_EDGES.iter().enumerate() {
            edge_mid.insert((e[*a].min(e[*b]), e[*a].max(e[*b])), e[4 + k]);
        }
        for f in FACES {
            let face = [e[f[0]], e[f[1]], e[f[2]]];
            let mut key = face;
            key.sort_unstable();
            count
                .entry(key)
                .and_modify(|c| c.0 += 1)
                .or_insert((1, face));
        }
    }
    let mut boundary: Vec<[usize; 3]> = count
        .into_values()
        .filter(|(n, _)| *n == 1)
        .map(|(_, f)| f)
        .collect();
    boundary.sort_unstable();
    let mid = |a: usize, b: usize| edge_mid[&(a.min(b), a.max(b))];
    boundary
        .into_iter()
        .map(|f| {
            [
                f[0],
                f[1],
                f[2],
                mid(f[0], f[1]),
                mid(f[1], f[2]),
                mid(f[2], f[0]),
            ]
        })
        .collect()
}
