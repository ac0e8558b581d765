//! The veins as a study resolved them: lines through the limb, each a collapsible tube for
//! `cuffsim_veins`, and the blood in them (plain data).

use cuffsim_veins::{Blood, Vein};
use serde::Serialize;

/// One vein line: its points, its stations (the flow's cell centres) and its tube.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VeinLine {
    /// Name, as in the output rows.
    pub name: String,
    /// The line's points, distal to proximal, m.
    pub points_m: Vec<[f64; 3]>,
    /// The stations: cell centres at equal arc lengths, m.
    pub stations_m: Vec<[f64; 3]>,
    /// The tube, its valves and its ends as the flow model takes them.
    pub vein: Vein,
}

/// `[veins]` resolved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResolvedVeins {
    /// Blood.
    pub blood: Blood,
    /// The limb axis' angle above the horizontal, rad.
    pub limb_angle_rad: f64,
    /// Interval of `veins_flow.csv`'s rows, s.
    pub output_interval_s: f64,
    /// The lines.
    pub lines: Vec<VeinLine>,
}
