//! Small-strain linear elasticity of the limb tissue (MODEL.md section 5) on 10-node
//! tetrahedra: element matrices, assembly in parallel, supports, footprint loads, one sparse
//! Cholesky factorisation with faer, and the compliance matrix C of the bladder footprints.
//!
//! Units: SI (m, Pa, m^3/Pa).

#![forbid(unsafe_code)]

pub mod axisym;
pub mod domain;
pub mod element;
pub mod finite;
pub mod finite_axisym;
pub mod hyperelastic;
pub mod load;
pub mod mixed;
mod nnls;
pub mod quadrature;
pub mod reduced;
pub mod response_surface;
pub mod sample;
pub mod solid;
pub mod strain;
pub mod system;

pub use element::Material;
pub use solid::{
    EndCondition, Formulation, Ordering, ReductionOptions, Supports, TissueCompliance, compliance,
};

/// Why a tissue problem could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FemError {
    /// A support is missing: the problem is singular.
    #[error("the tissue problem is singular: {0}")]
    Unconstrained(String),
    /// The factorisation found the matrix indefinite.
    #[error("{0}")]
    NotPositiveDefinite(String),
    /// A material is not physical.
    #[error("invalid material: {0}")]
    Material(String),
    /// The sparse solver failed otherwise.
    #[error("sparse solver: {0}")]
    Solver(String),
}
