//! Study files: the TOML schema, units, resolution to SI with located errors, running a
//! simulate study, and its output folder (`resolved.json`, `timeseries.csv`, `summary.json`).

#![forbid(unsafe_code)]

pub mod document;
pub mod error;
pub mod fe;
pub mod files;
pub mod in_place;
pub mod large_strain;
pub mod limb;
pub mod load;
pub mod output;
pub mod recording;
pub mod reductions;
pub mod resolve;
pub mod schema;
mod sections;
pub mod shared_models;
pub mod tissue;
pub mod tissue_material;
mod tissue_section;
pub mod units;
pub mod veins_section;
pub mod venous;

pub use error::InputError;
pub use limb::Assets;
pub use resolve::{ResolvedStudy, ResolvedTissue, resolve_file, resolve_str, resolve_str_with};

use cuffsim_dynamics::{Network, SimError, simulate, summarise};
use output::{RunFacts, RunSummary, Staging};
use schema::Stepper;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The kind of a study file (`[study] kind`, default `simulate`), read once so that the
/// command line can hand the file to the crate that runs it. A kind that is not one of the
/// four is a located error; the rest of the file is checked by that crate.
pub fn study_kind(path: &Path) -> Result<schema::StudyKind, InputError> {
    let text = error::read_study_text(path)?;
    let src = error::Source::new(path, text.clone());
    Ok(declared_kind(&src, &text)?.map_or(schema::StudyKind::Simulate, |k| *k.get_ref()))
}

/// `[study] kind` of a study text as written, with its place (None when not given).
pub(crate) fn declared_kind(
    src: &error::Source,
    text: &str,
) -> Result<Option<schema::Sp<schema::StudyKind>>, InputError> {
    #[derive(serde::Deserialize)]
    struct Head {
        study: Option<StudyHead>,
    }
    #[derive(serde::Deserialize)]
    struct StudyHead {
        kind: Option<schema::Sp<schema::StudyKind>>,
    }
    let head: Head = toml::from_str(text).map_err(|e| src.from_toml(&e))?;
    Ok(head.study.and_then(|s| s.kind))
}

/// Why a run produced no results.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulation failed.
    #[error("simulation failed: {0}")]
    Simulation(#[from] SimError),
    /// The tissue could not be reduced.
    #[error("{0}")]
    Tissue(#[from] fe::TissueError),
    /// The direct coupled stepper failed.
    #[error("direct stepper: {0}")]
    Direct(#[from] cuffsim_direct::DirectError),
    /// The Rerun recording could not be written.
    #[error("{0}")]
    Recording(#[from] cuffsim_record::RecordError),
    /// The large-strain tissue could not carry the load (an element inverts, Newton does not
    /// converge, the tangent loses definiteness): the message names the load level and the
    /// element.
    #[error("large-strain load: {0}")]
    Load(String),
    /// Writing the output failed.
    #[error("cannot write the results to {path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl RunError {
    /// Whether the study's input is at fault rather than the run (exit code 2 against 1):
    /// an FE tissue that cannot be meshed, a vein outside it, a material or support the
    /// problem cannot take ([`fe::TissueError::is_input`]).
    pub fn is_input(&self) -> bool {
        matches!(self, RunError::Tissue(e) if e.is_input())
    }
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Where the results are.
    pub out_dir: PathBuf,
    /// The summary that was written.
    pub summary: RunSummary,
    /// Warnings about the live viewer (unreachable, not installed); the files are complete.
    pub recording_warnings: Vec<String>,
    /// Time the run spent on its recording, s: opening and logging it, and waiting for its file
    /// to be complete after the other files were written (its encoder works meanwhile).
    pub recording_s: f64,
    /// Time spent reducing the tissue (meshing, assembling, factorising, the unit loads), s: 0
    /// for a tissue without a reduction. What the recording's cost is held against is the run
    /// without it.
    pub reduction_s: f64,
}

/// Where a run's Rerun recording goes.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Write `recording.rrd` into the output folder.
    pub file: bool,
    /// A live viewer as well.
    pub viewer: cuffsim_record::Viewer,
}

impl Default for Recording {
    fn default() -> Self {
        Recording {
            file: true,
            viewer: cuffsim_record::Viewer::None,
        }
    }
}

impl Recording {
    /// No recording at all (`--no-rerun`).
    pub fn off() -> Recording {
        Recording {
            file: false,
            viewer: cuffsim_record::Viewer::None,
        }
    }

    /// Open the recording for a run staged in `staging` (None: nowhere to send it).
    pub fn open(
        &self,
        name: &str,
        staging: &Staging,
    ) -> Result<Option<cuffsim_record::Recorder>, cuffsim_record::RecordError> {
        let file = self.file.then(|| staging.path("recording.rrd"));
        cuffsim_record::Recorder::open(name, file.as_deref(), &self.viewer)
    }
}

/// Physics warnings worth a user's attention (MODEL.md section 5: lift-off).
fn warnings(study: &ResolvedStudy, summary: &[cuffsim_dynamics::BladderFigures]) -> Vec<String> {
    summary
        .iter()
        // Round-off at rest gives -1e-10 Pa; a real lift-off is a fraction of the peak.
        .filter(|b| b.min_pc_pa < -1e-6 * b.peak_p_pa.abs().max(1.0))
        .map(|b| {
            format!(
                "bladder {}: contact pressure turns tensile (min {:.1} Pa): the bladder would lift off the skin; {}",
                b.bladder,
                b.min_pc_pa,
                tensile_contact_reason(study, b.bladder - 1)
            )
        })
        .collect()
}

/// Why bladder `k`'s contact was not unilateral (the integrator's rule, MODEL.md section 5):
/// its mechanics has a rate term, or no other bladder's load reaches its footprint.
fn tensile_contact_reason(study: &ResolvedStudy, k: usize) -> &'static str {
    let input = &study.bladder_inputs[k];
    let tissue_rate = match study.tissue.fe() {
        Some(fe) => fe.retardation_s > 0.0,
        None => input.tissue_damping_pa_s_m.is_some_and(|c| c > 0.0),
    };
    if tissue_rate || input.wall_damping_pa_s_m > 0.0 {
        "its mechanics has a rate term (tissue retardation or wall damping), and unilateral \
         contact is modelled only for bladders without one"
    } else if study.tissue.fe().is_none() || study.bladders.len() < 2 {
        "no other bladder's load reaches its footprint (a lumped tissue or a single bladder), \
         and unilateral contact is modelled only for bladders coupled through the tissue"
    } else {
        "its contact is not unilateral"
    }
}

/// `resolved.json` of a run: the study as resolved, and the reduced network it integrated.
#[derive(Serialize)]
struct RunRecord<'a> {
    #[serde(flatten)]
    study: &'a ResolvedStudy,
    /// Absent for the direct stepper, which has no reduced network.
    #[serde(skip_serializing_if = "Option::is_none")]
    network: Option<&'a Network>,
}

/// The run facts of `summary.json`.
fn run_facts(
    study: &ResolvedStudy,
    traj: &cuffsim_dynamics::Trajectory,
    wall_time_s: f64,
    direct: Option<cuffsim_direct::DirectStats>,
) -> RunFacts {
    RunFacts {
        stats: traj.stats,
        samples: traj.time_s.len(),
        wall_time_s,
        version: env!("CARGO_PKG_VERSION"),
        stepper: study.stepper,
        direct,
    }
}

/// The files every run writes: `resolved.json` (with the reduced network, when there is one),
/// `timeseries.csv`, `summary.json`.
fn write_results(
    staging: &Staging,
    study: &ResolvedStudy,
    network: Option<&Network>,
    traj: &cuffsim_dynamics::Trajectory,
    summary: &RunSummary,
) -> std::io::Result<()> {
    output::write_json(
        &staging.path("resolved.json"),
        &RunRecord { study, network },
    )?;
    output::write_timeseries(&staging.path("timeseries.csv"), traj)?;
    output::write_json(&staging.path("summary.json"), summary)
}

/// Simulate a resolved study and write its output folder `out_dir` (atomically), with its
/// Rerun recording `recording.rrd`. An FE tissue is reduced first, and its `compliance.csv`,
/// `mesh.json`, `tissue.vtu` (and `veins.csv`) are written beside the results.
pub fn run(study: &ResolvedStudy, out_dir: &Path) -> Result<RunReport, RunError> {
    run_with(study, out_dir, &Recording::default())
}

/// [`run`] with the recording's sinks chosen.
pub fn run_with(
    study: &ResolvedStudy,
    out_dir: &Path,
    recording: &Recording,
) -> Result<RunReport, RunError> {
    let full_order = study.stepper == Stepper::Direct && study.tissue.model().is_large_strain();
    if study.stepper == Stepper::Direct && !full_order {
        return run_direct(study, out_dir, recording);
    }
    let reduction_started = Instant::now();
    let (tissue, mut fe_result) = fe::reduced_tissue(study, false)?;
    let network = study.network(tissue);
    let reduction_s = reduction_started.elapsed().as_secs_f64();
    let started = Instant::now();
    let mut full_order_tissue = None;
    let mut reduced_model = None;
    let (traj, large_strain) = match study.tissue.fe().filter(|f| f.large_strain.is_some()) {
        Some(fe) if full_order => {
            fe_result = None;
            let (traj, stats) = large_strain::run_full_order(study, fe, &network)?;
            full_order_tissue = Some(stats);
            (traj, None)
        }
        Some(fe) => {
            // Its figures and files come from the large-strain model, not the tangent.
            fe_result = None;
            let (traj, summary, model, response) = large_strain::run(study, fe, &network)?;
            reduced_model = Some((model, response));
            (traj, Some(summary))
        }
        None => (simulate(&network, &study.solver)?, None),
    };
    let wall = started.elapsed().as_secs_f64();
    let figures = summarise(&network.bladders, &traj);
    let mut warns = warnings(study, &figures);
    if let Some(ls) = &large_strain {
        warns.extend(ls.warnings.iter().cloned());
    }
    let areas = study.areas_m2();
    let model = study.tissue.model();
    let tissue_figures = fe_result
        .as_ref()
        .and_then(|r| model.figures(r, &areas, &traj));
    if let Some(e) = tissue_figures.as_ref().and_then(|f| f.summary.max_strain)
        && e > 0.1
    {
        warns.push(format!(
            "the largest tissue strain is {:.1} %: beyond the 10 % where small-strain elasticity is trustworthy",
            100.0 * e
        ));
    }
    let station_tissue = match (&fe_result, study.tissue.fe(), &reduced_model) {
        (Some(r), Some(fe), _) => Some(venous::StationTissue::Linear {
            fe,
            mesh: &r.mesh,
            fields: &r.compliance,
        }),
        (_, _, Some((model, response))) => {
            Some(venous::StationTissue::LargeStrain { model, response })
        }
        _ => None,
    };
    let venous_return = match (&study.veins, &station_tissue) {
        (Some(veins), Some(tissue)) => Some(venous_figures(
            (veins, tissue),
            &network,
            &traj,
            &mut warns,
        )?),
        _ => None,
    };
    let summary = RunSummary {
        study: study.name.clone(),
        warnings: warns,
        tissue: tissue_figures.as_ref().map(|f| f.summary.clone()),
        large_strain,
        full_order_tissue,
        venous_return: venous_return
            .as_ref()
            .map(|runs| runs.iter().map(|(f, _)| f.clone()).collect()),
        bladders: figures,
        events: traj.events.clone(),
        run: run_facts(study, &traj, wall, None),
    };
    let outputs = RunOutputs {
        network: &network,
        traj: &traj,
        summary: &summary,
        fe_result: fe_result.as_ref(),
        tissue_figures: tissue_figures.as_ref(),
        venous_return: venous_return.as_deref(),
        areas_m2: &areas,
    };
    let (out_dir, recording_warnings, recording_s) =
        write_run_folder(study, out_dir, recording, &outputs)?;
    Ok(RunReport {
        out_dir,
        summary,
        recording_warnings,
        recording_s,
        reduction_s,
    })
}

/// Each vein line stepped over the run under its stations' tissue, and a warning for each
/// vein that did not refill before its last cycle ended.
fn venous_figures(
    (veins, tissue): (&veins_section::ResolvedVeins, &venous::StationTissue),
    network: &Network,
    traj: &cuffsim_dynamics::Trajectory,
    warns: &mut Vec<String>,
) -> Result<Vec<(venous::VeinFigures, venous::LineSeries)>, RunError> {
    let cycles = venous::sleeve_cycles(&network.bladders, &traj.time_s);
    let runs =
        venous::run_on_tissue(tissue, veins, traj, &cycles).map_err(fe::TissueError::from)?;
    for (f, _) in &runs {
        let last = &f.last_cycle;
        if last.refill_time_s.is_none() && last.emptied_volume_ml > 0.1 * f.resting_volume_ml {
            warns.push(format!(
                "vein `{}` did not refill to 90 % of its resting volume before cycle {} ended",
                f.name, last.cycle
            ));
        }
    }
    Ok(runs)
}

/// What a reduced-path run hands to its output folder.
struct RunOutputs<'a> {
    network: &'a Network,
    traj: &'a cuffsim_dynamics::Trajectory,
    summary: &'a RunSummary,
    fe_result: Option<&'a fe::FeReduction>,
    tissue_figures: Option<&'a tissue::TissueFigures>,
    venous_return: Option<&'a [(venous::VeinFigures, venous::LineSeries)]>,
    areas_m2: &'a [f64],
}

/// Write a run's folder, all files or none, with its recording: the folder, the recording's
/// warnings and the time spent recording, s.
fn write_run_folder(
    study: &ResolvedStudy,
    out_dir: &Path,
    recording: &Recording,
    o: &RunOutputs,
) -> Result<(PathBuf, Vec<String>, f64), RunError> {
    let io_err = |source| RunError::Io {
        path: out_dir.to_path_buf(),
        source,
    };
    let staging = Staging::new(out_dir).map_err(io_err)?;
    // The recording is logged first and closed last: its encoder thread writes the file while
    // this one writes the others.
    let mut recording_warnings = Vec::new();
    let mut recording_s = 0.0;
    let started = Instant::now();
    let open = recording.open(&study.name, &staging)?;
    if let Some(rec) = &open {
        recording_warnings = rec.warnings.clone();
        recording::log_run(
            rec,
            study,
            o.traj,
            o.summary,
            o.fe_result,
            o.tissue_figures.map(|f| f.vein_series.as_slice()),
            study.veins.as_ref().zip(o.venous_return),
        )?;
    }
    recording_s += started.elapsed().as_secs_f64();
    write_results(&staging, study, Some(o.network), o.traj, o.summary).map_err(io_err)?;
    if let (Some(veins), Some(runs)) = (&study.veins, o.venous_return) {
        venous::write_flow_csv(&staging.path("veins_flow.csv"), veins, runs).map_err(io_err)?;
    }
    if let (Some(r), Some(figures)) = (o.fe_result, o.tissue_figures) {
        let run = tissue::RunFields {
            trajectory: o.traj,
            areas_m2: o.areas_m2,
            figures,
            frame_interval_s: study.frame_interval_s,
        };
        study
            .tissue
            .model()
            .write_outputs(&|f| staging.path(f), r, Some(run))
            .map_err(io_err)?;
    }
    let started = Instant::now();
    if let Some(rec) = open {
        rec.finish()?;
    }
    recording_s += started.elapsed().as_secs_f64();
    let out_dir = staging.commit().map_err(io_err)?;
    Ok((out_dir, recording_warnings, recording_s))
}

/// Mesh an FE tissue and step `bladders` on it (bladder k on footprint k) with the direct
/// coupled stepper.
pub fn simulate_direct(
    fe_t: &resolve::FeTissue,
    bladders: &[cuffsim_dynamics::Bladder],
    air: cuffsim_pneumatics::Air,
    reference: cuffsim_pneumatics::IsoReference,
    settings: &cuffsim_direct::DirectSettings,
) -> Result<cuffsim_direct::DirectRun, RunError> {
    let mesh = fe_t.tet_mesh().map_err(fe::TissueError::Mesh)?;
    let materials = fe_t.materials();
    let problem = cuffsim_direct::DirectProblem {
        mesh: &mesh,
        materials: &materials,
        supports: &fe_t.supports,
        bladders,
        air,
        reference,
        retardation_s: fe_t.retardation_s,
    };
    Ok(cuffsim_direct::simulate_direct(&problem, settings)?)
}

/// The direct coupled stepper on a study's FE tissue: mesh, assemble, step the whole field with
/// the gas, and write `resolved.json`, `timeseries.csv` (the same columns as the reduced path)
/// and `summary.json`. No compliance matrix exists on this path, so the tissue block of the
/// summary, the vein series and the frames are not written.
fn run_direct(
    study: &ResolvedStudy,
    out_dir: &Path,
    recording: &Recording,
) -> Result<RunReport, RunError> {
    let io_err = |source| RunError::Io {
        path: out_dir.to_path_buf(),
        source,
    };
    let Some(fe_t) = study.tissue.fe() else {
        unreachable!("resolution refuses `direct` without an FE tissue")
    };
    let settings = cuffsim_direct::DirectSettings {
        rtol: study.solver.rtol,
        output_interval_s: study.solver.output_interval_s,
        end_time_s: study.solver.end_time_s,
        max_steps: study.solver.max_steps,
        ..cuffsim_direct::DirectSettings::default()
    };
    let started = Instant::now();
    let result = simulate_direct(fe_t, &study.bladders, study.air, study.reference, &settings)?;
    let wall = started.elapsed().as_secs_f64();
    let traj = result.trajectory;
    let figures = summarise(&study.bladders, &traj);
    let summary = RunSummary {
        study: study.name.clone(),
        warnings: warnings(study, &figures),
        tissue: None,
        large_strain: None,
        full_order_tissue: None,
        venous_return: None,
        bladders: figures,
        events: traj.events.clone(),
        run: run_facts(study, &traj, wall, Some(result.stats)),
    };
    let staging = Staging::new(out_dir).map_err(io_err)?;
    write_results(&staging, study, None, &traj, &summary).map_err(io_err)?;
    // No compliance matrix on this path: the recording holds the bladders' series and the
    // summary, not the limb (the FE tissue draws its skin from the reduction).
    let mut recording_warnings = Vec::new();
    let recording_started = Instant::now();
    if let Some(rec) = recording.open(&study.name, &staging)? {
        recording_warnings = rec.warnings.clone();
        recording::log_run(&rec, study, &traj, &summary, None, None, None)?;
        rec.finish()?;
    }
    let recording_s = recording_started.elapsed().as_secs_f64();
    let out_dir = staging.commit().map_err(io_err)?;
    Ok(RunReport {
        out_dir,
        summary,
        recording_warnings,
        recording_s,
        reduction_s: 0.0,
    })
}

/// What `cuffsim compliance` reports.
pub struct ComplianceReport {
    /// Where the files are.
    pub out_dir: PathBuf,
    /// The reduction.
    pub reduction: fe::FeReduction,
}

/// Reduce the FE tissue of a study and write `compliance.csv`, `mesh.json`, `tissue.vtu`,
/// `veins.csv` into `out_dir` (atomically), and the stiffness matrix to `matrix` if given.
pub fn compliance(
    study: &ResolvedStudy,
    out_dir: &Path,
    matrix: Option<&Path>,
) -> Result<ComplianceReport, RunError> {
    let io_err = |source| RunError::Io {
        path: out_dir.to_path_buf(),
        source,
    };
    // The tangent compliance at the undeformed state: the unit reduction every run takes
    // (`Reductions::single`), scaled to the study's modulus, without the bladders' tissue a
    // large-strain law cannot give yet.
    let model = study.tissue.model();
    let reduction = match model.reduction_key() {
        Some(_) => {
            let mut r = model.reduce_at_unit_modulus(matrix.is_some())?;
            r.scale_to_modulus(model.reference_modulus_pa());
            Some(r)
        }
        None => None,
    };
    let Some(reduction) = reduction else {
        return Err(RunError::Tissue(fe::TissueError::Fem(
            cuffsim_fem::FemError::Solver(format!(
                "the study's tissue is {}: its compliance is diag(A / K_s), there is nothing to solve",
                study.tissue.model().name()
            )),
        )));
    };
    let staging = Staging::new(out_dir).map_err(io_err)?;
    output::write_json(&staging.path("resolved.json"), study).map_err(io_err)?;
    // The matrix goes where the user asked, written last so a failure leaves no stray file.
    study
        .tissue
        .model()
        .write_outputs(&|f| staging.path(f), &reduction, None)
        .map_err(io_err)?;
    if let (Some(path), Some(k)) = (matrix, &reduction.compliance.matrix) {
        let tmp = path.with_extension("mtx.partial");
        fe::write_matrix_market(&tmp, k).map_err(io_err)?;
        std::fs::rename(&tmp, path).map_err(io_err)?;
    }
    let out_dir = staging.commit().map_err(io_err)?;
    Ok(ComplianceReport { out_dir, reduction })
}
