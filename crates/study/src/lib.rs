//! Study files: the TOML schema, units, resolution to SI with located errors, and the
//! commands over a resolved study (`run`, `compliance`, `load`) with their output folders
//! (`resolved.json`, `timeseries.csv`, `summary.json`, ...). The tissue's physics is
//! `cuffsim-tissue`'s; this crate says what a study file asks of it and writes what it gives.
//!
//! The modules, bottom up: `units`, `schema`, `error` (located input errors), `assets` and
//! `context` (what the section resolvers share), the sections' resolvers (`limb`,
//! `sections`, `veins_section`, `tissue_material`, `tissue_section`), `resolve` (the whole
//! study), `in_place` and `document` (studies edited by sweeps and optimisers), `output`,
//! `venous` and `recording` (what a run writes), and the commands: `run`, `compliance`,
//! `load`.

#![forbid(unsafe_code)]

mod assets;
pub mod compliance;
mod context;
pub mod document;
pub mod error;
pub mod files;
pub mod in_place;
pub mod keys;
mod kind;
pub mod limb;
pub mod load;
pub mod output;
pub mod recording;
pub mod resolve;
pub mod run;
mod run_error;
pub mod schema;
mod sections;
pub mod tissue_material;
mod tissue_section;
pub mod units;
pub mod veins_network;
pub mod veins_section;
pub mod venous;

pub use assets::Assets;
pub use compliance::{ComplianceReport, compliance};
pub use error::InputError;
pub use kind::study_kind;
pub use resolve::{ResolvedStudy, resolve_file, resolve_str, resolve_str_with};
pub use run::direct::simulate_direct;
pub use run::reduced::{run, run_with, simulate};
pub use run::report::{Recording, RunReport};
pub use run::simulation::Simulation;
pub use run_error::RunError;
