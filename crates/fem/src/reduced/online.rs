//! Stage 4 and 5, online: the reduced equilibrium under given loads (Newton on the m reduced
//! unknowns), its volumes and Jacobian, the state on the whole mesh, and the stress at a point.

use super::linalg::axpy;
use super::linalg::dense_solve;
use super::linalg::local_basis;
use super::linalg::norm;
use super::linalg::project_symmetric;
use super::linalg::project_vector;
use super::model::EQUILIBRIUM_TOLERANCE;
use super::model::ReducedError;
use super::model::ReducedModel;
use super::model::ReducedState;
use super::model::StressProbe;
use crate::finite_strain::domain::ElementForces;
use crate::finite_strain::newton::Discrete;
use crate::finite_strain::newton::LargeStrainTissue;
use crate::finite_strain::newton::LoadError;
use crate::finite_strain::newton::LoadSolution;
use crate::finite_strain::newton::NodalFields;
use crate::finite_strain::newton::nodal_fields;
use rayon::prelude::*;

impl ReducedModel {
    /// Footprints.
    pub fn footprints(&self) -> usize {
        self.n
    }

    /// The load range's top, Pa.
    pub fn range_pa(&self) -> f64 {
        self.report.range_pa
    }

    /// The loads it answers for: each footprint's in `[0, range_pa]`.
    pub fn load_range(&self) -> cuffsim_dynamics::LoadRange {
        cuffsim_dynamics::LoadRange {
            top_pa: self.report.range_pa,
        }
    }

    /// The reduced coordinates' count m.
    pub fn reduced_size(&self) -> usize {
        self.m
    }

    /// The state on the whole mesh at coordinates q: `Phi q`, nodal displacements (zero where
    /// a support holds them) and the mixed form's pressures.
    pub fn solution(&self, q: &[f64]) -> LoadSolution {
        let mut unknowns = vec![0.0; self.basis.first().map_or(0, Vec::len)];
        for (phi, qj) in self.basis.iter().zip(q) {
            axpy(*qj, phi, &mut unknowns);
        }
        let u_m = (self.dof_map.iter())
            .map(|f| f.map_or(0.0, |f| unknowns[f]))
            .collect();
        LoadSolution {
            u_m,
            pressures_pa: unknowns[self.free..].to_vec(),
            steps: Vec::new(),
            factor_precision: None,
        }
    }

    /// Strain and stress over the whole mesh at coordinates q ([`crate::finite_strain::newton::nodal_fields`]).
    pub fn fields(&self, q: &[f64]) -> Result<NodalFields, LoadError> {
        let tissue = LargeStrainTissue {
            mesh: self.domain.as_ref(),
            materials: self.materials.clone(),
            supports: self.supports,
            formulation: self.formulation,
        };
        nodal_fields(&tissue, &self.solution(q))
    }

    /// A probe of the stress at each reference point of `points` (None: outside the tissue).
    pub fn probes(&self, points: &[[f64; 3]]) -> Result<Vec<Option<StressProbe>>, LoadError> {
        let tissue = LargeStrainTissue {
            mesh: self.domain.as_ref(),
            materials: self.materials.clone(),
            supports: self.supports,
            formulation: self.formulation,
        };
        let problem = Discrete::new(&tissue)?;
        let mesh = self.domain.as_ref();
        Ok(points
            .iter()
            .map(|&p| {
                let at = mesh.locate(p)?;
                let e = at.element;
                let m = self.m;
                let phi = local_basis(&self.basis, &problem.element_unknowns(e));
                let nodal = mesh.components() * mesh.element_nodes(e).len();
                // F is affine in the element's displacements (the hoop stretch u_r / r too), so
                // F(q) = F(0) + sum_j q_j dF/dq_j: each column from F of a unit displacement.
                let mut unit = vec![0.0; nodal];
                let f0 = mesh.point_deformation_gradient(&at, &unit);
                let mut df_dq = vec![0.0; 9 * m];
                for r in 0..nodal {
                    unit[r] = 1.0;
                    let f = mesh.point_deformation_gradient(&at, &unit);
                    unit[r] = 0.0;
                    for (a, (fr, f0)) in f.iter().flatten().zip(f0.iter().flatten()).enumerate() {
                        let g = fr - f0;
                        if g != 0.0 {
                            axpy(g, &phi[r * m..(r + 1) * m], &mut df_dq[a * m..(a + 1) * m]);
                        }
                    }
                }
                let mixed = problem.mixed.as_ref().map(|mx| {
                    let mut dp_dq = vec![0.0; m];
                    for (c, w) in at
                        .corner_weights
                        .iter()
                        .take(mx.pressures.corners)
                        .enumerate()
                    {
                        axpy(*w, &phi[(nodal + c) * m..(nodal + c + 1) * m], &mut dp_dq);
                    }
                    (dp_dq, mx.lambda_pa[mesh.region(e)])
                });
                Some(StressProbe {
                    at,
                    region: mesh.region(e),
                    f0,
                    df_dq,
                    mixed,
                })
            })
            .collect())
    }

    /// The Cauchy stress (Voigt xx, yy, zz, yz, xz, xy, Pa) at `probe`'s point in the state at
    /// reduced coordinates q: the same value as [`crate::finite_strain::newton::stress_at`] on
    /// [`ReducedModel::solution`]`(q)`, from the element's rows alone.
    pub fn stress_at(&self, probe: &StressProbe, q: &[f64]) -> Result<[f64; 6], ReducedError> {
        let m = self.m;
        let dot = |row: &[f64]| row.iter().zip(q).map(|(a, b)| a * b).sum::<f64>();
        let f = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let a = 3 * i + j;
                probe.f0[i][j] + dot(&probe.df_dq[a * m..(a + 1) * m])
            })
        });
        let mixed = (probe.mixed.as_ref()).map(|(dp_dq, lambda)| (dot(dp_dq), *lambda));
        let material = self.materials[probe.region].as_ref();
        crate::finite_strain::newton::cauchy_turned(&f, mixed, material, probe.at.angle_rad)
            .map_err(|det_f| {
                ReducedError::NotConverged(format!(
                    "element {} inverts at a stress probe (det F {det_f:.3e})",
                    probe.at.element
                ))
            })
    }

    /// The samples' projected force and (if asked) tangent at q, with the exact linear part.
    pub(super) fn internal(
        &self,
        q: &[f64],
        with_tangent: bool,
    ) -> Result<(Vec<f64>, Vec<f64>), String> {
        let m = self.m;
        let mut state = vec![0.0; self.nodal_len];
        let locals: Vec<Vec<f64>> = self
            .samples
            .iter()
            .map(|s| {
                let d = s.phi.len() / m;
                (0..d)
                    .map(|r| (0..m).map(|j| s.phi[r * m + j] * q[j]).sum())
                    .collect()
            })
            .collect();
        for (s, local) in self.samples.iter().zip(&locals) {
            for (row, v) in s.nodal_rows.iter().zip(local) {
                state[*row] = *v;
            }
        }
        let parts: Vec<(Vec<f64>, Vec<f64>)> = (self.samples.par_iter().zip(&locals))
            .map(|(s, local)| {
                let material = self.materials[self.domain.region(s.element)].as_ref();
                let nodal = s.nodal_rows.len();
                let mixed = s.corners.map(|(_, lambda)| (&local[nodal..], lambda));
                let ElementForces {
                    residual: f,
                    tangent: k,
                } = self
                    .domain
                    .element_response(s.element, &state, mixed, material, with_tangent)
                    .map_err(|inv| {
                        format!(
                            "sampled element {} inverts (det F {:.3e})",
                            s.element, inv.det_f
                        )
                    })?;
                let d = f.len();
                let mut fr = vec![0.0; m];
                project_vector(&s.phi, &f, m, s.weight, &mut fr);
                let mut kr = vec![0.0; if with_tangent { m * m } else { 0 }];
                if with_tangent {
                    project_symmetric(&s.phi, &k, d, m, s.weight, &mut kr);
                }
                Ok((fr, kr))
            })
            .collect::<Result<_, String>>()?;
        let mut f = vec![0.0; m];
        for i in 0..m {
            f[i] = (0..m).map(|j| self.linear[i * m + j] * q[j]).sum();
        }
        let mut k = if with_tangent {
            self.linear.clone()
        } else {
            Vec::new()
        };
        for (fr, kr) in parts {
            axpy(1.0, &fr, &mut f);
            axpy(1.0, &kr, &mut k);
        }
        Ok((f, k))
    }

    /// The projected load of footprint k at q, `c_k + D_k q + 1/2 E_k[q, q]`, and its
    /// derivative `D_k + E_k[q]` (m x m).
    pub(super) fn load(&self, k: usize, q: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let m = self.m;
        let c = &self.load_c[k * m..(k + 1) * m];
        let d = &self.load_d[k * m * m..(k + 1) * m * m];
        let e = &self.load_e[k * m * m * m..(k + 1) * m * m * m];
        let mut derivative = d.to_vec();
        for il in 0..m * m {
            derivative[il] += (0..m).map(|j| e[il * m + j] * q[j]).sum::<f64>();
        }
        let value = (0..m)
            .map(|i| {
                c[i] + (0..m)
                    .map(|l| 0.5 * (d[i * m + l] + derivative[i * m + l]) * q[l])
                    .sum::<f64>()
            })
            .collect();
        (value, derivative)
    }

    /// Footprint k's volume at q and its gradient in q.
    pub(super) fn volume(&self, k: usize, q: &[f64]) -> (f64, Vec<f64>) {
        let m = self.m;
        let a = &self.vol_a[k * m..(k + 1) * m];
        let b = &self.vol_b[k * m * m..(k + 1) * m * m];
        let t = &self.vol_t[k * m * m * m..(k + 1) * m * m * m];
        // tq = T[q] (m x m), then the gradient a + B q + 1/2 T[q, q] and the value
        // a.q + 1/2 q.B q + 1/6 T[q, q, q].
        let mut grad = a.to_vec();
        let mut value = 0.0;
        for i in 0..m {
            let mut bq = 0.0;
            let mut tqq = 0.0;
            for l in 0..m {
                bq += b[i * m + l] * q[l];
                let tq: f64 = (0..m).map(|j| t[(i * m + l) * m + j] * q[j]).sum();
                tqq += tq * q[l];
            }
            grad[i] += bq + 0.5 * tqq;
            value += q[i] * (a[i] + 0.5 * bq + tqq / 6.0);
        }
        (value, grad)
    }

    /// The reduced equilibrium under elastic loads `z_pa` (one per footprint), by Newton from
    /// `start` (a previous answer's q, or rest): the volumes and dV/dz there. Where Newton fails
    /// from rest, the load is carried in 2, 4, .. 32 equal steps.
    pub fn equilibrium(
        &self,
        z_pa: &[f64],
        start: Option<&[f64]>,
    ) -> Result<ReducedState, ReducedError> {
        self.equilibrium_within(z_pa, start, EQUILIBRIUM_TOLERANCE)
    }

    /// [`ReducedModel::equilibrium`] to a relative residual of `tolerance`.
    pub(super) fn equilibrium_within(
        &self,
        z_pa: &[f64],
        start: Option<&[f64]>,
        tolerance: f64,
    ) -> Result<ReducedState, ReducedError> {
        let first = self.newton(z_pa, start, tolerance);
        if start.is_some() || !matches!(first, Err(ReducedError::NotConverged(_))) {
            return first;
        }
        let mut error = first;
        for steps in [2usize, 4, 8, 16, 32] {
            let mut q: Option<Vec<f64>> = None;
            let mut reached = None;
            for s in 1..=steps {
                let f = s as f64 / steps as f64;
                let part: Vec<f64> = z_pa.iter().map(|z| z * f).collect();
                match self.newton(&part, q.as_deref(), tolerance) {
                    Ok(state) => {
                        q = Some(state.q.clone());
                        reached = Some(state);
                    }
                    Err(e) => {
                        reached = None;
                        error = Err(e);
                        break;
                    }
                }
            }
            if let Some(state) = reached {
                return Ok(state);
            }
        }
        error
    }

    /// [`ReducedModel::equilibrium`]'s Newton iteration, from `start` or rest.
    pub(super) fn newton(
        &self,
        z_pa: &[f64],
        start: Option<&[f64]>,
        tolerance: f64,
    ) -> Result<ReducedState, ReducedError> {
        let (m, n) = (self.m, self.n);
        let range = self.report.range_pa;
        for (k, &z) in z_pa.iter().enumerate() {
            if !self.load_range().contains(z) {
                return Err(ReducedError::OutOfRange {
                    footprint: k + 1,
                    load_pa: z,
                    range_pa: range,
                });
            }
        }
        let mut q = start.map_or_else(|| vec![0.0; m], |s| s.to_vec());
        // The residual's scale: the load at rest.
        let mut at_rest = vec![0.0; m];
        for k in 0..n {
            axpy(z_pa[k], &self.load_c[k * m..(k + 1) * m], &mut at_rest);
        }
        let scale = norm(&at_rest).max(f64::MIN_POSITIVE);
        // The internal force (and tangent) `r`, `t` at q with the loads added.
        let with_loads = |q: &[f64], mut r: Vec<f64>, mut t: Vec<f64>, with_tangent: bool| {
            let mut loads = Vec::with_capacity(n);
            for k in 0..n {
                let (l, dl) = self.load(k, q);
                axpy(z_pa[k], &l, &mut r);
                if with_tangent {
                    axpy(z_pa[k], &dl, &mut t);
                }
                loads.push(l);
            }
            (r, t, loads)
        };
        let residual = |q: &[f64], with_tangent: bool| -> Result<Evaluated, String> {
            let (r, t) = self.internal(q, with_tangent)?;
            Ok(with_loads(q, r, t, with_tangent))
        };
        let (mut r, mut t, mut loads) = match start {
            Some(_) => residual(&q, true).map_err(ReducedError::NotConverged)?,
            // At rest the internal force is zero and its tangent Phi^T K0 Phi: the loads alone.
            None => with_loads(&q, vec![0.0; m], self.tangent_at_rest.clone(), true),
        };
        let mut iterations = 0;
        while norm(&r) > tolerance * scale {
            if iterations == 40 {
                return Err(ReducedError::NotConverged(format!(
                    "relative residual {:.2e} after 40 iterations",
                    norm(&r) / scale
                )));
            }
            let mut dq: Vec<f64> = r.iter().map(|x| -x).collect();
            dense_solve(&t, m, &mut dq, 1).map_err(ReducedError::NotConverged)?;
            let mut alpha = 1.0;
            let mut accepted = None;
            for attempt in 0..10 {
                let trial: Vec<f64> = q.iter().zip(&dq).map(|(a, b)| a + alpha * b).collect();
                // The full step is nearly always taken: it is evaluated with the tangent the
                // next iteration needs (one evaluation of the samples, not two; the force is
                // the same either way), a shortened one without.
                let full = attempt == 0;
                if let Ok(evaluated) = residual(&trial, full)
                    && norm(&evaluated.0) < norm(&r)
                {
                    accepted = Some((trial, full.then_some(evaluated)));
                    break;
                }
                alpha *= 0.5;
            }
            let Some((trial, evaluated)) = accepted else {
                // No step lowers the residual: rounding, once it is this small, relative to
                // the load or, at a load near zero (a bladder lifting off), to the range's:
                // the deformation gradient's rounding is absolute, so a strain of 1e-8 holds
                // only 1e-7 of itself (measured: 3.3e-7 at 3.5e-4 Pa on a 20 kPa range).
                let range_load = (0..n)
                    .map(|k| range * norm(&self.load_c[k * m..(k + 1) * m]))
                    .fold(0.0, f64::max);
                if norm(&r) <= 1e-8 * scale || norm(&r) <= 1e-12 * range_load {
                    break;
                }
                return Err(ReducedError::NotConverged(format!(
                    "the line search found no descent at relative residual {:.2e}",
                    norm(&r) / scale
                )));
            };
            q = trial;
            (r, t, loads) = match evaluated {
                Some(evaluated) => evaluated,
                None => residual(&q, true).map_err(ReducedError::NotConverged)?,
            };
            iterations += 1;
        }
        // dV/dz = G^T dq/dz, with T dq/dz_k = -L_k.
        let mut dqdz: Vec<f64> = (0..m)
            .flat_map(|i| (0..n).map(move |k| (i, k)))
            .map(|(i, k)| -loads[k][i])
            .collect();
        dense_solve(&t, m, &mut dqdz, n).map_err(ReducedError::NotConverged)?;
        let mut volumes_m3 = vec![0.0; n];
        let mut jacobian_m3_pa = vec![0.0; n * n];
        for k in 0..n {
            let (v, g) = self.volume(k, &q);
            volumes_m3[k] = v;
            for j in 0..n {
                jacobian_m3_pa[k * n + j] = (0..m).map(|i| g[i] * dqdz[i * n + j]).sum();
            }
        }
        Ok(ReducedState {
            q,
            volumes_m3,
            jacobian_m3_pa,
            dq_dz: dqdz,
            iterations,
        })
    }
}

/// The reduced residual, its tangent (if asked) and the projected loads L_k at a state.
pub(super) type Evaluated = (Vec<f64>, Vec<f64>, Vec<Vec<f64>>);
