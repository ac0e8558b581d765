//! The Python exceptions a Rust error becomes. The classes are Python's own
//! (`cuffsim._errors`), so their attributes are documented and typed there; this module only
//! builds them.

use cuffsim_study::{InputError, RunError};
use pyo3::prelude::*;
use std::path::Path;

/// An exception of `cuffsim._errors` built with `args`, or the error met building it.
fn build<'py>(py: Python<'py>, class: &str, args: impl pyo3::call::PyCallArgs<'py>) -> PyErr {
    let made = py
        .import("cuffsim._errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1(args));
    match made {
        Ok(value) => PyErr::from_value(value),
        Err(e) => e,
    }
}

/// `StudyError(text, file, line, column, key, message)`: line and column None when the error
/// has no place in a file (a study built from a dict has none), key None when none applies.
pub fn study_error(py: Python<'_>, e: &InputError, placed: bool) -> PyErr {
    let place = (placed && e.line > 0).then_some((e.line, e.column));
    let key = (!e.key.is_empty()).then(|| e.key.clone());
    let text = match (&key, place) {
        (Some(k), None) => format!("{}: key `{k}`: {}", e.file.display(), e.message),
        (None, None) => format!("{}: {}", e.file.display(), e.message),
        _ => e.to_string(),
    };
    build(
        py,
        "StudyError",
        (
            text,
            e.file.display().to_string(),
            place.map(|p| p.0),
            place.map(|p| p.1),
            key,
            e.message.clone(),
        ),
    )
}

/// A study error of `file` with no place and no key (a run that found the input at fault).
pub fn study_error_in(py: Python<'_>, file: &Path, key: &str, message: String) -> PyErr {
    let e = InputError {
        file: file.to_path_buf(),
        line: 0,
        column: 0,
        key: key.to_string(),
        message,
    };
    study_error(py, &e, false)
}

/// `RunError(message)`: a run that failed (the CLI's exit code 1).
pub fn run_error(py: Python<'_>, message: String) -> PyErr {
    build(py, "RunError", (message,))
}

/// A failed run: a `StudyError` of `file` when the study's input is at fault (exit code 2 on
/// the command line), a `RunError` otherwise.
pub fn from_run_error(py: Python<'_>, file: &Path, e: &RunError) -> PyErr {
    if e.is_input() {
        study_error_in(py, file, "", e.to_string())
    } else {
        run_error(py, e.to_string())
    }
}
