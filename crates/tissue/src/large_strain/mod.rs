//! The large-strain tissue, bottom up: the [`full_order`] tissue (a static equilibrium of the
//! whole mesh per volume asked), the reduced model's [`response`] surface the integrator
//! reads, a [`cycle`] on either, and the models [`shared`] by the runs of a sweep or an
//! optimisation.

pub mod cycle;
pub mod full_order;
pub mod response;
pub mod shared;

pub use response::{LargeStrainResponse, LargeStrainSummary};
