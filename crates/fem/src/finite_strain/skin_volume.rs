//! The volume the tissue gives up under each footprint of a deformed 3D mesh, exact in the
//! displacement (not linearised), for the large-strain solve and its reduced model.

use crate::quadrature::{gauss_legendre_01, tri_collapsed};
use cuffsim_mesh::{FaceKind, TetMesh};

/// The current coordinates of a face's six nodes.
pub(crate) fn deformed_face(mesh: &TetMesh, nodes: &[usize; 6], u: &[f64]) -> [[f64; 3]; 6] {
    std::array::from_fn(|a| std::array::from_fn(|i| mesh.nodes[nodes[a]][i] + u[3 * nodes[a] + i]))
}

/// The footprints' inward volumes at displacement `u`, m^3: for each footprint, the volume
/// between its rest and deformed skin, closed along the footprint's edge by the ruled surface
/// swept by the edge's straight path from X to X + u, by the divergence theorem
/// (`V = 1/3 oint y . n dA` over the closed surface). To first order it is `-b_j . u`, the
/// linear code's footprint volume.
pub fn footprint_volumes(mesh: &TetMesh, u: &[f64]) -> Vec<f64> {
    let rule = tri_collapsed(3);
    let mut volumes = vec![0.0; mesh.footprints];
    // Edges of each footprint's faces, by (footprint, sorted corner pair): (count, oriented edge).
    // Ordered, so that the lateral strips are summed in the same order in every run (a hash
    // map's order changed the volumes' last bits from run to run).
    let mut edges: std::collections::BTreeMap<(usize, usize, usize), (usize, [usize; 3])> =
        std::collections::BTreeMap::new();
    for f in &mesh.faces {
        let FaceKind::Skin { footprint: Some(j) } = f.kind else {
            continue;
        };
        let x0: [[f64; 3]; 6] = std::array::from_fn(|a| mesh.nodes[f.nodes[a]]);
        let x1 = deformed_face(mesh, &f.nodes, u);
        let mut flux = 0.0;
        for (p, w) in rule.points.iter().zip(&rule.weights) {
            let (n0, s) = cuffsim_mesh::p2::tri6_normal(&x0, p[0], p[1]);
            let (n1, _) = cuffsim_mesh::p2::tri6_normal(&x1, p[0], p[1]);
            let at = |x: &[[f64; 3]; 6], i: usize| (0..6).map(|a| s[a] * x[a][i]).sum::<f64>();
            flux += w
                * (0..3)
                    .map(|i| at(&x0, i) * n0[i] - at(&x1, i) * n1[i])
                    .sum::<f64>();
        }
        volumes[j] += flux / 3.0;
        for (e, (a, b)) in [(0, 1), (1, 2), (2, 0)].into_iter().enumerate() {
            let (na, nb) = (f.nodes[a], f.nodes[b]);
            let entry = edges
                .entry((j, na.min(nb), na.max(nb)))
                .or_insert((0, [na, f.nodes[3 + e], nb]));
            entry.0 += 1;
        }
    }
    let (s_points, s_weights) = gauss_legendre_01(3);
    let (t_points, t_weights) = gauss_legendre_01(2);
    for (&(j, _, _), &(count, [a, m, b])) in &edges {
        if count != 1 {
            continue;
        }
        // The lateral strip y(s, t) = X(s) + t u(s) along the boundary edge a -> m -> b; its
        // outward normal is -(y_s x y_t) (the module's derivation: the edge runs
        // counter-clockwise seen from outside).
        let node = |n: usize| (mesh.nodes[n], [u[3 * n], u[3 * n + 1], u[3 * n + 2]]);
        let [(xa, ua), (xm, um), (xb, ub)] = [node(a), node(m), node(b)];
        let mut lateral = 0.0;
        for (s, ws) in s_points.iter().zip(&s_weights) {
            let n = [
                (1.0 - s) * (1.0 - 2.0 * s),
                4.0 * s * (1.0 - s),
                s * (2.0 * s - 1.0),
            ];
            let dn = [4.0 * s - 3.0, 4.0 - 8.0 * s, 4.0 * s - 1.0];
            let mix = |w: &[f64; 3], p: [f64; 3], q: [f64; 3], r: [f64; 3]| -> [f64; 3] {
                std::array::from_fn(|i| w[0] * p[i] + w[1] * q[i] + w[2] * r[i])
            };
            let (x, xs) = (mix(&n, xa, xm, xb), mix(&dn, xa, xm, xb));
            let (uu, us) = (mix(&n, ua, um, ub), mix(&dn, ua, um, ub));
            for (t, wt) in t_points.iter().zip(&t_weights) {
                let y: [f64; 3] = std::array::from_fn(|i| x[i] + t * uu[i]);
                let ys: [f64; 3] = std::array::from_fn(|i| xs[i] + t * us[i]);
                let c = cross(ys, uu);
                lateral -= ws * wt * (y[0] * c[0] + y[1] * c[1] + y[2] * c[2]);
            }
        }
        volumes[j] += lateral / 3.0;
    }
    volumes
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
