//! One cache of tissue reductions at unit modulus for every run: a single run, a sweep's cases
//! and an optimiser's evaluations. Keyed by exactly what a reduction depends on
//! ([`ReductionKey`], from [`TissueModel::reduction_key`]), so runs that share a unit problem
//! share one factorisation, and every run takes its tissue from it the same way
//! ([`TissueModel::bladder_tissue`]): a sweep's rows equal single runs bit for bit.
//!
//! A large-strain tissue's runs also share its reduced model ([`SharedModels`]): prepare every
//! study, [`Reductions::build_large_strain`] once, then [`Reductions::cycle`] per run.

use crate::ResolvedStudy;
use crate::fe::{FeReduction, ReductionKey, TissueError};
use crate::shared_models::SharedModels;
use crate::venous::{LineSeries, StationTissue, VeinFigures, VenousError};
use cuffsim_dynamics::{SimError, Tissue, Trajectory, simulate, simulate_on};
use std::collections::BTreeMap;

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
    pub fn prepare(&mut self, study: &ResolvedStudy) -> Result<bool, TissueError> {
        let reduced = self.prepare_tangent(study)?;
        if study.tissue.fe().is_some_and(|f| f.large_strain.is_some()) {
            let tissue = self.tissue(study).expect("prepared just now");
            (self.large_strain.want(study, &study.network(tissue))).map_err(|e| {
                TissueError::LargeStrain(format!(
                    "the cycle on the tangent compliance, which sets the model's load range: {e}"
                ))
            })?;
        }
        Ok(reduced)
    }

    /// Build the large-strain models the prepared studies need (one per [`ModelKey`] over
    /// the widest range asked). Returns how many it built.
    ///
    /// [`ModelKey`]: crate::shared_models::ModelKey
    pub fn build_large_strain(&mut self) -> Result<usize, TissueError> {
        self.large_strain.build()
    }

    /// The large-strain models built, as `summary.json` reports one.
    pub fn large_strain_summaries(&self) -> Vec<&crate::large_strain::LargeStrainSummary> {
        self.large_strain.summaries()
    }

    /// Simulate `study`'s cycle on its prepared tissue: its shared large-strain model, or the
    /// bladders' tissue. None when its tissue (or its large-strain model) was not prepared.
    pub fn cycle(&self, study: &ResolvedStudy) -> Option<Result<Trajectory, SimError>> {
        let net = study.network(self.tissue(study)?);
        Some(match self.large_strain.response(study) {
            None => simulate(&net, &study.solver),
            Some(response) => simulate_on(&net, &response?, &study.solver),
        })
    }

    /// The vein flow of `study`'s `[veins]` over its cycle `traj` on its prepared tissue: the
    /// stations read the unit reduction's fields at the study's modulus (a linear tissue, the
    /// same bits as a single run), or the shared large-strain model at its load scale. None
    /// without `[veins]` or without a prepared tissue.
    pub fn venous(
        &self,
        study: &ResolvedStudy,
        traj: &Trajectory,
    ) -> Option<Result<Vec<(VeinFigures, LineSeries)>, VenousError>> {
        let veins = study.veins.as_ref()?;
        let fe = study.tissue.fe()?;
        let cycles = crate::venous::sleeve_cycles(&study.bladders, &traj.time_s);
        if fe.large_strain.is_some() {
            let (model, response) = self.large_strain.model(study)?;
            let tissue = StationTissue::LargeStrain {
                model,
                response: &response,
            };
            return Some(crate::venous::run_on_tissue(&tissue, veins, traj, &cycles));
        }
        let unit = self.get(study)?;
        let modulus = study.tissue.model().reference_modulus_pa();
        Some(crate::venous::run_on_unit(
            fe, unit, modulus, veins, traj, &cycles,
        ))
    }

    /// [`Reductions::prepare`] for a single run, which couples a large-strain tissue itself
    /// ([`crate::large_strain`]) and takes only the tangent here.
    fn prepare_tangent(&mut self, study: &ResolvedStudy) -> Result<bool, TissueError> {
        let model = study.tissue.model();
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
    pub fn get(&self, study: &ResolvedStudy) -> Option<&FeReduction> {
        study
            .tissue
            .model()
            .reduction_key()
            .and_then(|k| self.map.get(&k))
    }

    /// The bladders' tissue of `study`: the lumped springs, or C of its FE tissue at the
    /// study's E from the cached unit reduction. None for a study whose reduction was not
    /// prepared (its unit problem differs from every prepared one).
    pub fn tissue(&self, study: &ResolvedStudy) -> Option<Tissue> {
        self.tissue_and_reduction(study).map(|(t, _)| t)
    }

    /// [`Reductions::tissue`] with the unit reduction it came from (None for a tissue without
    /// one), from one look-up: building a key serialises the FE tissue.
    pub fn tissue_and_reduction(
        &self,
        study: &ResolvedStudy,
    ) -> Option<(Tissue, Option<&FeReduction>)> {
        let model = study.tissue.model();
        let unit = match model.reduction_key() {
            None => None,
            Some(key) => Some(self.map.get(&key)?),
        };
        Some((model.bladder_tissue(&study.areas_m2(), unit), unit))
    }

    /// A single run's tissue: prepare `study`'s reduction, and give its bladders' tissue with
    /// the reduction scaled to the study's modulus (for its figures and files), taken out of
    /// the cache. The same path and the same bits as a sweep's case.
    pub fn single(
        mut self,
        study: &ResolvedStudy,
    ) -> Result<(Tissue, Option<FeReduction>), TissueError> {
        self.prepare_tangent(study)?;
        let model = study.tissue.model();
        let (tissue, _) = self.tissue_and_reduction(study).expect("prepared just now");
        let reduction = model.reduction_key().map(|key| {
            let mut r = self.map.remove(&key).expect("prepared just now");
            r.scale_to_modulus(model.reference_modulus_pa());
            r
        });
        Ok((tissue, reduction))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn bundled(name: &str, edits: &[(&str, &str)]) -> ResolvedStudy {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../studies")
            .join(name);
        let mut text = std::fs::read_to_string(&path).unwrap();
        for (a, b) in edits {
            text = text.replace(a, b);
        }
        crate::resolve_str(&path, &text).unwrap()
    }

    #[test]
    fn one_factorisation_per_unit_problem_and_the_single_run_bits() {
        let coarse = ("mesh = \"default\"", "mesh = \"coarse\"");
        let soft = bundled("paper-phantom.toml", &[coarse]);
        let stiff = bundled(
            "paper-phantom.toml",
            &[
                coarse,
                ("youngs_modulus = \"50 kPa\"", "youngs_modulus = \"80 kPa\""),
            ],
        );
        let mut cache = Reductions::new();
        assert!(
            cache.prepare(&soft).unwrap(),
            "a new unit problem is factorised"
        );
        assert!(!cache.prepare(&stiff).unwrap(), "another E shares it");
        assert_eq!(cache.len(), 1);
        for study in [&soft, &stiff] {
            let (single, _) = crate::fe::reduced_tissue(study, false).unwrap();
            let shared = cache.tissue(study).unwrap();
            let bits = |t: &Tissue| {
                t.compliance_m3_pa
                    .iter()
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>()
            };
            assert_eq!(
                bits(&shared),
                bits(&single),
                "the cache's C equals a single run's"
            );
        }
        // A lumped study needs nothing factorised and gets its springs.
        let lumped = bundled("paper-phantom-lumped.toml", &[]);
        assert!(!cache.prepare(&lumped).unwrap());
        let springs = cache.tissue(&lumped).unwrap();
        let n = lumped.bladders.len();
        for (i, b) in lumped.bladder_inputs.iter().enumerate() {
            for j in 0..n {
                let c = springs.compliance_m3_pa[i * n + j];
                let by_hand = if i == j {
                    b.area_m2 / b.tissue_stiffness_pa_m.unwrap()
                } else {
                    0.0
                };
                assert!((c - by_hand).abs() <= 1e-15 * by_hand.abs(), "C[{i}][{j}]");
            }
        }
        // Another mesh is another unit problem, not prepared yet.
        let finer = bundled(
            "paper-phantom.toml",
            &[("mesh = \"default\"", "mesh = \"fine\"")],
        );
        assert!(cache.tissue(&finer).is_none());
    }
}
