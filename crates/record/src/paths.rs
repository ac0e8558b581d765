//! The entity paths and timelines of a cuffsim recording, and the quantities its plots show
//! (with their display units). The blueprints ([`crate::blueprint`]) and the tests that decode
//! recordings are written against these.

/// The simulated time, s.
pub const SIM_TIME: &str = "sim_time";
/// An optimiser's iteration.
pub const ITERATION: &str = "iteration";
/// A sweep's case number.
pub const CASE: &str = "case";

/// One plotted quantity of the bladders: its key in the entity path, the plot's title (with
/// the display unit), and the factor from its SI value to the display unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantity {
    /// Path segment (`p`, `pc`, `y`, `flow`).
    pub key: &'static str,
    /// The plot's title, with the display unit.
    pub title: &'static str,
    /// Display value = SI value * `per_si`.
    pub per_si: f64,
}

/// Pa to mmHg: 1 mmHg = 133.322 387 415 Pa (the conventional millimetre of mercury, BIPM SI
/// brochure, 9th ed., table 8).
pub const MMHG_PER_PA: f64 = 1.0 / 133.322_387_415;

/// The bladders' plotted quantities, in the order of the blueprint's plots: bladder (gauge)
/// pressure in kPa, contact pressure in mmHg (as clinicians read it), skin displacement in mm
/// and mass flow in mg/s (the study files' unit of the pump flow).
pub const BLADDER_QUANTITIES: [Quantity; 4] = [
    Quantity {
        key: "p",
        title: "bladder pressure (kPa)",
        per_si: 1e-3,
    },
    Quantity {
        key: "pc",
        title: "contact pressure (mmHg)",
        per_si: MMHG_PER_PA,
    },
    Quantity {
        key: "y",
        title: "skin displacement (mm)",
        per_si: 1e3,
    },
    Quantity {
        key: "flow",
        title: "mass flow (mg/s)",
        per_si: 1e6,
    },
];

/// The plot title of the veins' mean tissue pressure.
pub const VEIN_PRESSURE_TITLE: &str = "veins: mean tissue pressure (mmHg)";

/// The bladders' series of `quantity` (`p`, `pc`, `y`, `flow`): `bladders/<quantity>`, one
/// entity holding every bladder's line (instance k - 1 is bladder k), so the quantity's plot
/// shows all bladders whatever the viewer's heuristics.
pub fn bladder_quantity(quantity: &str) -> String {
    format!("bladders/{quantity}")
}

/// The legend name of bladder k (1-based), the same on every plot.
pub fn bladder_name(k: usize) -> String {
    format!("bladder {k}")
}

/// The 3D scene's root.
pub const LIMB: &str = "limb";
/// The limb surface.
pub const SKIN: &str = "limb/skin";
/// The undeformed limb's outline (cuts of the rest surface).
pub const SKIN_REST: &str = "limb/rest_outline";
/// Bladder k's band (1-based).
pub fn band(k: usize) -> String {
    format!("limb/bands/{k}")
}
/// The bladder numbers beside the bands.
pub const BAND_LABELS: &str = "limb/band_numbers";
/// The vein sample points.
pub const VEINS: &str = "limb/veins";
/// The veins' mean tissue pressure over time, mmHg: one entity, one instance per vein.
pub const VEIN_SERIES: &str = "veins";
/// The vein lines' tubes in the limb, one entity per line (`[veins]`).
pub const VEIN_LINES: &str = "limb/vein_lines";
/// Their 3D view's title.
pub const VEIN_LINES_TITLE: &str = "veins: A/A0 (colour) and radius";
/// The vein lines' proximal blood velocity, cm/s, one series per line.
pub const VEIN_VELOCITY: &str = "vein_velocity";
/// Its plot's title.
pub const VEIN_VELOCITY_TITLE: &str = "veins: proximal blood velocity (cm/s)";
/// The colour bar of the skin's colour map (a 2D view of its own).
pub const COLOUR_BAR: &str = "limb/legend";
/// The study summary.
pub const SUMMARY: &str = "summary";

/// The optimiser's progress on `iteration`.
pub const OPTIMISATION: &str = "optimisation";
/// The objective.
pub const OBJECTIVE: &str = "optimisation/objective";
/// The trust radius.
pub const TRUST_RADIUS: &str = "optimisation/trust_radius";
/// The largest relative constraint violation.
pub const MAX_VIOLATION: &str = "optimisation/max_violation";
/// Each target's rms mismatch.
pub const MISMATCH: &str = "optimisation/mismatch";
/// A design variable's line, by the variable's name (`bladders[2].initial_thickness`).
pub fn variable(name: &str) -> String {
    format!("optimisation/variables/{name}")
}
/// A target's achieved and target curves: `fit/<label>/{achieved,target}`.
pub fn fit(label: &str) -> String {
    format!("fit/{label}")
}

/// A sweep's cases.
pub const CASES: &str = "cases";
/// A sweep's parameters over `case`.
pub const CASE_PARAMETERS: &str = "cases/parameters";
/// A sweep's parameter `path` over `case`.
pub fn case_parameter(path: &str) -> String {
    format!("{CASE_PARAMETERS}/{path}")
}
/// A sweep's figure `metric` over `case` (`b<k>_<figure>` for bladder k's).
pub fn case_metric(metric: &str) -> String {
    format!("{CASE_METRICS}/{metric}")
}
/// The root of a sweep's figures.
pub const CASE_METRICS: &str = "cases/metrics";

/// The unit a plot shows an SI quantity in, and the factor from SI to it: lengths in mm,
/// pressures in kPa, mass flows in mg/s (the units of the study files); others as they are.
pub fn display_unit(si_unit: &str) -> (&str, f64) {
    match si_unit {
        "m" => ("mm", 1e3),
        "Pa" => ("kPa", 1e-3),
        "kg/s" => ("mg/s", 1e6),
        other => (other, 1.0),
    }
}
