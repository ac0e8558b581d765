//! The largest principal strain of a reduced tissue over a run: where the small-strain model
//! stops being trustworthy (docs/model.md section 5; a study warns above 10 %).
//!
//! The strain of the run is `eps(x, t) = sum_j z_j(t) eps_j(x)`, with `eps_j` the strain of the
//! unit load on footprint j and `z(t)` the elastic loads. It is sampled at every node of every
//! element (the element's own field there, since strains jump between elements): the strain of
//! a straight-sided P2 element is linear, and the largest principal magnitude (a convex
//! function of the tensor) of a linear field is reached at a corner, so the nodes bound the
//! element's interior and its quadrature points. Curved skin elements are close to that.
//! Sampling only the centroids under-reported it: 1.24e-5 /Pa against 1.71e-5 /Pa at the nodes
//! on the coarse phantom under a unit pressure on band 4.

use crate::small_strain::element;
use cuffsim_mesh::TetMesh;
use cuffsim_mesh::axisym::AxisymMesh;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// One sample point: where it is and its strain (Voigt, engineering shears: xx, yy, zz, yz,
/// xz, xy) per unit load on each footprint.
#[derive(Debug, Clone)]
pub struct StrainSample {
    /// Position, m.
    pub position_m: [f64; 3],
    /// Strain per pascal on footprint j, 1/Pa.
    pub per_load: Vec<[f64; 6]>,
}

/// The largest principal strain magnitude found, and where and when.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StrainPeak {
    /// Largest |principal strain|, dimensionless.
    pub strain: f64,
    /// Where, m (3D; an axisymmetric point at angle 0).
    pub position_m: [f64; 3],
    /// Which of the load sets it came from (the sample time's index in the caller's list).
    pub load_index: usize,
}

/// Eigenvalues of a symmetric 3 x 3 tensor given in Voigt form with engineering shears
/// (Smith's trigonometric closed form).
pub fn principal_strains(e: &[f64; 6]) -> [f64; 3] {
    let (a, b, c) = (e[0], e[1], e[2]);
    let (d, f, g) = (0.5 * e[3], 0.5 * e[4], 0.5 * e[5]); // tensor yz, xz, xy
    let p1 = d * d + f * f + g * g;
    let q = (a + b + c) / 3.0;
    if p1 <= 1e-30 * (a * a + b * b + c * c).max(f64::MIN_POSITIVE) {
        return [a, b, c];
    }
    let p2 = (a - q).powi(2) + (b - q).powi(2) + (c - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    // B = (A - q I) / p, r = det(B) / 2.
    let (ba, bb, bc) = ((a - q) / p, (b - q) / p, (c - q) / p);
    let (bd, bf, bg) = (d / p, f / p, g / p);
    let det = ba * (bb * bc - bd * bd) - bg * (bg * bc - bd * bf) + bf * (bg * bd - bb * bf);
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let l1 = q + 2.0 * p * phi.cos();
    let l3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    [l1, 3.0 * q - l1 - l3, l3]
}

/// The Frobenius norm of the strain tensor: an upper bound of its largest |eigenvalue|.
fn tensor_norm(e: &[f64; 6]) -> f64 {
    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + 0.5 * (e[3] * e[3] + e[4] * e[4] + e[5] * e[5]))
        .sqrt()
}

/// The strain samples of one 10-node tetrahedron, each with the element's own strain there,
/// for every unit-load field `phi` (3 per node): its ten nodes, or for a straight-sided
/// element ([`element::is_straight`]) its four corners. A straight P2 element's strain is
/// linear, so at a mid-edge node it is the mean of the edge's corners', and the largest
/// principal magnitude (convex in the tensor) there is at most the larger corner's: the
/// corners give the element's largest strain for a quarter of the mid-edge nodes' work.
pub fn tet_samples(mesh: &TetMesh, phi: &[Vec<f64>], element_index: usize) -> Vec<StrainSample> {
    let t = &mesh.tets[element_index];
    let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
    let nodes = if element::is_straight(&x) { 4 } else { 10 };
    let ue: Vec<[[f64; 3]; 10]> = phi
        .iter()
        .map(|u| std::array::from_fn(|a| [u[3 * t[a]], u[3 * t[a] + 1], u[3 * t[a] + 2]]))
        .collect();
    cuffsim_mesh::p2::NODES[..nodes]
        .iter()
        .zip(&x)
        .map(|(xi, pos)| {
            let (g, _) = element::gradients(&x, *xi);
            StrainSample {
                position_m: *pos,
                per_load: (ue.iter())
                    .map(|u| element::strain_from_gradients(&g, u))
                    .collect(),
            }
        })
        .collect()
}

/// The strain samples of one axisymmetric 6-node triangle: its six nodes, as 3D strains at
/// angle 0 (xx = e_rr, yy = e_tt, zz = e_zz, xz = g_rz), `phi` with 2 unknowns per node.
pub fn axisym_samples(
    mesh: &AxisymMesh,
    phi: &[Vec<f64>],
    element_index: usize,
) -> Vec<StrainSample> {
    const LOCAL: [[f64; 2]; 6] = crate::small_strain::axisym::TRI6_NODES;
    let t = &mesh.tris[element_index];
    let x: [[f64; 2]; 6] = std::array::from_fn(|i| mesh.nodes[t[i]]);
    LOCAL
        .iter()
        .zip(&x)
        .map(|(p, pos)| StrainSample {
            position_m: [pos[0], 0.0, pos[1]],
            per_load: phi
                .iter()
                .map(|u| {
                    let ue: [[f64; 2]; 6] = std::array::from_fn(|a| [u[2 * t[a]], u[2 * t[a] + 1]]);
                    let [err, ezz, ett, grz] = crate::small_strain::axisym::strain_at(&x, &ue, *p);
                    [err, ett, ezz, 0.0, grz, 0.0]
                })
                .collect(),
        })
        .collect()
}

/// A bound computed in floating point is raised by this factor before it prunes, so that its
/// rounding (and the eigenvalues') can never drop a candidate that reaches the peak.
const BOUND_MARGIN: f64 = 1.0 + 1e-12;

/// The best candidate so far: its strain and its place in the search order (element, sample,
/// load set), the first in that order among equal strains.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    strain: f64,
    order: (usize, usize, usize),
    position_m: [f64; 3],
}

impl Candidate {
    /// True when `self` beats `other`: a larger strain, or an equal one earlier in the order.
    fn beats(&self, other: &Option<Candidate>) -> bool {
        other.is_none_or(|o| {
            self.strain > o.strain || (self.strain == o.strain && self.order < o.order)
        })
    }
}

/// The better of two candidates ([`Candidate::beats`]).
fn better(a: Option<Candidate>, b: Option<Candidate>) -> Option<Candidate> {
    match b {
        Some(c) if c.beats(&a) => b,
        _ => a,
    }
}

/// The largest strain found so far by any thread (non-negative: its bits order as the
/// values do).
struct Found(AtomicU64);

impl Found {
    fn get(&self) -> f64 {
        f64::from_bits(self.0.load(Ordering::Relaxed))
    }
    fn raise(&self, strain: f64) {
        self.0.fetch_max(strain.to_bits(), Ordering::Relaxed);
    }
}

/// The largest |principal strain| over `elements` elements' samples (`samples_of(e)`) and the
/// load sets `loads` (each a load per footprint, Pa): the first in the order (element,
/// sample, load set) among equal ones, whichever order the threads take. Exact, with the
/// work pruned by bounds that cannot fall below the strain they stand for: a sample's
/// strain under load set i is at most `sum_j |z_ij| |eps_j|` (the tensors' Frobenius norms),
/// and a tensor's eigenvalues at most its Frobenius norm; a sample or a load set whose bound
/// is below the largest strain found so far (by any thread) is passed over, and the
/// eigenvalues are computed only for the rest. `None` when there are no samples or no loads.
pub fn peak_strain(
    elements: usize,
    samples_of: impl Fn(usize) -> Vec<StrainSample> + Sync,
    loads: &[Vec<f64>],
) -> Option<StrainPeak> {
    let footprints = loads.first()?.len();
    let abs_loads: Vec<f64> = loads.iter().flatten().map(|z| z.abs()).collect();
    let found = Found(AtomicU64::new(0f64.to_bits()));
    let best = (0..elements)
        .into_par_iter()
        .with_min_len(64)
        .fold(
            || None,
            |mut best: Option<Candidate>, e| {
                for (s_index, s) in samples_of(e).iter().enumerate() {
                    let norms: Vec<f64> = s.per_load.iter().map(tensor_norm).collect();
                    for (i, z) in loads.iter().enumerate() {
                        let abs_z = &abs_loads[i * footprints..(i + 1) * footprints];
                        let bound: f64 = abs_z.iter().zip(&norms).map(|(z, n)| z * n).sum();
                        if bound * BOUND_MARGIN < found.get() {
                            continue;
                        }
                        let mut eps = [0.0; 6];
                        for (ej, zj) in s.per_load.iter().zip(z) {
                            for q in 0..6 {
                                eps[q] += zj * ej[q];
                            }
                        }
                        if tensor_norm(&eps) * BOUND_MARGIN < found.get() {
                            continue;
                        }
                        let m = principal_strains(&eps)
                            .iter()
                            .fold(0.0f64, |m, v| m.max(v.abs()));
                        let candidate = Candidate {
                            strain: m,
                            order: (e, s_index, i),
                            position_m: s.position_m,
                        };
                        if candidate.beats(&best) {
                            best = Some(candidate);
                            found.raise(m);
                        }
                    }
                }
                best
            },
        )
        .reduce(|| None, better)?;
    Some(StrainPeak {
        strain: best.strain,
        position_m: best.position_m,
        load_index: best.order.2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn principal_strains_of_a_rotated_diagonal_tensor() {
        // diag(3, 1, -2) rotated about z by 30 degrees.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let (l1, l2) = (3.0, 1.0);
        let xx = l1 * c * c + l2 * s * s;
        let yy = l1 * s * s + l2 * c * c;
        let xy = (l1 - l2) * c * s;
        let mut p = principal_strains(&[xx, yy, -2.0, 0.0, 0.0, 2.0 * xy]);
        p.sort_by(f64::total_cmp);
        for (a, b) in p.iter().zip([-2.0, 1.0, 3.0]) {
            assert!((a - b).abs() < 1e-12, "{p:?}");
        }
    }

    /// A straight element's corners hold its largest strain: on a mesh of straight and curved
    /// (skin) elements under random unit-load fields, the peak over the samples
    /// [`tet_samples`] keeps equals the peak over all ten nodes of every element, computed
    /// here from the element's gradients at each node.
    #[test]
    fn the_corners_of_a_straight_element_hold_its_largest_strain() {
        let bone = Some(cuffsim_mesh::Bone {
            radius_m: 0.012,
            offset_m: [0.0, 0.0],
        });
        let g = cuffsim_mesh::LimbGeometry::cylinder(0.05, 0.1, bone);
        let mesh =
            cuffsim_mesh::mesh_limb(&g, &cuffsim_mesh::Footprint::tile(0.1, 2), 0.02).unwrap();
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let phi: Vec<Vec<f64>> = (0..2)
            .map(|_| (0..3 * mesh.nodes.len()).map(|_| 1e-3 * rnd()).collect())
            .collect();
        let loads: Vec<Vec<f64>> = (0..5).map(|_| vec![rnd(), rnd()]).collect();
        let straight = (0..mesh.tets.len())
            .filter(|&e| {
                element::is_straight(&std::array::from_fn(|i| mesh.nodes[mesh.tets[e][i]]))
            })
            .count();
        assert!(
            straight > 0 && straight < mesh.tets.len(),
            "{straight} of {}",
            mesh.tets.len()
        );
        let kept = peak_strain(mesh.tets.len(), |e| tet_samples(&mesh, &phi, e), &loads).unwrap();
        let mut every_node = 0.0f64;
        for t in &mesh.tets {
            let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
            for xi in &cuffsim_mesh::p2::NODES {
                let (g, _) = element::gradients(&x, *xi);
                for z in &loads {
                    let u: [[f64; 3]; 10] = std::array::from_fn(|a| {
                        std::array::from_fn(|c| {
                            (0..2).map(|j| z[j] * phi[j][3 * t[a] + c]).sum::<f64>()
                        })
                    });
                    let eps = element::strain_from_gradients(&g, &u);
                    every_node = principal_strains(&eps)
                        .iter()
                        .fold(every_node, |m, v| m.max(v.abs()));
                }
            }
        }
        // The two sum the loads before and after the strain: equal to rounding.
        assert!(
            (kept.strain - every_node).abs() <= 1e-12 * every_node,
            "{} against {every_node}",
            kept.strain
        );
    }

    #[test]
    fn the_pruned_search_finds_the_same_peak_as_every_combination() {
        // 50 samples of 3 loads, 7 load sets, from a fixed pseudo-random sequence.
        let mut seed = 99u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let samples: Vec<StrainSample> = (0..50)
            .map(|i| StrainSample {
                position_m: [i as f64, 0.0, 0.0],
                per_load: (0..3).map(|_| std::array::from_fn(|_| rnd())).collect(),
            })
            .collect();
        let loads: Vec<Vec<f64>> = (0..7)
            .map(|_| (0..3).map(|_| 10.0 * rnd()).collect())
            .collect();
        let peak = peak_strain(10, |e| samples[5 * e..5 * e + 5].to_vec(), &loads).unwrap();
        let mut brute = 0.0f64;
        for s in &samples {
            for z in &loads {
                let eps: [f64; 6] =
                    std::array::from_fn(|q| (0..3).map(|j| z[j] * s.per_load[j][q]).sum());
                brute = principal_strains(&eps)
                    .iter()
                    .fold(brute, |m, v| m.max(v.abs()));
            }
        }
        assert_eq!(peak.strain, brute);
    }
}
