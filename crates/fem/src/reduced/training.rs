//! Stage 2, the hyper-reduction: the training states across the load range, the elements'
//! projected forces at them ([`Columns`]), and the non-negative fit of the element weights.

use super::basis::state_of;
use super::linalg::axpy;
use super::linalg::dot;
use super::linalg::local_basis;
use super::linalg::project_symmetric;
use super::linalg::project_vector;
use super::model::Sample;
use super::nnls::nnls;
use crate::error::FemError;
use crate::finite_strain::domain::Domain;
use crate::finite_strain::domain::ElementForces;
use crate::finite_strain::newton::Discrete;
use crate::finite_strain::newton::LoadError;
use rayon::prelude::*;

/// Training pressures across the range: each footprint alone and all together at the top,
/// then combinations drawn at loads from a quarter of the range to all of it (a fixed
/// sequence: the model is the same every build).
pub(super) fn training_pressures(n: usize, count: usize, range_pa: f64) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            let mut z = vec![0.0; n];
            z[k] = range_pa;
            z
        })
        .collect();
    out.push(vec![range_pa; n]);
    let mut seed: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut uniform = || {
        // SplitMix64.
        seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut x = seed;
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        x ^= x >> 31;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut i = 0;
    while out.len() < count.max(n + 1) {
        let level = 0.25 * (1 + i % 4) as f64;
        out.push((0..n).map(|_| level * range_pa * uniform()).collect());
        i += 1;
    }
    out
}

/// The hyper-reduction's result.
pub(super) struct Fit {
    pub(super) samples: Vec<Sample>,
    pub(super) linear: Vec<f64>,
    pub(super) residual: f64,
}

/// ECSW's columns: each element's projected force remainders `Phi_e^T (f_e(Phi_e q_s) - K0_e
/// Phi_e q_s)` over the training states kept so far (block s of m rows for state s), and the
/// exact linear part `Phi^T K0 Phi`. Built once and extended by later states, so a refit
/// evaluates no element force twice.
pub(super) struct Columns {
    pub(super) m: usize,
    /// The training states kept (none inverts an element of the full mesh).
    pub(super) states: Vec<Vec<f64>>,
    pub(super) per_element: Vec<Vec<f64>>,
    pub(super) linear: Vec<f64>,
}

impl Columns {
    /// The columns over `training`. A state that inverts an element of the full mesh is left
    /// out (a reduced equilibrium is one only in the reduced sense).
    pub(super) fn new<M: Domain + ?Sized>(
        problem: &Discrete<M>,
        phi: &[Vec<f64>],
        training: &[Vec<f64>],
    ) -> Result<Columns, LoadError> {
        let m = phi.len();
        let mut columns = Columns {
            m,
            states: Vec::new(),
            per_element: vec![Vec::new(); problem.tissue.mesh.element_count()],
            linear: vec![0.0; m * m],
        };
        let linear = columns.extend(problem, phi, training, true);
        columns.linear = linear;
        if columns.states.is_empty() {
            return Err(FemError::Solver(
                "every training state of the reduced model inverts an element; lower its range"
                    .into(),
            )
            .into());
        }
        Ok(columns)
    }

    /// Append the rows of `training`'s states that invert no element; with `linear`, also
    /// return the exact linear part (else zeros).
    pub(super) fn extend<M: Domain + ?Sized>(
        &mut self,
        problem: &Discrete<M>,
        phi: &[Vec<f64>],
        training: &[Vec<f64>],
        linear: bool,
    ) -> Vec<f64> {
        let m = self.m;
        let rest = vec![0.0; problem.state_len()];
        let states: Vec<Vec<f64>> = training.iter().map(|q| state_of(problem, phi, q)).collect();
        let state_refs: Vec<&[f64]> = states.iter().map(|s| s.as_slice()).collect();
        let rows = training.len() * m;
        // Column e over the new states (NaN where it inverts), and its linear part.
        let new: Vec<(Vec<f64>, Vec<f64>)> = (0..self.per_element.len())
            .into_par_iter()
            .map(|e| {
                let idx = problem.element_unknowns(e);
                let p = local_basis(phi, &idx);
                let d = idx.len();
                let k0 = (problem.element(e, &rest, true))
                    .unwrap_or_else(|_| unreachable!("no element inverts at rest"))
                    .tangent;
                let mut lin = vec![0.0; if linear { m * m } else { 0 }];
                if linear {
                    project_symmetric(&p, &k0, d, m, 1.0, &mut lin);
                }
                let mut col = vec![0.0; rows];
                let responses = problem.element_at(e, &state_refs, false);
                for (s, (q, response)) in training.iter().zip(responses).enumerate() {
                    let Ok(ElementForces { residual: f, .. }) = response else {
                        col[s * m] = f64::NAN;
                        continue;
                    };
                    // f - K0 u_e, with u_e = P q.
                    let ue: Vec<f64> = p.chunks_exact(m).map(|row| dot(row, q)).collect();
                    let rem: Vec<f64> = (k0.chunks_exact(d).zip(&f))
                        .map(|(row, fr)| fr - dot(row, &ue))
                        .collect();
                    project_vector(&p, &rem, m, 1.0, &mut col[s * m..(s + 1) * m]);
                }
                (col, lin)
            })
            .collect();
        let kept: Vec<usize> = (0..training.len())
            .filter(|&s| new.iter().all(|(c, _)| !c[s * m].is_nan()))
            .collect();
        let mut sum = vec![0.0; if linear { m * m } else { 0 }];
        for ((col, lin), out) in new.iter().zip(&mut self.per_element) {
            for &s in &kept {
                out.extend_from_slice(&col[s * m..(s + 1) * m]);
            }
            axpy(1.0, lin, &mut sum);
        }
        self.states
            .extend(kept.iter().map(|&s| training[s].clone()));
        sum
    }
}

/// ECSW's fit of element weights to the columns: each state's block scaled by its sum's size,
/// fitted by non-negative least squares to their sum, from the elements `start` ([`nnls`]).
pub(super) fn hyper_reduce<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    phi: &[Vec<f64>],
    columns: &Columns,
    tolerance: f64,
    start: &[usize],
) -> Fit {
    let mesh = problem.tissue.mesh;
    let m = columns.m;
    let rest = vec![0.0; problem.state_len()];
    let rows = columns.states.len() * m;
    let mut target = vec![0.0; rows];
    for col in &columns.per_element {
        axpy(1.0, col, &mut target);
    }
    let mut linear = columns.linear.clone();
    // Each state counts alike: scale its block by its target's size.
    let scales: Vec<f64> = (0..columns.states.len())
        .map(|s| {
            let b = &target[s * m..(s + 1) * m];
            let norm = b.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm > 0.0 { 1.0 / norm } else { 0.0 }
        })
        .collect();
    let scaled = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .enumerate()
            .map(|(r, x)| x * scales[r / m])
            .collect()
    };
    let g: Vec<Vec<f64>> = columns.per_element.iter().map(|c| scaled(c)).collect();
    let b = scaled(&target);
    let (weights, residual) = nnls(&g, &b, tolerance, start);
    let mut samples = Vec::new();
    for (e, w) in weights {
        let idx = problem.element_unknowns(e);
        let p = local_basis(phi, &idx);
        // The samples carry the whole element force; take their linear part back out.
        let k0 = (problem.element(e, &rest, true))
            .unwrap_or_else(|_| unreachable!("no element inverts at rest"))
            .tangent;
        project_symmetric(&p, &k0, idx.len(), m, -w, &mut linear);
        let c = mesh.components();
        let nodal_rows = mesh
            .element_nodes(e)
            .iter()
            .flat_map(|&node| (0..c).map(move |i| c * node + i))
            .collect();
        let corners = problem
            .mixed
            .as_ref()
            .map(|mx| (mx.pressures.corners, mx.lambda_pa[mesh.region(e)]));
        samples.push(Sample {
            element: e,
            weight: w,
            nodal_rows,
            corners,
            phi: p,
        });
    }
    Fit {
        samples,
        linear,
        residual,
    }
}
