//! The connectivity every discretisation shares: unknowns per node, nodes, elements, each
//! element's nodes and, for quadratic elements, the corners of each mid-edge node. The
//! small-strain systems ([`crate::assembly::ElementSystem`]) and the large-strain meshes
//! ([`crate::finite_strain::domain::Domain`]) both start from it, so each mesh states its
//! connectivity once, here.

use cuffsim_mesh::TetMesh;
use cuffsim_mesh::axisym::AxisymMesh;

/// The corners (local indices) of the 6-node triangle's mid-edge nodes 3, 4, 5.
pub const TRI6_EDGES: [(usize, usize); 3] = [(0, 1), (1, 2), (2, 0)];

/// A mesh's connectivity, as the assembly and the node ordering walk it.
pub trait Topology: Sync {
    /// Displacement components per node: 3 in 3D, 2 (u_r, u_z) axisymmetric.
    fn components(&self) -> usize;
    /// Nodes.
    fn node_count(&self) -> usize;
    /// Elements.
    fn element_count(&self) -> usize;
    /// Element `e`'s nodes, corners first.
    fn element_nodes(&self, e: usize) -> &[usize];
    /// The corners (local indices) of each mid-edge node, in order after the corners.
    fn mid_edges(&self) -> &[(usize, usize)];
}

/// A system over one mesh: its connectivity is the mesh's.
pub trait OnMesh: Sync {
    /// The mesh.
    type Mesh: Topology;
    /// The mesh it is assembled on.
    fn mesh(&self) -> &Self::Mesh;
}

impl<T: OnMesh> Topology for T {
    fn components(&self) -> usize {
        self.mesh().components()
    }
    fn node_count(&self) -> usize {
        self.mesh().node_count()
    }
    fn element_count(&self) -> usize {
        self.mesh().element_count()
    }
    fn element_nodes(&self, e: usize) -> &[usize] {
        self.mesh().element_nodes(e)
    }
    fn mid_edges(&self) -> &[(usize, usize)] {
        self.mesh().mid_edges()
    }
}

impl Topology for TetMesh {
    fn components(&self) -> usize {
        3
    }
    fn node_count(&self) -> usize {
        self.nodes.len()
    }
    fn element_count(&self) -> usize {
        self.tets.len()
    }
    fn element_nodes(&self, e: usize) -> &[usize] {
        &self.tets[e]
    }
    fn mid_edges(&self) -> &[(usize, usize)] {
        &cuffsim_mesh::TET_EDGES
    }
}

impl Topology for AxisymMesh {
    fn components(&self) -> usize {
        2
    }
    fn node_count(&self) -> usize {
        self.nodes.len()
    }
    fn element_count(&self) -> usize {
        self.tris.len()
    }
    fn element_nodes(&self, e: usize) -> &[usize] {
        &self.tris[e]
    }
    fn mid_edges(&self) -> &[(usize, usize)] {
        &TRI6_EDGES
    }
}
