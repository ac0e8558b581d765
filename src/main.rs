//! `cuffsim`: the command line over the cuffsim crates.
//!
//! Exit codes: 0 success, 2 bad input (study file, data file, arguments), 1 a run that failed,
//! 130 a sweep stopped by Ctrl-C (its finished cases kept; `--resume` finishes it).

use clap::{Parser, Subcommand};
use cuffsim_study::schema::StudyKind;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod fit_orifice;

/// Design exploration for pneumatic compression garments.
#[derive(Parser)]
#[command(
    name = "cuffsim",
    version,
    about,
    long_about = None,
    after_help = "Examples:\n  cuffsim run studies/paper-phantom-lumped.toml\n  cuffsim check studies/paper-phantom.toml\n  cuffsim keys > keys.md\n\nThe user guide: docs/guide/README.md"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a study file; results go to out/<study name>/ unless --out is given.
    #[command(
        after_help = "Example:\n  cuffsim run studies/paper-phantom-lumped.toml --out out/first\n  cuffsim run studies/paper-fig10-a.toml --threads 2 --resume"
    )]
    Run {
        /// The study file (TOML).
        study: PathBuf,
        /// Output folder (replaced only when the run succeeds).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print nothing but errors and warnings (and no progress bar).
        #[arg(long)]
        quiet: bool,
        /// Sweep: case threads; optimize / calibrate: finite-difference threads (default: all
        /// cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Sweep: keep the cases an earlier, interrupted (or finished) run of the same sweep
        /// completed, matched by a content hash of each resolved case.
        #[arg(long)]
        resume: bool,
        /// Sweep: run every N-th case only, `I/N` with 0 <= I < N (a job array's index and
        /// size); join the shards' folders with `cuffsim merge`.
        #[arg(long, value_parser = parse_shard)]
        shard: Option<(usize, usize)>,
        /// Sweep: also write every case's timeseries.csv (cases/<id>-timeseries.csv).
        #[arg(long)]
        timeseries: bool,
        #[command(flatten)]
        rerun: RerunArgs,
    },
    /// Join the output folders of a sharded sweep into one (refusing different sweeps).
    #[command(after_help = "Example:\n  cuffsim merge out/shards/fig10-a-* --out out/fig10-a")]
    Merge {
        /// The shards' output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where the merged sweep goes.
        #[arg(long)]
        out: PathBuf,
    },
    /// Validate a study file and print every resolved parameter in SI (JSON).
    #[command(after_help = "Example:\n  cuffsim check studies/paper-phantom.toml")]
    Check {
        /// The study file (TOML).
        study: PathBuf,
    },
    /// Print the study-file reference: every table and key, the value it takes (unit, accepted
    /// units), whether it is required, its meaning, default and range (Markdown; the user
    /// guide's keys page is this output).
    #[command(after_help = "Example:\n  cuffsim keys > docs/guide/keys.md")]
    Keys,
    /// Reduce a study's finite-element tissue to the compliance matrix of its bladders;
    /// writes compliance.csv, mesh.json, tissue.vtu (and veins.csv) to out/<name>-compliance/.
    #[command(
        after_help = "Example:\n  cuffsim compliance studies/paper-phantom.toml --export-matrix K.mtx"
    )]
    Compliance {
        /// The study file (TOML) with `tissue.model = "fe"` or `"axisymmetric"`.
        study: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the stiffness matrix (free unknowns) in Matrix Market form here.
        #[arg(long, value_name = "K.mtx")]
        export_matrix: Option<PathBuf>,
    },
    /// Solve a study's large-strain tissue (`tissue.material` = "neo_hookean", "mooney_rivlin"
    /// or "ogden") under a static pressure on its footprints; writes load_curve.csv,
    /// tissue.vtu, summary.json and resolved.json to out/<name>-load/.
    #[command(
        after_help = "Example:\n  cuffsim load studies/paper-phantom-neo-hookean.toml --pressure \"30 kPa\" --bladders 4"
    )]
    Load {
        /// The study file (TOML) with `tissue.model = "fe"` and a large-strain material.
        study: PathBuf,
        /// The pressure on each loaded footprint, with its unit ("30 kPa", "50 mmHg").
        #[arg(long, value_parser = parse_pressure)]
        pressure: f64,
        /// The loaded bladders, 1-based, comma-separated (default: all).
        #[arg(long, value_delimiter = ',')]
        bladders: Vec<usize>,
        /// Equal load steps to begin with, each a row of load_curve.csv (a step that fails is
        /// split).
        #[arg(long, default_value_t = 1)]
        steps: usize,
        /// Output folder.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print nothing but errors (and no progress).
        #[arg(long)]
        quiet: bool,
    },
    /// Identify an orifice's C, b and m from a charge or discharge record (CSV).
    #[command(
        after_help = "Example:\n  cuffsim fit-orifice tests/data/orifice-discharge-300kpa-noisy.csv --volume \"0.25 L\""
    )]
    FitOrifice(Box<fit_orifice::Args>),
}

/// `--pressure "30 kPa"`.
fn parse_pressure(s: &str) -> Result<f64, String> {
    cuffsim_study::units::parse_with_unit::<cuffsim_study::units::Pressure>(s)
}

/// Where the Rerun recording goes (by default `OUT/recording.rrd`).
#[derive(clap::Args, Debug, Clone)]
struct RerunArgs {
    /// Also stream the recording to a running Rerun viewer (default
    /// rerun+http://127.0.0.1:9876/proxy); an unreachable viewer is a warning.
    #[arg(long, value_name = "URL", num_args = 0..=1,
          default_missing_value = cuffsim_record::sink::DEFAULT_URL)]
    connect: Option<String>,
    /// Start the `rerun` viewer and stream the recording to it.
    #[arg(long, conflicts_with = "connect")]
    spawn: bool,
    /// Write no recording and stream nothing.
    #[arg(long, conflicts_with_all = ["connect", "spawn"])]
    no_rerun: bool,
}

impl RerunArgs {
    fn recording(&self) -> cuffsim_study::Recording {
        if self.no_rerun {
            return cuffsim_study::Recording::off();
        }
        cuffsim_study::Recording {
            file: true,
            viewer: match (&self.connect, self.spawn) {
                (Some(url), _) => cuffsim_record::Viewer::Connect(url.clone()),
                (None, true) => cuffsim_record::Viewer::Spawn,
                (None, false) => cuffsim_record::Viewer::None,
            },
        }
    }
}

/// How a command failed.
enum Failure {
    /// Bad input: exit code 2.
    Input(String),
    /// A run that failed: exit code 1.
    Run(String),
    /// Stopped by Ctrl-C with the finished work kept: exit code 130.
    Interrupted(String),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            study,
            out,
            quiet,
            threads,
            resume,
            shard,
            timeseries,
            rerun,
        } => {
            let recording = rerun.recording();
            match study_kind(&study) {
                Err(e) => Err(e),
                Ok(StudyKind::Optimize | StudyKind::Calibrate) => optimize(
                    &study,
                    out.as_deref(),
                    &cuffsim_optimize::OptimizeOptions {
                        threads,
                        quiet,
                        recording,
                        ..cuffsim_optimize::OptimizeOptions::default()
                    },
                ),
                Ok(StudyKind::Sweep) => sweep(
                    &study,
                    out.as_deref(),
                    cuffsim_sweep::SweepOptions {
                        threads,
                        quiet,
                        resume,
                        shard,
                        timeseries,
                        recording,
                        ..cuffsim_sweep::SweepOptions::default()
                    },
                ),
                Ok(StudyKind::Simulate) => run(&study, out.as_deref(), quiet, &recording),
            }
        }
        Command::Merge { dirs, out } => merge(&dirs, &out),
        Command::Check { study } => check(&study),
        Command::Keys => {
            print!("{}", keys_reference());
            Ok(())
        }
        Command::Compliance {
            study,
            out,
            export_matrix,
        } => compliance(&study, out.as_deref(), export_matrix.as_deref()),
        Command::Load {
            study,
            pressure,
            bladders,
            steps,
            out,
            quiet,
        } => load(&study, pressure, &bladders, steps, out.as_deref(), quiet),
        Command::FitOrifice(args) => fit_orifice::main(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
        Err(Failure::Run(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(1)
        }
        Err(Failure::Interrupted(msg)) => {
            eprintln!("{msg}");
            ExitCode::from(130)
        }
    }
}

/// `--shard I/N`.
fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("expected I/N (e.g. 0/4), found `{s}`"))?;
    let (i, n): (usize, usize) = (
        i.trim()
            .parse()
            .map_err(|_| format!("`{i}` is not a shard index"))?,
        n.trim()
            .parse()
            .map_err(|_| format!("`{n}` is not a shard count"))?,
    );
    if n == 0 || i >= n {
        return Err(format!("need 0 <= I < N, found {i}/{n}"));
    }
    Ok((i, n))
}

/// `study.kind` of a study file, if it reads and parses.
/// The study file's kind, read once; an unreadable file or an unknown kind is bad input.
fn study_kind(path: &Path) -> Result<StudyKind, Failure> {
    cuffsim_study::study_kind(path).map_err(|e| Failure::Input(e.to_string()))
}

fn optimize(
    study: &Path,
    out: Option<&Path>,
    options: &cuffsim_optimize::OptimizeOptions,
) -> Result<(), Failure> {
    let problem = cuffsim_optimize::prepare(study).map_err(|e| Failure::Input(e.to_string()))?;
    let out_dir = out.map_or_else(|| Path::new("out").join(&problem.name), Path::to_path_buf);
    let report = cuffsim_optimize::run(&problem, &out_dir, options).map_err(|e| {
        if e.is_input() {
            Failure::Input(e.to_string())
        } else {
            Failure::Run(e.to_string())
        }
    })?;
    let s = &report.summary;
    if s.status == "infeasible" || s.status == "best_compromise" {
        eprintln!("warning: {}", s.status_message);
    }
    if !options.quiet {
        println!("{}: {}", s.study, s.stop_message);
        println!("  {}", s.status_message);
        for v in &s.variables {
            let interval = v
                .interval_95
                .map(|[a, b]| format!("  (95 %: {a:.6e} .. {b:.6e})"))
                .unwrap_or_default();
            println!(
                "  {:<40} {:>14.6e} {}{}{}",
                v.name,
                v.value,
                v.unit,
                v.at_bound
                    .map(|b| format!("  [at {b} bound]"))
                    .unwrap_or_default(),
                interval
            );
        }
        for u in s.identifiability.iter().flat_map(|i| &i.undetermined) {
            println!(
                "  not separately determined: {} (only {} is)",
                u.variables.join(" and "),
                u.determined.as_deref().unwrap_or("a combination")
            );
        }
        for v in &s.venous {
            let goal = match v.term.goal {
                Some(cuffsim_optimize::venous::Goal::Maximise) => "maximised",
                Some(cuffsim_optimize::venous::Goal::Minimise) => "minimised",
                None => "limited",
            };
            let value = v
                .value
                .map_or_else(|| "not reached".into(), |x| format!("{x:.4}"));
            println!(
                "  {}.{} ({}, {goal}): {value} (start {:.4})",
                v.term.vein, v.term.figure, v.scenario, v.start
            );
        }
        for c in s.constraints.iter().filter(|c| c.active) {
            println!(
                "  active: {} ({}): value {:.6e} {} (limit {:.6e}), price {:.4e} per {}",
                c.name, c.scenario, c.value, c.unit, c.limit, c.multiplier_per_si, c.unit
            );
        }
        println!(
            "  {} iterations, {} simulated cycles, {:.2} s after {} FE factorisation(s) ({:.2} s); results in {}",
            s.iterations,
            s.simulated_cycles,
            s.optimisation_s,
            s.factorisations,
            s.factorisation_s,
            report.out_dir.display()
        );
    }
    Ok(())
}

fn sweep_failure(e: cuffsim_sweep::SweepError) -> Failure {
    if e.is_input() {
        Failure::Input(e.to_string())
    } else {
        Failure::Run(e.to_string())
    }
}

fn print_sweep(report: &cuffsim_sweep::Report) {
    let m = &report.manifest;
    if m.cases_failed > 0 {
        eprintln!(
            "warning: {} of {} cases failed (their reason is in the `error` column of cases.csv)",
            m.cases_failed, m.cases_done
        );
    }
    println!(
        "{}: {} cases in {} ({} run now, {} kept from before; {} FE factorisation{}) in {:.2} s",
        m.study,
        m.cases_done,
        report.out_dir.display(),
        m.cases_run,
        m.cases_done - m.cases_run,
        m.factorisations,
        if m.factorisations == 1 { "" } else { "s" },
        report.wall_s
    );
}

fn sweep(
    study: &Path,
    out: Option<&Path>,
    mut options: cuffsim_sweep::SweepOptions,
) -> Result<(), Failure> {
    let prepared = cuffsim_sweep::prepare(study).map_err(|e| Failure::Input(e.to_string()))?;
    let out_dir = out.map_or_else(|| Path::new("out").join(&prepared.name), Path::to_path_buf);
    let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = cancel.clone();
    // Ctrl-C: finish the cases under way, keep every finished case, then stop.
    let _ = ctrlc::set_handler(move || {
        flag.store(true, std::sync::atomic::Ordering::Relaxed);
        eprintln!("cuffsim: stopping after the cases under way (finished cases are kept)");
    });
    options.cancel = cancel;
    let report = cuffsim_sweep::run(&prepared, &out_dir, &options).map_err(|e| {
        if matches!(e, cuffsim_sweep::SweepError::Interrupted { .. }) {
            Failure::Interrupted(e.to_string())
        } else {
            sweep_failure(e)
        }
    })?;
    if !options.quiet || report.manifest.cases_failed > 0 {
        print_sweep(&report);
    }
    Ok(())
}

fn merge(dirs: &[PathBuf], out: &Path) -> Result<(), Failure> {
    let report = cuffsim_sweep::merge(dirs, out).map_err(sweep_failure)?;
    print_sweep(&report);
    Ok(())
}

fn check(study: &Path) -> Result<(), Failure> {
    let kind = study_kind(study)?;
    if matches!(kind, StudyKind::Optimize | StudyKind::Calibrate) {
        let p = cuffsim_optimize::prepare(study).map_err(|e| Failure::Input(e.to_string()))?;
        eprintln!(
            "{}: valid {:?} study; {} variables ({}), {} scenario(s)",
            study.display(),
            p.kind,
            p.variables.len(),
            p.variables
                .iter()
                .map(|v| v.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            p.scenarios.len()
        );
        return Ok(());
    }
    if kind == StudyKind::Sweep {
        let p = cuffsim_sweep::prepare(study).map_err(|e| Failure::Input(e.to_string()))?;
        eprintln!(
            "{}: valid sweep; {} cases over {}",
            study.display(),
            p.cases.len(),
            p.parameters
                .iter()
                .map(|q| q.path.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
        return Ok(());
    }
    let resolved = cuffsim_study::resolve_file(study).map_err(|e| Failure::Input(e.to_string()))?;
    let json = serde_json::to_string_pretty(&resolved).map_err(|e| Failure::Run(e.to_string()))?;
    println!("{json}");
    let tissue = resolved.tissue.model().name();
    // A large-strain law is named, with what runs it (runs, sweeps and the optimiser on a
    // reduced model, `load` and the direct stepper in full).
    let law = resolved.tissue.large_strain().map(|ls| {
        let mut names: Vec<&str> = ls.law().regions.iter().map(|r| r.name()).collect();
        names.dedup();
        format!(
            " ({}, large strain: `cuffsim run`, sweeps, optimize and calibrate on a reduced model; `cuffsim load` and the direct stepper in full)",
            names.join(", ")
        )
    });
    eprintln!(
        "{}: valid; {} bladders, {tissue} tissue{}, {:?} shell reading",
        study.display(),
        resolved.bladders.len(),
        law.unwrap_or_default(),
        resolved.shell_reading
    );
    Ok(())
}

/// The study-file reference page (`cuffsim keys`, `docs/guide/keys.md`), from the schemas of
/// every study kind.
fn keys_reference() -> String {
    use cuffsim_study::keys::{STUDY_SCHEMA, Schema};
    let sources: Vec<&str> = std::iter::once(STUDY_SCHEMA)
        .chain(cuffsim_sweep::SCHEMA.iter().copied())
        .chain(cuffsim_optimize::SCHEMA.iter().copied())
        .collect();
    let schema = Schema::parse(&sources);
    let mut page = String::from(KEYS_PREAMBLE);
    page.push_str(&schema.markdown(&[
        (
            "Simulate studies (`kind = \"simulate\"`, the default)",
            "StudyFile",
        ),
        ("Sweeps (`kind = \"sweep\"`)", "SweepFile"),
        (
            "Optimisation and calibration (`kind = \"optimize\"`, `\"calibrate\"`)",
            "OptimizeFile",
        ),
    ]));
    page
}

const KEYS_PREAMBLE: &str = "# Study-file keys\n\n\
This page is generated by `cuffsim keys` from the schema's own documentation; do not edit it by \
hand (a test fails when it and the schema part). A number without a unit is SI; a string carries \
its unit (`\"45 mmHg\"`, `\"3 mm\"`). A key not listed here is an error, reported with its file, \
line and column. Defaults and ranges are stated in each key's meaning; a value out of its range \
is refused when the study is read. How the keys work together: [the study file](study-file.md).\n\n";

/// A failed run: what the study's input is at fault for is exit 2, the rest exit 1.
fn run_failure(e: cuffsim_study::RunError) -> Failure {
    if e.is_input() {
        Failure::Input(e.to_string())
    } else {
        Failure::Run(e.to_string())
    }
}

fn compliance(study: &Path, out: Option<&Path>, matrix: Option<&Path>) -> Result<(), Failure> {
    let resolved = cuffsim_study::resolve_file(study).map_err(|e| Failure::Input(e.to_string()))?;
    if resolved.tissue.model().reduction_key().is_none() {
        return Err(Failure::Input(format!(
            "{}: key `tissue.model`: `compliance` needs model = \"fe\" or \"axisymmetric\" (a lumped tissue's compliance is diag(A / K_s))",
            study.display()
        )));
    }
    let out_dir = out.map_or_else(
        || Path::new("out").join(format!("{}-compliance", resolved.name)),
        Path::to_path_buf,
    );
    let report = cuffsim_study::compliance(&resolved, &out_dir, matrix).map_err(run_failure)?;
    let c = &report.reduction.compliance;
    let st = &c.stats;
    let n = c.phi.len();
    println!(
        "{} unknowns ({} free), {} elements; nnz(K) {} (lower), factor values {} ({}, {:?})",
        st.dofs,
        st.free_dofs,
        st.elements,
        st.nnz_k_lower,
        st.factor_values,
        st.factor_kind,
        st.ordering
    );
    println!(
        "mesh {:.3} s, assemble {:.3} s, ordering {:.3} s, symbolic {:.3} s, numeric {:.3} s, solve {:.3} s",
        report.reduction.mesh_s,
        st.assemble_s,
        st.ordering_s,
        st.symbolic_s,
        st.numeric_s,
        st.solve_s
    );
    println!("compliance C (m^3/Pa), and the effective K_s = A_k / C_kk:");
    for i in 0..n {
        let row: Vec<String> = (0..n)
            .map(|j| format!("{:>11.4e}", c.c_m3_pa[i * n + j]))
            .collect();
        let ks = resolved.bladders[i].area_m2 / c.c_m3_pa[i * n + i];
        println!("  {:>2}: {}   K_s = {:.4e} Pa/m", i + 1, row.join(" "), ks);
    }
    println!("results in {}", report.out_dir.display());
    if let Some(m) = matrix {
        println!("stiffness matrix in {}", m.display());
    }
    Ok(())
}

/// `cuffsim load`; `bladders` as given, 1-based.
fn load(
    study: &Path,
    pressure_pa: f64,
    bladders: &[usize],
    steps: usize,
    out: Option<&Path>,
    quiet: bool,
) -> Result<(), Failure> {
    use cuffsim_fem::finite_strain::newton::Progress;
    let resolved = cuffsim_study::resolve_file(study).map_err(|e| Failure::Input(e.to_string()))?;
    if bladders.contains(&0) {
        return Err(Failure::Input(
            "--bladders: bladders are numbered from 1".into(),
        ));
    }
    let request = &cuffsim_study::load::LoadRequest {
        pressure_pa,
        bladders: bladders.iter().map(|b| b - 1).collect(),
        steps,
    };
    let out_dir = out.map_or_else(
        || Path::new("out").join(format!("{}-load", resolved.name)),
        Path::to_path_buf,
    );
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {percent:>3}% of the load  {msg}",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        b
    };
    // Without a terminal (a batch job's log) the bar draws nothing: each iteration is a line.
    let log = !quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr());
    let mut observe = |p: Progress| {
        let line = match p {
            Progress::Iteration {
                load_factor,
                iteration,
                residual,
            } => {
                let m = format!(
                    "step to {:.1} %: Newton {iteration}, |R|/|f| {residual:.1e}",
                    100.0 * load_factor
                );
                bar.set_message(m.clone());
                m
            }
            Progress::Converged { load_factor } => {
                bar.set_position((1000.0 * load_factor) as u64);
                format!("converged at {:.1} % of the load", 100.0 * load_factor)
            }
            Progress::Retry { load_factor } => {
                let m = format!(
                    "the step to {:.1} % of the load failed: trying a smaller one",
                    100.0 * load_factor
                );
                bar.println(&m);
                m
            }
        };
        if log {
            eprintln!("{line}");
        }
    };
    let report = cuffsim_study::load::load(&resolved, request, &out_dir, &mut observe);
    bar.finish_and_clear();
    let report = report.map_err(run_failure)?;
    if !quiet {
        let s = &report.summary;
        println!(
            "{} unknowns ({} form), {} elements; {} load steps, {} Newton iterations in {:.1} s (mesh {:.1} s), peak memory {}",
            s.unknowns,
            s.formulation,
            s.elements,
            s.steps.len() - 1,
            s.newton_iterations,
            s.solve_s,
            s.mesh_s,
            s.peak_memory_mb
                .map_or("unknown".into(), |m| format!("{m:.0} MB"))
        );
        println!(
            "at {:.4} kPa on bladders {:?}: inward volume per footprint (mL):",
            s.pressure_pa / 1e3,
            s.loaded_bladders
        );
        println!("  bladder   large strain   linear C p   difference");
        for (k, (v, l)) in s.volumes_m3.iter().zip(&s.linear_volumes_m3).enumerate() {
            println!(
                "  {:>7}   {:>12.4}   {:>10.4}   {:>+9.1} %",
                k + 1,
                v * 1e6,
                l * 1e6,
                100.0 * (v / l - 1.0)
            );
        }
        println!(
            "largest principal Green-Lagrange strain {:.1} % (element {})",
            100.0 * s.peak_green_lagrange_strain,
            s.peak_strain_element
        );
        println!("results in {}", report.out_dir.display());
    }
    Ok(())
}

fn run(
    study: &Path,
    out: Option<&Path>,
    quiet: bool,
    recording: &cuffsim_study::Recording,
) -> Result<(), Failure> {
    let resolved = cuffsim_study::resolve_file(study).map_err(|e| Failure::Input(e.to_string()))?;
    let out_dir = out.map_or_else(|| Path::new("out").join(&resolved.name), Path::to_path_buf);
    let report = cuffsim_study::run_with(&resolved, &out_dir, recording).map_err(run_failure)?;
    for w in report
        .summary
        .warnings
        .iter()
        .chain(&report.recording_warnings)
    {
        eprintln!("warning: {w}");
    }
    if !quiet {
        print_summary(&report);
    }
    Ok(())
}

fn print_summary(report: &cuffsim_study::RunReport) {
    let s = &report.summary;
    println!("{}: {} bladders", s.study, s.bladders.len());
    println!(
        "{:>8} {:>12} {:>13} {:>13} {:>12} {:>16} {:>10}",
        "bladder",
        "peak p kPa",
        "peak pc kPa",
        "peak pc mmHg",
        "peak y mm",
        "hold pc mmHg",
        "t90 p s"
    );
    for b in &s.bladders {
        println!(
            "{:>8} {:>12.3} {:>13.3} {:>13.2} {:>12.4} {:>16.2} {:>10.3}",
            b.bladder,
            b.peak_p_pa / 1e3,
            b.peak_pc_pa / 1e3,
            b.peak_pc_mmhg,
            b.peak_y_m * 1e3,
            b.mean_pc_hold_mmhg,
            b.t90_p_s
        );
    }
    if let Some(l) = &s.large_strain {
        println!(
            "large-strain tissue ({}): reduced model of {} modes, {} of {} elements sampled, \
             over loads to {:.1} kPa; built in {:.1} s, cycle {:.3} s",
            l.element,
            l.reduced_model.basis_size,
            l.reduced_model.sampled_elements,
            l.reduced_model.elements,
            l.range_pa * 1e-3,
            l.build_s,
            l.cycle_s
        );
        if let Some(t) = &l.tissue {
            println!(
                "  largest principal Green-Lagrange strain {:.3} (stretch {:.3}) at t = {:.2} s",
                t.peak_green_lagrange_strain, t.peak_stretch, t.peak_time_s
            );
            for b in &t.bladders {
                let secant = (b.secant_stiffness_pa_m)
                    .map_or("-".to_string(), |k| format!("{:.3e} Pa/m", k));
                let cross = (b.cross_talk).map_or("-".to_string(), |c| format!("{:+.2}", c));
                println!(
                    "  bladder {} at its peak ({:.2} s): secant stiffness {secant}, cross-talk {cross}",
                    b.bladder, b.time_s
                );
            }
        }
    }
    if let Some(veins) = &s.venous_return {
        println!(
            "{:>12} {:>13} {:>16} {:>15} {:>15} {:>11} {:>10}",
            "vein",
            "expelled mL",
            "emptied mL",
            "peak u cm/s",
            "mean u cm/s",
            "least A/A0",
            "refill s"
        );
        for v in veins {
            println!(
                "{:>12} {:>13.2} {:>16} {:>15.1} {:>15.2} {:>11.3} {:>10}",
                v.name,
                v.last_cycle.expelled_volume_ml,
                format!(
                    "{:.2} of {:.2}",
                    v.last_cycle.emptied_volume_ml, v.resting_volume_ml
                ),
                v.last_cycle.peak_velocity_cm_s,
                v.last_cycle.mean_velocity_cm_s,
                v.last_cycle.min_area_ratio,
                v.last_cycle
                    .refill_time_s
                    .map_or("-".to_string(), |t| format!("{t:.1}"))
            );
        }
    }
    if let Some(c) = &s.venous_clinical {
        println!("network {}", c.describe());
    }
    for e in &s.events {
        let what = match e.kind {
            cuffsim_dynamics::EventKind::SetPressureReached => "reached its set pressure",
            cuffsim_dynamics::EventKind::LiftOff => "lifted off the skin at gauge pressure",
            cuffsim_dynamics::EventKind::TouchDown => "touched down on the skin at gauge pressure",
            cuffsim_dynamics::EventKind::SqueezedFlat => {
                "was squeezed flat by its neighbours (its walls carry the skin) at gauge pressure"
            }
            cuffsim_dynamics::EventKind::Reopened => "opened again at gauge pressure",
        };
        println!(
            "bladder {} {what} {:.1} Pa at t = {:.6} s",
            e.bladder, e.pressure_pa, e.time_s
        );
    }
    println!(
        "{} steps ({} rejected), {} samples, {:.3} ms; results in {}",
        s.run.stats.steps,
        s.run.stats.rejected_steps,
        s.run.samples,
        s.run.wall_time_s * 1e3,
        report.out_dir.display()
    );
}
