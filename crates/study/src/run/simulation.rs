//! A finished run in memory ([`Simulation`]), whichever path computed it, and the one writer of
//! its output folder: `resolved.json`, `timeseries.csv`, `summary.json`, the tissue's files,
//! `veins_flow.csv` and the recording, all or none.

use super::report::{Recording, RunReport, write_results};
use crate::output::{RunSummary, Staging};
use crate::recording;
use crate::resolve::ResolvedStudy;
use crate::run_error::RunError;
use cuffsim_dynamics::{Network, Trajectory};
use cuffsim_tissue::linear::FeReduction;
use cuffsim_tissue::venous::{self, VenousRun};
use cuffsim_tissue::{RunFields, TissueFigures};
use std::path::Path;
use std::time::Instant;

/// A run computed and not yet written: everything its folder holds, as plain data.
pub struct Simulation {
    /// The study as it ran (a refill-timed schedule's periods set from its probe cycle).
    pub study: ResolvedStudy,
    /// The bladders' reduced network (None on the direct stepper, which has none).
    pub network: Option<Network>,
    /// The bladders' series: `timeseries.csv`.
    pub trajectory: Trajectory,
    /// `summary.json`.
    pub summary: RunSummary,
    /// A linear FE tissue's reduction at the study's modulus (its compliance, mesh, stations).
    pub reduction: Option<FeReduction>,
    /// What the FE tissue adds: its summary, frames and vein series.
    pub tissue_figures: Option<TissueFigures>,
    /// `[veins]`: each line's figures and series, and the network's clinical figures.
    pub venous: Option<VenousRun>,
    /// Time spent reducing the tissue, s (0 without a reduction).
    pub reduction_s: f64,
}

impl Simulation {
    /// Write the run's folder `out_dir` (through a staging folder: all files or none) with its
    /// recording.
    pub fn write(&self, out_dir: &Path, recording: &Recording) -> Result<RunReport, RunError> {
        let study = &self.study;
        let io_err = |source| RunError::Io {
            path: out_dir.to_path_buf(),
            source,
        };
        let venous_lines = self.venous.as_ref().map(|r| r.lines.as_slice());
        let staging = Staging::new(out_dir).map_err(io_err)?;
        // The recording is logged first and closed last: its encoder thread writes the file
        // while this one writes the others.
        let mut recording_warnings = Vec::new();
        let mut recording_s = 0.0;
        let started = Instant::now();
        let open = recording.open(&study.name, &staging)?;
        if let Some(rec) = &open {
            recording_warnings = rec.warnings.clone();
            recording::log_run(
                rec,
                study,
                &self.trajectory,
                &self.summary,
                self.reduction.as_ref(),
                (self.tissue_figures.as_ref()).map(|f| f.vein_series.as_slice()),
                study.veins.as_ref().zip(venous_lines),
            )?;
        }
        recording_s += started.elapsed().as_secs_f64();
        write_results(
            &staging,
            study,
            self.network.as_ref(),
            &self.trajectory,
            &self.summary,
        )
        .map_err(io_err)?;
        if let (Some(veins), Some(runs)) = (&study.veins, venous_lines) {
            venous::files::write_flow_csv(&staging.path("veins_flow.csv"), veins, runs)
                .map_err(io_err)?;
        }
        if let Some(sensing) = (self.summary.refill_timed.as_ref()).and_then(|t| t.sensing.as_ref())
        {
            (sensing.record)
                .write_csv(&staging.path("refill_sensor.csv"))
                .map_err(io_err)?;
        }
        if let (Some(r), Some(figures)) = (&self.reduction, &self.tissue_figures) {
            let areas_m2 = study.areas_m2();
            let run = RunFields {
                trajectory: &self.trajectory,
                areas_m2: &areas_m2,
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
        Ok(RunReport {
            out_dir,
            summary: self.summary.clone(),
            recording_warnings,
            recording_s,
            reduction_s: self.reduction_s,
        })
    }
}
