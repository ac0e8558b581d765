//! Design variables: which study-file keys they write, their bounds, and the scaled coordinate
//! xi in [0, 1] the optimiser works in.
//!
//! A positive variable is scaled logarithmically, `xi = ln(x / lo) / ln(hi / lo)`, so that a
//! stiffness between 1e5 and 1e7 Pa/m moves in equal ratios; a variable whose range reaches zero
//! or below (a start delay) linearly, `xi = (x - lo) / (hi - lo)`. Every variable then lives on
//! [0, 1], one trust radius fits all, and finite-difference steps are relative.

use serde::Serialize;

/// How a variable maps onto [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// Equal ratios (both bounds positive).
    Log,
    /// Equal steps.
    Linear,
}

/// One free design variable.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Variable {
    /// A readable name: the path, with the bladders it covers (`bladders[2].initial_thickness`,
    /// `bladders[1,2,3].wall_stiffness`, `schedule.mass_flow`).
    pub name: String,
    /// The study-file paths the variable writes (several when it is shared by a group).
    pub paths: Vec<String>,
    /// Lower bound, SI.
    pub lower: f64,
    /// Upper bound, SI.
    pub upper: f64,
    /// Start value, SI.
    pub start: f64,
    /// The SI unit ("" for a bare number).
    pub unit: &'static str,
    /// The scaling.
    pub scale: Scale,
}

impl Variable {
    /// x (SI) to xi.
    pub fn to_xi(&self, x: f64) -> f64 {
        match self.scale {
            Scale::Log => (x / self.lower).ln() / (self.upper / self.lower).ln(),
            Scale::Linear => (x - self.lower) / (self.upper - self.lower),
        }
    }

    /// xi to x (SI). xi is clamped to [0, 1] first, so round-off never leaves the bounds.
    pub fn from_xi(&self, xi: f64) -> f64 {
        let xi = xi.clamp(0.0, 1.0);
        match self.scale {
            Scale::Log => {
                if xi == 1.0 {
                    self.upper
                } else {
                    self.lower * ((self.upper / self.lower).ln() * xi).exp()
                }
            }
            Scale::Linear => {
                if xi == 1.0 {
                    self.upper
                } else {
                    self.lower + (self.upper - self.lower) * xi
                }
            }
        }
    }

    /// dx/dxi at xi, SI per unit of xi.
    pub fn dx_dxi(&self, xi: f64) -> f64 {
        match self.scale {
            Scale::Log => self.from_xi(xi) * (self.upper / self.lower).ln(),
            Scale::Linear => self.upper - self.lower,
        }
    }
}

/// The TOML value of an SI number in its SI unit, exact (shortest round-trip form).
pub fn si_value(x: f64, unit: &str) -> toml::Value {
    if unit.is_empty() {
        toml::Value::Float(x)
    } else {
        toml::Value::String(format!("{x:e} {unit}"))
    }
}

/// Write the design `xs` (SI, one per variable) into a study document.
pub fn apply(
    doc: &mut toml::Table,
    variables: &[Variable],
    xs: &[f64],
    bladders: usize,
) -> Result<(), String> {
    for (v, &x) in variables.iter().zip(xs) {
        for path in &v.paths {
            cuffsim_study::document::set_path(doc, path, si_value(x, v.unit), bladders)?;
        }
    }
    Ok(())
}

/// The value at `path` in a study document for bladder `bladder` (1-based; a single value
/// serves every bladder), as text or number.
pub fn get_path(doc: &toml::Table, path: &str, bladder: Option<usize>) -> Option<toml::Value> {
    let (table_path, key) = path.rsplit_once('.')?;
    let mut t = doc;
    for seg in table_path.split('.') {
        t = t.get(seg.trim())?.as_table()?;
    }
    match t.get(key.trim())? {
        toml::Value::Array(a) => a.get(bladder? - 1).cloned(),
        v => Some(v.clone()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn var(scale: Scale, lo: f64, hi: f64) -> Variable {
        Variable {
            name: "x".into(),
            paths: vec!["bladders.initial_thickness".into()],
            lower: lo,
            upper: hi,
            start: lo,
            unit: "m",
            scale,
        }
    }

    #[test]
    fn scaling_round_trips_and_its_derivative_matches_differences() {
        for v in [var(Scale::Log, 1e5, 1e7), var(Scale::Linear, -1.0, 3.0)] {
            assert_eq!(v.from_xi(0.0), v.lower);
            assert_eq!(v.from_xi(1.0), v.upper);
            assert_eq!(v.from_xi(1.5), v.upper);
            for xi in [0.1, 0.5, 0.9] {
                let x = v.from_xi(xi);
                assert!((v.to_xi(x) - xi).abs() < 1e-14);
                let h = 1e-6;
                let fd = (v.from_xi(xi + h) - v.from_xi(xi - h)) / (2.0 * h);
                assert!(
                    (fd - v.dx_dxi(xi)).abs() < 1e-7 * fd.abs(),
                    "{fd} {}",
                    v.dx_dxi(xi)
                );
            }
        }
    }

    #[test]
    fn values_are_written_exactly_and_read_back() {
        let mut doc: toml::Table = "[bladders]\ncount = 2\ninitial_thickness = \"3 mm\"\n"
            .parse()
            .unwrap();
        let x = 0.003_141_592_653_589_793;
        let v = Variable {
            paths: vec!["bladders[2].initial_thickness".into()],
            ..var(Scale::Log, 1e-3, 1e-2)
        };
        apply(&mut doc, &[v], &[x], 2).unwrap();
        let got = get_path(&doc, "bladders.initial_thickness", Some(2)).unwrap();
        let (si, unit) = cuffsim_study::units::to_si_any(got.as_str().unwrap()).unwrap();
        assert_eq!((si, unit), (x, "m"));
        assert_eq!(
            get_path(&doc, "bladders.initial_thickness", Some(1))
                .unwrap()
                .as_str(),
            Some("3 mm")
        );
    }
}
