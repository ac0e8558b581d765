//! What every run writes and reports, whichever path it took: the recording's sinks, the
//! physics warnings, `summary.json`'s run facts, and `resolved.json`, `timeseries.csv` and
//! `summary.json` themselves.

use crate::output::{self, RunFacts, RunSummary, Staging};
use crate::resolve::ResolvedStudy;
use cuffsim_dynamics::Network;
use serde::Serialize;
use std::path::PathBuf;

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

/// Physics warnings worth a user's attention (docs/model.md section 5: lift-off).
pub(super) fn warnings(
    study: &ResolvedStudy,
    summary: &[cuffsim_dynamics::BladderFigures],
) -> Vec<String> {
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

/// Why bladder `k`'s contact was not unilateral (the integrator's rule, docs/model.md section 5):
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
pub(super) fn run_facts(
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
pub(super) fn write_results(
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
