//! Running a prepared problem and writing its results: `optimized.toml` (or `calibrated.toml`),
//! `history.csv`, `summary.json` and `fit.csv`, all through a staging folder that replaces the
//! output folder only when everything is written.

use crate::identifiability::{self, Identifiability};
use crate::model::{ConstraintInfo, OBJECTIVE_PA, ScenarioRun, StudyEvaluator, series_values};
use crate::spec::{Curve, Kind, Problem, Series};
use crate::trust_region::{self, IterationRecord, Outcome, StopReason};
use cuffsim_dynamics::summarise;
use cuffsim_pneumatics::PA_PER_MMHG;
use cuffsim_study::output::{Staging, write_json};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// How a run is carried out.
#[derive(Debug, Clone, Default)]
pub struct OptimizeOptions {
    /// Threads for the finite differences (default: all cores).
    pub threads: Option<usize>,
    /// No progress bar.
    pub quiet: bool,
    /// Where the Rerun recording goes (the iterations on an `iteration` timeline, the optimum's
    /// curves on `sim_time`).
    pub recording: cuffsim_study::Recording,
    /// Set to stop at the next evaluation, writing nothing (None: runs to its end).
    pub cancel: Option<Arc<AtomicBool>>,
    /// The latest finished iteration (a caller's own progress display; None: none).
    pub iteration: Option<Arc<AtomicUsize>>,
}

/// A failed run.
#[derive(Debug, thiserror::Error)]
pub enum OptimizeError {
    /// A scenario's tissue could not be reduced.
    #[error("scenario `{scenario}`: {source}")]
    Tissue {
        /// The scenario.
        scenario: String,
        /// Why.
        source: cuffsim_tissue::TissueError,
    },
    /// The loop stopped without an outcome (the start design cannot be evaluated, ...).
    #[error("{0}")]
    Loop(#[from] crate::trust_region::LoopError),
    /// The optimum's own runs failed.
    #[error("{0}")]
    Evaluation(#[from] crate::trust_region::EvaluationError),
    /// The thread pool or the optimised study's document could not be made.
    #[error("{0}")]
    Evaluator(String),
    /// The Rerun recording failed.
    #[error("{0}")]
    Recording(#[from] cuffsim_record::RecordError),
    /// Writing the results failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// One variable's result.
#[derive(Debug, Clone, Serialize)]
pub struct VariableResult {
    /// Name.
    pub name: String,
    /// Study paths written.
    pub paths: Vec<String>,
    /// SI unit.
    pub unit: &'static str,
    /// The optimum (or fitted value), SI.
    pub value: f64,
    /// Start value, SI.
    pub start: f64,
    /// Bounds, SI.
    pub lower: f64,
    /// Bounds, SI.
    pub upper: f64,
    /// `lower` or `upper` when the value sits on a bound.
    pub at_bound: Option<&'static str>,
    /// Calibrate: 95 % confidence interval, SI (None: not determined).
    pub interval_95: Option<[f64; 2]>,
}

/// How a targeted series came out.
#[derive(Debug, Clone, Serialize)]
pub struct TargetResult {
    /// The series (`pc1`, `vein_deep`, ...).
    pub series: String,
    /// Scenario.
    pub scenario: String,
    /// Root-mean-square mismatch over the window, mmHg.
    pub rms_mismatch_mmhg: f64,
    /// Largest mismatch over the window, mmHg.
    pub max_mismatch_mmhg: f64,
    /// Trapezoid targets: the plateau asked for, mmHg.
    pub target_plateau_mmhg: Option<f64>,
    /// Trapezoid targets: the mean achieved over the plateau (end of rise to release), mmHg.
    pub achieved_plateau_mmhg: Option<f64>,
    /// Trapezoid targets: time from the start of the rise until the series first reaches 95 %
    /// of the target plateau, s (None: never).
    pub achieved_rise_s: Option<f64>,
}

/// A constraint at the optimum.
#[derive(Debug, Clone, Serialize)]
pub struct ConstraintResult {
    /// What it is.
    pub name: String,
    /// Scenario.
    pub scenario: String,
    /// Its value at the optimum (peak p, plateau difference, total flow), SI.
    pub value: f64,
    /// The limit, SI.
    pub limit: f64,
    /// SI unit.
    pub unit: &'static str,
    /// Violation relative to the row's scale (0: met).
    pub relative_violation: f64,
    /// Whether it is active (at its limit, or priced).
    pub active: bool,
    /// The price: decrease of the objective (mmHg^2 for optimize) per SI unit the limit is
    /// relaxed, `-dF*/dlimit`.
    pub multiplier_per_si: f64,
    /// The same per mmHg (pressure constraints).
    pub multiplier_per_mmhg: Option<f64>,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct OptimizeSummary {
    /// Study name.
    pub study: String,
    /// optimize or calibrate.
    pub kind: Kind,
    /// Description.
    pub description: String,
    /// The file.
    pub source_file: String,
    /// The base study.
    pub base_study: String,
    /// `optimal`, `best_compromise` (targets not met within bounds and constraints),
    /// `infeasible` (constraints violated at the best compromise) or `fitted`.
    pub status: &'static str,
    /// What the status means for this run.
    pub status_message: String,
    /// Why the loop stopped.
    pub stop_reason: StopReason,
    /// The same in words.
    pub stop_message: &'static str,
    /// Iterations (linearisations).
    pub iterations: usize,
    /// Design evaluations.
    pub evaluations: usize,
    /// Simulated cycles (evaluations x scenarios, plus the final runs).
    pub simulated_cycles: usize,
    /// FE factorisations.
    pub factorisations: usize,
    /// Time of the FE factorisations, s.
    pub factorisation_s: f64,
    /// Time of the optimisation after them, s.
    pub optimisation_s: f64,
    /// Objective at the start and at the end (optimize: mmHg^2, weighted mean-square
    /// mismatch / 2; calibrate: kPa^2, sum of squares / 2).
    pub objective_start: f64,
    /// Objective at the end.
    pub objective: f64,
    /// Unit of the objective.
    pub objective_unit: &'static str,
    /// Projected gradient of the Lagrangian at the end.
    pub projected_gradient: f64,
    /// Scenario names.
    pub scenarios: Vec<String>,
    /// Each scenario's objective at the end (the mean or the worst is `objective`).
    pub scenario_objectives: Vec<f64>,
    /// The variables.
    pub variables: Vec<VariableResult>,
    /// Optimize: each target's achievement.
    pub targets: Vec<TargetResult>,
    /// Every bladder's figures at the optimum, per scenario.
    pub bladders: Vec<serde_json::Value>,
    /// Each venous goal and limit at the start design and at the optimum, per scenario (absent
    /// without `[[optimize.venous]]`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub venous: Vec<crate::venous::VenousResult>,
    /// Constraints.
    pub constraints: Vec<ConstraintResult>,
    /// Which variables the residuals determine.
    /// None for venous goals alone: one residual per goal says nothing about which variables
    /// the run determines.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub identifiability: Option<Identifiability>,
    /// Calibrate: RMS residual per fitted column, Pa.
    pub residual_rms_pa: Vec<(String, f64)>,
}

/// What a run leaves.
#[derive(Debug)]
pub struct Report {
    /// The output folder.
    pub out_dir: PathBuf,
    /// The summary.
    pub summary: OptimizeSummary,
    /// Wall time, s.
    pub wall_s: f64,
    /// Warnings about the live viewer; the files are complete.
    pub recording_warnings: Vec<String>,
}

impl OptimizeError {
    /// Whether the study's input is at fault (a scenario's tissue cannot be meshed, ...)
    /// rather than the run: the command line's exit code 2 against 1.
    pub fn is_input(&self) -> bool {
        matches!(self, OptimizeError::Tissue { source, .. } if source.is_input())
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> OptimizeError + '_ {
    move |source| OptimizeError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Run a prepared problem into `out_dir`.
pub fn run(
    problem: &Problem,
    out_dir: &Path,
    options: &OptimizeOptions,
) -> Result<Report, OptimizeError> {
    let started = Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.threads.unwrap_or(0))
        .build()
        .map_err(|e| OptimizeError::Evaluator(format!("thread pool: {e}")))?;
    pool.install(|| run_inner(problem, out_dir, options, started))
}

fn run_inner(
    problem: &Problem,
    out_dir: &Path,
    options: &OptimizeOptions,
    started: Instant,
) -> Result<Report, OptimizeError> {
    // 1. The model (one FE factorisation per distinct tissue).
    let mut model = StudyEvaluator::new(problem)?;
    model.cancel = options.cancel.clone();
    let t_opt = Instant::now();
    let start: Vec<f64> = problem.variables.iter().map(|v| v.to_xi(v.start)).collect();

    // 2. The loop, with a progress bar on a terminal.
    let bar = progress_bar(problem, options.quiet);
    let mut on_iteration = |r: &IterationRecord| {
        if let Some(i) = &options.iteration {
            i.store(r.iteration, Ordering::Relaxed);
        }
        if let Some(b) = &bar {
            b.set_position(r.iteration as u64);
            b.set_message(format!(
                "objective {:.4e}, radius {:.1e}, violation {:.1e}",
                r.objective, r.trust_radius, r.max_violation
            ));
        }
    };
    let outcome = trust_region::minimise(&model, &start, &problem.settings, &mut on_iteration)?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let optimisation_s = t_opt.elapsed().as_secs_f64();

    // 3. The optimum's own runs, for the figures and fit.csv.
    let runs: Vec<_> = (0..problem.scenarios.len())
        .map(|s| model.run_scenario(s, &outcome.xi))
        .collect::<Result<_, _>>()?;
    let summary = summarise_outcome(problem, &model, &outcome, &runs, optimisation_s);

    // 4. The files, all or nothing.
    let staging = Staging::new(out_dir).map_err(io(out_dir))?;
    let study_name = match problem.kind {
        Kind::Optimize => "optimized.toml",
        Kind::Calibrate => "calibrated.toml",
    };
    let p = staging.path(study_name);
    std::fs::write(&p, optimum_study(problem, &model, &outcome, &p)?).map_err(io(&p))?;
    let p = staging.path("history.csv");
    write_history(&p, &outcome.history).map_err(io(&p))?;
    let p = staging.path("fit.csv");
    write_fit(&p, problem, &runs).map_err(io(&p))?;
    let p = staging.path("summary.json");
    write_json(&p, &summary).map_err(io(&p))?;
    let mut recording_warnings = Vec::new();
    if let Some(rec) = options.recording.open(&problem.name, &staging)? {
        recording_warnings = rec.warnings.clone();
        record(&rec, problem, &model, &outcome, &runs)?;
        rec.finish()?;
    }
    let out_dir = staging.commit().map_err(io(out_dir))?;
    Ok(Report {
        out_dir,
        summary,
        wall_s: started.elapsed().as_secs_f64(),
        recording_warnings,
    })
}

/// The venous terms at the start design and at the optimum's runs.
fn venous_results(
    problem: &Problem,
    model: &StudyEvaluator,
    runs: &[ScenarioRun],
) -> Vec<crate::venous::VenousResult> {
    let mut out = Vec::new();
    for (s, run) in runs.iter().enumerate() {
        for (term, &start) in problem.venous.iter().zip(&model.venous_start[s]) {
            let value = term.value(&run.venous);
            let rows = term.rows(value);
            out.push(crate::venous::VenousResult {
                term: term.clone(),
                scenario: problem.scenarios[s].name.clone(),
                start,
                value: value.is_finite().then_some(value),
                limits_met: (!rows.is_empty()).then(|| rows.iter().all(|r| *r <= 1e-9)),
            });
        }
    }
    out
}

/// A line of the recording before it is borrowed for logging: entity path, legend name,
/// colour and values.
type Column = (String, String, [u8; 4], Vec<f64>);

fn log_columns(
    rec: &cuffsim_record::Recorder,
    index: cuffsim_record::series::Index,
    columns: &[Column],
) -> Result<(), cuffsim_record::RecordError> {
    let lines: Vec<cuffsim_record::series::Line> = columns
        .iter()
        .map(
            |(path, name, colour, values)| cuffsim_record::series::Line {
                path: path.clone(),
                name: name.clone(),
                colour: *colour,
                values,
            },
        )
        .collect();
    cuffsim_record::series::log_lines(&rec.rec, index, &lines)
}

/// The bladder a variable belongs to when it belongs to one (`bladders[2].h0`: 2), 1-based.
fn variable_bladder(name: &str) -> Option<usize> {
    let inner = name.split_once('[')?.1.split_once(']')?.0;
    inner.parse().ok()
}

/// The design variables in their display units, grouped by what they set (the name without
/// its bladder list): one plot per group, one line per variable in its bladder's colour.
fn variable_columns(
    problem: &Problem,
    history: &[IterationRecord],
    bladders: usize,
) -> (Vec<Column>, Vec<cuffsim_record::blueprint::EntitiesPlot>) {
    let mut columns = Vec::new();
    let mut plots: Vec<cuffsim_record::blueprint::EntitiesPlot> = Vec::new();
    for (k, v) in problem.variables.iter().enumerate() {
        let group = match v.name.split_once('[') {
            Some((head, rest)) => format!("{head}{}", rest.split_once(']').map_or("", |r| r.1)),
            None => v.name.clone(),
        };
        let (unit, per_si) = cuffsim_record::paths::display_unit(v.unit);
        let title = format!("{group} ({unit})");
        let path = cuffsim_record::paths::variable(&v.name);
        cuffsim_record::blueprint::EntitiesPlot::gather(&mut plots, title, path.clone());
        let (name, colour) = match variable_bladder(&v.name) {
            Some(b) if (1..=bladders).contains(&b) => (
                cuffsim_record::paths::bladder_name(b),
                cuffsim_record::colour::line(b - 1, bladders),
            ),
            _ => (
                v.name.clone(),
                cuffsim_record::colour::line(k, problem.variables.len()),
            ),
        };
        columns.push((
            path,
            name,
            colour,
            history
                .iter()
                .map(|r| v.from_xi(r.xi[k]) * per_si)
                .collect(),
        ));
    }
    (columns, plots)
}

/// Each target's achieved and target curves at the optimum, in the display unit of its series
/// (contact and vein pressure in mmHg, bladder pressure in kPa): the achieved line in its
/// bladder's colour, the target grey.
fn fit_columns(
    problem: &Problem,
    run: &crate::model::ScenarioRun,
) -> (Vec<Column>, Vec<cuffsim_record::blueprint::TargetPlot>) {
    use cuffsim_record::paths::{BLADDER_QUANTITIES, MMHG_PER_PA, bladder_name};
    let bladders = run.trajectory.bladders.len();
    let t = &run.trajectory.time_s;
    let mut columns = Vec::new();
    let mut plots = Vec::new();
    for (j, target) in problem.targets.iter().enumerate() {
        let label = target.series.label(&problem.veins);
        let (title, per_si, colour) = match target.series {
            Series::ContactPressure(k) => (
                format!("{}: {}", bladder_name(k + 1), BLADDER_QUANTITIES[1].title),
                MMHG_PER_PA,
                cuffsim_record::colour::line(k, bladders),
            ),
            Series::BladderPressure(k) => (
                format!("{}: {}", bladder_name(k + 1), BLADDER_QUANTITIES[0].title),
                BLADDER_QUANTITIES[0].per_si,
                cuffsim_record::colour::line(k, bladders),
            ),
            Series::VeinPressure(i) => (
                format!("vein {}: mean tissue pressure (mmHg)", problem.veins[i]),
                MMHG_PER_PA,
                cuffsim_record::colour::line(j, problem.targets.len()),
            ),
        };
        let fit = cuffsim_record::paths::fit(&label);
        columns.push((
            format!("{fit}/achieved"),
            "achieved".to_string(),
            colour,
            series_values(run, &target.series)
                .iter()
                .map(|v| v * per_si)
                .collect(),
        ));
        columns.push((
            format!("{fit}/target"),
            "target".to_string(),
            [160, 160, 160, 255],
            t.iter().map(|&ti| target.curve.at(ti) * per_si).collect(),
        ));
        plots.push(cuffsim_record::blueprint::TargetPlot {
            label,
            title: format!("{title}, achieved and target"),
        });
    }
    (columns, plots)
}

/// The recording, with its layout: on the `iteration` timeline the objective, trust radius,
/// largest violation, every variable (display units) and every target's rms mismatch (the
/// iterates simulated again, once each); on `sim_time` the optimum's bladder series and each
/// target's achieved and target curves.
fn record(
    rec: &cuffsim_record::Recorder,
    problem: &Problem,
    model: &StudyEvaluator,
    outcome: &Outcome,
    runs: &[crate::model::ScenarioRun],
) -> Result<(), cuffsim_record::RecordError> {
    use cuffsim_record::paths;
    use cuffsim_record::series::Index;
    let h = &outcome.history;
    let run = &runs[0];
    let (variables, variable_plots) = variable_columns(problem, h, run.trajectory.bladders.len());
    let (fits, target_plots) = fit_columns(problem, run);
    rec.send_layout(&cuffsim_record::blueprint::optimisation(
        &target_plots,
        &variable_plots,
    ))?;
    let iterations: Vec<i64> = h.iter().map(|r| r.iteration as i64).collect();
    let grey = [200, 200, 200, 255];
    let objective_unit = if problem.kind == Kind::Optimize {
        "mmHg^2"
    } else {
        "kPa^2"
    };
    let mut columns: Vec<Column> = vec![
        (
            paths::OBJECTIVE.into(),
            format!("objective ({objective_unit})"),
            grey,
            h.iter().map(|r| r.objective).collect(),
        ),
        (
            paths::TRUST_RADIUS.into(),
            "trust radius (xi)".into(),
            grey,
            h.iter().map(|r| r.trust_radius).collect(),
        ),
        (
            paths::MAX_VIOLATION.into(),
            "largest relative violation".into(),
            grey,
            h.iter().map(|r| r.max_violation).collect(),
        ),
    ];
    columns.extend(variables);
    // Each iterate's achieved curves, for the rms mismatch per target (nominal scenario).
    let mut mismatch: Vec<Vec<f64>> = vec![Vec::new(); problem.targets.len()];
    for r in h {
        let run = model.run_scenario(0, &r.xi).ok();
        for (j, target) in problem.targets.iter().enumerate() {
            mismatch[j].push(run.as_ref().map_or(f64::NAN, |run| {
                target_result(problem, target, run, "").rms_mismatch_mmhg
            }));
        }
    }
    for ((target, m), (_, _, colour, _)) in problem
        .targets
        .iter()
        .zip(mismatch)
        .zip(fits.iter().step_by(2))
    {
        let label = target.series.label(&problem.veins);
        columns.push((
            format!("{}/{label}", paths::MISMATCH),
            format!("{label} rms mismatch (mmHg)"),
            *colour,
            m,
        ));
    }
    log_columns(
        rec,
        Index::Sequence(paths::ITERATION, &iterations),
        &columns,
    )?;
    // The optimum on sim_time.
    cuffsim_study::recording::log_bladders(rec, &run.trajectory)?;
    log_columns(
        rec,
        Index::Seconds(paths::SIM_TIME, &run.trajectory.time_s),
        &fits,
    )
}

fn progress_bar(problem: &Problem, quiet: bool) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let b = indicatif::ProgressBar::new(problem.settings.max_iterations as u64);
    b.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} iteration {pos} (limit {len}) {elapsed_precise} {msg}",
        )
        .expect("a valid template"),
    );
    b.enable_steady_tick(std::time::Duration::from_millis(200));
    Some(b)
}

/// The base study with the optimum written in: a runnable simulate study.
fn optimum_study(
    problem: &Problem,
    model: &StudyEvaluator,
    outcome: &Outcome,
    written_to: &Path,
) -> Result<String, OptimizeError> {
    let xs = model.design(&outcome.xi);
    let mut doc = problem.base_doc.clone();
    crate::variables::apply(&mut doc, &problem.variables, &xs, problem.bladders)
        .map_err(OptimizeError::Evaluator)?;
    // Its mesh and surface paths from where it is written (the staging folder is a sibling of
    // the final one, so the relative paths hold after the rename).
    cuffsim_study::files::rebase_file_paths(&mut doc, &problem.base_file, written_to);
    let suffix = match problem.kind {
        Kind::Optimize => "optimum",
        Kind::Calibrate => "calibrated",
    };
    if let Some(study) = doc.get_mut("study").and_then(|s| s.as_table_mut()) {
        study.insert("name".into(), format!("{}-{suffix}", problem.name).into());
    }
    let mut text = format!(
        "# {}-{suffix}: the base study {} with the {} of {} written in.\n\
         # Written by cuffsim {}; run it with `cuffsim run <this file>`.\n",
        problem.name,
        problem.base_file.display(),
        if problem.kind == Kind::Optimize {
            "optimum design"
        } else {
            "fitted parameters"
        },
        problem.file.display(),
        env!("CARGO_PKG_VERSION"),
    );
    for (v, x) in problem.variables.iter().zip(&xs) {
        text.push_str(&format!("#   {} = {x:e} {}\n", v.name, v.unit));
    }
    text.push('\n');
    text.push_str(&toml::to_string(&doc).expect("a TOML table serialises"));
    Ok(text)
}

fn write_history(path: &Path, history: &[IterationRecord]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        w,
        "iteration,objective,step,trust_radius,max_violation,clarabel_status,merit,ratio,accepted,penalty,projected_gradient,evaluations"
    )?;
    for r in history {
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            r.iteration,
            r.objective,
            r.step,
            r.trust_radius,
            r.max_violation,
            r.clarabel_status,
            r.merit,
            r.ratio,
            r.accepted,
            r.penalty,
            r.projected_gradient,
            r.evaluations
        )?;
    }
    w.flush()
}

/// `fit.csv`: the simulated and the target (or measured) series on the run's samples
/// (calibrate: on the record's times).
fn write_fit(
    path: &Path,
    problem: &Problem,
    runs: &[crate::model::ScenarioRun],
) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    let multi = runs.len() > 1;
    let prefix = |s: usize| {
        if multi {
            format!("s{}_", s + 1)
        } else {
            String::new()
        }
    };
    match problem.kind {
        Kind::Optimize => {
            let t = &runs[0].trajectory.time_s;
            let mut header = vec!["time_s".to_string()];
            let mut cols: Vec<Vec<f64>> = Vec::new();
            for (s, run) in runs.iter().enumerate() {
                for target in &problem.targets {
                    let label = target.series.label(&problem.veins);
                    let x = series_values(run, &target.series);
                    let tt = &run.trajectory.time_s;
                    header.push(format!("{}{label}_pa", prefix(s)));
                    cols.push(
                        t.iter()
                            .map(|&ti| crate::spec::interpolate(tt, &x, ti))
                            .collect(),
                    );
                    header.push(format!("{}{label}_target_pa", prefix(s)));
                    cols.push(t.iter().map(|&ti| target.curve.at(ti)).collect());
                }
            }
            writeln!(w, "{}", header.join(","))?;
            for (i, ti) in t.iter().enumerate() {
                write!(w, "{ti}")?;
                for c in &cols {
                    write!(w, ",{}", c[i])?;
                }
                writeln!(w)?;
            }
        }
        Kind::Calibrate => {
            let rec = problem.record.as_ref().expect("a calibration has a record");
            let run = &runs[0];
            let mut header = vec!["time_s".to_string()];
            let mut cols: Vec<Vec<f64>> = Vec::new();
            for (series, meas) in &rec.columns {
                let label = series.label(&problem.veins);
                let x = series_values(run, series);
                header.push(format!("{label}_pa"));
                cols.push(
                    rec.time_s
                        .iter()
                        .map(|&ti| crate::spec::interpolate(&run.trajectory.time_s, &x, ti))
                        .collect(),
                );
                header.push(format!("{label}_measured_pa"));
                cols.push(meas.clone());
            }
            writeln!(w, "{}", header.join(","))?;
            for (i, ti) in rec.time_s.iter().enumerate() {
                write!(w, "{ti}")?;
                for c in &cols {
                    write!(w, ",{}", c[i])?;
                }
                writeln!(w)?;
            }
        }
    }
    w.flush()
}

fn summarise_outcome(
    problem: &Problem,
    model: &StudyEvaluator,
    outcome: &Outcome,
    runs: &[crate::model::ScenarioRun],
    optimisation_s: f64,
) -> OptimizeSummary {
    let variables = variable_results(problem, model, outcome);

    // Targets.
    let mut targets = Vec::new();
    let mut weighted_ms = 0.0;
    let mut weights = 0.0;
    if problem.kind == Kind::Optimize {
        for (s, run) in runs.iter().enumerate() {
            for target in &problem.targets {
                let r = target_result(problem, target, run, &problem.scenarios[s].name);
                weighted_ms += target.weight * r.rms_mismatch_mmhg.powi(2);
                weights += target.weight;
                targets.push(r);
            }
        }
    }
    let rms_all = (weighted_ms / weights.max(f64::MIN_POSITIVE)).sqrt();

    let bladders = bladder_results(problem, runs);

    // Constraints.
    let constraints = constraint_results(model, outcome);
    let violation = outcome.evaluation.max_violation();
    let active: Vec<String> = constraints
        .iter()
        .filter(|c| c.active)
        .map(|c| c.name.clone())
        .chain(
            variables
                .iter()
                .filter_map(|v| v.at_bound.map(|b| format!("{} at its {b} bound", v.name))),
        )
        .collect();
    let active_text = if active.is_empty() {
        "none".to_string()
    } else {
        active.join("; ")
    };
    let (status, status_message) = status(problem, outcome, violation, rms_all, &active_text);
    let venous = venous_results(problem, model, runs);
    let residual_rms_pa = residual_rms(problem, runs);
    OptimizeSummary {
        study: problem.name.clone(),
        kind: problem.kind,
        description: problem.description.clone(),
        source_file: problem.file.display().to_string(),
        base_study: problem.base_file.display().to_string(),
        status,
        status_message,
        stop_reason: outcome.stop.clone(),
        stop_message: outcome.stop.describe(),
        iterations: outcome.history.last().map_or(0, |r| r.iteration),
        evaluations: outcome.evaluations,
        simulated_cycles: model.simulations(),
        factorisations: model.factorisations(),
        factorisation_s: model.factorisation_s,
        optimisation_s,
        objective_start: outcome.history.first().map_or(f64::NAN, |r| r.objective),
        objective: outcome.objective,
        objective_unit: match problem.kind {
            Kind::Optimize => "mmHg^2",
            Kind::Calibrate => "kPa^2",
        },
        projected_gradient: outcome.projected_gradient,
        scenarios: problem.scenarios.iter().map(|s| s.name.clone()).collect(),
        scenario_objectives: outcome.evaluation.scenario_objectives(),
        variables,
        targets,
        bladders,
        venous,
        constraints,
        identifiability: (problem.kind == Kind::Calibrate || !problem.targets.is_empty())
            .then(|| identifiability::analyse(&outcome.jacobians, &problem.variables, &outcome.xi)),
        residual_rms_pa,
    }
}

/// The variables at the optimum, in their units, with the bounds they sit on and (a
/// calibration's) 95 % intervals.
fn variable_results(
    problem: &Problem,
    model: &StudyEvaluator,
    outcome: &Outcome,
) -> Vec<VariableResult> {
    let xs = model.design(&outcome.xi);
    let intervals = if problem.kind == Kind::Calibrate {
        identifiability::intervals(
            &outcome.jacobians,
            &outcome.evaluation.residuals,
            &problem.variables,
            &outcome.xi,
        )
    } else {
        vec![None; xs.len()]
    };
    problem
        .variables
        .iter()
        .zip(&xs)
        .zip(&outcome.xi)
        .zip(intervals)
        .map(|(((v, &x), &xi), interval_95)| VariableResult {
            name: v.name.clone(),
            paths: v.paths.clone(),
            unit: v.unit,
            value: x,
            start: v.start,
            lower: v.lower,
            upper: v.upper,
            at_bound: if xi <= 1e-9 {
                Some("lower")
            } else if xi >= 1.0 - 1e-9 {
                Some("upper")
            } else {
                None
            },
            interval_95,
        })
        .collect()
}

/// Every scenario's bladders at the optimum, as summary.json's `bladders` rows.
fn bladder_results(
    problem: &Problem,
    runs: &[crate::model::ScenarioRun],
) -> Vec<serde_json::Value> {
    let mut bladders = Vec::new();
    for (s, run) in runs.iter().enumerate() {
        for f in summarise(&run.study.bladders, &run.trajectory) {
            let mut v = serde_json::json!({
                "scenario": problem.scenarios[s].name,
                "bladder": f.bladder,
                "peak_p_pa": f.peak_p_pa,
                "peak_p_mmhg": f.peak_p_pa / PA_PER_MMHG,
                "peak_pc_pa": f.peak_pc_pa,
                "peak_pc_mmhg": f.peak_pc_mmhg,
                "mean_pc_hold_mmhg": f.mean_pc_hold_mmhg,
                "t90_p_s": f.t90_p_s,
                "min_pc_pa": f.min_pc_pa,
            });
            if let Some(c) = f.cycles.last() {
                v["t90_pc_s"] = serde_json::json!(c.t90_pc_s);
            }
            bladders.push(v);
        }
    }
    bladders
}

/// The constraint rows at the optimum with their prices.
fn constraint_results(model: &StudyEvaluator, outcome: &Outcome) -> Vec<ConstraintResult> {
    let info: Vec<ConstraintInfo> = model.constraint_info();
    info.iter()
        .zip(&outcome.evaluation.constraints)
        .zip(&outcome.multipliers)
        .map(|((i, &row), &lambda)| {
            let price = lambda / i.scale;
            ConstraintResult {
                name: i.name.clone(),
                scenario: i.scenario.clone(),
                value: i.limit + row * i.scale,
                limit: i.limit,
                unit: i.unit,
                relative_violation: row.max(0.0),
                active: row >= -1e-4 || lambda > 1e-9 * outcome.objective.max(1.0),
                multiplier_per_si: price,
                multiplier_per_mmhg: (i.unit == "Pa").then_some(price * PA_PER_MMHG),
            }
        })
        .collect()
}

/// summary.json's `status` and its message.
fn status(
    problem: &Problem,
    outcome: &Outcome,
    violation: f64,
    rms_all: f64,
    active_text: &str,
) -> (&'static str, String) {
    match problem.kind {
        Kind::Calibrate => ("fitted", outcome.stop.describe().to_string()),
        Kind::Optimize if violation > problem.settings.constraint_tolerance => (
            "infeasible",
            format!(
                "infeasible: the constraints cannot all be met within the bounds; this is the best \
                 compromise found (largest relative violation {violation:.3e}, rms mismatch \
                 {rms_all:.3} mmHg); active: {active_text}"
            ),
        ),
        Kind::Optimize if rms_all > problem.tolerance_pa / PA_PER_MMHG => (
            "best_compromise",
            format!(
                "best compromise: the targets cannot be met within the bounds and constraints \
                 (rms mismatch {rms_all:.3} mmHg > tolerance {:.3} mmHg); active: {active_text}",
                problem.tolerance_pa / PA_PER_MMHG
            ),
        ),
        Kind::Optimize if problem.targets.is_empty() => (
            "optimal",
            format!(
                "venous goals: {}; active: {active_text}",
                outcome.stop.describe()
            ),
        ),
        Kind::Optimize => (
            "optimal",
            format!(
                "targets met: rms mismatch {rms_all:.3} mmHg <= tolerance {:.3} mmHg; active: {active_text}",
                problem.tolerance_pa / PA_PER_MMHG
            ),
        ),
    }
}

/// A calibration's rms residual per recorded column at the fit (empty for an optimisation).
fn residual_rms(problem: &Problem, runs: &[crate::model::ScenarioRun]) -> Vec<(String, f64)> {
    match (&problem.record, runs.first()) {
        (Some(rec), Some(run)) => rec
            .columns
            .iter()
            .map(|(series, meas)| {
                let x = series_values(run, series);
                let ss: f64 = rec
                    .time_s
                    .iter()
                    .zip(meas)
                    .map(|(t, m)| {
                        (crate::spec::interpolate(&run.trajectory.time_s, &x, *t) - m).powi(2)
                    })
                    .sum();
                (
                    series.label(&problem.veins),
                    (ss / meas.len() as f64).sqrt(),
                )
            })
            .collect(),
        _ => Vec::new(),
    }
}

fn target_result(
    problem: &Problem,
    target: &crate::spec::Target,
    run: &crate::model::ScenarioRun,
    scenario: &str,
) -> TargetResult {
    let t = &run.trajectory.time_s;
    let x = series_values(run, &target.series);
    let [a, b] = target.window_s;
    let idx: Vec<usize> = (0..t.len()).filter(|&i| t[i] >= a && t[i] <= b).collect();
    let mism: Vec<f64> = idx
        .iter()
        .map(|&i| (x[i] - target.curve.at(t[i])) / OBJECTIVE_PA)
        .collect();
    let rms = (mism.iter().map(|m| m * m).sum::<f64>() / mism.len().max(1) as f64).sqrt();
    let max = mism.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
    let (tp, ap, ar) = match &target.curve {
        Curve::Trapezoid {
            start_s,
            rise_s,
            plateau_pa,
            release_s,
            ..
        } => {
            let plateau: Vec<f64> = (0..t.len())
                .filter(|&i| t[i] >= start_s + rise_s && t[i] <= *release_s)
                .map(|i| x[i])
                .collect();
            let mean = plateau.iter().sum::<f64>() / plateau.len().max(1) as f64;
            let rise = (0..t.len())
                .find(|&i| t[i] >= *start_s && x[i] >= 0.95 * plateau_pa)
                .map(|i| t[i] - start_s);
            (
                Some(plateau_pa / PA_PER_MMHG),
                Some(mean / PA_PER_MMHG),
                rise,
            )
        }
        Curve::Sampled { .. } => (None, None, None),
    };
    TargetResult {
        series: target.series.label(&problem.veins),
        scenario: scenario.to_string(),
        rms_mismatch_mmhg: rms,
        max_mismatch_mmhg: max,
        target_plateau_mmhg: tp,
        achieved_plateau_mmhg: ap,
        achieved_rise_s: ar,
    }
}
