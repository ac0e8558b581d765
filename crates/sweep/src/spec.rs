//! The sweep file: its schema, and the cases it stands for.
//!
//! ```toml
//! [study]
//! name = "fig10-a"
//! kind = "sweep"
//!
//! [sweep]
//! base = "paper-phantom-lumped.toml"     # relative to this file
//! mode = "grid"                          # grid (default) | list | latin_hypercube
//! plot = ["peak_pc_mmhg"]                # metrics to plot (default: peak_pc_mmhg)
//! set = { "schedule.inflate" = "2 s" }   # keys of the base study fixed in every case
//!
//! [[sweep.parameters]]
//! path = "bladders.wall_stiffness"       # a key of the base study; bladders[2].key = bladder 2 only
//! values = ["1e5 Pa/m", "1e6 Pa/m"]      # or from = .., to = .., steps = .., spacing = "log"
//!
//! [[sweep.parameters]]
//! path = "tissue.material"               # a choice: words, not numbers
//! values = ["linear", "neo_hookean"]     # cases.csv writes the word; its SI value is the index
//! ```

use cuffsim_study::InputError;
use cuffsim_study::document::value_text;
use cuffsim_study::error::Source;
use cuffsim_study::schema::Sp;
use rand::{Rng, SeedableRng};
use serde::Deserialize;
use std::ops::Range;

/// How the cases are formed from the parameters' values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Every combination (the first parameter varies slowest).
    #[default]
    Grid,
    /// Case i takes the i-th value of every parameter (equal-length lists).
    List,
    /// `samples` cases, each parameter's range cut into `samples` strata, one draw per stratum,
    /// strata shuffled independently per parameter (seeded: the same file gives the same cases).
    LatinHypercube,
}

/// Spacing of `from`..`to` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Spacing {
    /// Equal steps.
    #[default]
    Linear,
    /// Equal ratios (both ends positive).
    Log,
}

/// One varied parameter.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParameterSpec {
    /// Its key in the base study, `table.key` or `bladders[k].key` (bladder k, 1-based).
    pub path: Sp<String>,
    /// Explicit values (numbers in SI, or strings with units).
    pub values: Option<Sp<Vec<toml::Value>>>,
    /// First value of a range.
    pub from: Option<Sp<toml::Value>>,
    /// Last value of a range.
    pub to: Option<Sp<toml::Value>>,
    /// Number of values of a grid range (>= 2).
    pub steps: Option<Sp<i64>>,
    /// Spacing of a grid range.
    pub spacing: Option<Sp<Spacing>>,
    /// Names of list values (each value a per-bladder list such as a graded pressure): one word
    /// per value, which cases.csv and the plots write for it.
    pub labels: Option<Sp<Vec<String>>>,
}

/// `[sweep]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSection {
    /// The base study file, relative to the sweep file.
    pub base: Sp<String>,
    /// How cases are formed.
    pub mode: Option<Sp<Mode>>,
    /// Latin hypercube: number of cases.
    pub samples: Option<Sp<i64>>,
    /// Latin hypercube: seed of the draw (default 1).
    pub seed: Option<Sp<i64>>,
    /// Metrics to plot: a bladder figure (the per-bladder columns without the `b<k>_`
    /// prefix), a vein figure (the `[veins]` lines' columns without the `<line>.` prefix) or a
    /// clinical figure (`clinical.<figure>` without the prefix).
    pub plot: Option<Sp<Vec<String>>>,
    /// Keys of the base study set in every case, path = value (fixed overrides).
    pub set: Option<Sp<toml::Table>>,
    /// The varied parameters.
    pub parameters: Sp<Vec<ParameterSpec>>,
}

/// A whole sweep file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// `[study]`.
    pub study: cuffsim_study::schema::StudySection,
    /// `[sweep]`.
    pub sweep: SweepSection,
}

/// One value of one parameter: what goes into the study file, and its SI value.
#[derive(Debug, Clone, PartialEq)]
pub struct Value {
    /// The TOML value written at the parameter's path.
    pub toml: toml::Value,
    /// The same in SI units.
    pub si: f64,
    /// The SI unit ("" for a bare number and a choice).
    pub si_unit: &'static str,
    /// A choice (a word such as `"neo_hookean"`, not a number): the word. Its `si` is its
    /// index in the parameter's values.
    pub choice: Option<String>,
}

/// A parameter with the values it takes.
#[derive(Debug, Clone)]
pub struct Parameter {
    /// Its path in the base study.
    pub path: String,
    /// Where the path is written in the sweep file.
    pub path_span: Range<usize>,
    /// Where its values are written.
    pub values_span: Range<usize>,
    /// Grid and list: the values; Latin hypercube: empty.
    pub values: Vec<Value>,
    /// Latin hypercube: the range (from, to) and the unit text.
    pub range: Option<(f64, f64, String)>,
}

/// A number with its unit text, for interpolating ranges.
pub(crate) fn number_unit(v: &toml::Value) -> Option<(f64, String)> {
    match v {
        toml::Value::String(s) => cuffsim_study::units::number_and_unit(s),
        toml::Value::Integer(i) => Some((*i as f64, String::new())),
        toml::Value::Float(f) => Some((*f, String::new())),
        _ => None,
    }
}

/// The TOML value of a number in a unit (a bare number when the unit is empty).
pub fn with_unit(v: f64, unit: &str) -> toml::Value {
    if unit.is_empty() {
        toml::Value::Float(v)
    } else if v == 0.0 || (1e-4..1e6).contains(&v.abs()) {
        toml::Value::String(format!("{v} {unit}"))
    } else {
        toml::Value::String(format!("{v:e} {unit}"))
    }
}

fn to_value(
    src: &Source,
    span: &Range<usize>,
    key: &str,
    v: &toml::Value,
) -> Result<Value, InputError> {
    let text = value_text(v).ok_or_else(|| {
        src.error_at(
            span.clone(),
            key,
            "expected a number or a string with a unit",
        )
    })?;
    if let toml::Value::String(word) = v
        && is_word(word)
    {
        return Ok(Value {
            toml: v.clone(),
            si: f64::NAN,
            si_unit: "",
            choice: Some(word.clone()),
        });
    }
    let (si, si_unit) =
        cuffsim_study::units::to_si_any(&text).map_err(|e| src.error_at(span.clone(), key, e))?;
    Ok(Value {
        toml: v.clone(),
        si,
        si_unit,
        choice: None,
    })
}

/// A choice's value: a word of letters, digits and `_`, starting with a letter (`"linear"`,
/// `"neo_hookean"`, `"axisymmetric"`), where a quantity starts with its number.
fn is_word(text: &str) -> bool {
    text.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && text.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// List values (each a per-bladder list, `values = [["45 mmHg", ...], [...]]`) with their
/// `labels`: choices named by the labels, the SI value each one's index. None when the values
/// are not lists (then `labels` is refused).
fn list_values(
    src: &Source,
    key: &str,
    vals: &Sp<Vec<toml::Value>>,
    labels: Option<&Sp<Vec<String>>>,
) -> Result<Option<Vec<Value>>, InputError> {
    let lists = vals.get_ref().iter().filter(|v| v.is_array()).count();
    if lists == 0 {
        return match labels {
            None => Ok(None),
            Some(l) => Err(src.error_at(
                l.span(),
                &format!("{key}.labels"),
                "labels name list values (a per-bladder list per case); these values are not lists",
            )),
        };
    }
    if lists < vals.get_ref().len() {
        return Err(src.error_at(
            vals.span(),
            &format!("{key}.values"),
            "give every value as a list (one per bladder) or none",
        ));
    }
    let Some(labels) = labels else {
        return Err(src.error_at(
            vals.span(),
            &format!("{key}.values"),
            "list values need `labels`, one word per list (such as [\"uniform\", \"graded\"])",
        ));
    };
    let names = labels.get_ref();
    if names.len() != lists || names.iter().any(|n| !is_word(n)) {
        return Err(src.error_at(
            labels.span(),
            &format!("{key}.labels"),
            format!(
                "expected {lists} words (letters, digits and _, starting with a letter), one per list value, found {names:?}"
            ),
        ));
    }
    Ok(Some(
        (vals.get_ref().iter().zip(names).enumerate())
            .map(|(i, (v, name))| Value {
                toml: v.clone(),
                si: i as f64,
                si_unit: "",
                choice: Some(name.clone()),
            })
            .collect(),
    ))
}

/// A parameter's values are all numbers or all choices; a choice's SI value is its index.
fn number_choices(
    src: &Source,
    span: &Range<usize>,
    key: &str,
    values: &mut [Value],
) -> Result<(), InputError> {
    let choices = values.iter().filter(|v| v.choice.is_some()).count();
    if choices == 0 {
        return Ok(());
    }
    if choices < values.len() {
        return Err(src.error_at(
            span.clone(),
            key,
            "give numbers (with units) or words (a choice such as \"linear\"), not both",
        ));
    }
    for (i, v) in values.iter_mut().enumerate() {
        v.si = i as f64;
    }
    Ok(())
}

/// A parameter's explicit `values`: numbers or strings with units, words of a choice, or
/// per-bladder lists with their labels.
fn listed_values(
    src: &Source,
    (key, path): (&str, &str),
    p: &ParameterSpec,
    vals: &Sp<Vec<toml::Value>>,
    mode: Mode,
) -> Result<Vec<Value>, InputError> {
    if mode == Mode::LatinHypercube {
        return Err(src.error_at(
            vals.span(),
            &format!("{key}.values"),
            "a Latin hypercube draws from a range: give `from` and `to` instead of `values`",
        ));
    }
    if vals.get_ref().is_empty() {
        return Err(src.error_at(
            vals.span(),
            &format!("{key}.values"),
            format!("`{path}`: an empty list of values"),
        ));
    }
    if let Some(lists) = list_values(src, key, vals, p.labels.as_ref())? {
        return Ok(lists);
    }
    let mut values = vals
        .get_ref()
        .iter()
        .map(|v| to_value(src, &vals.span(), &format!("{key}.values"), v))
        .collect::<Result<Vec<_>, _>>()?;
    number_choices(src, &vals.span(), &format!("{key}.values"), &mut values)?;
    Ok(values)
}

/// A parameter given as a range `from`..`to`: its `steps` values (grid, list), or, for a
/// Latin hypercube, no values and the range with its unit.
#[allow(clippy::type_complexity)]
fn ranged_values(
    src: &Source,
    (key, path): (&str, &str),
    p: &ParameterSpec,
    (from, to): (&Sp<toml::Value>, &Sp<toml::Value>),
    mode: Mode,
) -> Result<(Vec<Value>, Option<(f64, f64, String)>), InputError> {
    let span = from.span().start..to.span().end;
    if let Some(l) = &p.labels {
        return Err(src.error_at(
            l.span(),
            &format!("{key}.labels"),
            "labels name list values; a range's values are numbers",
        ));
    }
    let (Some((a, ua)), Some((b, ub))) = (number_unit(from.get_ref()), number_unit(to.get_ref()))
    else {
        return Err(src.error_at(
            span,
            &format!("{key}.from"),
            "expected numbers or strings with units",
        ));
    };
    if ua != ub {
        return Err(src.error_at(
            span,
            &format!("{key}.to"),
            format!("`from` is in \"{ua}\" and `to` in \"{ub}\": give both ends in one unit"),
        ));
    }
    if !(a.is_finite() && b.is_finite()) || a == b {
        return Err(src.error_at(
            span,
            &format!("{key}.to"),
            format!("`{path}`: an empty range ({a} to {b})"),
        ));
    }
    let spacing = p.spacing.as_ref().map_or(Spacing::Linear, |s| *s.get_ref());
    if spacing == Spacing::Log && !(a > 0.0 && b > 0.0) {
        return Err(src.error_at(
            span,
            &format!("{key}.spacing"),
            "log spacing needs both ends positive",
        ));
    }
    if mode == Mode::LatinHypercube {
        if let Some(steps) = &p.steps {
            return Err(src.error_at(
                steps.span(),
                &format!("{key}.steps"),
                "a Latin hypercube takes `sweep.samples`, not per-parameter steps",
            ));
        }
        return Ok((Vec::new(), Some((a, b, ua))));
    }
    let Some(steps) = &p.steps else {
        return Err(src.error_at(
            span,
            &format!("{key}.steps"),
            "a range needs `steps` (>= 2)",
        ));
    };
    let n = *steps.get_ref();
    if n < 2 {
        return Err(src.error_at(
            steps.span(),
            &format!("{key}.steps"),
            format!("must be >= 2, found {n}"),
        ));
    }
    let values = (0..n)
        .map(|k| {
            let f = k as f64 / (n - 1) as f64;
            let v = match spacing {
                Spacing::Linear => a + f * (b - a),
                Spacing::Log => a * (b / a).powf(f),
            };
            to_value(src, &span, &format!("{key}.from"), &with_unit(v, &ua))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((values, None))
}

/// Read the parameters, with their values, checking what can be checked without the base
/// study (empty ranges, missing ends, mismatched units).
pub fn parameters(src: &Source, file: &SweepFile) -> Result<(Mode, Vec<Parameter>), InputError> {
    let sw = &file.sweep;
    let mode = sw.mode.as_ref().map_or(Mode::Grid, |m| *m.get_ref());
    if sw.parameters.get_ref().is_empty() {
        return Err(src.error_at(
            sw.parameters.span(),
            "sweep.parameters",
            "no parameters to vary",
        ));
    }
    let mut out = Vec::new();
    for (i, p) in sw.parameters.get_ref().iter().enumerate() {
        let key = format!("sweep.parameters[{}]", i + 1);
        let path = p.path.get_ref().trim().to_string();
        let path_span = p.path.span();
        if path.is_empty() {
            return Err(src.error_at(path_span, &format!("{key}.path"), "empty path"));
        }
        let (values, values_span, range) = match (&p.values, &p.from, &p.to) {
            (Some(vals), None, None) => (
                listed_values(src, (&key, &path), p, vals, mode)?,
                vals.span(),
                None,
            ),
            (None, Some(from), Some(to)) => {
                let (values, range) = ranged_values(src, (&key, &path), p, (from, to), mode)?;
                (values, from.span().start..to.span().end, range)
            }
            _ => {
                return Err(src.error_at(
                    p.path.span(),
                    &key,
                    format!("`{path}`: give either `values` or both `from` and `to`"),
                ));
            }
        };
        out.push(Parameter {
            path,
            path_span,
            values_span,
            values,
            range,
        });
    }
    if mode == Mode::List {
        let n = out[0].values.len();
        if let Some(p) = out.iter().find(|p| p.values.len() != n) {
            return Err(src.error_at(
                p.values_span.clone(),
                "sweep.parameters",
                format!(
                    "list mode pairs the i-th values: `{}` has {} values, `{}` has {n}",
                    p.path,
                    p.values.len(),
                    out[0].path
                ),
            ));
        }
    }
    Ok((mode, out))
}

/// The cases: for each, the index of the value of each parameter (grid, list) or the drawn
/// values (Latin hypercube), as `Value`s in parameter order.
pub fn cases(
    src: &Source,
    file: &SweepFile,
    mode: Mode,
    params: &[Parameter],
) -> Result<Vec<Vec<Value>>, InputError> {
    match mode {
        Mode::Grid => {
            let mut out: Vec<Vec<Value>> = vec![Vec::new()];
            for p in params {
                out = out
                    .into_iter()
                    .flat_map(|prefix| {
                        p.values.iter().map(move |v| {
                            let mut c = prefix.clone();
                            c.push(v.clone());
                            c
                        })
                    })
                    .collect();
            }
            Ok(out)
        }
        Mode::List => Ok((0..params[0].values.len())
            .map(|i| params.iter().map(|p| p.values[i].clone()).collect())
            .collect()),
        Mode::LatinHypercube => {
            let sw = &file.sweep;
            let Some(samples) = &sw.samples else {
                return Err(src.error_at(
                    sw.base.span(),
                    "sweep.samples",
                    "a Latin hypercube needs `samples`",
                ));
            };
            let n = *samples.get_ref();
            if n < 1 {
                return Err(src.error_at(
                    samples.span(),
                    "sweep.samples",
                    format!("must be >= 1, found {n}"),
                ));
            }
            let n = n as usize;
            let seed = sw.seed.as_ref().map_or(1, |s| *s.get_ref()) as u64;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut columns: Vec<Vec<Value>> = Vec::new();
            for p in params {
                let (a, b, unit) = p.range.clone().expect("ranges for a Latin hypercube");
                // A seeded Fisher-Yates permutation of the strata.
                let mut strata: Vec<usize> = (0..n).collect();
                for i in (1..n).rev() {
                    let j = rng.random_range(0..=i);
                    strata.swap(i, j);
                }
                let col = strata
                    .iter()
                    .map(|&s| {
                        let u: f64 = rng.random();
                        let v = a + (s as f64 + u) / n as f64 * (b - a);
                        let key = "sweep.parameters";
                        to_value(src, &p.values_span, key, &with_unit(v, &unit))
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                columns.push(col);
            }
            Ok((0..n)
                .map(|i| columns.iter().map(|c| c[i].clone()).collect())
                .collect())
        }
    }
}
