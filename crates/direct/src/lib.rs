//! The direct coupled time-stepper (docs/model.md section 5, last paragraph): the whole FE
//! displacement field and every bladder's gas advanced together, as a general FE code would run
//! it, with nothing shared with the reduced path (compliance matrix, reduced integrator) but the
//! element assembly. It is the independent cross-check of the reduced path and the honest
//! baseline for its speed.
//!
//! Unknowns: the gas masses m_k (isothermal gas) and the free displacements u. With
//! `dV_k = -b_k^T u` (the inward volume swept by footprint k) and
//! `pc_k = p_k - w_k dV_k - c_k d(dV_k)/dt` (`w_k = K_w,k / A_k`, `c_k = C_a,k / A_k`), the
//! Kelvin-Voigt tissue `K (u + tau du/dt) = -sum_k pc_k b_k` and the gas give
//!
//! ```text
//!     dm_k/dt                               = q_k(t, p_k)
//!     (tau K + sum_k c_k b_k b_k^T) du/dt   = -K u - sum_k (p_k + w_k b_k^T u) b_k
//!     p_k = p(m_k, V0_k + dV_k)             (ideal gas with the shell, docs/model.md section 1)
//! ```
//!
//! a system `M y' = F(t, y)` with a constant, possibly singular M (tau = 0 and no wall
//! damping: the displacement is algebraic, an index-1 system). [`sdirk`] integrates it with
//! error control on the gas masses and the bladder volumes; each implicit stage is solved by
//! Newton's method on all unknowns, the gas increments eliminated so each Newton step is one
//! [`pcg`] solve with the symmetric positive definite operator
//! `S = (tau + h gamma) K + sum_k sigma_k b_k b_k^T`, preconditioned by a Cholesky
//! factorisation of K (S is K plus a rank-n term, so CG needs about n + 1 iterations).
//!
//! Contact is unilateral as in the reduced integrator (for bladders without a rate term,
//! several on the tissue, with a wall stiffness): where `p_k - w_k dV_k` would turn tensile
//! the skin has left bladder k, which then loads the tissue with nothing and holds its gas by
//! its wall alone (`V_base = V0 + p / w`); the Newton matrix drops its rank-one term.

#![forbid(unsafe_code)]

pub mod pcg;
pub mod sdirk;
mod stepper;

pub use stepper::{
    DirectError, DirectProblem, DirectRun, DirectSettings, DirectStats, simulate_direct,
};
