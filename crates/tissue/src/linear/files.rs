//! The linear FE tissue's files: `compliance.csv`, `mesh.json`, `tissue.vtu`, `veins.csv`,
//! `K.mtx` (what `cuffsim compliance` writes), and over a run `veins_timeseries.csv` and the
//! skin's displacement frames (`frames/skin_NNNN.vtu`, `skin.pvd`).

use super::figures::{displacement_at, elastic_loads};
use super::reduction::{FeReduction, VeinStress};
use crate::files::{frame_indices, peak_memory_mb, write_json};
use crate::resolved::FeTissue;
use cuffsim_mesh::Quality;
use serde::Serialize;
use std::io::{self, BufWriter, Write};
use std::path::Path;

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
    r.mesh.write_unit_fields(path, &names, &r.compliance.phi)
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
        model: fe.model_name(),
        element_size_m: fe.element_size_m,
        nodes: r.compliance.stats.nodes,
        elements: r.compliance.stats.elements,
        solve: &r.compliance.stats,
        mesh_s: r.mesh_s,
        quality: r.quality,
        peak_memory_mb: peak_memory_mb(),
    };
    write_json(&dir("mesh.json"), &report)?;
    write_vtu(&dir("tissue.vtu"), r)?;
    if !r.veins.is_empty() {
        write_veins_csv(&dir("veins.csv"), &r.veins)?;
    }
    if let (Some(path), Some(k)) = (matrix_path, &r.compliance.matrix) {
        write_matrix_market(path, k)?;
    }
    Ok(())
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
    let Some(mesh) = r.mesh.skin() else {
        return Ok(0);
    };
    let (pts, tris, orig, tags) = cuffsim_mesh::vtk::skin_surface(mesh);
    let z = elastic_loads(&r.compliance.c_m3_pa, areas, traj);
    std::fs::create_dir_all(path("frames"))?;
    let mut frames = Vec::new();
    for (k, i) in frame_indices(&traj.time_s, interval_s)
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
