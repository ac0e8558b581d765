//! Batch design studies (study kind `sweep`): a base study and varied parameters addressed by
//! their path in the study file, as a grid, a list of cases or a seeded Latin hypercube; run in
//! parallel with rayon, resumable (`--resume`, cases matched by a content hash of the resolved
//! case) and shardable (`--shard I/N`, joined by [`merge`]); `cases.csv` and plots.
//!
//! FE cases that differ only in the tissue's Young's modulus (or in anything but the tissue)
//! share one factorisation at unit modulus (C scales as 1/E for a homogeneous tissue on a rigid
//! bone); single runs take the same path, so a sweep's rows equal single runs bit for bit.

#![forbid(unsafe_code)]

pub mod plot;
pub mod records;
pub mod run;
pub mod spec;

pub use records::{CaseResult, Manifest};

/// The sources of the sweep file's schema, for the study-file reference
/// (`cuffsim_study::keys`).
pub const SCHEMA: &[&str] = &[include_str!("spec.rs")];
pub use run::{Prepared, Report, SweepError, SweepOptions, merge, prepare, prepare_text, run};
