//! The axisymmetric (r, z) mesh of a limb with circumferential bands: 6-node triangles on the
//! half-section r in [a, R(z)] (a = bone radius, or 0 on the axis), z in [0, L], with nodes on
//! every band edge. The geometry is exact for cylinders and piecewise-linear tapers.

use crate::MeshError;
use crate::geometry::{Footprint, LimbGeometry};
use crate::limb3d::{EdgeGrading, Grading, graded};
use serde::Serialize;
use std::collections::HashMap;

/// What a boundary edge of the half-section is part of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeKind {
    /// The skin, with the footprint holding the edge.
    Skin {
        /// Index of the footprint, if any.
        footprint: Option<usize>,
    },
    /// The bone surface r = a.
    Bone,
    /// The symmetry axis r = 0.
    Axis,
    /// z = 0.
    EndBottom,
    /// z = L.
    EndTop,
}

/// A boundary edge: end nodes and mid node, ordered counter-clockwise around the section
/// (the outward normal is the tangent turned clockwise).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoundaryEdge {
    /// Nodes: start, end, middle.
    pub nodes: [usize; 3],
    /// What it belongs to.
    pub kind: EdgeKind,
}

/// A mesh of 6-node triangles in the (r, z) half-plane.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisymMesh {
    /// (r, z) of each node, m.
    pub nodes: Vec<[f64; 2]>,
    /// Triangles: corners counter-clockwise, then mid-sides of (0,1), (1,2), (2,0).
    pub tris: Vec<[usize; 6]>,
    /// Boundary edges.
    pub edges: Vec<BoundaryEdge>,
    /// Number of footprints.
    pub footprints: usize,
}

/// Mesh the half-section with element size about `h` (m), graded at the footprints' edges for
/// the linear compliance. Footprints must be full bands.
pub fn mesh_axisym(
    g: &LimbGeometry,
    footprints: &[Footprint],
    h: f64,
) -> Result<AxisymMesh, MeshError> {
    mesh_axisym_sized(g, footprints, h, h, EdgeGrading::Linear)
}

/// The section's inner radius: the bone's (centred, straight), or 0 on the axis. An offset
/// bone or one with a course, layers under the skin or rods are not this mesher's.
fn inner_radius(g: &LimbGeometry) -> Result<f64, MeshError> {
    if !g.skin_layers_m.is_empty() {
        return Err(MeshError::Geometry(
            "skin layers are meshed in 3D only: use the 3D mesh".into(),
        ));
    }
    if !g.rods.is_empty() {
        return Err(MeshError::Geometry(
            "a rod off the axis is meshed in 3D only: use the 3D mesh".into(),
        ));
    }
    if !g.bone_course.is_empty() {
        return Err(MeshError::Geometry(
            "a bone whose section changes along the limb is meshed in 3D only: use the 3D mesh"
                .into(),
        ));
    }
    match &g.bone {
        None => Ok(0.0),
        Some(b) if b.offset_m == [0.0, 0.0] => Ok(b.radius_m),
        Some(_) => Err(MeshError::Geometry(
            "an offset bone is not axisymmetric: use the 3D mesh".into(),
        )),
    }
}

/// Mesh the half-section with radial size `h_r` and axial size `h_z` (m), the layers graded
/// towards the footprints' edges as `edge_grading` says.
pub fn mesh_axisym_sized(
    g: &LimbGeometry,
    footprints: &[Footprint],
    h_r: f64,
    h_z: f64,
    edge_grading: EdgeGrading,
) -> Result<AxisymMesh, MeshError> {
    g.validate()?;
    for (i, f) in footprints.iter().enumerate() {
        f.validate(i, g)?;
        if f.sector.is_some() {
            return Err(MeshError::Footprint {
                index: i + 1,
                reason: "an angular sector is not axisymmetric: use the 3D mesh".into(),
            });
        }
    }
    let a = inner_radius(g)?;
    let zs = crate::limb3d::z_layers_for(g, footprints, h_z, edge_grading);
    let ts = graded(
        g.min_radius() - a,
        h_r,
        (Grading::None, Grading::Surface),
        h_r,
    );
    let nr = ts.len() - 1;
    let id = |i: usize, k: usize| k * (nr + 1) + i;
    let mut nodes = Vec::with_capacity((nr + 1) * zs.len());
    for &z in &zs {
        let r_out = g.radius_at(z);
        for i in 0..=nr {
            nodes.push([a + (r_out - a) * ts[i], z]);
        }
    }
    let mut corners = Vec::new();
    for k in 0..zs.len() - 1 {
        for i in 0..nr {
            let (p, q, r, s) = (id(i, k), id(i + 1, k), id(i + 1, k + 1), id(i, k + 1));
            // Alternate the diagonal so the mesh has no preferred direction.
            if (i + k) % 2 == 0 {
                corners.push([p, q, r]);
                corners.push([p, r, s]);
            } else {
                corners.push([p, q, s]);
                corners.push([q, r, s]);
            }
        }
    }
    let mut mid: HashMap<(usize, usize), usize> = HashMap::new();
    let mut tris = Vec::with_capacity(corners.len());
    for c in &corners {
        let mut t = [c[0], c[1], c[2], 0, 0, 0];
        for (e, (u, v)) in [(0, 1), (1, 2), (2, 0)].into_iter().enumerate() {
            let key = (c[u].min(c[v]), c[u].max(c[v]));
            t[3 + e] = *mid.entry(key).or_insert_with(|| {
                let (p, q) = (nodes[key.0], nodes[key.1]);
                nodes.push([(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0]);
                nodes.len() - 1
            });
        }
        tris.push(t);
    }
    // Boundary edges, counter-clockwise: bottom (r increasing), skin (z increasing), top (r
    // decreasing), inner (z decreasing).
    let last = zs.len() - 1;
    let m = |p: usize, q: usize| mid[&(p.min(q), p.max(q))];
    let mut edges = Vec::new();
    for i in 0..nr {
        let (p, q) = (id(i, 0), id(i + 1, 0));
        edges.push(BoundaryEdge {
            nodes: [p, q, m(p, q)],
            kind: EdgeKind::EndBottom,
        });
    }
    for k in 0..last {
        let (p, q) = (id(nr, k), id(nr, k + 1));
        let zc = 0.5 * (zs[k] + zs[k + 1]);
        let footprint = footprints.iter().position(|f| f.contains(zc, 0.0));
        edges.push(BoundaryEdge {
            nodes: [p, q, m(p, q)],
            kind: EdgeKind::Skin { footprint },
        });
    }
    for i in (0..nr).rev() {
        let (p, q) = (id(i + 1, last), id(i, last));
        edges.push(BoundaryEdge {
            nodes: [p, q, m(p, q)],
            kind: EdgeKind::EndTop,
        });
    }
    let inner = if a > 0.0 {
        EdgeKind::Bone
    } else {
        EdgeKind::Axis
    };
    for k in (0..last).rev() {
        let (p, q) = (id(0, k + 1), id(0, k));
        edges.push(BoundaryEdge {
            nodes: [p, q, m(p, q)],
            kind: inner,
        });
    }
    Ok(AxisymMesh {
        nodes,
        tris,
        edges,
        footprints: footprints.len(),
    })
}
