//! A study as a Python object: its document (the TOML table a study file holds) and its
//! resolution to SI, kept together. `set` edits both the way sweeps do: in place where the
//! study can be (`ResolvedStudy::set_in_place`), by resolving the edited document otherwise.

use crate::arrays;
use crate::convert;
use crate::errors::{from_run_error, study_error, study_error_in};
use crate::run::Run;
use crate::wait::{Watch, wait};
use cuffsim_study::{Assets, ResolvedStudy, document};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A study: its document and its resolution, which always agree.
#[pyclass(module = "cuffsim._cuffsim")]
#[derive(Clone)]
pub struct Study {
    /// The file errors name and relative paths are read from.
    path: PathBuf,
    /// The document, as `set` has edited it.
    doc: toml::Table,
    /// The document resolved to SI.
    resolved: ResolvedStudy,
    /// Geometry files read once for every resolution of this study.
    assets: Arc<Assets>,
}

impl Study {
    /// Resolve `text` read from (or standing for) `path`; `placed`: its errors' lines are the
    /// user's own (a file or TOML text, not a dict).
    fn resolve(py: Python<'_>, path: PathBuf, text: &str, placed: bool) -> PyResult<Study> {
        let assets = Arc::new(Assets::default());
        let resolved = cuffsim_study::resolve_str_with(&path, text, &assets)
            .map_err(|e| study_error(py, &e, placed))?;
        let doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| study_error_in(py, &path, "", e.to_string()))?;
        Ok(Study {
            path,
            doc,
            resolved,
            assets,
        })
    }

    /// The resolved study (for the sweeps).
    pub fn resolved(&self) -> &ResolvedStudy {
        &self.resolved
    }

    /// The document's text and the file it stands for (for the sweeps).
    pub fn document(&self) -> (PathBuf, String) {
        (
            self.path.clone(),
            toml::to_string(&self.doc).expect("a TOML table serialises"),
        )
    }
}

#[pymethods]
impl Study {
    /// Read and resolve a study file.
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Study> {
        let text =
            cuffsim_study::error::read_study_text(&path).map_err(|e| study_error(py, &e, true))?;
        Study::resolve(py, path, &text, true)
    }

    /// Resolve a study file's text; `path` is the file its errors name and its relative paths
    /// are read from (default `<string>.toml` in the working folder).
    #[staticmethod]
    #[pyo3(signature = (text, path = None))]
    fn from_toml(py: Python<'_>, text: &str, path: Option<PathBuf>) -> PyResult<Study> {
        let path = path.unwrap_or_else(|| PathBuf::from("<string>.toml"));
        Study::resolve(py, path, text, true)
    }

    /// Resolve a study given as a dict of tables (the study file's schema); relative paths are
    /// read from `base_dir` (default: the working folder). Errors name the key, not a line.
    #[staticmethod]
    #[pyo3(signature = (table, base_dir = None))]
    fn from_dict(
        py: Python<'_>,
        table: &Bound<'_, PyDict>,
        base_dir: Option<PathBuf>,
    ) -> PyResult<Study> {
        let doc = convert::table(table, "")?;
        let text = toml::to_string(&doc).map_err(|e| {
            pyo3::exceptions::PyValueError::new_err(format!("not a study table: {e}"))
        })?;
        let path = base_dir.unwrap_or_default().join("<dict>");
        Study::resolve(py, path, &text, false)
    }

    /// `study.name`.
    #[getter]
    fn name(&self) -> String {
        self.resolved.name.clone()
    }

    /// The file errors name and relative paths are read from.
    #[getter]
    fn path(&self) -> String {
        self.path.display().to_string()
    }

    /// The number of bladders.
    #[getter]
    fn bladders(&self) -> usize {
        self.resolved.bladders.len()
    }

    /// The study as a study file's text (with every `set` written in).
    fn to_toml(&self) -> String {
        self.document().1
    }

    /// The document's value at `path` (`table.key`, `table.key[k]`, `table[k].key`) as the
    /// file gives it (`"3 mm"`), or None when the file leaves it to its default.
    fn get<'py>(&self, py: Python<'py>, path: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
        let value = document::get_path(&self.doc, path)
            .map_err(|m| study_error_in(py, &self.path, path, m))?;
        value.map(|v| convert::to_python(py, v)).transpose()
    }

    /// Set `path` to `value` ("3 mm", an SI number, a list): the same parser, bounds and
    /// resolution as a study file's value. On an error (StudyError, naming the key) the study
    /// is unchanged.
    fn set(&mut self, py: Python<'_>, path: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let value = convert::to_toml(value, path)?;
        let mut doc = self.doc.clone();
        document::set_path(&mut doc, path, value.clone(), self.resolved.bladders.len())
            .map_err(|m| study_error_in(py, &self.path, path, m))?;
        let mut next = self.resolved.clone();
        if next.set_in_place(path, &value).is_err() {
            let text = toml::to_string(&doc).expect("a TOML table serialises");
            next = cuffsim_study::resolve_str_with(&self.path, &text, &self.assets)
                .map_err(|e| study_error(py, &e, false))?;
        }
        self.doc = doc;
        self.resolved = next;
        Ok(())
    }

    /// `resolved.json`'s text: every value in SI, as the run will take it.
    fn check(&self) -> PyResult<String> {
        serde_json::to_string(&self.resolved)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    /// Simulate the study in memory (the GIL released): a Run.
    fn run(&self, py: Python<'_>) -> PyResult<Run> {
        let study = self.resolved.clone();
        let simulation = wait(py, Watch::default(), move || {
            cuffsim_study::simulate(&study)
        })?;
        let simulation = simulation.map_err(|e| from_run_error(py, &self.path, &e))?;
        Ok(Run::new(simulation))
    }

    /// The FE tissue's compliance C, n x n, m^3/Pa (a new array).
    fn compliance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        if self.resolved.tissue.model().reduction_key().is_none() {
            return Err(study_error_in(
                py,
                &self.path,
                "tissue.model",
                "the compliance needs model = \"fe\" or \"axisymmetric\" (a lumped tissue's compliance is diag(A / K_s))".into(),
            ));
        }
        let study = self.resolved.clone();
        let reduction = wait(py, Watch::default(), move || {
            cuffsim_study::compliance::reduction(&study, false)
        })?;
        let reduction = reduction.map_err(|e| from_run_error(py, &self.path, &e))?;
        let n = reduction.compliance.phi.len();
        arrays::copied(py, reduction.compliance.c_m3_pa, &[n, n])
    }

    /// An independent copy (geometry files shared, as read).
    fn copy(&self) -> Study {
        self.clone()
    }

    /// The large-strain static solve (`cuffsim load`): `pressure` (Pa, or a string with its
    /// unit, "30 kPa") on the footprints of
    /// `bladders` (1-based; all when empty) in `steps` equal load steps; its folder written to
    /// `out` (None: a temporary one, removed). Returns the summary's text.
    /// `progress(done, 1000)` follows the load factor.
    #[pyo3(signature = (pressure, bladders, steps = 1, out = None, progress = None))]
    fn load(
        &self,
        py: Python<'_>,
        pressure: &Bound<'_, PyAny>,
        bladders: Vec<usize>,
        steps: usize,
        out: Option<PathBuf>,
        progress: Option<Bound<'_, PyAny>>,
    ) -> PyResult<String> {
        let pressure_pa = match pressure.extract::<String>() {
            Ok(text) => {
                cuffsim_study::units::parse_with_unit::<cuffsim_study::units::Pressure>(&text)
                    .map_err(|m| study_error_in(py, &self.path, "pressure", m))?
            }
            Err(_) => pressure.extract::<f64>()?,
        };
        if bladders.contains(&0) {
            return Err(study_error_in(
                py,
                &self.path,
                "bladders",
                "bladders are numbered from 1".into(),
            ));
        }
        let request = cuffsim_study::load::LoadRequest {
            pressure_pa,
            bladders: bladders.iter().map(|b| b - 1).collect(),
            steps,
        };
        let (scratch, out_dir) = folder(out, "load")?;
        let counter = Arc::new(AtomicUsize::new(0));
        let watch = Watch {
            cancel: None,
            progress: progress.map(|cb| (cb, counter.clone(), 1000)),
        };
        let study = self.resolved.clone();
        let report = wait(py, watch, move || {
            let mut observe = |p: cuffsim_fem::finite_strain::newton::Progress| {
                if let cuffsim_fem::finite_strain::newton::Progress::Converged { load_factor } = p {
                    counter.store((1000.0 * load_factor) as usize, Ordering::Relaxed);
                }
            };
            let report = cuffsim_study::load::load(&study, &request, &out_dir, &mut observe);
            drop(scratch);
            report
        })?;
        let report = report.map_err(|e| from_run_error(py, &self.path, &e))?;
        serde_json::to_string(&report.summary)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Study({:?}, {} bladders, {} tissue, from {})",
            self.resolved.name,
            self.resolved.bladders.len(),
            self.resolved.tissue.model().name(),
            self.path.display()
        )
    }
}

/// The folder a command writes: `out`, or `name` in a temporary folder removed when the first
/// value is dropped.
pub fn folder(out: Option<PathBuf>, name: &str) -> PyResult<(Option<tempfile::TempDir>, PathBuf)> {
    match out {
        Some(dir) => Ok((None, dir)),
        None => {
            let tmp = tempfile::tempdir().map_err(|e| {
                pyo3::exceptions::PyOSError::new_err(format!("cannot make a temporary folder: {e}"))
            })?;
            let dir = tmp.path().join(name);
            Ok((Some(tmp), dir))
        }
    }
}
