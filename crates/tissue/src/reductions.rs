//! One cache of tissue reductions at unit modulus for every run: a single run, a sweep's cases
//! and an optimiser's evaluations. Keyed by exactly what a reduction depends on
//! ([`ReductionKey`], from [`crate::TissueModel::reduction_key`]), so runs that share a unit problem
//! share one factorisation, and every run takes its tissue from it the same way
//! ([`crate::TissueModel::bladder_tissue`]): a sweep's rows equal single runs bit for bit.
//!
//! A large-strain tissue's runs also share its reduced model ([`SharedModels`]): prepare every
//! study, [`Reductions::build_large_strain`] once, then [`Reductions::cycle`] per run. The
//! cache sees a study only as a [`TissueCase`].

use crate::error::TissueError;
use crate::large_strain::LargeStrainSummary;
use crate::large_strain::shared::SharedModels;
use crate::linear::{FeReduction, ReductionKey};
use crate::registry::ResolvedTissue;
use crate::stations::StationTissue;
use cuffsim_dynamics::{IntegrationSettings, Network, SimError, Tissue, Trajectory};
use std::collections::BTreeMap;

/// What the tissue layer needs of a run's study: its tissue, its footprints, and the network
/// and integrator settings its cycle runs on. A study implements it; this crate knows nothing
/// else of study files.
pub trait TissueCase {
    /// The tissue the study chose.
    fn tissue(&self) -> &ResolvedTissue;
    /// Footprint areas, m^2, in bladder order.
    fn areas_m2(&self) -> Vec<f64>;
    /// The bladders' network on `tissue`.
    fn network(&self, tissue: Tissue) -> Network;
    /// The integrator's settings.
    fn solver(&self) -> &IntegrationSettings;
}

/// Tissue reductions at unit modulus by [`ReductionKey`].
#[derive(Default)]
pub struct Reductions {
    map: BTreeMap<ReductionKey, FeReduction>,
    large_strain: SharedModels,
    /// Keep each reduction's stiffness matrix (for `cuffsim compliance --matrix`).
    pub keep_matrix: bool,
}

impl Reductions {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Make sure the reduction `study` needs is here: reduce only for a new unit problem.
    /// Returns whether it reduced (false for a tissue without a reduction or a known key). A
    /// large-strain tissue also notes the range of its shared model (its cycle on the tangent
    /// compliance): [`Reductions::build_large_strain`] builds it.
    pub fn prepare(&mut self, study: &impl TissueCase) -> Result<bool, TissueError> {
        let reduced = self.prepare_tangent(study)?;
        let map = &self.map;
        let network = || {
            let (tissue, _) = tissue_and_reduction(map, study).expect("prepared just now");
            study.network(tissue)
        };
        (study.tissue().model()).want_shared(&mut self.large_strain, &network, study.solver())?;
        Ok(reduced)
    }

    /// Build the large-strain models the prepared studies need (one per [`ModelKey`] over
    /// the widest range asked). Returns how many it built.
    ///
    /// [`ModelKey`]: crate::large_strain::shared::ModelKey
    pub fn build_large_strain(&mut self) -> Result<usize, TissueError> {
        self.large_strain.build()
    }

    /// The large-strain models built, as `summary.json` reports one.
    pub fn large_strain_summaries(&self) -> Vec<&LargeStrainSummary> {
        self.large_strain.summaries()
    }

    /// Simulate `study`'s cycle on its prepared tissue: its shared large-strain model, or the
    /// bladders' tissue. None when its tissue (or its large-strain model) was not prepared.
    pub fn cycle(&self, study: &impl TissueCase) -> Option<Result<Trajectory, SimError>> {
        let net = study.network(self.tissue(study)?);
        (study.tissue().model()).shared_cycle(&self.large_strain, &net, study.solver())
    }

    /// The tissue `study`'s vein stations read over its cycle on its prepared tissue: the unit
    /// reduction's fields at the study's modulus (a linear tissue, the same bits as a single
    /// run), or the shared large-strain model at its load scale. None without an FE tissue or
    /// without a prepared one.
    pub fn stations<'a>(&'a self, study: &'a impl TissueCase) -> Option<StationTissue<'a>> {
        (study.tissue().model()).shared_stations(&self.large_strain, self.get(study))
    }

    /// [`Reductions::prepare`] for a single run, which couples a large-strain tissue itself
    /// ([`crate::large_strain::cycle`]) and takes only the tangent here.
    fn prepare_tangent(&mut self, study: &impl TissueCase) -> Result<bool, TissueError> {
        let model = study.tissue().model();
        let Some(key) = model.reduction_key() else {
            return Ok(false);
        };
        if self.map.contains_key(&key) {
            return Ok(false);
        }
        self.map
            .insert(key, model.reduce_at_unit_modulus(self.keep_matrix)?);
        Ok(true)
    }

    /// Number of reductions (factorisations) held.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    /// Whether the cache holds none.
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// The unit-modulus reduction of `study`'s tissue, if prepared (None for a tissue without
    /// one).
    pub fn get(&self, study: &impl TissueCase) -> Option<&FeReduction> {
        study
            .tissue()
            .model()
            .reduction_key()
            .and_then(|k| self.map.get(&k))
    }

    /// The bladders' tissue of `study`: the lumped springs, or C of its FE tissue at the
    /// study's E from the cached unit reduction. None for a study whose reduction was not
    /// prepared (its unit problem differs from every prepared one).
    pub fn tissue(&self, study: &impl TissueCase) -> Option<Tissue> {
        self.tissue_and_reduction(study).map(|(t, _)| t)
    }

    /// [`Reductions::tissue`] with the unit reduction it came from (None for a tissue without
    /// one), from one look-up: building a key serialises the FE tissue.
    pub fn tissue_and_reduction(
        &self,
        study: &impl TissueCase,
    ) -> Option<(Tissue, Option<&FeReduction>)> {
        tissue_and_reduction(&self.map, study)
    }

    /// A single run's tissue: prepare `study`'s reduction, and give its bladders' tissue with
    /// the reduction scaled to the study's modulus (for its figures and files), taken out of
    /// the cache. The same path and the same bits as a sweep's case.
    pub fn single(
        mut self,
        study: &impl TissueCase,
    ) -> Result<(Tissue, Option<FeReduction>), TissueError> {
        self.prepare_tangent(study)?;
        let model = study.tissue().model();
        let (tissue, _) = self.tissue_and_reduction(study).expect("prepared just now");
        let reduction = model.reduction_key().map(|key| {
            let mut r = self.map.remove(&key).expect("prepared just now");
            r.scale_to_modulus(model.reference_modulus_pa());
            r
        });
        Ok((tissue, reduction))
    }
}

/// [`Reductions::tissue_and_reduction`] from the cache's map.
fn tissue_and_reduction<'a>(
    map: &'a BTreeMap<ReductionKey, FeReduction>,
    study: &impl TissueCase,
) -> Option<(Tissue, Option<&'a FeReduction>)> {
    let model = study.tissue().model();
    let unit = match model.reduction_key() {
        None => None,
        Some(key) => Some(map.get(&key)?),
    };
    Some((model.bladder_tissue(&study.areas_m2(), unit), unit))
}

/// The tissue of a study in reduced form, with its reduction at the study's modulus if it has
/// one: [`Reductions::single`], the path every run takes.
pub fn reduced_tissue(
    study: &impl TissueCase,
    keep_matrix: bool,
) -> Result<(Tissue, Option<FeReduction>), TissueError> {
    let mut cache = Reductions::new();
    cache.keep_matrix = keep_matrix;
    cache.single(study)
}
