//! A reduced-order model of the large-strain tissue (docs/model.md section 5): the
//! footprint volumes V(z) under elastic loads z and their Jacobian dV/dz at the cost of a small
//! dense Newton solve, built once per tissue from the full-order problem of [`crate::finite_strain::newton`].
//!
//! 1. **Basis.** The linear responses `psi_k = K0^-1 (-b_k(X))` to a unit pressure on each
//!    footprint, and their static derivatives `theta_ij`, the second-order terms of the static
//!    map `u(z) = sum_k z_k psi_k + 1/2 sum_ij z_i z_j theta_ij + ...`. Differentiating
//!    `R(u(z), z) = f_int(u) + sum_k z_k b_k(u) = 0` twice at rest gives
//!    `K0 theta_ij = -(D2 f_int[psi_i, psi_j] + Db_i psi_j + Db_j psi_i)`: n + n(n+1)/2 solves
//!    with the one factorisation of the tangent at rest, `D2 f_int` by central differences of
//!    the element tangents along each `psi_j`. Orthonormalised to Phi (m columns; the mixed
//!    form's pressures weighted into metres, as the Newton norm weights them into newtons).
//! 2. **Galerkin projection** of R onto `u = Phi q`:
//!    - the linear internal force `K0 u` exactly, `Phi^T K0 Phi`;
//!    - the remainder `f_int(u) - K0 u` hyper-reduced by energy-conserving sampling and
//!      weighting (ECSW, Farhat, Avery, Chapman and Cortial 2014): a few elements with weights
//!      `w_e >= 0`, from a non-negative least-squares fit of the elements' projected remainders
//!      to their sum over training states (the basis' own second-order states at pressures
//!      across the range). At a vanishing load the model is the linear Galerkin model, which
//!      reproduces the compliance exactly since every `psi_k` is in the basis;
//!    - the follower load: `b_k(x)` is quadratic in the deformed coordinates, so
//!      `Phi^T b_k(Phi q) = c_k + D_k q + 1/2 E_k[q, q]` exactly, from the skin faces once.
//! 3. **Volumes.** [`crate::finite_strain::domain::Domain::footprint_volumes`] is exactly cubic in the nodal displacements,
//!    so `V_k(Phi q) = a_k . q + 1/2 q^T B_k q + 1/6 T_k[q, q, q]` exactly; the coefficients
//!    come from its values at the points `h (e_a + e_b + e_c)` by mixed differences, which are
//!    exact for a cubic.
//! 4. **Online**, Newton on the m reduced unknowns gives q(z), and
//!    `dV/dz = -G^T T^-1 L` with `G` the volumes' gradients in q, `T` the reduced tangent and
//!    `L = dR/dz` (the projected loads).
//! 5. **Stress at a point** (a vein's stations): F at a point is affine in the
//!    element's displacements, so a [`StressProbe`] keeps `F(q) = F0 + dF/dq q` (9 x m, from
//!    Phi's rows over the element) and, in the mixed form, the pressure's row there: the
//!    Cauchy stress at q costs 10 dot products and the law, not the state on the whole mesh.
//!
//! The files follow the stages: `model` (the types), `basis` (1), `projection` and `training`
//! (2; the fit in `nnls`), `build` (1 to 3 in order), `online` (4, 5), `tabulate` (the
//! response surface of [`response_surface`]), and `linalg` beneath them.

mod basis;
mod build;
mod linalg;
mod model;
mod nnls;
mod online;
mod projection;
pub mod response_surface;
mod tabulate;
mod training;

pub use build::build;
pub use model::{
    OfflineStages, ReducedError, ReducedModel, ReducedReport, ReducedSettings, ReducedState,
    StressProbe,
};
pub use tabulate::SurfaceReport;
