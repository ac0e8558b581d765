//! The veins as a study resolved them: lines through the limb, each a collapsible tube for
//! `cuffsim_veins`, and the blood in them (plain data).

use cuffsim_veins::{Blood, Joint, NodeKind, Vein};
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
    /// The line lies beyond the modelled tissue (the thigh above a calf): its external
    /// pressure is zero and its stations are not looked up in the tissue.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub outside_tissue: bool,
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
    /// A network's longest step over samples whose external pressures hold still, s.
    pub max_step_s: f64,
    /// The lines.
    pub lines: Vec<VeinLine>,
    /// Where line ends meet: junctions and sinuses (none: every line on its own).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub nodes: Vec<VeinNode>,
    /// Which line end meets which node.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub joints: Vec<Joint>,
    /// The line whose proximal end the clinical figures' velocities are read at, by index.
    pub measured_line: usize,
}

impl ResolvedVeins {
    /// Whether line `l`'s proximal end is free: it drains to its own outlet (the central
    /// veins), not into a node.
    pub fn drains_out(&self, l: usize) -> bool {
        !(self.joints.iter()).any(|j| j.line == l && j.end == cuffsim_veins::End::Proximal)
    }
}

/// A node of the network: a junction or a sinus.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VeinNode {
    /// Name, as the lines' `from` and `to` give it.
    pub name: String,
    /// What it is.
    pub kind: NodeKind,
    /// A sinus' centre, where its external pressure is the tissue's, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub point_m: Option<[f64; 3]>,
    /// The bladder, 0-based (`bladder_index` in `resolved.json`; the study file numbers them
    /// from 1), whose contact pressure is a sinus' external pressure, for a sinus without a
    /// centre in the tissue.
    #[serde(rename = "bladder_index", skip_serializing_if = "Option::is_none")]
    pub bladder: Option<usize>,
    /// A sinus beyond the modelled tissue: no external pressure, and not in the limb's venous
    /// volume (the clinical figures' volume refill and ejection fraction).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub outside_tissue: bool,
}

impl VeinNode {
    /// Whether the node is a sinus, with an external pressure of its own (its centre's, its
    /// bladder's, or none beyond the tissue; a junction has none).
    pub fn is_sinus(&self) -> bool {
        matches!(self.kind, NodeKind::Sinus(_))
    }
}
