//! What every discretisation of the tissue shares: its unknowns and supports, the node
//! ordering, one sparse factorisation, and the one driver ([`system::reduce`]) that turns an
//! [`system::ElementSystem`] into the footprints' compliance.

pub mod dofs;
pub mod factor;
pub mod mixed;
pub mod ordering;
pub mod reduction;
pub mod system;
pub mod topology;

pub use dofs::{Dofs, EndCondition, Supports};
pub use factor::{
    Factorization, Method, factor_flops, factorize, factorize_relaxed, factorize_with,
};
pub use ordering::{Fill, Ordering, fill_for, node_order};
pub use reduction::{
    Formulation, MIXED_FROM_NU, MixedPrecisionStats, Precision, ReductionOptions, SolveStats,
    TissueCompliance,
};
pub use system::{ElementSystem, assemble_system, reduce};
pub use topology::{OnMesh, Topology};
