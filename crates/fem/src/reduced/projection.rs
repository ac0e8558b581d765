//! Stage 2, the Galerkin projection of what is exact: the follower loads (quadratic in q) and
//! the footprint volumes (cubic in q).

use super::linalg::axpy;
use super::linalg::local_basis;
use super::linalg::project_matrix;
use super::linalg::project_vector;
use crate::finite_strain::domain::Domain;
use crate::finite_strain::newton::Discrete;
use rayon::prelude::*;

/// The projected follower loads `Phi^T b_k(Phi q) = c_k + D_k q + 1/2 E_k[q, q]`, exact since
/// `b_k` is quadratic in the coordinates (so `db_k/dx` is linear and
/// `E_k[., ., j] = (D_k(h e_j) - D_k(0)) / h` for any h).
pub(super) fn projected_loads<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    phi: &[Vec<f64>],
    m: usize,
    u_modes: usize,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mesh = problem.tissue.mesh;
    let n = mesh.footprints();
    let rest = vec![0.0; problem.state_len()];
    let h = step_along(problem, phi);
    let states: Vec<Vec<f64>> = (0..u_modes)
        .map(|j| problem.expand(&phi[j], h, &rest))
        .collect();
    let (mut c, mut d, mut e) = (
        vec![0.0; n * m],
        vec![0.0; n * m * m],
        vec![0.0; n * m * m * m],
    );
    for k in 0..n {
        let mut unit = vec![0.0; n];
        unit[k] = 1.0;
        let pieces = mesh.loaded(&unit);
        let parts: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = pieces
            .par_iter()
            .map(|&(piece, _)| {
                let idx = problem.free_indices(mesh.boundary_nodes(piece));
                let p = local_basis(phi, &idx);
                let dl = idx.len();
                let mut ck = vec![0.0; m];
                project_vector(&p, &mesh.boundary_load(piece, &rest), m, 1.0, &mut ck);
                let k0 = mesh.boundary_stiffness(piece, &rest);
                let mut dk = vec![0.0; m * m];
                project_matrix(&p, &k0, dl, m, 1.0, &mut dk);
                let mut ek = vec![0.0; m * m * m];
                // The pressure modes do not move the skin: their E is zero.
                for (j, s) in states.iter().enumerate().take(u_modes) {
                    let kj = mesh.boundary_stiffness(piece, s);
                    let diff: Vec<f64> = kj.iter().zip(&k0).map(|(a, b)| (a - b) / h).collect();
                    let mut dj = vec![0.0; m * m];
                    project_matrix(&p, &diff, dl, m, 1.0, &mut dj);
                    for (il, x) in dj.iter().enumerate() {
                        ek[il * m + j] += x;
                    }
                }
                (ck, dk, ek)
            })
            .collect();
        for (ck, dk, ek) in parts {
            axpy(1.0, &ck, &mut c[k * m..(k + 1) * m]);
            axpy(1.0, &dk, &mut d[k * m * m..(k + 1) * m * m]);
            axpy(1.0, &ek, &mut e[k * m * m * m..(k + 1) * m * m * m]);
        }
    }
    (c, d, e)
}

/// A step along a basis vector that moves the skin by a tenth of an element: the volume and
/// load coefficients are exact polynomials, so any step serves in exact arithmetic, and this
/// one keeps rounding far below the terms it measures.
pub(super) fn step_along<M: Domain + ?Sized>(problem: &Discrete<M>, phi: &[Vec<f64>]) -> f64 {
    let mesh = problem.tissue.mesh;
    let size = (mesh.volume_m3() / mesh.element_count().max(1) as f64).cbrt();
    let largest = phi
        .iter()
        .flat_map(|p| p[..problem.dofs.free].iter())
        .fold(0.0f64, |a, b| a.max(b.abs()));
    0.1 * size / largest.max(f64::MIN_POSITIVE)
}

/// The footprint volumes' cubic in q: from the values at `h (e_a + e_b + e_c)`, `0 <= a <= b
/// <= c <= m` (`e_0 = 0`), by mixed forward differences, which a cubic's are exactly.
pub(super) fn volume_cubic<M: Domain + ?Sized>(
    problem: &Discrete<M>,
    phi: &[Vec<f64>],
    m: usize,
    u_modes: usize,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mesh = problem.tissue.mesh;
    let n = mesh.footprints();
    let h = step_along(problem, phi);
    let mut points = Vec::new();
    // The volumes depend on the displacement modes alone (the pressure modes' coefficients
    // are zero).
    let mu = u_modes;
    for a in 0..=mu {
        for b in a..=mu {
            for c in b..=mu {
                points.push([a, b, c]);
            }
        }
    }
    // The volumes read the displacements of the footprints' nodes alone: only those are
    // set (as `problem.expand` would, in the same order), in one buffer per thread rather
    // than three copies of the whole state per point (4060 points in 3D).
    let c = mesh.components();
    let all = vec![1.0; n];
    let skin: std::collections::BTreeSet<usize> = (mesh.loaded(&all).iter())
        .flat_map(|&(piece, _)| mesh.boundary_nodes(piece).iter().copied())
        .collect();
    let touched: Vec<(usize, usize)> = (skin.iter())
        .flat_map(|&node| {
            (c * node..c * (node + 1)).filter_map(|g| Some((g, problem.dofs.map[g]?)))
        })
        .collect();
    let nodal = problem.nodal_len();
    let values: Vec<Vec<f64>> = points
        .par_iter()
        .map_init(
            || vec![0.0; nodal],
            |u, abc| {
                for &(g, f) in &touched {
                    let mut v = 0.0;
                    for &a in abc.iter().filter(|&&a| a > 0) {
                        v += h * phi[a - 1][f];
                    }
                    u[g] = v;
                }
                mesh.footprint_volumes(u)
            },
        )
        .collect();
    let index: std::collections::HashMap<[usize; 3], usize> =
        points.iter().enumerate().map(|(i, p)| (*p, i)).collect();
    // f(point) for a multiset of 1-based directions (0 = none).
    let f = |mut abc: [usize; 3], k: usize| -> f64 {
        abc.sort_unstable();
        values[index[&abc]][k]
    };
    let (mut va, mut vb, mut vt) = (
        vec![0.0; n * m],
        vec![0.0; n * m * m],
        vec![0.0; n * m * m * m],
    );
    let h3 = h * h * h;
    for k in 0..n {
        let t = &mut vt[k * m * m * m..(k + 1) * m * m * m];
        for a in 1..=mu {
            for b in a..=mu {
                for c in b..=mu {
                    // Delta_a Delta_b Delta_c f(0) over the subsets of {a, b, c}.
                    let mut s = 0.0;
                    for mask in 0..8u32 {
                        let mut pick = [0usize; 3];
                        for (bit, dir) in [a, b, c].into_iter().enumerate() {
                            if mask & (1 << bit) != 0 {
                                pick[bit] = dir;
                            }
                        }
                        let sign = if (3 - mask.count_ones()) % 2 == 0 {
                            1.0
                        } else {
                            -1.0
                        };
                        s += sign * f(pick, k);
                    }
                    let v = s / h3;
                    let (i, j, l) = (a - 1, b - 1, c - 1);
                    for (x, y, z) in [
                        (i, j, l),
                        (i, l, j),
                        (j, i, l),
                        (j, l, i),
                        (l, i, j),
                        (l, j, i),
                    ] {
                        t[(x * m + y) * m + z] = v;
                    }
                }
            }
        }
        let tt = |i: usize, j: usize, l: usize| t[(i * m + j) * m + l];
        let bk = &mut vb[k * m * m..(k + 1) * m * m];
        let f0 = f([0, 0, 0], k);
        for a in 1..=mu {
            for b in a..=mu {
                let second = f([0, a, b], k) - f([0, 0, a], k) - f([0, 0, b], k) + f0;
                let (i, j) = (a - 1, b - 1);
                let v = second / (h * h) - 0.5 * h * (tt(i, i, j) + tt(i, j, j));
                bk[i * m + j] = v;
                bk[j * m + i] = v;
            }
        }
        for a in 1..=mu {
            let i = a - 1;
            va[k * m + i] =
                (f([0, 0, a], k) - f0) / h - 0.5 * h * bk[i * m + i] - h * h / 6.0 * tt(i, i, i);
        }
    }
    (va, vb, vt)
}
