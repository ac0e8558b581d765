//! The limb's tissue as the bladders see it, between the finite elements (`cuffsim-fem`) and
//! the bladders' integrator (`cuffsim-dynamics`) below and the study files (`cuffsim-study`)
//! above. Every tissue a study can choose is plain data ([`resolved`]), registered once
//! ([`ResolvedTissue`]) and used through one trait ([`TissueModel`]); every run, sweep and
//! optimisation takes its tissue from one cache ([`Reductions`]).
//!
//! The modules, bottom up (a module uses only those above it in this list):
//! - [`error`]: why a tissue could not be built or carry a cycle;
//! - [`files`]: what every output folder's writers share;
//! - [`modulus`]: the tissue's modulus scaled out, once for every model;
//! - [`resolved`]: the lumped springs, the FE limb and the FE limb with a large-strain law as
//!   resolved (geometry, footprints, materials, supports, the law);
//! - [`mesh`]: the FE tissue's mesh, whatever its element ([`mesh::LimbMesh`]);
//! - [`linear`]: the linear FE tissue's reduction at unit modulus, its figures and its files;
//! - [`large_strain`]: the full-order large-strain tissue, the reduced model's response
//!   surface, a cycle on either, and the models shared between runs;
//! - [`stations`]: the mean tissue pressure at the veins' stations, from either tissue;
//! - [`model`]: [`TissueModel`], one implementation per tissue model;
//! - [`registry`]: [`ResolvedTissue`], the study's choice of model;
//! - [`reductions`]: the one cache of reductions and large-strain models, over a
//!   [`TissueCase`] (what a run needs of its study);
//! - [`run`]: a single run's cycle on its tissue, whatever the model.

#![forbid(unsafe_code)]

pub mod error;
pub mod files;
pub mod large_strain;
pub mod linear;
pub mod mesh;
pub mod model;
pub mod modulus;
pub mod reductions;
pub mod registry;
pub mod resolved;
pub mod run;
pub mod stations;
pub mod venous;

pub use error::{CycleError, TissueError};
pub use model::{Cycle, DirectStepper, RunFields, TissueFigures, TissueModel};
pub use reductions::{Reductions, TissueCase, reduced_tissue};
pub use registry::ResolvedTissue;
pub use resolved::{
    FeTissue, ImportedTissue, LargeStrainFe, LargeStrainMaterial, LumpedTissue, NamedRegion,
};
pub use run::TissueRun;
