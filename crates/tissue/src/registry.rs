//! Where the tissue models are registered: [`ResolvedTissue`] is the one place a study's choice
//! of model is told apart, and every run takes the model through [`ResolvedTissue::model`].

use crate::model::TissueModel;
use crate::resolved::{FeTissue, LargeStrainFe, LumpedTissue};
use serde::Serialize;

/// The tissue model a study chose, as `resolved.json` writes it (`model = "lumped"` or
/// `"fe"`, a large-strain law as the FE tissue's `large_strain` block). Use it through
/// [`ResolvedTissue::model`]; build an FE one with [`ResolvedTissue::finite_element`].
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "model")]
pub enum ResolvedTissue {
    /// A spring and dashpot per bladder.
    Lumped(LumpedTissue),
    /// Linear finite elements (boxed: the FE tissue carries its geometry and meshes'
    /// summaries).
    Fe(Box<FeTissue>),
    /// Finite elements with a large-strain law.
    #[serde(rename = "fe")]
    LargeStrain(Box<LargeStrainFe>),
}

impl ResolvedTissue {
    /// The FE tissue's model: large strain when it has a law, linear otherwise.
    pub fn finite_element(tissue: FeTissue) -> Self {
        match LargeStrainFe::new(Box::new(tissue)) {
            Ok(ls) => ResolvedTissue::LargeStrain(ls),
            Err(linear) => ResolvedTissue::Fe(linear),
        }
    }

    /// The model, as runs, sweeps and the optimiser use it: the one place the variants are
    /// told apart after resolution.
    pub fn model(&self) -> &dyn TissueModel {
        match self {
            ResolvedTissue::Lumped(l) => l,
            ResolvedTissue::Fe(fe) => fe.as_ref(),
            ResolvedTissue::LargeStrain(ls) => ls.as_ref(),
        }
    }

    /// The finite-element tissue, if the study has one, linear or large strain (for what only
    /// it has: its mesh, for the direct stepper, `cuffsim compliance` and `cuffsim load`).
    pub fn fe(&self) -> Option<&FeTissue> {
        match self {
            ResolvedTissue::Lumped(_) => None,
            ResolvedTissue::Fe(fe) => Some(fe),
            ResolvedTissue::LargeStrain(ls) => Some(ls.tissue()),
        }
    }

    /// [`ResolvedTissue::fe`], to change in place (a sweep's or an optimiser's value).
    pub fn fe_mut(&mut self) -> Option<&mut FeTissue> {
        match self {
            ResolvedTissue::Lumped(_) => None,
            ResolvedTissue::Fe(fe) => Some(fe),
            ResolvedTissue::LargeStrain(ls) => Some(ls.tissue_mut()),
        }
    }

    /// The large-strain tissue, if the study has one (for `cuffsim load`).
    pub fn large_strain(&self) -> Option<&LargeStrainFe> {
        match self {
            ResolvedTissue::LargeStrain(ls) => Some(ls),
            _ => None,
        }
    }
}
