//! The lumped tissue as a model: a spring and a dashpot under each bladder (docs/model.md section
//! 4), no reduction to build and no field inside the limb: the veins' stations read no
//! pressure from it ([`StationTissue::Unloaded`]), and a vein network feels its bladders only
//! through the sinuses they press.

use super::{Cycle, DirectStepper, TissueModel};
use crate::large_strain::shared::SharedModels;
use crate::linear::FeReduction;
use crate::resolved::LumpedTissue;
use crate::stations::StationTissue;
use cuffsim_dynamics::Tissue;

impl TissueModel for LumpedTissue {
    fn name(&self) -> &'static str {
        "lumped"
    }

    fn bladder_tissue(&self, areas_m2: &[f64], _unit: Option<&FeReduction>) -> Tissue {
        Tissue::lumped(areas_m2, &self.stiffness_pa_m, &self.damping_pa_s_m)
    }

    fn stations<'a>(&'a self, _cycle: &'a Cycle) -> Option<StationTissue<'a>> {
        Some(StationTissue::Unloaded)
    }

    fn shared_stations<'a>(
        &'a self,
        _shared: &'a SharedModels,
        _unit: Option<&'a FeReduction>,
    ) -> Option<StationTissue<'a>> {
        Some(StationTissue::Unloaded)
    }

    fn direct_stepper(&self) -> DirectStepper {
        DirectStepper::Refused(
            "`direct` steps a finite-element tissue: set tissue.model = \"fe\"".into(),
        )
    }
}
