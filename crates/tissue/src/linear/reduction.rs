//! The finite-element tissue of a study: mesh it, reduce it to the compliance matrix, sample
//! the veins, and write what `cuffsim compliance` writes (MODEL.md section 5).

use crate::resolve::{FeTissue, ResolvedStudy};
use cuffsim_dynamics::Tissue;
use cuffsim_fem::small_strain::strain;
use cuffsim_fem::{ReductionOptions, TissueCompliance};
use cuffsim_mesh::axisym::AxisymMesh;
use cuffsim_mesh::{MeshError, Quality, TetMesh};
use serde::Serialize;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::time::Instant;

/// Why the tissue could not be reduced.
#[derive(Debug, thiserror::Error)]
pub enum TissueError {
    /// The geometry cannot be meshed (an input problem).
    #[error("mesh: {0}")]
    Mesh(#[from] MeshError),
    /// The FE problem failed.
    #[error("tissue model: {0}")]
    Fem(#[from] cuffsim_fem::FemError),
    /// A vein point is outside the tissue.
    #[error("vein `{0}` at ({1:.4}, {2:.4}, {3:.4}) m is not inside the tissue")]
    VeinOutside(String, f64, f64, f64),
    /// The study asks the tissue for what it cannot give (an input problem).
    #[error("{0}")]
    Unsupported(String),
    /// A reduced large-strain model could not be built (a training solve failed).
    #[error("large-strain model: {0}")]
    LargeStrain(String),
    /// The vein flow (a line outside the tissue is the input's fault; a flow that cannot be
    /// stepped the computation's).
    #[error("venous return: {0}")]
    Veins(crate::venous::VenousError),
}

impl TissueError {
    /// Whether the study's input is at fault (the geometry cannot be meshed, a vein point is
    /// outside the tissue, a material or a support the problem cannot take) rather than the
    /// computation: the command line's exit code 2 against 1.
    pub fn is_input(&self) -> bool {
        use cuffsim_fem::FemError;
        match self {
            TissueError::Mesh(_) | TissueError::VeinOutside(..) | TissueError::Unsupported(_) => {
                true
            }
            TissueError::Fem(e) => matches!(e, FemError::Material(_) | FemError::Unconstrained(_)),
            TissueError::LargeStrain(_) => false,
            TissueError::Veins(e) => matches!(e, crate::venous::VenousError::Outside(..)),
        }
    }
}

/// The mesh a reduction was made on.
pub enum FeMesh {
    /// 3D.
    Tet(TetMesh),
    /// Axisymmetric.
    Axisym(AxisymMesh),
}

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

/// The stress at `p` per unit load on each footprint, Voigt (None: `p` is outside the
/// tissue), from the unit-load fields `c` on `mesh` with one material per region (`materials`,
/// [`FeTissue::materials`]; the section takes the first): what vein points and vein lines'
/// stations both read.
pub fn stresses_at(
    mesh: &FeMesh,
    materials: &[cuffsim_fem::Material],
    c: &TissueCompliance,
    p: [f64; 3],
) -> Option<Vec<[f64; 6]>> {
    let pressure = c.pressure.as_deref();
    match mesh {
        FeMesh::Axisym(m) => {
            cuffsim_fem::small_strain::axisym::stresses_at(m, &materials[0], &c.phi, pressure, p)
        }
        FeMesh::Tet(m) => {
            let at = cuffsim_fem::small_strain::sample::locate(m, p)?;
            Some(cuffsim_fem::small_strain::sample::stresses(
                m, materials, &c.phi, pressure, &at,
            ))
        }
    }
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
    /// C of this unit-modulus reduction at `youngs_modulus_pa` (C / E). The one place the
    /// scaling is done, so a sweep's shared reduction and a single run give the same bits.
    pub fn compliance_at_modulus(&self, youngs_modulus_pa: f64) -> Vec<f64> {
        let inv = 1.0 / youngs_modulus_pa;
        self.compliance.c_m3_pa.iter().map(|x| x * inv).collect()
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

/// Unit-modulus displacement fields `phi` at `youngs_modulus_pa` (phi / E): the one scaling a
/// single run's fields and a shared reduction's both go through, so they agree bit for bit.
pub fn fields_at_modulus(phi: &[Vec<f64>], youngs_modulus_pa: f64) -> Vec<Vec<f64>> {
    let inv = 1.0 / youngs_modulus_pa;
    (phi.iter())
        .map(|p| p.iter().map(|x| x * inv).collect())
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
    FeTissue {
        material: unit(&fe.material),
        imported: fe.imported.as_ref().map(|i| crate::limb::ImportedTissue {
            mesh: i.mesh.clone(),
            materials: i.materials.iter().map(unit).collect(),
        }),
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
        let mesh = FeMesh::Axisym(mesh);
        let materials = fe.materials();
        let veins = sample_veins(fe, |p| stresses_at(&mesh, &materials, &compliance, p))?;
        return Ok(FeReduction {
            mesh,
            compliance,
            mesh_s,
            quality: None,
            veins,
        });
    }
    progress(format_args!(
        "meshing the limb (element size {:.1} mm)",
        fe.element_size_m * 1e3
    ));
    let mesh = fe.tet_mesh()?;
    let mesh_s = t0.elapsed().as_secs_f64();
    let quality = cuffsim_mesh::quality(&mesh);
    let materials = fe.materials();
    progress(format_args!(
        "assembling and factorising the tissue: {} elements, {} nodes",
        mesh.tets.len(),
        mesh.nodes.len()
    ));
    let compliance = cuffsim_fem::compliance(&mesh, &materials, &fe.supports, &options)?;
    progress(format_args!(
        "tissue reduced: {} unknowns, {:?} form, numeric factorisation {:.1} s",
        compliance.stats.free_dofs, compliance.stats.formulation, compliance.stats.numeric_s
    ));
    let mesh = FeMesh::Tet(mesh);
    let veins = sample_veins(fe, |p| stresses_at(&mesh, &materials, &compliance, p))?;
    Ok(FeReduction {
        mesh,
        compliance,
        mesh_s,
        quality: Some(quality),
        veins,
    })
}

/// The tissue of a study in reduced form, with its reduction at the study's modulus if it has
/// one: [`crate::reductions::Reductions::single`], the path every run takes.
pub fn reduced_tissue(
    study: &ResolvedStudy,
    keep_matrix: bool,
) -> Result<(Tissue, Option<FeReduction>), TissueError> {
    let mut cache = crate::reductions::Reductions::new();
    cache.keep_matrix = keep_matrix;
    cache.single(study)
}

/// `compliance.csv`: one row per bladder, C_ij in m^3/Pa, header naming the bladders.
pub fn write_compliance_csv(path: &Path, c: &[f64], n: usize) -> io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(path)?);
    let header: Vec<String> = (1..=n).map(|k| format!("c{k}_m3_pa")).collect();
    writeln!(w, "bladder,{}", header.join(","))?;
    for i in 0..n {
        let row: Vec<String> = (0..n).map(|j| format!("{}", c[i * n + j])).collect();
        writeln!(w, "{},{}", i + 1, row.join(","))?;
    }
    w.flush()
}

/// `veins.csv`: per vein point and footprint, the stress per unit pressure.
pub fn write_veins_csv(path: &Path, veins: &[VeinStress]) -> io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        w,
        "vein,x_m,y_m,z_m,bladder,sxx_pa_per_pa,syy_pa_per_pa,szz_pa_per_pa,syz_pa_per_pa,sxz_pa_per_pa,sxy_pa_per_pa,mean_tissue_pressure_pa_per_pa"
    )?;
    for v in veins {
        for (j, s) in v.stress_per_pa.iter().enumerate() {
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                v.name,
                v.position_m[0],
                v.position_m[1],
                v.position_m[2],
                j + 1,
                s[0],
                s[1],
                s[2],
                s[3],
                s[4],
                s[5],
                v.mean_pressure_per_pa[j]
            )?;
        }
    }
    w.flush()
}

/// Peak resident memory of this process so far, MB (Linux `VmHWM`), if known.
pub fn peak_memory_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace()
        .nth(1)?
        .parse::<f64>()
        .ok()
        .map(|kb| kb / 1024.0)
}

/// `mesh.json`.
#[derive(Debug, Serialize)]
pub struct MeshReport<'a> {
    /// "fe" or "axisymmetric".
    pub model: &'static str,
    /// Element size, m.
    pub element_size_m: f64,
    /// Nodes.
    pub nodes: usize,
    /// Elements.
    pub elements: usize,
    /// Sizes, ordering and timings of the solve.
    pub solve: &'a cuffsim_fem::assembly::SolveStats,
    /// Mesh generation, s.
    pub mesh_s: f64,
    /// Quality (3D).
    pub quality: Option<Quality>,
    /// Peak resident memory of the process, MB.
    pub peak_memory_mb: Option<f64>,
}

/// Write the mesh with each unit-load displacement field as `.vtu`.
pub fn write_vtu(path: &Path, r: &FeReduction) -> io::Result<()> {
    let names: Vec<String> = (1..=r.compliance.phi.len())
        .map(|k| format!("displacement_per_pa_bladder{k}"))
        .collect();
    match &r.mesh {
        FeMesh::Tet(m) => {
            let vectors: Vec<Vec<[f64; 3]>> = r
                .compliance
                .phi
                .iter()
                .map(|u| {
                    (0..m.nodes.len())
                        .map(|n| [u[3 * n], u[3 * n + 1], u[3 * n + 2]])
                        .collect()
                })
                .collect();
            let fields: Vec<cuffsim_mesh::vtk::PointField<'_>> = names
                .iter()
                .zip(&vectors)
                .map(|(n, v)| cuffsim_mesh::vtk::PointField::Vector(n, v))
                .collect();
            cuffsim_mesh::vtk::write_vtu(path, m, &fields)
        }
        FeMesh::Axisym(m) => {
            let fields: Vec<(&str, &[f64])> = names
                .iter()
                .zip(&r.compliance.phi)
                .map(|(n, u)| (n.as_str(), u.as_slice()))
                .collect();
            cuffsim_mesh::vtk::write_vtu_axisym(path, m, &fields)
        }
    }
}

/// The stiffness matrix in Matrix Market form (symmetric, lower triangle, 1-based).
pub fn write_matrix_market(
    path: &Path,
    k: &faer::sparse::SparseColMat<usize, f64>,
) -> io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "%%MatrixMarket matrix coordinate real symmetric")?;
    writeln!(
        w,
        "% cuffsim stiffness matrix over the free unknowns, N/m, lower triangle"
    )?;
    writeln!(w, "{} {} {}", k.nrows(), k.ncols(), k.compute_nnz())?;
    let s = k.symbolic();
    let vals = k.val();
    for j in 0..k.ncols() {
        let range = s.col_range(j);
        for (idx, &i) in range.clone().zip(&s.row_idx()[range]) {
            writeln!(w, "{} {} {:e}", i + 1, j + 1, vals[idx])?;
        }
    }
    w.flush()
}

/// Write the tissue outputs of an FE reduction into a folder: `compliance.csv`, `mesh.json`,
/// `tissue.vtu`, `veins.csv` (if any), and `K.mtx` at `matrix_path` if given.
pub fn write_outputs(
    dir: &dyn Fn(&str) -> std::path::PathBuf,
    fe: &FeTissue,
    r: &FeReduction,
    matrix_path: Option<&Path>,
) -> io::Result<()> {
    let n = r.compliance.phi.len();
    write_compliance_csv(&dir("compliance.csv"), &r.compliance.c_m3_pa, n)?;
    let report = MeshReport {
        model: crate::tissue::TissueModel::name(fe),
        element_size_m: fe.element_size_m,
        nodes: r.compliance.stats.nodes,
        elements: r.compliance.stats.elements,
        solve: &r.compliance.stats,
        mesh_s: r.mesh_s,
        quality: r.quality,
        peak_memory_mb: peak_memory_mb(),
    };
    crate::output::write_json(&dir("mesh.json"), &report)?;
    write_vtu(&dir("tissue.vtu"), r)?;
    if !r.veins.is_empty() {
        write_veins_csv(&dir("veins.csv"), &r.veins)?;
    }
    if let (Some(path), Some(k)) = (matrix_path, &r.compliance.matrix) {
        write_matrix_market(path, k)?;
    }
    Ok(())
}

/// Cross-talk between two bladders: C_ij / C_ii.
#[derive(Debug, Clone, Serialize)]
pub struct CrossTalk {
    /// Loaded bladder j (1-based).
    pub loaded: usize,
    /// Responding bladder i (1-based).
    pub responding: usize,
    /// C_ij / C_jj: inward volume under i per inward volume under j (negative: i's skin moves
    /// outward).
    pub ratio: f64,
}

/// The pressure that reaches a vein point over the run.
#[derive(Debug, Clone, Serialize)]
pub struct VeinFigures {
    /// Name.
    pub name: String,
    /// Largest mean tissue pressure -tr(sigma)/3 at the point over the run, Pa (a tissue stress,
    /// not a transmural venous pressure: no vein compliance is modelled).
    pub peak_mean_tissue_pressure_pa: f64,
    /// The bladder whose band covers the point's height (1-based), if any.
    pub bladder_above: Option<usize>,
    /// Transmission ratio: mean tissue pressure at the point per pascal of contact pressure on
    /// the bladder above it (from the unit-load solution).
    pub transmission_ratio: Option<f64>,
}

/// What `summary.json` says about an FE tissue.
#[derive(Debug, Clone, Serialize)]
pub struct TissueSummary {
    /// "fe" or "axisymmetric".
    pub model: &'static str,
    /// Effective lumped stiffness of each bladder's footprint, A_k / C_kk, Pa/m.
    pub effective_stiffness_pa_m: Vec<f64>,
    /// Neighbours' cross-talk ratios.
    pub crosstalk: Vec<CrossTalk>,
    /// Vein points.
    pub veins: Vec<VeinFigures>,
    /// Largest principal strain magnitude in the tissue over the sampled times (at every
    /// element's nodes), dimensionless; the model is small-strain and warns above 0.1.
    pub max_strain: Option<f64>,
    /// Where and when that strain is, and which points and times were searched.
    pub max_strain_at: Option<MaxStrain>,
}

/// The largest tissue strain of a run, located.
#[derive(Debug, Clone, Serialize)]
pub struct MaxStrain {
    /// Largest |principal strain|, dimensionless.
    pub strain: f64,
    /// Where, m (axisymmetric: (r, 0, z)).
    pub position_m: [f64; 3],
    /// When, s.
    pub time_s: f64,
    /// The points and times searched.
    pub sampled_at: &'static str,
}

/// The elastic loads z(t) = C^-1 dV(t) at each sample (dV_k = A_k y_k).
pub fn elastic_loads(
    c: &[f64],
    areas: &[f64],
    traj: &cuffsim_dynamics::Trajectory,
) -> Vec<Vec<f64>> {
    let n = areas.len();
    let cm = faer::Mat::from_fn(n, n, |i, j| c[i * n + j]);
    let lu = cm.partial_piv_lu();
    use faer::linalg::solvers::Solve;
    (0..traj.time_s.len())
        .map(|i| {
            let dv = faer::Mat::from_fn(n, 1, |k, _| areas[k] * traj.bladders[k].y_m[i]);
            let z = lu.solve(&dv);
            (0..n).map(|k| z[(k, 0)]).collect()
        })
        .collect()
}

/// Summary figures of an FE tissue over a run, and the vein stresses over time (total stress
/// sum_j pc_j sigma_j, MODEL.md section 5). Strains are checked at up to 200 sample times.
pub fn tissue_summary(
    fe: &FeTissue,
    r: &FeReduction,
    areas: &[f64],
    traj: &cuffsim_dynamics::Trajectory,
) -> (TissueSummary, Vec<Vec<[f64; 6]>>) {
    let c = &r.compliance.c_m3_pa;
    let n = areas.len();
    let crosstalk = (0..n)
        .flat_map(|j| {
            [j.wrapping_sub(1), j + 1]
                .into_iter()
                .filter(move |&i| i < n)
                .map(move |i| CrossTalk {
                    loaded: j + 1,
                    responding: i + 1,
                    ratio: c[i * n + j] / c[j * n + j],
                })
        })
        .collect();
    // Vein stress over time: sigma(t) = sum_j pc_j(t) sigma_j.
    let vein_series: Vec<Vec<[f64; 6]>> = r
        .veins
        .iter()
        .map(|v| {
            (0..traj.time_s.len())
                .map(|i| {
                    let mut s = [0.0; 6];
                    for (j, sj) in v.stress_per_pa.iter().enumerate() {
                        for q in 0..6 {
                            s[q] += traj.bladders[j].pc_pa[i] * sj[q];
                        }
                    }
                    s
                })
                .collect()
        })
        .collect();
    let veins =
        r.veins
            .iter()
            .zip(&vein_series)
            .map(|(v, series)| {
                let above = fe.footprints.iter().position(|f| {
                    f.contains(v.position_m[2], v.position_m[1].atan2(v.position_m[0]))
                });
                VeinFigures {
                    name: v.name.clone(),
                    peak_mean_tissue_pressure_pa: series
                        .iter()
                        .map(cuffsim_fem::small_strain::sample::mean_pressure)
                        .fold(f64::NEG_INFINITY, f64::max),
                    bladder_above: above.map(|k| k + 1),
                    transmission_ratio: above.map(|k| v.mean_pressure_per_pa[k]),
                }
            })
            .collect();
    // Strains at up to 200 of the output samples, at every element's nodes (cuffsim_fem::small_strain::strain).
    let step = (traj.time_s.len() / 200).max(1);
    let loads: Vec<Vec<f64>> = elastic_loads(c, areas, traj)
        .into_iter()
        .step_by(step)
        .collect();
    let phi = &r.compliance.phi;
    let peak = match &r.mesh {
        FeMesh::Tet(m) => {
            strain::peak_strain(m.tets.len(), |e| strain::tet_samples(m, phi, e), &loads)
        }
        FeMesh::Axisym(m) => {
            strain::peak_strain(m.tris.len(), |e| strain::axisym_samples(m, phi, e), &loads)
        }
    };
    let max_strain = peak.map(|p| MaxStrain {
        strain: p.strain,
        position_m: p.position_m,
        time_s: traj.time_s[p.load_index * step],
        sampled_at: "every node of every element (corners and mid-edges), at up to 200 output times",
    });
    (
        TissueSummary {
            model: crate::tissue::TissueModel::name(fe),
            effective_stiffness_pa_m: (0..n).map(|k| areas[k] / c[k * n + k]).collect(),
            crosstalk,
            veins,
            max_strain: max_strain.as_ref().map(|m| m.strain),
            max_strain_at: max_strain,
        },
        vein_series,
    )
}

/// `veins_timeseries.csv`: time, then per vein the six stress components and the mean tissue
/// pressure, Pa.
pub fn write_vein_series(
    path: &Path,
    traj: &cuffsim_dynamics::Trajectory,
    veins: &[VeinStress],
    series: &[Vec<[f64; 6]>],
) -> io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(path)?);
    let mut header = vec!["time_s".to_string()];
    for v in veins {
        for c in ["sxx", "syy", "szz", "syz", "sxz", "sxy"] {
            header.push(format!("{}_{c}_pa", v.name));
        }
        header.push(format!("{}_mean_tissue_pressure_pa", v.name));
    }
    writeln!(w, "{}", header.join(","))?;
    for (i, t) in traj.time_s.iter().enumerate() {
        write!(w, "{t}")?;
        for s in series {
            let v = s[i];
            write!(
                w,
                ",{},{},{},{},{},{},{}",
                v[0],
                v[1],
                v[2],
                v[3],
                v[4],
                v[5],
                cuffsim_fem::small_strain::sample::mean_pressure(&v)
            )?;
        }
        writeln!(w)?;
    }
    w.flush()
}

/// Skin displacement frames at every `interval_s` of the run (nearest output sample), as
/// `frames/skin_NNNN.vtu` plus `skin.pvd`, from u(t) = sum_j z_j(t) phi_j with the elastic
/// loads z = C^-1 dV. Names are relative to the output folder.
pub fn write_frames(
    path: &dyn Fn(&str) -> std::path::PathBuf,
    r: &FeReduction,
    areas: &[f64],
    traj: &cuffsim_dynamics::Trajectory,
    interval_s: f64,
) -> io::Result<usize> {
    let FeMesh::Tet(mesh) = &r.mesh else {
        return Ok(0);
    };
    let (pts, tris, orig, tags) = cuffsim_mesh::vtk::skin_surface(mesh);
    let z = elastic_loads(&r.compliance.c_m3_pa, areas, traj);
    std::fs::create_dir_all(path("frames"))?;
    let mut frames = Vec::new();
    for (k, i) in crate::recording::frame_indices(&traj.time_s, interval_s)
        .into_iter()
        .enumerate()
    {
        let u = displacement_at(r, &orig, &z[i]);
        let name = format!("frames/skin_{k:04}.vtu");
        cuffsim_mesh::vtk::write_vtu_surface(&path(&name), &pts, &tris, &tags, &u)?;
        frames.push((traj.time_s[i], name));
    }
    cuffsim_mesh::vtk::write_pvd(&path("skin.pvd"), &frames)?;
    Ok(frames.len())
}

/// The displacement `u = sum_j z_j phi_j` at mesh nodes `nodes` for elastic loads `z` (Pa),
/// m.
pub fn displacement_at(r: &FeReduction, nodes: &[usize], z: &[f64]) -> Vec<[f64; 3]> {
    nodes
        .iter()
        .map(|&n| {
            let mut v = [0.0; 3];
            for (j, phi) in r.compliance.phi.iter().enumerate() {
                for c in 0..3 {
                    v[c] += z[j] * phi[3 * n + c];
                }
            }
            v
        })
        .collect()
}
