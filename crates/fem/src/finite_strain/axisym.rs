//! Total-Lagrangian finite strain on the axisymmetric 6-node triangle, and the follower
//! pressure on its 3-node skin edges ([`crate::small_strain::axisym`] is the small-strain case).
//!
//! A torsion-free axisymmetric motion maps (R, Z) to (R + u_r, Z + u_z); in the frame
//! (r, z, theta) its deformation gradient is
//!
//! ```text
//!     | 1 + du_r/dR   du_r/dZ       0           |
//! F = | du_z/dR       1 + du_z/dZ   0           |
//!     | 0             0             1 + u_r / R |
//! ```
//!
//! so the laws of [`crate::finite_strain::hyperelastic`] apply unchanged. Each nodal unknown moves a few
//! entries of F (`dF/du_(a r)`: g_aR at rr, g_aZ at rz, N_a / R at theta-theta;
//! `dF/du_(a z)`: g_aR at zr, g_aZ at zz); the force is `f = int P : dF/du dV` and the tangent
//! `int dF/du : A : dF/du dV`, with `dV = 2 pi R dA` (the full revolution, as the linear
//! element's). The rule is the linear element's (`tri_collapsed(4)`), so at rest the tangent
//! is [`crate::small_strain::axisym::stiffness`] and, in the mixed form, the linear Taylor-Hood element.
//!
//! A pressure p on a skin edge that follows the skin does the work -p dV: its nodal load is
//! `-p b(x)`, `b_a(x) = int N_a (dz/ds, -dr/ds) 2 pi r ds` on the deformed edge (the linear
//! [`crate::small_strain::axisym::footprint_vectors`] at x = X + u), and its load stiffness `-p db/dx`
//! ([`edge_normal_stiffness`]).

use crate::axisym_geometry::{edge_point, geometry_at};
use crate::finite_strain::hyperelastic::{HyperelasticMaterial, Mat3};
use crate::finite_strain::tet::{Inversion, mixed_point};
use crate::quadrature::{gauss_legendre_01, tri_collapsed};
use std::f64::consts::PI;

/// An element's response: energy, the residual over its unknowns (12 displacements (u_r, u_z)
/// per node, then in the mixed form its 3 corner pressures) and, if asked, the tangent.
#[derive(Debug, Clone, PartialEq)]
pub struct TriResponse {
    /// Strain energy (the mixed form's Pi), J, over the full revolution.
    pub energy_j: f64,
    /// dPi/du (12, N), then dPi/dp (3, m^3) in the mixed form.
    pub force: Vec<f64>,
    /// Row-major, 12 x 12 or 15 x 15; empty unless asked for.
    pub tangent: Vec<f64>,
}

/// The entries of F (row-major index 3 i + J in (r, z, theta)) that unknown 2 a + c moves,
/// with their coefficients, at a point with shape values `n`, reference gradients `g`
/// (d/dR, d/dZ) and radius `r`.
fn moves(n: &[f64; 6], g: &[[f64; 2]; 6], r: f64) -> [[(usize, f64); 3]; 12] {
    std::array::from_fn(|d| {
        let a = d / 2;
        if d % 2 == 0 {
            [(0, g[a][0]), (1, g[a][1]), (8, n[a] / r)]
        } else {
            // A zero coefficient at theta-theta keeps both components three entries long.
            [(3, g[a][0]), (4, g[a][1]), (8, 0.0)]
        }
    })
}

/// F at a point from the moves and the nodal displacements.
fn deformation(moves: &[[(usize, f64); 3]; 12], u: &[[f64; 2]; 6]) -> Mat3 {
    let mut f = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for (d, entries) in moves.iter().enumerate() {
        for &(at, c) in entries {
            f[at / 3][at % 3] += c * u[d / 2][d % 2];
        }
    }
    f
}

/// The deformation gradient, in (r, z, theta), of the triangle with reference nodes `x` and
/// nodal displacements `u` at the local point `p`.
pub fn deformation_gradient(x: &[[f64; 2]; 6], u: &[[f64; 2]; 6], p: [f64; 2]) -> Mat3 {
    let (n, g, r, _) = geometry_at(x, p);
    deformation(&moves(&n, &g, r), u)
}

/// The displacement form of the 6-node axisymmetric triangle with reference nodes `x` ((R, Z))
/// and nodal displacements `u`; an [`Inversion`] where det F <= 0 at a quadrature point.
pub fn tri6(
    x: &[[f64; 2]; 6],
    u: &[[f64; 2]; 6],
    material: &dyn HyperelasticMaterial,
    with_tangent: bool,
) -> Result<TriResponse, Inversion> {
    response(x, u, None, material, with_tangent)
}

/// The mixed (Taylor-Hood P2-P1) form of [`tri6`] with corner pressures `p`, Pa, and the
/// law's small-strain Lame `lambda_pa`: `Pi = int W_r(F) + p g(J) - p^2 / (2 lambda) dV`, as
/// [`crate::finite_strain::tet::tet10_mixed`].
pub fn tri6_mixed(
    x: &[[f64; 2]; 6],
    u: &[[f64; 2]; 6],
    p: &[f64; 3],
    material: &dyn HyperelasticMaterial,
    lambda_pa: f64,
    with_tangent: bool,
) -> Result<TriResponse, Inversion> {
    response(x, u, Some((p, lambda_pa)), material, with_tangent)
}

fn response(
    x: &[[f64; 2]; 6],
    u: &[[f64; 2]; 6],
    mixed: Option<(&[f64; 3], f64)>,
    material: &dyn HyperelasticMaterial,
    with_tangent: bool,
) -> Result<TriResponse, Inversion> {
    let size = if mixed.is_some() { 15 } else { 12 };
    let mut out = TriResponse {
        energy_j: 0.0,
        force: vec![0.0; size],
        tangent: if with_tangent {
            vec![0.0; size * size]
        } else {
            Vec::new()
        },
    };
    let rule = tri_collapsed(4);
    for (q, (xi, w)) in rule.points.iter().zip(&rule.weights).enumerate() {
        let (n, g, r, det) = geometry_at(x, *xi);
        let mv = moves(&n, &g, r);
        let f = deformation(&mv, u);
        crate::finite_strain::hyperelastic::check_deformation(&f).map_err(|_| Inversion {
            point: q,
            det_f: cuffsim_mesh::p2::det3(&f),
        })?;
        let dv = w * det * 2.0 * PI * r;
        let l = [1.0 - xi[0] - xi[1], xi[0], xi[1]];
        // The point's density, stress dPi/dF, tangent, and the mixed couplings.
        let (density, stress, tangent, pressure) = match mixed {
            None => {
                let (energy, stress, tangent) = material.evaluate(&f, with_tangent);
                (energy, stress, tangent, None)
            }
            Some((p, lambda)) => {
                let pq: f64 = (0..3).map(|c| l[c] * p[c]).sum();
                let point = mixed_point(&f, pq, material, lambda, with_tangent);
                let extra = (point.volume_residual, point.coupling, lambda);
                (point.density, point.stress, point.tangent, Some(extra))
            }
        };
        out.energy_j += dv * density;
        let contract = |m: &Mat3, d: usize| -> f64 {
            mv[d].iter().map(|&(at, c)| c * m[at / 3][at % 3]).sum()
        };
        for d in 0..12 {
            out.force[d] += dv * contract(&stress, d);
        }
        if let Some((residual, _, _)) = pressure {
            for c in 0..3 {
                out.force[12 + c] += dv * l[c] * residual;
            }
        }
        if !with_tangent {
            continue;
        }
        for d in 0..12 {
            // Row d of A contracted with dF/du_d, then with every column's moves.
            let mut row = [0.0; 9];
            for &(at, c) in &mv[d] {
                for (k, v) in row.iter_mut().enumerate() {
                    *v += c * tangent[at][k];
                }
            }
            for e in 0..12 {
                let k: f64 = mv[e].iter().map(|&(at, c)| c * row[at]).sum();
                out.tangent[d * size + e] += dv * k;
            }
        }
        if let Some((_, coupling, lambda)) = pressure {
            for d in 0..12 {
                let dn = contract(&coupling, d);
                for c in 0..3 {
                    let v = dv * l[c] * dn;
                    out.tangent[d * size + 12 + c] += v;
                    out.tangent[(12 + c) * size + d] += v;
                }
            }
            for c in 0..3 {
                for e in 0..3 {
                    out.tangent[(12 + c) * size + 12 + e] -= dv * l[c] * l[e] / lambda;
                }
            }
        }
    }
    Ok(out)
}

/// `b_(2 a + i) = int N_a (dz/ds, -dr/ds)_i 2 pi r ds` over a skin edge with current nodes `x`
/// ((r, z); the boundary counter-clockwise, so the normal points out).
pub fn edge_normal_integrals(x: &[[f64; 2]; 3]) -> [f64; 6] {
    let (gx, gw) = gauss_legendre_01(4);
    let mut b = [0.0; 6];
    for (s, w) in gx.iter().zip(&gw) {
        let (n, _, r, t) = edge_point(x, *s);
        for a in 0..3 {
            b[2 * a] += w * n[a] * t[1] * 2.0 * PI * r;
            b[2 * a + 1] -= w * n[a] * t[0] * 2.0 * PI * r;
        }
    }
    b
}

/// d b_(2 a + i) / d x_(2 b + k) of [`edge_normal_integrals`], row-major 6 x 6: with
/// b_a = 2 pi int N_a r (t_z, -t_r), moving node b's r changes r by N_b and t_r by dN_b; moving
/// its z changes t_z by dN_b.
pub fn edge_normal_stiffness(x: &[[f64; 2]; 3]) -> [f64; 36] {
    let (gx, gw) = gauss_legendre_01(4);
    let mut k = [0.0; 36];
    for (s, w) in gx.iter().zip(&gw) {
        let (n, dn, r, t) = edge_point(x, *s);
        for a in 0..3 {
            let c = w * n[a] * 2.0 * PI;
            for b in 0..3 {
                // d(r t_z): N_b t_z in r, r dN_b in z; d(-r t_r): -(N_b t_r + r dN_b) in r.
                k[(2 * a) * 6 + 2 * b] += c * n[b] * t[1];
                k[(2 * a) * 6 + 2 * b + 1] += c * r * dn[b];
                k[(2 * a + 1) * 6 + 2 * b] -= c * (n[b] * t[0] + r * dn[b]);
            }
        }
    }
    k
}

/// `int r^2 dz` along a 3-node edge with nodes `x` ((r, z)), in its direction: pi times it is
/// the edge's share of a volume of revolution (Green: `int r dr dz = oint r^2 / 2 dz`).
pub fn edge_r2_dz(x: &[[f64; 2]; 3]) -> f64 {
    let (gx, gw) = gauss_legendre_01(4);
    gx.iter()
        .zip(&gw)
        .map(|(s, w)| {
            let (_, _, r, t) = edge_point(x, *s);
            w * r * r * t[1]
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::finite_strain::hyperelastic::{NeoHookean, VolumeMeasure};
    use crate::finite_strain::tet::tests::{materials, sequence};
    use crate::small_strain::element::Material;

    /// A 6-node triangle of about 2 cm at a radius of 3-5 cm, straight or with its mid-side
    /// nodes moved by 10 % of a side.
    fn tri(curved: bool) -> [[f64; 2]; 6] {
        let c = [[0.03, 0.0], [0.05, 0.004], [0.036, 0.021]];
        let mut next = sequence(17);
        let mut x = [[0.0; 2]; 6];
        x[..3].copy_from_slice(&c);
        for (e, (a, b)) in [(0, 1), (1, 2), (2, 0)].into_iter().enumerate() {
            for i in 0..2 {
                x[3 + e][i] = 0.5 * (c[a][i] + c[b][i]) + if curved { 0.002 * next() } else { 0.0 };
            }
        }
        x
    }

    /// A finite displacement: a homogeneous stretch and shear plus 0.5 mm per node at random.
    fn displacement(x: &[[f64; 2]; 6], seed: u64) -> [[f64; 2]; 6] {
        let mut next = sequence(seed);
        let h = [[-0.15, 0.1], [0.05, 0.12]];
        std::array::from_fn(|a| {
            std::array::from_fn(|i| h[i][0] * x[a][0] + h[i][1] * x[a][1] + 5e-4 * next())
        })
    }

    /// The element's functional computed another way, for the test: the map X -> x from the
    /// reference and deformed nodal coordinates, F's in-plane block as (dx/dxi)(dX/dxi)^-1,
    /// the hoop stretch as the ratio of the deformed to the reference radius, and J as the
    /// ratio of the deformed to the reference volume element (x_r det(dx/dxi) over
    /// X_r det(dX/dxi)); `mixed` adds the split of `tet10_mixed`'s functional.
    fn energy_from_coordinates(
        x: &[[f64; 2]; 6],
        u: &[[f64; 2]; 6],
        mixed: Option<(&[f64; 3], f64)>,
        m: &dyn HyperelasticMaterial,
    ) -> f64 {
        let y: [[f64; 2]; 6] = std::array::from_fn(|a| [x[a][0] + u[a][0], x[a][1] + u[a][1]]);
        let rule = tri_collapsed(4);
        let mut energy = 0.0;
        for (xi, w) in rule.points.iter().zip(&rule.weights) {
            let (n, dn) = cuffsim_mesh::p2::tri6(xi[0], xi[1]);
            let map = |c: &[[f64; 2]; 6]| {
                let at: [f64; 2] = std::array::from_fn(|i| (0..6).map(|a| n[a] * c[a][i]).sum());
                let jac: [[f64; 2]; 2] = std::array::from_fn(|i| {
                    std::array::from_fn(|k| (0..6).map(|a| dn[a][k] * c[a][i]).sum())
                });
                (at, jac, jac[0][0] * jac[1][1] - jac[0][1] * jac[1][0])
            };
            let ((x0, j0, d0), (x1, j1, d1)) = (map(x), map(&y));
            let inv0 = [
                [j0[1][1] / d0, -j0[0][1] / d0],
                [-j0[1][0] / d0, j0[0][0] / d0],
            ];
            let mut f = [[0.0; 3]; 3];
            for i in 0..2 {
                for jj in 0..2 {
                    f[i][jj] = (0..2).map(|k| j1[i][k] * inv0[k][jj]).sum();
                }
            }
            f[2][2] = x1[0] / x0[0];
            let mut density = m.energy(&f);
            if let Some((p, lambda)) = mixed {
                let j = (x1[0] * d1) / (x0[0] * d0);
                let g = match m.volume_measure() {
                    VolumeMeasure::LnJ => j.ln(),
                    VolumeMeasure::JMinusOne => j - 1.0,
                };
                let l = [1.0 - xi[0] - xi[1], xi[0], xi[1]];
                let pq: f64 = (0..3).map(|c| l[c] * p[c]).sum();
                density += -0.5 * lambda * g * g + pq * g - 0.5 * pq * pq / lambda;
            }
            energy += w * d0 * 2.0 * PI * x0[0] * density;
        }
        energy
    }

    /// The residual against central differences of the functional coded from coordinates,
    /// and the tangent against central differences of the residual, over every unknown, both
    /// forms, straight and curved, at finite strain, for each law.
    #[test]
    fn residual_and_tangent_are_the_derivatives_of_the_functional() {
        let h = 1e-8;
        for curved in [false, true] {
            let x = tri(curved);
            for (name, m) in materials() {
                let lambda = m.small_strain().lambda();
                let p = [0.05 * lambda, -0.03 * lambda, 0.08 * lambda];
                for mixed in [None, Some((&p, lambda))] {
                    let u = displacement(&x, 5);
                    let r = response(&x, &u, mixed, m.as_ref(), true).unwrap();
                    let size = r.force.len();
                    let direct = energy_from_coordinates(&x, &u, mixed, m.as_ref());
                    assert!(
                        (r.energy_j - direct).abs() <= 1e-10 * direct.abs(),
                        "{name}: energy {} {direct}",
                        r.energy_j
                    );
                    // Pressures step by lambda h (they are lambda-sized).
                    let at = |dof: usize, by: f64| {
                        let (mut u1, mut p1) = (u, p);
                        if dof < 12 {
                            u1[dof / 2][dof % 2] += by;
                        } else {
                            p1[dof - 12] += by * lambda;
                        }
                        (u1, p1)
                    };
                    let block = |i: usize| usize::from(i >= 12);
                    let scale = |v: &[f64], rows: usize, cols: Option<usize>| {
                        v.iter()
                            .enumerate()
                            .filter(|(k, _)| match cols {
                                None => block(*k) == rows,
                                Some(c) => block(k / size) == rows && block(k % size) == c,
                            })
                            .fold(0.0f64, |s, (_, v)| s.max(v.abs()))
                    };
                    let (mut worst_f, mut worst_k) = (0.0f64, 0.0f64);
                    for dof in 0..size {
                        let step = if dof < 12 { h } else { h * lambda };
                        let ((up, pp), (um, pm)) = (at(dof, h), at(dof, -h));
                        let lam = mixed.map(|(_, l)| l);
                        let (mp, mm) = (lam.map(|l| (&pp, l)), lam.map(|l| (&pm, l)));
                        let de = (energy_from_coordinates(&x, &up, mp, m.as_ref())
                            - energy_from_coordinates(&x, &um, mm, m.as_ref()))
                            / (2.0 * step);
                        let sf = scale(&r.force, block(dof), None);
                        worst_f = worst_f.max((de - r.force[dof]).abs() / sf);
                        let fp = response(&x, &up, mp, m.as_ref(), false).unwrap();
                        let fm = response(&x, &um, mm, m.as_ref(), false).unwrap();
                        for row in 0..size {
                            let df = (fp.force[row] - fm.force[row]) / (2.0 * step);
                            let sk = scale(&r.tangent, block(row), Some(block(dof)));
                            worst_k = worst_k.max((df - r.tangent[row * size + dof]).abs() / sk);
                        }
                    }
                    println!(
                        "{name} {} {}: |f - dPi/dq| {worst_f:.1e}, |K - df/dq| {worst_k:.1e} of the block's largest entry",
                        if mixed.is_some() {
                            "mixed"
                        } else {
                            "displacement"
                        },
                        if curved { "curved" } else { "straight" }
                    );
                    // Measured: at most 7.1e-9 (central differences at h = 1e-8); held to 3x.
                    assert!(
                        worst_f < 2.2e-8 && worst_k < 2.2e-8,
                        "{name}: {worst_f} {worst_k}"
                    );
                }
            }
        }
    }

    /// At rest the tangent is the linear axisymmetric element: the stiffness in the
    /// displacement form, the Taylor-Hood saddle point in the mixed form.
    #[test]
    fn the_tangent_at_rest_is_the_linear_element() {
        let m = Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: 0.45,
        };
        for curved in [false, true] {
            let x = tri(curved);
            let stiff = crate::small_strain::axisym::stiffness(&x, &m);
            let (b, mm) = crate::small_strain::axisym::mixed_blocks(&x, m.lambda());
            let a = crate::small_strain::axisym::stiffness_lame(&x, 0.0, m.mu());
            let saddle = crate::small_strain::mixed::saddle_element(&a, &b, &mm, 12, 3);
            let largest = |v: &[f64]| v.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            let (sk, sb, sm) = (largest(&stiff), largest(&b), largest(&mm));
            for (name, law) in materials() {
                let law = law.with_small_strain(&m);
                let r = tri6(&x, &[[0.0; 2]; 6], law.as_ref(), true).unwrap();
                let worst = (r.tangent.iter().zip(&stiff))
                    .fold(0.0f64, |s, (a, b)| s.max((a - b).abs() / sk));
                assert!(worst < 1e-12, "{name}: {worst}");
                assert!(r.force.iter().all(|f| f.abs() < 1e-12 * sk * 0.02));
                let r = tri6_mixed(
                    &x,
                    &[[0.0; 2]; 6],
                    &[0.0; 3],
                    law.as_ref(),
                    m.lambda(),
                    true,
                )
                .unwrap();
                let worst = (0..225).fold(0.0f64, |w, k| {
                    let (row, col) = (k / 15, k % 15);
                    let s = match (row < 12, col < 12) {
                        (true, true) => sk,
                        (false, false) => sm,
                        _ => sb,
                    };
                    w.max((r.tangent[k] - saddle[k]).abs() / s)
                });
                println!("{name}: mixed tangent at rest vs the linear mixed element {worst:.1e}");
                assert!(worst < 1e-12, "{name}: {worst}");
            }
        }
    }

    /// A smoke test: a rigid translation along the axis changes nothing. (A rotation is not
    /// an axisymmetric motion; the laws' own rotation test holds frame indifference of F.)
    #[test]
    fn an_axial_translation_changes_nothing() {
        let x = tri(true);
        let m = NeoHookean::from_linear(&Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: 0.45,
        });
        let u = displacement(&x, 9);
        let shifted: [[f64; 2]; 6] = std::array::from_fn(|a| [u[a][0], u[a][1] + 0.013]);
        let (r0, r1) = (
            tri6(&x, &u, &m, false).unwrap(),
            tri6(&x, &shifted, &m, false).unwrap(),
        );
        assert!((r0.energy_j - r1.energy_j).abs() <= 1e-13 * r0.energy_j.abs());
    }

    /// The edge load's stiffness against central differences of the edge load, and the load
    /// at rest against the linear footprint vectors' formula, on a curved edge.
    #[test]
    fn the_edge_load_stiffness_is_the_derivative_of_the_edge_load() {
        let x = [[0.05, 0.01], [0.052, 0.04], [0.0515, 0.026]];
        let k = edge_normal_stiffness(&x);
        let scale = k.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        let h = 1e-7;
        let mut worst = 0.0f64;
        for col in 0..6 {
            let (mut xp, mut xm) = (x, x);
            xp[col / 2][col % 2] += h;
            xm[col / 2][col % 2] -= h;
            let (bp, bm) = (edge_normal_integrals(&xp), edge_normal_integrals(&xm));
            for row in 0..6 {
                let d = (bp[row] - bm[row]) / (2.0 * h);
                worst = worst.max((d - k[row * 6 + col]).abs() / scale);
            }
        }
        println!("edge load stiffness against differences: {worst:.1e} of the largest entry");
        // Measured 4.3e-11; held to 3x.
        assert!(worst < 1.3e-10, "{worst}");
        // A straight vertical edge at radius R from z0 to z1: sum_a b_(a r) = 2 pi R (z1 - z0).
        let straight = [[0.05, 0.01], [0.05, 0.04], [0.05, 0.025]];
        let b = edge_normal_integrals(&straight);
        let total = b[0] + b[2] + b[4];
        assert!((total - 2.0 * PI * 0.05 * 0.03).abs() < 1e-15, "{total}");
        assert!(b[1].abs() + b[3].abs() + b[5].abs() < 1e-18);
    }

    /// The inverted element is located.
    #[test]
    fn an_inverted_element_is_located() {
        let x = tri(false);
        let mut u = [[0.0; 2]; 6];
        // Pull the third corner through the opposite side.
        u[2] = [0.0, -0.03];
        u[4] = [0.0, -0.015];
        u[5] = [0.0, -0.015];
        let m = NeoHookean::from_linear(&Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: 0.45,
        });
        let err = tri6(&x, &u, &m, false).unwrap_err();
        assert!(err.det_f <= 0.0, "{err:?}");
    }
}
