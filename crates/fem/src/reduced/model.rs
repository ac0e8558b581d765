//! The reduced model's types: its settings (defaults declared once, on the fields), its
//! report, its errors, and the model itself, built by [`super::build`] and solved by
//! [`super::online`].

use crate::assembly::Formulation;
use crate::assembly::Supports;
use crate::finite_strain::domain::Domain;
use crate::finite_strain::domain::PointInElement;
use crate::finite_strain::hyperelastic::HyperelasticMaterial;
use std::sync::Arc;

/// How the reduced model is built. Defaults declared once, here.
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedSettings {
    /// The load range it is trained on and answers in: every footprint's elastic load in
    /// `[0, range_pa]`, Pa.
    pub range_pa: f64,
    /// Training states of the hyper-reduction (pressure combinations across the range).
    pub training_states: usize,
    /// The hyper-reduction's tolerance: the sampled elements' projected forces match their
    /// sum over all elements to this fraction over the training states.
    pub ecsw_tolerance: f64,
    /// The precision the tangent at rest is factorised in for the basis (each solve refined
    /// to the f64 answer on an f32 factor).
    pub precision: crate::assembly::Precision,
}

impl Default for ReducedSettings {
    fn default() -> Self {
        ReducedSettings {
            range_pa: 20e3,
            training_states: 24,
            ecsw_tolerance: 1e-4,
            precision: crate::assembly::Precision::default(),
        }
    }
}

/// What a reduced model is and what it cost.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReducedReport {
    /// Reduced unknowns m.
    pub basis_size: usize,
    /// Of them, the linear footprint responses.
    pub linear_modes: usize,
    /// Of them, static derivatives (after dropping those the others already span).
    pub derivative_modes: usize,
    /// Of them, the mixed form's pressure modes (the pressure parts of the same vectors; 0 in
    /// the displacement form).
    pub pressure_modes: usize,
    /// Elements of the full mesh.
    pub elements: usize,
    /// Elements the hyper-reduction samples.
    pub sampled_elements: usize,
    /// Training states of the hyper-reduction.
    pub training_states: usize,
    /// The sampled forces' relative misfit over the training states.
    pub ecsw_residual: f64,
    /// The load range, Pa: each footprint in `[0, range_pa]`.
    pub range_pa: f64,
    /// Full-order unknowns.
    pub full_unknowns: usize,
    /// Wall-clock time to build it, s.
    pub offline_s: f64,
    /// That time by stage, s.
    pub offline_stages: OfflineStages,
}

/// The offline time by stage, s (wall clock).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct OfflineStages {
    /// The tangent at rest, its factorisation and the n + n(n+1)/2 solves of the basis.
    pub basis_s: f64,
    /// The follower loads' quadratic and the volumes' cubic in the reduced unknowns.
    pub projection_s: f64,
    /// The first ECSW fit, over the basis' own second-order states.
    pub first_fit_s: f64,
    /// The first model's equilibria at the training pressures.
    pub training_s: f64,
    /// The final ECSW fit over both sets of states.
    pub final_fit_s: f64,
}

/// Why the reduced model cannot answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReducedError {
    /// A load outside the trained range.
    #[error(
        "footprint {footprint}'s load {load_pa:.0} Pa is outside the reduced model's range, 0 to {range_pa:.0} Pa \
         (it was trained and checked there; build it with a larger range)"
    )]
    OutOfRange {
        /// 1-based footprint.
        footprint: usize,
        /// The load asked for, Pa.
        load_pa: f64,
        /// The range's top, Pa.
        range_pa: f64,
    },
    /// Newton on the reduced unknowns did not converge, or a sampled element inverted.
    #[error("the reduced model's Newton iteration did not converge ({0})")]
    NotConverged(String),
}

/// One sampled element of the hyper-reduction.
#[derive(Debug, Clone)]
pub(super) struct Sample {
    pub(super) element: usize,
    pub(super) weight: f64,
    /// The state indices of its nodal unknowns, `components()` per node in node order.
    pub(super) nodal_rows: Vec<usize>,
    /// Its mixed-form corner pressures and the region's Lame lambda (None: displacement form).
    pub(super) corners: Option<(usize, f64)>,
    /// Phi's rows over the element's unknowns (nodal, then corner pressures), row-major, m
    /// columns; zero rows where a support holds the unknown.
    pub(super) phi: Vec<f64>,
}

/// The stress at one reference point from reduced coordinates ([`ReducedModel::probes`]).
#[derive(Debug, Clone)]
pub struct StressProbe {
    pub(super) at: PointInElement,
    pub(super) region: usize,
    /// The deformation gradient at rest (the element's frame) and its derivative in q, row
    /// (ij) by column j, 9 x m.
    pub(super) f0: crate::finite_strain::hyperelastic::Mat3,
    pub(super) df_dq: Vec<f64>,
    /// The mixed form's pressure there as a function of q (m), and the region's Lame lambda.
    pub(super) mixed: Option<(Vec<f64>, f64)>,
}

impl StressProbe {
    /// Where the point is.
    pub fn location(&self) -> &PointInElement {
        &self.at
    }

    /// The region (material) of the element the probe lies in.
    pub fn region(&self) -> usize {
        self.region
    }
}

/// The relative residual (to the load's) at which a reduced equilibrium stops.
pub(super) const EQUILIBRIUM_TOLERANCE: f64 = 1e-11;
/// The same for the response surface's samples and checks. The surface is 7e-3 of the
/// largest volume from the model (its polynomial's error), so a sample 1e-7 from equilibrium
/// (its volumes about as near) changes nothing it reports; and Newton reaches 1e-8 to 1e-9
/// one iteration before 1e-14 on most samples (3D default phantom: 5-9 iterations a sample,
/// the last from 1e-8), so this spares about one in six.
pub(super) const SAMPLE_TOLERANCE: f64 = 1e-7;

/// Of the response surface's sample points, one in this many is solved from rest; the others
/// start from the nearest of those.
pub(super) const SEED_EVERY: usize = 3;

/// The reduced model of one large-strain tissue.
pub struct ReducedModel {
    pub(super) domain: Arc<dyn Domain + Send>,
    pub(super) materials: Vec<Arc<dyn HyperelasticMaterial>>,
    pub(super) m: usize,
    pub(super) n: usize,
    pub(super) nodal_len: usize,
    /// `Phi^T K0 Phi - sum_e w_e Phi_e^T K0_e Phi_e`, m x m: the exact linear part less the
    /// samples' own linear part (the samples carry the full element force).
    pub(super) linear: Vec<f64>,
    /// `Phi^T K0 Phi`, m x m: the reduced tangent at rest, exactly (the samples' tangents
    /// there are their linear part), so a solve from rest needs no evaluation of them first.
    pub(super) tangent_at_rest: Vec<f64>,
    pub(super) samples: Vec<Sample>,
    /// Projected loads: c (n x m), D (n x m x m, [k][i][l]), E (n x m x m x m, [k][i][l][j]).
    pub(super) load_c: Vec<f64>,
    pub(super) load_d: Vec<f64>,
    pub(super) load_e: Vec<f64>,
    /// Volume cubic: a (n x m), B (n x m x m), T (n x m x m x m).
    pub(super) vol_a: Vec<f64>,
    pub(super) vol_b: Vec<f64>,
    pub(super) vol_t: Vec<f64>,
    /// The basis over the unknowns (free displacements, then pressures), with what it takes
    /// to set a state on the whole mesh from its coordinates ([`ReducedModel::solution`]):
    /// each nodal unknown's free index, the free count, the supports and the form.
    pub(super) basis: Vec<Vec<f64>>,
    pub(super) dof_map: Vec<Option<usize>>,
    pub(super) free: usize,
    pub(super) supports: Supports,
    pub(super) formulation: Formulation,
    /// What it is and what it cost.
    pub report: ReducedReport,
}

/// The reduced model's answer at one load.
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedState {
    /// The reduced unknowns.
    pub q: Vec<f64>,
    /// Footprint volumes, m^3.
    pub volumes_m3: Vec<f64>,
    /// dV/dz, row-major n x n, m^3/Pa.
    pub jacobian_m3_pa: Vec<f64>,
    /// dq/dz, row-major m x n, 1/Pa (the reduced coordinates' response to the loads).
    pub dq_dz: Vec<f64>,
    /// Newton iterations taken.
    pub iterations: usize,
}

impl std::fmt::Debug for ReducedModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReducedModel")
            .field("report", &self.report)
            .finish()
    }
}
