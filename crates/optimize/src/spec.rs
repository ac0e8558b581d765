//! The optimize and calibrate study files: their schema, and their resolution into a
//! [`Problem`] (every value in SI, every error located in the file).
//!
//! ```toml
//! [study]
//! name = "optimise-gradient"
//! kind = "optimize"                      # or "calibrate"
//!
//! [optimize]
//! base = "paper-phantom-lumped.toml"     # a simulate study, relative to this file
//! objective = "mean"                     # robust scenarios: "mean" (default) or "worst"
//!
//! [[optimize.variables]]
//! path = "bladders.initial_thickness"    # a key of the base study
//! bladders = "each"                      # "all" (one shared value, default), "each", or groups [[1, 2], [3]]
//! from = "1 mm"                          # bounds, any unit of the key's dimension
//! to = "10 mm"
//! start = "3 mm"                         # default: the base study's value
//!
//! [[optimize.targets]]
//! bladder = 1                            # or vein = "deep" (FE tissue with vein points)
//! plateau = "50 mmHg"                    # a trapezoid (start, rise, plateau, release, fall) ...
//! rise = "5 s"
//! release = "30 s"                       # ... or time = [...], pressure = [...], or file = "x.csv"
//!
//! [[optimize.venous]]                    # a [veins] line's figure: a goal or limits
//! vein = "deep"                          # (crate::venous)
//! figure = "expelled_volume_ml"
//! goal = "maximise"                      # or "minimise"; or at_least / at_most = number
//!
//! [optimize.constraints]
//! max_pressure = "80 mmHg"               # bladder gauge pressure, every bladder, whole run
//! max_contact_pressure = "60 mmHg"       # contact pressure, every bladder, whole run
//! gradient = true                        # plateau contact pressure distal >= proximal
//! pump_capacity = "60 mg/s"              # sum of the pumps' mass flows
//!
//! [[optimize.scenarios]]                 # robust design: several tissues at once
//! name = "soft calf"
//! set = { "tissue.youngs_modulus" = "30 kPa" }
//! ```

use crate::subproblem::Aggregation;
use crate::trust_region::Settings;
use crate::variables::{Scale, Variable, get_path};
use cuffsim_study::document::value_text;
use cuffsim_study::error::Source;
use cuffsim_study::schema::{Sp, SpQ};
use cuffsim_study::units::{Pressure, Time, to_si_any};
use cuffsim_study::{Assets, InputError, ResolvedStudy, resolve_str_with};
use serde::Deserialize;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One `[[optimize.variables]]` (or `[[calibrate.variables]]`) entry.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariableSpec {
    /// Key of the base study (`bladders[2].key` for one bladder).
    pub path: Sp<String>,
    /// `"all"` (one shared value, the default), `"each"` (one per bladder) or groups of
    /// bladder numbers, each group one shared value.
    pub bladders: Option<Sp<toml::Value>>,
    /// Lower bound.
    pub from: Sp<toml::Value>,
    /// Upper bound.
    pub to: Sp<toml::Value>,
    /// Start value (default: the base study's).
    pub start: Option<Sp<toml::Value>>,
    /// `log` (default for positive bounds) or `linear`.
    pub scale: Option<Sp<Scale>>,
}

/// One `[[optimize.targets]]` entry.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// The bladder whose contact pressure is targeted (1-based).
    pub bladder: Option<Sp<i64>>,
    /// Or the vein point whose mean tissue pressure is targeted (FE tissue).
    pub vein: Option<Sp<String>>,
    /// Weight of this target in the objective (default 1).
    pub weight: Option<Sp<f64>>,
    /// Trapezoid: start of the rise (default 0 s).
    pub start: Option<SpQ<Time>>,
    /// Trapezoid: rise time from 0 to the plateau.
    pub rise: Option<SpQ<Time>>,
    /// Trapezoid: plateau pressure.
    pub plateau: Option<SpQ<Pressure>>,
    /// Trapezoid: time the release starts (default: end of the first hold).
    pub release: Option<SpQ<Time>>,
    /// Trapezoid: fall time from the plateau to 0 (default 1 s).
    pub fall: Option<SpQ<Time>>,
    /// Sampled curve: times.
    pub time: Option<Sp<Vec<cuffsim_study::units::Quantity<Time>>>>,
    /// Sampled curve: pressures.
    pub pressure: Option<Sp<Vec<cuffsim_study::units::Quantity<Pressure>>>>,
    /// Sampled curve from a CSV file (relative to this file): `time_s` and a pressure column.
    pub file: Option<Sp<String>>,
    /// The file's pressure column (default `pc<k>_pa`, the column of `timeseries.csv`).
    pub column: Option<Sp<String>>,
    /// Time window over which the mismatch counts (default the whole run).
    pub window: Option<Sp<Vec<cuffsim_study::units::Quantity<Time>>>>,
}

/// `[optimize.constraints]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstraintsSpec {
    /// Largest gauge pressure in any bladder at any time.
    pub max_pressure: Option<SpQ<Pressure>>,
    /// Largest contact pressure under any bladder at any time (the skin's limit).
    pub max_contact_pressure: Option<SpQ<Pressure>>,
    /// Plateau contact pressure (mean over the hold) non-increasing from distal to proximal.
    pub gradient: Option<Sp<bool>>,
    /// Largest sum of the pumps' mass flows.
    pub pump_capacity: Option<Sp<cuffsim_study::units::Flow>>,
}

/// One `[[optimize.scenarios]]`: a tissue (or anything else) the design must also serve.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Name, for reports.
    pub name: Sp<String>,
    /// Keys of the base study to set, path = value.
    pub set: Sp<toml::Table>,
}

/// `[optimize]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizeSection {
    /// The base study, relative to this file.
    pub base: Sp<String>,
    /// Fixed changes to the base study for this optimisation, path = value.
    pub set: Option<Sp<toml::Table>>,
    /// The design variables.
    pub variables: Sp<Vec<VariableSpec>>,
    /// The targets (none: the venous goals alone are the objective).
    pub targets: Option<Sp<Vec<TargetSpec>>>,
    /// Objectives and limits on the venous figures.
    #[serde(default)]
    pub venous: Vec<crate::venous::VenousSpec>,
    /// Constraints.
    #[serde(default)]
    pub constraints: ConstraintsSpec,
    /// Robust design: scenarios (default: the base study alone).
    #[serde(default)]
    pub scenarios: Vec<ScenarioSpec>,
    /// `mean` or `worst` over the scenarios.
    pub objective: Option<Sp<Aggregation>>,
    /// Root-mean-square mismatch below which the targets count as met (default 1 mmHg).
    pub tolerance: Option<SpQ<Pressure>>,
    /// Iteration limit (default 100).
    pub max_iterations: Option<Sp<i64>>,
    /// Regularisation eps (default 0).
    pub regularisation: Option<Sp<f64>>,
}

/// `[calibrate]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrateSection {
    /// The base study, relative to this file.
    pub base: Sp<String>,
    /// Fixed changes to the base study (the rig's settings), path = value.
    pub set: Option<Sp<toml::Table>>,
    /// The measured record (CSV, relative to this file): `time_s` and any of the
    /// `p<k>_pa` / `pc<k>_pa` columns of `timeseries.csv` (also `_kpa`, `_mmhg`).
    pub record: Sp<String>,
    /// Which series to fit: `p`, `pc` (default both, as far as the record has them).
    pub fit: Option<Sp<Vec<String>>>,
    /// The parameters to fit.
    pub variables: Sp<Vec<VariableSpec>>,
    /// Iteration limit (default 100).
    pub max_iterations: Option<Sp<i64>>,
}

/// A whole optimize or calibrate file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizeFile {
    /// `[study]`.
    pub study: cuffsim_study::schema::StudySection,
    /// `[optimize]`.
    pub optimize: Option<OptimizeSection>,
    /// `[calibrate]`.
    pub calibrate: Option<CalibrateSection>,
}

/// The two kinds of problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Design optimisation.
    Optimize,
    /// Parameter fit to a record.
    Calibrate,
}

/// A time curve of pressure.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "shape")]
pub enum Curve {
    /// 0 until `start_s`, linear to `plateau_pa` over `rise_s`, flat until `release_s`, linear
    /// to 0 over `fall_s`.
    Trapezoid {
        /// s.
        start_s: f64,
        /// s.
        rise_s: f64,
        /// Pa.
        plateau_pa: f64,
        /// s.
        release_s: f64,
        /// s.
        fall_s: f64,
    },
    /// Piecewise linear through samples (held flat outside them).
    Sampled {
        /// s, increasing.
        time_s: Vec<f64>,
        /// Pa.
        pressure_pa: Vec<f64>,
    },
}

impl Curve {
    /// The target at time t, Pa.
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Curve::Trapezoid {
                start_s,
                rise_s,
                plateau_pa,
                release_s,
                fall_s,
            } => {
                if t <= *start_s {
                    0.0
                } else if t < start_s + rise_s {
                    plateau_pa * (t - start_s) / rise_s
                } else if t <= *release_s {
                    *plateau_pa
                } else if t < release_s + fall_s {
                    plateau_pa * (1.0 - (t - release_s) / fall_s)
                } else {
                    0.0
                }
            }
            Curve::Sampled {
                time_s,
                pressure_pa,
            } => interpolate(time_s, pressure_pa, t),
        }
    }

    /// The curve's plateau (trapezoid) or largest sample, Pa: the pressure scale of the target.
    pub fn level_pa(&self) -> f64 {
        match self {
            Curve::Trapezoid { plateau_pa, .. } => plateau_pa.abs(),
            Curve::Sampled { pressure_pa, .. } => {
                pressure_pa.iter().fold(0.0, |m, p| m.max(p.abs()))
            }
        }
    }
}

/// Linear interpolation in sorted samples, flat outside.
pub use cuffsim_dynamics::series::interpolate;

/// Which simulated series a target or record column is.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Series {
    /// Contact pressure of bladder k (0-based).
    ContactPressure(usize),
    /// Gauge pressure of bladder k (0-based).
    BladderPressure(usize),
    /// Mean tissue pressure at vein point i (0-based), `sum_j pc_j m_ij`.
    VeinPressure(usize),
}

impl Series {
    /// A column-style name: `pc1`, `p3`, `vein:deep`.
    pub fn label(&self, veins: &[String]) -> String {
        match self {
            Series::ContactPressure(k) => format!("pc{}", k + 1),
            Series::BladderPressure(k) => format!("p{}", k + 1),
            Series::VeinPressure(i) => format!("vein_{}", veins[*i]),
        }
    }
}

/// A target: a series, its curve, the window and weight of its mismatch.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Target {
    /// What is targeted.
    pub series: Series,
    /// The desired curve.
    pub curve: Curve,
    /// Weight.
    pub weight: f64,
    /// Window (from, to), s.
    pub window_s: [f64; 2],
}

/// The constraints, in SI.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Constraints {
    /// p_max, Pa.
    pub max_pressure_pa: Option<f64>,
    /// Largest contact pressure, Pa.
    pub max_contact_pressure_pa: Option<f64>,
    /// Plateau gradient distal >= proximal.
    pub gradient: bool,
    /// Largest sum of pump mass flows, kg/s.
    pub pump_capacity_kg_s: Option<f64>,
}

/// A scenario: a name and the base document it starts from.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// The base study with the scenario's keys set.
    pub doc: toml::Table,
    /// The scenario resolved at the start design.
    pub study: ResolvedStudy,
}

/// A measured record (calibrate).
#[derive(Debug, Clone)]
pub struct RigRecord {
    /// The file.
    pub file: PathBuf,
    /// Sample times, s.
    pub time_s: Vec<f64>,
    /// Fitted columns: series and values, Pa.
    pub columns: Vec<(Series, Vec<f64>)>,
}

/// A resolved optimize or calibrate study.
#[derive(Debug, Clone)]
pub struct Problem {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Optimize or calibrate.
    pub kind: Kind,
    /// The file it came from.
    pub file: PathBuf,
    /// The base study file.
    pub base_file: PathBuf,
    /// The base study document.
    pub base_doc: toml::Table,
    /// Number of bladders.
    pub bladders: usize,
    /// Vein point names (FE tissue).
    pub veins: Vec<String>,
    /// The free variables.
    pub variables: Vec<Variable>,
    /// The scenarios (one: the base).
    pub scenarios: Vec<Scenario>,
    /// Optimize: the targets.
    pub targets: Vec<Target>,
    /// Optimize: objectives and limits on the venous figures.
    pub venous: Vec<crate::venous::VenousTerm>,
    /// Calibrate: the record.
    pub record: Option<RigRecord>,
    /// Constraints.
    pub constraints: Constraints,
    /// RMS mismatch counted as met, Pa.
    pub tolerance_pa: f64,
    /// Settings of the loop.
    pub settings: Settings,
    /// The geometry files of the base study, read once for every study resolved from it.
    pub assets: Arc<Assets>,
}

fn si(src: &Source, v: &Sp<toml::Value>, key: &str) -> Result<(f64, &'static str), InputError> {
    let text = value_text(v.get_ref())
        .ok_or_else(|| src.error_at(v.span(), key, "expected a number or a string with a unit"))?;
    to_si_any(&text).map_err(|e| src.error_at(v.span(), key, e))
}

/// The file's kind (optimize or calibrate) and the name of its table.
fn file_kind(src: &Source, file: &OptimizeFile) -> Result<(Kind, &'static str), InputError> {
    use cuffsim_study::schema::StudyKind;
    match file.study.kind.as_ref().map(|k| *k.get_ref()) {
        Some(StudyKind::Optimize) => Ok((Kind::Optimize, "optimize")),
        Some(StudyKind::Calibrate) => Ok((Kind::Calibrate, "calibrate")),
        _ => Err(src.error_at(
            file.study.kind.as_ref().map_or(0..0, |k| k.span()),
            "study.kind",
            "expected \"optimize\" or \"calibrate\"",
        )),
    }
}

/// Read and resolve an optimize or calibrate file; every input error surfaces here.
pub fn prepare(path: &Path) -> Result<Problem, InputError> {
    let text = cuffsim_study::error::read_study_text(path)?;
    let src = Source::new(path, text.clone());
    let file: OptimizeFile = toml::from_str(&text).map_err(|e| src.from_toml(&e))?;
    let (kind, section) = file_kind(&src, &file)?;
    let (base, set, variables_spec) = match (&file.optimize, &file.calibrate, kind) {
        (Some(o), None, Kind::Optimize) => (&o.base, &o.set, &o.variables),
        (None, Some(c), Kind::Calibrate) => (&c.base, &c.set, &c.variables),
        _ => {
            return Err(src.error_at(
                file.study.kind.as_ref().map_or(0..0, |k| k.span()),
                "study.kind",
                format!("a `{section}` study needs a `[{section}]` table, and no other"),
            ));
        }
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let (base_file, base_text) = src.read_base(base, &format!("{section}.base"))?;
    let assets = Arc::new(Assets::default());
    let mut base_study = resolve_str_with(&base_file, &base_text, &assets)?;
    let mut base_doc: toml::Table = base_text
        .parse()
        .map_err(|e: toml::de::Error| Source::new(&base_file, base_text.clone()).from_toml(&e))?;
    if let Some(set) = set {
        let n = base_study.bladders.len();
        let key = format!("{section}.set");
        base_study = cuffsim_study::document::apply_set(
            &src,
            set,
            &key,
            &base_file,
            &mut base_doc,
            n,
            &assets,
        )?;
    }
    if base_study.stepper == cuffsim_study::schema::Stepper::Direct {
        return Err(src.error_at(
            base.span(),
            &format!("{section}.base"),
            "the base study uses the direct stepper; optimisation runs the reduced one",
        ));
    }
    let n = base_study.bladders.len();
    let veins: Vec<String> = (base_study.tissue.model().veins().iter())
        .map(|(name, _)| name.clone())
        .collect();

    // 1. Scenarios (the base alone unless given).
    let scenario_specs: &[ScenarioSpec] = file
        .optimize
        .as_ref()
        .map_or(&[][..], |o| o.scenarios.as_slice());
    let base = BaseStudy {
        doc: &base_doc,
        file: &base_file,
        assets: &assets,
    };
    let scenarios = scenarios(&src, scenario_specs, &base, &base_study, n)?;

    // 2. Variables.
    let variables = variables(&src, section, variables_spec, &base, n, &scenarios)?;

    // 3. Targets or the record.
    let end = cuffsim_dynamics::simulate::schedule_end_s(&base_study.bladders);
    let end = base_study.solver.end_time_s.unwrap_or(end);
    let mut targets = Vec::new();
    let mut venous = Vec::new();
    let mut record = None;
    let mut constraints = Constraints::default();
    let mut tolerance_pa = cuffsim_pneumatics::PA_PER_MMHG;
    let mut settings = Settings::default();
    match kind {
        Kind::Optimize => {
            let o = file.optimize.as_ref().expect("checked above");
            let terms = optimize_terms(&src, dir, o, n, &veins, &base_study, end)?;
            (targets, venous, constraints) = (terms.targets, terms.venous, terms.constraints);
            (tolerance_pa, settings) = (terms.tolerance_pa, terms.settings);
        }
        Kind::Calibrate => {
            let c = file.calibrate.as_ref().expect("checked above");
            record = Some(read_record(&src, dir, c, n)?);
            if let Some(m) = &c.max_iterations {
                settings.max_iterations = positive(&src, m, "calibrate.max_iterations")?;
            }
        }
    }
    Ok(Problem {
        name: file.study.name.get_ref().clone(),
        description: file.study.description.clone().unwrap_or_default(),
        kind,
        file: path.to_path_buf(),
        base_file,
        base_doc,
        bladders: n,
        veins,
        variables,
        scenarios,
        targets,
        venous,
        record,
        constraints,
        tolerance_pa,
        settings,
        assets,
    })
}

/// What `[optimize]` asks beyond the variables: targets, venous terms, constraints, the
/// tolerance and the solver's settings.
struct OptimizeTerms {
    targets: Vec<Target>,
    venous: Vec<crate::venous::VenousTerm>,
    constraints: Constraints,
    tolerance_pa: f64,
    settings: Settings,
}

/// `[optimize]`'s targets, venous terms, constraints, tolerance and settings, checked.
#[allow(clippy::too_many_arguments)]
fn optimize_terms(
    src: &Source,
    dir: &Path,
    o: &OptimizeSection,
    n: usize,
    veins: &[String],
    base_study: &ResolvedStudy,
    end: f64,
) -> Result<OptimizeTerms, InputError> {
    let mut targets = Vec::new();
    let mut constraints = Constraints::default();
    let mut tolerance_pa = cuffsim_pneumatics::PA_PER_MMHG;
    let mut settings = Settings::default();
    let venous = crate::venous::resolve(src, &o.venous, base_study)?;
    let specs = o
        .targets
        .as_ref()
        .map_or(&[][..], |t| t.get_ref().as_slice());
    if specs.is_empty() && !venous.iter().any(|v| v.goal.is_some()) {
        let span = o.targets.as_ref().map_or(0..0, |t| t.span());
        return Err(src.error_at(
            span,
            "optimize.targets",
            "no targets and no venous goal: nothing to optimise",
        ));
    }
    for (i, t) in specs.iter().enumerate() {
        targets.push(target(src, dir, i, t, n, veins, base_study, end)?);
    }
    let c = &o.constraints;
    let positive_pressure = |p: &Option<SpQ<Pressure>>, key: &str| match p {
        Some(p) if !(p.get_ref().si > 0.0) => {
            Err(src.error_at(p.span(), key, "must be a positive gauge pressure"))
        }
        _ => Ok(p.as_ref().map(|p| p.get_ref().si)),
    };
    constraints.max_pressure_pa =
        positive_pressure(&c.max_pressure, "optimize.constraints.max_pressure")?;
    constraints.max_contact_pressure_pa = positive_pressure(
        &c.max_contact_pressure,
        "optimize.constraints.max_contact_pressure",
    )?;
    constraints.gradient = c.gradient.as_ref().is_some_and(|g| *g.get_ref());
    if let Some(q) = &c.pump_capacity {
        let kg_s = q
            .get_ref()
            .mass_flow_kg_s(base_study.reference.density_kg_m3);
        if !(kg_s > 0.0) {
            return Err(src.error_at(
                q.span(),
                "optimize.constraints.pump_capacity",
                "must be a positive flow",
            ));
        }
        constraints.pump_capacity_kg_s = Some(kg_s);
    }
    if let Some(t) = &o.tolerance {
        if !(t.get_ref().si > 0.0) {
            return Err(src.error_at(
                t.span(),
                "optimize.tolerance",
                "must be a positive pressure",
            ));
        }
        tolerance_pa = t.get_ref().si;
    }
    if let Some(a) = &o.objective {
        settings.aggregation = *a.get_ref();
    }
    if let Some(r) = &o.regularisation {
        if !(*r.get_ref() >= 0.0) {
            return Err(src.error_at(r.span(), "optimize.regularisation", "must be >= 0"));
        }
        settings.regularisation = *r.get_ref();
    }
    if let Some(m) = &o.max_iterations {
        settings.max_iterations = positive(src, m, "optimize.max_iterations")?;
    }
    Ok(OptimizeTerms {
        targets,
        venous,
        constraints,
        tolerance_pa,
        settings,
    })
}

/// The scenarios: the base alone, or each `[[optimize.scenarios]]` as the base document with
/// its `set` written in.
fn scenarios(
    src: &Source,
    specs: &[ScenarioSpec],
    base: &BaseStudy<'_>,
    base_study: &ResolvedStudy,
    n: usize,
) -> Result<Vec<Scenario>, InputError> {
    let mut scenarios = Vec::new();
    if specs.is_empty() {
        scenarios.push(Scenario {
            name: "base".into(),
            doc: base.doc.clone(),
            study: base_study.clone(),
        });
    }
    for (i, s) in specs.iter().enumerate() {
        let key = format!("optimize.scenarios[{}]", i + 1);
        let mut doc = base.doc.clone();
        for (p, v) in s.set.get_ref() {
            cuffsim_study::document::set_path(&mut doc, p, v.clone(), n)
                .map_err(|e| src.error_at(s.set.span(), &format!("{key}.set"), e))?;
        }
        let study = resolve_doc(base.file, &doc, base.assets).map_err(|e| {
            src.error_at(
                s.set.span(),
                &format!("{key}.set"),
                format!("scenario `{}`: {}", s.name.get_ref(), e.message),
            )
        })?;
        scenarios.push(Scenario {
            name: s.name.get_ref().clone(),
            doc,
            study,
        });
    }
    Ok(scenarios)
}

fn positive(src: &Source, m: &Sp<i64>, key: &str) -> Result<usize, InputError> {
    if *m.get_ref() < 1 {
        return Err(src.error_at(m.span(), key, "must be at least 1"));
    }
    Ok(*m.get_ref() as usize)
}

/// Resolve a study document (as if it were a file next to the base study), its geometry files
/// from `assets`.
pub fn resolve_doc(
    base_file: &Path,
    doc: &toml::Table,
    assets: &Assets,
) -> Result<ResolvedStudy, InputError> {
    let text = toml::to_string(doc).expect("a TOML table serialises");
    resolve_str_with(base_file, &text, assets)
}

/// The base study of an optimisation, as the variables are checked against it.
struct BaseStudy<'a> {
    doc: &'a toml::Table,
    file: &'a Path,
    assets: &'a Assets,
}

/// The bladder groups of a variable: `None` = the path as written (shared, or one indexed
/// bladder).
fn groups(
    src: &Source,
    key: &str,
    spec: &VariableSpec,
    n: usize,
) -> Result<Option<Vec<Vec<usize>>>, InputError> {
    let Some(b) = &spec.bladders else {
        return Ok(None);
    };
    let bad = |msg: String| src.error_at(b.span(), &format!("{key}.bladders"), msg);
    if spec.path.get_ref().contains('[') {
        return Err(bad(
            "the path already names one bladder; `bladders` is for unindexed paths".into(),
        ));
    }
    match b.get_ref() {
        toml::Value::String(s) if s == "all" => Ok(None),
        toml::Value::String(s) if s == "each" => Ok(Some((1..=n).map(|k| vec![k]).collect())),
        toml::Value::Array(groups) => {
            let mut out = Vec::new();
            let mut seen = vec![false; n + 1];
            for g in groups {
                let g = g.as_array().ok_or_else(|| {
                    bad("groups are lists of bladder numbers, e.g. [[1, 2, 3], [4, 5, 6]]".into())
                })?;
                let mut group = Vec::new();
                for k in g {
                    let k = k
                        .as_integer()
                        .filter(|&k| k >= 1 && k as usize <= n)
                        .ok_or_else(|| bad(format!("bladder numbers run from 1 to {n}")))?
                        as usize;
                    if seen[k] {
                        return Err(bad(format!("bladder {k} is in two groups")));
                    }
                    seen[k] = true;
                    group.push(k);
                }
                if group.is_empty() {
                    return Err(bad("an empty group".into()));
                }
                out.push(group);
            }
            if out.is_empty() {
                return Err(bad("no groups".into()));
            }
            Ok(Some(out))
        }
        _ => Err(bad(
            "expected \"all\", \"each\" or a list of groups such as [[1, 2], [3]]".into(),
        )),
    }
}

/// A path with a bladder index: `table.key` -> `table.key[k]`.
fn indexed(path: &str, k: usize) -> String {
    format!("{path}[{k}]")
}

/// A variable's bounds in SI, their unit, and its scale (log by default for positive bounds).
fn variable_bounds(
    src: &Source,
    key: &str,
    spec: &VariableSpec,
) -> Result<(f64, f64, &'static str, Scale), InputError> {
    let (lo, lo_unit) = si(src, &spec.from, &format!("{key}.from"))?;
    let (hi, hi_unit) = si(src, &spec.to, &format!("{key}.to"))?;
    let span = spec.from.span().start..spec.to.span().end;
    if lo_unit != hi_unit {
        return Err(src.error_at(
            span,
            &format!("{key}.from"),
            format!("`from` is in {lo_unit:?} and `to` in {hi_unit:?}: give both in one dimension"),
        ));
    }
    if !(lo < hi) {
        return Err(src.error_at(
            span,
            &format!("{key}.from"),
            "need from < to (a fixed value belongs in the base study)",
        ));
    }
    let scale = match &spec.scale {
        Some(s) => {
            if *s.get_ref() == Scale::Log && !(lo > 0.0) {
                return Err(src.error_at(
                    s.span(),
                    &format!("{key}.scale"),
                    "a log scale needs positive bounds",
                ));
            }
            *s.get_ref()
        }
        None if lo > 0.0 => Scale::Log,
        None => Scale::Linear,
    };
    Ok((lo, hi, lo_unit, scale))
}

/// One variable of a spec: its name, the paths it writes, and the bladder whose base value
/// it starts from.
type Member = (String, Vec<String>, Option<usize>);

/// The variables one spec stands for: the path itself, or one per group of bladders
/// (`table[1,2].key`).
fn variable_members(
    src: &Source,
    key: &str,
    spec: &VariableSpec,
    path: &str,
    n: usize,
) -> Result<Vec<Member>, InputError> {
    Ok(match groups(src, key, spec, n)? {
        None => {
            let k = cuffsim_study::document::bladder_index(path)
                .map_err(|e| src.error_at(spec.path.span(), &format!("{key}.path"), e))?;
            vec![(path.to_string(), vec![path.to_string()], k.or(Some(1)))]
        }
        Some(groups) => groups
            .iter()
            .map(|g| {
                let (table, name) = path.rsplit_once('.').unwrap_or(("", path));
                let label = format!(
                    "{table}[{}].{name}",
                    g.iter()
                        .map(|k| k.to_string())
                        .collect::<Vec<_>>()
                        .join(",")
                );
                (
                    label,
                    g.iter().map(|&k| indexed(path, k)).collect(),
                    Some(g[0]),
                )
            })
            .collect(),
    })
}

/// A variable's start: `start` in the bounds' unit, or the base study's one value for all the
/// bladders it writes.
#[allow(clippy::too_many_arguments)]
fn start_value(
    src: &Source,
    key: &str,
    spec: &VariableSpec,
    base_doc: &toml::Table,
    (path, n): (&str, usize),
    (name, paths, first): (&str, &[String], Option<usize>),
    lo_unit: &str,
) -> Result<f64, InputError> {
    if let Some(s) = &spec.start {
        let (x, unit) = si(src, s, &format!("{key}.start"))?;
        if unit != lo_unit {
            return Err(src.error_at(
                s.span(),
                &format!("{key}.start"),
                format!("`start` is in {unit:?}, the bounds in {lo_unit:?}"),
            ));
        }
        return Ok(x);
    }
    let plain = cuffsim_study::document::without_index(path);
    let bladders_of = paths
        .iter()
        .map(|p| cuffsim_study::document::bladder_index(p).ok().flatten())
        .collect::<Vec<_>>();
    let mut values = Vec::new();
    let indices: Vec<Option<usize>> = if bladders_of.iter().all(Option::is_none) {
        (1..=n).map(Some).collect()
    } else {
        bladders_of
    };
    for k in indices {
        let v = get_path(base_doc, &plain, k.or(first));
        let x = v
            .as_ref()
            .and_then(value_text)
            .and_then(|t| to_si_any(&t).ok())
            .map(|(x, _)| x);
        values.push(x);
    }
    let first_value = values.first().copied().flatten();
    match first_value {
        Some(x) if values.iter().all(|v| *v == Some(x)) => Ok(x),
        Some(_) => Err(src.error_at(
            spec.path.span(),
            &format!("{key}.start"),
            format!("`{name}`: the base study gives its bladders different values; give `start`"),
        )),
        None => Err(src.error_at(
            spec.path.span(),
            &format!("{key}.start"),
            format!("`{name}`: the base study gives no number for it; give `start`"),
        )),
    }
}

/// Every variable at each bound (the others at their start) must give a valid study, and
/// must leave the FE tissue's factorisation alone.
fn check_variables_resolve(
    src: &Source,
    out: &[(Variable, Range<usize>, String)],
    base: &BaseStudy<'_>,
    n: usize,
    scenarios: &[Scenario],
) -> Result<Vec<Variable>, InputError> {
    let vars: Vec<Variable> = out.iter().map(|(v, _, _)| v.clone()).collect();
    let starts: Vec<f64> = vars.iter().map(|v| v.start).collect();
    for (i, (v, span, key)) in out.iter().enumerate() {
        for x in [v.lower, v.start, v.upper] {
            let mut xs = starts.clone();
            xs[i] = x;
            for sc in scenarios {
                let mut doc = sc.doc.clone();
                crate::variables::apply(&mut doc, &vars, &xs, n)
                    .map_err(|e| src.error_at(span.clone(), &format!("{key}.path"), e))?;
                let study = resolve_doc(base.file, &doc, base.assets).map_err(|e| {
                    src.error_at(
                        span.clone(),
                        &format!("{key}.path"),
                        format!(
                            "`{}` = {x:e} {}: {} (at {})",
                            v.name, v.unit, e.message, e.key
                        ),
                    )
                })?;
                if study.tissue.model().reduction_key() != sc.study.tissue.model().reduction_key() {
                    return Err(src.error_at(
                        span.clone(),
                        &format!("{key}.path"),
                        format!(
                            "`{}` changes the FE tissue beyond its Young's modulus: every evaluation \
                             would need a new factorisation (only E, and keys outside the tissue, can vary; on an \
                             imported mesh, E only when every region takes the tissue's E)",
                            v.name
                        ),
                    ));
                }
            }
        }
    }
    Ok(vars)
}

fn variables(
    src: &Source,
    section: &str,
    specs: &Sp<Vec<VariableSpec>>,
    base: &BaseStudy<'_>,
    n: usize,
    scenarios: &[Scenario],
) -> Result<Vec<Variable>, InputError> {
    if specs.get_ref().is_empty() {
        return Err(src.error_at(
            specs.span(),
            &format!("{section}.variables"),
            "no variables to vary",
        ));
    }
    let mut out: Vec<(Variable, Range<usize>, String)> = Vec::new();
    for (i, spec) in specs.get_ref().iter().enumerate() {
        let key = format!("{section}.variables[{}]", i + 1);
        let path = spec.path.get_ref().trim().to_string();
        let (lo, hi, lo_unit, scale) = variable_bounds(src, &key, spec)?;
        for (name, paths, first) in variable_members(src, &key, spec, &path, n)? {
            let start = start_value(
                src,
                &key,
                spec,
                base.doc,
                (&path, n),
                (&name, &paths, first),
                lo_unit,
            )?;
            if !(lo <= start && start <= hi) {
                return Err(src.error_at(
                    spec.start.as_ref().map_or(spec.path.span(), |s| s.span()),
                    &format!("{key}.start"),
                    format!(
                        "`{name}`: the start value {start:e} {lo_unit} is outside [{lo:e}, {hi:e}]"
                    ),
                ));
            }
            if let Some(other) = out
                .iter()
                .find(|(v, _, _)| v.paths.iter().any(|p| paths.contains(p)))
            {
                return Err(src.error_at(
                    spec.path.span(),
                    &format!("{key}.path"),
                    format!("`{name}` is also written by `{}`", other.0.name),
                ));
            }
            out.push((
                Variable {
                    name,
                    paths,
                    lower: lo,
                    upper: hi,
                    start,
                    unit: lo_unit,
                    scale,
                },
                spec.path.span(),
                key.clone(),
            ));
        }
    }
    check_variables_resolve(src, &out, base, n, scenarios)
}

/// A target's series: a bladder's contact pressure or a vein point's mean tissue pressure.
fn target_series(
    src: &Source,
    key: &str,
    t: &TargetSpec,
    n: usize,
    veins: &[String],
) -> Result<Series, InputError> {
    match (&t.bladder, &t.vein) {
        (Some(b), None) => {
            let k = *b.get_ref();
            if k < 1 || k as usize > n {
                return Err(src.error_at(
                    b.span(),
                    &format!("{key}.bladder"),
                    format!("bladder numbers run from 1 to {n}"),
                ));
            }
            Ok(Series::ContactPressure(k as usize - 1))
        }
        (None, Some(v)) => {
            let i = veins.iter().position(|x| x == v.get_ref()).ok_or_else(|| {
                src.error_at(
                    v.span(),
                    &format!("{key}.vein"),
                    if veins.is_empty() {
                        "the base study has no vein points (FE tissue, `tissue.veins`)".to_string()
                    } else {
                        format!(
                            "no vein point `{}`; the base study has {veins:?}",
                            v.get_ref()
                        )
                    },
                )
            })?;
            Ok(Series::VeinPressure(i))
        }
        _ => Err(src.error(
            key,
            "give `bladder = k` (contact pressure) or `vein = \"name\"` (mean tissue pressure), one of them",
        )),
    }
}

/// A trapezoid target curve: `plateau` reached after `rise` from `start`, released at
/// `release` (by default the first bladder's end of hold) over `fall`.
fn trapezoid(
    src: &Source,
    key: &str,
    t: &TargetSpec,
    base: &ResolvedStudy,
) -> Result<Curve, InputError> {
    let plateau = t
        .plateau
        .as_ref()
        .ok_or_else(|| src.error(&format!("{key}.plateau"), "a trapezoid needs `plateau`"))?;
    let rise = t
        .rise
        .as_ref()
        .ok_or_else(|| src.error(&format!("{key}.rise"), "a trapezoid needs `rise`"))?;
    let start_s = t.start.as_ref().map_or(0.0, |s| s.get_ref().si);
    let sch = &base.bladders[0].schedule;
    let release_s = t
        .release
        .as_ref()
        .map_or(sch.delay_s + sch.inflate_s + sch.hold_s, |r| r.get_ref().si);
    let fall_s = t.fall.as_ref().map_or(1.0, |f| f.get_ref().si);
    if !(rise.get_ref().si > 0.0) || !(fall_s > 0.0) {
        return Err(src.error_at(
            rise.span(),
            &format!("{key}.rise"),
            "rise and fall times must be positive",
        ));
    }
    if !(release_s >= start_s + rise.get_ref().si) {
        return Err(src.error_at(
            t.release.as_ref().map_or(rise.span(), |r| r.span()),
            &format!("{key}.release"),
            "the release must come after the rise",
        ));
    }
    Ok(Curve::Trapezoid {
        start_s,
        rise_s: rise.get_ref().si,
        plateau_pa: plateau.get_ref().si,
        release_s,
        fall_s,
    })
}

/// A sampled target curve given in the file (`time`, `pressure`).
fn sampled(src: &Source, key: &str, t: &TargetSpec) -> Result<Curve, InputError> {
    let (Some(time), Some(pressure)) = (&t.time, &t.pressure) else {
        return Err(src.error(key, "a sampled target needs `time` and `pressure`"));
    };
    let time_s: Vec<f64> = time.get_ref().iter().map(|q| q.si).collect();
    let pressure_pa: Vec<f64> = pressure.get_ref().iter().map(|q| q.si).collect();
    if time_s.len() != pressure_pa.len() || time_s.len() < 2 {
        return Err(src.error_at(
            pressure.span(),
            &format!("{key}.pressure"),
            "`time` and `pressure` need the same number of samples, at least 2",
        ));
    }
    if time_s.windows(2).any(|w| !(w[1] > w[0])) {
        return Err(src.error_at(time.span(), &format!("{key}.time"), "times must increase"));
    }
    Ok(Curve::Sampled {
        time_s,
        pressure_pa,
    })
}

/// A sampled target curve read from a CSV file beside the study: `column`, by default the
/// series' own column of timeseries.csv.
fn curve_from_file(
    src: &Source,
    (dir, key): (&Path, &str),
    (t, f): (&TargetSpec, &Sp<String>),
    series: &Series,
    veins: &[String],
) -> Result<Curve, InputError> {
    let column = t.column.as_ref().map_or_else(
        || match series {
            Series::ContactPressure(k) => format!("pc{}_pa", k + 1),
            Series::BladderPressure(k) => format!("p{}_pa", k + 1),
            Series::VeinPressure(i) => format!("{}_mean_tissue_pressure_pa", veins[*i]),
        },
        |c| c.get_ref().clone(),
    );
    let (time_s, cols) = read_csv_columns(&dir.join(f.get_ref()), std::slice::from_ref(&column))
        .map_err(|e| src.error_at(f.span(), &format!("{key}.file"), e))?;
    let pressure_pa = cols.into_iter().next().flatten().ok_or_else(|| {
        src.error_at(
            f.span(),
            &format!("{key}.column"),
            format!("{} has no column `{column}`", f.get_ref()),
        )
    })?;
    Ok(Curve::Sampled {
        time_s,
        pressure_pa,
    })
}

#[allow(clippy::too_many_arguments)]
fn target(
    src: &Source,
    dir: &Path,
    i: usize,
    t: &TargetSpec,
    n: usize,
    veins: &[String],
    base: &ResolvedStudy,
    end_s: f64,
) -> Result<Target, InputError> {
    let key = format!("optimize.targets[{}]", i + 1);
    let series = target_series(src, &key, t, n, veins)?;
    let weight = match &t.weight {
        Some(w) if !(*w.get_ref() > 0.0) => {
            return Err(src.error_at(w.span(), &format!("{key}.weight"), "must be positive"));
        }
        Some(w) => *w.get_ref(),
        None => 1.0,
    };
    let trapezoid_given = t.plateau.is_some() || t.rise.is_some() || t.release.is_some();
    let sampled_given = t.time.is_some() || t.pressure.is_some();
    let curve = match (trapezoid_given, sampled_given, &t.file) {
        (true, false, None) => trapezoid(src, &key, t, base)?,
        (false, true, None) => sampled(src, &key, t)?,
        (false, false, Some(f)) => curve_from_file(src, (dir, &key), (t, f), &series, veins)?,
        _ => {
            return Err(src.error(
                &key,
                "give one curve: a trapezoid (plateau, rise, ...), samples (time, pressure), or a file",
            ));
        }
    };
    let window_s = match &t.window {
        Some(w) => {
            let v: Vec<f64> = w.get_ref().iter().map(|q| q.si).collect();
            if v.len() != 2 || !(v[0] < v[1]) || v[0] < 0.0 || v[1] > end_s + 1e-9 {
                return Err(src.error_at(
                    w.span(),
                    &format!("{key}.window"),
                    format!(
                        "expected [from, to] with 0 <= from < to <= {end_s} s (the end of the run)"
                    ),
                ));
            }
            [v[0], v[1]]
        }
        None => [0.0, end_s],
    };
    Ok(Target {
        series,
        curve,
        weight,
        window_s,
    })
}

/// `time_s` and the named columns of a CSV file (None: the file has no such column), Pa.
pub type CsvColumns = (Vec<f64>, Vec<Option<Vec<f64>>>);

/// Read `time_s` and the named columns of a CSV file (pressure columns may end in `_pa`,
/// `_kpa` or `_mmhg`; values are returned in Pa). A missing column gives None.
pub fn read_csv_columns(path: &Path, names: &[String]) -> Result<CsvColumns, String> {
    let mut r = csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let header: Vec<String> = r
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?
        .iter()
        .map(|h| h.trim().to_string())
        .collect();
    let time_col = header
        .iter()
        .position(|h| h == "time_s")
        .ok_or_else(|| format!("{}: no `time_s` column", path.display()))?;
    let cols: Vec<Option<(usize, f64)>> = names
        .iter()
        .map(|name| {
            let stem = name.strip_suffix("_pa").unwrap_or(name);
            [
                (format!("{stem}_pa"), 1.0),
                (format!("{stem}_kpa"), 1e3),
                (format!("{stem}_mmhg"), cuffsim_pneumatics::PA_PER_MMHG),
            ]
            .into_iter()
            .find_map(|(h, s)| header.iter().position(|x| *x == h).map(|i| (i, s)))
        })
        .collect();
    let mut time = Vec::new();
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| format!("{}: {e}", path.display()))?;
        let num = |i: usize| -> Result<f64, String> {
            let s = rec.get(i).unwrap_or("").trim();
            s.parse::<f64>().map_err(|_| {
                format!(
                    "{} line {}: column `{}` holds `{s}`, not a number",
                    path.display(),
                    line + 2,
                    header[i]
                )
            })
        };
        let t = num(time_col)?;
        // A repeated time is a jump: cuffsim's timeseries.csv has two rows at every valve
        // switching, the values before and after it. The later row is kept, so the record's
        // times increase and each one weighs once.
        let repeated = time.last() == Some(&t);
        if let Some(&last) = time.last()
            && !(t >= last)
        {
            return Err(format!(
                "{} line {}: time_s must increase ({t} after {last})",
                path.display(),
                line + 2
            ));
        }
        if repeated {
            values.iter_mut().for_each(|v| {
                v.pop();
            });
        } else {
            time.push(t);
        }
        for (j, c) in cols.iter().enumerate() {
            if let Some((i, s)) = c {
                values[j].push(num(*i)? * s);
            }
        }
    }
    if time.len() < 2 {
        return Err(format!("{}: fewer than two samples", path.display()));
    }
    Ok((
        time,
        cols.iter().zip(values).map(|(c, v)| c.map(|_| v)).collect(),
    ))
}

fn read_record(
    src: &Source,
    dir: &Path,
    c: &CalibrateSection,
    n: usize,
) -> Result<RigRecord, InputError> {
    let fit: Vec<String> = c
        .fit
        .as_ref()
        .map_or_else(|| vec!["p".into(), "pc".into()], |f| f.get_ref().clone());
    if let Some(f) = &c.fit
        && (f.get_ref().is_empty() || f.get_ref().iter().any(|s| s != "p" && s != "pc"))
    {
        return Err(src.error_at(
            f.span(),
            "calibrate.fit",
            "expected a list of \"p\" and/or \"pc\"",
        ));
    }
    let mut wanted = Vec::new();
    for k in 0..n {
        for s in &fit {
            wanted.push((
                if s == "p" {
                    Series::BladderPressure(k)
                } else {
                    Series::ContactPressure(k)
                },
                format!("{s}{}_pa", k + 1),
            ));
        }
    }
    let file = dir.join(c.record.get_ref());
    let names: Vec<String> = wanted.iter().map(|(_, n)| n.clone()).collect();
    let (time_s, cols) = read_csv_columns(&file, &names)
        .map_err(|e| src.error_at(c.record.span(), "calibrate.record", e))?;
    let columns: Vec<(Series, Vec<f64>)> = wanted
        .into_iter()
        .zip(cols)
        .filter_map(|((s, _), v)| v.map(|v| (s, v)))
        .collect();
    if columns.is_empty() {
        return Err(src.error_at(
            c.record.span(),
            "calibrate.record",
            format!(
                "{} has none of the columns {} (nor their _kpa / _mmhg forms)",
                c.record.get_ref(),
                names.join(", ")
            ),
        ));
    }
    Ok(RigRecord {
        file,
        time_s,
        columns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_and_samples_interpolate() {
        let c = Curve::Trapezoid {
            start_s: 1.0,
            rise_s: 2.0,
            plateau_pa: 100.0,
            release_s: 5.0,
            fall_s: 1.0,
        };
        for (t, want) in [
            (0.0, 0.0),
            (2.0, 50.0),
            (3.0, 100.0),
            (5.0, 100.0),
            (5.5, 50.0),
            (7.0, 0.0),
        ] {
            assert!((c.at(t) - want).abs() < 1e-12, "{t}");
        }
        let s = Curve::Sampled {
            time_s: vec![0.0, 1.0, 3.0],
            pressure_pa: vec![0.0, 10.0, 30.0],
        };
        assert_eq!(s.at(2.0), 20.0);
        assert_eq!(s.at(-1.0), 0.0);
        assert_eq!(s.at(9.0), 30.0);
    }

    #[test]
    fn a_repeated_time_keeps_the_later_row_and_a_decreasing_one_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.csv");
        std::fs::write(
            &path,
            "time_s,flow1_kg_s,p1_pa\n0,1,10\n1,1,20\n1,0,20\n2,0,30\n",
        )
        .unwrap();
        let (t, cols) = read_csv_columns(&path, &["p1".into(), "flow1_kg_s".into()]).unwrap();
        assert_eq!(t, [0.0, 1.0, 2.0]);
        assert_eq!(cols[0].as_deref(), Some(&[10.0, 20.0, 30.0][..]));
        std::fs::write(&path, "time_s,p1_pa\n0,10\n2,20\n1,30\n").unwrap();
        let err = read_csv_columns(&path, &["p1".into()]).unwrap_err();
        assert!(
            err.contains("line 4") && err.contains("must increase"),
            "{err}"
        );
    }
}
