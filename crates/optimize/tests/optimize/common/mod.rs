//! Helpers shared by the optimisation tests: bundled base studies, a known design's record,
//! and running an optimize / calibrate file through the library.

#![allow(dead_code)]

use cuffsim_optimize::OptimizeSummary;
use std::path::{Path, PathBuf};

/// The bundled studies folder.
pub fn studies() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies")
}

/// A bundled study with `set` (path, value) applied, as a document.
pub fn study_doc(name: &str, set: &[(&str, toml::Value)]) -> toml::Table {
    let text = std::fs::read_to_string(studies().join(name)).unwrap();
    let mut doc: toml::Table = text.parse().unwrap();
    let n = doc["bladders"]["count"].as_integer().unwrap() as usize;
    for (p, v) in set {
        cuffsim_study::document::set_path(&mut doc, p, v.clone(), n).unwrap();
    }
    doc
}

/// Write a document as `dir/name`.
pub fn write_doc(dir: &Path, name: &str, doc: &toml::Table) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, toml::to_string(doc).unwrap()).unwrap();
    p
}

/// Simulate a study document (a known design) and return its timeseries.csv.
pub fn record_of(dir: &Path, name: &str, doc: &toml::Table) -> PathBuf {
    let path = write_doc(dir, &format!("{name}.toml"), doc);
    let study = cuffsim_study::resolve_file(&path).unwrap();
    let out = dir.join(format!("{name}-out"));
    cuffsim_study::run(&study, &out).unwrap();
    out.join("timeseries.csv")
}

/// Run an optimize or calibrate file into `dir/out-<stem>` and read its summary.
pub fn run(file: &Path) -> OptimizeSummary {
    let problem = cuffsim_optimize::prepare(file).unwrap_or_else(|e| panic!("{e}"));
    let out = file.with_file_name(format!(
        "out-{}",
        file.file_stem().unwrap().to_string_lossy()
    ));
    let report = cuffsim_optimize::run(
        &problem,
        &out,
        &cuffsim_optimize::OptimizeOptions {
            threads: None,
            quiet: true,
            ..cuffsim_optimize::OptimizeOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    report.summary
}

/// The value of a variable in a summary.
pub fn value(s: &OptimizeSummary, name: &str) -> f64 {
    s.variables
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value
}

/// Relative difference.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// `[[optimize.targets]]` entries following every bladder's contact pressure in a record.
pub fn record_targets(record: &Path, bladders: usize) -> String {
    (1..=bladders)
        .map(|k| {
            format!(
                "[[optimize.targets]]\nbladder = {k}\nfile = \"{}\"\n",
                record.display()
            )
        })
        .collect()
}
