//! Limb geometry and its meshes (docs/model.md section 5): a cylinder or tapered limb, with or without
//! a rigid bone, bladder footprints on the skin as bands or angular sectors.
//!
//! The 3D mesher is deterministic and structured: a triangulated cross-section (concentric rings
//! around a proper core, or an O-grid around the bone) is extruded through z-layers placed on
//! every band edge, and each prism is split into three tetrahedra by the smallest-global-index
//! rule of Dompierre et al. (1999), which makes neighbouring splits conform. Elements are
//! 10-node (quadratic) tetrahedra; mid-side nodes of edges on the skin and the bone lie on the
//! exact curved surfaces. Element faces conform to every band and sector edge, so each boundary
//! face belongs wholly to one footprint or to none.
//!
//! Units: metres and radians.

#![forbid(unsafe_code)]

pub mod axisym;
mod boundary;
pub mod geometry;
pub mod gmsh;
mod limb3d;
pub mod p2;
pub mod quality;
pub mod surface;
pub mod vtk;

pub use geometry::{
    Bone, Course, CrossSection, Footprint, LimbGeometry, Preset, Sector, section_at,
};
pub use limb3d::{EdgeGrading, mesh_limb, mesh_limb_graded};
pub use quality::{Quality, quality};

use serde::Serialize;

/// Node order of a 10-node tetrahedron (VTK_QUADRATIC_TETRA): corners 0-3, then the mid-side
/// nodes of the edges listed here.
pub const TET_EDGES: [(usize, usize); 6] = [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)];

/// What a boundary face is part of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FaceKind {
    /// The skin; `footprint` is the bladder whose footprint holds the face (0-based), if any.
    Skin {
        /// Index of the footprint, if the face lies under a bladder.
        footprint: Option<usize>,
    },
    /// The bone surface.
    Bone,
    /// The end face at z = 0.
    EndBottom,
    /// The end face at z = L.
    EndTop,
}

/// A boundary face: a 6-node triangle (corners, then mid-sides of (0,1), (1,2), (2,0)), ordered
/// so that the right-hand normal points out of the body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoundaryFace {
    /// Node indices.
    pub nodes: [usize; 6],
    /// What it belongs to.
    pub kind: FaceKind,
}

/// A mesh of 10-node tetrahedra.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TetMesh {
    /// Node coordinates, m.
    pub nodes: Vec<[f64; 3]>,
    /// Elements: 10 node indices each, in [`TET_EDGES`] order.
    pub tets: Vec<[usize; 10]>,
    /// Tissue region of each element.
    pub regions: Vec<u32>,
    /// Boundary faces.
    pub faces: Vec<BoundaryFace>,
    /// Number of footprints.
    pub footprints: usize,
    /// Number of corner (vertex) nodes; they come first in `nodes`.
    pub vertices: usize,
}

/// Why a mesh could not be made or used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// The geometry is not usable.
    #[error("invalid limb geometry: {0}")]
    Geometry(String),
    /// A footprint is not usable.
    #[error("invalid footprint {index}: {reason}")]
    Footprint {
        /// 1-based footprint number.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// An element is inverted or degenerate.
    #[error("element {element} is {what} (quality check)")]
    BadElement {
        /// 0-based element index.
        element: usize,
        /// "inverted" or "degenerate (...)".
        what: String,
    },
}
