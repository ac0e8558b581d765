//! Finite-strain (large-strain) elasticity of the limb (docs/model.md section 5): the hyperelastic
//! laws, the 10-node tetrahedron and the axisymmetric triangle in total-Lagrangian form with
//! follower pressure on the skin, the meshes as one [`domain::Domain`], the exact footprint
//! volumes, and Newton's method for the static load ([`newton`]).

pub mod axisym;
pub mod domain;
pub mod hyperelastic;
pub mod newton;
mod skin_volume;
pub mod tet;
