//! One cache of FE reductions at unit modulus for many runs of related studies: a sweep's
//! cases and an optimiser's evaluations. Keyed by exactly what a factorisation depends on
//! ([`ReductionKey`]), so runs that share a unit problem share one factorisation, and every run
//! takes its tissue from it the way a single run does ([`FeReduction::compliance_at_modulus`],
//! [`crate::fe::network_tissue`]): their numbers equal a single run's bit for bit.

use crate::ResolvedStudy;
use crate::fe::{FeReduction, ReductionKey, TissueError, reduce_at_unit_modulus, reduction_key};
use crate::resolve::ResolvedTissue;
use cuffsim_dynamics::Tissue;
use std::collections::BTreeMap;

/// FE reductions at unit modulus by [`ReductionKey`].
#[derive(Default)]
pub struct Reductions {
    map: BTreeMap<ReductionKey, FeReduction>,
}

impl Reductions {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Make sure the reduction `study` needs is here: factorise only for a new unit problem.
    /// Returns whether it factorised (false for a lumped tissue or a known key).
    pub fn prepare(&mut self, study: &ResolvedStudy) -> Result<bool, TissueError> {
        let (ResolvedTissue::Fe(fe), Some(key)) = (&study.tissue, reduction_key(study)) else {
            return Ok(false);
        };
        if self.map.contains_key(&key) {
            return Ok(false);
        }
        self.map.insert(key, reduce_at_unit_modulus(fe, false)?);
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

    /// The unit-modulus reduction of `study`'s FE tissue, if prepared (None for lumped tissue).
    pub fn get(&self, study: &ResolvedStudy) -> Option<&FeReduction> {
        reduction_key(study).and_then(|k| self.map.get(&k))
    }

    /// The bladders' tissue of `study`: the lumped springs, or C of its FE tissue at the
    /// study's E from the cached unit reduction. None for an FE study whose reduction was not
    /// prepared (its unit problem differs from every prepared one).
    pub fn tissue(&self, study: &ResolvedStudy) -> Option<Tissue> {
        self.tissue_and_reduction(study).map(|(t, _)| t)
    }

    /// [`Reductions::tissue`] with the unit reduction it came from (None for lumped tissue),
    /// from one look-up: building a key serialises the FE tissue.
    pub fn tissue_and_reduction(
        &self,
        study: &ResolvedStudy,
    ) -> Option<(Tissue, Option<&FeReduction>)> {
        match &study.tissue {
            ResolvedTissue::Lumped { .. } => study.lumped_tissue().map(|t| (t, None)),
            ResolvedTissue::Fe(fe) => self.get(study).map(|r| {
                let c = r.compliance_at_modulus(fe.material.youngs_modulus_pa);
                (
                    crate::fe::network_tissue(fe, c, study.bladders.len()),
                    Some(r),
                )
            }),
        }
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
        assert_eq!(cache.tissue(&lumped), lumped.lumped_tissue());
        // Another mesh is another unit problem, not prepared yet.
        let finer = bundled(
            "paper-phantom.toml",
            &[("mesh = \"default\"", "mesh = \"fine\"")],
        );
        assert!(cache.tissue(&finer).is_none());
    }
}
