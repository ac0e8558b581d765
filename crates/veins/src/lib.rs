//! Venous return (docs/model.md section 9): one-dimensional flow of blood in collapsible veins,
//! squeezed by the tissue pressure a sleeve produces.
//!
//! A vein is a line through the limb from its distal to its proximal end ([`Vein`]): a tube
//! whose area follows Shapiro's tube law ([`TubeLaw`]) through collapse, with Poiseuille
//! friction, optional gravity (posture), one-way valves ([`ValveLaw`]), venules feeding its
//! distal end and the femoral or popliteal vein taking its proximal outflow. [`VeinFlow`]
//! steps it implicitly on a staggered finite-volume grid, robust where the tube collapses and
//! the flow limits (choking, speed index u/c -> 1).
//!
//! The coupling to the tissue is one-way: the external pressure at each station is the
//! tissue's mean pressure there (given per cell to each step), and the vein's collapse does not
//! change the tissue's stress.

#![forbid(unsafe_code)]

pub mod blood;
pub mod flow;
pub mod line;
pub mod network;
mod stepping;
pub mod tridiagonal;
pub mod tube_law;

pub use blood::Blood;
pub use flow::{Advance, Settings, State, StepReport, VeinFlow};
pub use line::{Inlet, Outlet, ValveLaw, Vein};
pub use network::{
    End, Joint, NetworkAdvance, NetworkFlow, NetworkReport, NetworkState, NodeKind, SinusLaw,
};
pub use tube_law::TubeLaw;

/// Why a vein could not be set up or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VeinError {
    /// A non-physical vein, blood or discretisation: the sentence names the field.
    #[error("{0}")]
    Invalid(String),
    /// Newton did not converge within the step (a smaller step may).
    #[error(
        "Newton did not converge in {iterations} iterations (last update {update:.1e} of the scales)"
    )]
    NotConverged {
        /// Iterations taken.
        iterations: usize,
        /// The last scaled update.
        update: f64,
    },
    /// The valves kept turning: each state tried was contradicted by its solution.
    #[error("the valves did not settle open or closed within the step")]
    ValvesUnsettled,
    /// The step's Jacobian had no pivot in a column.
    #[error("the step's Jacobian is singular at unknown {column}")]
    Singular {
        /// The column.
        column: usize,
    },
}
