//! The tissue's modulus, scaled out once for every model. When every modulus of the tissue is
//! proportional to one E (one material, or regions in fixed ratios to it, each law's shape
//! constants fixed), the stress at a given deformation is linear in E, so one solve at a
//! reference modulus serves every E:
//! - the linear tissue is reduced at unit modulus, and its compliance and fields at E are the
//!   unit ones over E ([`at_modulus`]): C(E) = C(1) / E, phi(E) = phi(1) / E;
//! - the large-strain model is trained at E_ref, and the equilibrium under contact pressures p
//!   on E is the one under s p on E_ref, s = E_ref / E ([`load_scale`]).
//!
//! A sweep's shared reduction or model and a single run both go through these, so they agree
//! bit for bit.

/// Values of a unit-modulus reduction (compliance, m^3/Pa, or displacements, m/Pa, at
/// E = 1 Pa) at `youngs_modulus_pa`: each over E.
pub fn at_modulus(unit: &[f64], youngs_modulus_pa: f64) -> Vec<f64> {
    let inv = 1.0 / youngs_modulus_pa;
    unit.iter().map(|x| x * inv).collect()
}

/// The factor a model trained at `trained_at_pa` scales a tissue's loads by to read the tissue
/// at `youngs_modulus_pa`: s = E_ref / E.
pub fn load_scale(trained_at_pa: f64, youngs_modulus_pa: f64) -> f64 {
    trained_at_pa / youngs_modulus_pa
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_unit_compliance_at_2_kpa_is_half_of_that_at_1_kpa() {
        let unit = [3.0e-6, -1.5e-7];
        let (one, two) = (at_modulus(&unit, 1e3), at_modulus(&unit, 2e3));
        for (a, b) in one.iter().zip(&two) {
            assert!((a - 2.0 * b).abs() <= 1e-15 * a.abs());
        }
        assert_eq!(load_scale(10e3, 5e3), 2.0);
    }
}
