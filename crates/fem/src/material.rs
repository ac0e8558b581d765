//! The isotropic linear-elastic material every layer shares: the small-strain elements' law,
//! the large-strain laws' small-strain limit, and the formulation's choice.

use serde::{Deserialize, Serialize};

/// An isotropic linear-elastic material.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Young's modulus E, Pa.
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio nu, in (-1, 0.5).
    pub poisson_ratio: f64,
}

impl Material {
    /// Refuse a non-physical material: E > 0 and -1 < nu < 0.5 are needed.
    pub fn check(&self) -> Result<(), crate::error::FemError> {
        if self.youngs_modulus_pa > 0.0 && self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5 {
            Ok(())
        } else {
            Err(crate::error::FemError::Material(format!(
                "E = {} Pa, nu = {}: need E > 0 and -1 < nu < 0.5",
                self.youngs_modulus_pa, self.poisson_ratio
            )))
        }
    }

    /// The material of shear modulus `mu_pa` and bulk modulus `kappa_pa`:
    /// E = 9 kappa mu / (3 kappa + mu), nu = (3 kappa - 2 mu) / (2 (3 kappa + mu)).
    pub fn from_shear_bulk(mu_pa: f64, kappa_pa: f64) -> Material {
        Material {
            youngs_modulus_pa: 9.0 * kappa_pa * mu_pa / (3.0 * kappa_pa + mu_pa),
            poisson_ratio: (3.0 * kappa_pa - 2.0 * mu_pa) / (2.0 * (3.0 * kappa_pa + mu_pa)),
        }
    }

    /// Lame's first parameter lambda, Pa.
    pub fn lambda(&self) -> f64 {
        let (e, nu) = (self.youngs_modulus_pa, self.poisson_ratio);
        e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    }

    /// Shear modulus mu, Pa.
    pub fn mu(&self) -> f64 {
        self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))
    }

    /// Stress (Voigt: xx, yy, zz, yz, xz, xy) of a strain (engineering shears), Pa.
    pub fn stress(&self, eps: &[f64; 6]) -> [f64; 6] {
        let (l, m) = (self.lambda(), self.mu());
        let tr = eps[0] + eps[1] + eps[2];
        [
            l * tr + 2.0 * m * eps[0],
            l * tr + 2.0 * m * eps[1],
            l * tr + 2.0 * m * eps[2],
            m * eps[3],
            m * eps[4],
            m * eps[5],
        ]
    }
}
