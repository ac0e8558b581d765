//! The tissues a study can choose, as resolved to SI (and as `resolved.json` writes them):
//! plain data the rest of this crate computes from. [`crate::ResolvedTissue`] says which one a
//! study chose; everything a run asks of it goes through [`crate::TissueModel`].

use cuffsim_fem::finite_strain::hyperelastic::HyperelasticMaterial;
use cuffsim_fem::{Material, Supports};
use cuffsim_mesh::{Footprint, LimbGeometry, Preset};
use serde::Serialize;
use serde::ser::SerializeSeq;
use std::sync::Arc;

/// The lumped tissue: a spring K_s and a dashpot C_s under each bladder (docs/model.md section 4),
/// C = diag(A / K_s).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LumpedTissue {
    /// K_s per bladder, Pa/m.
    pub stiffness_pa_m: Vec<f64>,
    /// C_s per bladder, Pa s/m.
    pub damping_pa_s_m: Vec<f64>,
}

/// The finite-element tissue as resolved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeTissue {
    /// True for the axisymmetric (r, z) model, false for 3D.
    pub axisymmetric: bool,
    /// The limb.
    pub geometry: LimbGeometry,
    /// The bladders' footprints, in bladder order.
    pub footprints: Vec<Footprint>,
    /// The tissue material.
    pub material: Material,
    /// Kelvin-Voigt retardation time tau, s.
    pub retardation_s: f64,
    /// Element size, m.
    pub element_size_m: f64,
    /// The finite-element formulation (3D).
    pub formulation: cuffsim_fem::Formulation,
    /// The precision K is factorised in (`tissue.factor_precision`; absent from
    /// `resolved.json` when it is the default, mixed).
    #[serde(default, skip_serializing_if = "cuffsim_fem::Precision::is_default")]
    pub factor_precision: cuffsim_fem::Precision,
    /// The preset it came from, if any.
    pub preset: Option<Preset>,
    /// Supports.
    pub supports: Supports,
    /// Named sample points (veins), m.
    pub veins: Vec<(String, [f64; 3])>,
    /// A mesh from a Gmsh file (then `geometry` and `element_size_m` only describe the limb).
    pub imported: Option<ImportedTissue>,
    /// cuffsim's own mesh: the layers under the skin, from the skin inward, whose thicknesses
    /// are `geometry.skin_layers_m` (their regions 1, 2, ...; region 0, below them, takes
    /// `material`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub skin_layers: Vec<NamedRegion>,
    /// cuffsim's own mesh: the stiff rods in the soft tissue (`geometry.rods`, the fibula),
    /// each's name and material; their regions follow the skin layers'.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rods: Vec<NamedRegion>,
    /// The hyperelastic law of each region (None: the linear material). `material` and the
    /// imported regions' materials are then its small-strain linearisation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub large_strain: Option<LargeStrainMaterial>,
    /// `tissue.load_range`, Pa: the large-strain reduced model's load range as given (None:
    /// chosen by the run, [`crate::large_strain::cycle::run`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load_range_pa: Option<f64>,
}

impl FeTissue {
    /// Its name in reports (`summary.json`, `mesh.json`): "axisymmetric" or "fe".
    pub fn model_name(&self) -> &'static str {
        if self.axisymmetric {
            "axisymmetric"
        } else {
            "fe"
        }
    }

    /// The 3D mesh: the imported one, or cuffsim's mesher on the geometry.
    pub fn tet_mesh(&self) -> Result<cuffsim_mesh::TetMesh, cuffsim_mesh::MeshError> {
        match &self.imported {
            Some(i) => Ok(i.mesh.mesh.clone()),
            None => cuffsim_mesh::mesh_limb_graded(
                &self.geometry,
                &self.footprints,
                self.element_size_m,
                self.edge_grading(),
            ),
        }
    }

    /// How cuffsim's mesher grades the layers towards the footprints' edges: finely for a
    /// large-strain law, whose volume the strain concentration beside a band's edge sets.
    pub fn edge_grading(&self) -> cuffsim_mesh::EdgeGrading {
        if self.large_strain.is_some() {
            cuffsim_mesh::EdgeGrading::LargeStrain
        } else {
            cuffsim_mesh::EdgeGrading::Linear
        }
    }

    /// The half-section's mesh (`axisymmetric`), graded as [`FeTissue::edge_grading`] says.
    pub fn axisym_mesh(&self) -> Result<cuffsim_mesh::axisym::AxisymMesh, cuffsim_mesh::MeshError> {
        cuffsim_mesh::axisym::mesh_axisym_sized(
            &self.geometry,
            &self.footprints,
            self.element_size_m,
            self.element_size_m,
            self.edge_grading(),
        )
    }

    /// One material per region of [`FeTissue::tet_mesh`].
    pub fn materials(&self) -> Vec<Material> {
        match &self.imported {
            Some(i) => i.materials.clone(),
            None => std::iter::once(self.material)
                .chain(self.skin_layers.iter().map(|l| l.material))
                .chain(self.rods.iter().map(|l| l.material))
                .collect(),
        }
    }
}

/// A finite-element tissue with a large-strain law: a model of its own
/// ([`crate::ResolvedTissue::LargeStrain`]), run on its reduced model or in full. Its data is
/// the FE tissue's, the law in [`FeTissue::large_strain`] (the mesher grades towards the bands'
/// edges for it, and `resolved.json` writes it as the tissue's `large_strain` block), which
/// [`LargeStrainFe::new`] makes sure is there.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct LargeStrainFe {
    tissue: FeTissue,
}

impl LargeStrainFe {
    /// The large-strain model of `tissue`, or `tissue` back when it has no law.
    pub fn new(tissue: Box<FeTissue>) -> Result<Box<Self>, Box<FeTissue>> {
        if tissue.large_strain.is_some() {
            Ok(Box::new(Self { tissue: *tissue }))
        } else {
            Err(tissue)
        }
    }

    /// The FE tissue (its tangent problem: geometry, footprints, the small-strain material).
    pub fn tissue(&self) -> &FeTissue {
        &self.tissue
    }

    /// The FE tissue, to change in place; its law stays ([`FeTissue::large_strain`] is read
    /// through [`LargeStrainFe::law`]).
    pub fn tissue_mut(&mut self) -> &mut FeTissue {
        &mut self.tissue
    }

    /// The law of each region.
    pub fn law(&self) -> &LargeStrainMaterial {
        self.tissue
            .large_strain
            .as_ref()
            .expect("LargeStrainFe::new keeps only tissues with a law")
    }
}

/// A region of cuffsim's own mesh (a layer under the skin, or a rod): its name
/// (`[[tissue.regions]]`'s) and material.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NamedRegion {
    /// The region's name.
    pub name: String,
    /// Its material.
    pub material: cuffsim_fem::Material,
}

/// A Gmsh mesh as a study uses it: the mesh, shared between the cases of a sweep, and the
/// material of each of its regions.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ImportedTissue {
    /// The mesh and its region names.
    pub mesh: Arc<cuffsim_mesh::gmsh::ImportedMesh>,
    /// One material per region, in the mesh's region order.
    pub materials: Vec<cuffsim_fem::Material>,
}

/// The large-strain material of an FE tissue: one law per region (one for cuffsim's own mesh,
/// in the imported mesh's region order otherwise).
#[derive(Debug, Clone)]
pub struct LargeStrainMaterial {
    /// The law of each region.
    pub regions: Vec<Arc<dyn HyperelasticMaterial>>,
}

impl LargeStrainMaterial {
    /// Each region's law name and constants, as resolved.json writes them.
    fn described(&self) -> Vec<(&'static str, Vec<(String, f64)>)> {
        self.regions
            .iter()
            .map(|m| (m.name(), m.constants()))
            .collect()
    }
}

impl PartialEq for LargeStrainMaterial {
    fn eq(&self, other: &Self) -> bool {
        self.described() == other.described()
    }
}

impl serde::Serialize for LargeStrainMaterial {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.regions.len()))?;
        for (name, constants) in self.described() {
            let mut map = serde_json::Map::new();
            map.insert("material".into(), name.into());
            for (k, v) in constants {
                map.insert(k, v.into());
            }
            seq.serialize_element(&map)?;
        }
        seq.end()
    }
}
