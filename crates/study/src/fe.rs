//! The finite-element tissue of a study: mesh it, reduce it to the compliance matrix, sample
//! the veins, and write what `cuffsim compliance` writes (MODEL.md section 5).

use crate::resolve::{FeTissue, ResolvedStudy, ResolvedTissue};
use cuffsim_dynamics::Tissue;
use cuffsim_fem::{Options, TissueCompliance};
use cuffsim_mesh::axisym::{AxisymMesh, mesh_axisym};
use cuffsim_mesh::{MeshError, Quality, TetMesh, mesh_limb};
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
    /// Vein samples (3D only).
    pub veins: Vec<VeinStress>,
}

/// Mesh and reduce an FE tissue.
pub fn reduce(fe: &FeTissue, keep_matrix: bool) -> Result<FeReduction, TissueError> {
    let options = Options {
        keep_matrix,
        ..Options::default()
    };
    let t0 = Instant::now();
    if fe.axisymmetric {
        let mesh = mesh_axisym(&fe.geometry, &fe.footprints, fe.element_size_m)?;
        let mesh_s = t0.elapsed().as_secs_f64();
        let compliance =
            cuffsim_fem::axisym::compliance(&mesh, &fe.material, &fe.supports, &options)?;
        return Ok(FeReduction {
            mesh: FeMesh::Axisym(mesh),
            compliance,
            mesh_s,
            quality: None,
            veins: Vec::new(),
        });
    }
    let mesh = mesh_limb(&fe.geometry, &fe.footprints, fe.element_size_m)?;
    let mesh_s = t0.elapsed().as_secs_f64();
    let quality = cuffsim_mesh::quality(&mesh);
    let materials = [fe.material];
    let compliance = cuffsim_fem::compliance(&mesh, &materials, &fe.supports, &options)?;
    let mut veins = Vec::new();
    for (name, p) in &fe.veins {
        let at = cuffsim_fem::sample::locate(&mesh, *p)
            .ok_or_else(|| TissueError::VeinOutside(name.clone(), p[0], p[1], p[2]))?;
        let stress = cuffsim_fem::sample::stresses(&mesh, &materials, &compliance.phi, &at);
        veins.push(VeinStress {
            name: name.clone(),
            position_m: *p,
            mean_pressure_per_pa: stress
                .iter()
                .map(cuffsim_fem::sample::mean_pressure)
                .collect(),
            stress_per_pa: stress,
        });
    }
    Ok(FeReduction {
        mesh: FeMesh::Tet(mesh),
        compliance,
        mesh_s,
        quality: Some(quality),
        veins,
    })
}

/// The tissue of a study in reduced form, with the FE reduction if there is one.
pub fn reduced_tissue(
    study: &ResolvedStudy,
    keep_matrix: bool,
) -> Result<(Tissue, Option<FeReduction>), TissueError> {
    match &study.tissue {
        ResolvedTissue::Lumped { .. } => Ok((study.lumped_tissue().expect("lumped"), None)),
        ResolvedTissue::Fe(fe) => {
            let r = reduce(fe, keep_matrix)?;
            let n = study.bladders.len();
            Ok((
                Tissue {
                    compliance_m3_pa: r.compliance.c_m3_pa.clone(),
                    retardation_s: vec![fe.retardation_s; n],
                },
                Some(r),
            ))
        }
    }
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
    pub solve: &'a cuffsim_fem::solid::SolveStats,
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

/// The tissue as the study resolved it, for reports.
pub fn model_name(fe: &FeTissue) -> &'static str {
    if fe.axisymmetric {
        "axisymmetric"
    } else {
        "fe"
    }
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
        model: model_name(fe),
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
