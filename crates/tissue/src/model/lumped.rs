//! The lumped tissue as a model: a spring and a dashpot under each bladder (docs/model.md section
//! 4), no reduction to build and no field inside the limb.

use super::{DirectStepper, TissueModel};
use crate::linear::FeReduction;
use crate::resolved::LumpedTissue;
use cuffsim_dynamics::Tissue;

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
