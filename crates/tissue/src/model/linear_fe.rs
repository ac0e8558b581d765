//! The linear finite-element limb as a model, 3D or axisymmetric: reduced at unit modulus to
//! the bladders' compliance C = B K^-1 B^T (docs/model.md section 5), scaled to the tissue's E, its
//! figures, files and vein stations from the unit-load fields.

use super::{DirectStepper, RunFields, TissueFigures, TissueModel};
use crate::error::TissueError;
use crate::large_strain::shared::SharedModels;
use crate::linear::{FeReduction, ReductionKey, figures, files, reduction};
use crate::model::Cycle;
use crate::resolved::FeTissue;
use crate::stations::StationTissue;
use cuffsim_dynamics::{Tissue, Trajectory};
use std::io;
use std::path::PathBuf;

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

    /// The monolithic stepper steps the 3D displacement form only.
    fn direct_stepper(&self) -> DirectStepper {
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

    fn has_field(&self) -> bool {
        true
    }

    /// The reduction's fields at the study's modulus, which the cycle kept.
    fn stations<'a>(&'a self, cycle: &'a Cycle) -> Option<StationTissue<'a>> {
        Some(StationTissue::linear(self, cycle.reduction.as_ref()?))
    }

    /// The unit reduction's fields at the case's modulus: the same bits as a single run.
    fn shared_stations<'a>(
        &'a self,
        _shared: &'a SharedModels,
        unit: Option<&'a FeReduction>,
    ) -> Option<StationTissue<'a>> {
        Some(StationTissue::linear_at_modulus(
            self,
            unit?,
            self.reference_modulus_pa(),
        ))
    }
}
