//! The meshes the large-strain problem ([`crate::finite_strain::newton`]) runs on: what Newton's
//! method needs of a discretisation, [`Domain`], in three parts: the connectivity the
//! small-strain systems share ([`Topology`]), the [`Elements`] (regions, numbering, each
//! element's [`ElementForces`], the deformation at points) and the [`SkinLoads`] (the follower
//! pressure's pieces, the footprints' vectors and volumes). The 3D 10-node tetrahedra
//! ([`TetMesh`], [`crate::finite_strain::tet`]) and the axisymmetric 6-node triangles
//! ([`AxisymMesh`], [`crate::finite_strain::axisym`]) implement them; the load steps, the line
//! search, the assembly, the factorisation and the GMRES step are the same code for both.
//!
//! The state is `components()` displacements per node, then the mixed form's pressures.

use crate::assembly::topology::Topology;
use crate::assembly::{Dofs, Supports};
use crate::error::FemError;
use crate::finite_strain::axisym::{
    edge_normal_integrals, edge_normal_stiffness, edge_r2_dz, tri6, tri6_mixed,
};
use crate::finite_strain::hyperelastic::{HyperelasticMaterial, Mat3};
use crate::finite_strain::tet::{
    Inversion, TetGeometry, face_normal_stiffness, tet10_mixed_on, tet10_on,
};
use crate::small_strain::element::{self, Material};
use cuffsim_mesh::axisym::{AxisymMesh, EdgeKind};
use cuffsim_mesh::{FaceKind, TetMesh};
use std::f64::consts::PI;

/// The mixed form's pressure unknowns: continuous inside a material, discontinuous across
/// materials ([`crate::small_strain::mixed::PressureDofs`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PressureNumbering {
    /// Each element's corner unknowns, `corners` per element in a row.
    pub per_corner: Vec<usize>,
    /// Corners per element.
    pub corners: usize,
    /// The pressure unknowns at each vertex (one per material meeting it).
    pub at_vertex: Vec<Vec<usize>>,
    /// Number of pressure unknowns.
    pub count: usize,
}

/// A reference point inside an element ([`Domain::locate`]): where the tissue's stress is
/// read at a vein's stations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointInElement {
    /// The element.
    pub element: usize,
    /// Its local coordinates there (a triangle's third is 0).
    pub local: [f64; 3],
    /// The corners' linear weights there: the mixed form's corner pressures interpolate with
    /// them (a triangle's fourth is 0).
    pub corner_weights: [f64; 4],
    /// The point's angle about the limb axis, rad: an axisymmetric section's tensors, given in
    /// its x-z plane, are turned by it to the point (0 in 3D).
    pub angle_rad: f64,
}

impl PressureNumbering {
    /// Element `e`'s corner unknowns.
    pub fn of(&self, e: usize) -> &[usize] {
        &self.per_corner[e * self.corners..(e + 1) * self.corners]
    }
}

/// One state an element is evaluated at: the whole state and, in the mixed form, the
/// element's corner pressures (Pa) with its region's Lame lambda.
pub type ElementState<'a> = (&'a [f64], Option<(&'a [f64], f64)>);

/// An element's internal force (its residual) and tangent over its unknowns.
#[derive(Debug, Clone, PartialEq)]
pub struct ElementForces {
    /// The internal force, N (the mixed form's pressure rows in their own units).
    pub residual: Vec<f64>,
    /// The tangent, row-major (empty when it was not asked for).
    pub tangent: Vec<f64>,
}

/// An element's forces ([`Elements::element_response`]), or where it inverted.
pub type ElementResponse = Result<ElementForces, Inversion>;

/// The elements of a discretised tissue as the large-strain problem needs them: their regions
/// and numbering, each element's residual and tangent, and the deformation at points.
pub trait Elements: Topology {
    /// Element `e`'s region (its material).
    fn region(&self, e: usize) -> usize;
    /// Regions: one more than the largest region index.
    fn regions(&self) -> usize;
    /// The free unknowns under `supports`, or which constraint is missing.
    fn number_dofs(&self, supports: &Supports) -> Result<Dofs, FemError>;
    /// The mixed form's pressure numbering for the regions' small-strain `materials`.
    fn pressure_dofs(&self, materials: &[Material]) -> PressureNumbering;
    /// The reference volume, m^3 (the full revolution in axisymmetry).
    fn volume_m3(&self) -> f64;
    /// Element `e`'s residual and (if asked) row-major tangent over its nodal unknowns
    /// (`components()` per node, in node order), then in the mixed form its corner pressures
    /// (`mixed`: their values, Pa, and the region's Lame lambda).
    fn element_response(
        &self,
        e: usize,
        state: &[f64],
        mixed: Option<(&[f64], f64)>,
        material: &dyn HyperelasticMaterial,
        with_tangent: bool,
    ) -> ElementResponse;
    /// [`Domain::element_response`] of element `e` at each of `states` (the state and its
    /// `mixed` part), in order: a mesh overrides it to compute what the states share (the
    /// element's geometry at its quadrature points) once.
    fn element_responses(
        &self,
        e: usize,
        states: &[ElementState],
        material: &dyn HyperelasticMaterial,
        with_tangent: bool,
    ) -> Vec<ElementResponse> {
        (states.iter())
            .map(|&(state, mixed)| self.element_response(e, state, mixed, material, with_tangent))
            .collect()
    }
    /// The deformation gradient at element `e`'s local node `a`, in Cartesian (x, y, z); an
    /// axisymmetric section lies in the x-z plane (x = r, y = theta).
    fn nodal_deformation_gradient(&self, e: usize, a: usize, state: &[f64]) -> Mat3;
    /// Where the reference point `p` (Cartesian, m) lies, or None outside the tissue; an
    /// axisymmetric section reads (hypot(x, y), z) and notes the angle.
    fn locate(&self, p: [f64; 3]) -> Option<PointInElement>;
    /// The deformation gradient at a located point from its element's nodal displacements
    /// `element_u` (`components()` per node, in node order), in the element's frame (an
    /// axisymmetric section's x-z plane, as [`Domain::nodal_deformation_gradient`]).
    fn point_deformation_gradient(&self, at: &PointInElement, element_u: &[f64]) -> Mat3;
}

/// The skin of a discretised tissue: the pieces a footprint's pressure follows, their loads
/// and load stiffness, and the footprints' vectors and swept volumes.
pub trait SkinLoads: Topology {
    /// Footprints.
    fn footprints(&self) -> usize;
    /// The skin's boundary pieces (faces, edges) under a footprint with a nonzero pressure, with
    /// that pressure.
    fn loaded(&self, pressures_pa: &[f64]) -> Vec<(usize, f64)>;
    /// A boundary piece's nodes.
    fn boundary_nodes(&self, b: usize) -> &[usize];
    /// `b(x)`, the outward normal integrals of piece `b` on the deformed skin, over its nodes'
    /// components: a pressure p on it loads the nodes with `-p b(x)`.
    fn boundary_load(&self, b: usize, state: &[f64]) -> Vec<f64>;
    /// `db/dx` of [`Domain::boundary_load`], row-major.
    fn boundary_stiffness(&self, b: usize, state: &[f64]) -> Vec<f64>;
    /// The linear footprint vectors b_j(X) over the nodal unknowns.
    fn footprint_vectors(&self) -> Vec<Vec<f64>>;
    /// The inward volume under each footprint on the deformed skin, m^3 (first order:
    /// `-b_j . u`).
    fn footprint_volumes(&self, u: &[f64]) -> Vec<f64>;
}

/// A discretised tissue for the large-strain problem: its connectivity ([`Topology`], shared
/// with the small-strain systems), its [`Elements`] and its [`SkinLoads`]. Every mesh with
/// the three is one.
pub trait Domain: Topology + Elements + SkinLoads {}

impl<T: Topology + Elements + SkinLoads + ?Sized> Domain for T {}

impl Elements for TetMesh {
    fn region(&self, e: usize) -> usize {
        self.regions[e] as usize
    }
    fn regions(&self) -> usize {
        self.regions
            .iter()
            .copied()
            .max()
            .map_or(0, |r| r as usize + 1)
    }
    fn number_dofs(&self, supports: &Supports) -> Result<Dofs, FemError> {
        crate::small_strain::solid::number_dofs(self, supports)
    }
    fn pressure_dofs(&self, materials: &[Material]) -> PressureNumbering {
        let p = crate::small_strain::mixed::pressure_dofs(self, materials);
        PressureNumbering {
            per_corner: p.corner.iter().flatten().copied().collect(),
            corners: 4,
            at_vertex: p.at_vertex,
            count: p.count,
        }
    }
    fn volume_m3(&self) -> f64 {
        self.tets
            .iter()
            .map(|t| {
                let x: [[f64; 3]; 10] = std::array::from_fn(|a| self.nodes[t[a]]);
                let rule = element::rule_for(&x);
                (rule.points.iter().zip(&rule.weights))
                    .map(|(xi, w)| w * cuffsim_mesh::p2::jacobian(&x, *xi).1)
                    .sum::<f64>()
            })
            .sum()
    }
    fn element_response(
        &self,
        e: usize,
        state: &[f64],
        mixed: Option<(&[f64], f64)>,
        material: &dyn HyperelasticMaterial,
        with_tangent: bool,
    ) -> ElementResponse {
        let geometry = tet_geometry(self, e);
        tet_response(self, e, &geometry, (state, mixed), material, with_tangent)
    }
    fn element_responses(
        &self,
        e: usize,
        states: &[ElementState],
        material: &dyn HyperelasticMaterial,
        with_tangent: bool,
    ) -> Vec<ElementResponse> {
        let geometry = tet_geometry(self, e);
        (states.iter())
            .map(|&at| tet_response(self, e, &geometry, at, material, with_tangent))
            .collect()
    }
    fn nodal_deformation_gradient(&self, e: usize, a: usize, state: &[f64]) -> Mat3 {
        let t = &self.tets[e];
        let x: [[f64; 3]; 10] = std::array::from_fn(|b| self.nodes[t[b]]);
        let u: [[f64; 3]; 10] =
            std::array::from_fn(|b| std::array::from_fn(|i| state[3 * t[b] + i]));
        crate::finite_strain::tet::deformation_gradient(&x, &u, cuffsim_mesh::p2::NODES[a])
    }
    fn locate(&self, p: [f64; 3]) -> Option<PointInElement> {
        let at = crate::small_strain::sample::locate(self, p)?;
        Some(PointInElement {
            element: at.element,
            local: at.local,
            corner_weights: cuffsim_mesh::p2::barycentric(at.local),
            angle_rad: 0.0,
        })
    }
    fn point_deformation_gradient(&self, at: &PointInElement, element_u: &[f64]) -> Mat3 {
        let t = &self.tets[at.element];
        let x: [[f64; 3]; 10] = std::array::from_fn(|b| self.nodes[t[b]]);
        let u: [[f64; 3]; 10] =
            std::array::from_fn(|b| std::array::from_fn(|i| element_u[3 * b + i]));
        crate::finite_strain::tet::deformation_gradient(&x, &u, at.local)
    }
}

impl SkinLoads for TetMesh {
    fn footprints(&self) -> usize {
        self.footprints
    }
    fn loaded(&self, pressures_pa: &[f64]) -> Vec<(usize, f64)> {
        (self.faces.iter().enumerate())
            .filter_map(|(i, f)| match f.kind {
                FaceKind::Skin { footprint: Some(j) } if pressures_pa[j] != 0.0 => {
                    Some((i, pressures_pa[j]))
                }
                _ => None,
            })
            .collect()
    }
    fn boundary_nodes(&self, b: usize) -> &[usize] {
        &self.faces[b].nodes
    }
    fn boundary_load(&self, b: usize, state: &[f64]) -> Vec<f64> {
        let x = crate::finite_strain::skin_volume::deformed_face(self, &self.faces[b].nodes, state);
        crate::small_strain::solid::face_normal_integrals(&x).concat()
    }
    fn boundary_stiffness(&self, b: usize, state: &[f64]) -> Vec<f64> {
        face_normal_stiffness(&crate::finite_strain::skin_volume::deformed_face(
            self,
            &self.faces[b].nodes,
            state,
        ))
    }
    fn footprint_vectors(&self) -> Vec<Vec<f64>> {
        crate::small_strain::solid::footprint_vectors(self)
    }
    fn footprint_volumes(&self, u: &[f64]) -> Vec<f64> {
        crate::finite_strain::skin_volume::footprint_volumes(self, u)
    }
}

/// Triangle `e`'s reference nodes and its nodal displacements in `state`.
fn tri_state(mesh: &AxisymMesh, e: usize, state: &[f64]) -> ([[f64; 2]; 6], [[f64; 2]; 6]) {
    let t = &mesh.tris[e];
    (
        std::array::from_fn(|a| mesh.nodes[t[a]]),
        std::array::from_fn(|a| [state[2 * t[a]], state[2 * t[a] + 1]]),
    )
}

/// Skin edge `b`'s current nodes (start, end, middle).
fn deformed_edge(mesh: &AxisymMesh, b: usize, state: &[f64]) -> [[f64; 2]; 3] {
    let nodes = &mesh.edges[b].nodes;
    std::array::from_fn(|a| {
        let n = nodes[a];
        [
            mesh.nodes[n][0] + state[2 * n],
            mesh.nodes[n][1] + state[2 * n + 1],
        ]
    })
}

impl Elements for AxisymMesh {
    fn region(&self, _e: usize) -> usize {
        0
    }
    fn regions(&self) -> usize {
        1
    }
    fn number_dofs(&self, supports: &Supports) -> Result<Dofs, FemError> {
        crate::small_strain::axisym::number_dofs(self, supports)
    }
    /// One material: unknown v at corner node v, as the linear [`crate::small_strain::axisym::AxisymSystem`]
    /// (the mesher numbers the corners first).
    fn pressure_dofs(&self, _materials: &[Material]) -> PressureNumbering {
        let count = (self.tris.iter().flat_map(|t| t[..3].iter().copied()))
            .max()
            .map_or(0, |v| v + 1);
        PressureNumbering {
            per_corner: self.tris.iter().flat_map(|t| t[..3].to_vec()).collect(),
            corners: 3,
            at_vertex: (0..count).map(|v| vec![v]).collect(),
            count,
        }
    }
    fn volume_m3(&self) -> f64 {
        let rule = crate::quadrature::tri_collapsed(4);
        (0..self.tris.len())
            .map(|e| {
                let x: [[f64; 2]; 6] = std::array::from_fn(|a| self.nodes[self.tris[e][a]]);
                (rule.points.iter().zip(&rule.weights))
                    .map(|(p, w)| {
                        let (_, _, r, det) = crate::axisym_geometry::geometry_at(&x, *p);
                        w * det * 2.0 * PI * r
                    })
                    .sum::<f64>()
            })
            .sum()
    }
    fn element_response(
        &self,
        e: usize,
        state: &[f64],
        mixed: Option<(&[f64], f64)>,
        material: &dyn HyperelasticMaterial,
        with_tangent: bool,
    ) -> ElementResponse {
        let (x, u) = tri_state(self, e, state);
        let r = match mixed {
            None => tri6(&x, &u, material, with_tangent)?,
            Some((p, lambda)) => {
                tri6_mixed(&x, &u, &[p[0], p[1], p[2]], material, lambda, with_tangent)?
            }
        };
        Ok(ElementForces {
            residual: r.force,
            tangent: r.tangent,
        })
    }
    /// In (x, y, z) = (r, theta, z); on the axis the hoop stretch is taken at its limit
    /// du_r/dr, as [`crate::small_strain::axisym::strain_at`] does.
    fn nodal_deformation_gradient(&self, e: usize, a: usize, state: &[f64]) -> Mat3 {
        let (x, u) = tri_state(self, e, state);
        section_deformation_gradient(&x, &u, crate::small_strain::axisym::TRI6_NODES[a])
    }
    fn locate(&self, p: [f64; 3]) -> Option<PointInElement> {
        let (element, [xi, eta]) =
            crate::small_strain::axisym::locate(self, p[0].hypot(p[1]), p[2])?;
        Some(PointInElement {
            element,
            local: [xi, eta, 0.0],
            corner_weights: [1.0 - xi - eta, xi, eta, 0.0],
            angle_rad: p[1].atan2(p[0]),
        })
    }
    fn point_deformation_gradient(&self, at: &PointInElement, element_u: &[f64]) -> Mat3 {
        let t = &self.tris[at.element];
        let x: [[f64; 2]; 6] = std::array::from_fn(|a| self.nodes[t[a]]);
        let u: [[f64; 2]; 6] = std::array::from_fn(|a| [element_u[2 * a], element_u[2 * a + 1]]);
        section_deformation_gradient(&x, &u, [at.local[0], at.local[1]])
    }
}

impl SkinLoads for AxisymMesh {
    fn footprints(&self) -> usize {
        self.footprints
    }
    fn loaded(&self, pressures_pa: &[f64]) -> Vec<(usize, f64)> {
        (self.edges.iter().enumerate())
            .filter_map(|(i, edge)| match edge.kind {
                EdgeKind::Skin { footprint: Some(j) } if pressures_pa[j] != 0.0 => {
                    Some((i, pressures_pa[j]))
                }
                _ => None,
            })
            .collect()
    }
    fn boundary_nodes(&self, b: usize) -> &[usize] {
        &self.edges[b].nodes
    }
    fn boundary_load(&self, b: usize, state: &[f64]) -> Vec<f64> {
        edge_normal_integrals(&deformed_edge(self, b, state)).to_vec()
    }
    fn boundary_stiffness(&self, b: usize, state: &[f64]) -> Vec<f64> {
        edge_normal_stiffness(&deformed_edge(self, b, state)).to_vec()
    }
    fn footprint_vectors(&self) -> Vec<Vec<f64>> {
        crate::small_strain::axisym::footprint_vectors(self)
    }
    /// The volume of revolution between the rest and the deformed skin of each band, closed at
    /// its two ends by the straight paths X -> X + u of the end nodes: by Green's theorem,
    /// `V = 2 pi int r dr dz = pi oint r^2 dz` around that loop (rest skin along the boundary's
    /// counter-clockwise direction, the end's path out, the deformed skin back, the start's
    /// path in).
    fn footprint_volumes(&self, u: &[f64]) -> Vec<f64> {
        let mut volumes = vec![0.0; self.footprints];
        // Per footprint: how often each corner node starts and ends one of its edges (ordered,
        // so the sum is the same in every run).
        let mut ends: Vec<std::collections::BTreeMap<usize, i32>> =
            vec![Default::default(); self.footprints];
        for (b, edge) in self.edges.iter().enumerate() {
            let EdgeKind::Skin { footprint: Some(j) } = edge.kind else {
                continue;
            };
            let rest: [[f64; 2]; 3] = std::array::from_fn(|a| self.nodes[edge.nodes[a]]);
            volumes[j] += PI * (edge_r2_dz(&rest) - edge_r2_dz(&deformed_edge(self, b, u)));
            *ends[j].entry(edge.nodes[0]).or_default() -= 1;
            *ends[j].entry(edge.nodes[1]).or_default() += 1;
        }
        for (j, nodes) in ends.iter().enumerate() {
            for (&n, &sign) in nodes {
                // +1: the band's end, whose path X -> X + u the loop runs out along; -1: its
                // start, run back in. int r^2 dz along r = R + t u_r, z = Z + t u_z, t in [0, 1].
                let (r, ur, uz) = (self.nodes[n][0], u[2 * n], u[2 * n + 1]);
                let path = uz * (r * r + r * ur + ur * ur / 3.0);
                volumes[j] += PI * f64::from(sign) * path;
            }
        }
        volumes
    }
}

/// Tetrahedron `e`'s geometry at its quadrature points.
fn tet_geometry(mesh: &TetMesh, e: usize) -> TetGeometry {
    TetGeometry::new(&std::array::from_fn(|a| mesh.nodes[mesh.tets[e][a]]))
}

/// [`Domain::element_response`] of tetrahedron `e` on its `geometry`.
fn tet_response(
    mesh: &TetMesh,
    e: usize,
    geometry: &TetGeometry,
    (state, mixed): ElementState,
    material: &dyn HyperelasticMaterial,
    with_tangent: bool,
) -> ElementResponse {
    let t = &mesh.tets[e];
    let u = std::array::from_fn(|a| std::array::from_fn(|i| state[3 * t[a] + i]));
    match mixed {
        None => tet10_on(geometry, &u, material, with_tangent).map(|r| ElementForces {
            residual: r.force_n.to_vec(),
            tangent: r.tangent,
        }),
        Some((p, lambda)) => {
            let p = std::array::from_fn(|c| p[c]);
            tet10_mixed_on(geometry, &u, &p, material, lambda, with_tangent).map(|r| {
                ElementForces {
                    residual: r.force,
                    tangent: r.tangent,
                }
            })
        }
    }
}

/// A triangle's deformation gradient at local point `p` in (x, y, z) = (r, theta, z); on the
/// axis the hoop stretch is taken at its limit du_r/dr, as [`crate::small_strain::axisym::strain_at`] does.
fn section_deformation_gradient(x: &[[f64; 2]; 6], u: &[[f64; 2]; 6], p: [f64; 2]) -> Mat3 {
    let rz = crate::finite_strain::axisym::deformation_gradient(x, u, p);
    let size = x.iter().map(|q| q[0].abs()).fold(0.0, f64::max);
    let (_, _, r, _) = crate::axisym_geometry::geometry_at(x, p);
    let hoop = if r.abs() <= 1e-12 * size.max(f64::MIN_POSITIVE) {
        rz[0][0]
    } else {
        rz[2][2]
    };
    [
        [rz[0][0], 0.0, rz[0][1]],
        [0.0, hoop, 0.0],
        [rz[1][0], 0.0, rz[1][1]],
    ]
}
