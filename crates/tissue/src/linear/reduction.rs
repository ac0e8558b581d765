//! The linear finite-element tissue reduced to its footprints: mesh it, assemble and factorise
//! it at unit modulus, solve a unit pressure on each footprint (the compliance C and the
//! fields phi), sample the vein points, and scale the result to the tissue's modulus (docs/model.md
//! section 5). The reduction is the expensive step; [`crate::Reductions`] keeps one per
//! [`ReductionKey`].

use crate::error::TissueError;
use crate::mesh::FeMesh;
use crate::modulus;
use crate::resolved::{FeTissue, ImportedTissue, NamedRegion};
use cuffsim_dynamics::Tissue;
use cuffsim_fem::{ReductionOptions, TissueCompliance};
use cuffsim_mesh::Quality;
use serde::Serialize;
use std::time::Instant;

/// Stress per unit pressure on each footprint at one vein point.
#[derive(Debug, Clone, Serialize)]
pub struct VeinStress {
    /// The point's name.
    pub name: String,
    /// Position, m.
    pub position_m: [f64; 3],
    /// Per footprint: Voigt stress (xx, yy, zz, yz, xz, xy), Pa per Pa.
    pub stress_per_pa: Vec<[f64; 6]>,
    /// Per footprint: mean pressure -tr(sigma)/3, Pa per Pa (a tissue stress, not a
    /// transmural venous pressure).
    pub mean_pressure_per_pa: Vec<f64>,
}

/// Everything the FE reduction produced.
pub struct FeReduction {
    /// The mesh.
    pub mesh: FeMesh,
    /// C, phi, sizes, timings, and K on request.
    pub compliance: TissueCompliance,
    /// Mesh generation time, s.
    pub mesh_s: f64,
    /// Quality of the 3D mesh.
    pub quality: Option<Quality>,
    /// Vein samples.
    pub veins: Vec<VeinStress>,
}

/// The vein points' stresses from `stress_at` (None: the point is outside the tissue).
fn sample_veins(
    fe: &FeTissue,
    stress_at: impl Fn([f64; 3]) -> Option<Vec<[f64; 6]>>,
) -> Result<Vec<VeinStress>, TissueError> {
    fe.veins
        .iter()
        .map(|(name, p)| {
            let stress = stress_at(*p)
                .ok_or_else(|| TissueError::VeinOutside(name.clone(), p[0], p[1], p[2]))?;
            Ok(VeinStress {
                name: name.clone(),
                position_m: *p,
                mean_pressure_per_pa: stress
                    .iter()
                    .map(cuffsim_fem::small_strain::sample::mean_pressure)
                    .collect(),
                stress_per_pa: stress,
            })
        })
        .collect()
}

/// A stage message on standard error, only when a person is watching (a terminal): the 3D
/// reduction takes seconds to a minute.
fn progress(msg: std::fmt::Arguments<'_>) {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        eprintln!("cuffsim: {msg}");
    }
}

impl FeReduction {
    /// C of this unit-modulus reduction at `youngs_modulus_pa` (C / E, [`crate::modulus`]).
    pub fn compliance_at_modulus(&self, youngs_modulus_pa: f64) -> Vec<f64> {
        modulus::at_modulus(&self.compliance.c_m3_pa, youngs_modulus_pa)
    }

    /// Turn a reduction at E = 1 Pa into the one at `youngs_modulus_pa` (homogeneous, linear
    /// tissue on fixed supports: displacements scale as 1/E).
    pub fn scale_to_modulus(&mut self, youngs_modulus_pa: f64) {
        self.compliance.c_m3_pa = self.compliance_at_modulus(youngs_modulus_pa);
        let c = &mut self.compliance;
        c.phi = fields_at_modulus(&c.phi, youngs_modulus_pa);
        if let Some(k) = &mut c.matrix {
            k.val_mut().iter_mut().for_each(|x| *x *= youngs_modulus_pa);
        }
    }
}

/// Unit-modulus displacement fields `phi` at `youngs_modulus_pa` (phi / E, [`crate::modulus`]).
pub fn fields_at_modulus(phi: &[Vec<f64>], youngs_modulus_pa: f64) -> Vec<Vec<f64>> {
    (phi.iter())
        .map(|p| modulus::at_modulus(p, youngs_modulus_pa))
        .collect()
}

/// The tissue as the bladders see it: compliance `c_m3_pa` and the FE tissue's one
/// retardation time for each of `bladders`.
pub fn network_tissue(fe: &FeTissue, c_m3_pa: Vec<f64>, bladders: usize) -> Tissue {
    Tissue {
        compliance_m3_pa: c_m3_pa,
        retardation_s: vec![fe.retardation_s; bladders],
    }
}

/// What an FE tissue's factorisation at unit modulus depends on, exactly: cases with equal keys
/// share one reduction ([`reduction_key`]). Built from the unit problem of [`unit_tissue`]
/// (every region at E_region / E), without the retardation time, which the factorisation does
/// not see; an imported mesh enters by the identity of its shared copy (a Gmsh file is read once
/// into the `Assets` that sweeps and optimisations share), not by its millions of coordinates.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ReductionKey {
    /// The unit problem but the imported mesh's elements, as canonical JSON.
    problem: String,
    /// The imported mesh, if any.
    mesh: Option<MeshIdentity>,
}

/// An imported mesh compared by identity; holding it keeps the address from being reused.
#[derive(Debug, Clone)]
struct MeshIdentity(std::sync::Arc<cuffsim_mesh::gmsh::ImportedMesh>);

impl MeshIdentity {
    fn address(&self) -> usize {
        std::sync::Arc::as_ptr(&self.0) as usize
    }
}

impl PartialEq for MeshIdentity {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Eq for MeshIdentity {}

impl std::hash::Hash for MeshIdentity {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.address().hash(state);
    }
}

impl PartialOrd for MeshIdentity {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for MeshIdentity {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.address().cmp(&other.address())
    }
}

/// The key under which FE cases share one factorisation at unit E.
/// Two cases share a reduction only when their unit problems are the same, so an imported mesh
/// whose regions all give their own moduli gets a new key whenever the base E changes the
/// ratios.
pub fn reduction_key(fe: &FeTissue) -> ReductionKey {
    let unit = unit_tissue(fe);
    let mesh = unit.imported.as_ref().map(|i| MeshIdentity(i.mesh.clone()));
    let materials = unit.imported.as_ref().map(|i| i.materials.clone());
    let mut v = serde_json::to_value(FeTissue {
        imported: None,
        ..unit
    })
    .expect("serialises");
    v["retardation_s"] = serde_json::Value::Null;
    // The linear reduction sees the small-strain material only: a large-strain law shares
    // the reduction of its linearisation.
    if let Some(map) = v.as_object_mut() {
        map.remove("large_strain");
        map.remove("load_range_pa");
    }
    v["imported_materials"] = serde_json::to_value(materials).expect("serialises");
    ReductionKey {
        problem: v.to_string(),
        mesh,
    }
}

/// The FE tissue at a unit reference modulus: the base material at E = 1 Pa and every region
/// at E_region / E_base. Its reduction scales with 1 / E_base to the tissue's (exactly: the
/// same linear problem with the stiffness multiplied by E_base).
pub fn unit_tissue(fe: &FeTissue) -> FeTissue {
    let e_ref = fe.material.youngs_modulus_pa;
    let unit = |m: &cuffsim_fem::Material| cuffsim_fem::Material {
        youngs_modulus_pa: m.youngs_modulus_pa / e_ref,
        ..*m
    };
    let units = |regions: &[NamedRegion]| -> Vec<NamedRegion> {
        (regions.iter())
            .map(|l| NamedRegion {
                name: l.name.clone(),
                material: unit(&l.material),
            })
            .collect()
    };
    FeTissue {
        material: unit(&fe.material),
        imported: fe.imported.as_ref().map(|i| ImportedTissue {
            mesh: i.mesh.clone(),
            materials: i.materials.iter().map(unit).collect(),
        }),
        skin_layers: units(&fe.skin_layers),
        rods: units(&fe.rods),
        ..fe.clone()
    }
}

/// Mesh and reduce an FE tissue at E = 1 Pa (everything else as given).
pub fn reduce_at_unit_modulus(
    fe: &FeTissue,
    keep_matrix: bool,
) -> Result<FeReduction, TissueError> {
    let fe = &unit_tissue(fe);
    let options = ReductionOptions {
        keep_matrix,
        formulation: fe.formulation,
        precision: fe.factor_precision,
        ..ReductionOptions::default()
    };
    let t0 = Instant::now();
    if fe.axisymmetric {
        let mesh = fe.axisym_mesh()?;
        let mesh_s = t0.elapsed().as_secs_f64();
        let compliance = cuffsim_fem::small_strain::axisym::compliance(
            &mesh,
            &fe.material,
            &fe.supports,
            &options,
        )?;
        return with_veins(fe, FeMesh::new(mesh), compliance, (mesh_s, None));
    }
    progress(format_args!(
        "meshing the limb (element size {:.1} mm)",
        fe.element_size_m * 1e3
    ));
    let mesh = fe.tet_mesh()?;
    let mesh_s = t0.elapsed().as_secs_f64();
    let quality = cuffsim_mesh::quality(&mesh);
    progress(format_args!(
        "assembling and factorising the tissue: {} elements, {} nodes",
        mesh.tets.len(),
        mesh.nodes.len()
    ));
    let compliance = cuffsim_fem::compliance(&mesh, &fe.materials(), &fe.supports, &options)?;
    progress(format_args!(
        "tissue reduced: {} unknowns, {:?} form, numeric factorisation {:.1} s",
        compliance.stats.free_dofs, compliance.stats.formulation, compliance.stats.numeric_s
    ));
    with_veins(fe, FeMesh::new(mesh), compliance, (mesh_s, Some(quality)))
}

/// The reduction on `mesh` with its vein points sampled; `(mesh_s, quality)` its meshing
/// time, s, and (3D) the mesh's quality.
fn with_veins(
    fe: &FeTissue,
    mesh: FeMesh,
    compliance: TissueCompliance,
    (mesh_s, quality): (f64, Option<Quality>),
) -> Result<FeReduction, TissueError> {
    let materials = fe.materials();
    let pressure = compliance.pressure.as_deref();
    let veins = sample_veins(fe, |p| {
        mesh.stresses_at(&materials, &compliance.phi, pressure, p)
    })?;
    Ok(FeReduction {
        mesh,
        compliance,
        mesh_s,
        quality,
        veins,
    })
}
