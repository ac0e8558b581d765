//! The large-strain tissue as the integrator reads it: the reduced large-strain model of
//! `fem::reduced`, read through its response surface (`fem::reduced::response_surface`), so a
//! cycle costs what a lumped one does. Built from the tissue's mesh and laws over a load range
//! chosen before the cycle ([`super::cycle::run`]).

use crate::error::CycleError;
use crate::mesh::FeMesh;
use crate::resolved::LargeStrainFe;
use cuffsim_dynamics::{Network, TissueResponse, Trajectory};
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

/// Build the integrator's tissue for `tissue`'s large-strain law over `[0, range_pa]`.
pub fn build_response(
    tissue: &LargeStrainFe,
    range_pa: f64,
    range_from: String,
) -> Result<(LargeStrainResponse, LargeStrainSummary, ReducedModel), CycleError> {
    let started = std::time::Instant::now();
    let (fe, laws) = (tissue.tissue(), tissue.law());
    let settings = ReducedSettings {
        range_pa,
        precision: fe.factor_precision,
        ..ReducedSettings::default()
    };
    let mesh = FeMesh::of(fe)?;
    let element = mesh.element_name();
    let model = (mesh.shared())
        .reduced_model(laws.regions.clone(), fe.supports, fe.formulation, &settings)
        .map_err(CycleError::from)?;
    let (surface, state, surface_report) = model
        .tabulate_with_state(SURFACE_DEGREE)
        .map_err(|e| CycleError::Load(e.to_string()))?;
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
) -> Result<TissueAtPeaks, CycleError> {
    let n = traj.bladders.len();
    let fail = |e: &dyn std::fmt::Display| {
        CycleError::Load(format!(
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
