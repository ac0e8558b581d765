//! Stress at sample points (the superficial and deep veins of docs/model.md section 5).
//!
//! A point is located in the element whose isoparametric map reaches it (bounding-box test,
//! then Newton's method on x(xi) = p); the stress is D eps(u_h) of that element's quadratic
//! field at the point's local coordinates. The finite-element stress is discontinuous between
//! elements; a point on a shared face takes the first element found. The mean pressure
//! -tr(sigma)/3 is a tissue stress, not a transmural venous pressure.

use crate::small_strain::element::{self, Material};
use cuffsim_mesh::{TetMesh, p2};
use serde::Serialize;

/// Where a point lies.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Location {
    /// Element index.
    pub element: usize,
    /// Local coordinates in it.
    pub local: [f64; 3],
}

/// Locate a point, or `None` if it is outside the mesh.
pub fn locate(mesh: &TetMesh, p: [f64; 3]) -> Option<Location> {
    for (e, t) in mesh.tets.iter().enumerate() {
        let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for n in &x {
            for i in 0..3 {
                lo[i] = lo[i].min(n[i]);
                hi[i] = hi[i].max(n[i]);
            }
        }
        let pad: f64 = (0..3).map(|i| hi[i] - lo[i]).fold(0.0, f64::max) * 0.05;
        if (0..3).any(|i| p[i] < lo[i] - pad || p[i] > hi[i] + pad) {
            continue;
        }
        let mut xi = [0.25; 3];
        for _ in 0..30 {
            let n = p2::shape(xi);
            let mut r = [0.0; 3];
            for a in 0..10 {
                for i in 0..3 {
                    r[i] += n[a] * x[a][i];
                }
            }
            for i in 0..3 {
                r[i] = p[i] - r[i];
            }
            let (j, det) = p2::jacobian(&x, xi);
            let inv = p2::inv3(&j, det);
            let d: [f64; 3] = std::array::from_fn(|k| (0..3).map(|i| inv[k][i] * r[i]).sum());
            for k in 0..3 {
                xi[k] += d[k];
            }
            if d.iter().map(|v| v.abs()).fold(0.0, f64::max) < 1e-13 {
                break;
            }
        }
        let l = p2::barycentric(xi);
        if l.iter().all(|&v| v >= -1e-9) {
            return Some(Location {
                element: e,
                local: xi,
            });
        }
    }
    None
}

/// Stress (Voigt: xx, yy, zz, yz, xz, xy; Pa per Pa of footprint pressure) at a located point
/// for each unit-load field `phi[j]` (3 x nodes). With the mixed formulation's pressures
/// (numbered by [`crate::small_strain::mixed::pressure_dofs`])
/// the volumetric part is taken from them (`sigma = 2 mu eps + p I`), not from lambda div u,
/// which is what the mixed form leaves inaccurate near nu = 0.5.
pub fn stresses(
    mesh: &TetMesh,
    materials: &[Material],
    phi: &[Vec<f64>],
    pressure: Option<&[Vec<f64>]>,
    at: &Location,
) -> Vec<[f64; 6]> {
    let t = &mesh.tets[at.element];
    let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
    let m = &materials[mesh.regions[at.element] as usize];
    // The element's own corner pressures (discontinuous across regions).
    let corner_p = pressure
        .map(|_| crate::small_strain::mixed::pressure_dofs(mesh, materials).corner[at.element]);
    let l = cuffsim_mesh::p2::barycentric(at.local);
    phi.iter()
        .enumerate()
        .map(|(j, u)| {
            let ue: [[f64; 3]; 10] =
                std::array::from_fn(|a| [u[3 * t[a]], u[3 * t[a] + 1], u[3 * t[a] + 2]]);
            let eps = element::strain(&x, &ue, at.local);
            match pressure {
                None => m.stress(&eps),
                Some(p) => {
                    let cp = corner_p.expect("pressures come with their numbering");
                    let pv: f64 = (0..4).map(|c| l[c] * p[j][cp[c]]).sum();
                    let mu = m.mu();
                    [
                        2.0 * mu * eps[0] + pv,
                        2.0 * mu * eps[1] + pv,
                        2.0 * mu * eps[2] + pv,
                        mu * eps[3],
                        mu * eps[4],
                        mu * eps[5],
                    ]
                }
            }
        })
        .collect()
}

/// Mean pressure -tr(sigma)/3 of a Voigt stress.
pub fn mean_pressure(s: &[f64; 6]) -> f64 {
    -(s[0] + s[1] + s[2]) / 3.0
}
