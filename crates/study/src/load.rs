//! `cuffsim load`: the large-strain tissue of a study under a static pressure on some of its
//! footprints. The tissue's law comes from `tissue.material`; the pressure follows the deformed
//! skin, and the volume under each footprint is measured on the deformed skin
//! (`fem::finite_strain::newton`). Writes, all or nothing: `load_curve.csv` (one row per converged load step,
//! with the linear volumes C p beside the large-strain ones), `load_curve.svg`/`.png` (the
//! loaded footprints' volume against pressure, large strain and linear), `tissue.vtu` (the
//! deformed state: displacement, Green-Lagrange strain, Cauchy stress), `summary.json` and
//! `resolved.json`.

use crate::output::{self, Staging};
use crate::resolve::ResolvedStudy;
use crate::run_error::RunError;
use cuffsim_fem::finite_strain::newton::{
    LargeStrainTissue, LoadSolution, NewtonSettings, NodalFields, Progress, linear_volumes,
    nodal_fields, solve_observed,
};
use cuffsim_tissue::files::peak_memory_mb;
use cuffsim_tissue::mesh::{FeMesh, LimbMesh};
use cuffsim_tissue::{CycleError, LargeStrainFe, ResolvedTissue, TissueError};
use serde::Serialize;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `cuffsim load` is asked to do.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadRequest {
    /// The pressure on each loaded footprint, Pa (gauge: the contact pressure).
    pub pressure_pa: f64,
    /// The loaded bladders, 0-based (all when empty).
    pub bladders: Vec<usize>,
    /// Equal load steps to begin with: the rows of `load_curve.csv` (more where a step has to
    /// be split).
    pub steps: usize,
}

/// One row of `load_curve.csv`.
#[derive(Debug, Clone, Serialize)]
pub struct LoadStep {
    /// Fraction of the requested pressure.
    pub load_factor: f64,
    /// The pressure on the loaded footprints, Pa.
    pub pressure_pa: f64,
    /// Inward volume under each footprint, m^3 (bladder order).
    pub volumes_m3: Vec<f64>,
    /// The linear material's C p at this load, m^3 (bladder order).
    pub linear_volumes_m3: Vec<f64>,
    /// Newton iterations of the step.
    pub newton_iterations: usize,
    /// |R| / |f_ext| before each iteration and after the last.
    pub residuals: Vec<f64>,
}

/// `summary.json` of a load.
#[derive(Debug, Clone, Serialize)]
pub struct LoadSummary {
    /// The study's name.
    pub study: String,
    /// The material law of each region and its constants.
    pub material: serde_json::Value,
    /// The elements: "tet10" (3D) or "tri6_axisymmetric" (the half-section).
    pub element: &'static str,
    /// Their discretisation (total Lagrangian): "displacement", or "mixed" (Taylor-Hood
    /// P2-P1, from nu = 0.4 unless tissue.formulation says otherwise).
    pub formulation: &'static str,
    /// Nodal unknowns (3 per node in 3D, 2 axisymmetric; supports included).
    pub unknowns: usize,
    /// Elements.
    pub elements: usize,
    /// The requested pressure, Pa.
    pub pressure_pa: f64,
    /// The loaded bladders, 1-based.
    pub loaded_bladders: Vec<usize>,
    /// Every converged load step.
    pub steps: Vec<LoadStep>,
    /// Newton iterations in all.
    pub newton_iterations: usize,
    /// The precision the tangent was factorised in at the end: `mixed` (the f32 factor, as
    /// `tissue.factor_precision` asks by default) or `double` (asked for, or the f64 factor
    /// the f32 one fell back to, docs/model.md section 5).
    pub factor_precision: Option<cuffsim_fem::Precision>,
    /// The inward volume under each footprint at the full load, m^3 (bladder order).
    pub volumes_m3: Vec<f64>,
    /// The linear material's C p at the full load, m^3 (bladder order).
    pub linear_volumes_m3: Vec<f64>,
    /// The principal Green-Lagrange strain of largest magnitude at the full load (signed).
    pub peak_green_lagrange_strain: f64,
    /// The element it is in, 0-based.
    pub peak_strain_element: usize,
    /// Wall time of the solve, s (meshing excluded).
    pub solve_s: f64,
    /// Wall time of meshing, s.
    pub mesh_s: f64,
    /// Peak resident memory of the process, MB (Linux).
    pub peak_memory_mb: Option<f64>,
}

/// What a load wrote.
#[derive(Debug)]
pub struct LoadReport {
    /// The output folder.
    pub out_dir: PathBuf,
    /// Its summary.
    pub summary: LoadSummary,
}

/// The large-strain tissue of a study, or why the study has none (an input problem).
fn large_strain_tissue(study: &ResolvedStudy) -> Result<&LargeStrainFe, TissueError> {
    match &study.tissue {
        ResolvedTissue::LargeStrain(ls) => Ok(ls),
        ResolvedTissue::Fe(_) => Err(TissueError::Unsupported(
            "tissue.material = \"linear\": its load response is C p (`cuffsim compliance`); \
             `load` needs a large-strain material (neo_hookean, mooney_rivlin, ogden)"
                .into(),
        )),
        ResolvedTissue::Lumped(_) => Err(TissueError::Unsupported(
            "`load` solves a finite-element tissue: set tissue.model = \"fe\" and tissue.material"
                .into(),
        )),
    }
}

/// Check a request against the study (an input problem when it does not fit).
fn check_request(study: &ResolvedStudy, request: &LoadRequest) -> Result<Vec<f64>, TissueError> {
    let n = study.bladders.len();
    if !(request.pressure_pa.is_finite() && request.pressure_pa > 0.0) {
        return Err(TissueError::Unsupported(format!(
            "--pressure must be positive, found {} Pa",
            request.pressure_pa
        )));
    }
    if request.steps == 0 {
        return Err(TissueError::Unsupported(
            "--steps must be at least 1".into(),
        ));
    }
    if let Some(k) = request.bladders.iter().find(|k| **k >= n) {
        return Err(TissueError::Unsupported(format!(
            "--bladders: bladder {} does not exist (the study has {n})",
            k + 1
        )));
    }
    Ok((0..n)
        .map(|k| {
            if request.bladders.is_empty() || request.bladders.contains(&k) {
                request.pressure_pa
            } else {
                0.0
            }
        })
        .collect())
}

/// Solve `study`'s large-strain tissue under `request` and write the results to `out_dir`
/// (replaced only on success), reporting the solver's progress to `observe`.
pub fn load(
    study: &ResolvedStudy,
    request: &LoadRequest,
    out_dir: &Path,
    observe: &mut dyn FnMut(Progress),
) -> Result<LoadReport, RunError> {
    let large_strain = large_strain_tissue(study)?;
    let (fe, laws) = (large_strain.tissue(), large_strain.law());
    let pressures = check_request(study, request)?;
    let started = Instant::now();
    let mesh = FeMesh::of(fe)?;
    let mesh_s = started.elapsed().as_secs_f64();
    let solved = solve_on(&*mesh, large_strain, &pressures, request, observe)?;
    let steps = load_steps(&solved.solution, request.pressure_pa, &solved.linear);
    let small: Vec<_> = laws.regions.iter().map(|m| m.small_strain()).collect();
    let summary = LoadSummary {
        study: study.name.clone(),
        material: serde_json::to_value(laws).expect("serialises"),
        element: mesh.element_name(),
        formulation: if fe.formulation.is_mixed(&small) {
            "mixed"
        } else {
            "displacement"
        },
        unknowns: solved.unknowns,
        elements: solved.elements,
        pressure_pa: request.pressure_pa,
        loaded_bladders: (0..pressures.len())
            .filter(|k| pressures[*k] > 0.0)
            .map(|k| k + 1)
            .collect(),
        newton_iterations: steps.iter().map(|s| s.newton_iterations).sum(),
        factor_precision: solved.solution.factor_precision,
        volumes_m3: steps.last().map_or_else(Vec::new, |s| s.volumes_m3.clone()),
        linear_volumes_m3: solved.linear.clone(),
        peak_green_lagrange_strain: solved.fields.peak_principal_strain.0,
        peak_strain_element: solved.fields.peak_principal_strain.1,
        steps,
        solve_s: solved.solve_s,
        mesh_s,
        peak_memory_mb: peak_memory_mb(),
    };
    let io_err = |source| RunError::Io {
        path: out_dir.to_path_buf(),
        source,
    };
    let staging = Staging::new(out_dir).map_err(io_err)?;
    output::write_json(&staging.path("resolved.json"), study).map_err(io_err)?;
    output::write_json(&staging.path("summary.json"), &summary).map_err(io_err)?;
    write_load_curve(&staging.path("load_curve.csv"), &summary.steps).map_err(io_err)?;
    let plot_dir = staging.path("load_curve.csv");
    let plot_dir = plot_dir.parent().expect("a file in the folder");
    cuffsim_plot::write_figure(plot_dir, "load_curve", &load_figure(&summary))
        .map_err(|e| io_err(io::Error::other(e)))?;
    (mesh.write_state(
        &staging.path("tissue.vtu"),
        &solved.solution.u_m,
        &solved.fields,
    ))
    .map_err(io_err)?;
    let out_dir = staging.commit().map_err(io_err)?;
    Ok(LoadReport { out_dir, summary })
}

/// A solved load: the solution, its nodal fields, the linear volumes beside it and the
/// problem's size.
struct Solved {
    solution: LoadSolution,
    fields: NodalFields,
    linear: Vec<f64>,
    solve_s: f64,
    unknowns: usize,
    elements: usize,
}

/// Solve the large-strain tissue on `mesh` (3D or the half-section: one code path).
fn solve_on(
    mesh: &dyn LimbMesh,
    large_strain: &LargeStrainFe,
    pressures: &[f64],
    request: &LoadRequest,
    observe: &mut dyn FnMut(Progress),
) -> Result<Solved, RunError> {
    let (fe, laws) = (large_strain.tissue(), large_strain.law());
    let tissue = LargeStrainTissue {
        mesh,
        materials: laws.regions.clone(),
        supports: fe.supports,
        formulation: fe.formulation,
    };
    let settings = NewtonSettings {
        steps: request.steps,
        precision: fe.factor_precision,
        ..NewtonSettings::default()
    };
    let started = Instant::now();
    let solution = solve_observed(&tissue, pressures, &settings, observe).map_err(load_error)?;
    let fields = nodal_fields(&tissue, &solution).map_err(load_error)?;
    let solve_s = started.elapsed().as_secs_f64();
    let linear = linear_volumes(&tissue, pressures, fe.factor_precision).map_err(load_error)?;
    Ok(Solved {
        solution,
        fields,
        linear,
        solve_s,
        unknowns: mesh.components() * mesh.node_count(),
        elements: mesh.element_count(),
    })
}

/// A load error as a run error ([`CycleError`]'s rule: a failed solve is a failed run, a
/// problem that cannot be set up keeps its own kind).
fn load_error(e: cuffsim_fem::finite_strain::newton::LoadError) -> RunError {
    CycleError::from(e).into()
}

/// The rows of `load_curve.csv`, the unloaded state first; `linear_m3` the linear volumes
/// at the full load (they scale with it).
fn load_steps(solution: &LoadSolution, pressure_pa: f64, linear_m3: &[f64]) -> Vec<LoadStep> {
    let n = linear_m3.len();
    let mut rows = vec![LoadStep {
        load_factor: 0.0,
        pressure_pa: 0.0,
        volumes_m3: vec![0.0; n],
        linear_volumes_m3: vec![0.0; n],
        newton_iterations: 0,
        residuals: Vec::new(),
    }];
    rows.extend(solution.steps.iter().map(|s| LoadStep {
        load_factor: s.load_factor,
        pressure_pa: s.load_factor * pressure_pa,
        volumes_m3: s.volumes_m3.clone(),
        linear_volumes_m3: linear_m3.iter().map(|v| s.load_factor * v).collect(),
        newton_iterations: s.residuals.len().saturating_sub(1),
        residuals: s.residuals.clone(),
    }));
    rows
}

/// The load curve of each loaded footprint, large strain and linear, in mL against kPa.
fn load_figure(summary: &LoadSummary) -> cuffsim_plot::Figure {
    let mut series = Vec::new();
    for &k in &summary.loaded_bladders {
        let curve = |linear: bool| {
            summary
                .steps
                .iter()
                .map(|s| {
                    let v = if linear {
                        s.linear_volumes_m3[k - 1]
                    } else {
                        s.volumes_m3[k - 1]
                    };
                    (s.pressure_pa * 1e-3, v * 1e6)
                })
                .collect::<Vec<_>>()
        };
        series.push((
            format!("bladder {k}, {}", summary.material_name()),
            curve(false),
        ));
        series.push((format!("bladder {k}, linear"), curve(true)));
    }
    cuffsim_plot::Figure {
        title: format!(
            "{}: inward volume under each loaded footprint",
            summary.study
        ),
        x_label: "contact pressure (kPa)".into(),
        y_label: "inward volume (mL)".into(),
        series,
        lines: true,
    }
}

impl LoadSummary {
    /// The first region's law name.
    fn material_name(&self) -> String {
        self.material[0]["material"]
            .as_str()
            .unwrap_or("large strain")
            .to_string()
    }
}

/// `load_curve.csv`: `load_factor,pressure_pa,v1_m3..vn_m3,v1_linear_m3..vn_linear_m3,
/// newton_iterations,residual` (the relative residual at convergence).
fn write_load_curve(path: &Path, rows: &[LoadStep]) -> io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(path)?);
    let n = rows.first().map_or(0, |r| r.volumes_m3.len());
    let volumes: Vec<String> = (1..=n).map(|k| format!("v{k}_m3")).collect();
    let linear: Vec<String> = (1..=n).map(|k| format!("v{k}_linear_m3")).collect();
    writeln!(
        w,
        "load_factor,pressure_pa,{},{},newton_iterations,residual",
        volumes.join(","),
        linear.join(",")
    )?;
    let join = |v: &[f64]| {
        v.iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    for r in rows {
        writeln!(
            w,
            "{},{},{},{},{},{}",
            r.load_factor,
            r.pressure_pa,
            join(&r.volumes_m3),
            join(&r.linear_volumes_m3),
            r.newton_iterations,
            r.residuals.last().copied().unwrap_or(0.0)
        )?;
    }
    w.flush()
}
