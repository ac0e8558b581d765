//! Flow through an orifice after ISO 6358 (paper Eq 8, docs/model.md section 2), with a regularised
//! laminar branch near pressure ratio 1, reverse flow, the temperature factor K_T, and an
//! estimate of the sonic conductance from the orifice's diameter and length (paper Eq 9).

use serde::{Deserialize, Serialize};

/// The ISO 6358 reference conditions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IsoReference {
    /// Reference density rho0, kg/m^3 (ISO 8778 ANR: 1.185; the paper writes 1.29).
    pub density_kg_m3: f64,
    /// Reference temperature T0 of K_T = sqrt(T0 / T1), K (293.15).
    pub temperature_k: f64,
}

impl Default for IsoReference {
    fn default() -> Self {
        IsoReference {
            density_kg_m3: 1.185,
            temperature_k: 293.15,
        }
    }
}

/// An orifice described by its ISO 6358 flow-rate characteristics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Orifice {
    /// Sonic conductance C, m^3/(s Pa).
    pub sonic_conductance_m3_s_pa: f64,
    /// Critical back-pressure ratio b, in (0, 1).
    pub critical_ratio: f64,
    /// Subsonic index m, in (0, 1].
    pub subsonic_index: f64,
    /// Pressure ratio r_lam above which the flow is laminar (linear in the pressure drop), in
    /// (b, 1). Default 0.999.
    pub laminar_ratio: f64,
}

/// The subsonic shape `[1 - ((r - b)/(1 - b))^2]^m` of paper Eq 8 (1 at r = b, 0 at r = 1).
pub fn subsonic_shape(critical_ratio: f64, subsonic_index: f64, ratio: f64) -> f64 {
    let x = (ratio - critical_ratio) / (1.0 - critical_ratio);
    (1.0 - x * x).max(0.0).powf(subsonic_index)
}

impl Orifice {
    /// Coefficient k_lam of the laminar branch `G = k_lam P1 K_T (1 - r)`, kg/(s Pa), chosen so
    /// the flow is continuous at r = r_lam.
    pub fn laminar_coefficient(&self, reference: &IsoReference) -> f64 {
        let r = self.laminar_ratio;
        self.sonic_conductance_m3_s_pa
            * reference.density_kg_m3
            * subsonic_shape(self.critical_ratio, self.subsonic_index, r)
            / (1.0 - r)
    }

    /// Mass flow (kg/s) from an upstream side at absolute pressure `p_up_pa` and temperature
    /// `t_up_k` to a downstream side at `p_down_pa <= p_up_pa`: choked for r <= b, subsonic for
    /// b < r <= r_lam, laminar above.
    pub fn forward_flow(
        &self,
        reference: &IsoReference,
        p_up_pa: f64,
        t_up_k: f64,
        p_down_pa: f64,
    ) -> f64 {
        if !(p_up_pa > 0.0) {
            return 0.0;
        }
        let r = (p_down_pa / p_up_pa).max(0.0);
        let kt = (reference.temperature_k / t_up_k).sqrt();
        let choked = self.sonic_conductance_m3_s_pa * reference.density_kg_m3 * p_up_pa * kt;
        if r <= self.critical_ratio {
            choked
        } else if r <= self.laminar_ratio {
            choked * subsonic_shape(self.critical_ratio, self.subsonic_index, r)
        } else {
            self.laminar_coefficient(reference) * p_up_pa * kt * (1.0 - r)
        }
    }

    /// Signed mass flow (kg/s) from side 1 to side 2: positive when P1 > P2; reversed flow uses
    /// side 2 as the upstream (its pressure and temperature), with the sign flipped.
    pub fn mass_flow(
        &self,
        reference: &IsoReference,
        p1_pa: f64,
        t1_k: f64,
        p2_pa: f64,
        t2_k: f64,
    ) -> f64 {
        if p1_pa >= p2_pa {
            self.forward_flow(reference, p1_pa, t1_k, p2_pa)
        } else {
            -self.forward_flow(reference, p2_pa, t2_k, p1_pa)
        }
    }
}

/// The model behind [`sonic_conductance_from_geometry`]; its defaults are the estimate of
/// docs/model.md section 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeometryModel {
    /// Discharge coefficient of the sharp entry (dimensionless). Default 0.82, the textbook
    /// value for a short tube (L/d of 2 to 10) entered from a plenum.
    pub discharge_coefficient: f64,
    /// Darcy friction factor of the bore (dimensionless). Default 0.032 (Blasius at Re = 1e4).
    pub friction_factor: f64,
    /// Ratio of specific heats gamma. Default 1.4 (air).
    pub heat_capacity_ratio: f64,
}

impl Default for GeometryModel {
    fn default() -> Self {
        GeometryModel {
            discharge_coefficient: 0.82,
            friction_factor: 0.032,
            heat_capacity_ratio: 1.4,
        }
    }
}

/// What [`sonic_conductance_from_geometry`] estimates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeometryEstimate {
    /// Sonic conductance C, m^3/(s Pa).
    pub sonic_conductance_m3_s_pa: f64,
    /// Critical ratio b of the series combination (dimensionless).
    pub critical_ratio: f64,
    /// The entry (nozzle) part alone, m^3/(s Pa).
    pub entry_conductance_m3_s_pa: f64,
    /// The friction part alone, m^3/(s Pa).
    pub friction_conductance_m3_s_pa: f64,
}

/// Estimate the sonic conductance of a cylindrical orifice of diameter `diameter_m` and length
/// `length_m` (the paper's Eq 9 is lost in the text; this is the honest estimate of docs/model.md):
///
/// - entry: ideal isentropic nozzle of the bore area A_o, times a discharge coefficient:
///   `C_entry = Cd A_o sqrt(gamma / (R T0)) (2/(gamma+1))^((gamma+1)/(2(gamma-1))) / rho0`;
/// - friction: isothermal pipe flow `m_dot^2 = A_o^2 (P1^2 - P2^2) / (R T0 f L/d)`, whose
///   limit for P2 -> 0 gives `C_f = A_o / (rho0 sqrt(R T0 f L / d))`;
/// - in series: `1/C^2 = 1/C_entry^2 + 1/C_f^2`, and the critical ratio of the combination
///   `b = 1 - (C/C_entry)^2 (1 - b_entry)` with the nozzle's `b_entry = (2/(gamma+1))^(gamma/(gamma-1))`.
///
/// For d = 1 mm, L = 10 mm, rho0 = 1.185 this gives C = 1.2e-9 m^3/(s Pa) and b = 0.57.
pub fn sonic_conductance_from_geometry(
    diameter_m: f64,
    length_m: f64,
    gas_constant_j_kg_k: f64,
    reference: &IsoReference,
    model: &GeometryModel,
) -> GeometryEstimate {
    let g = model.heat_capacity_ratio;
    let rt = gas_constant_j_kg_k * reference.temperature_k;
    let area = std::f64::consts::PI * diameter_m * diameter_m / 4.0;
    let flow_function = (g / rt).sqrt() * (2.0 / (g + 1.0)).powf((g + 1.0) / (2.0 * (g - 1.0)));
    let c_entry = model.discharge_coefficient * area * flow_function / reference.density_kg_m3;
    let c_f = area
        / (reference.density_kg_m3 * (rt * model.friction_factor * length_m / diameter_m).sqrt());
    let c = 1.0 / (1.0 / (c_entry * c_entry) + 1.0 / (c_f * c_f)).sqrt();
    let b_entry = (2.0 / (g + 1.0)).powf(g / (g - 1.0));
    GeometryEstimate {
        sonic_conductance_m3_s_pa: c,
        critical_ratio: 1.0 - (c / c_entry).powi(2) * (1.0 - b_entry),
        entry_conductance_m3_s_pa: c_entry,
        friction_conductance_m3_s_pa: c_f,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn orifice() -> Orifice {
        Orifice {
            sonic_conductance_m3_s_pa: 1.2e-9,
            critical_ratio: 0.42,
            subsonic_index: 0.55,
            laminar_ratio: 0.999,
        }
    }
    const T: f64 = 293.15;

    /// The relative jump of G across ratio r: one-sided values a relative 1e-13 apart in r,
    /// linearly extrapolated to r from both sides, then compared.
    fn rel_jump(o: &Orifice, r: f64) -> f64 {
        let re = IsoReference::default();
        let p1 = 250e3;
        let g = |r: f64| o.forward_flow(&re, p1, T, p1 * r);
        let d = 1e-13 * r;
        let left = 2.0 * g(r - d) - g(r - 2.0 * d);
        let right = 2.0 * g(r + d) - g(r + 2.0 * d);
        (left - right).abs() / g(r)
    }

    #[test]
    fn continuous_at_b_and_at_r_lam() {
        let o = orifice();
        assert!(
            rel_jump(&o, o.critical_ratio) < 1e-12,
            "{}",
            rel_jump(&o, o.critical_ratio)
        );
        assert!(
            rel_jump(&o, o.laminar_ratio) < 1e-12,
            "{}",
            rel_jump(&o, o.laminar_ratio)
        );
        // And the two formulas agree exactly at the junctions.
        let re = IsoReference::default();
        let p1 = 250e3;
        let lam = o.laminar_coefficient(&re) * p1 * (1.0 - o.laminar_ratio);
        let sub = o.sonic_conductance_m3_s_pa
            * re.density_kg_m3
            * p1
            * subsonic_shape(o.critical_ratio, o.subsonic_index, o.laminar_ratio);
        assert!((lam - sub).abs() <= 1e-12 * sub);
        assert_eq!(
            subsonic_shape(o.critical_ratio, o.subsonic_index, o.critical_ratio),
            1.0
        );
    }

    #[test]
    fn zero_at_equal_pressures_choked_independent_of_downstream_and_monotone() {
        let o = orifice();
        let re = IsoReference::default();
        assert_eq!(o.mass_flow(&re, 2e5, T, 2e5, T), 0.0);
        let p1 = 4e5;
        let g0 = o.mass_flow(&re, p1, T, 0.0, T);
        for r in [0.1, 0.2, 0.3, 0.4, 0.42] {
            assert_eq!(
                o.mass_flow(&re, p1, T, r * p1, T),
                g0,
                "choked flow moved at r = {r}"
            );
        }
        // Monotone increasing in P1 at fixed P2 across all three branches.
        let p2 = 101_325.0;
        let mut last = 0.0;
        for i in 0..=4000 {
            let p1 = p2 * (1.0 + 1e-7 * (1.0045f64).powi(i));
            let g = o.mass_flow(&re, p1, T, p2, T);
            assert!(g > last, "not monotone at P1 = {p1}: {g} <= {last}");
            last = g;
        }
    }

    #[test]
    fn forward_and_reverse_flow_match_values_computed_outside_the_code() {
        // Paper Eq 8 (ISO 6358) with C = 1.2e-9 m^3/(s Pa), b = 0.42, m = 0.55, r_lam = 0.999,
        // rho0 = 1.185 kg/m^3, T0 = 293.15 K, the upstream at 300 K: one point in each branch
        // (r = 0.4 choked, 0.990 subsonic, 0.99993 laminar). Computed with Python 3.11:
        //   kt = sqrt(293.15/300); G = C rho0 P_up kt [shape(r), or shape(r_lam) (1-r)/(1-r_lam)]
        //   with shape(r) = (1 - ((r - b)/(1 - b))^2)^m.
        let cases = [
            (3e5, 1.2e5, 0.000_421_701_526_414_121_46),
            (1.02e5, 1.01e5, 2.215_173_452_774_517_5e-5),
            (1.5e5, 1.4999e5, 6.213_824_958_544_547e-7),
        ];
        let o = orifice();
        let re = IsoReference::default();
        for (up, down, by_hand) in cases {
            // Side 1 upstream at 300 K (the other side's temperature must not matter).
            let fwd = o.mass_flow(&re, up, 300.0, down, 280.0);
            assert!(
                (fwd - by_hand).abs() <= 1e-13 * by_hand,
                "{fwd} vs {by_hand}"
            );
            // The ports swapped by hand: side 2 is now upstream, at 300 K, and the flow from
            // side 1 to side 2 is negative.
            let rev = o.mass_flow(&re, down, 280.0, up, 300.0);
            assert!(
                (rev + by_hand).abs() <= 1e-13 * by_hand,
                "{rev} vs -{by_hand}"
            );
        }
    }

    #[test]
    fn temperature_factor_follows_upstream() {
        let o = orifice();
        let re = IsoReference::default();
        let cold = o.mass_flow(&re, 3e5, re.temperature_k, 1e5, 500.0);
        let hot = o.mass_flow(&re, 3e5, 4.0 * re.temperature_k, 1e5, 500.0);
        assert!((hot / cold - 0.5).abs() < 1e-14);
    }

    #[test]
    fn geometry_estimate_matches_model_md_scale() {
        let e = sonic_conductance_from_geometry(
            1e-3,
            10e-3,
            287.05,
            &IsoReference::default(),
            &GeometryModel::default(),
        );
        // docs/model.md: about 1.2e-9 m^3/(s Pa), b about 0.5.
        assert!(
            (1.1e-9..1.3e-9).contains(&e.sonic_conductance_m3_s_pa),
            "{e:?}"
        );
        assert!((0.45..0.6).contains(&e.critical_ratio), "{e:?}");
        // The ideal nozzle A sqrt(g/RT) (2/(g+1))^((g+1)/(2(g-1))) / rho0 for a 1 mm bore,
        // gamma = 1.4, R = 287.05, T = 293.15 K, rho0 = 1.185, computed with Python 3.11:
        // math.pi*0.25e-6*math.sqrt(1.4/(287.05*293.15))*(2/2.4)**3/1.185.
        let ideal = 1.564_473_048_456_978e-9;
        assert!((e.entry_conductance_m3_s_pa / 0.82 - ideal).abs() < 1e-12 * ideal);
        // A longer bore conducts less; the series value is below both parts.
        let longer = sonic_conductance_from_geometry(
            1e-3,
            40e-3,
            287.05,
            &IsoReference::default(),
            &GeometryModel::default(),
        );
        assert!(longer.sonic_conductance_m3_s_pa < e.sonic_conductance_m3_s_pa);
        assert!(
            e.sonic_conductance_m3_s_pa
                < e.entry_conductance_m3_s_pa
                    .min(e.friction_conductance_m3_s_pa)
        );
    }
}
