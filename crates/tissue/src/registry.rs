//! Where the tissue models are registered: [`ResolvedTissue`] is the one place a study's choice
//! of model is told apart, and every run takes the model through [`ResolvedTissue::model`].

use crate::model::TissueModel;
use crate::resolved::{FeTissue, LumpedTissue};
use serde::Serialize;

/// The tissue model a study chose, as `resolved.json` writes it (`model = "lumped"` or
/// `"fe"`). Use it through [`ResolvedTissue::model`].
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "model")]
pub enum ResolvedTissue {
    /// A spring and dashpot per bladder.
    Lumped(LumpedTissue),
    /// Finite elements (boxed: the FE tissue carries its geometry and meshes' summaries).
    Fe(Box<FeTissue>),
}

impl ResolvedTissue {
    /// The model, as runs, sweeps and the optimiser use it: the one place the variants are
    /// told apart after resolution.
    pub fn model(&self) -> &dyn TissueModel {
        match self {
            ResolvedTissue::Lumped(l) => l,
            ResolvedTissue::Fe(fe) => fe.as_ref(),
        }
    }

    /// The finite-element tissue, if the study has one (for what only it has: its mesh, for
    /// the direct stepper and `cuffsim compliance`).
    pub fn fe(&self) -> Option<&FeTissue> {
        match self {
            ResolvedTissue::Lumped(_) => None,
            ResolvedTissue::Fe(fe) => Some(fe),
        }
    }
}
