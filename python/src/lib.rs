//! `cuffsim._cuffsim`: the Rust half of the Python package. A thin layer: every ability is a
//! call into the crates the command line uses (`cuffsim-study`, `-tissue`, `-sweep`,
//! `-optimize`), so a Python run is the CLI's run bit for bit. The Python half
//! (`python/cuffsim/`) turns what this returns into pyarrow tables, dicts and DataFrames.
//!
//! The modules, bottom up: `errors` (the Python exceptions a Rust error becomes), `convert`
//! (Python values and TOML values), `arrays` (Rust buffers lent to numpy), `wait` (work on a
//! thread of its own, the GIL released, Ctrl-C and progress watched), `run` (a finished run),
//! `study` (a study document and its resolution), `batch` (sweeps and optimisations).

mod arrays;
mod batch;
mod convert;
mod errors;
mod run;
mod study;
mod wait;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _cuffsim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<study::Study>()?;
    m.add_class::<run::Run>()?;
    m.add_function(wrap_pyfunction!(batch::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(batch::optimise, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
