//! What a reduction of the tissue to its footprints takes ([`ReductionOptions`], the
//! [`Formulation`]) and gives ([`TissueCompliance`], with its [`SolveStats`]).

use crate::assembly::ordering::Ordering;
use crate::material::Material;
use faer::Par;
use faer::sparse::SparseColMat;
use serde::{Deserialize, Serialize};

/// Poisson's ratio from which `compliance` uses the mixed form by default: soft tissue (0.45 to
/// 0.49) always gets it. On the six-band phantom at nu = 0.45 the displacement form is 0.6 %
/// off the converged band compliance and 6.7 % off the cross-talk, the mixed form 0.08 % and
/// 1 %, for 25 % more factorisation time.
pub const MIXED_FROM_NU: f64 = 0.4;

/// Sizes and timings of a compliance computation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SolveStats {
    /// Nodes of the mesh.
    pub nodes: usize,
    /// Elements (tetrahedra, or triangles of the axisymmetric model).
    pub elements: usize,
    /// Unknowns before supports (3 per node).
    pub dofs: usize,
    /// Free unknowns.
    pub free_dofs: usize,
    /// Stored nonzeros of K (lower triangle).
    pub nnz_k_lower: usize,
    /// Stored values of the factor L.
    pub factor_values: usize,
    /// Flops of the numeric factorisation, sum over the factor's stored columns of
    /// (entries in the column)^2: CHOLMOD's `Common->fl` on the stored pattern (a supernodal
    /// factor stores the explicit zeros its amalgamation adds, so this is at least CHOLMOD's
    /// count on the exact pattern).
    pub factor_flops: f64,
    /// The ordering.
    pub ordering: Ordering,
    /// The formulation used (never `auto`).
    pub formulation: Formulation,
    /// "supernodal" or "simplicial".
    pub factor_kind: &'static str,
    /// Assembly, s.
    pub assemble_s: f64,
    /// Computing the ordering (METIS), s.
    pub ordering_s: f64,
    /// Symbolic factorisation (with AMD: including the ordering), s.
    pub symbolic_s: f64,
    /// Numeric factorisation, s.
    pub numeric_s: f64,
    /// Solves for all footprints, s.
    pub solve_s: f64,
    /// How the f32 factor did, when the reduction asked for [`Precision::Mixed`] (absent for
    /// the f64 factor).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mixed_precision: Option<MixedPrecisionStats>,
}

/// Which precision the stiffness matrix is factorised in.
///
/// The default is `Mixed`, with the rule of docs/model.md section 5: the f32 factor wherever
/// it gives the f64 answer, which the refinement's (or the Krylov method's) contraction tells
/// at every solve; f64 where it does not (the refinement stalls, the f32 factorisation fails,
/// GMRES does not converge on it: kappa(K) beyond about 1e7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// f64 factor and solves.
    Double,
    /// f32 factor, solves refined to f64 (`assembly::mixed`); an f64 factor if the refinement
    /// stalls.
    #[default]
    Mixed,
}

impl Precision {
    /// Whether this is the default (`resolved.json` then omits it; `mesh.json` says what ran).
    pub fn is_default(&self) -> bool {
        *self == Precision::default()
    }
}

/// What the f32 factor of a [`Precision::Mixed`] reduction did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MixedPrecisionStats {
    /// Refinement steps of the footprints' solve (0 when it stalled).
    pub refinement_steps: usize,
    /// The refinement stalled (K too ill-conditioned for f32) and K was factorised in f64:
    /// then `numeric_s` and `factor_values` are the f64 factor's.
    pub fell_back_to_double: bool,
    /// The f32 numeric factorisation, s.
    pub f32_numeric_s: f64,
    /// Stored values of the f32 factor (4 bytes each).
    pub f32_factor_values: usize,
}

/// The reduced tissue: compliance matrix and unit-load displacement fields.
pub struct TissueCompliance {
    /// C, row-major n x n, m^3/Pa.
    pub c_m3_pa: Vec<f64>,
    /// phi_j: displacement (per nodal component: 3 per node in 3D, (u_r, u_z) axisymmetric;
    /// zeros at supports) under unit pressure on footprint j, m/Pa.
    pub phi: Vec<Vec<f64>>,
    /// Sizes and timings.
    pub stats: SolveStats,
    /// The stiffness matrix over the free unknowns (lower triangle), if asked for.
    pub matrix: Option<SparseColMat<usize, f64>>,
    /// Mixed formulation: the pressure p = lambda div u at each vertex under unit pressure on
    /// each footprint, Pa/Pa (None for the displacement form).
    pub pressure: Option<Vec<Vec<f64>>>,
}

/// Which finite-element formulation of the tissue.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// Mixed when any region's nu is at least [`MIXED_FROM_NU`], else displacement.
    #[default]
    Auto,
    /// Pure displacement, 10-node tetrahedra (L L^T).
    Displacement,
    /// Taylor-Hood P2-P1 displacement-pressure (L D L^T): no locking near nu = 0.5.
    Mixed,
}

/// Options of a compliance computation.
#[derive(Debug, Clone, Copy)]
pub struct ReductionOptions {
    /// Fill-reducing ordering.
    pub ordering: Ordering,
    /// The formulation.
    pub formulation: Formulation,
    /// Parallelism of the factorisation and solves.
    pub par: Par,
    /// Keep the stiffness matrix in the result (for export).
    pub keep_matrix: bool,
    /// The factor's precision.
    pub precision: Precision,
}

impl Default for ReductionOptions {
    fn default() -> Self {
        ReductionOptions {
            ordering: Ordering::Metis,
            formulation: Formulation::Auto,
            par: Par::rayon(0),
            keep_matrix: false,
            precision: Precision::default(),
        }
    }
}

impl Formulation {
    /// Whether this choice means the mixed form for these materials.
    pub fn is_mixed(self, materials: &[Material]) -> bool {
        match self {
            Formulation::Mixed => true,
            Formulation::Displacement => false,
            Formulation::Auto => materials.iter().any(|m| m.poisson_ratio >= MIXED_FROM_NU),
        }
    }
}
