//! The reduced system of cuffsim (docs/model.md sections 4 and 5): bladders with gas, wall and shell
//! on a tissue known only through its compliance matrix, integrated over the valve schedule.
//!
//! One integrator serves the lumped tissue (C diagonal) and the finite-element tissue (C full):
//! the FE results regress against the lumped ones through the same code path.

#![forbid(unsafe_code)]

pub mod network;
pub mod series;
pub mod simulate;
mod small_dense;
pub mod summary;
pub mod tissue;

pub use network::{Bladder, Network, NetworkError, ShellReading, WallAndShell};
pub use simulate::{
    BladderSeries, EventKind, EventRecord, IntegrationSettings, RunStats, SimError, Trajectory,
    simulate, simulate_on,
};
pub use summary::{BladderFigures, CycleFigures, summarise};
pub use tissue::{LoadRange, Tissue, TissueResponse};
