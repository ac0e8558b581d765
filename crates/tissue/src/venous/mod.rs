//! Venous return over a run: the `[veins]` lines ([`lines`]) stepped by `cuffsim_veins` under
//! the tissue's mean pressure at their stations ([`flow`], after the bladders' cycle), their
//! figures per cycle of the sleeve ([`cycles`]) and `veins_flow.csv` ([`files`]) (docs/model.md
//! section 9).

pub mod cycles;
pub mod files;
pub mod flow;
pub mod lines;

pub use cycles::{SleeveCycle, VeinFigures, VenousCycleFigures, sleeve_cycles};
pub use flow::{LineSeries, VenousError, run_on_tissue};
pub use lines::{ResolvedVeins, VeinLine};
