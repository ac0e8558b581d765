//! A run on the reduced path: the study's cycle on its tissue ([`cuffsim_tissue::run`]), its
//! figures and warnings and the vein flow, as a [`Simulation`] its folder is written from.

use super::direct::simulate_study_direct;
use super::report::{Recording, RunReport, run_facts, warnings};
use super::simulation::Simulation;
use crate::output::RunSummary;
use crate::resolve::ResolvedStudy;
use crate::run_error::RunError;
use crate::schema::Stepper;
use cuffsim_dynamics::summarise;
use cuffsim_tissue::stations::StationTissue;
use cuffsim_tissue::venous;
use cuffsim_tissue::{DirectStepper, TissueFigures, TissueRun};
use std::path::Path;

/// Simulate a resolved study and write its output folder `out_dir` (atomically), with its
/// Rerun recording `recording.rrd`. An FE tissue is reduced first, and its `compliance.csv`,
/// `mesh.json`, `tissue.vtu` (and `veins.csv`) are written beside the results.
pub fn run(study: &ResolvedStudy, out_dir: &Path) -> Result<RunReport, RunError> {
    run_with(study, out_dir, &Recording::default())
}

/// [`run`] with the recording's sinks chosen: [`simulate`], then [`Simulation::write`].
pub fn run_with(
    study: &ResolvedStudy,
    out_dir: &Path,
    recording: &Recording,
) -> Result<RunReport, RunError> {
    simulate(study)?.write(out_dir, recording)
}

/// Simulate a resolved study in memory, writing nothing: the run a folder is written from
/// ([`Simulation::write`]), and what the Python package hands to a notebook.
pub fn simulate(study: &ResolvedStudy) -> Result<Simulation, RunError> {
    let full_order = study.stepper == Stepper::Direct
        && study.tissue.model().direct_stepper() == DirectStepper::FullOrder;
    if study.stepper == Stepper::Direct && !full_order {
        return simulate_study_direct(study);
    }
    // A refill-timed schedule: a probe cycle times the study, on the reduction the run takes.
    let (timed, cache, refill_timed) = match study.refill_timed {
        Some(sensor) => {
            let (timed, cache, timing) = super::refill::timed_by_refill(study, sensor)?;
            (Some(timed), cache, Some(timing))
        }
        None => (None, cuffsim_tissue::Reductions::new(), None),
    };
    let study = timed.unwrap_or_else(|| study.clone());
    let tissue_run = cuffsim_tissue::run::run_on(cache, &study, full_order)?;
    let cycle = &tissue_run.cycle;
    let traj = &cycle.trajectory;
    let areas = study.areas_m2();
    let tissue_figures =
        (cycle.reduction.as_ref()).and_then(|r| study.tissue.model().figures(r, &areas, traj));
    let mut warns = Vec::new();
    let venous_return = match tissue_run.stations(&study) {
        Some(tissue) => venous_figures(&study, &tissue, traj, &mut warns)?,
        None => None,
    };
    let mut summary = run_summary(
        &study,
        &tissue_run,
        tissue_figures.as_ref(),
        venous_return.as_ref(),
        warns,
    );
    summary.refill_timed = refill_timed;
    let TissueRun {
        network,
        cycle,
        reduction_s,
        ..
    } = tissue_run;
    Ok(Simulation {
        study,
        network: Some(network),
        trajectory: cycle.trajectory,
        summary,
        reduction: cycle.reduction,
        tissue_figures,
        venous: venous_return,
        reduction_s,
    })
}

/// `summary.json` of a reduced-path run: the bladders' figures, the tissue's, the veins', and
/// the warnings in the order a reader meets them (the bladders' contact, the large-strain
/// model's, the strain, then `venous_warnings`).
fn run_summary(
    study: &ResolvedStudy,
    tissue_run: &TissueRun,
    tissue_figures: Option<&TissueFigures>,
    venous_return: Option<&venous::VenousRun>,
    venous_warnings: Vec<String>,
) -> RunSummary {
    let cycle = &tissue_run.cycle;
    let traj = &cycle.trajectory;
    let figures = summarise(&tissue_run.network.bladders, traj);
    let mut warns = warnings(study, &figures);
    let large_strain = cycle.large_strain.as_ref().map(|l| l.summary.clone());
    if let Some(ls) = &large_strain {
        warns.extend(ls.warnings.iter().cloned());
    }
    if let Some(e) = tissue_figures.and_then(|f| f.summary.max_strain)
        && e > 0.1
    {
        warns.push(format!(
            "the largest tissue strain is {:.1} %: beyond the 10 % where small-strain elasticity is trustworthy",
            100.0 * e
        ));
    }
    warns.extend(venous_warnings);
    RunSummary {
        study: study.name.clone(),
        warnings: warns,
        tissue: tissue_figures.map(|f| f.summary.clone()),
        large_strain,
        full_order_tissue: cycle.full_order.clone(),
        venous_return: venous_return.map(|r| r.lines.iter().map(|(f, _)| f.clone()).collect()),
        venous_clinical: venous_return.map(|r| r.clinical.clone()),
        refill_timed: None,
        bladders: figures,
        events: traj.events.clone(),
        run: run_facts(study, traj, tissue_run.cycle_s, None),
    }
}

/// Each vein line stepped over the run under its stations' tissue (None without `[veins]`),
/// and a warning for each vein that did not refill before its last cycle ended.
fn venous_figures(
    study: &ResolvedStudy,
    tissue: &StationTissue,
    traj: &cuffsim_dynamics::Trajectory,
    warns: &mut Vec<String>,
) -> Result<Option<venous::VenousRun>, RunError> {
    let Some(runs) = crate::venous::on_tissue(study, tissue, traj).transpose()? else {
        return Ok(None);
    };
    for (f, _) in &runs.lines {
        if f.cycles.iter().any(|c| c.max_speed_index > 1.0) {
            let most = f
                .cycles
                .iter()
                .fold(0.0f64, |m, c| m.max(c.max_speed_index));
            warns.push(format!(
                "vein `{}` choked: its blood reached {most:.2} times the wave speed (u/c > 1), where the 1D collapsible-tube model is past its range; widen the vein or add resistance upstream",
                f.name
            ));
        }
        let last = &f.last_cycle;
        if last.refill_time_s.is_none() && last.emptied_volume_ml > 0.1 * f.resting_volume_ml {
            warns.push(format!(
                "vein `{}` did not refill to 90 % of its resting volume before cycle {} ended",
                f.name, last.cycle
            ));
        }
    }
    Ok(Some(runs))
}
