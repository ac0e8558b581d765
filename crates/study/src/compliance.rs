//! `cuffsim compliance`: a study's FE tissue reduced to its footprints' compliance, and its
//! files (`compliance.csv`, `mesh.json`, `tissue.vtu`, `veins.csv`, the stiffness matrix).

use crate::output::{self, Staging};
use crate::resolve::ResolvedStudy;
use crate::run_error::RunError;
use cuffsim_tissue::TissueError;
use cuffsim_tissue::linear::FeReduction;
use std::path::{Path, PathBuf};

/// What `cuffsim compliance` reports.
pub struct ComplianceReport {
    /// Where the files are.
    pub out_dir: PathBuf,
    /// The reduction.
    pub reduction: FeReduction,
}

/// The FE tissue of a study reduced to its bladders, in memory: the tangent compliance at the
/// undeformed state, the unit reduction every run takes (`Reductions::single`) scaled to the
/// study's modulus, without the bladders' tissue a large-strain law cannot give yet.
/// `keep_matrix` keeps the stiffness matrix. A lumped tissue has nothing to reduce: an error.
pub fn reduction(study: &ResolvedStudy, keep_matrix: bool) -> Result<FeReduction, RunError> {
    let model = study.tissue.model();
    if model.reduction_key().is_none() {
        return Err(RunError::Tissue(TissueError::Fem(
            cuffsim_fem::FemError::Solver(format!(
                "the study's tissue is {}: its compliance is diag(A / K_s), there is nothing to solve",
                model.name()
            )),
        )));
    }
    let mut r = model.reduce_at_unit_modulus(keep_matrix)?;
    r.scale_to_modulus(model.reference_modulus_pa());
    Ok(r)
}

/// Reduce the FE tissue of a study and write `compliance.csv`, `mesh.json`, `tissue.vtu`,
/// `veins.csv` into `out_dir` (atomically), and the stiffness matrix to `matrix` if given.
pub fn compliance(
    study: &ResolvedStudy,
    out_dir: &Path,
    matrix: Option<&Path>,
) -> Result<ComplianceReport, RunError> {
    let io_err = |source| RunError::Io {
        path: out_dir.to_path_buf(),
        source,
    };
    let reduction = reduction(study, matrix.is_some())?;
    let staging = Staging::new(out_dir).map_err(io_err)?;
    output::write_json(&staging.path("resolved.json"), study).map_err(io_err)?;
    // The matrix goes where the user asked, written last so a failure leaves no stray file.
    study
        .tissue
        .model()
        .write_outputs(&|f| staging.path(f), &reduction, None)
        .map_err(io_err)?;
    if let (Some(path), Some(k)) = (matrix, &reduction.compliance.matrix) {
        let tmp = path.with_extension("mtx.partial");
        cuffsim_tissue::linear::files::write_matrix_market(&tmp, k).map_err(io_err)?;
        std::fs::rename(&tmp, path).map_err(io_err)?;
    }
    let out_dir = staging.commit().map_err(io_err)?;
    Ok(ComplianceReport { out_dir, reduction })
}
