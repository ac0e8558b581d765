//! Axisymmetric elasticity on 6-node triangles in (r, z): the exact and cheap model of
//! circumferential bands on a cylinder or taper, the independent reference for the 3D
//! compliance, and a fast path a study can choose. Same outputs as the 3D path.
//!
//! Unknowns (u_r, u_z) per node; strains (e_rr, e_zz, e_tt, g_rz) =
//! (du_r/dr, du_z/dz, u_r/r, du_r/dz + du_z/dr); integrals carry the 2 pi r of the revolution.

use crate::FemError;
use crate::element::Material;
use crate::quadrature::tri_collapsed;
use crate::solid::{
    Dofs, EndCondition, Factorization, Fill, Options, Ordering, SolveStats, Supports,
    TissueCompliance, factorize, footprint_compliance, lower_triplets, metis_order,
};
use cuffsim_mesh::axisym::{AxisymMesh, EdgeKind};
use faer::sparse::{SparseColMat, Triplet};
use rayon::prelude::*;
use std::f64::consts::PI;
use std::time::Instant;

use cuffsim_mesh::p2::tri6;

/// Element stiffness, 12 x 12 row-major (dof 2 n + i, i = 0 for r, 1 for z).
pub fn stiffness(x: &[[f64; 2]; 6], m: &Material) -> [f64; 144] {
    let (lam, mu) = (m.lambda(), m.mu());
    let d = [
        [lam + 2.0 * mu, lam, lam, 0.0],
        [lam, lam + 2.0 * mu, lam, 0.0],
        [lam, lam, lam + 2.0 * mu, 0.0],
        [0.0, 0.0, 0.0, mu],
    ];
    let rule = tri_collapsed(4);
    let mut k = [0.0; 144];
    for (p, w) in rule.points.iter().zip(&rule.weights) {
        let (n, dn) = tri6(p[0], p[1]);
        let mut j = [[0.0; 2]; 2]; // j[i][k] = d x_i / d xi_k
        let mut r = 0.0;
        for a in 0..6 {
            r += n[a] * x[a][0];
            for i in 0..2 {
                for kk in 0..2 {
                    j[i][kk] += x[a][i] * dn[a][kk];
                }
            }
        }
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        let inv = [
            [j[1][1] / det, -j[0][1] / det],
            [-j[1][0] / det, j[0][0] / det],
        ];
        // B (4 x 12).
        let mut bm = [[0.0; 12]; 4];
        for a in 0..6 {
            let dr = dn[a][0] * inv[0][0] + dn[a][1] * inv[1][0];
            let dz = dn[a][0] * inv[0][1] + dn[a][1] * inv[1][1];
            bm[0][2 * a] = dr;
            bm[1][2 * a + 1] = dz;
            bm[2][2 * a] = n[a] / r;
            bm[3][2 * a] = dz;
            bm[3][2 * a + 1] = dr;
        }
        let f = w * det * 2.0 * PI * r;
        for s in 0..12 {
            let db: [f64; 4] = std::array::from_fn(|i| (0..4).map(|q| d[i][q] * bm[q][s]).sum());
            for t in 0..12 {
                k[t * 12 + s] += f * (0..4).map(|i| bm[i][t] * db[i]).sum::<f64>();
            }
        }
    }
    k
}

/// The b_j = int over footprint j of N^T n 2 pi r ds (2 x nodes, full length).
pub fn footprint_vectors(mesh: &AxisymMesh) -> Vec<Vec<f64>> {
    let mut b = vec![vec![0.0; 2 * mesh.nodes.len()]; mesh.footprints];
    let (gx, gw) = crate::quadrature::gauss_legendre_01(4);
    for e in &mesh.edges {
        let EdgeKind::Skin { footprint: Some(j) } = e.kind else {
            continue;
        };
        let x = [
            mesh.nodes[e.nodes[0]],
            mesh.nodes[e.nodes[1]],
            mesh.nodes[e.nodes[2]],
        ];
        for (s, w) in gx.iter().zip(&gw) {
            // Quadratic line: N0 = (1 - s)(1 - 2 s), N1 = s (2 s - 1), N2 = 4 s (1 - s).
            let n = [
                (1.0 - s) * (1.0 - 2.0 * s),
                s * (2.0 * s - 1.0),
                4.0 * s * (1.0 - s),
            ];
            let dn = [4.0 * s - 3.0, 4.0 * s - 1.0, 4.0 - 8.0 * s];
            let (mut r, mut t) = (0.0, [0.0; 2]);
            for a in 0..3 {
                r += n[a] * x[a][0];
                for i in 0..2 {
                    t[i] += dn[a] * x[a][i];
                }
            }
            // Counter-clockwise boundary: outward normal = tangent turned clockwise.
            let nds = [t[1], -t[0]];
            for a in 0..3 {
                for i in 0..2 {
                    b[j][2 * e.nodes[a] + i] += w * n[a] * nds[i] * 2.0 * PI * r;
                }
            }
        }
    }
    b
}

/// C of the footprints from the half-section: same definition as the 3D path.
pub fn compliance(
    mesh: &AxisymMesh,
    m: &Material,
    supports: &Supports,
    options: &Options,
) -> Result<TissueCompliance, FemError> {
    if !(m.youngs_modulus_pa > 0.0 && m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
        return Err(FemError::Material(format!(
            "E = {} Pa, nu = {}: need E > 0 and -1 < nu < 0.5",
            m.youngs_modulus_pa, m.poisson_ratio
        )));
    }
    let t_asm = Instant::now();
    let bone_holds = supports.check(mesh.edges.iter().any(|e| e.kind == EdgeKind::Bone))?;
    let mut fixed = vec![false; 2 * mesh.nodes.len()];
    for e in &mesh.edges {
        let comps: &[usize] = match (e.kind, supports.bottom, supports.top) {
            (EdgeKind::Bone, ..) if bone_holds => &[0, 1],
            (EdgeKind::Axis, ..) => &[0],
            (EdgeKind::EndBottom, EndCondition::Sliding, _)
            | (EdgeKind::EndTop, _, EndCondition::Sliding) => &[1],
            (EdgeKind::EndBottom, EndCondition::Clamped, _)
            | (EdgeKind::EndTop, _, EndCondition::Clamped) => &[0, 1],
            _ => &[],
        };
        for &n in &e.nodes {
            for &c in comps {
                fixed[2 * n + c] = true;
            }
        }
    }
    let dofs = Dofs::from_fixed(&fixed);
    let (map, free) = (&dofs.map, dofs.free);
    let triplets: Vec<Triplet<usize, usize, f64>> = mesh
        .tris
        .par_iter()
        .flat_map_iter(|t| {
            let x: [[f64; 2]; 6] = std::array::from_fn(|i| mesh.nodes[t[i]]);
            let k = stiffness(&x, m);
            let idx: [Option<usize>; 12] = std::array::from_fn(|d| map[2 * t[d / 2] + d % 2]);
            lower_triplets(&idx, &k)
        })
        .collect();
    let k = SparseColMat::try_new_from_triplets(free, free, &triplets)
        .map_err(|e| FemError::Solver(format!("assembling: {e:?}")))?;
    let assemble_s = t_asm.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let fill = match options.ordering {
        Ordering::Amd => Fill::Amd,
        Ordering::Metis => {
            let elements: Vec<Vec<usize>> = mesh.tris.iter().map(|t| t.to_vec()).collect();
            Fill::Permutation(metis_order(&elements, mesh.nodes.len(), 2, &dofs)?)
        }
    };
    let ordering_s = t0.elapsed().as_secs_f64();
    let fact: Factorization = factorize(&k, &fill, options.par)?;
    let t1 = Instant::now();
    let b = footprint_vectors(mesh);
    let (c, phi) = footprint_compliance(&fact, &dofs, &b);
    let solve_s = t1.elapsed().as_secs_f64();
    let nnz_k_lower = k.compute_nnz();
    Ok(TissueCompliance {
        c_m3_pa: c,
        phi,
        matrix: options.keep_matrix.then_some(k),
        pressure: None,
        stats: SolveStats {
            nodes: mesh.nodes.len(),
            elements: mesh.tris.len(),
            dofs: 2 * mesh.nodes.len(),
            free_dofs: free,
            nnz_k_lower,
            factor_values: fact.factor_values,
            ordering: options.ordering,
            formulation: crate::solid::Formulation::Displacement,
            factor_kind: fact.kind,
            assemble_s,
            ordering_s,
            symbolic_s: fact.symbolic_s,
            numeric_s: fact.numeric_s,
            solve_s,
        },
    })
}
