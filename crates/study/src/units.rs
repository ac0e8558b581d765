//! Quantities with units in study files: a bare number is SI; a string is `"<number> <unit>"`
//! (`"20 kPa"`, `"45 mmHg"`, `"3 mm"`, `"0.4 L/min"`). Everything is converted to SI on reading.

use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::marker::PhantomData;

/// A physical dimension: its name, SI unit, and the units accepted for it.
pub trait Dimension {
    /// What the quantity is, for error messages ("pressure").
    const NAME: &'static str;
    /// The SI unit a bare number is read in.
    const SI_UNIT: &'static str;
    /// Accepted units as (spelling, scale to SI, offset to SI): `si = value * scale + offset`.
    const UNITS: &'static [(&'static str, f64, f64)];
}

macro_rules! dimension {
    ($(#[$doc:meta])* $name:ident, $what:expr, $si:expr, [$(($u:expr, $s:expr $(, $o:expr)?)),* $(,)?]) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $name;
        impl Dimension for $name {
            const NAME: &'static str = $what;
            const SI_UNIT: &'static str = $si;
            const UNITS: &'static [(&'static str, f64, f64)] = &[$(($u, $s, dimension!(@off $($o)?))),*];
        }
    };
    (@off) => { 0.0 };
    (@off $o:expr) => { $o };
}

const MMHG: f64 = cuffsim_pneumatics::PA_PER_MMHG;

dimension!(
    /// Pressure (gauge where the key says so), Pa.
    Pressure, "pressure", "Pa",
    [("Pa", 1.0), ("hPa", 1e2), ("kPa", 1e3), ("MPa", 1e6), ("mbar", 1e2), ("bar", 1e5),
     ("mmHg", MMHG), ("psi", 6894.757293168)]
);
dimension!(
    /// Length, m.
    Length, "length", "m",
    [("m", 1.0), ("cm", 1e-2), ("mm", 1e-3), ("um", 1e-6)]
);
dimension!(
    /// Time, s.
    Time, "time", "s",
    [("s", 1.0), ("ms", 1e-3), ("min", 60.0), ("h", 3600.0)]
);
dimension!(
    /// Area, m^2.
    Area, "area", "m^2",
    [("m^2", 1.0), ("cm^2", 1e-4), ("mm^2", 1e-6)]
);
dimension!(
    /// Volume, m^3.
    Volume, "volume", "m^3",
    [("m^3", 1.0), ("L", 1e-3), ("mL", 1e-6), ("cm^3", 1e-6), ("mm^3", 1e-9)]
);
dimension!(
    /// Stiffness per footprint area (pressure per displacement), Pa/m.
    StiffnessPerArea, "stiffness per area", "Pa/m",
    [("Pa/m", 1.0), ("kPa/m", 1e3), ("MPa/m", 1e6), ("Pa/mm", 1e3), ("kPa/mm", 1e6), ("N/m^3", 1.0),
     ("mmHg/mm", MMHG * 1e3)]
);
dimension!(
    /// Damping per footprint area (pressure per velocity), Pa s/m.
    DampingPerArea, "damping per area", "Pa s/m",
    [("Pa s/m", 1.0), ("kPa s/m", 1e3), ("MPa s/m", 1e6), ("N s/m^3", 1.0)]
);
dimension!(
    /// Temperature, K.
    Temperature, "temperature", "K",
    [("K", 1.0), ("degC", 1.0, 273.15), ("°C", 1.0, 273.15)]
);
dimension!(
    /// Sonic conductance, m^3/(s Pa).
    Conductance, "sonic conductance", "m^3/(s Pa)",
    [("m^3/(s Pa)", 1.0), ("dm^3/(s bar)", 1e-8), ("L/(s bar)", 1e-8)]
);
dimension!(
    /// Mass flow per pascal (a relief valve's slope), kg/(s Pa).
    FlowPerPressure, "mass flow per pressure", "kg/(s Pa)",
    [("kg/(s Pa)", 1.0), ("g/(s kPa)", 1e-6)]
);
dimension!(
    /// Density, kg/m^3.
    Density, "density", "kg/m^3",
    [("kg/m^3", 1.0), ("g/L", 1.0)]
);
dimension!(
    /// Dynamic viscosity, Pa s (blood: about 3.5 mPa s).
    Viscosity, "dynamic viscosity", "Pa s",
    [("Pa s", 1.0), ("mPa s", 1e-3), ("cP", 1e-3), ("P", 0.1)]
);
dimension!(
    /// Hydraulic resistance, Pa s/m^3: a pressure drop per volume flow.
    HydraulicResistance, "hydraulic resistance", "Pa s/m^3",
    [("Pa s/m^3", 1.0), ("Pa s/mL", 1e6), ("mmHg s/mL", MMHG * 1e6), ("mmHg min/L", MMHG * 60.0 * 1e3)]
);
dimension!(
    /// Hydraulic conductance, m^3/(s Pa): a volume flow per pressure drop.
    HydraulicConductance, "hydraulic conductance", "m^3/(s Pa)",
    [("m^3/(s Pa)", 1.0), ("mL/(s mmHg)", 1e-6 / MMHG), ("mL/(s Pa)", 1e-6)]
);
dimension!(
    /// Specific gas constant, J/(kg K).
    GasConstant, "specific gas constant", "J/(kg K)",
    [("J/(kg K)", 1.0)]
);
dimension!(
    /// Angle, rad.
    Angle, "angle", "rad",
    [("rad", 1.0), ("deg", std::f64::consts::PI / 180.0)]
);
dimension!(
    /// A pure number.
    Dimensionless, "number", "",
    []
);
dimension!(
    /// Mass flow, kg/s; a standard volume flow (ANR, at the study's reference density) is
    /// accepted by the `Flow` type.
    MassFlow, "mass flow", "kg/s",
    [("kg/s", 1.0), ("g/s", 1e-3), ("mg/s", 1e-6), ("g/min", 1e-3 / 60.0), ("kg/min", 1.0 / 60.0),
     ("kg/h", 1.0 / 3600.0)]
);
dimension!(
    /// Standard (ANR) volume flow, m^3/s, converted to mass flow with the reference density.
    VolumeFlow, "standard volume flow", "m^3/s",
    [("m^3/s", 1.0), ("L/s", 1e-3), ("L/min", 1e-3 / 60.0), ("mL/s", 1e-6), ("mL/min", 1e-6 / 60.0),
     ("Nl/min", 1e-3 / 60.0)]
);

/// Collapse separators so that `"Pa*s/m"`, `"Pa·s/m"` and `"Pa  s/m"` all read `"Pa s/m"`.
fn normalise_unit(u: &str) -> String {
    u.replace(['*', '·'], " ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Split `"20 kPa"` into (20.0, "kPa"); `"20kPa"` works too.
fn split_number(s: &str) -> Option<(f64, String)> {
    let s = s.trim();
    // The longest prefix that parses as a number.
    let mut best = None;
    for (i, _) in s.char_indices().chain(std::iter::once((s.len(), ' '))) {
        if let Ok(v) = s[..i].trim().parse::<f64>() {
            best = Some((v, i));
        }
    }
    let (v, i) = best?;
    Some((v, normalise_unit(&s[i..])))
}

/// Convert `"<number> <unit>"` of dimension D to SI, or say what was expected.
pub fn parse_with_unit<D: Dimension>(s: &str) -> Result<f64, String> {
    let Some((v, unit)) = split_number(s) else {
        return Err(format!(
            "expected a {} such as {}, found \"{s}\"",
            D::NAME,
            example::<D>()
        ));
    };
    if !v.is_finite() {
        return Err(format!("expected a finite {}, found \"{s}\"", D::NAME));
    }
    if unit.is_empty() || unit == D::SI_UNIT {
        return Ok(v);
    }
    for (u, scale, offset) in D::UNITS {
        if normalise_unit(u) == unit {
            return Ok(v * scale + offset);
        }
    }
    Err(format!(
        "unknown unit \"{unit}\" for a {}; accepted: {}",
        D::NAME,
        accepted::<D>()
    ))
}

fn accepted<D: Dimension>() -> String {
    if D::UNITS.is_empty() {
        "a plain number".to_string()
    } else {
        D::UNITS
            .iter()
            .map(|(u, _, _)| *u)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn example<D: Dimension>() -> String {
    match D::UNITS.get(1).or(D::UNITS.first()) {
        Some((u, _, _)) => format!("\"2.5 {u}\" or a number in {}", D::SI_UNIT),
        None => "a number".to_string(),
    }
}

/// A value of dimension D, held in SI.
#[derive(Debug, PartialEq)]
pub struct Quantity<D> {
    /// The value in SI units.
    pub si: f64,
    _dim: PhantomData<D>,
}

impl<D> Clone for Quantity<D> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<D> Copy for Quantity<D> {}

impl<D> Quantity<D> {
    /// A quantity from its SI value.
    pub fn new(si: f64) -> Self {
        Quantity {
            si,
            _dim: PhantomData,
        }
    }
}

impl<D> Serialize for Quantity<D> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(self.si)
    }
}

struct QuantityVisitor<D>(PhantomData<D>);

impl<'de, D: Dimension> Visitor<'de> for QuantityVisitor<D> {
    type Value = Quantity<D>;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "a {} (a number in {} or a string such as {})",
            D::NAME,
            D::SI_UNIT,
            example::<D>()
        )
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
        Ok(Quantity::new(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
        Ok(Quantity::new(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
        Ok(Quantity::new(v as f64))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
        parse_with_unit::<D>(v)
            .map(Quantity::new)
            .map_err(E::custom)
    }
}

impl<'de, D: Dimension> Deserialize<'de> for Quantity<D> {
    fn deserialize<De: Deserializer<'de>>(d: De) -> Result<Self, De::Error> {
        d.deserialize_any(QuantityVisitor(PhantomData))
    }
}

/// A mass flow given either as mass flow or as standard (ANR) volume flow.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Flow {
    /// kg/s.
    Mass(f64),
    /// Standard volume flow, m^3/s: mass flow = reference density x this.
    StandardVolume(f64),
}

impl Flow {
    /// The mass flow, kg/s, with the reference density `rho0_kg_m3` for volume flows.
    pub fn mass_flow_kg_s(self, rho0_kg_m3: f64) -> f64 {
        match self {
            Flow::Mass(q) => q,
            Flow::StandardVolume(v) => v * rho0_kg_m3,
        }
    }
}

impl<'de> Deserialize<'de> for Flow {
    fn deserialize<De: Deserializer<'de>>(d: De) -> Result<Self, De::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Flow;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(
                    f,
                    "a mass flow (a number in kg/s, or a string such as \"7 mg/s\" or \"0.3 L/min\")"
                )
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Flow, E> {
                Ok(Flow::Mass(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Flow, E> {
                Ok(Flow::Mass(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Flow, E> {
                Ok(Flow::Mass(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Flow, E> {
                if let Ok(q) = parse_with_unit::<MassFlow>(v) {
                    return Ok(Flow::Mass(q));
                }
                parse_with_unit::<VolumeFlow>(v).map(Flow::StandardVolume).map_err(|_| {
                    E::custom(format!(
                        "expected a mass flow such as \"7 mg/s\" ({}) or a standard volume flow such as \"0.3 L/min\" ({}), found \"{v}\"",
                        accepted::<MassFlow>(),
                        accepted::<VolumeFlow>()
                    ))
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// A dimension's accepted units: (spelling, scale to SI, offset to SI).
type UnitTable = &'static [(&'static str, f64, f64)];

/// Split `"20 kPa"` into its number and its unit text (`""` for a bare number).
pub fn number_and_unit(s: &str) -> Option<(f64, String)> {
    split_number(s)
}

/// The SI value and SI unit of `"<number> <unit>"` whatever its dimension (the first dimension that knows
/// the unit; a bare number is SI), for reporting a varied parameter without knowing its key.
/// A standard volume flow is given in m^3/s (ANR), before the reference density turns it into
/// a mass flow.
pub fn to_si_any(s: &str) -> Result<(f64, &'static str), String> {
    let (v, unit) =
        split_number(s).ok_or_else(|| format!("expected a number with a unit, found \"{s}\""))?;
    if unit.is_empty() {
        return Ok((v, ""));
    }
    let tables: [(&str, UnitTable); 16] = [
        (Pressure::SI_UNIT, Pressure::UNITS),
        (Length::SI_UNIT, Length::UNITS),
        (Time::SI_UNIT, Time::UNITS),
        (Area::SI_UNIT, Area::UNITS),
        (Volume::SI_UNIT, Volume::UNITS),
        (StiffnessPerArea::SI_UNIT, StiffnessPerArea::UNITS),
        (DampingPerArea::SI_UNIT, DampingPerArea::UNITS),
        (Temperature::SI_UNIT, Temperature::UNITS),
        (Conductance::SI_UNIT, Conductance::UNITS),
        (FlowPerPressure::SI_UNIT, FlowPerPressure::UNITS),
        (Density::SI_UNIT, Density::UNITS),
        (GasConstant::SI_UNIT, GasConstant::UNITS),
        (Angle::SI_UNIT, Angle::UNITS),
        (Dimensionless::SI_UNIT, Dimensionless::UNITS),
        (MassFlow::SI_UNIT, MassFlow::UNITS),
        (VolumeFlow::SI_UNIT, VolumeFlow::UNITS),
    ];
    for (si, units) in tables {
        if normalise_unit(si) == unit {
            return Ok((v, si));
        }
        for (u, scale, offset) in units {
            if normalise_unit(u) == unit {
                return Ok((v * scale + offset, si));
            }
        }
    }
    Err(format!("unknown unit \"{unit}\" in \"{s}\""))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_convert_to_si() {
        assert_eq!(parse_with_unit::<Pressure>("20 kPa").unwrap(), 20e3);
        assert!(
            (parse_with_unit::<Pressure>("45 mmHg").unwrap() - 45.0 * 133.322387415).abs() < 1e-9
        );
        assert_eq!(parse_with_unit::<Length>("3mm").unwrap(), 3e-3);
        assert_eq!(parse_with_unit::<Length>("0.25").unwrap(), 0.25);
        assert_eq!(parse_with_unit::<DampingPerArea>("2 kPa*s/m").unwrap(), 2e3);
        assert_eq!(parse_with_unit::<Temperature>("20 degC").unwrap(), 293.15);
        assert_eq!(
            parse_with_unit::<Conductance>("0.12 dm^3/(s bar)").unwrap(),
            0.12e-8
        );
        assert_eq!(parse_with_unit::<Time>("1e-2 s").unwrap(), 0.01);
    }

    #[test]
    fn wrong_units_name_the_dimension_and_the_choices() {
        let e = parse_with_unit::<Pressure>("20 mm").unwrap_err();
        assert!(e.contains("unknown unit \"mm\" for a pressure"), "{e}");
        assert!(e.contains("mmHg"), "{e}");
        let e = parse_with_unit::<Length>("three").unwrap_err();
        assert!(e.contains("expected a length"), "{e}");
    }

    #[test]
    fn flows_by_mass_or_standard_volume() {
        #[derive(Deserialize)]
        struct T {
            a: Flow,
            b: Flow,
        }
        let t: T = toml::from_str("a = \"7 mg/s\"\nb = \"0.3 L/min\"").unwrap();
        assert_eq!(t.a, Flow::Mass(7e-6));
        assert!((t.b.mass_flow_kg_s(1.2) - 0.3e-3 / 60.0 * 1.2).abs() < 1e-18);
    }
}
