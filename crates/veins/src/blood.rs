//! Blood as the vein model sees it: an incompressible Newtonian fluid.

use serde::{Deserialize, Serialize};

/// Blood's density and viscosity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Blood {
    /// Density, kg/m^3 (about 1050: whole blood at haematocrit 0.45).
    pub density_kg_m3: f64,
    /// Kinematic viscosity, m^2/s (about 3.3e-6: a dynamic viscosity of 3.5 mPa s).
    pub kinematic_viscosity_m2_s: f64,
}

impl Default for Blood {
    /// Whole blood at body temperature: 1050 kg/m^3 and 3.5 mPa s (docs/model.md section 9).
    fn default() -> Self {
        Blood {
            density_kg_m3: 1050.0,
            kinematic_viscosity_m2_s: 3.5e-3 / 1050.0,
        }
    }
}
