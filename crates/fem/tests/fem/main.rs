//! Integration tests of the FE crate against analytic solutions, an independent radial ODE and converged references.
//!
//! One binary for all of them, so the test build links the dependency graph once; each
//! module is one subject (`cargo test --test fem <module>::` runs one).

mod common;

mod axisym;
mod lame;
mod large_strain;
mod large_strain_axisym;
mod lumped_limit;
mod reduced;
mod verification;
