//! Integration tests of study resolution and of its tissue models against each other.
//!
//! One binary for all of them, so the test build links the dependency graph once; each
//! module is one subject (`cargo test --test study <module>::` runs one).

mod direct_vs_reduced;
mod fe_vs_lumped;
mod large_strain_veins;
mod leg_shapes;
mod mixed_precision;
mod resolve;
mod sleeve_cycles;
mod tissue_cache;
