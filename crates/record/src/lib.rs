//! Rerun recordings of cuffsim results, over plain data (times, series, surfaces), so every
//! study kind logs through the same few functions:
//!
//! - [`sink`]: where a recording goes (`recording.rrd`, a running viewer, a spawned one), and
//!   the warnings when a viewer cannot be reached;
//! - [`series`]: scalar time series with named, coloured lines, one entity per line or one per
//!   group of lines (the bladders' p, pc, y, flow; an optimiser's objective on its `iteration`
//!   timeline; a sweep's metrics on `case`);
//! - [`columns`]: component columns straight from flat buffers (the large sends);
//! - [`scene`]: the limb surface as a deforming `Mesh3D` coloured by skin displacement with
//!   its undeformed outline and a colour bar, the bladder bands in their bladders' colours,
//!   and sample points;
//! - [`blueprint`]: the layout each kind of recording opens on (its Rerun blueprint);
//! - [`colour`]: the colour map.
//!
//! Entity paths and timelines are listed in [`paths`]; tests decode recordings against them.

#![forbid(unsafe_code)]

pub mod blueprint;
pub mod colour;
pub mod columns;
mod error;
pub mod paths;
pub mod scene;
pub mod series;
pub mod sink;

pub use error::RecordError;
pub use sink::{Recorder, Viewer};
