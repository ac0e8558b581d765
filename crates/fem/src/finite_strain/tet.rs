//! Total-Lagrangian finite-strain elasticity on the 10-node tetrahedron, and the follower
//! pressure on 6-node faces (docs/model.md section 7; section 5 is the small-strain case).
//!
//! With reference coordinates X, nodal displacements u_a and the reference shape-function
//! gradients g_a = dN_a/dX, the deformation gradient at a quadrature point is
//! `F = I + sum_a u_a g_a^T`. The element's energy is `sum_q w_q det J_q W(F_q)`, its internal
//! force `f_ai = sum_q w_q det J_q P_iJ g_aJ` and its tangent
//! `K_(ai)(bk) = sum_q w_q det J_q A_iJkL g_aJ g_bL`, with P and A = dP/dF from the
//! [`HyperelasticMaterial`]. The quadrature is the linear element's ([`element::rule_for`]), so
//! at small strain the tangent is the linear stiffness.
//!
//! A pressure p on a face that follows the skin does the work -p dV: its nodal load is
//! `-p b(x)` with `b_a(x) = int N_a (x_xi cross x_eta) dxi deta` on the deformed face
//! ([`solid::face_normal_integrals`] at x = X + u), and its load stiffness is
//! `-p db/dx` ([`face_normal_stiffness`]).

use crate::finite_strain::hyperelastic::{HyperelasticMaterial, Mat3};
use crate::quadrature::tri_collapsed;
use crate::small_strain::element::{self, gradients};

/// Where an element inverted: its quadrature point and det F there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inversion {
    /// The quadrature point (index into the element's rule).
    pub point: usize,
    /// det F at that point (<= 0, or not finite).
    pub det_f: f64,
}

/// An element's response at a displacement: energy, internal force and (if asked) tangent.
#[derive(Debug, Clone, PartialEq)]
pub struct TetResponse {
    /// Strain energy, J.
    pub energy_j: f64,
    /// Internal force f_(3a + i), N.
    pub force_n: [f64; 30],
    /// Tangent, row-major 30 x 30 (dof 3 a + i), N/m; empty unless asked for.
    pub tangent: Vec<f64>,
}

/// A 10-node tetrahedron's reference geometry at its quadrature points (the linear
/// element's rule, [`element::rule_for`]): what its responses at any displacement share, so
/// that a caller evaluating one element at many states ([`crate::finite_strain::domain::Domain::element_responses`])
/// computes it once.
#[derive(Debug, Clone)]
pub struct TetGeometry {
    points: Vec<GeometryPoint>,
}

#[derive(Debug, Clone)]
struct GeometryPoint {
    /// The shape functions' reference gradients dN_a/dX.
    gradients: [[f64; 3]; 10],
    /// The weight times det J, m^3.
    dv: f64,
    /// The corners' linear (barycentric) weights, for the mixed form's pressure.
    corners: [f64; 4],
}

impl TetGeometry {
    /// The geometry of the element with reference nodes `x`.
    pub fn new(x: &[[f64; 3]; 10]) -> TetGeometry {
        let rule = element::rule_for(x);
        let points = (rule.points.iter().zip(&rule.weights))
            .map(|(xi, w)| {
                let (gradients, det_j) = gradients(x, *xi);
                GeometryPoint {
                    gradients,
                    dv: w * det_j,
                    corners: cuffsim_mesh::p2::barycentric(*xi),
                }
            })
            .collect();
        TetGeometry { points }
    }
}

/// The total-Lagrangian response of the 10-node tetrahedron with reference nodes `x` and
/// nodal displacements `u`; an [`Inversion`] where det F <= 0 at a quadrature point.
pub fn tet10(
    x: &[[f64; 3]; 10],
    u: &[[f64; 3]; 10],
    material: &dyn HyperelasticMaterial,
    with_tangent: bool,
) -> Result<TetResponse, Inversion> {
    tet10_on(&TetGeometry::new(x), u, material, with_tangent)
}

/// [`tet10`] on the element's precomputed geometry.
pub fn tet10_on(
    geometry: &TetGeometry,
    u: &[[f64; 3]; 10],
    material: &dyn HyperelasticMaterial,
    with_tangent: bool,
) -> Result<TetResponse, Inversion> {
    let mut out = TetResponse {
        energy_j: 0.0,
        force_n: [0.0; 30],
        tangent: if with_tangent {
            vec![0.0; 900]
        } else {
            Vec::new()
        },
    };
    for (q, point) in geometry.points.iter().enumerate() {
        let (g, dv) = (&point.gradients, point.dv);
        let f = with_gradients(g, u);
        crate::finite_strain::hyperelastic::check_deformation(&f).map_err(|_| Inversion {
            point: q,
            det_f: cuffsim_mesh::p2::det3(&f),
        })?;
        let (energy, stress, tangent) = material.evaluate(&f, with_tangent);
        out.energy_j += dv * energy;
        for a in 0..10 {
            for i in 0..3 {
                out.force_n[3 * a + i] +=
                    dv * (0..3).map(|jj| stress[i][jj] * g[a][jj]).sum::<f64>();
            }
        }
        if with_tangent {
            add_tangent(&mut out.tangent, &tangent, g, dv);
        }
    }
    if with_tangent {
        mirror_node_blocks(&mut out.tangent, 30, 3);
    }
    Ok(out)
}

/// An element's response in the mixed form: energy, the residual over its 30 displacement
/// and 4 corner-pressure unknowns, and (if asked) the 34 x 34 tangent.
#[derive(Debug, Clone, PartialEq)]
pub struct MixedResponse {
    /// The element's Pi, J.
    pub energy_j: f64,
    /// dPi/du (30, N) then dPi/dp (4, m^3).
    pub force: Vec<f64>,
    /// Row-major 34 x 34 (empty unless asked for).
    pub tangent: Vec<f64>,
}

/// The mixed (Taylor-Hood P2-P1) total-Lagrangian 10-node tetrahedron for nearly
/// incompressible tissue. With lambda the law's small-strain Lame constant and g its volume
/// measure ([`HyperelasticMaterial::volume_measure`]), the energy is split as
/// `W = W_r + lambda/2 g(J)^2` and the element's functional is
/// `Pi = int W_r(F) + p g(J) - p^2 / (2 lambda) dV`, p linear over the element from its corner
/// values `p_c`. Stationarity in p gives p = lambda g(J) (in the P1 projection), which gives back
/// W; at F = I it is the linear mixed element (`element::stiffness_lame(x, 0, mu)`,
/// `element::mixed_blocks`), so at a vanishing load the form has the linear mixed compliance.
///
/// With D = dJ/dF = J F^-T and H = d2J/dF2 (module docs of [`crate::finite_strain::hyperelastic`]):
/// `dPi/dF = P - lambda g g' D + p g' D`,
/// `d2Pi/dF2 = A - lambda ((g'^2 + g g'') D D + g g' H) + p (g'' D D + g' H)`,
/// `d2Pi/dF dp_c = L_c g' D`, `d2Pi/dp_c dp_d = -L_c L_d / lambda`.
pub fn tet10_mixed(
    x: &[[f64; 3]; 10],
    u: &[[f64; 3]; 10],
    p: &[f64; 4],
    material: &dyn HyperelasticMaterial,
    lambda_pa: f64,
    with_tangent: bool,
) -> Result<MixedResponse, Inversion> {
    tet10_mixed_on(
        &TetGeometry::new(x),
        u,
        p,
        material,
        lambda_pa,
        with_tangent,
    )
}

/// [`tet10_mixed`] on the element's precomputed geometry.
pub fn tet10_mixed_on(
    geometry: &TetGeometry,
    u: &[[f64; 3]; 10],
    p: &[f64; 4],
    material: &dyn HyperelasticMaterial,
    lambda_pa: f64,
    with_tangent: bool,
) -> Result<MixedResponse, Inversion> {
    let mut out = MixedResponse {
        energy_j: 0.0,
        force: vec![0.0; 34],
        tangent: if with_tangent {
            vec![0.0; 34 * 34]
        } else {
            Vec::new()
        },
    };
    // The displacement block, summed over the points in tet10's layout, placed at the end.
    let mut kuu = if with_tangent {
        vec![0.0; 900]
    } else {
        Vec::new()
    };
    for (q, at) in geometry.points.iter().enumerate() {
        let (g, dv, l) = (&at.gradients, at.dv, &at.corners);
        let f = with_gradients(g, u);
        crate::finite_strain::hyperelastic::check_deformation(&f).map_err(|_| Inversion {
            point: q,
            det_f: cuffsim_mesh::p2::det3(&f),
        })?;
        let pq: f64 = (0..4).map(|c| l[c] * p[c]).sum();
        let point = mixed_point(&f, pq, material, lambda_pa, with_tangent);
        out.energy_j += dv * point.density;
        for a in 0..10 {
            for i in 0..3 {
                out.force[3 * a + i] +=
                    dv * (0..3).map(|jj| point.stress[i][jj] * g[a][jj]).sum::<f64>();
            }
        }
        for c in 0..4 {
            out.force[30 + c] += dv * l[c] * point.volume_residual;
        }
        if !with_tangent {
            continue;
        }
        add_tangent(&mut kuu, &point.tangent, g, dv);
        for a in 0..10 {
            for i in 0..3 {
                let dn: f64 = (0..3).map(|jj| point.coupling[i][jj] * g[a][jj]).sum();
                for c in 0..4 {
                    let v = dv * l[c] * dn;
                    out.tangent[(3 * a + i) * 34 + 30 + c] += v;
                    out.tangent[(30 + c) * 34 + 3 * a + i] += v;
                }
            }
        }
        for c in 0..4 {
            for e in 0..4 {
                out.tangent[(30 + c) * 34 + 30 + e] -= dv * l[c] * l[e] / lambda_pa;
            }
        }
    }
    if with_tangent {
        mirror_node_blocks(&mut kuu, 30, 3);
        for r in 0..30 {
            out.tangent[r * 34..r * 34 + 30].copy_from_slice(&kuu[r * 30..r * 30 + 30]);
        }
    }
    Ok(out)
}

/// The mixed functional at one point, from F and the interpolated pressure p: what every
/// element of the mixed form contracts with its own shape functions ([`tet10_mixed`], the
/// axisymmetric [`crate::finite_strain::axisym::tri6_mixed`]).
pub(crate) struct MixedPoint {
    /// `W_r(F) + p g(J) - p^2 / (2 lambda)`, J/m^3.
    pub density: f64,
    /// dPi/dF = `P - lambda g g' D + p g' D`, Pa.
    pub stress: Mat3,
    /// dPi/dp = `g(J) - p / lambda` (times L_c for corner c).
    pub volume_residual: f64,
    /// d2Pi/dF dp = `g' D` (times L_c).
    pub coupling: Mat3,
    /// d2Pi/dF2 (zero unless asked for).
    pub tangent: crate::finite_strain::hyperelastic::Tangent,
}

/// [`MixedPoint`] at F (det F > 0, checked by the caller) and pressure `pq`; the formulas are
/// [`tet10_mixed`]'s.
pub(crate) fn mixed_point(
    f: &Mat3,
    pq: f64,
    material: &dyn HyperelasticMaterial,
    lambda_pa: f64,
    with_tangent: bool,
) -> MixedPoint {
    let j = cuffsim_mesh::p2::det3(f);
    let f_inv = cuffsim_mesh::p2::inv3(f, j);
    // D_iJ = J F^-T_iJ = J F^-1_Ji.
    let d: Mat3 = std::array::from_fn(|i| std::array::from_fn(|jj| j * f_inv[jj][i]));
    let [gv, g1, g2] = material.volume_measure().eval(j);
    let (energy, first_piola, mut tangent) = material.evaluate(f, with_tangent);
    let density = energy - 0.5 * lambda_pa * gv * gv + pq * gv - 0.5 * pq * pq / lambda_pa;
    let coef_d = -lambda_pa * gv * g1 + pq * g1;
    let stress =
        std::array::from_fn(|i| std::array::from_fn(|jj| first_piola[i][jj] + coef_d * d[i][jj]));
    let coupling = std::array::from_fn(|i| std::array::from_fn(|jj| g1 * d[i][jj]));
    if with_tangent {
        // A plus the D D and H terms.
        let coef_dd = -lambda_pa * (g1 * g1 + gv * g2) + pq * g2;
        let coef_h = coef_d;
        for i in 0..3 {
            for jj in 0..3 {
                for k in 0..3 {
                    for ll in 0..3 {
                        // H_iJkL = J (F^-T_iJ F^-T_kL - F^-1_Jk F^-1_Li).
                        let h = j * (f_inv[jj][i] * f_inv[ll][k] - f_inv[jj][k] * f_inv[ll][i]);
                        tangent[3 * i + jj][3 * k + ll] +=
                            coef_dd * d[i][jj] * d[k][ll] + coef_h * h;
                    }
                }
            }
        }
    }
    MixedPoint {
        density,
        stress,
        volume_residual: gv - pq / lambda_pa,
        coupling,
        tangent,
    }
}

/// The deformation gradient F = I + sum_a u_a g_a^T of the element with reference nodes `x`
/// and nodal displacements `u`, at the local point `xi`.
pub fn deformation_gradient(x: &[[f64; 3]; 10], u: &[[f64; 3]; 10], xi: [f64; 3]) -> Mat3 {
    with_gradients(&gradients(x, xi).0, u)
}

/// F = I + sum_a u_a g_a^T from the reference gradients g.
fn with_gradients(g: &[[f64; 3]; 10], u: &[[f64; 3]; 10]) -> Mat3 {
    let mut f: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for a in 0..10 {
        for i in 0..3 {
            for jj in 0..3 {
                f[i][jj] += u[a][i] * g[a][jj];
            }
        }
    }
    f
}

/// K_(ai)(bk) += dv sum_JL A_iJkL g_aJ g_bL for the node pairs b >= a; A's major symmetry
/// (A_iJkL = A_kLiJ, A being d2W/dF2) gives the rest, which [`mirror_node_blocks`] copies in
/// once the points are summed (half the work of the full sum, 6 % of a 3D reduced build).
fn add_tangent(
    k: &mut [f64],
    a: &crate::finite_strain::hyperelastic::Tangent,
    g: &[[f64; 3]; 10],
    dv: f64,
) {
    for na in 0..10 {
        let ga = g[na];
        for i in 0..3 {
            // h_(k, L) = dv sum_J A_iJkL g_aJ, then contracted with g_bL.
            let mut h = [[0.0; 3]; 3];
            for (kk, row) in h.iter_mut().enumerate() {
                for (l, v) in row.iter_mut().enumerate() {
                    let c = 3 * kk + l;
                    *v = dv
                        * (a[3 * i][c] * ga[0] + a[3 * i + 1][c] * ga[1] + a[3 * i + 2][c] * ga[2]);
                }
            }
            let r = (3 * na + i) * 30;
            for (nb, gb) in g.iter().enumerate().skip(na) {
                for (kk, row) in h.iter().enumerate() {
                    k[r + 3 * nb + kk] += row[0] * gb[0] + row[1] * gb[1] + row[2] * gb[2];
                }
            }
        }
    }
}

/// Fill the node blocks below the diagonal of a `size` x `size` row-major tangent over nodes
/// of `per_node` unknowns from those above it ([`add_tangent`]).
fn mirror_node_blocks(k: &mut [f64], size: usize, per_node: usize) {
    for r in 0..size {
        for c in 0..(r / per_node) * per_node {
            k[r * size + c] = k[c * size + r];
        }
    }
}

/// d b_(a i) / d x_(b k) of [`crate::small_strain::solid::face_normal_integrals`] at the face's current
/// nodes `x`, row-major 18 x 18. With n = x_xi cross x_eta, moving node b by delta changes n by
/// dN_b/dxi (delta cross x_eta) + dN_b/deta (x_xi cross delta).
pub fn face_normal_stiffness(x: &[[f64; 3]; 6]) -> Vec<f64> {
    let rule = tri_collapsed(3);
    let mut k = vec![0.0; 18 * 18];
    for (p, w) in rule.points.iter().zip(&rule.weights) {
        let (n, d) = cuffsim_mesh::p2::tri6(p[0], p[1]);
        let mut t = [[0.0; 3]; 2];
        for b in 0..6 {
            for (kk, tk) in t.iter_mut().enumerate() {
                for i in 0..3 {
                    tk[i] += x[b][i] * d[b][kk];
                }
            }
        }
        for b in 0..6 {
            // M_b delta = dN_b/dxi (delta x t_eta) + dN_b/deta (t_xi x delta)
            //           = (-dN_b/dxi [t_eta]x + dN_b/deta [t_xi]x) delta.
            let (se, sx) = (skew(t[1]), skew(t[0]));
            let m: Mat3 = std::array::from_fn(|i| {
                std::array::from_fn(|kk| -d[b][0] * se[i][kk] + d[b][1] * sx[i][kk])
            });
            for a in 0..6 {
                for i in 0..3 {
                    for kk in 0..3 {
                        k[(3 * a + i) * 18 + 3 * b + kk] += w * n[a] * m[i][kk];
                    }
                }
            }
        }
    }
    k
}

/// [v]x, the matrix of v cross.
fn skew(v: [f64; 3]) -> Mat3 {
    [[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]]
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::finite_strain::hyperelastic::{MooneyRivlin, NeoHookean, Ogden};
    use crate::small_strain::element::Material;
    use crate::small_strain::solid::face_normal_integrals;

    /// A fixed pseudo-random sequence in [-1, 1].
    pub(crate) fn sequence(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// A 10-node tetrahedron of about 2 cm, straight (mid-edge nodes at the midpoints) or
    /// curved (mid-edge nodes moved by 10 % of the edge).
    fn tet(curved: bool) -> [[f64; 3]; 10] {
        let c = [
            [0.0, 0.0, 0.0],
            [0.02, 0.001, 0.0],
            [0.003, 0.018, 0.001],
            [0.002, 0.004, 0.021],
        ];
        let mut next = sequence(7);
        let mut x = [[0.0; 3]; 10];
        x[..4].copy_from_slice(&c);
        for (e, (a, b)) in cuffsim_mesh::TET_EDGES.iter().enumerate() {
            for i in 0..3 {
                x[4 + e][i] =
                    0.5 * (c[*a][i] + c[*b][i]) + if curved { 0.002 * next() } else { 0.0 };
            }
        }
        x
    }

    /// A finite displacement: a homogeneous stretch and shear plus 0.5 mm per node at random.
    fn displacement(x: &[[f64; 3]; 10], seed: u64) -> [[f64; 3]; 10] {
        let mut next = sequence(seed);
        let h = [[0.15, 0.1, -0.05], [0.0, -0.2, 0.08], [0.05, 0.0, 0.1]];
        std::array::from_fn(|a| {
            std::array::from_fn(|i| (0..3).map(|j| h[i][j] * x[a][j]).sum::<f64>() + 5e-4 * next())
        })
    }

    /// Three laws of the small-strain E 50 kPa, nu 0.45 (also the axisymmetric tests').
    pub(crate) fn materials() -> Vec<(&'static str, Box<dyn HyperelasticMaterial>)> {
        let m = Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: 0.45,
        };
        vec![
            ("neo-Hookean", Box::new(NeoHookean::from_linear(&m))),
            (
                "Mooney-Rivlin",
                Box::new(MooneyRivlin::from_linear(&m, 0.3)),
            ),
            (
                "Ogden",
                Box::new(Ogden {
                    terms: vec![(0.9 * m.mu(), 1.3), (0.1 * m.mu(), 5.0)],
                    kappa_pa: m.youngs_modulus_pa / (3.0 * (1.0 - 2.0 * m.poisson_ratio)),
                }),
            ),
        ]
    }

    /// The element's energy computed another way, for the test: F = (dx/dxi)(dX/dxi)^-1 from
    /// the deformed and reference nodal coordinates, not from the element's gradients.
    fn energy_from_coordinates(
        x: &[[f64; 3]; 10],
        u: &[[f64; 3]; 10],
        m: &dyn HyperelasticMaterial,
    ) -> f64 {
        let deformed: [[f64; 3]; 10] =
            std::array::from_fn(|a| std::array::from_fn(|i| x[a][i] + u[a][i]));
        let rule = element::rule_for(x);
        let mut energy = 0.0;
        for (p, w) in rule.points.iter().zip(&rule.weights) {
            let (j0, det0) = cuffsim_mesh::p2::jacobian(x, *p);
            let (j1, _) = cuffsim_mesh::p2::jacobian(&deformed, *p);
            let inv0 = cuffsim_mesh::p2::inv3(&j0, det0);
            // Jacobians are dx_i/dxi_k; F = J1 J0^-1.
            let f: Mat3 = std::array::from_fn(|i| {
                std::array::from_fn(|jj| (0..3).map(|k| j1[i][k] * inv0[k][jj]).sum())
            });
            energy += w * det0 * m.energy(&f);
        }
        energy
    }

    /// Internal force against central differences of the energy computed from coordinates,
    /// and tangent against central differences of the force, on a straight and a curved
    /// element at finite strain, for each material.
    #[test]
    fn force_and_tangent_are_the_derivatives_of_the_energy() {
        let h = 1e-8;
        for curved in [false, true] {
            let x = tet(curved);
            for (name, m) in materials() {
                let u = displacement(&x, 11);
                let r = tet10(&x, &u, m.as_ref(), true).unwrap();
                let e_direct = energy_from_coordinates(&x, &u, m.as_ref());
                assert!(
                    (r.energy_j - e_direct).abs() <= 1e-12 * e_direct,
                    "{name}: energy"
                );
                let scale_f = r.force_n.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                let scale_k = r.tangent.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                let (mut worst_f, mut worst_k) = (0.0f64, 0.0f64);
                for dof in 0..30 {
                    let (mut up, mut um) = (u, u);
                    up[dof / 3][dof % 3] += h;
                    um[dof / 3][dof % 3] -= h;
                    let de = (energy_from_coordinates(&x, &up, m.as_ref())
                        - energy_from_coordinates(&x, &um, m.as_ref()))
                        / (2.0 * h);
                    worst_f = worst_f.max((de - r.force_n[dof]).abs() / scale_f);
                    let fp = tet10(&x, &up, m.as_ref(), false).unwrap().force_n;
                    let fm = tet10(&x, &um, m.as_ref(), false).unwrap().force_n;
                    for row in 0..30 {
                        let df = (fp[row] - fm[row]) / (2.0 * h);
                        worst_k = worst_k.max((df - r.tangent[row * 30 + dof]).abs() / scale_k);
                    }
                }
                println!(
                    "{name}, {}: |f - dE/du| {worst_f:.1e}, |K - df/du| {worst_k:.1e} of the largest entry",
                    if curved { "curved" } else { "straight" }
                );
                assert!(
                    worst_f < 1e-6 && worst_k < 1e-6,
                    "{name}: {worst_f} {worst_k}"
                );
            }
        }
    }

    /// The mixed functional from coordinates: F from the deformed and reference Jacobians,
    /// J = det F, and the split written out here (not through the element's D and H).
    fn mixed_energy_from_coordinates(
        x: &[[f64; 3]; 10],
        u: &[[f64; 3]; 10],
        p: &[f64; 4],
        m: &dyn HyperelasticMaterial,
        lambda: f64,
    ) -> f64 {
        let deformed: [[f64; 3]; 10] =
            std::array::from_fn(|a| std::array::from_fn(|i| x[a][i] + u[a][i]));
        let rule = element::rule_for(x);
        let mut energy = 0.0;
        for (xi, w) in rule.points.iter().zip(&rule.weights) {
            let (j0, det0) = cuffsim_mesh::p2::jacobian(x, *xi);
            let (_, det1) = cuffsim_mesh::p2::jacobian(&deformed, *xi);
            let (j1, _) = cuffsim_mesh::p2::jacobian(&deformed, *xi);
            let inv0 = cuffsim_mesh::p2::inv3(&j0, det0);
            let f: Mat3 = std::array::from_fn(|i| {
                std::array::from_fn(|jj| (0..3).map(|k| j1[i][k] * inv0[k][jj]).sum())
            });
            // J as the ratio of the deformed to the reference volume element.
            let j = det1 / det0;
            let g = match m.volume_measure() {
                crate::finite_strain::hyperelastic::VolumeMeasure::LnJ => j.ln(),
                crate::finite_strain::hyperelastic::VolumeMeasure::JMinusOne => j - 1.0,
            };
            let b = [1.0 - xi[0] - xi[1] - xi[2], xi[0], xi[1], xi[2]];
            let pq: f64 = (0..4).map(|c| b[c] * p[c]).sum();
            energy +=
                w * det0 * (m.energy(&f) - 0.5 * lambda * g * g + pq * g - 0.5 * pq * pq / lambda);
        }
        energy
    }

    /// The mixed element's residual against central differences of its functional coded from
    /// coordinates, and its tangent against central differences of the residual, over all 34
    /// unknowns, at finite strain and a pressure near lambda g(J), for each material.
    #[test]
    fn the_mixed_residual_and_tangent_are_the_derivatives_of_its_functional() {
        let h = 1e-8;
        for curved in [false, true] {
            let x = tet(curved);
            for (name, m) in materials() {
                let lambda = m.small_strain().lambda();
                let u = displacement(&x, 5);
                let p = [0.05 * lambda, -0.03 * lambda, 0.08 * lambda, 0.01 * lambda];
                let r = tet10_mixed(&x, &u, &p, m.as_ref(), lambda, true).unwrap();
                let e_direct = mixed_energy_from_coordinates(&x, &u, &p, m.as_ref(), lambda);
                assert!(
                    (r.energy_j - e_direct).abs() <= 1e-10 * e_direct.abs(),
                    "{name}: energy {} {e_direct}",
                    r.energy_j
                );
                let perturbed = |dof: usize, by: f64| {
                    let (mut u1, mut p1) = (u, p);
                    if dof < 30 {
                        u1[dof / 3][dof % 3] += by;
                    } else {
                        // The pressures are lambda-sized: step them by lambda h.
                        p1[dof - 30] += by * lambda;
                    }
                    (u1, p1)
                };
                let (mut worst_f, mut worst_k) = (0.0f64, 0.0f64);
                let scale_k = r.tangent.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                for dof in 0..34 {
                    let step = if dof < 30 { h } else { h * lambda };
                    let (up, pp) = perturbed(dof, h);
                    let (um, pm) = perturbed(dof, -h);
                    let de = (mixed_energy_from_coordinates(&x, &up, &pp, m.as_ref(), lambda)
                        - mixed_energy_from_coordinates(&x, &um, &pm, m.as_ref(), lambda))
                        / (2.0 * step);
                    let scale_f = r.force[if dof < 30 { 0..30 } else { 30..34 }]
                        .iter()
                        .fold(0.0f64, |s, v| s.max(v.abs()));
                    worst_f = worst_f.max((de - r.force[dof]).abs() / scale_f);
                    let fp = tet10_mixed(&x, &up, &pp, m.as_ref(), lambda, false).unwrap();
                    let fm = tet10_mixed(&x, &um, &pm, m.as_ref(), lambda, false).unwrap();
                    for row in 0..34 {
                        let df = (fp.force[row] - fm.force[row]) / (2.0 * step);
                        // Each block against its own largest entry (N/m, m^2, m^3/Pa).
                        let block = |i: usize| if i < 30 { 0 } else { 1 };
                        let scale = r
                            .tangent
                            .iter()
                            .enumerate()
                            .filter(|(k, _)| {
                                block(k / 34) == block(row) && block(k % 34) == block(dof)
                            })
                            .fold(0.0f64, |s, (_, v)| s.max(v.abs()))
                            .max(1e-300 * scale_k);
                        worst_k = worst_k.max((df - r.tangent[row * 34 + dof]).abs() / scale);
                    }
                }
                println!(
                    "{name} mixed, {}: |f - dPi/dq| {worst_f:.1e}, |K - df/dq| {worst_k:.1e} of the block's largest entry",
                    if curved { "curved" } else { "straight" }
                );
                // Measured: at most 1.1e-8 (central differences at h = 1e-8); held to 3x.
                assert!(
                    worst_f < 3e-8 && worst_k < 3e-8,
                    "{name}: {worst_f} {worst_k}"
                );
                // Symmetric, as the derivative of one functional.
                for a in 0..34 {
                    for b in 0..a {
                        let (kab, kba) = (r.tangent[a * 34 + b], r.tangent[b * 34 + a]);
                        assert!((kab - kba).abs() <= 1e-9 * scale_k.max(kab.abs()));
                    }
                }
            }
        }
    }

    /// At rest the mixed element is the linear Taylor-Hood element: displacement block
    /// K(lambda = 0, mu), coupling B and pressure block -M (element::mixed_blocks).
    #[test]
    fn the_mixed_tangent_at_rest_is_the_linear_mixed_element() {
        let m = Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: 0.45,
        };
        for curved in [false, true] {
            let x = tet(curved);
            let a = element::stiffness_lame(&x, 0.0, m.mu());
            let (b, mm) = element::mixed_blocks(&x, m.lambda());
            let linear = crate::small_strain::mixed::saddle_element(&a, &b, &mm, 30, 4);
            let scale = linear.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for (name, law) in materials() {
                let law = law.with_small_strain(&m);
                let r = tet10_mixed(
                    &x,
                    &[[0.0; 3]; 10],
                    &[0.0; 4],
                    law.as_ref(),
                    m.lambda(),
                    true,
                )
                .unwrap();
                let worst = (0..34 * 34).fold(0.0f64, |w, k| {
                    // Entries of the coupling and pressure blocks are of other units: each
                    // block against its own scale.
                    let (row, col) = (k / 34, k % 34);
                    let s = if row < 30 && col < 30 {
                        scale
                    } else if row >= 30 && col >= 30 {
                        mm.iter().fold(0.0f64, |s, v| s.max(v.abs()))
                    } else {
                        b.iter().fold(0.0f64, |s, v| s.max(v.abs()))
                    };
                    w.max((r.tangent[k] - linear[k]).abs() / s)
                });
                println!("{name}: mixed tangent at rest vs the linear mixed element {worst:.1e}");
                assert!(worst < 1e-9, "{name}: {worst}");
                assert!(
                    r.force.iter().all(|f| f.abs() < 1e-9),
                    "{name}: a force at rest"
                );
            }
        }
    }

    /// At zero displacement the tangent is the linear element's stiffness (same E and nu).
    #[test]
    fn the_tangent_at_rest_is_the_linear_stiffness() {
        let m = Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: 0.45,
        };
        for curved in [false, true] {
            let x = tet(curved);
            let linear = element::stiffness(&x, &m);
            let scale = linear.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for (name, mat) in materials() {
                let r = tet10(&x, &[[0.0; 3]; 10], mat.as_ref(), true).unwrap();
                // No force at rest (the scale: stiffness times the element's 2 cm size).
                assert!(r.force_n.iter().all(|f| f.abs() < 1e-12 * scale * 0.02));
                let worst = r
                    .tangent
                    .iter()
                    .zip(&linear)
                    .fold(0.0f64, |s, (a, b)| s.max((a - b).abs() / scale));
                assert!(worst < 1e-12, "{name}: {worst}");
            }
        }
    }

    #[test]
    fn an_inverted_element_is_located() {
        let x = tet(false);
        // Push the apex through the base: det F < 0 everywhere.
        let mut u = [[0.0; 3]; 10];
        u[3][2] = -0.04;
        for e in [3, 4, 5] {
            u[4 + e][2] = -0.02;
        }
        let m = NeoHookean::from_linear(&Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: 0.45,
        });
        let err = tet10(&x, &u, &m, false).unwrap_err();
        assert!(err.det_f <= 0.0, "{err:?}");
    }

    /// The load stiffness against central differences of the face's normal integrals, on a
    /// curved, deformed face.
    #[test]
    fn the_load_stiffness_is_the_derivative_of_the_face_load() {
        let mut next = sequence(3);
        let corners = [
            [0.0, 0.0, 0.0],
            [0.03, 0.002, 0.001],
            [0.004, 0.025, -0.002],
        ];
        let mut x = [[0.0; 3]; 6];
        x[..3].copy_from_slice(&corners);
        for (e, (a, b)) in [(0, 1), (1, 2), (2, 0)].into_iter().enumerate() {
            for i in 0..3 {
                x[3 + e][i] = 0.5 * (corners[a][i] + corners[b][i]) + 0.002 * next();
            }
        }
        let k = face_normal_stiffness(&x);
        let scale = k.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        let h = 1e-7;
        let mut worst = 0.0f64;
        for col in 0..18 {
            let (mut xp, mut xm) = (x, x);
            xp[col / 3][col % 3] += h;
            xm[col / 3][col % 3] -= h;
            let (bp, bm) = (face_normal_integrals(&xp), face_normal_integrals(&xm));
            for row in 0..18 {
                let d = (bp[row / 3][row % 3] - bm[row / 3][row % 3]) / (2.0 * h);
                worst = worst.max((d - k[row * 18 + col]).abs() / scale);
            }
        }
        println!("load stiffness against differences: {worst:.1e} of the largest entry");
        // Measured 5.9e-11; held to 3x.
        assert!(worst < 2e-10, "{worst}");
    }
}
