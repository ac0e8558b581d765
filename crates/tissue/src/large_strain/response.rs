//! The bladders on a large-strain tissue (issue 18): the tissue the integrator sees is the
//! reduced large-strain model of `fem::reduced`, read through its response surface
//! (`fem::response_surface`), so a cycle costs what a lumped one does. Built once per run from
//! the study's mesh and laws, over a load range chosen before it (see [`run`]).

use crate::fe::{FeMesh, TissueError};
use crate::resolve::FeTissue;
use crate::{ResolvedStudy, RunError};
use cuffsim_direct::large_strain::{FullOrderStats, FullOrderTissue};
use cuffsim_dynamics::{Network, SimError, TissueResponse, Trajectory, simulate, simulate_on};
use cuffsim_fem::finite_strain::newton::Domain;
use cuffsim_fem::reduced::response_surface::ResponseSurface;
use cuffsim_fem::reduced::{ReducedModel, ReducedReport, ReducedSettings, SurfaceReport};
use serde::Serialize;
use std::sync::Arc;

/// The response surface's total degree in the loads: on the three-band section it stands for
/// the reduced model within 9e-5 of the largest volume (degree 3: 4e-4; `cargo test
/// --release -p cuffsim-fem --test fem reduced::`).
pub const SURFACE_DEGREE: usize = 4;

/// The largest volume error of the response surface against its reduced model (over the
/// largest volume, at the check points) a run accepts without a warning: 1 %. On the bundled
/// phantoms it is 7e-3 over their chosen ranges; a wider range (a given `tissue.load_range`, or
/// a retrained one) bends the volumes more than a degree-4 surface follows.
pub const SURFACE_TOLERANCE: f64 = 1e-2;

/// The warning for a surface less accurate than [`SURFACE_TOLERANCE`], None within it.
pub fn surface_warning(report: &SurfaceReport, range_pa: f64) -> Option<String> {
    (report.volume_error > SURFACE_TOLERANCE).then(|| {
        format!(
            "the large-strain tissue's response surface stands for its reduced model within {:.2e} \
             of the largest volume (Jacobian {:.2e}) over its 0 to {:.1} kPa range, beyond the \
             {SURFACE_TOLERANCE:e} it is held to: the run's volumes and pressures are that much less \
             certain; a narrower tissue.load_range (the cycle's peak contact pressure and a margin) \
             is fitted more closely",
            report.volume_error,
            report.jacobian_error,
            range_pa * 1e-3
        )
    })
}

/// The large-strain tissue as the integrator reads it: the surface of a model trained at
/// modulus E_ref, read at modulus E through the load scale s = E_ref / E (every modulus of the
/// tissue proportional to E: the deformation under p on E is that under s p on E_ref, so
/// V(p; E) = V_ref(s p)). A model's own study reads it at s = 1.
#[derive(Clone)]
pub struct LargeStrainResponse {
    surface: ResponseSurface,
    /// The reduced coordinates q(z) on the same fit (the veins' stations read their stress).
    state: Arc<ResponseSurface>,
    retardation_s: Vec<f64>,
    load_scale: f64,
}

impl LargeStrainResponse {
    /// The same model read at load scale `s` = E_ref / E: the tissue of modulus E.
    pub fn at_load_scale(&self, s: f64) -> LargeStrainResponse {
        LargeStrainResponse {
            load_scale: s,
            ..self.clone()
        }
    }

    /// E_ref / E: the load scale it reads its model at.
    pub fn load_scale(&self) -> f64 {
        self.load_scale
    }

    /// The model's reduced coordinates under contact pressures `z` on this tissue (its
    /// surface at `s z`): the state [`cuffsim_fem::reduced::ReducedModel::stress_at`] reads.
    pub fn state(&self, z: &[f64], q: &mut [f64]) {
        self.with_scaled(z, |x| self.state.evaluate(x, q, None));
    }

    /// Call `f` with the loads the surface reads, `s z` (`z` itself at s = 1, bit for bit).
    fn with_scaled<R>(&self, z: &[f64], f: impl FnOnce(&[f64]) -> R) -> R {
        if self.load_scale == 1.0 {
            return f(z);
        }
        let mut stack = [0.0; 16];
        let mut heap = Vec::new();
        let scaled = if z.len() <= stack.len() {
            &mut stack[..z.len()]
        } else {
            heap.resize(z.len(), 0.0);
            &mut heap[..]
        };
        for (s, z) in scaled.iter_mut().zip(z) {
            *s = self.load_scale * z;
        }
        f(scaled)
    }
}

impl TissueResponse for LargeStrainResponse {
    fn footprints(&self) -> usize {
        self.retardation_s.len()
    }
    /// A hyperelastic tissue follows its load at once (no retardation: `retardation_time` is
    /// refused with a hyperelastic law).
    fn retardation_s(&self) -> &[f64] {
        &self.retardation_s
    }
    fn volumes(&self, z: &[f64], dv: &mut [f64]) {
        self.with_scaled(z, |x| self.surface.evaluate(x, dv, None));
    }
    fn jacobian(&self, z: &[f64], jac: &mut [f64]) {
        self.with_scaled(z, |x| self.surface.jacobian(x, jac));
        if self.load_scale != 1.0 {
            jac.iter_mut().for_each(|j| *j *= self.load_scale);
        }
    }
    fn is_linear(&self) -> bool {
        false
    }
    fn load_range(&self) -> Option<cuffsim_dynamics::LoadRange> {
        Some(cuffsim_dynamics::LoadRange {
            top_pa: self.surface.range_pa() / self.load_scale,
        })
    }
    /// The surface's Jacobian costs about six of its volume evaluations.
    fn reuse_jacobian(&self) -> bool {
        true
    }
}

/// What a run reports of its large-strain tissue (`summary.json`'s `large_strain`).
#[derive(Debug, Clone, Serialize)]
pub struct LargeStrainSummary {
    /// The law of each region and its constants.
    pub material: serde_json::Value,
    /// `tet10` or `tri6_axisymmetric`.
    pub element: &'static str,
    /// The load range the model was trained and checked on, Pa (each footprint from 0).
    pub range_pa: f64,
    /// How the range was chosen.
    pub range_from: String,
    /// The reduced model: size, sampled elements, offline cost.
    pub reduced_model: ReducedReport,
    /// The response surface and its error against the reduced model.
    pub response_surface: SurfaceReport,
    /// Meshing, reduction and surface together, s.
    pub build_s: f64,
    /// The cycle on the surface, s (the run's own `wall_time_s` adds the tangent run and the
    /// builds).
    pub cycle_s: f64,
    /// Reduced models built (a cycle that leaves a model's range is run again on a wider one).
    pub attempts: usize,
    /// The tissue at each bladder's peak contact pressure (None until the cycle has run).
    pub tissue: Option<TissueAtPeaks>,
    /// What the build found doubtful (a surface less accurate than [`SURFACE_TOLERANCE`]);
    /// a run repeats these among its own warnings.
    pub warnings: Vec<String>,
}

/// The large-strain tissue at the bladders' peaks: each state is the reduced model's
/// equilibrium under the contact pressures of the sample where that bladder's pc peaks.
#[derive(Debug, Clone, Serialize)]
pub struct TissueAtPeaks {
    /// The principal Green-Lagrange strain of largest magnitude, with its sign (negative:
    /// compression), over the whole mesh and the bladders' peak states. On the bundled
    /// phantoms' section the reduced state gives it within 6 % of a full solve's (`cargo test
    /// --release -p cuffsim-fem --test fem reduced::`).
    pub peak_green_lagrange_strain: f64,
    /// Its principal stretch, `sqrt(1 + 2 E)` (below 1 in compression).
    pub peak_stretch: f64,
    /// The sample it is at, s.
    pub peak_time_s: f64,
    /// Per bladder, at its own peak.
    pub bladders: Vec<BladderAtPeak>,
}

/// One bladder at its peak contact pressure.
#[derive(Debug, Clone, Serialize)]
pub struct BladderAtPeak {
    /// 1-based.
    pub bladder: usize,
    /// When its contact pressure peaks, s.
    pub time_s: f64,
    /// That peak, Pa.
    pub pc_pa: f64,
    /// The inward volume under it then, m^3.
    pub volume_m3: f64,
    /// Its secant effective stiffness `A pc / dV`, Pa/m: the lumped tissue spring K_s that
    /// would take the same volume at that pressure (None where dV is not inward).
    pub secant_stiffness_pa_m: Option<f64>,
    /// The share of that volume the other bladders' loads make, `1 - dV(pc_k alone) / dV`
    /// (negative where the neighbours push its skin outward; None where dV is not inward).
    pub cross_talk: Option<f64>,
}

/// The first load range of a run over the largest contact pressure of the same cycle on the
/// tissue's tangent (linear) compliance: the large-strain tissue takes less volume, so the gas
/// and contact pressures run higher (on the paper's phantom by 13 % at 3 mg/s and 27 % at the
/// study's 7 mg/s, whose cycle left a range of 1.25 times it).
pub const FIRST_RANGE_FACTOR: f64 = 1.4;

/// The first load range: [`FIRST_RANGE_FACTOR`] times the linear peak, at least 1 kPa.
pub fn first_range(linear_peak_pc_pa: f64) -> f64 {
    (FIRST_RANGE_FACTOR * linear_peak_pc_pa).max(1e3)
}

/// Runs a large-strain study tries: each range is 1.4 times the one its cycle left.
pub const RANGE_ATTEMPTS: usize = 3;

/// Simulate `study`'s cycle on its large-strain tissue. With `tissue.load_range` the reduced
/// model is built over it and a cycle that leaves it fails, naming the key. Otherwise a first
/// run on the tangent compliance (`network`'s tissue) sets the range ([`first_range`]), and a
/// cycle that leaves it is run again on a model over 1.4 times it, up to [`RANGE_ATTEMPTS`]
/// models. With the reduced model the cycle ran on (the veins' stations read its stress).
pub fn run(
    study: &ResolvedStudy,
    fe: &FeTissue,
    network: &Network,
) -> Result<
    (
        Trajectory,
        LargeStrainSummary,
        ReducedModel,
        LargeStrainResponse,
    ),
    RunError,
> {
    let (mut range, mut from, attempts) = match fe.load_range_pa {
        Some(r) => (r, "tissue.load_range".to_string(), 1),
        None => {
            let linear = simulate(network, &study.solver)?;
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
        let (response, mut summary, model) = build_response(fe, range, from.clone())?;
        let started = std::time::Instant::now();
        match simulate_on(network, &response, &study.solver) {
            Ok(traj) => {
                summary.cycle_s = started.elapsed().as_secs_f64();
                summary.attempts = attempt;
                summary.tissue = Some(tissue_at_peaks(&model, network, &traj)?);
                return Ok((traj, summary, model, response));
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
                return Err(RunError::Load(format!(
                    "{e}: the skin under that bladder is pulled outward (a tensile contact \
                     pressure), which no load range of the large-strain model covers"
                )));
            }
            Err(e @ SimError::TissueRange { .. }) if fe.load_range_pa.is_some() => {
                return Err(RunError::Load(format!(
                    "{e} (tissue.load_range = {:.1} kPa: raise it, or leave it out and the run \
                     chooses one)",
                    range * 1e-3
                )));
            }
            Err(e @ SimError::TissueRange { load_pa, .. }) => {
                return Err(RunError::Load(format!(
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

/// Simulate `study`'s cycle on its large-strain tissue in full (`solver.stepper = "direct"`):
/// every volume the integrator asks for is a static equilibrium of the whole mesh
/// (`cuffsim_direct::large_strain`). The reference of the reduced model, and its speed's
/// baseline.
pub fn run_full_order(
    study: &ResolvedStudy,
    fe: &FeTissue,
    network: &Network,
) -> Result<(Trajectory, FullOrderStats), RunError> {
    let laws = fe
        .large_strain
        .as_ref()
        .ok_or_else(|| TissueError::Unsupported("the tissue has no large-strain law".into()))?;
    match crate::load::fe_mesh(fe)? {
        FeMesh::Tet(m) => full_order_cycle(Arc::new(m), fe, laws, network, study),
        FeMesh::Axisym(m) => full_order_cycle(Arc::new(m), fe, laws, network, study),
    }
}

fn full_order_cycle<M: Domain + Send + Sync>(
    mesh: Arc<M>,
    fe: &FeTissue,
    laws: &crate::tissue_material::LargeStrainMaterial,
    network: &Network,
    study: &ResolvedStudy,
) -> Result<(Trajectory, FullOrderStats), RunError> {
    let tissue = FullOrderTissue::new(mesh, laws.regions.clone(), fe.supports, fe.formulation);
    match simulate_on(network, &tissue, &study.solver) {
        Ok(traj) => Ok((traj, tissue.stats())),
        Err(e) => Err(match tissue.failure() {
            Some(why) => RunError::Load(format!("{why} ({e})")),
            None => e.into(),
        }),
    }
}

/// Build the integrator's tissue for `fe`'s large-strain law over `[0, range_pa]`.
pub fn build_response(
    fe: &FeTissue,
    range_pa: f64,
    range_from: String,
) -> Result<(LargeStrainResponse, LargeStrainSummary, ReducedModel), RunError> {
    let started = std::time::Instant::now();
    let laws = fe
        .large_strain
        .as_ref()
        .ok_or_else(|| TissueError::Unsupported("the tissue has no large-strain law".into()))?;
    let settings = ReducedSettings {
        range_pa,
        ..ReducedSettings::default()
    };
    let (model, element) = match crate::load::fe_mesh(fe)? {
        FeMesh::Tet(m) => (reduce(Arc::new(m), fe, laws, &settings)?, "tet10"),
        FeMesh::Axisym(m) => (
            reduce(Arc::new(m), fe, laws, &settings)?,
            "tri6_axisymmetric",
        ),
    };
    let (surface, state, surface_report) = model
        .tabulate_with_state(SURFACE_DEGREE)
        .map_err(|e| RunError::Load(e.to_string()))?;
    let warnings = surface_warning(&surface_report, range_pa)
        .into_iter()
        .collect();
    let summary = LargeStrainSummary {
        warnings,
        material: serde_json::to_value(laws).expect("serialises"),
        element,
        range_pa,
        range_from,
        reduced_model: model.report.clone(),
        response_surface: surface_report,
        build_s: started.elapsed().as_secs_f64(),
        cycle_s: 0.0,
        attempts: 1,
        tissue: None,
    };
    let response = LargeStrainResponse {
        surface,
        state: Arc::new(state),
        retardation_s: vec![0.0; fe.footprints.len()],
        load_scale: 1.0,
    };
    Ok((response, summary, model))
}

/// The tissue at each bladder's peak ([`TissueAtPeaks`]): n + 1 reduced equilibria per
/// bladder's peak (all loads, and its own alone), and the strain over the whole mesh.
pub fn tissue_at_peaks(
    model: &ReducedModel,
    network: &Network,
    traj: &Trajectory,
) -> Result<TissueAtPeaks, RunError> {
    let n = traj.bladders.len();
    let fail = |e: &dyn std::fmt::Display| {
        RunError::Load(format!(
            "the large-strain tissue at the bladders' peaks: {e}"
        ))
    };
    let mut bladders = Vec::with_capacity(n);
    let mut peak: Option<(f64, f64)> = None;
    for k in 0..n {
        let pc = &traj.bladders[k].pc_pa;
        let i = (0..pc.len())
            .max_by(|&a, &b| pc[a].total_cmp(&pc[b]))
            .ok_or_else(|| fail(&"the run has no samples"))?;
        let loads: Vec<f64> = (0..n).map(|j| traj.bladders[j].pc_pa[i].max(0.0)).collect();
        let all = model.equilibrium(&loads, None).map_err(|e| fail(&e))?;
        let own: Vec<f64> = (0..n)
            .map(|j| if j == k { loads[k] } else { 0.0 })
            .collect();
        let alone = model.equilibrium(&own, None).map_err(|e| fail(&e))?;
        let strain = model.fields(&all.q).map_err(|e| fail(&e))?;
        let e = strain.peak_principal_strain.0;
        if peak.is_none_or(|(p, _)| e.abs() > p.abs()) {
            peak = Some((e, traj.time_s[i]));
        }
        let volume = all.volumes_m3[k];
        let inward = volume > 0.0;
        bladders.push(BladderAtPeak {
            bladder: k + 1,
            time_s: traj.time_s[i],
            pc_pa: pc[i],
            volume_m3: volume,
            secant_stiffness_pa_m: inward.then(|| network.bladders[k].area_m2 * pc[i] / volume),
            cross_talk: inward.then(|| 1.0 - alone.volumes_m3[k] / volume),
        });
    }
    let (e, t) = peak.ok_or_else(|| fail(&"the run has no bladders"))?;
    Ok(TissueAtPeaks {
        peak_green_lagrange_strain: e,
        peak_stretch: (1.0 + 2.0 * e).sqrt(),
        peak_time_s: t,
        bladders,
    })
}

fn reduce<M: Domain + Send + 'static>(
    mesh: Arc<M>,
    fe: &FeTissue,
    laws: &crate::tissue_material::LargeStrainMaterial,
    settings: &ReducedSettings,
) -> Result<ReducedModel, RunError> {
    cuffsim_fem::reduced::build(
        mesh,
        laws.regions.clone(),
        fe.supports,
        fe.formulation,
        settings,
    )
    .map_err(crate::load::load_error)
}
