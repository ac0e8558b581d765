//! The tissue as a run sees it, whatever the model: [`TissueModel`], with one implementation
//! per model (the lumped springs, [`LumpedTissue`]; the finite-element limb, 3D or
//! axisymmetric, [`FeTissue`]). A run, a sweep and the optimiser ask the model, not the enum,
//! for everything below, so a new tissue model is one more implementation and one more variant
//! of [`crate::ResolvedTissue`] (which only says which model a study file chose and writes it to
//! `resolved.json`). docs/ARCHITECTURE.md, "To add X, touch Y".
//!
//! The steps, in the order a run takes them:
//! 1. [`TissueModel::reduction_key`]: what its reduction depends on (None: it needs none);
//! 2. [`TissueModel::reduce_at_unit_modulus`]: the expensive step, taken once per key by
//!    [`crate::reductions::Reductions`], the one cache of single runs, sweeps and the optimiser;
//! 3. [`TissueModel::bladder_tissue`]: the bladders' tissue (`dynamics::Tissue`, C and the
//!    retardation times), from the cached reduction;
//! 4. [`TissueModel::figures`], [`TissueModel::write_outputs`]: what the run reports of the
//!    tissue, from the reduction at the study's modulus.

use crate::error::TissueError;
use crate::linear::figures::TissueSummary;
use crate::linear::{FeReduction, ReductionKey, figures, files, reduction};
use crate::resolved::{FeTissue, LumpedTissue};
use cuffsim_dynamics::{Tissue, Trajectory};
use std::io;
use std::path::PathBuf;

/// What a run computed of its tissue beyond the bladders' figures.
pub struct TissueFigures {
    /// The `tissue` block of `summary.json`.
    pub summary: TissueSummary,
    /// Voigt stress at each vein point (outer) at each output sample (inner), Pa.
    pub vein_series: Vec<Vec<[f64; 6]>>,
}

/// A run's results that the tissue's own files are drawn from.
pub struct RunFields<'a> {
    /// The trajectory.
    pub trajectory: &'a Trajectory,
    /// Footprint areas, m^2, in bladder order.
    pub areas_m2: &'a [f64],
    /// The run's tissue figures.
    pub figures: &'a TissueFigures,
    /// Interval of the displacement frames, s (None: no frames).
    pub frame_interval_s: Option<f64>,
}

/// A tissue model as runs, sweeps and the optimiser use it. Models without a reduction (the
/// lumped springs) keep the defaults of the reduction's steps: no key, no figures, no files.
pub trait TissueModel: std::fmt::Debug + Send + Sync {
    /// Its name in reports (`summary.json`, `mesh.json`, the command line): "lumped", "fe",
    /// "axisymmetric".
    fn name(&self) -> &'static str;

    /// What its reduction depends on, exactly: runs with equal keys share one reduction. None
    /// for a model whose tissue is known without one.
    fn reduction_key(&self) -> Option<ReductionKey> {
        None
    }

    /// Build the reduction at unit reference modulus (mesh, assemble, factorise, solve the unit
    /// loads, sample the veins). Only called for a model with a [`TissueModel::reduction_key`].
    fn reduce_at_unit_modulus(&self, _keep_matrix: bool) -> Result<FeReduction, TissueError> {
        Err(TissueError::Fem(cuffsim_fem::FemError::Solver(format!(
            "the {} tissue has no reduction to build",
            self.name()
        ))))
    }

    /// The modulus a unit reduction is scaled by to give this tissue's, Pa (C = C_unit / E).
    fn reference_modulus_pa(&self) -> f64 {
        1.0
    }

    /// The bladders' tissue for footprints of `areas_m2`: from `unit`, the reduction at unit
    /// modulus, when the model has one (it is then Some).
    fn bladder_tissue(&self, areas_m2: &[f64], unit: Option<&FeReduction>) -> Tissue;

    /// The tissue's figures over a run, from its reduction at the study's modulus (None:
    /// nothing beyond the bladders' figures).
    fn figures(
        &self,
        _reduction: &FeReduction,
        _areas_m2: &[f64],
        _trajectory: &Trajectory,
    ) -> Option<TissueFigures> {
        None
    }

    /// Write the tissue's own files (`path` names a file in the output folder) from its
    /// reduction at the study's modulus: what `cuffsim compliance` writes, and with `run` the
    /// run's vein series and frames.
    fn write_outputs(
        &self,
        _path: &dyn Fn(&str) -> PathBuf,
        _reduction: &FeReduction,
        _run: Option<RunFields<'_>>,
    ) -> io::Result<()> {
        Ok(())
    }

    /// Named sample points (veins), m.
    fn veins(&self) -> &[(String, [f64; 3])] {
        &[]
    }

    /// Why the direct coupled stepper cannot step this tissue, as the study file should be
    /// changed (None: it can).
    fn direct_stepper_refusal(&self) -> Option<String>;

    /// Whether the tissue is large-strain: `solver.stepper = "direct"` then solves it in full
    /// inside the reduced path's integrator (`large_strain::run_full_order`), and the direct
    /// stepper's own limits do not apply.
    fn is_large_strain(&self) -> bool {
        false
    }

    /// Whether the tissue has a displacement field inside the limb to write as frames.
    fn has_field(&self) -> bool {
        false
    }
}

impl TissueModel for LumpedTissue {
    fn name(&self) -> &'static str {
        "lumped"
    }

    fn bladder_tissue(&self, areas_m2: &[f64], _unit: Option<&FeReduction>) -> Tissue {
        Tissue::lumped(areas_m2, &self.stiffness_pa_m, &self.damping_pa_s_m)
    }

    fn direct_stepper_refusal(&self) -> Option<String> {
        Some("`direct` steps a finite-element tissue: set tissue.model = \"fe\"".into())
    }
}

impl TissueModel for FeTissue {
    fn name(&self) -> &'static str {
        self.model_name()
    }

    fn reduction_key(&self) -> Option<ReductionKey> {
        Some(reduction::reduction_key(self))
    }

    fn reduce_at_unit_modulus(&self, keep_matrix: bool) -> Result<FeReduction, TissueError> {
        reduction::reduce_at_unit_modulus(self, keep_matrix)
    }

    fn reference_modulus_pa(&self) -> f64 {
        self.material.youngs_modulus_pa
    }

    fn bladder_tissue(&self, areas_m2: &[f64], unit: Option<&FeReduction>) -> Tissue {
        let unit = unit.expect("an FE tissue's bladder tissue comes from its reduction");
        reduction::network_tissue(
            self,
            unit.compliance_at_modulus(self.material.youngs_modulus_pa),
            areas_m2.len(),
        )
    }

    fn figures(
        &self,
        reduction: &FeReduction,
        areas_m2: &[f64],
        trajectory: &Trajectory,
    ) -> Option<TissueFigures> {
        let (summary, vein_series) = figures::tissue_summary(self, reduction, areas_m2, trajectory);
        Some(TissueFigures {
            summary,
            vein_series,
        })
    }

    fn write_outputs(
        &self,
        path: &dyn Fn(&str) -> PathBuf,
        reduction: &FeReduction,
        run: Option<RunFields<'_>>,
    ) -> io::Result<()> {
        files::write_outputs(path, self, reduction, None)?;
        let Some(run) = run else {
            return Ok(());
        };
        if !reduction.veins.is_empty() {
            files::write_vein_series(
                &path("veins_timeseries.csv"),
                run.trajectory,
                &reduction.veins,
                &run.figures.vein_series,
            )?;
        }
        if let Some(dt) = run.frame_interval_s {
            files::write_frames(path, reduction, run.areas_m2, run.trajectory, dt)?;
        }
        Ok(())
    }

    fn veins(&self) -> &[(String, [f64; 3])] {
        &self.veins
    }

    fn is_large_strain(&self) -> bool {
        self.large_strain.is_some()
    }

    fn direct_stepper_refusal(&self) -> Option<String> {
        if self.large_strain.is_some() {
            return None;
        }
        if self.axisymmetric {
            return Some(
                "`direct` steps the 3D tissue: set tissue.model = \"fe\" (not axisymmetric)".into(),
            );
        }
        // Every region's nu: one of them at 0.4 or more selects the mixed form on the reduced
        // path, and the cross-check must compare one discretisation.
        let materials = self.materials();
        if self.formulation.is_mixed(&materials) {
            let nu = materials
                .iter()
                .map(|m| m.poisson_ratio)
                .fold(f64::NEG_INFINITY, f64::max);
            return Some(format!(
                "`direct` solves the displacement form with preconditioned CG (it needs a positive definite \
                 operator), but nu = {nu} selects the mixed form: set tissue.formulation = \"displacement\" \
                 (the reduced path then uses the same form, so the two compare)"
            ));
        }
        None
    }

    fn has_field(&self) -> bool {
        true
    }
}
