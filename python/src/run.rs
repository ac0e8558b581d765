//! A finished run ([`cuffsim_study::Simulation`]) as a Python object: its series lent to numpy
//! without a copy, its summary, and the CLI's folder written from it.

use crate::arrays;
use crate::errors;
use crate::wait::{Watch, wait};
use cuffsim_study::{Recording, Simulation};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Arc;

/// A run computed in memory. Its time series, compliance and the study it ran are the run's
/// own buffers; nothing is written until `write`.
#[pyclass(frozen, module = "cuffsim._cuffsim")]
pub struct Run {
    simulation: Arc<Simulation>,
}

/// The recording a Python call asks for: `recording.rrd` in its folder, or none.
pub fn recording(file: bool) -> Recording {
    if file {
        Recording::default()
    } else {
        Recording::off()
    }
}

impl Run {
    /// Wrap a finished run.
    pub fn new(simulation: Simulation) -> Run {
        Run {
            simulation: Arc::new(simulation),
        }
    }
}

#[pymethods]
impl Run {
    /// `summary.json`'s text.
    fn summary_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.simulation.summary)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    /// `resolved.json`'s text: the study as it ran, in SI.
    fn resolved_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.simulation.study)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    /// The columns of `timeseries.csv`, in its order: (name, read-only float64 array lent from
    /// the run's own buffer).
    fn columns<'py>(slf: &Bound<'py, Self>) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
        let owner = slf.as_any();
        let sim = &slf.get().simulation;
        cuffsim_study::output::timeseries_columns(&sim.trajectory)
            .into_iter()
            .map(|(name, data)| Ok((name, arrays::borrowed(owner, data, &[data.len()])?)))
            .collect()
    }

    /// The compliance C (n x n, m^3/Pa, read-only, lent from the run) of an FE tissue; None
    /// for a lumped or a large-strain tissue, whose runs hold no linear reduction.
    fn compliance<'py>(slf: &Bound<'py, Self>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(r) = &slf.get().simulation.reduction else {
            return Ok(None);
        };
        let c = &r.compliance.c_m3_pa;
        let n = r.compliance.phi.len();
        arrays::borrowed(slf.as_any(), c, &[n, n]).map(Some)
    }

    /// Each vein line's series (copied: the run holds them row by row), by name: `s_m`
    /// (stations), `time_s`, and per sample and station `area_m2`, `flow_m3_s`, `external_pa`,
    /// `transmural_pa`.
    fn veins<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        let (Some(veins), Some(run)) = (&self.simulation.study.veins, &self.simulation.venous)
        else {
            return Ok(out);
        };
        for (line, (_, series)) in veins.lines.iter().zip(&run.lines) {
            let d = PyDict::new(py);
            let (t, s) = (series.time_s.len(), series.s_m.len());
            d.set_item("s_m", arrays::copied(py, series.s_m.clone(), &[s])?)?;
            d.set_item("time_s", arrays::copied(py, series.time_s.clone(), &[t])?)?;
            for (j, name) in ["area_m2", "flow_m3_s", "external_pa", "transmural_pa"]
                .iter()
                .enumerate()
            {
                let data: Vec<f64> = series.rows.iter().flatten().map(|r| r[j]).collect();
                d.set_item(name, arrays::copied(py, data, &[t, s])?)?;
            }
            out.set_item(&line.name, d)?;
        }
        Ok(out)
    }

    /// Write the CLI's output folder for this run (all files or none) and return its path.
    #[pyo3(signature = (folder, recording = true))]
    fn write(&self, py: Python<'_>, folder: PathBuf, recording: bool) -> PyResult<String> {
        let sim = self.simulation.clone();
        let rec = self::recording(recording);
        let target = folder.clone();
        let report = wait(py, Watch::default(), move || sim.write(&target, &rec))?;
        let report = report.map_err(|e| {
            errors::from_run_error(
                py,
                std::path::Path::new(&self.simulation.study.source_file),
                &e,
            )
        })?;
        Ok(report.out_dir.display().to_string())
    }
}
