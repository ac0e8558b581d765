//! Design optimisation (study kind `optimize`) and calibration (study kind `calibrate`)
//! over study-file parameters: a trust-region Gauss-Newton / SQP loop whose convex subproblems
//! Clarabel solves (docs/model.md section 6).
//!
//! The pieces, in the order data flows through them:
//! - [`spec`]: the study file, resolved into a [`Problem`] (variables, targets or a measured
//!   record, constraints, scenarios), every input error located;
//! - [`variables`]: the scaled coordinate xi in [0, 1] of each variable and how a design is
//!   written into a study document;
//! - [`model`]: a design simulated per scenario (FE tissue factorised once at unit E and scaled)
//!   and turned into residuals and constraint values;
//! - [`trust_region`]: the loop, generic over any [`trust_region::Evaluator`];
//! - [`subproblem`]: the QP / SOCP of one iteration, solved by Clarabel;
//! - [`venous`]: goals and limits on the venous figures of the base study's `[veins]`;
//! - [`identifiability`]: undetermined combinations and confidence intervals;
//! - [`run`]: the outputs (`optimized.toml`, `history.csv`, `summary.json`, `fit.csv`).

#![forbid(unsafe_code)]

pub mod identifiability;
pub mod model;
pub mod run;
pub mod spec;
pub mod subproblem;
pub mod trust_region;
pub mod variables;
pub mod venous;

/// The sources of the optimize and calibrate files' schema, for the study-file reference
/// (`cuffsim_study::keys`).
pub const SCHEMA: &[&str] = &[
    include_str!("spec.rs"),
    include_str!("venous.rs"),
    include_str!("variables.rs"),
    include_str!("subproblem.rs"),
];

pub use run::{OptimizeError, OptimizeOptions, OptimizeSummary, Report, run};
pub use spec::{Kind, Problem, prepare};
