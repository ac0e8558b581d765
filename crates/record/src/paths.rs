//! The entity paths and timelines of a cuffsim recording.

/// The simulated time, s.
pub const SIM_TIME: &str = "sim_time";
/// An optimiser's iteration.
pub const ITERATION: &str = "iteration";
/// A sweep's case number.
pub const CASE: &str = "case";

/// Bladder k's (1-based) series `quantity` (`p`, `pc`, `y`, `flow`): `bladders/<quantity>/<k>`,
/// so that each quantity gets its own plot with its own unit.
pub fn bladder_series(quantity: &str, k: usize) -> String {
    format!("bladders/{quantity}/{k}")
}

/// The limb surface.
pub const SKIN: &str = "limb/skin";
/// The colour legend of the limb surface.
pub const SKIN_LEGEND: &str = "limb/legend";
/// Bladder k's band (1-based).
pub fn band(k: usize) -> String {
    format!("limb/bands/{k}")
}
/// The vein sample points.
pub const VEINS: &str = "limb/veins";
/// The study summary.
pub const SUMMARY: &str = "summary";
