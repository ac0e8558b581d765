//! Shapiro's tube law (docs/model.md section 9): the transmural pressure of a collapsible tube as a
//! function of its area, through distension and collapse.
//!
//! `p - p_ext = K_p [ (A/A0)^n1 - (A/A0)^(-n2) ]`
//!
//! (A. H. Shapiro, "Steady flow in collapsible tubes", J Biomech Eng 99, 1977, 126-147.) The
//! distension branch (n1 about 10) stiffens as the wall stretches; the collapse branch (n2 about
//! 1.5) as opposite walls come into contact, so A stays positive under any finite pressure.

use serde::{Deserialize, Serialize};

/// The tube law of one vein.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TubeLaw {
    /// Rest area A0 (zero transmural pressure), m^2.
    pub area0_m2: f64,
    /// K_p, Pa: the wall's bending stiffness scale ([`TubeLaw::bending_stiffness_pa`]).
    pub stiffness_pa: f64,
    /// Distension exponent n1.
    pub n1: f64,
    /// Collapse exponent n2.
    pub n2: f64,
}

impl TubeLaw {
    /// Shapiro's exponents (n1 = 10, n2 = 1.5) on a tube of rest radius `radius_m`.
    pub fn shapiro(radius_m: f64, stiffness_pa: f64) -> Self {
        TubeLaw {
            area0_m2: std::f64::consts::PI * radius_m * radius_m,
            stiffness_pa,
            n1: 10.0,
            n2: 1.5,
        }
    }

    /// K_p = E_w h^3 / (12 (1 - nu_w^2) R0^3): the bending stiffness of a wall of modulus
    /// `modulus_pa`, thickness `thickness_m`, Poisson's ratio `poisson` and radius `radius_m`
    /// (docs/model.md section 9).
    pub fn bending_stiffness_pa(
        modulus_pa: f64,
        thickness_m: f64,
        radius_m: f64,
        poisson: f64,
    ) -> f64 {
        modulus_pa * thickness_m.powi(3) / (12.0 * (1.0 - poisson * poisson) * radius_m.powi(3))
    }

    /// p - p_ext at area `area_m2`, Pa.
    pub fn transmural_pa(&self, area_m2: f64) -> f64 {
        let a = area_m2 / self.area0_m2;
        self.stiffness_pa * (a.powf(self.n1) - a.powf(-self.n2))
    }

    /// d(p - p_ext)/dA at `area_m2`, Pa/m^2: positive at every area.
    pub fn slope_pa_m2(&self, area_m2: f64) -> f64 {
        let a = area_m2 / self.area0_m2;
        self.stiffness_pa / self.area0_m2
            * (self.n1 * a.powf(self.n1 - 1.0) + self.n2 * a.powf(-self.n2 - 1.0))
    }

    /// Both: the transmural pressure and its slope, from one pair of powers (the flow's inner
    /// loop; whole and half exponents by multiplication and a square root).
    pub fn transmural_and_slope(&self, area_m2: f64) -> (f64, f64) {
        let a = area_m2 / self.area0_m2;
        let (up, down) = (power(a, self.n1), 1.0 / power(a, self.n2));
        (
            self.stiffness_pa * (up - down),
            self.stiffness_pa / area_m2 * (self.n1 * up + self.n2 * down),
        )
    }

    /// The speed of small waves, c = sqrt((A / rho) dp/dA), m/s.
    pub fn wave_speed_m_s(&self, area_m2: f64, density_kg_m3: f64) -> f64 {
        (area_m2 / density_kg_m3 * self.slope_pa_m2(area_m2)).sqrt()
    }

    /// The area at transmural pressure `transmural_pa` (the law is monotone): Newton on ln(A/A0).
    pub fn area_m2(&self, transmural_pa: f64) -> f64 {
        let mut x: f64 = 0.0; // ln(A/A0)
        for _ in 0..200 {
            let area = self.area0_m2 * x.exp();
            let r = self.transmural_pa(area) - transmural_pa;
            let dr = self.slope_pa_m2(area) * area;
            // Steps bounded to a factor e: the branches are steep powers.
            let step = (r / dr).clamp(-1.0, 1.0);
            x -= step;
            if step.abs() < 1e-14 {
                break;
            }
        }
        self.area0_m2 * x.exp()
    }
}

/// a^n for a > 0: by `powi` (and one square root) where n is a whole or half number up to 64,
/// `powf` otherwise.
fn power(a: f64, n: f64) -> f64 {
    let twice = 2.0 * n;
    if twice == twice.trunc() && twice.abs() <= 128.0 {
        let whole = n.trunc();
        let p = a.powi(whole as i32);
        if n == whole {
            p
        } else if n > 0.0 {
            p * a.sqrt()
        } else {
            p / a.sqrt()
        }
    } else {
        a.powf(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The flow's fast pair (powers by multiplication and square roots) against `powf`'s
    /// transmural pressure and slope: whole, half and other exponents, collapsed to distended.
    #[test]
    fn the_fast_pair_equals_powf() {
        for (n1, n2) in [(10.0, 1.5), (8.0, 2.0), (7.3, 1.25), (1.0, 0.5)] {
            let law = TubeLaw {
                area0_m2: 5e-5,
                stiffness_pa: 40.0,
                n1,
                n2,
            };
            for ratio in [0.02, 0.3, 0.999, 1.0, 1.07, 1.6] {
                let area = ratio * law.area0_m2;
                let (p, dp) = law.transmural_and_slope(area);
                let (p_ref, dp_ref) = (law.transmural_pa(area), law.slope_pa_m2(area));
                let scale = law.stiffness_pa * (ratio.powf(n1) + ratio.powf(-n2));
                // 6.5e-16 at most measured, held to 2e-15.
                assert!(
                    (p - p_ref).abs() <= 2e-15 * scale,
                    "p at {ratio}: {p} vs {p_ref}"
                );
                assert!(
                    (dp - dp_ref).abs() <= 2e-15 * dp_ref,
                    "slope at {ratio}: {dp} vs {dp_ref}"
                );
            }
        }
    }
}
