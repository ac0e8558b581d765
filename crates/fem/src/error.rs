//! Why a tissue problem could not be solved.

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
