//! The mixed displacement-pressure (Taylor-Hood P2-P1) form of the 3D tissue problem, for
//! nearly incompressible tissue (nu near 0.5), where the pure-displacement P2 element begins
//! to lock. The pressure p = lambda div u lives on the vertices, one unknown per material at a
//! vertex where different materials meet ([`PressureDofs`]); the system
//! `[[A, B^T], [B, -M / lambda]]` is symmetric quasi-definite and is factorised as L D L^T
//! (faer's sparse LDL^T, same METIS ordering, each vertex's pressure next to its displacement).
//! Same outputs as the displacement form: C_ij = -b_i . phi_j with phi_j the displacement part.

use crate::assembly::system::ElementSystem;
use crate::assembly::topology::OnMesh;
use crate::assembly::{Dofs, Formulation, ReductionOptions, Supports, TissueCompliance};
use crate::error::FemError;
use crate::small_strain::element::{self, Material};
use crate::small_strain::solid::{footprint_vectors, number_dofs};
use cuffsim_mesh::TetMesh;

/// Refuse materials the mixed form cannot take: its pressure block is `-M / lambda`, and
/// lambda = E nu / ((1 + nu)(1 - 2 nu)) is 0 at nu = 0 and negative below, where the system is
/// singular or no longer quasi-definite. The form is for nearly incompressible tissue; the
/// displacement form is exact and locking-free there.
pub fn check_mixed_materials(materials: &[Material]) -> Result<(), FemError> {
    match materials.iter().position(|m| !(m.poisson_ratio > 0.0)) {
        Some(r) => Err(FemError::Material(format!(
            "the mixed form needs nu > 0 (its pressure block is -M / lambda, and lambda = 0 at \
             nu = 0), but material {} has nu = {}: use the displacement form, which is \
             locking-free at this nu",
            r + 1,
            materials[r].poisson_ratio
        ))),
        None => Ok(()),
    }
}

/// The pressure unknowns of the mixed form. p = lambda div u jumps where the material jumps
/// (lambda, or div u where mu does), so the pressure is continuous inside each material and
/// discontinuous across interfaces between different materials: one unknown per vertex per
/// material that meets it (regions of equal materials share theirs). On a one-material mesh
/// unknown v is vertex v; a vertex where several materials meet keeps v for the
/// lowest-numbered one and gets new unknowns, numbered after the vertices, for the others.
#[derive(Debug, Clone, PartialEq)]
pub struct PressureDofs {
    /// The pressure unknown of each element's four corners.
    pub corner: Vec<[usize; 4]>,
    /// The pressure unknowns at each vertex (one per material meeting it).
    pub at_vertex: Vec<Vec<usize>>,
    /// Number of pressure unknowns.
    pub count: usize,
}

/// Number the pressure unknowns of `mesh` with the `materials` of its regions
/// ([`PressureDofs`]).
pub fn pressure_dofs(mesh: &TetMesh, materials: &[Material]) -> PressureDofs {
    let nv = mesh.vertices;
    // Each region's material class: the first region with an equal material.
    let class: Vec<u32> = (0..materials.len())
        .map(|r| {
            materials
                .iter()
                .position(|m| *m == materials[r])
                .unwrap_or(r) as u32
        })
        .collect();
    let element_class: Vec<u32> = mesh
        .regions
        .iter()
        .map(|&r| class.get(r as usize).copied().unwrap_or(r))
        .collect();
    // The material classes meeting each vertex, sorted.
    let mut classes: Vec<Vec<u32>> = vec![Vec::new(); nv];
    for (t, &r) in mesh.tets.iter().zip(&element_class) {
        for &v in &t[..4] {
            if let Err(at) = classes[v].binary_search(&r) {
                classes[v].insert(at, r);
            }
        }
    }
    let mut count = nv;
    let mut at_vertex: Vec<Vec<usize>> = Vec::with_capacity(nv);
    for (v, cs) in classes.iter().enumerate() {
        let mut ids = vec![v];
        for _ in 1..cs.len() {
            ids.push(count);
            count += 1;
        }
        at_vertex.push(ids);
    }
    let corner = mesh
        .tets
        .iter()
        .zip(&element_class)
        .map(|(t, r)| {
            std::array::from_fn(|c| {
                let v = t[c];
                let k = classes[v]
                    .binary_search(r)
                    .expect("the element's material meets its vertex");
                at_vertex[v][k]
            })
        })
        .collect();
    PressureDofs {
        corner,
        at_vertex,
        count,
    }
}

/// The element system `[[A, B^T], [B, -M]]` (row-major, nu + np square) of a displacement block
/// `a` (nu x nu), coupling `b` (np x nu) and pressure block `m` (np x np).
pub(crate) fn saddle_element(a: &[f64], b: &[f64], m: &[f64], nu: usize, np: usize) -> Vec<f64> {
    let n = nu + np;
    let mut k = vec![0.0; n * n];
    for r in 0..nu {
        k[r * n..r * n + nu].copy_from_slice(&a[r * nu..r * nu + nu]);
    }
    for c in 0..np {
        for d in 0..nu {
            k[(nu + c) * n + d] = b[c * nu + d];
            k[d * n + nu + c] = b[c * nu + d];
        }
        for q in 0..np {
            k[(nu + c) * n + nu + q] = -m[c * np + q];
        }
    }
    k
}

/// The Taylor-Hood mixed form of the 3D tissue: P2 displacements (3 per node) and P1
/// pressures ([`PressureDofs`]) after them, the 34 x 34 saddle-point element system of
/// [`saddle_element`], L D L^T.
pub struct MixedSystem<'a> {
    /// The mesh.
    pub mesh: &'a TetMesh,
    /// One material per region.
    pub materials: &'a [Material],
    /// The numbering of the displacements.
    pub dofs: Dofs,
    /// The numbering of the pressures.
    pub pressures: PressureDofs,
}

impl<'a> MixedSystem<'a> {
    /// The system of `mesh` held by `supports`, or why it cannot be formed (a material the
    /// mixed form cannot take, a missing support).
    pub fn new(
        mesh: &'a TetMesh,
        materials: &'a [Material],
        supports: &Supports,
    ) -> Result<Self, FemError> {
        crate::small_strain::solid::check_materials(mesh, materials)?;
        check_mixed_materials(materials)?;
        Ok(MixedSystem {
            mesh,
            materials,
            dofs: number_dofs(mesh, supports)?,
            pressures: pressure_dofs(mesh, materials),
        })
    }
}

impl OnMesh for MixedSystem<'_> {
    type Mesh = TetMesh;
    fn mesh(&self) -> &TetMesh {
        self.mesh
    }
}

impl ElementSystem for MixedSystem<'_> {
    fn dofs(&self) -> &Dofs {
        &self.dofs
    }
    fn extra_unknowns(&self) -> usize {
        self.pressures.count
    }
    fn extra_unknowns_at(&self, n: usize) -> &[usize] {
        self.pressures
            .at_vertex
            .get(n)
            .map_or(&[], |p| p.as_slice())
    }
    fn element_matrix(&self, e: usize) -> (Vec<Option<usize>>, Vec<f64>) {
        let t = &self.mesh.tets[e];
        let x: [[f64; 3]; 10] = std::array::from_fn(|i| self.mesh.nodes[t[i]]);
        let m = &self.materials[self.mesh.regions[e] as usize];
        let a = element::stiffness_lame(&x, 0.0, m.mu());
        let (b, mm) = element::mixed_blocks(&x, m.lambda());
        // The 34 x 34 element system: displacements (30) then corner pressures (4).
        let k = saddle_element(&a, &b, &mm, 30, 4);
        let free = self.dofs.free;
        let idx = (0..34)
            .map(|d| {
                if d < 30 {
                    self.dofs.map[3 * t[d / 3] + d % 3]
                } else {
                    Some(free + self.pressures.corner[e][d - 30])
                }
            })
            .collect();
        (idx, k)
    }
    fn footprint_vectors(&self) -> Vec<Vec<f64>> {
        footprint_vectors(self.mesh)
    }
    fn formulation(&self) -> Formulation {
        Formulation::Mixed
    }
}

/// C of the footprints by the mixed formulation.
pub fn compliance(
    mesh: &TetMesh,
    materials: &[Material],
    supports: &Supports,
    options: &ReductionOptions,
) -> Result<TissueCompliance, FemError> {
    crate::assembly::system::reduce(&MixedSystem::new(mesh, materials, supports)?, options)
}

/// Internal nodal forces `A u + B^T p` (3 x nodes) of a mixed solution (displacement `u`, 3 x
/// nodes, pressures `p` numbered by [`pressure_dofs`]): at supported unknowns these are the
/// reactions.
pub fn internal_forces(mesh: &TetMesh, materials: &[Material], u: &[f64], p: &[f64]) -> Vec<f64> {
    let pd = pressure_dofs(mesh, materials);
    let mut f = vec![0.0; u.len()];
    for (e, t) in mesh.tets.iter().enumerate() {
        let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
        let m = &materials[mesh.regions[e] as usize];
        let a = element::stiffness_lame(&x, 0.0, m.mu());
        let (b, _) = element::mixed_blocks(&x, m.lambda());
        for r in 0..30 {
            let g = 3 * t[r / 3] + r % 3;
            f[g] += (0..30)
                .map(|c| a[r * 30 + c] * u[3 * t[c / 3] + c % 3])
                .sum::<f64>()
                + (0..4)
                    .map(|c| b[c * 30 + r] * p[pd.corner[e][c]])
                    .sum::<f64>();
        }
    }
    f
}
