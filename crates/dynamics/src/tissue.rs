//! The tissue as the integrator sees it: given the elastic loads z on the footprints
//! (Pa; the contact pressure is `pc = z + tau dz/dt`, docs/model.md section 5), the footprints'
//! inward volumes dV(z) and their Jacobian dV/dz.
//!
//! [`Tissue`], a compliance matrix, is the linear case `dV = C z`: the lumped tissue (C
//! diagonal, `C_kk = A_k / K_s,k`) and the linear finite-element tissue (C full). A nonlinear
//! tissue (the large-strain reduced model) is one more implementation; the gas, valves,
//! schedule, events and the integrator stay one code path for all of them
//! ([`crate::simulate::simulate_on`]).

use serde::{Deserialize, Serialize};

/// The loads a tissue model was trained and checked on: each footprint's elastic load in
/// `[0, top_pa]`, rounding (1e-9 of the top) counted inside at both ends. The one definition
/// the integrator's check and the reduced model's own refusal share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadRange {
    /// The largest load, Pa.
    pub top_pa: f64,
}

impl LoadRange {
    /// True when the load `z_pa` lies in the range.
    pub fn contains(&self, z_pa: f64) -> bool {
        z_pa >= -1e-9 * self.top_pa && z_pa <= self.top_pa * (1.0 + 1e-9)
    }
}

/// The tissue as the bladders see it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tissue {
    /// C, row-major n x n, m^3/Pa: inward volume swept under footprint i per pascal on footprint j.
    pub compliance_m3_pa: Vec<f64>,
    /// tau_k of `tau dz/dt + z = pc`, s (0: the tissue follows the load at once).
    pub retardation_s: Vec<f64>,
}

impl Tissue {
    /// The lumped tissue of docs/model.md section 4: `C = diag(A_k / K_s,k)`, `tau_k = C_s,k / K_s,k`.
    pub fn lumped(areas_m2: &[f64], stiffness_pa_m: &[f64], damping_pa_s_m: &[f64]) -> Tissue {
        let n = areas_m2.len();
        let mut c = vec![0.0; n * n];
        for k in 0..n {
            c[k * n + k] = areas_m2[k] / stiffness_pa_m[k];
        }
        Tissue {
            compliance_m3_pa: c,
            retardation_s: (0..n)
                .map(|k| damping_pa_s_m[k] / stiffness_pa_m[k])
                .collect(),
        }
    }
}

/// A tissue under the bladders' footprints.
pub trait TissueResponse: Sync {
    /// Footprints (one per bladder).
    fn footprints(&self) -> usize;
    /// The retardation time tau_k of each footprint's Kelvin-Voigt load, s (0: the tissue
    /// follows the load at once).
    fn retardation_s(&self) -> &[f64];
    /// The inward volumes dV(z) under the footprints at elastic loads `z`, m^3, into `dv`.
    fn volumes(&self, z: &[f64], dv: &mut [f64]);
    /// dV/dz at `z`, row-major n x n, m^3/Pa, into `jac`.
    fn jacobian(&self, z: &[f64], jac: &mut [f64]);
    /// True when the Jacobian does not depend on z (dV = C z): the integrator reads it once.
    fn is_linear(&self) -> bool;
    /// The elastic loads it answers for (None: any). A reduced model is trained over a range
    /// of loads; a run that takes a footprint outside it, above or below, stops with an error
    /// naming the bladder, the time and the range ([`crate::SimError::TissueRange`]).
    fn load_range(&self) -> Option<LoadRange> {
        None
    }
    /// True when reading the Jacobian costs several volume evaluations (a response surface's
    /// derivatives): the integrator's Newton iteration then keeps the factored Jacobian while
    /// it contracts by 100x or more per iteration (a chord method; the residual is exact, so
    /// the loads agree with full Newton's to its tolerance, not bit for bit).
    fn reuse_jacobian(&self) -> bool {
        false
    }
}

impl TissueResponse for Tissue {
    fn footprints(&self) -> usize {
        self.retardation_s.len()
    }
    fn retardation_s(&self) -> &[f64] {
        &self.retardation_s
    }
    /// `dV_i = sum_j C_ij z_j`.
    fn volumes(&self, z: &[f64], dv: &mut [f64]) {
        let n = z.len();
        for (i, v) in dv.iter_mut().enumerate() {
            let row = &self.compliance_m3_pa[i * n..(i + 1) * n];
            *v = row.iter().zip(z).map(|(c, z)| c * z).sum();
        }
    }
    /// C itself.
    fn jacobian(&self, _z: &[f64], jac: &mut [f64]) {
        jac.copy_from_slice(&self.compliance_m3_pa);
    }
    fn is_linear(&self) -> bool {
        true
    }
}
