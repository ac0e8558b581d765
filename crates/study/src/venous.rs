//! The vein flow of a study prepared by a sweep or an optimiser: its `[veins]` stepped on the
//! tissue the shared cache prepared for it (`cuffsim_tissue::venous` does the stepping).

use crate::resolve::ResolvedStudy;
use cuffsim_dynamics::Trajectory;
use cuffsim_tissue::Reductions;
use cuffsim_tissue::venous::{LineSeries, VeinFigures, VenousError, run_on_tissue, sleeve_cycles};

/// The vein flow of `study`'s `[veins]` over its cycle `traj` on the tissue `reductions`
/// prepared for it (a sweep's case, an optimiser's evaluation): the same figures as a single
/// run's. None without `[veins]` or without a prepared FE tissue.
pub fn on_prepared(
    reductions: &Reductions,
    study: &ResolvedStudy,
    traj: &Trajectory,
) -> Option<Result<Vec<(VeinFigures, LineSeries)>, VenousError>> {
    let veins = study.veins.as_ref()?;
    let tissue = reductions.stations(study)?;
    let cycles = sleeve_cycles(&study.bladders, &traj.time_s);
    Some(run_on_tissue(&tissue, veins, traj, &cycles))
}
