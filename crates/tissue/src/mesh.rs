//! The FE tissue's mesh, whatever its element: [`LimbMesh`] is everything the tissue layer asks
//! of a mesh beyond the finite-strain [`Domain`] (stresses at points, strains, its files, its
//! reduced model), with one implementation per element, and [`FeMesh`] holds whichever a
//! tissue was meshed with. A new element is its `Domain` and `LimbMesh` impls and one line of
//! [`FeMesh::of`].

use crate::error::TissueError;
use crate::resolved::FeTissue;
use cuffsim_fem::Material;
use cuffsim_fem::finite_strain::domain::Domain;
use cuffsim_fem::finite_strain::hyperelastic::HyperelasticMaterial;
use cuffsim_fem::finite_strain::newton::{LoadError, NodalFields};
use cuffsim_fem::reduced::{ReducedModel, ReducedSettings};
use cuffsim_fem::small_strain::strain::{self, StrainPeak};
use cuffsim_fem::small_strain::{axisym, sample};
use cuffsim_fem::{Formulation, Supports};
use cuffsim_mesh::TetMesh;
use cuffsim_mesh::axisym::AxisymMesh;
use cuffsim_mesh::vtk::{self, PointField};
use std::io;
use std::path::Path;
use std::sync::Arc;

/// What the tissue layer needs of a mesh, one implementation per element.
pub trait LimbMesh: Domain + Send + Sync + 'static {
    /// Its element in reports: `tet10`, `tri6_axisymmetric`.
    fn element_name(&self) -> &'static str;

    /// The stress at `p` per unit load on each footprint, Voigt (None: `p` is outside the
    /// tissue), from the unit-load displacements `phi` (and in the mixed form the pressures
    /// `pressure`) with one material per region (`materials`).
    fn stresses_at(
        &self,
        materials: &[Material],
        phi: &[Vec<f64>],
        pressure: Option<&[Vec<f64>]>,
        p: [f64; 3],
    ) -> Option<Vec<[f64; 6]>>;

    /// The largest principal strain of the fields `sum_j z_j phi_j` over the loads `loads`,
    /// at every node of every element (`cuffsim_fem::small_strain::strain`).
    fn peak_strain(&self, phi: &[Vec<f64>], loads: &[Vec<f64>]) -> Option<StrainPeak>;

    /// The mesh with each unit-load displacement field `phi` (named `names`) as `.vtu`.
    fn write_unit_fields(&self, path: &Path, names: &[String], phi: &[Vec<f64>]) -> io::Result<()>;

    /// The deformed state `u` with its nodal strain and stress as `.vtu`.
    fn write_state(&self, path: &Path, u: &[f64], fields: &NodalFields) -> io::Result<()>;

    /// The 3D mesh whose skin the frames and the recording show (None: a section, which has
    /// no skin to draw).
    fn skin(&self) -> Option<&TetMesh> {
        None
    }

    /// The large-strain reduced model of this mesh under `laws` (`cuffsim_fem::reduced`).
    fn reduced_model(
        self: Arc<Self>,
        laws: Vec<Arc<dyn HyperelasticMaterial>>,
        supports: Supports,
        formulation: Formulation,
        settings: &ReducedSettings,
    ) -> Result<ReducedModel, LoadError>;
}

/// The mesh an FE tissue was meshed with.
#[derive(Clone)]
pub struct FeMesh(Arc<dyn LimbMesh>);

impl FeMesh {
    /// The FE tissue's mesh: the half-section or the tetrahedra.
    pub fn of(fe: &FeTissue) -> Result<FeMesh, TissueError> {
        Ok(if fe.axisymmetric {
            FeMesh::new(fe.axisym_mesh()?)
        } else {
            FeMesh::new(fe.tet_mesh()?)
        })
    }

    /// A mesh of any element.
    pub fn new(mesh: impl LimbMesh) -> FeMesh {
        FeMesh(Arc::new(mesh))
    }

    /// The mesh, shared (the full-order tissue holds it).
    pub fn shared(&self) -> Arc<dyn LimbMesh> {
        self.0.clone()
    }
}

impl std::ops::Deref for FeMesh {
    type Target = dyn LimbMesh;
    fn deref(&self) -> &Self::Target {
        self.0.as_ref()
    }
}

impl LimbMesh for TetMesh {
    fn element_name(&self) -> &'static str {
        "tet10"
    }

    fn stresses_at(
        &self,
        materials: &[Material],
        phi: &[Vec<f64>],
        pressure: Option<&[Vec<f64>]>,
        p: [f64; 3],
    ) -> Option<Vec<[f64; 6]>> {
        let at = sample::locate(self, p)?;
        Some(sample::stresses(self, materials, phi, pressure, &at))
    }

    fn peak_strain(&self, phi: &[Vec<f64>], loads: &[Vec<f64>]) -> Option<StrainPeak> {
        strain::peak_strain(
            self.tets.len(),
            |e| strain::tet_samples(self, phi, e),
            loads,
        )
    }

    fn write_unit_fields(&self, path: &Path, names: &[String], phi: &[Vec<f64>]) -> io::Result<()> {
        let vectors: Vec<Vec<[f64; 3]>> = (phi.iter())
            .map(|u| {
                (0..self.nodes.len())
                    .map(|n| [u[3 * n], u[3 * n + 1], u[3 * n + 2]])
                    .collect()
            })
            .collect();
        let fields: Vec<PointField<'_>> = (names.iter().zip(&vectors))
            .map(|(n, v)| PointField::Vector(n, v))
            .collect();
        vtk::write_vtu(path, self, &fields)
    }

    fn write_state(&self, path: &Path, u: &[f64], fields: &NodalFields) -> io::Result<()> {
        let d: Vec<[f64; 3]> = u.chunks_exact(3).map(|u| [u[0], u[1], u[2]]).collect();
        vtk::write_vtu(path, self, &state_fields(&d, fields))
    }

    fn skin(&self) -> Option<&TetMesh> {
        Some(self)
    }

    fn reduced_model(
        self: Arc<Self>,
        laws: Vec<Arc<dyn HyperelasticMaterial>>,
        supports: Supports,
        formulation: Formulation,
        settings: &ReducedSettings,
    ) -> Result<ReducedModel, LoadError> {
        cuffsim_fem::reduced::build(self, laws, supports, formulation, settings)
    }
}

/// The half-section in the x-z plane (x = r, y = theta).
impl LimbMesh for AxisymMesh {
    fn element_name(&self) -> &'static str {
        "tri6_axisymmetric"
    }

    /// The section takes the first region's material.
    fn stresses_at(
        &self,
        materials: &[Material],
        phi: &[Vec<f64>],
        pressure: Option<&[Vec<f64>]>,
        p: [f64; 3],
    ) -> Option<Vec<[f64; 6]>> {
        axisym::stresses_at(self, &materials[0], phi, pressure, p)
    }

    fn peak_strain(&self, phi: &[Vec<f64>], loads: &[Vec<f64>]) -> Option<StrainPeak> {
        strain::peak_strain(
            self.tris.len(),
            |e| strain::axisym_samples(self, phi, e),
            loads,
        )
    }

    fn write_unit_fields(&self, path: &Path, names: &[String], phi: &[Vec<f64>]) -> io::Result<()> {
        let fields: Vec<(&str, &[f64])> = (names.iter().zip(phi))
            .map(|(n, u)| (n.as_str(), u.as_slice()))
            .collect();
        vtk::write_vtu_axisym(path, self, &fields)
    }

    fn write_state(&self, path: &Path, u: &[f64], fields: &NodalFields) -> io::Result<()> {
        let d: Vec<[f64; 3]> = u.chunks_exact(2).map(|u| [u[0], 0.0, u[1]]).collect();
        vtk::write_vtu_section(path, self, &state_fields(&d, fields))
    }

    fn reduced_model(
        self: Arc<Self>,
        laws: Vec<Arc<dyn HyperelasticMaterial>>,
        supports: Supports,
        formulation: Formulation,
        settings: &ReducedSettings,
    ) -> Result<ReducedModel, LoadError> {
        cuffsim_fem::reduced::build(self, laws, supports, formulation, settings)
    }
}

/// A deformed state's point fields: displacement, Green-Lagrange strain, Cauchy stress.
fn state_fields<'a>(displacement: &'a [[f64; 3]], f: &'a NodalFields) -> [PointField<'a>; 3] {
    [
        PointField::Vector("displacement", displacement),
        PointField::Tensor("green_lagrange_strain", &f.green_lagrange),
        PointField::Tensor("cauchy_stress_pa", &f.cauchy_pa),
    ]
}
