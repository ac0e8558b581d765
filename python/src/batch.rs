//! Sweeps and optimisations from Python: the sweep crate's and the optimize crate's own runs,
//! on their own threads with the GIL released, stopped by Ctrl-C after the work under way, and
//! their progress handed to a callback.

use crate::convert;
use crate::errors::{run_error, study_error, study_error_in};
use crate::study::{Study, folder};
use crate::wait::{Watch, wait};
use cuffsim_study::InputError;
use pyo3::prelude::*;
use std::path::PathBuf;

/// The sweep file of `study` over the parameters `paths`, case i taking the i-th value of each
/// column (`mode = "list"`).
fn sweep_document(study: &Study, paths: &[String], columns: Vec<toml::Value>) -> String {
    let parameters: Vec<toml::Value> = paths
        .iter()
        .zip(columns)
        .map(|(path, values)| {
            let mut p = toml::Table::new();
            p.insert("path".into(), path.clone().into());
            p.insert("values".into(), values);
            toml::Value::Table(p)
        })
        .collect();
    let mut head = toml::Table::new();
    head.insert(
        "name".into(),
        format!("{}-sweep", study.resolved().name).into(),
    );
    head.insert("kind".into(), "sweep".into());
    let mut sweep = toml::Table::new();
    sweep.insert("base".into(), "<the study>".into());
    sweep.insert("mode".into(), "list".into());
    sweep.insert("parameters".into(), toml::Value::Array(parameters));
    let mut doc = toml::Table::new();
    doc.insert("study".into(), toml::Value::Table(head));
    doc.insert("sweep".into(), toml::Value::Table(sweep));
    toml::to_string(&doc).expect("a TOML table serialises")
}

/// A sweep error about `sweep.parameters[k]` names the study path of parameter k instead.
fn parameter_error(mut e: InputError, paths: &[String]) -> InputError {
    let at = e
        .key
        .strip_prefix("sweep.parameters[")
        .and_then(|rest| rest.split(']').next())
        .and_then(|k| k.parse::<usize>().ok());
    if let Some(k) = at.filter(|k| (1..=paths.len()).contains(k)) {
        e.key = paths[k - 1].clone();
    }
    e
}

/// Run `study` over the cases of `columns` (one list of values per path in `paths`, values as
/// a study file takes them) on `threads` threads (None: all cores), into `out` (None: a
/// temporary folder, removed). Returns the text of `cases.csv` and the folder kept (None).
#[pyfunction]
#[pyo3(signature = (study, paths, columns, out = None, threads = None, progress = None, recording = false))]
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    py: Python<'_>,
    study: &Study,
    paths: Vec<String>,
    columns: Vec<Bound<'_, PyAny>>,
    out: Option<PathBuf>,
    threads: Option<usize>,
    progress: Option<Bound<'_, PyAny>>,
    recording: bool,
) -> PyResult<(String, Option<String>)> {
    let columns: Vec<toml::Value> = paths
        .iter()
        .zip(&columns)
        .map(|(p, c)| convert::to_toml(c, p))
        .collect::<PyResult<_>>()?;
    let (base_file, base_text) = study.document();
    let sweep_file = base_file.with_file_name(format!("{}-sweep.toml", study.resolved().name));
    let text = sweep_document(study, &paths, columns);
    let prepared = cuffsim_sweep::prepare_text(&sweep_file, &text, Some((base_file, base_text)))
        .map_err(|e| study_error(py, &parameter_error(e, &paths), false))?;
    let total = prepared.cases.len();
    let kept = out.as_ref().map(|o| o.display().to_string());
    let (scratch, out_dir) = folder(out, "sweep")?;
    let (watch, finished, cancel) = Watch::stoppable(progress, total);
    let options = cuffsim_sweep::SweepOptions {
        threads,
        quiet: true,
        cancel,
        finished: Some(finished),
        recording: crate::run::recording(recording),
        ..cuffsim_sweep::SweepOptions::default()
    };
    let outcome = wait(py, watch, move || {
        let report = cuffsim_sweep::run(&prepared, &out_dir, &options);
        let cases = report.and_then(|r| {
            std::fs::read_to_string(r.out_dir.join("cases.csv")).map_err(|source| {
                cuffsim_sweep::SweepError::Io {
                    path: r.out_dir.join("cases.csv"),
                    source,
                }
            })
        });
        drop(scratch);
        cases
    })?;
    match outcome {
        Ok(cases) => Ok((cases, kept)),
        Err(e) if e.is_input() => Err(study_error_in(py, &sweep_file, "", e.to_string())),
        Err(e) => Err(run_error(py, e.to_string())),
    }
}

/// Run the optimisation or calibration study `path` into `out` (None: a temporary folder,
/// removed). Returns the texts of `summary.json`, `history.csv` and the optimised study, the
/// file that study stands for, and the folder kept (None).
#[pyfunction]
#[pyo3(signature = (path, out = None, threads = None, progress = None, recording = false))]
pub fn optimise(
    py: Python<'_>,
    path: PathBuf,
    out: Option<PathBuf>,
    threads: Option<usize>,
    progress: Option<Bound<'_, PyAny>>,
    recording: bool,
) -> PyResult<(String, String, String, String, Option<String>)> {
    let problem = cuffsim_optimize::prepare(&path).map_err(|e| study_error(py, &e, true))?;
    let kept = out.as_ref().map(|o| o.display().to_string());
    let (scratch, out_dir) = folder(out, "optimise")?;
    let (watch, iteration, cancel) = Watch::stoppable(progress, problem.settings.max_iterations);
    let options = cuffsim_optimize::OptimizeOptions {
        threads,
        quiet: true,
        recording: crate::run::recording(recording),
        cancel: Some(cancel),
        iteration: Some(iteration),
    };
    let outcome = wait(py, watch, move || {
        let report = cuffsim_optimize::run(&problem, &out_dir, &options)?;
        let read = |name: &str| {
            std::fs::read_to_string(report.out_dir.join(name)).map_err(|e| {
                cuffsim_optimize::OptimizeError::Evaluator(format!("cannot read {name}: {e}"))
            })
        };
        let name = match problem.kind {
            cuffsim_optimize::Kind::Optimize => "optimized.toml",
            cuffsim_optimize::Kind::Calibrate => "calibrated.toml",
        };
        let summary = read("summary.json")?;
        let history = read("history.csv")?;
        let mut optimum = read(name)?;
        let mut optimum_file = report.out_dir.join(name);
        if scratch.is_some() {
            // The folder goes: the study's file paths from beside the optimisation file.
            let beside = problem.file.with_file_name(name);
            let mut doc: toml::Table = optimum
                .parse()
                .map_err(|e| cuffsim_optimize::OptimizeError::Evaluator(format!("{name}: {e}")))?;
            cuffsim_study::files::rebase_file_paths(&mut doc, &optimum_file, &beside);
            optimum = toml::to_string(&doc).expect("a TOML table serialises");
            optimum_file = beside;
        }
        drop(scratch);
        Ok::<_, cuffsim_optimize::OptimizeError>((
            summary,
            history,
            optimum,
            optimum_file.display().to_string(),
        ))
    })?;
    match outcome {
        Ok((s, h, o, f)) => Ok((s, h, o, f, kept)),
        Err(e) if e.is_input() => Err(study_error_in(py, &path, "", e.to_string())),
        Err(e) => Err(run_error(py, e.to_string())),
    }
}
