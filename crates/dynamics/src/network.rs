//! The reduced chamber network of docs/model.md section 5: n bladders (gas, wall, shell, valves) on a
//! tissue described only by its compliance matrix C and retardation times.
//!
//! The lumped tissue of docs/model.md section 4 is the case `C = diag(A_k / K_s,k)`,
//! `tau_k = C_s,k / K_s,k`; a finite-element tissue supplies a full, symmetric C and one tau.

use crate::tissue::{Tissue, TissueResponse};
use cuffsim_pneumatics::{Air, IsoReference, Schedule, Valving};
use serde::{Deserialize, Serialize};

/// How the textile shell enters the structure (docs/model.md section 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ShellReading {
    /// The shell is hoop-stretched by the gas: its stretch adds volume `A p / K_sh`, and only
    /// the bladder wall K_a resists the skin displacement. The physically founded default.
    #[default]
    Series,
    /// The paper's "no displacement between bladder and shell": wall and shell act together on
    /// the skin displacement, `K_w = K_a + K_sh`, and the shell adds no volume.
    Laminated,
}

/// The wall stiffness on the skin displacement and the shell's volume compliance of one reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallAndShell {
    /// K_w, Pa/m: `pc = p - K_w y - ...`.
    pub wall_stiffness_pa_m: f64,
    /// s, m^3/Pa: `V_shell = s p`.
    pub shell_compliance_m3_pa: f64,
}

impl ShellReading {
    /// K_w and s for bladder-wall stiffness `ka_pa_m`, shell stiffness `ksh_pa_m` (both per
    /// area, Pa/m) on a footprint of `area_m2`.
    pub fn wall_and_shell(self, ka_pa_m: f64, ksh_pa_m: f64, area_m2: f64) -> WallAndShell {
        match self {
            ShellReading::Series => WallAndShell {
                wall_stiffness_pa_m: ka_pa_m,
                shell_compliance_m3_pa: area_m2 / ksh_pa_m,
            },
            ShellReading::Laminated => WallAndShell {
                wall_stiffness_pa_m: ka_pa_m + ksh_pa_m,
                shell_compliance_m3_pa: 0.0,
            },
        }
    }
}

/// One bladder of the sleeve, everything in SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bladder {
    /// Footprint area A on the skin, m^2.
    pub area_m2: f64,
    /// V0 = A h0 + V_dead, the gas volume at rest, m^3.
    pub initial_volume_m3: f64,
    /// K_w, Pa/m, acting on the skin displacement y (after the shell reading).
    pub wall_stiffness_pa_m: f64,
    /// C_a, Pa s/m, acting on dy/dt.
    pub wall_damping_pa_s_m: f64,
    /// s = A / K_sh in the series reading (0 in the laminated one), m^3/Pa.
    pub shell_compliance_m3_pa: f64,
    /// Phase timing.
    pub schedule: Schedule,
    /// Pump, supply and valves.
    pub valving: Valving,
}

/// A structural problem with a network, found before any integration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NetworkError {
    /// Sizes of the parts disagree.
    #[error("the tissue has {tissue} entries for {bladders} bladders")]
    SizeMismatch {
        /// Number of bladders.
        bladders: usize,
        /// Length found in the tissue description.
        tissue: usize,
    },
    /// C is not symmetric or has a non-positive diagonal.
    #[error("the compliance matrix is not symmetric positive: {0}")]
    NotSpd(String),
    /// A combination the reduced integrator does not handle.
    #[error("{0}")]
    Unsupported(String),
}

/// The whole reduced system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Network {
    /// Air and ambient.
    pub air: Air,
    /// ISO 6358 reference conditions.
    pub reference: IsoReference,
    /// The bladders, numbered 1..n in outputs.
    pub bladders: Vec<Bladder>,
    /// The tissue under them.
    pub tissue: Tissue,
}

impl Network {
    /// Number of bladders.
    pub fn len(&self) -> usize {
        self.bladders.len()
    }

    /// True when there are no bladders.
    pub fn is_empty(&self) -> bool {
        self.bladders.is_empty()
    }

    /// C_ij, m^3/Pa.
    pub fn compliance(&self, i: usize, j: usize) -> f64 {
        self.tissue.compliance_m3_pa[i * self.len() + j]
    }

    /// Check the structure: sizes, symmetry and positivity of C, and that every bladder's
    /// mechanics is either differential or algebraic in a way the integrator can split.
    pub fn validate(&self) -> Result<(), NetworkError> {
        let n = self.len();
        if self.tissue.compliance_m3_pa.len() != n * n {
            return Err(NetworkError::SizeMismatch {
                bladders: n,
                tissue: self.tissue.compliance_m3_pa.len(),
            });
        }
        self.validate_with(&self.tissue)
    }

    /// [`Network::validate`] for the bladders on `tissue` (in place of [`Network::tissue`]):
    /// its size, and its Jacobian at rest (the compliance at rest) symmetric with a positive
    /// diagonal.
    pub fn validate_with(&self, tissue: &dyn TissueResponse) -> Result<(), NetworkError> {
        let n = self.len();
        if tissue.footprints() != n || tissue.retardation_s().len() != n {
            return Err(NetworkError::SizeMismatch {
                bladders: n,
                tissue: tissue.retardation_s().len(),
            });
        }
        let mut c0 = vec![0.0; n * n];
        tissue.jacobian(&vec![0.0; n], &mut c0);
        let compliance = |i: usize, j: usize| c0[i * n + j];
        for i in 0..n {
            if !(compliance(i, i) > 0.0) {
                return Err(NetworkError::NotSpd(format!(
                    "C[{0}][{0}] = {1:e} m^3/Pa is not positive",
                    i + 1,
                    compliance(i, i)
                )));
            }
            for j in 0..i {
                let (a, b) = (compliance(i, j), compliance(j, i));
                if (a - b).abs() > 1e-9 * (compliance(i, i) * compliance(j, j)).sqrt() {
                    return Err(NetworkError::NotSpd(format!(
                        "C[{}][{}] = {a:e} differs from C[{}][{}] = {b:e}",
                        i + 1,
                        j + 1,
                        j + 1,
                        i + 1
                    )));
                }
            }
        }
        // A damped wall next to an undamped, instantly following neighbour would make the
        // neighbour's algebraic load depend on the damped one's rate: not split here.
        let algebraic = |k: usize| {
            tissue.retardation_s()[k] == 0.0 && self.bladders[k].wall_damping_pa_s_m == 0.0
        };
        // Unilateral contact reads the skin's gap from the wall's spring, -w / K_w: without a
        // wall stiffness a lifted bladder has no gap, and its contact pressure would stay its
        // gas pressure, tensile, where the skin pulls away (docs/model.md section 5, contact).
        for k in (0..n).filter(|&k| algebraic(k)) {
            if !(self.bladders[k].wall_stiffness_pa_m > 0.0)
                && let Some(j) = (0..n).find(|&j| j != k && algebraic(j) && compliance(k, j) != 0.0)
            {
                return Err(NetworkError::Unsupported(format!(
                    "bladder {} has no wall stiffness (K_w = {} Pa/m) and is coupled through the                      tissue to bladder {}: unilateral contact (the skin lifting off a bladder its                      neighbours' loads pull away from) needs a positive K_w, bladders.wall_stiffness                      (+ shell_stiffness in the laminated reading)",
                    k + 1,
                    self.bladders[k].wall_stiffness_pa_m,
                    j + 1
                )));
            }
        }
        for k in 0..n {
            if self.bladders[k].wall_damping_pa_s_m > 0.0 {
                for j in 0..n {
                    if j != k && algebraic(j) && compliance(k, j) != 0.0 {
                        return Err(NetworkError::Unsupported(format!(
                            "bladder {} has wall damping and is coupled through the tissue to bladder {}, \
                             which has neither wall damping nor tissue retardation: give the tissue a \
                             retardation time, or damp both walls",
                            k + 1,
                            j + 1
                        )));
                    }
                }
            }
        }
        Ok(())
    }

    /// True when bladder k's mechanics has no rate term (tau = 0 and C_a = 0): its tissue load is
    /// then an algebraic function of the gas state.
    pub fn is_algebraic(&self, k: usize) -> bool {
        self.tissue.retardation_s[k] == 0.0 && self.bladders[k].wall_damping_pa_s_m == 0.0
    }

    /// Gas mass at rest (gauge pressure 0, volume V0), kg.
    pub fn rest_mass_kg(&self, k: usize) -> f64 {
        let air = &self.air;
        air.mass(
            air.p_atm_pa,
            self.bladders[k].initial_volume_m3,
            air.temperature_k,
        )
    }
}
