//! The displacement form of the 3D tissue on 10-node tetrahedra ([`SolidSystem`]): its
//! numbering, assembly, internal forces and footprint loads (docs/model.md section 5).

use crate::assembly::dofs::{Dofs, EndCondition, Supports};
use crate::assembly::reduction::Formulation;
use crate::assembly::system::{ElementSystem, assemble_system};
use crate::assembly::topology::OnMesh;
use crate::error::FemError;
use crate::quadrature::tri_collapsed;
use crate::small_strain::element::{self, Material};
use cuffsim_mesh::{FaceKind, TetMesh};
use faer::sparse::SparseColMat;

/// Number the free unknowns, or say which constraint is missing.
pub fn number_dofs(mesh: &TetMesh, supports: &Supports) -> Result<Dofs, FemError> {
    let bone_holds = supports.check(mesh.faces.iter().any(|f| f.kind == FaceKind::Bone))?;
    let mut fixed = vec![false; 3 * mesh.nodes.len()];
    for f in &mesh.faces {
        let comps: &[usize] = match (f.kind, supports.bottom, supports.top) {
            (FaceKind::Bone, ..) if bone_holds => &[0, 1, 2],
            (FaceKind::EndBottom, EndCondition::Sliding, _)
            | (FaceKind::EndTop, _, EndCondition::Sliding) => &[2],
            (FaceKind::EndBottom, EndCondition::Clamped, _)
            | (FaceKind::EndTop, _, EndCondition::Clamped) => &[0, 1, 2],
            _ => &[],
        };
        for &n in &f.nodes {
            for &c in comps {
                fixed[3 * n + c] = true;
            }
        }
    }
    Ok(Dofs::from_fixed(&fixed))
}

/// Assemble the lower triangle of the stiffness matrix over the free unknowns, elements in
/// parallel. `materials[r]` is the material of region r.
pub fn assemble(
    mesh: &TetMesh,
    materials: &[Material],
    dofs: &Dofs,
) -> Result<SparseColMat<usize, f64>, FemError> {
    assemble_system(&SolidSystem {
        mesh,
        materials,
        dofs: dofs.clone(),
    })
}

/// The displacement form of the 3D tissue on 10-node tetrahedra: three unknowns per node,
/// the element stiffness of [`element::stiffness`], L L^T.
pub struct SolidSystem<'a> {
    /// The mesh.
    pub mesh: &'a TetMesh,
    /// One material per region.
    pub materials: &'a [Material],
    /// The numbering of the unknowns.
    pub dofs: Dofs,
}

impl<'a> SolidSystem<'a> {
    /// The system of `mesh` held by `supports` (the error names a missing support).
    pub fn new(
        mesh: &'a TetMesh,
        materials: &'a [Material],
        supports: &Supports,
    ) -> Result<Self, FemError> {
        check_materials(mesh, materials)?;
        Ok(SolidSystem {
            mesh,
            materials,
            dofs: number_dofs(mesh, supports)?,
        })
    }
}

impl OnMesh for SolidSystem<'_> {
    type Mesh = TetMesh;
    fn mesh(&self) -> &TetMesh {
        self.mesh
    }
}

impl ElementSystem for SolidSystem<'_> {
    fn dofs(&self) -> &Dofs {
        &self.dofs
    }
    fn element_matrix(&self, e: usize) -> (Vec<Option<usize>>, Vec<f64>) {
        let t = &self.mesh.tets[e];
        let x: [[f64; 3]; 10] = std::array::from_fn(|i| self.mesh.nodes[t[i]]);
        let k = element::stiffness(&x, &self.materials[self.mesh.regions[e] as usize]);
        let idx = (0..30)
            .map(|d| self.dofs.map[3 * t[d / 3] + d % 3])
            .collect();
        (idx, k.to_vec())
    }
    fn footprint_vectors(&self) -> Vec<Vec<f64>> {
        footprint_vectors(self.mesh)
    }
    fn formulation(&self) -> Formulation {
        Formulation::Displacement
    }
}

/// Internal nodal forces K u (full length, 3 x nodes) of a full-length displacement `u`, by an
/// element loop: at supported unknowns these are the reactions.
pub fn internal_forces(mesh: &TetMesh, materials: &[Material], u: &[f64]) -> Vec<f64> {
    let mut f = vec![0.0; u.len()];
    for (e, t) in mesh.tets.iter().enumerate() {
        let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
        let k = element::stiffness(&x, &materials[mesh.regions[e] as usize]);
        for a in 0..30 {
            let ga = 3 * t[a / 3] + a % 3;
            f[ga] += (0..30)
                .map(|b| k[a * 30 + b] * u[3 * t[b / 3] + b % 3])
                .sum::<f64>();
        }
    }
    f
}

/// `int N_a n dS` over one curved 6-node face (outward normal), per face node, m^2.
pub fn face_normal_integrals(x: &[[f64; 3]; 6]) -> [[f64; 3]; 6] {
    let rule = tri_collapsed(3);
    let mut out = [[0.0; 3]; 6];
    for (p, w) in rule.points.iter().zip(&rule.weights) {
        let (c, n) = cuffsim_mesh::p2::tri6_normal(x, p[0], p[1]);
        for a in 0..6 {
            for i in 0..3 {
                out[a][i] += w * n[a] * c[i];
            }
        }
    }
    out
}

/// The vectors b_j = int over footprint j of N^T n dS, full length 3 x nodes (docs/model.md
/// section 5: a unit pressure on footprint j is the load -b_j).
pub fn footprint_vectors(mesh: &TetMesh) -> Vec<Vec<f64>> {
    let mut b = vec![vec![0.0; 3 * mesh.nodes.len()]; mesh.footprints];
    for f in &mesh.faces {
        if let FaceKind::Skin { footprint: Some(j) } = f.kind {
            let x: [[f64; 3]; 6] = std::array::from_fn(|a| mesh.nodes[f.nodes[a]]);
            let v = face_normal_integrals(&x);
            for a in 0..6 {
                for i in 0..3 {
                    b[j][3 * f.nodes[a] + i] += v[a][i];
                }
            }
        }
    }
    b
}

/// Every region's material is physical and every region has one.
pub fn check_materials(mesh: &TetMesh, materials: &[Material]) -> Result<(), FemError> {
    for (r, m) in materials.iter().enumerate() {
        if let Err(FemError::Material(why)) = m.check() {
            return Err(FemError::Material(format!("region {r}: {why}")));
        }
    }
    match mesh
        .regions
        .iter()
        .find(|&&r| r as usize >= materials.len())
    {
        Some(r) => Err(FemError::Material(format!("region {r} has no material"))),
        None => Ok(()),
    }
}
