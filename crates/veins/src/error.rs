//! Why a vein or a network could not be set up or stepped.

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
