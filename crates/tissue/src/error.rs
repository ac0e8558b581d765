//! Why a tissue could not be built or could not carry a cycle. Input problems (exit code 2)
//! are told apart from failed computations (exit code 1) by [`TissueError::is_input`].

use cuffsim_dynamics::SimError;
use cuffsim_fem::finite_strain::newton::LoadError;
use cuffsim_mesh::MeshError;

/// Why the tissue could not be reduced.
#[derive(Debug, thiserror::Error)]
pub enum TissueError {
    /// The geometry cannot be meshed (an input problem).
    #[error("mesh: {0}")]
    Mesh(#[from] MeshError),
    /// The FE problem failed.
    #[error("tissue model: {0}")]
    Fem(#[from] cuffsim_fem::FemError),
    /// A vein point is outside the tissue.
    #[error("vein `{0}` at ({1:.4}, {2:.4}, {3:.4}) m is not inside the tissue")]
    VeinOutside(String, f64, f64, f64),
    /// The study asks the tissue for what it cannot give (an input problem).
    #[error("{0}")]
    Unsupported(String),
    /// A reduced large-strain model could not be built (a training solve failed).
    #[error("large-strain model: {0}")]
    LargeStrain(String),
}

impl TissueError {
    /// Whether the study's input is at fault (the geometry cannot be meshed, a vein point is
    /// outside the tissue, a material or a support the problem cannot take) rather than the
    /// computation: the command line's exit code 2 against 1.
    pub fn is_input(&self) -> bool {
        use cuffsim_fem::FemError;
        match self {
            TissueError::Mesh(_) | TissueError::VeinOutside(..) | TissueError::Unsupported(_) => {
                true
            }
            TissueError::Fem(e) => matches!(e, FemError::Material(_) | FemError::Unconstrained(_)),
            TissueError::LargeStrain(_) => false,
        }
    }
}

/// Why a cycle on a tissue produced no trajectory.
#[derive(Debug, thiserror::Error)]
pub enum CycleError {
    /// The integrator failed.
    #[error("simulation failed: {0}")]
    Simulation(#[from] SimError),
    /// The tissue could not be built.
    #[error("{0}")]
    Tissue(#[from] TissueError),
    /// The large-strain tissue could not carry the load (an element inverts, Newton does not
    /// converge, the tangent loses definiteness, a load leaves the model's range): the message
    /// names the load and what to change.
    #[error("large-strain load: {0}")]
    Load(String),
}

impl From<LoadError> for CycleError {
    /// An element that inverts, a step that does not converge or a tangent that loses
    /// definiteness is a failed run (exit 1); a problem that cannot be set up keeps its own
    /// kind.
    fn from(e: LoadError) -> Self {
        match e {
            LoadError::Fem(e) => CycleError::Tissue(TissueError::Fem(e)),
            other => CycleError::Load(other.to_string()),
        }
    }
}
