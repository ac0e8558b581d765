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
//! 4. [`TissueModel::cycle`]: the run's cycle on that tissue, the model's way (the compliance
//!    itself, or a large-strain law's reduced model or full-order tissue);
//! 5. [`TissueModel::figures`], [`TissueModel::write_outputs`]: what the run reports of the
//!    tissue, from the reduction at the study's modulus.

use crate::error::{CycleError, TissueError};
use crate::large_strain;
use crate::large_strain::cycle::LargeStrainRun;
use crate::large_strain::full_order::FullOrderStats;
use crate::linear::figures::TissueSummary;
use crate::linear::{FeReduction, ReductionKey, figures, files, reduction};
use crate::resolved::{FeTissue, LumpedTissue};
use cuffsim_dynamics::{IntegrationSettings, Network, Tissue, Trajectory, simulate};
use std::io;
use std::path::PathBuf;

/// How `solver.stepper = "direct"` steps a tissue.
#[derive(Debug, Clone, PartialEq)]
pub enum DirectStepper {
    /// The monolithic coupled stepper on the whole linear FE field (`cuffsim_direct`).
    Monolithic,
    /// The reduced path's integrator on the full-order large-strain tissue
    /// ([`crate::large_strain::full_order`]); the monolithic stepper's limits do not apply.
    FullOrder,
    /// It cannot: why, as the study file should be changed.
    Refused(String),
}

/// A cycle on a tissue, as its model ran it ([`TissueModel::cycle`]).
pub struct Cycle {
    /// The cycle.
    pub trajectory: Trajectory,
    /// A linear FE tissue's reduction at the study's modulus, for its figures, files and
    /// stations (None: a lumped or a large-strain tissue).
    pub reduction: Option<FeReduction>,
    /// The large-strain reduced model the cycle ran on.
    pub large_strain: Option<LargeStrainRun>,
    /// What the cycle on the full-order large-strain tissue cost.
    pub full_order: Option<FullOrderStats>,
}

/// The cycle on the compliance itself (`dynamics::simulate`), `reduction` kept.
fn on_compliance(
    network: &Network,
    solver: &IntegrationSettings,
    reduction: Option<FeReduction>,
) -> Result<Cycle, CycleError> {
    Ok(Cycle {
        trajectory: simulate(network, solver)?,
        reduction,
        large_strain: None,
        full_order: None,
    })
}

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

    /// How `solver.stepper = "direct"` steps this tissue, or why it cannot (as the study file
    /// should be changed).
    fn direct_stepper(&self) -> DirectStepper;

    /// The cycle of `network` (its tissue this model's bladder tissue) with `solver`:
    /// `reduction` is the model's reduction at the study's modulus (None without one), and
    /// `full_order` asks for the tissue in full where it has a full-order form
    /// ([`DirectStepper::FullOrder`]). The default: the cycle on the compliance itself.
    fn cycle(
        &self,
        network: &Network,
        solver: &IntegrationSettings,
        reduction: Option<FeReduction>,
        _full_order: bool,
    ) -> Result<Cycle, CycleError> {
        on_compliance(network, solver, reduction)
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

    fn direct_stepper(&self) -> DirectStepper {
        DirectStepper::Refused(
            "`direct` steps a finite-element tissue: set tissue.model = \"fe\"".into(),
        )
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

    /// A large-strain tissue is solved in full inside the reduced path's integrator; a
    /// linear one by the monolithic stepper, which steps the 3D displacement form only.
    fn direct_stepper(&self) -> DirectStepper {
        if self.large_strain.is_some() {
            return DirectStepper::FullOrder;
        }
        if self.axisymmetric {
            return DirectStepper::Refused(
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
            return DirectStepper::Refused(format!(
                "`direct` solves the displacement form with preconditioned CG (it needs a positive definite \
                 operator), but nu = {nu} selects the mixed form: set tissue.formulation = \"displacement\" \
                 (the reduced path then uses the same form, so the two compare)"
            ));
        }
        DirectStepper::Monolithic
    }

    /// A linear tissue cycles on its compliance; a large-strain one on its reduced model, or in
    /// full (`full_order`). Its figures and files then come from the large-strain model, not
    /// the tangent, so the linear reduction is not kept.
    fn cycle(
        &self,
        network: &Network,
        solver: &IntegrationSettings,
        reduction: Option<FeReduction>,
        full_order: bool,
    ) -> Result<Cycle, CycleError> {
        if self.large_strain.is_none() {
            return on_compliance(network, solver, reduction);
        }
        let (trajectory, large_strain, full_order) = if full_order {
            let (trajectory, stats) = large_strain::cycle::run_full_order(self, network, solver)?;
            (trajectory, None, Some(stats))
        } else {
            let (trajectory, run) = large_strain::cycle::run(self, network, solver)?;
            (trajectory, Some(run), None)
        };
        Ok(Cycle {
            trajectory,
            reduction: None,
            large_strain,
            full_order,
        })
    }

    fn has_field(&self) -> bool {
        true
    }
}
