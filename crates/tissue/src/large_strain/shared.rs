//! Reduced large-strain models shared by many runs: a sweep's cases and an
//! optimiser's or a calibration's evaluations that differ only outside the tissue, or in its
//! modulus E, run on one model.
//!
//! Why E does not need a new model: a model trained at E_ref over [0, R] serves every E whose
//! loads stay within R E / E_ref, read at the load scale E_ref / E ([`crate::modulus`]; the
//! first Piola stress is linear in the moduli at a given deformation). Studies
//! share a model when their tangent problems share a reduction at unit modulus and their laws
//! are equal at unit base modulus ([`ModelKey`]); anything else (another mesh, support, law,
//! or ratio between regions) is another key and another model.
//!
//! The range: each study asks for the range a single run would choose
//! ([`first_range`] over its cycle on the tangent compliance, or its
//! `tissue.load_range`), per unit modulus; one model per key is built over the widest of them.
//! A run that leaves it fails (its message names `tissue.load_range`), the others go on. So a
//! sweep's large-strain row equals a single run's to the surface's error, not bit for bit (a
//! single run trains over its own range).

use super::cycle::{FIRST_RANGE_FACTOR, first_range};
use super::response::{LargeStrainResponse, LargeStrainSummary, build_response};
use crate::error::{CycleError, TissueError};
use crate::linear::ReductionKey;
use crate::linear::reduction::reduction_key;
use crate::modulus;
use crate::resolved::LargeStrainFe;
use cuffsim_dynamics::{IntegrationSettings, Network, SimError};
use cuffsim_fem::reduced::ReducedModel;
use std::collections::BTreeMap;

/// What two studies must share to run on one model: the tangent problem's reduction key at
/// unit modulus, and each region's law at unit base modulus.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct ModelKey {
    tangent: ReductionKey,
    laws: String,
}

impl ModelKey {
    /// The key of `tissue`'s large-strain model.
    pub fn of(tissue: &LargeStrainFe) -> ModelKey {
        let (fe, laws) = (tissue.tissue(), tissue.law());
        let base_pa = fe.material.youngs_modulus_pa;
        let unit: Vec<String> = (laws.regions.iter())
            .map(|law| {
                let m = law.small_strain();
                let at_unit = law.with_small_strain(&cuffsim_fem::Material {
                    youngs_modulus_pa: m.youngs_modulus_pa / base_pa,
                    ..m
                });
                // Ten digits: a law rebuilt from E and nu at another E differs in the last bits.
                let constants: Vec<String> = (at_unit.constants().iter())
                    .map(|(k, v)| format!("{k}={v:.10e}"))
                    .collect();
                format!("{}({})", at_unit.name(), constants.join(","))
            })
            .collect();
        ModelKey {
            tangent: reduction_key(fe),
            laws: unit.join(";"),
        }
    }
}

/// One model and the modulus it was trained at.
struct Built {
    response: LargeStrainResponse,
    /// The model behind the response (the veins' stations read its stress).
    model: ReducedModel,
    modulus_pa: f64,
    summary: LargeStrainSummary,
}

impl Built {
    /// The response at `tissue`'s modulus, at the load scale E_ref / E ([`crate::modulus`]).
    fn read_at(&self, tissue: &LargeStrainFe) -> LargeStrainResponse {
        let e = tissue.tissue().material.youngs_modulus_pa;
        (self.response).at_load_scale(modulus::load_scale(self.modulus_pa, e))
    }
}

/// The widest range asked for under one key so far.
struct Wanted {
    tissue: LargeStrainFe,
    /// The range per unit modulus, R / E.
    range_per_pa: f64,
    from: String,
    studies: usize,
}

enum Entry {
    Wanted(Box<Wanted>),
    Built(Box<Built>),
}

/// The shared large-strain models by [`ModelKey`]: [`SharedModels::want`] each study, then
/// [`SharedModels::build`] once, then [`SharedModels::response`] per run.
#[derive(Default)]
pub struct SharedModels {
    map: BTreeMap<ModelKey, Entry>,
}

impl SharedModels {
    /// Note the range `tissue` needs (the cycle of `network`, on the tangent compliance, with
    /// `solver` sets it unless `tissue.load_range` does). A run that needs more than a model
    /// already built under its key has that model rebuilt by the next
    /// [`SharedModels::build`].
    pub fn want(
        &mut self,
        tissue: &LargeStrainFe,
        network: &Network,
        solver: &IntegrationSettings,
    ) -> Result<(), SimError> {
        let key = ModelKey::of(tissue);
        let fe = tissue.tissue();
        let e = fe.material.youngs_modulus_pa;
        let (range_pa, from) = match fe.load_range_pa {
            Some(r) => (r, "tissue.load_range".to_string()),
            None => {
                let linear = cuffsim_dynamics::simulate(network, solver)?;
                let peak = (linear.bladders.iter())
                    .flat_map(|b| b.pc_pa.iter())
                    .fold(0.0f64, |a, b| a.max(*b));
                let from = format!(
                    "{} x the peak contact pressure of the cycle on the tangent compliance ({:.2} kPa at E = {:.1} kPa)",
                    FIRST_RANGE_FACTOR,
                    peak * 1e-3,
                    e * 1e-3
                );
                (first_range(peak), from)
            }
        };
        let range_per_pa = range_pa / e;
        match self.map.get_mut(&key) {
            Some(Entry::Built(b)) if b.summary.range_pa / b.modulus_pa >= range_per_pa => {}
            Some(Entry::Wanted(w)) => {
                w.studies += 1;
                if range_per_pa > w.range_per_pa {
                    (w.tissue, w.range_per_pa, w.from) = (tissue.clone(), range_per_pa, from);
                }
            }
            _ => {
                let wanted = Wanted {
                    tissue: tissue.clone(),
                    range_per_pa,
                    from,
                    studies: 1,
                };
                self.map.insert(key, Entry::Wanted(Box::new(wanted)));
            }
        }
        Ok(())
    }

    /// Build every model wanted and not yet built. Returns how many it built.
    pub fn build(&mut self) -> Result<usize, TissueError> {
        let mut built = 0;
        for entry in self.map.values_mut() {
            let Entry::Wanted(w) = entry else { continue };
            let e = w.tissue.tissue().material.youngs_modulus_pa;
            let from = if w.studies > 1 {
                format!("the widest of {} runs: {}", w.studies, w.from)
            } else {
                w.from.clone()
            };
            let (response, summary, model) = build_response(&w.tissue, w.range_per_pa * e, from)
                .map_err(|e| match e {
                    CycleError::Tissue(t) => t,
                    other => TissueError::LargeStrain(other.to_string()),
                })?;
            *entry = Entry::Built(Box::new(Built {
                response,
                model,
                modulus_pa: e,
                summary,
            }));
            built += 1;
        }
        Ok(built)
    }

    /// `tissue`'s large-strain tissue at its modulus (None: its model was not built).
    pub fn response(&self, tissue: &LargeStrainFe) -> Option<LargeStrainResponse> {
        Some(self.built(tissue)?.read_at(tissue))
    }

    /// The reduced model behind [`SharedModels::response`], with that response (read at
    /// `tissue`'s modulus). None: a model not built.
    pub fn model(&self, tissue: &LargeStrainFe) -> Option<(&ReducedModel, LargeStrainResponse)> {
        let built = self.built(tissue)?;
        Some((&built.model, built.read_at(tissue)))
    }

    /// `tissue`'s built model, from its key (None: not built).
    fn built(&self, tissue: &LargeStrainFe) -> Option<&Built> {
        match self.map.get(&ModelKey::of(tissue)) {
            Some(Entry::Built(b)) => Some(b.as_ref()),
            _ => None,
        }
    }

    /// The models built, as `summary.json`'s `large_strain` block reports one (without the
    /// tissue at the peaks: that is a run's).
    pub fn summaries(&self) -> Vec<&LargeStrainSummary> {
        (self.map.values())
            .filter_map(|e| match e {
                Entry::Built(b) => Some(&b.summary),
                Entry::Wanted(_) => None,
            })
            .collect()
    }
}

/// A shared model's run failure as a sweep's row or an optimiser's evaluation reports it: a
/// load beyond the model's range says how to widen it.
pub fn failure_message(e: &SimError) -> String {
    match e {
        SimError::TissueRange { .. } => format!(
            "{e} (the runs share one large-strain model, trained over the widest range their cycles on \
             the tangent compliance asked for: set tissue.load_range to one that covers this run)"
        ),
        _ => e.to_string(),
    }
}
