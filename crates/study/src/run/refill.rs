//! Refill-timed cycles (`schedule.refill_timed`): each compression starts when the veins have
//! refilled, as a sensor reads the refill (docs/guide/veins.md).
//!
//! The veins do not act back on the tissue or the bladders (one-way coupling, docs/model.md
//! section 9), so the refill after one compression from rest is the refill of every cycle
//! that starts from a refilled leg: one probe cycle times them all. The probe is the study's
//! first cycle with its `deflate` as the rest (it must be long enough for the refill); the
//! period is then the compression (from the cycle's start to its last bladder venting) plus
//! the refill, and every bladder's deflation is what is left of it. The tissue is reduced once,
//! for the probe, and the run takes the same reduction.
//!
//! Two sensors are ideal ones (a Doppler probe's velocity, a plethysmograph's volume); the
//! third is the device's own: a bladder sealed after it vents, whose pressure rises as the
//! limb swells under it ([`cuffsim_tissue::venous::sensing`]). That rise presses back on the
//! veins over the probe's rest; the cycles after it vent fully, as a device does between its
//! sensing cycles.

use crate::output::{RefillTiming, SensingReport};
use crate::resolve::ResolvedStudy;
use crate::run_error::RunError;
use crate::schema::RefillSensor;
use cuffsim_tissue::Reductions;
use cuffsim_tissue::venous::sensing::SealedStructure;
use cuffsim_tissue::venous::{
    VenousError, run_on_tissue, sense_refill, sleeve_cycles_with_compression,
};

/// `study` with every bladder's cycle timed by the refill its probe cycle shows, the
/// reductions the probe prepared, and the timing.
pub fn timed_by_refill(
    study: &ResolvedStudy,
    sensor: RefillSensor,
) -> Result<(ResolvedStudy, Reductions, RefillTiming), RunError> {
    let mut cache = Reductions::new();
    cache.prepare(study)?;
    cache.build_large_strain()?;
    let (timed, timing) = timed_on(study, sensor, &cache)?;
    Ok((timed, cache, timing))
}

/// [`timed_by_refill`] on reductions already prepared for `study`'s tissue (a sweep's shared
/// ones): the timed study and its timing.
pub fn timed_on(
    study: &ResolvedStudy,
    sensor: RefillSensor,
    cache: &Reductions,
) -> Result<(ResolvedStudy, RefillTiming), RunError> {
    let mut probe = study.clone();
    for b in &mut probe.bladders {
        b.schedule.cycles = 1;
    }
    probe.solver.end_time_s = None;
    let traj = (cache.cycle(&probe))
        .ok_or(RunError::Unprepared)?
        .map_err(RunError::Simulation)?;
    let veins = probe.veins.as_ref().expect("resolve requires [veins]");
    let stations = (cache.stations(&probe)).ok_or(RunError::Unprepared)?;
    let cycles = sleeve_cycles_with_compression(&probe.bladders, &traj.time_s);
    // The ideal sensors read the probe's clinical figures.
    let first = || -> Result<_, RunError> {
        let run = run_on_tissue(&stations, veins, &traj, &cycles)?;
        Ok(run.clinical.cycles[0].clone())
    };
    let (refill, sensing) = match sensor {
        RefillSensor::Velocity => (first()?.refill_time_s, None),
        RefillSensor::Volume => (first()?.volume_refill_time_s, None),
        RefillSensor::Pressure => {
            let structures = sealed_structures(&probe, cache)?;
            let how = (study.sensing_bladder, study.air.p_atm_pa);
            let sensed = sense_refill(&stations, veins, &traj, &cycles[0], &structures, how)?;
            (sensed.refill_time_s, Some(SensingReport::of(sensed)))
        }
    };
    let start_s = cycles[0].cycle.start_s;
    let compression_s = cycles[0].compression_end_s - start_s;
    let Some(refill_time_s) = refill else {
        return Err(RunError::Veins(VenousError::NotRefilled {
            rest_s: cycles[0].cycle.end_s - cycles[0].compression_end_s,
        }));
    };
    let period_s = compression_s + refill_time_s;
    let mut timed = study.clone();
    for b in &mut timed.bladders {
        let s = &mut b.schedule;
        // Every bladder's period is the cycle's: its vent starts by the compression's end.
        s.deflate_s = period_s - s.inflate_s - s.hold_s;
    }
    let timing = RefillTiming {
        sensor,
        sensing,
        refill_time_s,
        compression_s,
        period_s,
        cycles_per_hour: 3600.0 / period_s,
    };
    Ok((timed, timing))
}

/// Each bladder's structure as its sealed air sees it ([`SealedStructure`]), on the probe's
/// tissue: its footprint's own compliance (the lumped spring's, or the FE tissue's C_bb;
/// a large-strain tissue's tangent at rest, its small-strain reduction).
fn sealed_structures(
    probe: &ResolvedStudy,
    cache: &Reductions,
) -> Result<Vec<SealedStructure>, RunError> {
    let tissue = (cache.tissue(probe)).ok_or(RunError::Unprepared)?;
    let n = tissue.retardation_s.len();
    let network = probe.network(tissue);
    Ok((network.bladders.iter().enumerate())
        .map(|(k, b)| {
            let c_kk = network.tissue.compliance_m3_pa[k * n + k];
            SealedStructure::of(
                c_kk,
                b.wall_stiffness_pa_m,
                b.area_m2,
                b.shell_compliance_m3_pa,
            )
        })
        .collect())
}
