//! The mixed displacement-pressure (Taylor-Hood P2-P1) form of the 3D tissue problem, for
//! nearly incompressible tissue (nu near 0.5), where the pure-displacement P2 element begins
//! to lock. The pressure p = lambda div u lives on the vertices; the system
//! `[[A, B^T], [B, -M / lambda]]` is symmetric quasi-definite and is factorised as L D L^T
//! (faer's sparse LDL^T, same METIS ordering, each vertex's pressure next to its displacement).
//! Same outputs as the displacement form: C_ij = -b_i . phi_j with phi_j the displacement part.

use crate::FemError;
use crate::element::{self, Material};
use crate::solid::{
    Dofs, Factorization, Method, Options, SolveStats, Supports, TissueCompliance, factorize_with,
    fill_for, footprint_compliance, footprint_vectors, lower_triplets, number_dofs,
};
use cuffsim_mesh::TetMesh;
use faer::sparse::{SparseColMat, Triplet};
use rayon::prelude::*;
use std::time::Instant;

/// Poisson's ratio from which `compliance` uses the mixed form by default: soft tissue (0.45 to
/// 0.49) always gets it. On the six-band phantom at nu = 0.45 the displacement form is 0.6 %
/// off the converged band compliance and 6.7 % off the cross-talk, the mixed form 0.08 % and
/// 1 %, for 25 % more factorisation time.
pub const MIXED_FROM_NU: f64 = 0.4;

/// The element system `[[A, B^T], [B, -M]]` (row-major, nu + np square) of a displacement block
/// `a` (nu x nu), coupling `b` (np x nu) and pressure block `m` (np x np).
pub(crate) fn saddle_element(a: &[f64], b: &[f64], m: &[f64], nu: usize, np: usize) -> Vec<f64> {
    let n = nu + np;
    let mut k = vec![0.0; n * n];
    for r in 0..nu {
        k[r * n..r * n + nu].copy_from_slice(&a[r * nu..r * nu + nu]);
    }
    for c in 0..np {
        for d in 0..nu {
            k[(nu + c) * n + d] = b[c * nu + d];
            k[d * n + nu + c] = b[c * nu + d];
        }
        for q in 0..np {
            k[(nu + c) * n + nu + q] = -m[c * np + q];
        }
    }
    k
}

/// Solve for every footprint with `nv` pressure unknowns appended after the free
/// displacements (they carry no load), and split the solution: (C, displacement phi with
/// `comps` entries per node, vertex pressures).
pub(crate) fn mixed_footprint_compliance(
    fact: &Factorization,
    dofs: &Dofs,
    nv: usize,
    b: &[Vec<f64>],
) -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let mut map = dofs.map.clone();
    let n_disp = map.len();
    map.extend((0..nv).map(|v| Some(dofs.free + v)));
    let extended = Dofs {
        map,
        free: dofs.free + nv,
    };
    let b_ext: Vec<Vec<f64>> = b
        .iter()
        .map(|bj| {
            let mut v = bj.clone();
            v.resize(bj.len() + nv, 0.0);
            v
        })
        .collect();
    let (c, mut phi) = footprint_compliance(fact, &extended, &b_ext);
    let pressure = phi.iter_mut().map(|p| p.split_off(n_disp)).collect();
    (c, phi, pressure)
}

/// C of the footprints by the mixed formulation.
pub fn compliance(
    mesh: &TetMesh,
    materials: &[Material],
    supports: &Supports,
    options: &Options,
) -> Result<TissueCompliance, FemError> {
    crate::solid::check_materials(mesh, materials)?;
    let dofs = number_dofs(mesh, supports)?;
    let nv = mesh.vertices;
    let total = dofs.free + nv;
    let t0 = Instant::now();
    let triplets: Vec<Triplet<usize, usize, f64>> = (0..mesh.tets.len())
        .into_par_iter()
        .flat_map_iter(|e| {
            let t = &mesh.tets[e];
            let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
            let m = &materials[mesh.regions[e] as usize];
            let a = element::stiffness_lame(&x, 0.0, m.mu());
            let (b, mm) = element::mixed_blocks(&x, m.lambda());
            // The 34 x 34 element system: displacements (30) then corner pressures (4).
            let k = saddle_element(&a, &b, &mm, 30, 4);
            let idx: [Option<usize>; 34] = std::array::from_fn(|d| {
                if d < 30 {
                    dofs.map[3 * t[d / 3] + d % 3]
                } else {
                    Some(dofs.free + t[d - 30])
                }
            });
            lower_triplets(&idx, &k)
        })
        .collect();
    let k = SparseColMat::try_new_from_triplets(total, total, &triplets)
        .map_err(|e| FemError::Solver(format!("assembling the mixed matrix: {e:?}")))?;
    let assemble_s = t0.elapsed().as_secs_f64();
    let t_ord = Instant::now();
    let elements: Vec<Vec<usize>> = mesh.tets.iter().map(|t| t.to_vec()).collect();
    let map = &dofs.map;
    let free = dofs.free;
    // Each vertex's pressure right after its displacements.
    let fill = fill_for(options.ordering, &elements, mesh.nodes.len(), |n| {
        (0..3)
            .filter_map(move |c| map[3 * n + c])
            .chain((n < nv).then_some(free + n))
    })?;
    let ordering_s = t_ord.elapsed().as_secs_f64();
    let fact: Factorization = factorize_with(&k, &fill, options.par, Method::Ldlt)?;
    let t1 = Instant::now();
    let (c, phi, pressure) = mixed_footprint_compliance(&fact, &dofs, nv, &footprint_vectors(mesh));
    let solve_s = t1.elapsed().as_secs_f64();
    let nnz_k_lower = k.compute_nnz();
    Ok(TissueCompliance {
        c_m3_pa: c,
        phi,
        matrix: options.keep_matrix.then_some(k),
        pressure: Some(pressure),
        stats: SolveStats {
            nodes: mesh.nodes.len(),
            elements: mesh.tets.len(),
            dofs: 3 * mesh.nodes.len() + nv,
            free_dofs: total,
            nnz_k_lower,
            factor_values: fact.factor_values,
            ordering: options.ordering,
            formulation: crate::solid::Formulation::Mixed,
            factor_kind: fact.kind,
            assemble_s,
            ordering_s,
            symbolic_s: fact.symbolic_s,
            numeric_s: fact.numeric_s,
            solve_s,
        },
    })
}

/// Internal nodal forces `A u + B^T p` (3 x nodes) of a mixed solution (displacement `u`, 3 x
/// nodes, vertex pressures `p`): at supported unknowns these are the reactions.
pub fn internal_forces(mesh: &TetMesh, materials: &[Material], u: &[f64], p: &[f64]) -> Vec<f64> {
    let mut f = vec![0.0; u.len()];
    for (e, t) in mesh.tets.iter().enumerate() {
        let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
        let m = &materials[mesh.regions[e] as usize];
        let a = element::stiffness_lame(&x, 0.0, m.mu());
        let (b, _) = element::mixed_blocks(&x, m.lambda());
        for r in 0..30 {
            let g = 3 * t[r / 3] + r % 3;
            f[g] += (0..30)
                .map(|c| a[r * 30 + c] * u[3 * t[c / 3] + c % 3])
                .sum::<f64>()
                + (0..4).map(|c| b[c * 30 + r] * p[t[c]]).sum::<f64>();
        }
    }
    f
}
