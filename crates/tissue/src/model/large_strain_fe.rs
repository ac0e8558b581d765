//! The finite-element limb with a large-strain law as a model: its tangent at rest is the
//! linear tissue's reduction (which sets the load range), and its cycle runs on a reduced
//! model trained over that range (docs/model.md section 7), or on the whole mesh in full
//! (`solver.stepper = "direct"`). Its figures come from the model the cycle ran on, not from
//! the tangent, so the linear reduction is not kept past the network.

use super::{Cycle, DirectStepper, RunFields, TissueModel};
use crate::error::{CycleError, TissueError};
use crate::large_strain;
use crate::large_strain::shared::SharedModels;
use crate::linear::{FeReduction, ReductionKey};
use crate::resolved::LargeStrainFe;
use crate::stations::StationTissue;
use cuffsim_dynamics::{IntegrationSettings, Network, SimError, Tissue, Trajectory, simulate_on};
use std::borrow::Cow;
use std::io;
use std::path::PathBuf;

impl TissueModel for LargeStrainFe {
    fn name(&self) -> &'static str {
        self.tissue().model_name()
    }

    /// The tangent problem's: the law does not enter the linear reduction.
    fn reduction_key(&self) -> Option<ReductionKey> {
        self.tissue().reduction_key()
    }

    fn reduce_at_unit_modulus(&self, keep_matrix: bool) -> Result<FeReduction, TissueError> {
        self.tissue().reduce_at_unit_modulus(keep_matrix)
    }

    fn reference_modulus_pa(&self) -> f64 {
        self.tissue().reference_modulus_pa()
    }

    /// The tangent compliance at rest.
    fn bladder_tissue(&self, areas_m2: &[f64], unit: Option<&FeReduction>) -> Tissue {
        self.tissue().bladder_tissue(areas_m2, unit)
    }

    /// The tangent's files (`cuffsim compliance`: its compliance at rest, mesh and unit-load
    /// fields). A run keeps no linear reduction, so it writes none of them.
    fn write_outputs(
        &self,
        path: &dyn Fn(&str) -> PathBuf,
        reduction: &FeReduction,
        run: Option<RunFields<'_>>,
    ) -> io::Result<()> {
        self.tissue().write_outputs(path, reduction, run)
    }

    fn veins(&self) -> &[(String, [f64; 3])] {
        &self.tissue().veins
    }

    /// Solved in full inside the reduced path's integrator.
    fn direct_stepper(&self) -> DirectStepper {
        DirectStepper::FullOrder
    }

    /// On the reduced model, or in full (`full_order`).
    fn cycle(
        &self,
        network: &Network,
        solver: &IntegrationSettings,
        _reduction: Option<FeReduction>,
        full_order: bool,
    ) -> Result<Cycle, CycleError> {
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

    /// The reduced model the cycle ran on (None: a full-order cycle, which keeps no model).
    fn stations<'a>(&'a self, cycle: &'a Cycle) -> Option<StationTissue<'a>> {
        let ls = cycle.large_strain.as_ref()?;
        Some(StationTissue::LargeStrain {
            fe: self.tissue(),
            model: &ls.model,
            response: Cow::Borrowed(&ls.response),
        })
    }

    /// The range this case's cycle on the tangent compliance asks of the shared model.
    fn want_shared(
        &self,
        shared: &mut SharedModels,
        network: &dyn Fn() -> Network,
        solver: &IntegrationSettings,
    ) -> Result<(), TissueError> {
        (shared.want(self, &network(), solver)).map_err(|e| {
            TissueError::LargeStrain(format!(
                "the cycle on the tangent compliance, which sets the model's load range: {e}"
            ))
        })
    }

    /// On the shared model at this case's load scale.
    fn shared_cycle(
        &self,
        shared: &SharedModels,
        network: &Network,
        solver: &IntegrationSettings,
    ) -> Option<Result<Trajectory, SimError>> {
        let response = shared.response(self)?;
        Some(simulate_on(network, &response, solver))
    }

    fn shared_stations<'a>(
        &'a self,
        shared: &'a SharedModels,
        _unit: Option<&'a FeReduction>,
    ) -> Option<StationTissue<'a>> {
        let (model, response) = shared.model(self)?;
        Some(StationTissue::LargeStrain {
            fe: self.tissue(),
            model,
            response: Cow::Owned(response),
        })
    }
}
