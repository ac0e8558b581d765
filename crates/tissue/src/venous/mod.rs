//! Venous return over a run: the `[veins]` lines ([`lines`]) stepped by `cuffsim_veins` under
//! the tissue's mean pressure at their stations ([`flow`], after the bladders' cycle), their
//! figures per cycle of the sleeve ([`cycles`]) and `veins_flow.csv` ([`files`]) (docs/model.md
//! section 9).

pub mod clinical;
pub mod cycles;
pub mod error;
pub mod files;
pub mod flow;
pub mod lines;
mod network;
pub mod sensing;
pub mod series;

pub use clinical::{ClinicalCycle, ClinicalFigures, SenseWeights};
pub use cycles::{
    SleeveCycle, TimedCycle, VeinFigures, VenousCycleFigures, sleeve_cycles,
    sleeve_cycles_with_compression,
};
pub use flow::{LineSeries, VenousError, VenousRun, run_on_tissue};
pub use lines::{ResolvedVeins, VeinLine, VeinNode};
pub use sensing::{SensedRefill, sense_refill};
