//! Axisymmetric elasticity on 6-node triangles in (r, z): the exact and cheap model of
//! circumferential bands on a cylinder or taper, the independent reference for the 3D
//! compliance, and a fast path a study can choose. Same outputs as the 3D path.
//!
//! Unknowns (u_r, u_z) per node; strains (e_rr, e_zz, e_tt, g_rz) =
//! (du_r/dr, du_z/dz, u_r/r, du_r/dz + du_z/dr); integrals carry the 2 pi r of the revolution.

use crate::assembly::system::ElementSystem;
use crate::assembly::topology::OnMesh;
use crate::assembly::{
    Dofs, EndCondition, Formulation, ReductionOptions, Supports, TissueCompliance,
};
use crate::axisym_geometry::{edge_point, geometry_at};
use crate::error::FemError;
use crate::quadrature::tri_collapsed;
use crate::small_strain::element::Material;
use cuffsim_mesh::axisym::{AxisymMesh, EdgeKind};
use std::f64::consts::PI;

/// Element stiffness, 12 x 12 row-major (dof 2 n + i, i = 0 for r, 1 for z).
pub fn stiffness(x: &[[f64; 2]; 6], m: &Material) -> [f64; 144] {
    stiffness_lame(x, m.lambda(), m.mu())
}

/// The Taylor-Hood blocks in (r, z), as [`crate::small_strain::element::mixed_blocks`] in 3D: the coupling
/// `B[c][2 a + i] = int L_c div(N_a e_i) 2 pi r dA` (div u = du_r/dr + u_r/r + du_z/dz) and
/// `M[c][d] = int L_c L_d / lambda 2 pi r dA`.
pub fn mixed_blocks(x: &[[f64; 2]; 6], lam: f64) -> ([f64; 36], [f64; 9]) {
    let (mut b, mut m) = ([0.0; 36], [0.0; 9]);
    let rule = tri_collapsed(4);
    for (p, w) in rule.points.iter().zip(&rule.weights) {
        let (n, g, r, det) = geometry_at(x, *p);
        let l = [1.0 - p[0] - p[1], p[0], p[1]];
        let f = w * det * 2.0 * PI * r;
        for c in 0..3 {
            for a in 0..6 {
                b[c * 12 + 2 * a] += f * l[c] * (g[a][0] + n[a] / r);
                b[c * 12 + 2 * a + 1] += f * l[c] * g[a][1];
            }
            for d in 0..3 {
                m[c * 3 + d] += f * l[c] * l[d] / lam;
            }
        }
    }
    (b, m)
}

/// [`stiffness`] with Lame's parameters given.
pub fn stiffness_lame(x: &[[f64; 2]; 6], lam: f64, mu: f64) -> [f64; 144] {
    let d = [
        [lam + 2.0 * mu, lam, lam, 0.0],
        [lam, lam + 2.0 * mu, lam, 0.0],
        [lam, lam, lam + 2.0 * mu, 0.0],
        [0.0, 0.0, 0.0, mu],
    ];
    let rule = tri_collapsed(4);
    let mut k = [0.0; 144];
    for (p, w) in rule.points.iter().zip(&rule.weights) {
        let (n, g, r, det) = geometry_at(x, *p);
        // B (4 x 12).
        let mut bm = [[0.0; 12]; 4];
        for a in 0..6 {
            let (dr, dz) = (g[a][0], g[a][1]);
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
            let (n, _, r, t) = edge_point(&x, *s);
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

/// Number the free unknowns of the half-section held by `supports` (the axis holds u_r), or
/// say which constraint is missing.
pub fn number_dofs(mesh: &AxisymMesh, supports: &Supports) -> Result<Dofs, FemError> {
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
    Ok(Dofs::from_fixed(&fixed))
}

/// The axisymmetric tissue on 6-node triangles: (u_r, u_z) per node, the displacement form
/// (L L^T) or, with corner pressures numbered by node after the displacements, the mixed form
/// of [`crate::small_strain::mixed`] in (r, z) (L D L^T).
pub struct AxisymSystem<'a> {
    /// The half-section mesh.
    pub mesh: &'a AxisymMesh,
    /// The material.
    pub material: Material,
    /// The numbering of the nodal unknowns.
    pub dofs: Dofs,
    /// Mixed form: the pressure unknowns, unknown v at corner node v (the mesher numbers the
    /// corners first); empty for the displacement form. Held as a list so that
    /// [`ElementSystem::extra_unknowns_at`] can hand out node v's one as a slice.
    pressures: Vec<usize>,
}

impl<'a> AxisymSystem<'a> {
    /// The system of `mesh` held by `supports`, in the formulation `formulation` chooses for
    /// `m` (the error names a missing support or a material the form cannot take).
    pub fn new(
        mesh: &'a AxisymMesh,
        m: &Material,
        supports: &Supports,
        formulation: Formulation,
    ) -> Result<Self, FemError> {
        m.check()?;
        let dofs = number_dofs(mesh, supports)?;
        let mixed = formulation.is_mixed(std::slice::from_ref(m));
        if mixed {
            crate::small_strain::mixed::check_mixed_materials(std::slice::from_ref(m))?;
        }
        // Corner nodes carry the pressure of the mixed form; the mesher numbers them first.
        let nv = if mixed {
            mesh.tris
                .iter()
                .flat_map(|t| t[..3].iter().copied())
                .max()
                .map_or(0, |v| v + 1)
        } else {
            0
        };
        Ok(AxisymSystem {
            mesh,
            material: *m,
            dofs,
            pressures: (0..nv).collect(),
        })
    }
}

/// The local coordinates of a 6-node triangle's nodes ([`AxisymMesh::tris`]' order).
pub(crate) const TRI6_NODES: [[f64; 2]; 6] = [
    [0.0, 0.0],
    [1.0, 0.0],
    [0.0, 1.0],
    [0.5, 0.0],
    [0.5, 0.5],
    [0.0, 0.5],
];

impl OnMesh for AxisymSystem<'_> {
    type Mesh = AxisymMesh;
    fn mesh(&self) -> &AxisymMesh {
        self.mesh
    }
}

impl ElementSystem for AxisymSystem<'_> {
    fn dofs(&self) -> &Dofs {
        &self.dofs
    }
    fn extra_unknowns(&self) -> usize {
        self.pressures.len()
    }
    fn extra_unknowns_at(&self, n: usize) -> &[usize] {
        self.pressures.get(n..n + 1).unwrap_or(&[])
    }
    fn element_matrix(&self, e: usize) -> (Vec<Option<usize>>, Vec<f64>) {
        let t = &self.mesh.tris[e];
        let x: [[f64; 2]; 6] = std::array::from_fn(|i| self.mesh.nodes[t[i]]);
        let (map, m) = (&self.dofs.map, &self.material);
        if self.pressures.is_empty() {
            let k = stiffness(&x, m);
            let idx = (0..12).map(|d| map[2 * t[d / 2] + d % 2]).collect();
            return (idx, k.to_vec());
        }
        let a = stiffness_lame(&x, 0.0, m.mu());
        let (b, mm) = mixed_blocks(&x, m.lambda());
        let k = crate::small_strain::mixed::saddle_element(&a, &b, &mm, 12, 3);
        let free = self.dofs.free;
        let idx = (0..15)
            .map(|d| {
                if d < 12 {
                    map[2 * t[d / 2] + d % 2]
                } else {
                    Some(free + t[d - 12])
                }
            })
            .collect();
        (idx, k)
    }
    fn footprint_vectors(&self) -> Vec<Vec<f64>> {
        footprint_vectors(self.mesh)
    }
    fn formulation(&self) -> Formulation {
        if self.pressures.is_empty() {
            Formulation::Displacement
        } else {
            Formulation::Mixed
        }
    }
}

/// C of the footprints from the half-section: same definition as the 3D path.
pub fn compliance(
    mesh: &AxisymMesh,
    m: &Material,
    supports: &Supports,
    options: &ReductionOptions,
) -> Result<TissueCompliance, FemError> {
    crate::assembly::system::reduce(
        &AxisymSystem::new(mesh, m, supports, options.formulation)?,
        options,
    )
}

/// Strain (e_rr, e_zz, e_tt, g_rz) at local point `p` of a triangle with nodal displacements
/// `u` ((u_r, u_z) per node). On the axis (r = 0, where u_r = 0) the hoop strain u_r / r is
/// taken at its limit du_r/dr, so an axis point has finite strain and stress.
pub fn strain_at(x: &[[f64; 2]; 6], u: &[[f64; 2]; 6], p: [f64; 2]) -> [f64; 4] {
    let (n, g, r, _) = geometry_at(x, p);
    let size = x.iter().map(|q| q[0].abs()).fold(0.0, f64::max);
    let on_axis = r.abs() <= 1e-12 * size.max(f64::MIN_POSITIVE);
    let (mut err, mut ezz, mut ett, mut grz) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..6 {
        let (ur, uz) = (u[k][0], u[k][1]);
        err += g[k][0] * ur;
        ezz += g[k][1] * uz;
        if !on_axis {
            ett += n[k] * ur / r;
        }
        grz += g[k][1] * ur + g[k][0] * uz;
    }
    if on_axis {
        ett = err;
    }
    [err, ezz, ett, grz]
}

/// Stress (Voigt, Cartesian: xx, yy, zz, yz, xz, xy; Pa per Pa of footprint pressure) at the
/// point `p` = (x, y, z) for each unit-load solution, or `None` if the point is outside the
/// half-section. The (r, z) stresses of the triangle holding (r, z) are turned to the point's
/// angle; with the mixed form's corner pressures the volumetric part comes from them.
pub fn stresses_at(
    mesh: &AxisymMesh,
    m: &Material,
    phi: &[Vec<f64>],
    pressure: Option<&[Vec<f64>]>,
    p: [f64; 3],
) -> Option<Vec<[f64; 6]>> {
    let theta = p[1].atan2(p[0]);
    let (c, s) = (theta.cos(), theta.sin());
    let (e, [xi, eta]) = locate(mesh, p[0].hypot(p[1]), p[2])?;
    let t = &mesh.tris[e];
    let x: [[f64; 2]; 6] = std::array::from_fn(|i| mesh.nodes[t[i]]);
    let l = [1.0 - xi - eta, xi, eta];
    let (lam, mu) = (m.lambda(), m.mu());
    Some(
        phi.iter()
            .enumerate()
            .map(|(j, u)| {
                let ue: [[f64; 2]; 6] = std::array::from_fn(|k| [u[2 * t[k]], u[2 * t[k] + 1]]);
                let [err, ezz, ett, grz] = strain_at(&x, &ue, [xi, eta]);
                let vol = match pressure {
                    Some(pr) => (0..3).map(|q| l[q] * pr[j][t[q]]).sum(),
                    None => lam * (err + ezz + ett),
                };
                let (srr, szz, stt, srz) = (
                    vol + 2.0 * mu * err,
                    vol + 2.0 * mu * ezz,
                    vol + 2.0 * mu * ett,
                    mu * grz,
                );
                [
                    srr * c * c + stt * s * s,
                    srr * s * s + stt * c * c,
                    szz,
                    srz * s,
                    srz * c,
                    (srr - stt) * s * c,
                ]
            })
            .collect(),
    )
}

/// The triangle holding the section point (r, z) and its local coordinates (xi, eta) there,
/// by the corners' affine map (the section's edges are straight), or None outside it. A point
/// on a shared edge takes the first triangle found.
pub fn locate(mesh: &AxisymMesh, r0: f64, z0: f64) -> Option<(usize, [f64; 2])> {
    for (e, t) in mesh.tris.iter().enumerate() {
        let [a, b, d] = [mesh.nodes[t[0]], mesh.nodes[t[1]], mesh.nodes[t[2]]];
        let det = (b[0] - a[0]) * (d[1] - a[1]) - (d[0] - a[0]) * (b[1] - a[1]);
        let xi = ((r0 - a[0]) * (d[1] - a[1]) - (d[0] - a[0]) * (z0 - a[1])) / det;
        let eta = ((b[0] - a[0]) * (z0 - a[1]) - (r0 - a[0]) * (b[1] - a[1])) / det;
        if xi < -1e-12 || eta < -1e-12 || xi + eta > 1.0 + 1e-12 {
            continue;
        }
        return Some((e, [xi, eta]));
    }
    None
}
