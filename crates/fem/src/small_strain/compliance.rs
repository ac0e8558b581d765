//! The 3D tissue from the mesh to its compliance matrix, in the formulation the materials
//! call for (docs/model.md section 5).

use crate::assembly::dofs::Supports;
use crate::assembly::reduction::{ReductionOptions, TissueCompliance};
use crate::assembly::system::reduce;
use crate::error::FemError;
use crate::small_strain::element::Material;
use crate::small_strain::mixed::MixedSystem;
use crate::small_strain::solid::{SolidSystem, check_materials};
use cuffsim_mesh::TetMesh;

/// Everything from the mesh to C: assemble, factorise once, solve all footprints together,
/// `C_ij = -b_i . phi_j` with `K phi_j = -b_j`, in the formulation `options` choose for these
/// materials (the displacement form, or the mixed one: [`MixedSystem`]).
pub fn compliance(
    mesh: &TetMesh,
    materials: &[Material],
    supports: &Supports,
    options: &ReductionOptions,
) -> Result<TissueCompliance, FemError> {
    check_materials(mesh, materials)?;
    if options.formulation.is_mixed(materials) {
        let system = MixedSystem::new(mesh, materials, supports)?;
        return reduce(&system, options);
    }
    reduce(&SolidSystem::new(mesh, materials, supports)?, options)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assembly::system::{ELEMENT_BLOCK, ElementSystem, assemble_system, lower_entries};
    use crate::assembly::topology::Topology;
    use cuffsim_mesh::{Bone, Footprint, LimbGeometry, mesh_limb};
    use faer::sparse::SparseColMat;
    use faer::sparse::Triplet;

    fn small_limb() -> cuffsim_mesh::TetMesh {
        let bone = Some(Bone {
            radius_m: 0.012,
            offset_m: [0.0, 0.0],
        });
        let g = LimbGeometry::cylinder(0.05, 0.1, bone);
        mesh_limb(&g, &Footprint::tile(0.1, 2), 0.015).unwrap()
    }

    /// faer's general triplet assembly of the same element matrices, as the reference.
    fn by_triplets(system: &impl ElementSystem) -> SparseColMat<usize, f64> {
        let total = system.dofs().free + system.extra_unknowns();
        let triplets: Vec<Triplet<usize, usize, f64>> = (0..system.element_count())
            .flat_map(|e| {
                let (idx, k) = system.element_matrix(e);
                lower_entries(&idx)
                    .map(|(r, c, local)| Triplet::new(r, c, k[local]))
                    .collect::<Vec<_>>()
            })
            .collect();
        SparseColMat::try_new_from_triplets(total, total, &triplets).unwrap()
    }

    fn assert_same(a: &SparseColMat<usize, f64>, b: &SparseColMat<usize, f64>) {
        assert_eq!(a.symbolic().col_ptr(), b.symbolic().col_ptr());
        assert_eq!(a.symbolic().row_idx(), b.symbolic().row_idx());
        let scale = b.val().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, y) in a.val().iter().zip(b.val()) {
            // The two sum an entry's element contributions in different orders.
            assert!((x - y).abs() <= 1e-13 * scale, "{x} vs {y}");
        }
    }

    /// The block assembly builds the same pattern and values as faer's triplet assembly, for
    /// the displacement form and the mixed form (whose pressures couple only within a region).
    #[test]
    fn the_block_assembly_equals_faers_triplet_assembly() {
        let mesh = small_limb();
        let m = [Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: 0.45,
        }];
        let s = Supports::plane_strain();
        let solid = SolidSystem::new(&mesh, &m, &s).unwrap();
        assert!(
            solid.element_count() > ELEMENT_BLOCK,
            "the test must span blocks"
        );
        assert_same(&assemble_system(&solid).unwrap(), &by_triplets(&solid));
        let mixed = MixedSystem::new(&mesh, &m, &s).unwrap();
        assert_same(&assemble_system(&mixed).unwrap(), &by_triplets(&mixed));
    }

    /// The corner-graph ordering is a permutation of all nodes in which every mid-edge node
    /// comes before the earlier of its two corners, with no other corner in between.
    #[test]
    fn each_mid_edge_node_is_ordered_just_before_its_earlier_corner() {
        let mesh = small_limb();
        let elements: Vec<Vec<usize>> = mesh.tets.iter().map(|t| t.to_vec()).collect();
        let n = mesh.nodes.len();
        let perm =
            crate::assembly::ordering::node_order(&elements, n, &cuffsim_mesh::TET_EDGES).unwrap();
        let mut position = vec![usize::MAX; n];
        for (new, &old) in perm.iter().enumerate() {
            assert_eq!(position[old], usize::MAX, "node {old} twice");
            position[old] = new;
        }
        let mut corner = vec![false; n];
        for t in &mesh.tets {
            for &a in &t[..4] {
                corner[a] = true;
            }
        }
        for t in &mesh.tets {
            for (i, &(a, b)) in cuffsim_mesh::TET_EDGES.iter().enumerate() {
                let mid = position[t[4 + i]];
                let first = position[t[a]].min(position[t[b]]);
                assert!(mid < first, "mid-edge node after its corners");
                assert!(
                    perm[mid + 1..first].iter().all(|&v| !corner[v]),
                    "a corner between a mid-edge node and its corner"
                );
            }
        }
    }
}
