//! Study files: the TOML schema, units, resolution to SI with located errors, running a
//! simulate study, and its output folder (`resolved.json`, `timeseries.csv`, `summary.json`).

#![forbid(unsafe_code)]

pub mod error;
pub mod output;
pub mod resolve;
pub mod schema;
pub mod units;

pub use error::InputError;
pub use resolve::{ResolvedStudy, resolve_file, resolve_str};

use cuffsim_dynamics::{SimError, simulate, summarise};
use output::{RunFacts, Staging, Summary};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why a run produced no results.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulation failed.
    #[error("simulation failed: {0}")]
    Simulation(#[from] SimError),
    /// Writing the output failed.
    #[error("cannot write the results to {path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Where the results are.
    pub out_dir: PathBuf,
    /// The summary that was written.
    pub summary: Summary,
}

/// Physics warnings worth a user's attention (MODEL.md section 5: lift-off).
fn warnings(summary: &[cuffsim_dynamics::BladderFigures]) -> Vec<String> {
    summary
        .iter()
        // Round-off at rest gives -1e-10 Pa; a real lift-off is a fraction of the peak.
        .filter(|b| b.min_pc_pa < -1e-6 * b.peak_p_pa.abs().max(1.0))
        .map(|b| {
            format!(
                "bladder {}: contact pressure turns tensile (min {:.1} Pa): the bladder would lift off the skin; \
                 unilateral contact is not modelled",
                b.bladder, b.min_pc_pa
            )
        })
        .collect()
}

/// Simulate a resolved study and write its output folder `out_dir` (atomically).
pub fn run(study: &ResolvedStudy, out_dir: &Path) -> Result<RunReport, RunError> {
    let io_err = |source| RunError::Io {
        path: out_dir.to_path_buf(),
        source,
    };
    let started = Instant::now();
    let traj = simulate(&study.network, &study.solver)?;
    let wall = started.elapsed().as_secs_f64();
    let figures = summarise(&study.network, &traj);
    let summary = Summary {
        study: study.name.clone(),
        warnings: warnings(&figures),
        bladders: figures,
        events: traj.events.clone(),
        run: RunFacts {
            stats: traj.stats,
            samples: traj.time_s.len(),
            wall_time_s: wall,
            version: env!("CARGO_PKG_VERSION"),
        },
    };
    let staging = Staging::new(out_dir).map_err(io_err)?;
    output::write_json(&staging.path("resolved.json"), study).map_err(io_err)?;
    output::write_timeseries(&staging.path("timeseries.csv"), &traj).map_err(io_err)?;
    output::write_json(&staging.path("summary.json"), &summary).map_err(io_err)?;
    let out_dir = staging.commit().map_err(io_err)?;
    Ok(RunReport { out_dir, summary })
}
