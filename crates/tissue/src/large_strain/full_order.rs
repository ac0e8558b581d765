//! The full-order large-strain tissue (the reference of the reduced model): every
//! footprint volume the integrator asks for is a static equilibrium of the whole mesh, solved
//! by Newton's method on every displacement (and, in the mixed form, pressure) unknown.
//!
//! It is a [`TissueResponse`], so the bladders' gas, valves, schedule, events and the
//! integrator are the reduced path's own, step for step: a cycle on it against the same cycle
//! on the reduced model ([`super::cycle::run`]) measures the reduction's error alone.
//! The large-strain tissue is elastic (no retardation), so its displacement is algebraic in
//! the contact pressures: Newton on the gas states outside and on the displacements inside
//! (each evaluation converged) solve the same discrete equations as one Newton on both.
//!
//! Each solve starts from the last converged state (the integrator asks at nearby loads), by
//! load steps from its loads to the new ones ([`cuffsim_fem::finite_strain::newton::solve_between`]), or from
//! rest where the new loads are nearer to none; below [`LINEAR_BELOW_PA`] the tissue is its
//! tangent at rest. The
//! Jacobian dV/dz is central differences of 2n more solves from the state at z (at rest it is
//! then symmetric to O(h^2), as the integrator checks): its Newton needs it only to converge
//! (its chord iteration keeps it while it contracts), not for the answer.

use cuffsim_dynamics::TissueResponse;
use cuffsim_fem::Formulation;
use cuffsim_fem::assembly::Supports;
use cuffsim_fem::finite_strain::domain::Domain;
use cuffsim_fem::finite_strain::hyperelastic::HyperelasticMaterial;
use cuffsim_fem::finite_strain::newton::{
    LargeStrainTissue, LoadSolution, NewtonSettings, solve_between,
};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// The relative load step of the difference Jacobian, of the largest load (at least
/// [`JACOBIAN_STEP_FLOOR_PA`]): the solves converge to 1e-10, so the central differences carry
/// about 1e-6 of noise and 1e-8 of curvature.
pub const JACOBIAN_STEP: f64 = 1e-4;

/// The smallest load step of the difference Jacobian, Pa.
pub const JACOBIAN_STEP_FLOOR_PA: f64 = 1.0;

/// Loads below this (every footprint, Pa) take the tangent at rest, `dV = C0 z`: Newton's test
/// is relative to the load, and at strains of 1e-9 ln J carries 1e-7 of rounding, so it could
/// not converge there. The quadratic term left out is z / E of a volume that is itself z C0:
/// at 1 Pa on 50 kPa tissue, 4e-10 of the volumes at 50 kPa.
pub const LINEAR_BELOW_PA: f64 = 1.0;

/// What a cycle on the full-order tissue cost.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct FullOrderStats {
    /// Static solves for volumes.
    pub volume_solves: usize,
    /// Static solves for the difference Jacobians (2n per Jacobian).
    pub jacobian_solves: usize,
    /// Newton iterations over all solves.
    pub newton_iterations: usize,
    /// Unknowns of one solve (displacements and pressures).
    pub unknowns: usize,
}

/// The last converged state: the solution and its loads, Pa.
struct Last {
    solution: LoadSolution,
    loads_pa: Vec<f64>,
}

/// The large-strain tissue of a mesh, solved in full at every evaluation.
pub struct FullOrderTissue<M: Domain + Send + Sync + ?Sized> {
    mesh: Arc<M>,
    materials: Vec<Arc<dyn HyperelasticMaterial>>,
    supports: Supports,
    formulation: Formulation,
    newton: NewtonSettings,
    retardation_s: Vec<f64>,
    last: Mutex<Option<Last>>,
    /// C0, the Jacobian at rest (row-major), once asked for.
    at_rest: Mutex<Option<Vec<f64>>>,
    /// The first solve that failed, as its error says it (the integrator sees NaN volumes).
    failure: Mutex<Option<String>>,
    volume_solves: AtomicUsize,
    jacobian_solves: AtomicUsize,
    newton_iterations: AtomicUsize,
}

impl<M: Domain + Send + Sync + ?Sized> FullOrderTissue<M> {
    /// The tissue of `mesh` with one law per region, held by `supports`.
    pub fn new(
        mesh: Arc<M>,
        materials: Vec<Arc<dyn HyperelasticMaterial>>,
        supports: Supports,
        formulation: Formulation,
    ) -> Self {
        let n = mesh.footprints();
        FullOrderTissue {
            mesh,
            materials,
            supports,
            formulation,
            newton: NewtonSettings::default(),
            retardation_s: vec![0.0; n],
            last: Mutex::new(None),
            at_rest: Mutex::new(None),
            failure: Mutex::new(None),
            volume_solves: AtomicUsize::new(0),
            jacobian_solves: AtomicUsize::new(0),
            newton_iterations: AtomicUsize::new(0),
        }
    }

    /// The same tissue with its tangents factorised in `precision` (f64 by default).
    pub fn with_precision(mut self, precision: cuffsim_fem::Precision) -> Self {
        self.newton.precision = precision;
        self
    }

    /// The cost so far.
    pub fn stats(&self) -> FullOrderStats {
        let unknowns = (self.last.lock().expect("not poisoned").as_ref())
            .map_or(0, |l| l.solution.u_m.len() + l.solution.pressures_pa.len());
        FullOrderStats {
            volume_solves: self.volume_solves.load(Ordering::Relaxed),
            jacobian_solves: self.jacobian_solves.load(Ordering::Relaxed),
            newton_iterations: self.newton_iterations.load(Ordering::Relaxed),
            unknowns,
        }
    }

    /// The first solve that failed, if one did: why the integrator saw no volumes.
    pub fn failure(&self) -> Option<String> {
        self.failure.lock().expect("not poisoned").clone()
    }

    /// The equilibrium under `loads_pa` from `start`, its footprint volumes; None (and the
    /// failure noted) when it cannot be carried.
    fn solve(&self, start: Option<&Last>, loads_pa: &[f64]) -> Option<Last> {
        let tissue = LargeStrainTissue {
            mesh: &*self.mesh,
            materials: self.materials.clone(),
            supports: self.supports,
            formulation: self.formulation,
        };
        let from = start.map(|l| (&l.solution, l.loads_pa.as_slice()));
        match solve_between(&tissue, from, loads_pa, &self.newton, &mut |_| {}) {
            Ok(solution) => {
                let iterations: usize = (solution.steps.iter())
                    .map(|s| s.residuals.len().saturating_sub(1))
                    .sum();
                self.newton_iterations
                    .fetch_add(iterations, Ordering::Relaxed);
                Some(Last {
                    solution,
                    loads_pa: loads_pa.to_vec(),
                })
            }
            Err(e) => {
                let mut failure = self.failure.lock().expect("not poisoned");
                failure.get_or_insert_with(|| {
                    let kpa: Vec<String> = loads_pa
                        .iter()
                        .map(|p| format!("{:.2}", p * 1e-3))
                        .collect();
                    format!("the full-order tissue under [{}] kPa: {e}", kpa.join(", "))
                });
                None
            }
        }
    }

    /// The Jacobian dV/dz at `z` by central differences of solves from `start`.
    fn differences(&self, start: Option<&Last>, z: &[f64]) -> Option<Vec<f64>> {
        let n = z.len();
        let largest = z.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let h = (JACOBIAN_STEP * largest).max(JACOBIAN_STEP_FLOOR_PA);
        let mut jac = vec![0.0; n * n];
        for j in 0..n {
            let mut side = [vec![0.0; n], vec![0.0; n]];
            for (v, sign) in side.iter_mut().zip([1.0, -1.0]) {
                let mut zj = z.to_vec();
                zj[j] += sign * h;
                self.jacobian_solves.fetch_add(1, Ordering::Relaxed);
                *v = volumes(&self.solve(nearer(start, &zj), &zj)?);
            }
            for i in 0..n {
                jac[i * n + j] = (side[0][i] - side[1][i]) / (2.0 * h);
            }
        }
        Some(jac)
    }

    /// C0, the Jacobian at rest.
    fn rest_jacobian(&self) -> Option<Vec<f64>> {
        let mut at_rest = self.at_rest.lock().expect("not poisoned");
        if at_rest.is_none() {
            *at_rest = Some(self.differences(None, &vec![0.0; self.footprints()])?);
        }
        at_rest.clone()
    }

    /// The state at `z`, solved from the last one (which it then is); below
    /// [`LINEAR_BELOW_PA`], `C0 z`.
    fn at(&self, z: &[f64]) -> Option<Vec<f64>> {
        if z.iter().all(|x| x.abs() < LINEAR_BELOW_PA) {
            let c0 = self.rest_jacobian()?;
            let n = z.len();
            return Some(
                (0..n)
                    .map(|i| (0..n).map(|j| c0[i * n + j] * z[j]).sum())
                    .collect(),
            );
        }
        let mut last = self.last.lock().expect("not poisoned");
        if let Some(l) = last.as_ref()
            && l.loads_pa == z
        {
            return Some(volumes(l));
        }
        self.volume_solves.fetch_add(1, Ordering::Relaxed);
        let new = self.solve(nearer(last.as_ref(), z), z)?;
        let v = volumes(&new);
        *last = Some(new);
        Some(v)
    }
}

/// The start of a solve for `z`: the last state, or rest where `z` is nearer to no load (a
/// bladder deflating to a few pascals: Newton's test is relative to the load, and from a state
/// deformed by kilopascals it would have to cancel their forces to 1e-10 of a few pascals).
fn nearer<'a>(last: Option<&'a Last>, z: &[f64]) -> Option<&'a Last> {
    let norm = |x: &mut dyn Iterator<Item = f64>| x.fold(0.0f64, |m, v| m.max(v.abs()));
    last.filter(|l| {
        let from_last = norm(&mut z.iter().zip(&l.loads_pa).map(|(a, b)| a - b));
        from_last < norm(&mut z.iter().copied())
    })
}

fn volumes(l: &Last) -> Vec<f64> {
    (l.solution.steps.last()).map_or_else(|| vec![0.0; l.loads_pa.len()], |s| s.volumes_m3.clone())
}

impl<M: Domain + Send + Sync + ?Sized> TissueResponse for FullOrderTissue<M> {
    fn footprints(&self) -> usize {
        self.retardation_s.len()
    }
    /// Elastic: no retardation.
    fn retardation_s(&self) -> &[f64] {
        &self.retardation_s
    }
    fn volumes(&self, z: &[f64], dv: &mut [f64]) {
        match self.at(z) {
            Some(v) => dv.copy_from_slice(&v),
            None => dv.fill(f64::NAN),
        }
    }
    fn jacobian(&self, z: &[f64], jac: &mut [f64]) {
        let found = if z.iter().all(|x| x.abs() < LINEAR_BELOW_PA) {
            self.rest_jacobian()
        } else if self.at(z).is_some() {
            let last = self.last.lock().expect("not poisoned");
            self.differences(last.as_ref(), z)
        } else {
            None
        };
        match found {
            Some(j) => jac.copy_from_slice(&j),
            None => jac.fill(f64::NAN),
        }
    }
    fn is_linear(&self) -> bool {
        false
    }
    /// Each Jacobian is 2n full solves.
    fn reuse_jacobian(&self) -> bool {
        true
    }
}
