//! The gas in one bladder: ideal gas, isothermal or polytropic (docs/model.md section 1).
//!
//! The state of the gas is carried as `theta = P V^n` (Pa m^(3n)). For the isothermal case
//! (n = 1) `theta = m R T`, so the mass is the state and mass conservation is exact to round-off.
//! For n != 1, `d theta/dt = n V^(n-1) R (T_in q_in - T_gas q_out)`, which follows from docs/model.md's
//! `dP/dt = n (R T_in q_in - R T_gas q_out - P dV/dt) / V` multiplied by `V^n` and has no
//! `dV/dt` term: the mechanics can then stay algebraic.

use serde::{Deserialize, Serialize};

/// Properties of the air and the surroundings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Air {
    /// Atmospheric (ambient) absolute pressure, Pa.
    pub p_atm_pa: f64,
    /// Specific gas constant, J/(kg K).
    pub gas_constant_j_kg_k: f64,
    /// Temperature of the supplied air and, for n = 1, of the gas in the bladder, K.
    pub temperature_k: f64,
    /// Polytropic index n, 1 (isothermal) to 1.4 (adiabatic).
    pub polytropic_index: f64,
}

impl Default for Air {
    fn default() -> Self {
        Air {
            p_atm_pa: 101_325.0,
            gas_constant_j_kg_k: 287.05,
            temperature_k: 293.15,
            polytropic_index: 1.0,
        }
    }
}

/// A gas state that has no physical pressure (for example a bladder squeezed flat).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GasError {
    /// The volume available to the gas is not positive.
    #[error("bladder volume is not positive ({volume_m3:e} m^3): the bladder is squeezed flat")]
    NonPositiveVolume {
        /// The offending volume, m^3.
        volume_m3: f64,
    },
    /// The gas state itself is not positive (no gas left).
    #[error(
        "gas state is not positive (theta = {theta:e}): the bladder has been emptied, squeezed flat while venting"
    )]
    NoGas {
        /// The offending state.
        theta: f64,
    },
}

/// Pressure of the gas and its sensitivity to the volume.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GasPressure {
    /// Gauge pressure p = P - p_atm, Pa.
    pub gauge_pa: f64,
    /// Total volume of the gas V = V_base + s p, m^3.
    pub volume_m3: f64,
    /// d p / d V_base at fixed gas state, Pa/m^3 (negative).
    pub dp_dvolume_pa_m3: f64,
}

impl Air {
    /// The gas state `theta = P V^n` of gauge pressure `gauge_pa` in volume `volume_m3`.
    pub fn theta(&self, gauge_pa: f64, volume_m3: f64) -> f64 {
        (self.p_atm_pa + gauge_pa) * volume_m3.powf(self.polytropic_index)
    }

    /// `theta` of a mass at the supply temperature in the isothermal case: `m R T`.
    pub fn theta_isothermal(&self, mass_kg: f64) -> f64 {
        mass_kg * self.gas_constant_j_kg_k * self.temperature_k
    }

    /// Mass (kg) of gas at absolute pressure `p_abs_pa`, volume `volume_m3`, temperature `t_k`.
    pub fn mass(&self, p_abs_pa: f64, volume_m3: f64, t_k: f64) -> f64 {
        p_abs_pa * volume_m3 / (self.gas_constant_j_kg_k * t_k)
    }

    /// Solve `P (V_base + s (P - p_atm))^n = theta` for the gauge pressure (docs/model.md Eq 1 with
    /// the series shell's volume `V_shell = s p`, `s = A / K_sh` in m^3/Pa; `s = 0` without it).
    ///
    /// For n = 1 the equation is a quadratic solved in closed form (the stable root); for
    /// n != 1 a safeguarded Newton iteration on a bracket. With `s > 0` a solution exists for any
    /// `V_base` (the shell can always stretch); with `s = 0` it needs `V_base > 0`.
    pub fn pressure(
        &self,
        theta: f64,
        base_volume_m3: f64,
        shell_m3_pa: f64,
    ) -> Result<GasPressure, GasError> {
        if !(theta > 0.0) {
            return Err(GasError::NoGas { theta });
        }
        let (patm, s, n) = (self.p_atm_pa, shell_m3_pa, self.polytropic_index);
        if s == 0.0 && !(base_volume_m3 > 0.0) {
            return Err(GasError::NonPositiveVolume {
                volume_m3: base_volume_m3,
            });
        }
        let big_p = if n == 1.0 {
            if s == 0.0 {
                theta / base_volume_m3
            } else {
                // s P^2 + (Vb - s patm) P - theta = 0, positive root without cancellation.
                let bq = base_volume_m3 - s * patm;
                let disc = (bq * bq + 4.0 * s * theta).sqrt();
                if bq > 0.0 {
                    2.0 * theta / (bq + disc)
                } else {
                    (disc - bq) / (2.0 * s)
                }
            }
        } else {
            self.pressure_polytropic(theta, base_volume_m3, s)?
        };
        let volume = base_volume_m3 + s * (big_p - patm);
        if !(volume > 0.0) {
            return Err(GasError::NonPositiveVolume { volume_m3: volume });
        }
        // Implicit differentiation of F(P, Vb) = P V^n - theta, V = Vb + s (P - patm).
        let (v_n, v_n1) = if n == 1.0 {
            (volume, 1.0)
        } else {
            (volume.powf(n), volume.powf(n - 1.0))
        };
        let dfdp = v_n + big_p * n * v_n1 * s;
        let dfdv = big_p * n * v_n1;
        Ok(GasPressure {
            gauge_pa: big_p - patm,
            volume_m3: volume,
            dp_dvolume_pa_m3: -dfdv / dfdp,
        })
    }

    fn pressure_polytropic(&self, theta: f64, vb: f64, s: f64) -> Result<f64, GasError> {
        let (patm, n) = (self.p_atm_pa, self.polytropic_index);
        let f = |p: f64| {
            let v = vb + s * (p - patm);
            (
                p * v.powf(n) - theta,
                v.powf(n) + p * n * v.powf(n - 1.0) * s,
            )
        };
        // Lower end of the bracket: where the volume (and so F + theta) vanishes, or 0.
        let mut lo = if s > 0.0 {
            (patm - vb / s).max(0.0)
        } else {
            0.0
        };
        // Upper end: grow until F > 0 (F is increasing in P on the admissible range).
        let mut hi = (lo.max(patm)) * 2.0 + 1.0;
        while f(hi).0 <= 0.0 {
            hi *= 2.0;
            if !hi.is_finite() {
                return Err(GasError::NoGas { theta });
            }
        }
        let mut p = if vb > 0.0 {
            (theta / vb.powf(n)).clamp(lo, hi)
        } else {
            0.5 * (lo + hi)
        };
        for _ in 0..200 {
            let (fv, df) = f(p);
            if fv > 0.0 {
                hi = p;
            } else {
                lo = p;
            }
            let mut next = p - fv / df;
            if !(next > lo && next < hi) || !next.is_finite() {
                next = 0.5 * (lo + hi);
            }
            if (next - p).abs() <= 1e-15 * p.abs() || hi - lo <= 1e-15 * hi {
                return Ok(next);
            }
            p = next;
        }
        Ok(p)
    }

    /// Temperature of the gas, K: `T_gas = P V / (m R)` (equals the supply temperature for n = 1).
    pub fn gas_temperature(&self, p_abs_pa: f64, volume_m3: f64, mass_kg: f64) -> f64 {
        if self.polytropic_index == 1.0 {
            self.temperature_k
        } else {
            p_abs_pa * volume_m3 / (mass_kg * self.gas_constant_j_kg_k)
        }
    }

    /// `d theta / dt` for a mass flow `q_kg_s` into (> 0) or out of (< 0) the gas at volume
    /// `volume_m3` and gas temperature `t_gas_k` (inflow at the supply temperature).
    pub fn theta_rate(&self, q_kg_s: f64, volume_m3: f64, t_gas_k: f64) -> f64 {
        let n = self.polytropic_index;
        let t = if q_kg_s >= 0.0 {
            self.temperature_k
        } else {
            t_gas_k
        };
        n * volume_m3.powf(n - 1.0) * self.gas_constant_j_kg_k * t * q_kg_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_roundtrip(air: Air, vb: f64, s: f64, p: f64) {
        let v = vb + s * p;
        let theta = air.theta(p, v);
        let g = air.pressure(theta, vb, s).unwrap();
        assert!(
            (g.gauge_pa - p).abs() <= 1e-9 * (air.p_atm_pa + p),
            "{g:?} vs {p}"
        );
        assert!((g.volume_m3 - v).abs() <= 1e-12 * v);
        // Sensitivity against a central finite difference.
        let dv = 1e-6 * vb.abs().max(1e-9);
        let pp = air.pressure(theta, vb + dv, s).unwrap().gauge_pa;
        let pm = air.pressure(theta, vb - dv, s).unwrap().gauge_pa;
        let fd = (pp - pm) / (2.0 * dv);
        assert!(
            (fd - g.dp_dvolume_pa_m3).abs() <= 1e-5 * fd.abs(),
            "dp/dV {} vs fd {fd}",
            g.dp_dvolume_pa_m3
        );
    }

    #[test]
    fn pressure_inverts_the_gas_law_with_and_without_shell() {
        for n in [1.0, 1.2, 1.4] {
            let air = Air {
                polytropic_index: n,
                ..Air::default()
            };
            for (vb, s) in [(2e-5, 0.0), (2e-5, 1e-9), (1e-4, 5e-9)] {
                for p in [0.0, 5e3, 45e3, 300e3] {
                    check_roundtrip(air, vb, s, p);
                }
            }
        }
    }

    #[test]
    fn flat_bladder_is_an_error_not_a_pressure() {
        let air = Air::default();
        let err = air.pressure(1.0, -1e-6, 0.0).unwrap_err();
        assert!(matches!(err, GasError::NonPositiveVolume { .. }));
        assert!(matches!(
            air.pressure(0.0, 1e-5, 0.0),
            Err(GasError::NoGas { .. })
        ));
        // With a compliant shell a negative base volume can still hold gas: the shell stretches.
        let g = air
            .pressure(air.theta_isothermal(1e-4), -1e-6, 1e-9)
            .unwrap();
        assert!(g.volume_m3 > 0.0 && g.gauge_pa > 0.0);
    }

    #[test]
    fn isothermal_theta_is_m_r_t() {
        let air = Air::default();
        let (p, v) = (40e3, 3e-5);
        let m = air.mass(air.p_atm_pa + p, v, air.temperature_k);
        assert!((air.theta_isothermal(m) - air.theta(p, v)).abs() <= 1e-12 * air.theta(p, v));
        assert_eq!(
            air.gas_temperature(air.p_atm_pa + p, v, m),
            air.temperature_k
        );
    }
}
