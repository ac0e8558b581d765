//! `cuffsim`: the command line over the cuffsim crates.
//!
//! Exit codes: 0 success, 2 bad input (study file, data file, arguments), 1 a run that failed.

use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod fit_orifice;

/// Design exploration for pneumatic compression garments.
#[derive(Parser)]
#[command(name = "cuffsim", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a study file; results go to out/<study name>/ unless --out is given.
    Run {
        /// The study file (TOML).
        study: PathBuf,
        /// Output folder (replaced only when the run succeeds).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print nothing but errors and warnings.
        #[arg(long)]
        quiet: bool,
    },
    /// Validate a study file and print every resolved parameter in SI (JSON).
    Check {
        /// The study file (TOML).
        study: PathBuf,
    },
    /// Identify an orifice's C, b and m from a charge or discharge record (CSV).
    FitOrifice(Box<fit_orifice::Args>),
}

/// How a command failed.
enum Failure {
    /// Bad input: exit code 2.
    Input(String),
    /// A run that failed: exit code 1.
    Run(String),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { study, out, quiet } => run(&study, out.as_deref(), quiet),
        Command::Check { study } => check(&study),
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
    }
}

fn check(study: &Path) -> Result<(), Failure> {
    let resolved = cuffsim_study::resolve_file(study).map_err(|e| Failure::Input(e.to_string()))?;
    let json = serde_json::to_string_pretty(&resolved).map_err(|e| Failure::Run(e.to_string()))?;
    println!("{json}");
    eprintln!(
        "{}: valid; {} bladders, lumped tissue, {:?} shell reading",
        study.display(),
        resolved.network.len(),
        resolved.shell_reading
    );
    Ok(())
}

fn run(study: &Path, out: Option<&Path>, quiet: bool) -> Result<(), Failure> {
    let resolved = cuffsim_study::resolve_file(study).map_err(|e| Failure::Input(e.to_string()))?;
    let out_dir = out.map_or_else(|| Path::new("out").join(&resolved.name), Path::to_path_buf);
    let report =
        cuffsim_study::run(&resolved, &out_dir).map_err(|e| Failure::Run(e.to_string()))?;
    for w in &report.summary.warnings {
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
    for e in &s.events {
        println!(
            "bladder {} reached its set pressure {:.1} Pa at t = {:.6} s",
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
