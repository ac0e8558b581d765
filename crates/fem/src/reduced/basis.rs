//! Stage 1, the basis: the linear responses to a unit pressure on each footprint and their
//! static derivatives, orthonormalised.

use super::linalg::axpy;
use crate::assembly::Precision;
use crate::assembly::mixed::DoubleAnswers;
use crate::assembly::system::assemble_system;
use crate::error::FemError;
use crate::finite_strain::domain::Domain;
use crate::finite_strain::newton::Discrete;
use crate::finite_strain::newton::LoadError;
use crate::finite_strain::newton::TangentSystem;
use crate::finite_strain::newton::problem_fill;
use faer::Mat;
use faer::Par;
use rayon::prelude::*;

/// The orthonormal basis Phi over the unknowns (free displacements, then pressures), column
/// j at `phi[j * len..]`, and the raw responses it was made from.
pub(super) struct Basis {
    pub(super) phi: Vec<Vec<f64>>,
    pub(super) m: usize,
    /// The first `u_modes` columns move the tissue; the rest (the mixed form's) are pressures.
    pub(super) u_modes: usize,
    /// psi_k, over the unknowns.
    pub(super) psi: Vec<Vec<f64>>,
    /// theta_ij for i <= j, in the order (0,0), (0,1), .., (1,1), ..
    pub(super) theta: Vec<Vec<f64>>,
    /// The inner product's weight on each unknown.
    pub(super) weights: Vec<f64>,
}

impl Basis {
    pub(super) fn new<M: Domain + ?Sized>(
        problem: &Discrete<M>,
        precision: Precision,
    ) -> Result<Basis, LoadError> {
        let mesh = problem.tissue.mesh;
        let n = mesh.footprints();
        let rest = vec![0.0; problem.state_len()];
        let system = TangentSystem {
            problem,
            state: &rest,
            loaded: &[],
        };
        let k = assemble_system(&system)?;
        let fill = problem_fill(problem)?;
        let mut answers =
            DoubleAnswers::new(&k, &fill, Par::rayon(0), problem.method(), precision)?;
        let mut solve = |rhs: Vec<Vec<f64>>| -> Result<Vec<Vec<f64>>, FemError> {
            let len = problem.unknowns();
            let mut b = Mat::<f64>::from_fn(len, rhs.len(), |i, j| rhs[j][i]);
            answers.solve_in_place(&mut b)?;
            Ok((0..rhs.len())
                .map(|j| (0..len).map(|i| b[(i, j)]).collect())
                .collect())
        };
        // psi_k: the load -b_k(X) over the free displacements.
        let b = mesh.footprint_vectors();
        let rhs: Vec<Vec<f64>> = (0..n)
            .map(|k| {
                let mut r = vec![0.0; problem.unknowns()];
                for (g, f) in problem.dofs.map.iter().enumerate() {
                    if let Some(f) = f {
                        r[*f] = -b[k][g];
                    }
                }
                r
            })
            .collect();
        let psi = solve(rhs)?;
        let rhs = derivative_loads(problem, &psi)?;
        let theta = solve(rhs)?;
        let weight = problem.mixed.as_ref().map_or(1.0, |m| m.weight);
        let weights: Vec<f64> = (0..problem.unknowns())
            .map(|i| {
                if i < problem.dofs.free {
                    1.0
                } else {
                    1.0 / (weight * weight)
                }
            })
            .collect();
        // In the mixed form the displacements and the pressures take separate modes (the
        // displacement and pressure parts of the same vectors): the reduced system then keeps
        // the saddle point's blocks [[A, B^T], [B, -C]], A and C positive definite, which no
        // choice of modes makes singular; one mode over both can (measured: the reduced Newton
        // met a singular tangent at 33 kPa on a three-band section).
        let free = problem.dofs.free;
        let part = |v: &Vec<f64>, pressures: bool| -> Vec<f64> {
            (v.iter().enumerate())
                .map(|(i, x)| if (i >= free) == pressures { *x } else { 0.0 })
                .collect()
        };
        let displacement: Vec<Vec<f64>> =
            psi.iter().chain(&theta).map(|v| part(v, false)).collect();
        let mut phi = orthonormalise(displacement.iter(), &weights, n);
        let u_modes = phi.len();
        if problem.mixed.is_some() {
            let pressure: Vec<Vec<f64>> = psi.iter().chain(&theta).map(|v| part(v, true)).collect();
            phi.extend(orthonormalise(pressure.iter(), &weights, n));
        }
        let m = phi.len();
        Ok(Basis {
            phi,
            m,
            u_modes,
            psi,
            theta,
            weights,
        })
    }

    /// The basis' own second-order state at loads z, over the unknowns.
    pub(super) fn taylor_state(&self, z: &[f64]) -> Vec<f64> {
        let mut u = vec![0.0; self.psi[0].len()];
        for (k, p) in self.psi.iter().enumerate() {
            axpy(z[k], p, &mut u);
        }
        let n = self.psi.len();
        let mut idx = 0;
        for i in 0..n {
            for j in i..n {
                // 1/2 sum_ij z_i z_j theta_ij, with theta_ij = theta_ji counted twice off the diagonal.
                let c = if i == j { 0.5 } else { 1.0 } * z[i] * z[j];
                axpy(c, &self.theta[idx], &mut u);
                idx += 1;
            }
        }
        u
    }

    /// The coordinates q of a state in the basis (its W-orthogonal projection).
    pub(super) fn coordinates(&self, u: &[f64]) -> Vec<f64> {
        self.phi
            .iter()
            .map(|p| {
                (p.iter().zip(u).zip(&self.weights))
                    .map(|((a, b), w)| a * b * w)
                    .sum()
            })
            .collect()
    }
}

/// `sum_i a_i b_i`, in order (not [`crate::reduced::nnls::dot`]'s four sums: the ECSW columns keep
/// the rounding they had).
/// The state `sum_j q_j phi_j` (free displacements scattered to the nodes, then the
/// pressures): expanding rest by each `q_j phi_j` in turn, in one pass.
pub(super) fn state_of<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    phi: &[Vec<f64>],
    q: &[f64],
) -> Vec<f64> {
    let mut out = vec![0.0; problem.state_len()];
    let combine = |f: usize| {
        let mut v = 0.0;
        for (p, qj) in phi.iter().zip(q) {
            v += qj * p[f];
        }
        v
    };
    for (g, f) in problem.dofs.map.iter().enumerate() {
        if let Some(f) = f {
            out[g] = combine(*f);
        }
    }
    let (base, free) = (problem.nodal_len(), problem.dofs.free);
    for (k, f) in (free..problem.unknowns()).enumerate() {
        out[base + k] = combine(f);
    }
    out
}

/// Modified Gram-Schmidt (twice) in the inner product `sum w_i a_i b_i`. The first `keep`
/// vectors are kept whatever their size; a later one is dropped when less than 1e-8 of it is
/// left after removing the others (the span already holds it).
pub(super) fn orthonormalise<'a>(
    vectors: impl Iterator<Item = &'a Vec<f64>>,
    weights: &[f64],
    keep: usize,
) -> Vec<Vec<f64>> {
    let dot = |a: &[f64], b: &[f64]| -> f64 {
        a.iter()
            .zip(b)
            .zip(weights)
            .map(|((x, y), w)| x * y * w)
            .sum()
    };
    let mut out: Vec<Vec<f64>> = Vec::new();
    for (i, v) in vectors.enumerate() {
        let mut v = v.clone();
        let before = dot(&v, &v).sqrt();
        for _pass in 0..2 {
            for o in &out {
                let c = dot(&v, o);
                axpy(-c, o, &mut v);
            }
        }
        let after = dot(&v, &v).sqrt();
        if after == 0.0 || (i >= keep && after < 1e-8 * before) {
            continue;
        }
        v.iter_mut().for_each(|x| *x /= after);
        out.push(v);
    }
    out
}

/// An element's unknowns and `D2 f_e[psi_i, psi_j]` over them, at `j * n + i`.
pub(super) type ElementDerivatives = (Vec<Option<usize>>, Vec<Vec<f64>>);

/// The right-hand sides of the static derivatives, `-(D2 f_int[psi_i, psi_j] + Db_i psi_j +
/// Db_j psi_i)` for i <= j, over the unknowns.
pub(super) fn derivative_loads<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    psi: &[Vec<f64>],
) -> Result<Vec<Vec<f64>>, LoadError> {
    let mesh = problem.tissue.mesh;
    let n = psi.len();
    let len = problem.unknowns();
    let rest = vec![0.0; problem.state_len()];
    // d2[j][i] = D2 f_int[psi_i, psi_j] = (K(eps psi_j) - K(0)) psi_i / eps + O(eps): one
    // tangent per element and direction, not two, beside the one at rest (measured on the 3D
    // default phantom: central differences were 11.6 s of the basis' 22). A step that moves
    // the skin by 1e-5 of an element leaves 1e-5 of truncation (a strain's worth) and about
    // 1e-11 of rounding; the basis spans the derivatives' directions, which that moves by as
    // little.
    let size = (mesh.volume_m3() / mesh.element_count().max(1) as f64).cbrt();
    let states: Vec<(f64, Vec<f64>)> = psi
        .iter()
        .map(|p| {
            let largest = p[..problem.dofs.free]
                .iter()
                .fold(0.0f64, |a, b| a.max(b.abs()));
            let eps = 1e-5 * size / largest.max(f64::MIN_POSITIVE);
            (eps, problem.expand(p, eps, &rest))
        })
        .collect();
    // Rest, then each direction's state.
    let at: Vec<&[f64]> = std::iter::once(rest.as_slice())
        .chain(states.iter().map(|(_, s)| s.as_slice()))
        .collect();
    let parts: Vec<ElementDerivatives> = (0..mesh.element_count())
        .into_par_iter()
        .map(|e| {
            let idx = problem.element_unknowns(e);
            let d = idx.len();
            // A 1e-5 strain inverts no sound element; one that inverts is reported, not assumed.
            let tangents: Vec<Vec<f64>> = (problem.element_at(e, &at, true).into_iter())
                .map(|response| {
                    response
                        .map(|f| f.tangent)
                        .map_err(|inv| LoadError::Inverted {
                            element: e,
                            point: inv.point,
                            det_f: inv.det_f,
                            attempted: 0.0,
                            converged: 0.0,
                        })
                })
                .collect::<Result<_, _>>()?;
            let (k0, along) = tangents.split_first().expect("rest is among the states");
            let v: Vec<Vec<f64>> = (0..n)
                .map(|i| idx.iter().map(|g| g.map_or(0.0, |g| psi[i][g])).collect())
                .collect();
            // local[j * n + i] = D2 f_e[psi_i, psi_j].
            let mut local = Vec::with_capacity(n * n);
            for ((eps, _), kj) in states.iter().zip(along) {
                for vi in &v {
                    local.push(
                        (0..d)
                            .map(|r| {
                                (0..d)
                                    .map(|c| (kj[r * d + c] - k0[r * d + c]) * vi[c])
                                    .sum::<f64>()
                                    / eps
                            })
                            .collect(),
                    );
                }
            }
            Ok::<_, LoadError>((idx, local))
        })
        .collect::<Result<_, _>>()?;
    let mut d2 = vec![vec![vec![0.0; len]; n]; n];
    for (idx, local) in parts {
        for (ji, li) in local.iter().enumerate() {
            let (j, i) = (ji / n, ji % n);
            for (g, x) in idx.iter().zip(li) {
                if let Some(g) = g {
                    d2[j][i][*g] += x;
                }
            }
        }
    }
    // Db_i psi_j: the load stiffness at rest of footprint i's skin applied to psi_j.
    let mut db = vec![vec![vec![0.0; len]; n]; n];
    for (i, dbi) in db.iter_mut().enumerate() {
        let mut unit = vec![0.0; n];
        unit[i] = 1.0;
        for (piece, _) in mesh.loaded(&unit) {
            let k = mesh.boundary_stiffness(piece, &rest);
            let idx = problem.free_indices(mesh.boundary_nodes(piece));
            let d = idx.len();
            for (j, out) in dbi.iter_mut().enumerate() {
                let v: Vec<f64> = idx.iter().map(|g| g.map_or(0.0, |g| psi[j][g])).collect();
                for r in 0..d {
                    let Some(g) = idx[r] else { continue };
                    out[g] += (0..d).map(|c| k[r * d + c] * v[c]).sum::<f64>();
                }
            }
        }
    }
    let mut rhs = Vec::new();
    for i in 0..n {
        for j in i..n {
            // D2 f_int is symmetric; the mean of the two differences.
            rhs.push(
                (0..len)
                    .map(|g| -(0.5 * (d2[j][i][g] + d2[i][j][g]) + db[i][j][g] + db[j][i][g]))
                    .collect(),
            );
        }
    }
    Ok(rhs)
}
