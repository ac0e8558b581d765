//! End-to-end tests of the `cuffsim` binary: its subcommands run on study files in temporary folders.
//!
//! One binary for all of them, so the test build links the dependency graph once; each
//! module is one subject (`cargo test --test cuffsim <module>::` runs one).

mod common;

mod calf;
mod cli;
mod docs;
mod foot;
mod keys;
mod load;
mod optimize;
mod recording;
mod sweep;
mod veins;
