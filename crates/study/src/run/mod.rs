//! `cuffsim run`: a simulate study's cycle, its figures and its output folder. Every run
//! takes one of two paths: the reduced one ([`reduced`], every tissue model), or the direct
//! coupled stepper on a linear FE tissue ([`direct`]); both give a [`simulation::Simulation`]
//! in memory, whose one writer makes the folder [`report`] describes.

pub mod direct;
pub mod reduced;
pub mod refill;
pub mod report;
pub mod simulation;
