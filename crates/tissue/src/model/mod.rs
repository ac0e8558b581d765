//! The tissue as a run sees it, whatever the model: [`TissueModel`], with one implementation
//! per model, each in a module of its own: the lumped springs ([`lumped`], on
//! [`LumpedTissue`]), the linear finite-element limb, 3D or axisymmetric ([`linear_fe`], on
//! [`FeTissue`]), and the finite-element limb with a large-strain law ([`large_strain_fe`], on
//! [`LargeStrainFe`]). A run, a sweep and the optimiser ask the model, not the enum, for
//! everything below, so a new tissue model is one more module and one more variant of
//! [`crate::ResolvedTissue`] (which only says which model a study file chose and writes it to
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
//! 5. [`TissueModel::figures`], [`TissueModel::write_outputs`], [`TissueModel::stations`]:
//!    what the run reports of the tissue, from the reduction at the study's modulus or the
//!    model its cycle ran on.
//!
//! Sweeps and the optimiser share one model between their cases where the model has one to
//! share (the large-strain reduced model): [`TissueModel::want_shared`] for each case, one
//! build, then [`TissueModel::shared_cycle`] and [`TissueModel::shared_stations`] per case.

pub mod large_strain_fe;
pub mod linear_fe;
pub mod lumped;

use crate::error::{CycleError, TissueError};
use crate::large_strain::cycle::LargeStrainRun;
use crate::large_strain::full_order::FullOrderStats;
use crate::large_strain::shared::SharedModels;
use crate::linear::figures::TissueSummary;
use crate::linear::{FeReduction, ReductionKey};
#[cfg(doc)]
use crate::resolved::{FeTissue, LargeStrainFe, LumpedTissue};
use crate::stations::StationTissue;
use cuffsim_dynamics::{IntegrationSettings, Network, SimError, Tissue, Trajectory, simulate};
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
pub(crate) fn on_compliance(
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

    /// The tissue the veins' stations read over a single run's `cycle` (None: a tissue
    /// without stress inside it, or a cycle that kept nothing to read).
    fn stations<'a>(&'a self, _cycle: &'a Cycle) -> Option<StationTissue<'a>> {
        None
    }

    /// Note in `shared` what the model shared by a sweep's or an optimiser's cases must cover,
    /// from this case's bladders' network on the reduction's compliance (`network` builds it,
    /// for a model that needs it). Default: the model shares nothing beyond its reduction.
    fn want_shared(
        &self,
        _shared: &mut SharedModels,
        _network: &dyn Fn() -> Network,
        _solver: &IntegrationSettings,
    ) -> Result<(), TissueError> {
        Ok(())
    }

    /// A case's cycle of `network` (its tissue this model's bladder tissue) once the shared
    /// models are built. Default: the cycle on the compliance itself. None: the shared model
    /// this case needs was not built.
    fn shared_cycle(
        &self,
        _shared: &SharedModels,
        network: &Network,
        solver: &IntegrationSettings,
    ) -> Option<Result<Trajectory, SimError>> {
        Some(simulate(network, solver))
    }

    /// The tissue a case's veins' stations read, from `unit` (the cached reduction at unit
    /// modulus) or the shared model. None: nothing to read, or not prepared.
    fn shared_stations<'a>(
        &'a self,
        _shared: &'a SharedModels,
        _unit: Option<&'a FeReduction>,
    ) -> Option<StationTissue<'a>> {
        None
    }
}
