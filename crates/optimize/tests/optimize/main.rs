//! Integration tests of the optimiser: constraints honoured and known designs recovered.
//!
//! One binary for all of them, so the test build links the dependency graph once; each
//! module is one subject (`cargo test --test optimize <module>::` runs one).

mod common;

mod constraints;
mod recovery;
