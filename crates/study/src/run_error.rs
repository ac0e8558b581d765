//! Why a run, a load or a compliance produced no results, and whether the input is at fault
//! (exit code 2) or the computation (exit code 1).

use cuffsim_dynamics::SimError;
use cuffsim_tissue::venous;
use cuffsim_tissue::{CycleError, TissueError};
use std::path::PathBuf;

/// Why a run produced no results.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulation failed.
    #[error("simulation failed: {0}")]
    Simulation(#[from] SimError),
    /// The tissue could not be reduced.
    #[error("{0}")]
    Tissue(#[from] TissueError),
    /// The vein flow (a line outside the tissue is the input's fault; a flow that cannot be
    /// stepped the computation's).
    #[error("venous return: {0}")]
    Veins(#[from] venous::VenousError),
    /// The direct coupled stepper failed.
    #[error("direct stepper: {0}")]
    Direct(#[from] cuffsim_direct::DirectError),
    /// The Rerun recording could not be written.
    #[error("{0}")]
    Recording(#[from] cuffsim_record::RecordError),
    /// The large-strain tissue could not carry the load (an element inverts, Newton does not
    /// converge, the tangent loses definiteness): the message names the load level and the
    /// element.
    #[error("large-strain load: {0}")]
    Load(String),
    /// A refill-timed probe asked for a tissue its caller had not prepared (a reduction or a
    /// large-strain model a sweep's or an optimiser's design left out).
    #[error(
        "the refill-timed probe's tissue was not prepared (its reduction or large-strain model)"
    )]
    Unprepared,
    /// Writing the output failed.
    #[error("cannot write the results to {path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl RunError {
    /// Whether the study's input is at fault rather than the run (exit code 2 against 1):
    /// an FE tissue that cannot be meshed, a vein outside it, a material or support the
    /// problem cannot take ([`TissueError::is_input`]).
    pub fn is_input(&self) -> bool {
        match self {
            RunError::Tissue(e) => e.is_input(),
            RunError::Veins(e) => matches!(
                e,
                venous::VenousError::Outside(..)
                    | venous::VenousError::SinusOutside(..)
                    | venous::VenousError::InRod(..)
                    | venous::VenousError::SinusInRod(..)
                    | venous::VenousError::NotRefilled { .. }
                    | venous::VenousError::Sensing { .. }
            ),
            _ => false,
        }
    }
}

impl From<CycleError> for RunError {
    fn from(e: CycleError) -> Self {
        match e {
            CycleError::Simulation(e) => RunError::Simulation(e),
            CycleError::Tissue(e) => RunError::Tissue(e),
            CycleError::Load(why) => RunError::Load(why),
        }
    }
}
