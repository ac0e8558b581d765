//! A run on the direct coupled stepper: the whole FE field stepped with the gas
//! (`cuffsim_direct`), the reduced path's independent cross-check.

use super::report::{run_facts, warnings};
use super::simulation::Simulation;
use crate::output::RunSummary;
use crate::resolve::ResolvedStudy;
use crate::run_error::RunError;
use cuffsim_dynamics::summarise;
use cuffsim_tissue::TissueError;
use std::time::Instant;

/// Mesh an FE tissue and step `bladders` on it (bladder k on footprint k) with the direct
/// coupled stepper.
pub fn simulate_direct(
    fe_t: &cuffsim_tissue::FeTissue,
    bladders: &[cuffsim_dynamics::Bladder],
    air: cuffsim_pneumatics::Air,
    reference: cuffsim_pneumatics::IsoReference,
    settings: &cuffsim_direct::DirectSettings,
) -> Result<cuffsim_direct::DirectRun, RunError> {
    let mesh = fe_t.tet_mesh().map_err(TissueError::Mesh)?;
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

/// The direct coupled stepper on a study's FE tissue: mesh, assemble and step the whole field
/// with the gas. Its folder holds `resolved.json`, `timeseries.csv` (the same columns as the
/// reduced path) and `summary.json`: no compliance matrix exists on this path, so the tissue
/// block of the summary, the vein series and the frames are absent, and the recording holds the
/// bladders' series and the summary, not the limb (the FE tissue draws its skin from the
/// reduction).
pub(super) fn simulate_study_direct(study: &ResolvedStudy) -> Result<Simulation, RunError> {
    let Some(fe_t) = study.tissue.fe() else {
        unreachable!("resolution refuses `direct` without an FE tissue")
    };
    let settings = cuffsim_direct::DirectSettings {
        rtol: study.solver.rtol,
        output_interval_s: study.solver.output_interval_s,
        end_time_s: study.solver.end_time_s,
        max_steps: study.solver.max_steps,
        precision: fe_t.factor_precision,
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
        venous_clinical: None,
        refill_timed: None,
        bladders: figures,
        events: traj.events.clone(),
        run: run_facts(study, &traj, wall, Some(result.stats)),
    };
    Ok(Simulation {
        study: study.clone(),
        network: None,
        trajectory: traj,
        summary,
        reduction: None,
        tissue_figures: None,
        venous: None,
        reduction_s: 0.0,
    })
}
