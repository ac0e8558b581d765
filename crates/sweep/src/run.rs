//! Preparing a sweep (every case resolved before any runs), running it in parallel, and the
//! output folder: `sweep.json`, `cases/<id>.json` (and `<id>.toml`, the case as a runnable
//! study), `cases.csv`, `plots/`.

use crate::records::{CaseResult, Manifest};
use crate::spec::{self, Mode, Parameter, SweepFile, Value};
use cuffsim_dynamics::summarise;
use cuffsim_study::document::set_path;
use cuffsim_study::error::Source;
use cuffsim_study::schema::{Stepper, StudyKind};
use cuffsim_study::{Assets, InputError, ResolvedStudy, resolve_str_with};
use cuffsim_tissue::reductions::Reductions;
use rayon::prelude::*;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// One case, resolved.
pub struct Case {
    /// Case number, 1-based.
    pub id: usize,
    /// The value of each parameter.
    pub values: Vec<Value>,
    /// The case as a study file.
    pub document: String,
    /// The case resolved.
    pub study: ResolvedStudy,
    /// Content hash of the resolved case (16 hex digits).
    pub hash: String,
}

/// A sweep ready to run.
pub struct Prepared {
    /// Study name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// How the cases were formed.
    pub mode: Mode,
    /// The parameters.
    pub parameters: Vec<Parameter>,
    /// Every case.
    pub cases: Vec<Case>,
    /// Metrics to plot.
    pub plot: Vec<String>,
    /// Hash of the whole sweep (parameters and every case).
    pub sweep_hash: String,
    /// The base study file: the cases' file paths are relative to its folder.
    pub base_file: std::path::PathBuf,
}

fn sha16(text: &str) -> String {
    let d = Sha256::digest(text.as_bytes());
    d.iter().take(8).map(|b| format!("{b:02x}")).collect()
}

/// The content hash of a resolved case: everything that determines its results (the file it
/// came from does not).
pub fn case_hash(study: &ResolvedStudy) -> String {
    let mut v = serde_json::to_value(study).expect("a resolved study serialises");
    if let Some(o) = v.as_object_mut() {
        o.remove("source_file");
    }
    sha16(&v.to_string())
}

/// Resolve a case's document (for keys not set in place), naming the parameter an error is
/// about at its place in the sweep file.
fn resolve_case(
    src: &Source,
    case_file: &Path,
    document: &str,
    parameters: &[spec::Parameter],
    vals: &[spec::Value],
    id: usize,
    assets: &Assets,
) -> Result<ResolvedStudy, InputError> {
    resolve_str_with(case_file, document, assets).map_err(|e| {
        // Name the parameter the error is about, at its place in the sweep file.
        let at = parameters
            .iter()
            .position(|p| {
                let plain: String = p.path.split('[').next().unwrap_or("").to_string();
                e.key == p.path || e.key.starts_with(&plain) || p.path.starts_with(&e.key)
            })
            .unwrap_or(0);
        let p = &parameters[at];
        let setting: Vec<String> = parameters
            .iter()
            .zip(vals)
            .map(|(p, v)| format!("{} = {}", p.path, v.toml))
            .collect();
        let unknown = e.message.contains("unknown field");
        let (span, key, what) = if unknown {
            (
                p.path_span.clone(),
                format!("sweep.parameters[{}].path", at + 1),
                format!("`{}` is not a key of the study: {}", p.path, e.message),
            )
        } else {
            (
                p.values_span.clone(),
                format!("sweep.parameters[{}]", at + 1),
                format!(
                    "case {id} ({}) is not a valid study: key `{}`: {}",
                    setting.join(", "),
                    e.key,
                    e.message
                ),
            )
        };
        src.error_at(span, &key, what)
    })
}

/// Read a sweep file, and resolve every case (all input errors surface here, before any case
/// runs).
pub fn prepare(path: &Path) -> Result<Prepared, InputError> {
    let text = cuffsim_study::error::read_study_text(path)?;
    prepare_text(path, &text, None)
}

/// [`prepare`] of a sweep file's `text` (errors name `path`), with its base study given as
/// (file, text) rather than read from `sweep.base` (a study held in memory, the Python
/// package's), when `base` is given.
pub fn prepare_text(
    path: &Path,
    text: &str,
    base: Option<(PathBuf, String)>,
) -> Result<Prepared, InputError> {
    let src = Source::new(path, text.to_string());
    let file: SweepFile = toml::from_str(text).map_err(|e| src.from_toml(&e))?;
    match &file.study.kind {
        Some(k) if *k.get_ref() == StudyKind::Sweep => {}
        Some(k) => return Err(src.error_at(k.span(), "study.kind", "expected \"sweep\"")),
        None => return Err(src.error("study.kind", "expected \"sweep\"")),
    }
    let (mode, parameters) = spec::parameters(&src, &file)?;
    let values = spec::cases(&src, &file, mode, &parameters)?;
    // The base study, itself a valid study.
    let (base_path, base_text) = match base {
        Some(given) => given,
        None => src.read_base(&file.sweep.base, "sweep.base")?,
    };
    // Every case reads the base study's geometry files from one copy.
    let assets = Assets::default();
    let mut base_study = resolve_str_with(&base_path, &base_text, &assets)?;
    let mut base: toml::Table = base_text
        .parse()
        .map_err(|e: toml::de::Error| Source::new(&base_path, base_text.clone()).from_toml(&e))?;
    if let Some(set) = &file.sweep.set {
        let n = base_study.bladders.len();
        base_study = cuffsim_study::document::apply_set(
            &src,
            set,
            "sweep.set",
            &base_path,
            &mut base,
            n,
            &assets,
        )?;
    }
    check_plot(&src, &file, &base_study)?;
    if base_study.stepper == Stepper::Direct {
        return Err(src.error_at(
            file.sweep.base.span(),
            "sweep.base",
            "the base study uses the direct stepper; sweeps run the reduced one",
        ));
    }
    let n = base_study.bladders.len();
    let name = file.study.name.get_ref().clone();
    let mut cases = Vec::with_capacity(values.len());
    for (i, vals) in values.into_iter().enumerate() {
        let id = i + 1;
        let mut doc = base.clone();
        if let Some(study) = doc.get_mut("study").and_then(|s| s.as_table_mut()) {
            study.insert("name".into(), format!("{name}-case-{id}").into());
        }
        for (k, (p, v)) in parameters.iter().zip(&vals).enumerate() {
            set_path(&mut doc, &p.path, v.toml.clone(), n).map_err(|e| {
                src.error_at(
                    p.path_span.clone(),
                    &format!("sweep.parameters[{}].path", k + 1),
                    e,
                )
            })?;
        }
        let document = toml::to_string(&doc).expect("a TOML table serialises");
        let case_file = base_path.with_file_name(format!("{name}-case-{id}.toml"));
        // The base study with the case's values set in place: the same bits as resolving the
        // case's document, which is done only for keys that are not set in place.
        let mut in_place = base_study.clone();
        let set = in_place
            .set_name_in_place(&format!("{name}-case-{id}"))
            .is_ok()
            && in_place
                .set_all_in_place(
                    parameters
                        .iter()
                        .zip(&vals)
                        .map(|(p, v)| (p.path.as_str(), &v.toml)),
                )
                .is_ok();
        let study = if set {
            in_place.source_file = case_file.display().to_string();
            in_place
        } else {
            resolve_case(&src, &case_file, &document, &parameters, &vals, id, &assets)?
        };
        let hash = case_hash(&study);
        cases.push(Case {
            id,
            values: vals,
            document,
            study,
            hash,
        });
    }
    let sweep_hash = sha16(
        &cases
            .iter()
            .map(|c| c.hash.as_str())
            .chain(parameters.iter().map(|p| p.path.as_str()))
            .collect::<Vec<_>>()
            .join(","),
    );
    let plot = file
        .sweep
        .plot
        .as_ref()
        .map_or_else(|| vec!["peak_pc_mmhg".to_string()], |p| p.get_ref().clone());
    Ok(Prepared {
        name,
        description: file.study.description.clone().unwrap_or_default(),
        mode,
        parameters,
        cases,
        plot,
        sweep_hash,
        base_file: base_path,
    })
}

/// Every plotted metric is a bladder figure, or, of a base study with `[veins]`, a vein
/// figure or a clinical figure of its network.
fn check_plot(src: &Source, file: &SweepFile, base: &ResolvedStudy) -> Result<(), InputError> {
    let Some(plot) = &file.sweep.plot else {
        return Ok(());
    };
    let mut known: Vec<&str> = cuffsim_dynamics::BladderFigures::METRIC_NAMES.to_vec();
    if base.veins.is_some() {
        known.extend(cuffsim_tissue::venous::VeinFigures::FIGURE_NAMES);
        let clinical = cuffsim_tissue::venous::ClinicalFigures::FIGURE_NAMES;
        known.extend(
            clinical
                .iter()
                .filter(|c| !known.contains(c))
                .collect::<Vec<_>>(),
        );
    }
    for name in plot.get_ref() {
        if known.contains(&name.as_str()) {
            continue;
        }
        return Err(src.error_at(
            plot.span(),
            "sweep.plot",
            format!(
                "`{name}` is not a figure of this sweep's cases; expected one of {}",
                known.join(", ")
            ),
        ));
    }
    Ok(())
}

/// How to run a sweep.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions {
    /// Case threads (None: all cores).
    pub threads: Option<usize>,
    /// No progress bar.
    pub quiet: bool,
    /// Keep the finished cases of an earlier run of the same sweep.
    pub resume: bool,
    /// Run only cases with `(id - 1) % n == i`: `(i, n)`, 0 <= i < n.
    pub shard: Option<(usize, usize)>,
    /// Write each case's timeseries.csv.
    pub timeseries: bool,
    /// Set to stop after the cases under way (Ctrl-C).
    pub cancel: Arc<AtomicBool>,
    /// Counts the cases as they finish (a caller's own progress display; None: none).
    pub finished: Option<Arc<AtomicUsize>>,
    /// Where the sweep's Rerun recording goes (every case's parameters and metrics on a `case`
    /// timeline).
    pub recording: cuffsim_study::Recording,
}

/// A failed sweep.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A folder does not hold this sweep, or shards do not match.
    #[error("{0}")]
    Mismatch(String),
    /// A case's tissue could not be reduced.
    #[error("case {case}: {source}")]
    Tissue {
        /// Case number.
        case: usize,
        /// Why.
        source: cuffsim_tissue::TissueError,
    },
    /// A case failed.
    #[error("case {case}: {message}")]
    Case {
        /// Case number.
        case: usize,
        /// What went wrong.
        message: String,
    },
    /// Stopped by the user; finished cases kept.
    #[error(
        "interrupted: {done} of {total} cases are done and kept in {folder}; run again with --resume to finish"
    )]
    Interrupted {
        /// Finished cases.
        done: usize,
        /// Cases of this run's share.
        total: usize,
        /// Where they are.
        folder: PathBuf,
    },
    /// Writing failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

impl SweepError {
    /// Whether the study's input is at fault (a folder or shard that does not match, a case's
    /// tissue that cannot be meshed) rather than the run: the command line's exit code 2
    /// against 1.
    pub fn is_input(&self) -> bool {
        match self {
            SweepError::Mismatch(_) => true,
            SweepError::Tissue { source, .. } => source.is_input(),
            _ => false,
        }
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Write a file atomically: a reader (or a later resume) sees the whole file or none.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// What a finished sweep reports.
#[derive(Debug, Clone)]
pub struct Report {
    /// The output folder.
    pub out_dir: PathBuf,
    /// The manifest written.
    pub manifest: Manifest,
    /// Wall time, s.
    pub wall_s: f64,
}

/// The folder a run works in until it completes.
pub fn work_dir(out_dir: &Path) -> PathBuf {
    let mut name = out_dir.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    out_dir.with_file_name(name)
}

fn read_manifest(dir: &Path) -> Option<Manifest> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).ok()?).ok()
}

/// The finished cases in a folder (records whose JSON parses), by case number.
pub fn read_records(dir: &Path) -> BTreeMap<usize, CaseResult> {
    let mut out = BTreeMap::new();
    if let Ok(entries) = std::fs::read_dir(dir.join("cases")) {
        for e in entries.flatten() {
            let p = e.path();
            if p.extension().and_then(|x| x.to_str()) == Some("json")
                && let Ok(text) = std::fs::read_to_string(&p)
                && let Ok(r) = serde_json::from_str::<CaseResult>(&text)
            {
                out.insert(r.case, r);
            }
        }
    }
    out
}

/// The sweep's recording: one recording with a `case` timeline, each parameter and each metric
/// one line over the cases (NaN where a case failed). One recording, not one per case: the
/// viewer then plots every metric against the case number and scrubs through them together,
/// where a thousand per-case recordings would each have to be opened.
fn record(
    work: &Path,
    manifest: &Manifest,
    records: &BTreeMap<usize, CaseResult>,
    recording: &cuffsim_study::Recording,
) -> Result<(), SweepError> {
    let fail = |e: cuffsim_record::RecordError| SweepError::Io {
        path: work.join("recording.rrd"),
        source: std::io::Error::other(e.to_string()),
    };
    let file = recording.file.then(|| work.join("recording.rrd"));
    let Some(rec) =
        cuffsim_record::Recorder::open(&manifest.study, file.as_deref(), &recording.viewer)
            .map_err(fail)?
    else {
        return Ok(());
    };
    for w in &rec.warnings {
        eprintln!("warning: {w}");
    }
    let ids: Vec<i64> = records.keys().map(|&k| k as i64).collect();
    let mut names: Vec<String> = Vec::new();
    for r in records.values() {
        for (m, _) in &r.metrics {
            if !names.contains(m) {
                names.push(m.clone());
            }
        }
    }
    let mut columns: Vec<(String, Vec<f64>)> = manifest
        .parameters
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (
                cuffsim_record::paths::case_parameter(p),
                records
                    .values()
                    .map(|r| r.parameters.get(i).copied().unwrap_or(f64::NAN))
                    .collect(),
            )
        })
        .collect();
    for m in &names {
        columns.push((
            cuffsim_record::paths::case_metric(m),
            records
                .values()
                .map(|r| {
                    r.metrics
                        .iter()
                        .find(|(n, _)| n == m)
                        .map_or(f64::NAN, |(_, v)| *v)
                })
                .collect(),
        ));
    }
    let (legend, figures) = figure_plots(&columns);
    rec.send_layout(&cuffsim_record::blueprint::sweep(&figures))
        .map_err(fail)?;
    let lines: Vec<cuffsim_record::series::Line> = columns
        .iter()
        .zip(legend)
        .map(
            |((path, values), (name, colour))| cuffsim_record::series::Line {
                path: path.clone(),
                name,
                colour,
                values,
            },
        )
        .collect();
    cuffsim_record::series::log_lines(
        &rec.rec,
        cuffsim_record::series::Index::Sequence(cuffsim_record::paths::CASE, &ids),
        &lines,
    )
    .map_err(fail)?;
    rec.finish().map_err(fail)
}

/// Bladder k and figure f of a metric named `b<k>_<f>`.
fn bladder_figure(metric: &str) -> Option<(usize, &str)> {
    let (head, figure) = metric.strip_prefix('b')?.split_once('_')?;
    Some((head.parse().ok()?, figure))
}

/// The sweep's plots: one per figure with every bladder's line on it (bladder k named and
/// coloured alike on every plot), and each line's legend name and colour; a parameter is named
/// by its path (the parameters get a plot of their own in the layout).
fn figure_plots(
    columns: &[(String, Vec<f64>)],
) -> (
    Vec<(String, [u8; 4])>,
    Vec<cuffsim_record::blueprint::EntitiesPlot>,
) {
    let prefix = format!("{}/", cuffsim_record::paths::CASE_METRICS);
    let metric = |path: &str| path.strip_prefix(prefix.as_str()).map(str::to_string);
    let bladders = columns
        .iter()
        .filter_map(|(p, _)| bladder_figure(&metric(p)?).map(|(k, _)| k))
        .max()
        .unwrap_or(1);
    let mut plots = Vec::new();
    let legend = columns
        .iter()
        .enumerate()
        .map(|(i, (path, _))| {
            let own = cuffsim_record::colour::line(i, columns.len());
            let Some(m) = metric(path) else {
                let last = path.rsplit('/').next().unwrap_or(path);
                return (last.to_string(), own);
            };
            let (title, name, colour) = match bladder_figure(&m) {
                Some((k, figure)) => (
                    figure.to_string(),
                    cuffsim_record::paths::bladder_name(k),
                    cuffsim_record::colour::line(k.saturating_sub(1), bladders),
                ),
                None => (m.clone(), m.clone(), own),
            };
            cuffsim_record::blueprint::EntitiesPlot::gather(&mut plots, title, path.clone());
            (name, colour)
        })
        .collect();
    (legend, plots)
}

/// The figures of one case's bladders, as named metrics.
fn metrics(figures: &[cuffsim_dynamics::BladderFigures]) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for f in figures {
        let v = serde_json::to_value(f).expect("serialises");
        if let Some(o) = v.as_object() {
            for (name, x) in o {
                if name == "bladder" {
                    continue;
                }
                if let Some(x) = x.as_f64() {
                    out.push((format!("b{}_{name}", f.bladder), x));
                }
            }
        }
    }
    out
}

fn run_case(
    case: &Case,
    reductions: &Reductions,
    timeseries: Option<&Path>,
) -> Result<CaseResult, SweepError> {
    let failed = |error: String| CaseResult {
        case: case.id,
        hash: case.hash.clone(),
        parameters: case.values.iter().map(|v| v.si).collect(),
        metrics: Vec::new(),
        error: Some(error),
    };
    // A refill-timed case's cycle is its probe's, as `cuffsim run` times it.
    let timed = match case.study.refill_timed {
        Some(sensor) => match cuffsim_study::run::refill::timed_on(&case.study, sensor, reductions)
        {
            Ok((timed, _)) => Some(timed),
            Err(e) => return Ok(failed(e.to_string())),
        },
        None => None,
    };
    let study = timed.as_ref().unwrap_or(&case.study);
    let cycle = reductions.cycle(study).ok_or_else(|| SweepError::Case {
        case: case.id,
        message: "no tissue reduction".into(),
    })?;
    let traj = match cycle {
        Ok(t) => t,
        Err(e) => {
            let why = cuffsim_tissue::large_strain::shared::failure_message(&e);
            return Ok(failed(why));
        }
    };
    if let Some(path) = timeseries {
        cuffsim_study::output::write_timeseries(path, &traj).map_err(io(path))?;
    }
    let mut figures = metrics(&summarise(&study.bladders, &traj));
    let mut error = None;
    match venous_metrics(study, reductions, &traj) {
        Ok(v) => figures.extend(v),
        Err(e) => error = Some(e),
    }
    Ok(CaseResult {
        case: case.id,
        hash: case.hash.clone(),
        parameters: case.values.iter().map(|v| v.si).collect(),
        metrics: if error.is_some() { Vec::new() } else { figures },
        error,
    })
}

/// The venous figures of a case whose study has `[veins]`, as metrics `<line>.<figure>` (the
/// figures of summary.json's `venous_return` in their units) and `clinical.<figure>` (its
/// `venous_clinical`); a refill time the run did not reach is NaN, an empty cell. Empty
/// without veins; Err: why the vein flow failed.
fn venous_metrics(
    study: &ResolvedStudy,
    reductions: &Reductions,
    traj: &cuffsim_dynamics::Trajectory,
) -> Result<Vec<(String, f64)>, String> {
    let Some(runs) = cuffsim_study::venous::on_prepared(reductions, study, traj) else {
        return Ok(Vec::new());
    };
    let runs = runs.map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    for (f, _) in &runs.lines {
        out.extend(
            f.physical_figures()
                .map(|(name, v)| (format!("{}.{name}", f.name), v)),
        );
    }
    let clinical = cuffsim_study::veins_network::NETWORK_FIGURES;
    out.extend((runs.clinical.figures()).map(|(name, v)| (format!("{clinical}.{name}"), v)));
    Ok(out)
}

/// A case's study text as `cases/<id>.toml` holds it: its file paths (mesh, surface) rewritten
/// relative to that file, so that it runs from where it is written.
fn runnable_case_file(document: &str, base_file: &Path, case_file: &Path) -> String {
    let mut doc: toml::Table = document.parse().expect("a case document is valid TOML");
    cuffsim_study::files::rebase_file_paths(&mut doc, base_file, case_file);
    toml::to_string(&doc).expect("a TOML table serialises")
}

/// The working folder of a run into `out_dir`: fresh, or resumed from an interrupted or
/// finished run of the same sweep.
fn open_work_dir(
    prepared: &Prepared,
    out_dir: &Path,
    options: &SweepOptions,
) -> Result<PathBuf, SweepError> {
    let work = work_dir(out_dir);
    if options.resume {
        if !work.exists() && out_dir.exists() {
            std::fs::rename(out_dir, &work).map_err(io(out_dir))?;
        }
        if let Some(m) = read_manifest(&work)
            && m.sweep_hash != prepared.sweep_hash
        {
            return Err(SweepError::Mismatch(format!(
                "{} holds a different sweep (hash {}, this one {}): remove it or choose another --out",
                work.display(),
                m.sweep_hash,
                prepared.sweep_hash
            )));
        }
    } else if work.exists() {
        std::fs::remove_dir_all(&work).map_err(io(&work))?;
    }
    std::fs::create_dir_all(work.join("cases")).map_err(io(&work))?;
    Ok(work)
}

/// The manifest of a run that starts with `done` of its cases already done.
fn initial_manifest(prepared: &Prepared, options: &SweepOptions, done: usize) -> Manifest {
    Manifest {
        study: prepared.name.clone(),
        sweep_hash: prepared.sweep_hash.clone(),
        total_cases: prepared.cases.len(),
        parameters: prepared.parameters.iter().map(|p| p.path.clone()).collect(),
        parameter_units: prepared
            .parameters
            .iter()
            .map(|p| {
                p.values
                    .first()
                    .map_or_else(|| unit_of_range(p), |v| v.si_unit.to_string())
            })
            .collect(),
        parameter_written_units: prepared.parameters.iter().map(written_unit).collect(),
        parameter_choices: (prepared.parameters.iter())
            .map(|p| p.values.iter().filter_map(|v| v.choice.clone()).collect())
            .collect(),
        mode: prepared.mode,
        plot: prepared.plot.clone(),
        shard: options.shard.map(|(i, n)| [i, n]),
        cases_done: done,
        cases_run: 0,
        factorisations: 0,
        complete: false,
        cases_failed: 0,
        factorisation_s: 0.0,
        cases_s: 0.0,
        large_strain: Vec::new(),
    }
}

/// One FE factorisation at unit E per distinct tissue of the cases to run, and one reduced
/// model per distinct large-strain tissue at unit E, noted in the manifest.
fn prepare_tissues(
    prepared: &Prepared,
    todo: &[&Case],
    manifest: &mut Manifest,
) -> Result<Reductions, SweepError> {
    let t_fact = Instant::now();
    let mut reductions = Reductions::new();
    let large_strain = |c: &Case| c.study.tissue.large_strain().is_some();
    // A large-strain model's range is the widest of every case of the sweep, so that each
    // shard, and a resumed run, trains the same model as the whole sweep at once.
    let for_models: Vec<&Case> = if todo.iter().any(|c| large_strain(c)) {
        let running: std::collections::BTreeSet<usize> = todo.iter().map(|c| c.id).collect();
        (prepared.cases.iter())
            .filter(|c| large_strain(c) && !running.contains(&c.id))
            .collect()
    } else {
        Vec::new()
    };
    for c in todo.iter().chain(&for_models) {
        reductions
            .prepare(&c.study)
            .map_err(|source| SweepError::Tissue { case: c.id, source })?;
    }
    if let Err(source) = reductions.build_large_strain() {
        let case = prepared
            .cases
            .iter()
            .find(|c| large_strain(c))
            .map_or(0, |c| c.id);
        return Err(SweepError::Tissue { case, source });
    }
    manifest.large_strain = (reductions.large_strain_summaries().into_iter())
        .map(|s| serde_json::to_value(s).expect("serialises"))
        .collect();
    manifest.factorisations = reductions.len();
    manifest.factorisation_s = t_fact.elapsed().as_secs_f64();
    Ok(reductions)
}

/// The progress bar of the cases (hidden when quiet).
fn cases_bar(cases: usize, quiet: bool) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(cases as u64);
    b.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} cases  {per_sec}  ETA {eta}  {msg}",
        )
        .expect("a valid template"),
    );
    b
}

/// Run the cases `todo` in parallel on `pool`, each finished case one atomic file in
/// `work/cases`; stops early (without error) when the run is cancelled. Returns how many ran.
fn run_cases(
    pool: &rayon::ThreadPool,
    prepared: &Prepared,
    todo: &[&Case],
    (work, reductions): (&Path, &Reductions),
    options: &SweepOptions,
) -> (usize, Result<(), SweepError>) {
    let bar = cases_bar(todo.len(), options.quiet);
    let ran = AtomicUsize::new(0);
    let result: Result<(), SweepError> = pool.install(|| {
        todo.par_iter().try_for_each(|c| {
            if options.cancel.load(Ordering::Relaxed) {
                return Ok(());
            }

            let ts = options
                .timeseries
                .then(|| work.join("cases").join(format!("{}-timeseries.csv", c.id)));
            let record = run_case(c, reductions, ts.as_deref())?;
            let dir = work.join("cases");
            // The case file is for people (resume reads only the records): a plain write.
            let toml_path = dir.join(format!("{}.toml", c.id));
            let text = runnable_case_file(&c.document, &prepared.base_file, &toml_path);
            std::fs::write(&toml_path, text.as_bytes()).map_err(io(&toml_path))?;
            let json = serde_json::to_string(&record).expect("serialises");
            write_atomic(&dir.join(format!("{}.json", c.id)), json.as_bytes())?;
            ran.fetch_add(1, Ordering::Relaxed);
            if let Some(finished) = &options.finished {
                finished.fetch_add(1, Ordering::Relaxed);
            }
            bar.inc(1);
            Ok(())
        })
    });
    bar.finish_and_clear();
    (ran.load(Ordering::Relaxed), result)
}

/// Run a prepared sweep into `out_dir` (through `<out_dir>.partial` until complete).
pub fn run(
    prepared: &Prepared,
    out_dir: &Path,
    options: &SweepOptions,
) -> Result<Report, SweepError> {
    let started = Instant::now();
    // 1. The working folder and the cases left to run in it.
    let work = open_work_dir(prepared, out_dir, options)?;
    let mine: Vec<&Case> = prepared
        .cases
        .iter()
        .filter(|c| options.shard.is_none_or(|(i, n)| (c.id - 1) % n == i))
        .collect();
    let done = read_records(&work);
    let todo: Vec<&Case> = mine
        .iter()
        .copied()
        .filter(|c| done.get(&c.id).is_none_or(|r| r.hash != c.hash))
        .collect();
    let mut manifest = initial_manifest(prepared, options, mine.len() - todo.len());
    write_manifest(&work, &manifest)?;
    // 2. The tissues' reductions.
    let reductions = prepare_tissues(prepared, &todo, &mut manifest)?;
    // 3. The cases, in parallel; each finished case is one atomic file.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.threads.unwrap_or(0))
        .build()
        .map_err(|e| SweepError::Mismatch(format!("cannot start the case threads: {e}")))?;
    let t_cases = Instant::now();
    let (ran, result) = run_cases(&pool, prepared, &todo, (&work, &reductions), options);
    manifest.cases_s = t_cases.elapsed().as_secs_f64();
    manifest.cases_run = ran;
    let records = read_records(&work);
    manifest.cases_done = mine
        .iter()
        .filter(|c| records.get(&c.id).is_some_and(|r| r.hash == c.hash))
        .count();
    manifest.complete = manifest.cases_done == mine.len();
    manifest.cases_failed = records.values().filter(|r| r.error.is_some()).count();
    // 4. cases.csv of what is done (also after a failure or an interruption), and plots.
    write_cases_csv(&work, &manifest, &records)?;
    write_manifest(&work, &manifest)?;
    result?;
    if !manifest.complete {
        return Err(SweepError::Interrupted {
            done: manifest.cases_done,
            total: mine.len(),
            folder: work,
        });
    }
    publish(&work, out_dir, &manifest, &records, &options.recording)?;
    Ok(Report {
        out_dir: out_dir.to_path_buf(),
        manifest,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Draw the plots of a finished working folder and put it in place of `out_dir` (a sweep
/// run and a merge end the same way).
fn publish(
    work: &Path,
    out_dir: &Path,
    manifest: &Manifest,
    records: &BTreeMap<usize, CaseResult>,
    recording: &cuffsim_study::Recording,
) -> Result<(), SweepError> {
    crate::plot::write_plots(work, manifest, records).map_err(|e| SweepError::Io {
        path: work.join("plots"),
        source: std::io::Error::other(e),
    })?;
    record(work, manifest, records, recording)?;
    if out_dir.exists() {
        std::fs::remove_dir_all(out_dir).map_err(io(out_dir))?;
    }
    std::fs::rename(work, out_dir).map_err(io(out_dir))
}

/// The unit `p`'s first value (or its range) is written in; empty for a bare number or a
/// choice.
fn written_unit(p: &Parameter) -> String {
    match (p.values.first(), &p.range) {
        (Some(v), _) if v.choice.is_none() => crate::spec::number_unit(&v.toml)
            .map(|(_, unit)| unit)
            .unwrap_or_default(),
        (None, Some((_, _, unit))) => unit.clone(),
        _ => String::new(),
    }
}

fn unit_of_range(p: &Parameter) -> String {
    p.range
        .as_ref()
        .and_then(|(a, _, u)| {
            cuffsim_study::units::to_si_any(&format!("{a} {u}"))
                .ok()
                .map(|(_, si)| si.to_string())
        })
        .unwrap_or_default()
}

fn write_manifest(dir: &Path, m: &Manifest) -> Result<(), SweepError> {
    let json = serde_json::to_string_pretty(m).expect("serialises");
    write_atomic(&dir.join("sweep.json"), json.as_bytes())
}

/// `cases.csv`: one row per finished case in case order; the parameters in SI, then every
/// bladder's figures. Numbers are written in Rust's shortest round-trip form, so a row read
/// back gives the very numbers computed.
pub fn write_cases_csv(
    dir: &Path,
    manifest: &Manifest,
    records: &BTreeMap<usize, CaseResult>,
) -> Result<(), SweepError> {
    let mut out = String::from("case,hash");
    for p in &manifest.parameters {
        out.push(',');
        out.push_str(p);
    }
    let names: Vec<&str> = records
        .values()
        .find(|r| r.error.is_none())
        .map(|r| r.metrics.iter().map(|(n, _)| n.as_str()).collect())
        .unwrap_or_default();
    for name in &names {
        out.push(',');
        out.push_str(name);
    }
    out.push_str(",error\n");
    for r in records.values() {
        out.push_str(&format!("{},{}", r.case, r.hash));
        for (i, v) in r.parameters.iter().enumerate() {
            out.push_str(&format!(",{}", manifest.parameter_text(i, *v)));
        }
        if r.error.is_none() {
            for (_, v) in &r.metrics {
                // A figure a case does not have (no complete cycle, say) is an empty cell.
                if v.is_finite() {
                    out.push_str(&format!(",{v}"));
                } else {
                    out.push(',');
                }
            }
            out.push_str(",\n");
        } else {
            out.push_str(&",".repeat(names.len()));
            // One line, no separators: the message is the last column.
            let msg = r.error.as_deref().unwrap_or("").replace([',', '\n'], ";");
            out.push_str(&format!(",{msg}\n"));
        }
    }
    write_atomic(&dir.join("cases.csv"), out.as_bytes())
}

/// `cuffsim merge`: join the folders of a sharded sweep into `out_dir`, refusing folders of
/// different sweeps; the result is the folder an unsharded run writes.
pub fn merge(dirs: &[PathBuf], out_dir: &Path) -> Result<Report, SweepError> {
    let started = Instant::now();
    let mut manifests = Vec::new();
    for d in dirs {
        let m = read_manifest(d).ok_or_else(|| {
            SweepError::Mismatch(format!(
                "{} holds no sweep.json: not a sweep output folder",
                d.display()
            ))
        })?;
        if !m.complete {
            return Err(SweepError::Mismatch(format!(
                "{} is not complete ({} cases done): finish it with --resume first",
                d.display(),
                m.cases_done
            )));
        }
        manifests.push(m);
    }
    let Some(first) = manifests.first().cloned() else {
        return Err(SweepError::Mismatch("no folders to merge".into()));
    };
    for (d, m) in dirs.iter().zip(&manifests) {
        if m.sweep_hash != first.sweep_hash || m.parameters != first.parameters {
            return Err(SweepError::Mismatch(format!(
                "{} holds sweep {} (`{}`), {} holds {} (`{}`): shards of different studies",
                dirs[0].display(),
                first.sweep_hash,
                first.study,
                d.display(),
                m.sweep_hash,
                m.study
            )));
        }
    }
    let work = work_dir(out_dir);
    if work.exists() {
        std::fs::remove_dir_all(&work).map_err(io(&work))?;
    }
    std::fs::create_dir_all(work.join("cases")).map_err(io(&work))?;
    let mut records = BTreeMap::new();
    for d in dirs {
        for e in std::fs::read_dir(d.join("cases")).map_err(io(d))?.flatten() {
            let p = e.path();
            if p.extension().and_then(|x| x.to_str()) != Some("tmp") {
                std::fs::copy(&p, work.join("cases").join(e.file_name())).map_err(io(&p))?;
            }
        }
        for (k, r) in read_records(d) {
            if let Some(old) = records.insert(k, r.clone())
                && old != r
            {
                return Err(SweepError::Mismatch(format!(
                    "case {k} differs between the shards"
                )));
            }
        }
    }
    let manifest = Manifest {
        shard: None,
        cases_done: records.len(),
        cases_run: 0,
        factorisations: manifests.iter().map(|m| m.factorisations).sum(),
        complete: records.len() == first.total_cases,
        cases_failed: records.values().filter(|r| r.error.is_some()).count(),
        ..first
    };
    write_cases_csv(&work, &manifest, &records)?;
    write_manifest(&work, &manifest)?;
    publish(
        &work,
        out_dir,
        &manifest,
        &records,
        &cuffsim_study::Recording::default(),
    )?;
    if !manifest.complete {
        return Err(SweepError::Mismatch(format!(
            "merged {} of {} cases into {}: shards are missing",
            manifest.cases_done,
            manifest.total_cases,
            out_dir.display()
        )));
    }
    Ok(Report {
        out_dir: out_dir.to_path_buf(),
        manifest,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    /// A case record with a figure its run did not reach (NaN) reads back as written, so a
    /// resumed sweep keeps it: serde_json writes NaN as null, which a plain f64 refuses.
    #[test]
    fn a_record_with_a_missing_figure_reads_back() {
        let record = super::CaseResult {
            case: 3,
            hash: "abc".into(),
            parameters: vec![1.0],
            metrics: vec![
                ("deep.refill_time_s".into(), f64::NAN),
                ("deep.expelled_volume_ml".into(), 9.5),
            ],
            error: None,
        };
        let text = serde_json::to_string(&record).unwrap();
        assert!(text.contains("null"), "{text}");
        let back: super::CaseResult = serde_json::from_str(&text).unwrap();
        assert!(back.metrics[0].1.is_nan());
        assert_eq!(back.metrics[1], record.metrics[1]);
        assert_eq!((back.case, &back.hash), (3, &record.hash));
    }

    /// The per-bladder metrics are the single-number figures `BladderFigures::METRIC_NAMES`
    /// names (what `[sweep] plot` is checked against), no more and no fewer.
    #[test]
    fn a_cases_bladder_metrics_are_the_named_figures() {
        let f = cuffsim_dynamics::BladderFigures {
            bladder: 2,
            peak_p_pa: 1.0,
            peak_pc_pa: 2.0,
            peak_pc_mmhg: 3.0,
            peak_y_m: 4.0,
            min_pc_pa: 5.0,
            mean_pc_hold_pa: 6.0,
            mean_pc_hold_mmhg: 7.0,
            t90_p_s: 8.0,
            residual_p_end_deflation_pa: vec![9.0],
            cycles: Vec::new(),
            incomplete_cycle: None,
        };
        let mut got: Vec<String> = super::metrics(&[f]).into_iter().map(|(n, _)| n).collect();
        let mut want: Vec<String> = (cuffsim_dynamics::BladderFigures::METRIC_NAMES.iter())
            .map(|n| format!("b2_{n}"))
            .collect();
        got.sort();
        want.sort();
        assert_eq!(got, want);
    }
}
