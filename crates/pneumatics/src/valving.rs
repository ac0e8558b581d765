//! What fills and empties a bladder in each phase: pump or supply, set pressure, relief valve,
//! leak, exhaust (docs/model.md section 2).

use crate::gas::Air;
use crate::orifice::{IsoReference, Orifice};
use crate::schedule::Phase;
use serde::{Deserialize, Serialize};

/// How a bladder is inflated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Inflation {
    /// A pump delivering a constant mass flow (the paper's mode).
    Pump {
        /// Mass flow Q, kg/s.
        mass_flow_kg_s: f64,
    },
    /// A supply at a fixed gauge pressure feeding the bladder through an orifice.
    Supply {
        /// Supply gauge pressure, Pa.
        pressure_pa: f64,
        /// The orifice between supply and bladder.
        orifice: Orifice,
    },
}

/// A relief valve on the bladder: it vents `conductance * (p - p_relief)` above its cracking
/// pressure, the linear characteristic of a spring-loaded poppet near cracking.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Relief {
    /// Cracking gauge pressure, Pa.
    pub pressure_pa: f64,
    /// Vented mass flow per pascal above cracking, kg/(s Pa).
    pub conductance_kg_s_pa: f64,
}

/// The valves of one bladder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Valving {
    /// The inflation source.
    pub inflation: Inflation,
    /// Pressure control: inflation stops when the gauge pressure reaches this value, Pa.
    pub set_pressure_pa: Option<f64>,
    /// Relief valve, active in every phase.
    pub relief: Option<Relief>,
    /// The exhaust orifice opened during deflation.
    pub exhaust: Orifice,
    /// A leak to atmosphere while the valves are closed (hold, or inflate after the set pressure).
    pub leak: Option<Orifice>,
}

impl Valving {
    /// Mass flow into the bladder, kg/s (negative out), for gauge pressure `gauge_pa` and gas
    /// temperature `t_gas_k`. `supplying` is false once a pressure-controlled inflation has
    /// reached its set pressure.
    pub fn mass_flow(
        &self,
        phase: Phase,
        supplying: bool,
        gauge_pa: f64,
        t_gas_k: f64,
        air: &Air,
        reference: &IsoReference,
    ) -> f64 {
        let p_abs = air.p_atm_pa + gauge_pa;
        let vent =
            |o: &Orifice| o.mass_flow(reference, air.p_atm_pa, air.temperature_k, p_abs, t_gas_k);
        let mut q = match phase {
            Phase::Idle => 0.0,
            Phase::Inflate if supplying => match &self.inflation {
                Inflation::Pump { mass_flow_kg_s } => *mass_flow_kg_s,
                Inflation::Supply {
                    pressure_pa,
                    orifice,
                } => orifice.mass_flow(
                    reference,
                    air.p_atm_pa + pressure_pa,
                    air.temperature_k,
                    p_abs,
                    t_gas_k,
                ),
            },
            Phase::Inflate | Phase::Hold => self.leak.as_ref().map_or(0.0, vent),
            Phase::Deflate => vent(&self.exhaust),
        };
        if let Some(r) = &self.relief
            && gauge_pa > r.pressure_pa
        {
            q -= r.conductance_kg_s_pa * (gauge_pa - r.pressure_pa);
        }
        q
    }
}
