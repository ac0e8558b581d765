//! The limb tissue by finite elements (docs/model.md section 5), in layers, each using only those
//! listed before it:
//!
//! - [`error`], [`material`] and [`quadrature`]: the failures, the small-strain material and
//!   the integration rules every layer shares;
//! - [`assembly`]: unknowns and supports, node ordering, one sparse Cholesky factorisation
//!   with faer, and the one driver from an element system to the footprints' compliance
//!   `C = B K^-1 B^T`;
//! - [`small_strain`]: linear elasticity on 10-node tetrahedra and axisymmetric 6-node
//!   triangles, displacement and mixed forms, and the fields' strains and stresses;
//! - [`finite_strain`]: hyperelastic laws, the same elements at large strain with follower
//!   pressure, and Newton's method for the static load;
//! - [`reduced`]: the reduced-order large-strain model (basis, hyper-reduction, exact volumes,
//!   the response surface over the loads) that the bladder integrator runs on.
//!
//! Units: SI (m, Pa, m^3/Pa).

#![forbid(unsafe_code)]

pub mod assembly;
mod axisym_geometry;
pub mod error;
pub mod finite_strain;
pub mod material;
pub mod quadrature;
pub mod reduced;
pub mod small_strain;

pub use assembly::{
    EndCondition, Formulation, Ordering, Precision, ReductionOptions, Supports, TissueCompliance,
};
pub use error::FemError;
pub use material::Material;
pub use small_strain::compliance::compliance;
