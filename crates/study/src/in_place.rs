//! Trial values set on a resolved study in place: what a sweep's case and an optimiser's
//! evaluation change (h0, the wall and shell stiffnesses, the tissue's stiffness or E, the pump's
//! flow) without writing the value into the study's TOML text and resolving it again.
//!
//! The value is the one the study document would hold (`"3 mm"`, `["1e5 Pa/m", ...]`,
//! `"7.0e-6 kg/s"`), parsed by the same units parser and held to the same bound as the
//! section's resolver ([`crate::sections`]); the quantities derived from it (V0 = A h0 +
//! V_dead, the shell reading's K_w and s) are rebuilt by the same function resolution uses
//! ([`crate::resolve::bladder_from_input`]). So a study set in place equals the study resolved
//! from the edited document, bit for bit: the test below checks it key by key, at valid and
//! invalid values.
//!
//! Anything else is [`NotInPlace`]: a key this module does not set, a value out of range, or a
//! change of the study's structure (E on a mesh whose regions set their own moduli). The caller
//! then resolves the edited document, which gives the located error or the new study.

use crate::context::Bound;
use crate::document::{bladder_index, without_index};
use crate::resolve::ResolvedStudy;
use crate::resolve::bladder_from_input;
use crate::schema::PerBladder;
use crate::units::{
    DampingPerArea, Dimension, Flow, Length, Pressure, Quantity, StiffnessPerArea, Time, Volume,
};
use cuffsim_pneumatics::Inflation;
use cuffsim_tissue::ResolvedTissue;
use serde::de::DeserializeOwned;

/// Why a value was not set in place: resolve the edited document instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NotInPlace {
    /// The key is not one this module sets.
    #[error("`{0}` is not set in place")]
    Key(String),
    /// The value does not parse, has the wrong length or is out of range: resolution says
    /// where and why.
    #[error("`{path}`: {why}")]
    Value {
        /// The path.
        path: String,
        /// What is wrong.
        why: String,
    },
    /// The value changes more than one number: resolution rebuilds what depends on it.
    #[error("`{path}` changes the study's structure: {why}")]
    Structure {
        /// The path.
        path: String,
        /// What depends on it.
        why: String,
    },
}

/// The bladders a value is for, with the values (SI), parsed as `T` and turned into SI by
/// `si`, each held to `bound`.
struct Setting<'a> {
    path: &'a str,
    value: &'a toml::Value,
    /// 0-based bladders the path addresses.
    targets: Vec<usize>,
}

impl Setting<'_> {
    fn value_error(&self, why: impl Into<String>) -> NotInPlace {
        NotInPlace::Value {
            path: self.path.to_string(),
            why: why.into(),
        }
    }

    /// One value per target bladder, as the study file's per-bladder key reads it (one value
    /// for all, or a list of one per bladder), each in SI and within `bound`.
    fn per_bladder<T: DeserializeOwned + Clone>(
        &self,
        si: impl Fn(&T) -> f64,
        bound: Bound,
    ) -> Result<Vec<(usize, f64)>, NotInPlace> {
        let parsed: PerBladder<T> = self
            .value
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| self.value_error(e.to_string()))?;
        let values = match parsed {
            PerBladder::All(x) => vec![x; self.targets.len()],
            PerBladder::Each(xs) if xs.len() == self.targets.len() => xs,
            PerBladder::Each(xs) => {
                return Err(self.value_error(format!(
                    "{} values for {} bladders",
                    xs.len(),
                    self.targets.len()
                )));
            }
        };
        self.targets
            .iter()
            .zip(&values)
            .map(|(&k, v)| {
                let x = si(v);
                if bound.admits(x) {
                    Ok((k, x))
                } else {
                    Err(self.value_error(format!("{x} is out of range")))
                }
            })
            .collect()
    }

    /// [`Setting::per_bladder`] for a quantity of dimension `D`.
    fn quantities<D: Dimension>(&self, bound: Bound) -> Result<Vec<(usize, f64)>, NotInPlace> {
        self.per_bladder::<Quantity<D>>(|q| q.si, bound)
    }

    /// A value for the whole study (not per bladder), in SI and within `bound`.
    fn scalar<D: Dimension>(&self, bound: Bound) -> Result<f64, NotInPlace> {
        if self.targets.len() != 1 && matches!(self.value, toml::Value::Array(_)) {
            return Err(self.value_error("one value for the study, not a list"));
        }
        let q: Quantity<D> = self
            .value
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| self.value_error(e.to_string()))?;
        if bound.admits(q.si) {
            Ok(q.si)
        } else {
            Err(self.value_error(format!("{} is out of range", q.si)))
        }
    }
}

impl ResolvedStudy {
    /// Set the study-file key `path` (`table.key`, `table.key[k]` or `table[k].key`) to
    /// `value` as the document would hold it, in place. On `Err` the study is unchanged.
    pub fn set_in_place(&mut self, path: &str, value: &toml::Value) -> Result<(), NotInPlace> {
        self.set_all_in_place([(path, value)])
    }

    /// [`ResolvedStudy::set_in_place`] for several keys at once (a sweep's case, an
    /// optimiser's design): one copy of the study, the bladders rebuilt and the network checked
    /// once, after the last. On `Err` the study is unchanged.
    pub fn set_all_in_place<'a>(
        &mut self,
        settings: impl IntoIterator<Item = (&'a str, &'a toml::Value)>,
    ) -> Result<(), NotInPlace> {
        let mut next = self.clone();
        let mut last = None;
        for (path, value) in settings {
            next.apply(path, value)?;
            last = Some(path);
        }
        next.rebuild_bladders();
        next.validate_lumped_network()
            .map_err(|why| NotInPlace::Value {
                path: last.unwrap_or_default().to_string(),
                why,
            })?;
        *self = next;
        Ok(())
    }

    /// The bladders as the reduced system sees them, from their inputs as given.
    fn rebuild_bladders(&mut self) {
        for (input, b) in self.bladder_inputs.iter().zip(&mut self.bladders) {
            *b = bladder_from_input(input, self.shell_reading, b.schedule, b.valving);
        }
    }

    /// Set `study.name` in place, as resolution reads it (trimmed, usable as a folder name).
    pub fn set_name_in_place(&mut self, name: &str) -> Result<(), NotInPlace> {
        self.name = crate::resolve::study_name(name).map_err(|why| NotInPlace::Value {
            path: "study.name".into(),
            why: why.into(),
        })?;
        Ok(())
    }

    fn apply(&mut self, path: &str, value: &toml::Value) -> Result<(), NotInPlace> {
        use crate::sections::bounds;
        let n = self.bladders.len();
        let index = bladder_index(path).map_err(|why| NotInPlace::Value {
            path: path.to_string(),
            why,
        })?;
        let targets = match index {
            None => (0..n).collect(),
            Some(k) if k <= n => vec![k - 1],
            Some(_) => {
                return Err(NotInPlace::Value {
                    path: path.to_string(),
                    why: format!("the study has {n} bladders"),
                });
            }
        };
        let s = Setting {
            path,
            value,
            targets,
        };
        let structure = |why: &str| NotInPlace::Structure {
            path: path.to_string(),
            why: why.to_string(),
        };
        let inputs = &mut self.bladder_inputs;
        match without_index(path).as_str() {
            "bladders.initial_thickness" => {
                for (k, x) in s.quantities::<Length>(bounds::INITIAL_THICKNESS)? {
                    inputs[k].initial_thickness_m = x;
                }
            }
            "bladders.dead_volume" => {
                for (k, x) in s.quantities::<Volume>(bounds::DEAD_VOLUME)? {
                    inputs[k].dead_volume_m3 = x;
                }
            }
            "bladders.wall_stiffness" => {
                for (k, x) in s.quantities::<StiffnessPerArea>(bounds::WALL_STIFFNESS)? {
                    inputs[k].wall_stiffness_pa_m = x;
                }
            }
            "bladders.shell_stiffness" => {
                let bound = bounds::shell_stiffness(self.shell_reading);
                for (k, x) in s.quantities::<StiffnessPerArea>(bound)? {
                    inputs[k].shell_stiffness_pa_m = x;
                }
            }
            "bladders.wall_damping" => {
                for (k, x) in s.quantities::<DampingPerArea>(bounds::WALL_DAMPING)? {
                    inputs[k].wall_damping_pa_s_m = x;
                }
            }
            "tissue.stiffness" | "tissue.damping" => {
                let ResolvedTissue::Lumped(l) = &mut self.tissue else {
                    return Err(NotInPlace::Key(path.to_string()));
                };
                if without_index(path) == "tissue.stiffness" {
                    for (k, x) in s.quantities::<StiffnessPerArea>(bounds::TISSUE_STIFFNESS)? {
                        l.stiffness_pa_m[k] = x;
                        inputs[k].tissue_stiffness_pa_m = Some(x);
                    }
                } else {
                    for (k, x) in s.quantities::<DampingPerArea>(bounds::TISSUE_DAMPING)? {
                        l.damping_pa_s_m[k] = x;
                        inputs[k].tissue_damping_pa_s_m = Some(x);
                    }
                }
            }
            "tissue.youngs_modulus" | "tissue.retardation_time" => {
                let Some(fe) = self.tissue.fe_mut() else {
                    return Err(NotInPlace::Key(path.to_string()));
                };
                if index.is_some() {
                    return Err(s.value_error("a tissue key has no bladder index"));
                }
                if without_index(path) == "tissue.retardation_time" {
                    fe.retardation_s = s.scalar::<Time>(bounds::RETARDATION_TIME)?;
                } else if fe.imported.is_some() || !fe.skin_layers.is_empty() || !fe.rods.is_empty()
                {
                    return Err(structure(
                        "each region of the mesh takes E unless it sets its own",
                    ));
                } else if fe.large_strain.is_some() {
                    return Err(structure("the large-strain law's constants follow E"));
                } else {
                    fe.material.youngs_modulus_pa = s.scalar::<Pressure>(bounds::YOUNGS_MODULUS)?;
                }
            }
            "schedule.mass_flow" => {
                let rho0 = self.reference.density_kg_m3;
                for (k, m) in
                    s.per_bladder::<Flow>(|f| f.mass_flow_kg_s(rho0), bounds::MASS_FLOW)?
                {
                    let valving = &mut self.bladders[k].valving;
                    if !matches!(valving.inflation, Inflation::Pump { .. }) {
                        return Err(NotInPlace::Key(path.to_string()));
                    }
                    if valving.relief.is_some() {
                        return Err(structure("the relief valve's conductance follows the flow"));
                    }
                    valving.inflation = Inflation::Pump { mass_flow_kg_s: m };
                }
            }
            _ => return Err(NotInPlace::Key(path.to_string())),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn bundled(name: &str) -> (std::path::PathBuf, String) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../studies")
            .join(name);
        let text = std::fs::read_to_string(&path).unwrap();
        (path, text)
    }

    /// The study resolved from `text` with `path` set to `value` in its document (None: the
    /// document or the study is refused).
    fn resolved_with(
        file: &Path,
        text: &str,
        path: &str,
        value: &toml::Value,
    ) -> Option<ResolvedStudy> {
        let mut doc: toml::Table = text.parse().unwrap();
        let n = crate::resolve_str(file, text).unwrap().bladders.len();
        crate::document::set_path(&mut doc, path, value.clone(), n).ok()?;
        crate::resolve_str(file, &toml::to_string(&doc).unwrap()).ok()
    }

    /// A study-file string value.
    fn s(x: &str) -> toml::Value {
        toml::Value::String(x.into())
    }

    /// (study, path, value, set in place) of the test below: on the lumped phantom (its
    /// bladders' keys, then its tissue's and schedule's), then on the FE tissues.
    fn cases() -> Vec<(&'static str, &'static str, toml::Value, bool)> {
        (bladder_cases().into_iter())
            .chain(tissue_and_schedule_cases())
            .chain(fe_cases())
            .collect()
    }

    /// The lumped phantom's bladder keys: in range, out of range, or not a key set in place
    /// (the area).
    fn bladder_cases() -> Vec<(&'static str, &'static str, toml::Value, bool)> {
        let list = |xs: &[&str]| toml::Value::Array(xs.iter().map(|x| s(x)).collect());
        let six = |x: &str| list(&[x; 6]);
        vec![
            (
                "paper-phantom-lumped.toml",
                "bladders.initial_thickness",
                s("4.5 mm"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders[2].initial_thickness",
                s("0.7 cm"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.initial_thickness",
                s("0 mm"),
                false,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.initial_thickness",
                s("-1 mm"),
                false,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.initial_thickness",
                list(&["1 mm", "2 mm"]),
                false,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.initial_thickness",
                six("3.3e-3 m"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.initial_thickness",
                s("3 kPa"),
                false,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.dead_volume",
                s("12 mL"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders[3].dead_volume",
                s("2.5 mL"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.wall_stiffness",
                s("2.5e6 Pa/m"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.wall_stiffness",
                s("0 Pa/m"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.wall_stiffness[6]",
                s("-1 Pa/m"),
                false,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.shell_stiffness",
                s("3e5 Pa/m"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.shell_stiffness",
                s("0 Pa/m"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.wall_damping",
                s("40 kPa*s/m"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "bladders.area",
                s("0.02 m^2"),
                false,
            ),
        ]
    }

    /// The lumped phantom's tissue and schedule keys: in range, out of range, or not a key set
    /// in place (E of a lumped tissue).
    fn tissue_and_schedule_cases() -> Vec<(&'static str, &'static str, toml::Value, bool)> {
        vec![
            (
                "paper-phantom-lumped.toml",
                "tissue.stiffness",
                s("1.2e7 Pa/m"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "tissue.stiffness[3]",
                s("0 Pa/m"),
                false,
            ),
            (
                "paper-phantom-lumped.toml",
                "tissue.damping",
                s("2 kPa*s/m"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "schedule.mass_flow",
                s("0.3 L/min"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "schedule.mass_flow",
                s("7.25e-6 kg/s"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "schedule.mass_flow[4]",
                s("9 mg/s"),
                true,
            ),
            (
                "paper-phantom-lumped.toml",
                "schedule.mass_flow",
                s("-1 mg/s"),
                false,
            ),
            (
                "paper-phantom-lumped.toml",
                "tissue.youngs_modulus",
                s("30 kPa"),
                false,
            ),
        ]
    }

    /// The FE tissues': in range, out of range, not a key set in place (K_s of an FE tissue),
    /// or E on a mesh whose regions may set their own (a mesh file's, or the layers under the
    /// skin of cuffsim's own).
    fn fe_cases() -> Vec<(&'static str, &'static str, toml::Value, bool)> {
        vec![
            (
                "paper-phantom.toml",
                "tissue.youngs_modulus",
                s("31.5 kPa"),
                true,
            ),
            (
                "paper-phantom.toml",
                "tissue.youngs_modulus",
                s("0 kPa"),
                false,
            ),
            (
                "paper-phantom.toml",
                "tissue.retardation_time",
                s("0.25 s"),
                true,
            ),
            (
                "paper-phantom.toml",
                "tissue.stiffness",
                s("1e7 Pa/m"),
                false,
            ),
            (
                "paper-phantom.toml",
                "bladders[5].wall_stiffness",
                s("7e5 Pa/m"),
                true,
            ),
            (
                "three-layer-limb.toml",
                "tissue.youngs_modulus",
                s("40 kPa"),
                false,
            ),
            (
                "calf-sequential-layered.toml",
                "tissue.youngs_modulus",
                s("40 kPa"),
                false,
            ),
        ]
    }

    #[test]
    fn a_study_set_in_place_equals_the_study_resolved_from_the_edited_document() {
        let cases = cases();
        for (study, path, value, expected) in &cases {
            let (file, text) = bundled(study);
            let base = crate::resolve_str(&file, &text).unwrap();
            let reference = resolved_with(&file, &text, path, value);
            let mut set = base.clone();
            let outcome = set.set_in_place(path, value);
            assert_eq!(
                outcome.is_ok(),
                *expected,
                "{study} {path} = {value}: {outcome:?}"
            );
            match outcome {
                Ok(()) => {
                    let reference = reference.unwrap_or_else(|| {
                        panic!("{study} {path} = {value}: set in place, but resolution refuses it")
                    });
                    assert!(
                        set == reference,
                        "{study} {path} = {value}: in place differs from the resolved document"
                    );
                    assert!(set != base, "{study} {path} = {value}: nothing changed");
                }
                Err(e) => assert_eq!(
                    set, base,
                    "{study} {path}: a refusal ({e}) changed the study"
                ),
            }
        }
    }
}
