//! The linear finite-element tissue, in the order a run uses it: its [`reduction`] at unit
//! modulus (the compliance, the unit-load fields, the vein samples), the [`figures`] a run
//! reports of it, and its [`files`].

pub mod figures;
pub mod files;
pub mod reduction;

pub use crate::mesh::FeMesh;
pub use reduction::{FeReduction, ReductionKey, VeinStress};
