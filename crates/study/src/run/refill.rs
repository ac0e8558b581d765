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
//! What a device senses is not modelled: a controller that reads the refill from its bladders'
//! pressure sees the limb's swelling through the cuff, which the one-way coupling leaves out
//! (and which Morris, Griffiths and Woodcock, J Med Eng Technol 2002;26:111, found swamped by
//! the cuff air's temperature); the two sensors here are ideal ones.

use crate::output::RefillTiming;
use crate::resolve::ResolvedStudy;
use crate::run_error::RunError;
use crate::schema::RefillSensor;
use cuffsim_tissue::Reductions;
use cuffsim_tissue::venous::{VenousError, run_on_tissue, sleeve_cycles_with_compression};

/// `study` with every bladder's cycle timed by the refill its probe cycle shows, the
/// reductions the probe prepared, and the timing.
pub fn timed_by_refill(
    study: &ResolvedStudy,
    sensor: RefillSensor,
) -> Result<(ResolvedStudy, Reductions, RefillTiming), RunError> {
    let mut probe = study.clone();
    for b in &mut probe.bladders {
        b.schedule.cycles = 1;
    }
    probe.solver.end_time_s = None;
    let mut cache = Reductions::new();
    cache.prepare(&probe)?;
    cache.build_large_strain()?;
    let traj = (cache.cycle(&probe))
        .expect("the probe's tissue was prepared")
        .map_err(RunError::Simulation)?;
    let veins = probe.veins.as_ref().expect("resolve requires [veins]");
    let stations = (cache.stations(&probe)).expect("a tissue with veins has stations");
    let cycles = sleeve_cycles_with_compression(&probe.bladders, &traj.time_s);
    let run = run_on_tissue(&stations, veins, &traj, &cycles)?;
    let first = &run.clinical.cycles[0];
    let refill = match sensor {
        RefillSensor::Velocity => first.refill_time_s,
        RefillSensor::Volume => first.volume_refill_time_s,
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
    drop(stations);
    let timing = RefillTiming {
        sensor,
        refill_time_s,
        compression_s,
        period_s,
        cycles_per_hour: 3600.0 / period_s,
    };
    Ok((timed, cache, timing))
}
