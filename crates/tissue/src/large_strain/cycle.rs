//! A cycle on a large-strain tissue: on its reduced model over a load range the run chooses
//! (or `tissue.load_range`), widened when the cycle leaves it, or in full on every unknown of
//! the mesh (`solver.stepper = "direct"`, the reduced model's reference).

use super::full_order::{FullOrderStats, FullOrderTissue};
use super::response::{LargeStrainResponse, LargeStrainSummary, build_response, tissue_at_peaks};
use crate::error::CycleError;
use crate::mesh::{FeMesh, LimbMesh};
use crate::resolved::{FeTissue, LargeStrainFe, LargeStrainMaterial};
use cuffsim_dynamics::{IntegrationSettings, Network, SimError, Trajectory, simulate, simulate_on};
use cuffsim_fem::reduced::ReducedModel;
use std::sync::Arc;

/// The first load range of a run over the largest contact pressure of the same cycle on the
/// tissue's tangent (linear) compliance: the large-strain tissue takes less volume, so the gas
/// and contact pressures run higher (on the paper's phantom by 13 % at 3 mg/s and 27 % at the
/// study's 7 mg/s, whose cycle left a range of 1.25 times it).
pub const FIRST_RANGE_FACTOR: f64 = 1.4;

/// The first load range: [`FIRST_RANGE_FACTOR`] times the linear peak, at least 1 kPa.
pub fn first_range(linear_peak_pc_pa: f64) -> f64 {
    (FIRST_RANGE_FACTOR * linear_peak_pc_pa).max(1e3)
}

/// The large-strain tissue a cycle ran on: its reduced model, the response surface the
/// integrator read, and what the run reports of them.
pub struct LargeStrainRun {
    /// `summary.json`'s `large_strain` block.
    pub summary: LargeStrainSummary,
    /// The reduced model (the veins' stations read its stress).
    pub model: ReducedModel,
    /// The tissue the integrator read.
    pub response: LargeStrainResponse,
}

/// Runs a large-strain study tries: each range is 1.4 times the one its cycle left.
pub const RANGE_ATTEMPTS: usize = 3;

/// Simulate the cycle of `network` (its tissue the tangent compliance) on `fe`'s large-strain
/// tissue with `solver`. With `tissue.load_range` the reduced
/// model is built over it and a cycle that leaves it fails, naming the key. Otherwise a first
/// run on the tangent compliance (`network`'s tissue) sets the range ([`first_range`]), and a
/// cycle that leaves it is run again on a model over 1.4 times it, up to [`RANGE_ATTEMPTS`]
/// models. With the reduced model the cycle ran on (the veins' stations read its stress).
pub fn run(
    tissue: &LargeStrainFe,
    network: &Network,
    solver: &IntegrationSettings,
) -> Result<(Trajectory, LargeStrainRun), CycleError> {
    let (mut range, mut from, attempts) = match tissue.tissue().load_range_pa {
        Some(r) => (r, "tissue.load_range".to_string(), 1),
        None => {
            let linear = simulate(network, solver)?;
            let peak = (linear.bladders.iter())
                .flat_map(|b| b.pc_pa.iter())
                .fold(0.0f64, |a, b| a.max(*b));
            let from = format!(
                "{FIRST_RANGE_FACTOR} x the peak contact pressure of the cycle on the tangent compliance ({:.2} kPa)",
                peak * 1e-3
            );
            (first_range(peak), from, RANGE_ATTEMPTS)
        }
    };
    for attempt in 1..=attempts {
        let (response, mut summary, model) = build_response(tissue, range, from.clone())?;
        let started = std::time::Instant::now();
        match simulate_on(network, &response, solver) {
            Ok(traj) => {
                summary.cycle_s = started.elapsed().as_secs_f64();
                summary.attempts = attempt;
                summary.tissue = Some(tissue_at_peaks(&model, network, &traj)?);
                let run = LargeStrainRun {
                    summary,
                    model,
                    response,
                };
                return Ok((traj, run));
            }
            Err(SimError::TissueRange {
                load_pa, time_s, ..
            }) if attempt < attempts && load_pa > range => {
                from = format!(
                    "{from}; the cycle left {:.2} kPa ({:.2} kPa at t = {time_s:.2} s), so 1.4 x that",
                    range * 1e-3,
                    load_pa * 1e-3
                );
                range *= 1.4;
            }
            Err(e @ SimError::TissueRange { load_pa, .. }) if load_pa < 0.0 => {
                return Err(CycleError::Load(format!(
                    "{e}: the skin under that bladder is pulled outward (a tensile contact \
                     pressure), which no load range of the large-strain model covers"
                )));
            }
            Err(e @ SimError::TissueRange { .. }) if tissue.tissue().load_range_pa.is_some() => {
                return Err(CycleError::Load(format!(
                    "{e} (tissue.load_range = {:.1} kPa: raise it, or leave it out and the run \
                     chooses one)",
                    range * 1e-3
                )));
            }
            Err(e @ SimError::TissueRange { load_pa, .. }) => {
                return Err(CycleError::Load(format!(
                    "{e} (the run built {attempts} models, each over 1.4 x the range the cycle \
                     before it left; set tissue.load_range to at least {:.1} kPa)",
                    1.4 * load_pa * 1e-3
                )));
            }
            Err(e) => return Err(e.into()),
        }
    }
    unreachable!("the last attempt returns")
}

/// Simulate the cycle of `network` on `fe`'s large-strain tissue in full (`solver.stepper = "direct"`):
/// every volume the integrator asks for is a static equilibrium of the whole mesh
/// ([`FullOrderTissue`]). The reference of the reduced model, and its speed's
/// baseline.
pub fn run_full_order(
    tissue: &LargeStrainFe,
    network: &Network,
    solver: &IntegrationSettings,
) -> Result<(Trajectory, FullOrderStats), CycleError> {
    let (fe, laws) = (tissue.tissue(), tissue.law());
    full_order_cycle(FeMesh::of(fe)?.shared(), fe, laws, network, solver)
}

fn full_order_cycle(
    mesh: Arc<dyn LimbMesh>,
    fe: &FeTissue,
    laws: &LargeStrainMaterial,
    network: &Network,
    solver: &IntegrationSettings,
) -> Result<(Trajectory, FullOrderStats), CycleError> {
    let tissue = FullOrderTissue::new(mesh, laws.regions.clone(), fe.supports, fe.formulation)
        .with_precision(fe.factor_precision);
    match simulate_on(network, &tissue, solver) {
        Ok(traj) => Ok((traj, tissue.stats())),
        Err(e) => Err(match tissue.failure() {
            Some(why) => CycleError::Load(format!("{why} ({e})")),
            None => e.into(),
        }),
    }
}
