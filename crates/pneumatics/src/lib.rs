//! The pneumatic half of cuffsim: the gas in a bladder, the ISO 6358 orifice, the pump, the valves
//! and the inflate / hold / deflate schedule (docs/model.md sections 1 and 2).
//!
//! Everything is SI: pressures in Pa (gauge `p`, absolute `P = p_atm + p`), volumes in m^3,
//! masses in kg, mass flows in kg/s, temperatures in K, sonic conductances in m^3/(s Pa).

#![forbid(unsafe_code)]

pub mod gas;
pub mod orifice;
pub mod schedule;
pub mod valving;

pub use gas::{Air, GasError};
pub use orifice::{IsoReference, Orifice, sonic_conductance_from_geometry};
pub use schedule::{Phase, Schedule};
pub use valving::{Inflation, Relief, Valving};

/// Pascals per millimetre of mercury (conventional, 13.5951 g/cm^3 at standard gravity).
pub const PA_PER_MMHG: f64 = 133.322_387_415;
