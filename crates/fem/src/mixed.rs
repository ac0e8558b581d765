//! The mixed displacement-pressure (Taylor-Hood P2-P1) form of the 3D tissue problem, for
//! nearly incompressible tissue (nu near 0.5), where the pure-displacement P2 element begins
//! to lock. The pressure p = lambda div u lives on the vertices, one unknown per region at a
//! vertex where regions meet ([`PressureDofs`]); the system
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

/// Refuse materials the mixed form cannot take: its pressure block is `-M / lambda`, and
/// lambda = E nu / ((1 + nu)(1 - 2 nu)) is 0 at nu = 0 and negative below, where the system is
/// singular or no longer quasi-definite. The form is for nearly incompressible tissue; the
/// displacement form is exact and locking-free there.
pub fn check_mixed_materials(materials: &[Material]) -> Result<(), FemError> {
    match materials.iter().position(|m| !(m.poisson_ratio > 0.0)) {
        Some(r) => Err(FemError::Material(format!(
            "the mixed form needs nu > 0 (its pressure block is -M / lambda, and lambda = 0 at \
             nu = 0), but material {} has nu = {}: use the displacement form, which is \
             locking-free at this nu",
            r + 1,
            materials[r].poisson_ratio
        ))),
        None => Ok(()),
    }
}

/// The pressure unknowns of the mixed form. p = lambda div u jumps where the material jumps
/// (lambda, or div u where mu does), so the pressure is continuous inside each material and
/// discontinuous across interfaces between different materials: one unknown per vertex per
/// material that meets it (regions of equal materials share theirs). On a one-material mesh
/// unknown v is vertex v; a vertex where several materials meet keeps v for the
/// lowest-numbered one and gets new unknowns, numbered after the vertices, for the others.
#[derive(Debug, Clone, PartialEq)]
pub struct PressureDofs {
    /// The pressure unknown of each element's four corners.
    pub corner: Vec<[usize; 4]>,
    /// The pressure unknowns at each vertex (one per region meeting it).
    pub at_vertex: Vec<Vec<usize>>,
    /// Number of pressure unknowns.
    pub count: usize,
}

/// Number the pressure unknowns of `mesh` with the `materials` of its regions
/// ([`PressureDofs`]).
pub fn pressure_dofs(mesh: &TetMesh, materials: &[Material]) -> PressureDofs {
    let nv = mesh.vertices;
    // Each region's material class: the first region with an equal material.
    let class: Vec<u32> = (0..materials.len())
        .map(|r| {
            materials
                .iter()
                .position(|m| *m == materials[r])
                .unwrap_or(r) as u32
        })
        .collect();
    let element_class: Vec<u32> = mesh
        .regions
        .iter()
        .map(|&r| class.get(r as usize).copied().unwrap_or(r))
        .collect();
    // The material classes meeting each vertex, sorted.
    let mut regions: Vec<Vec<u32>> = vec![Vec::new(); nv];
    for (t, &r) in mesh.tets.iter().zip(&element_class) {
        for &v in &t[..4] {
            if let Err(at) = regions[v].binary_search(&r) {
                regions[v].insert(at, r);
            }
        }
    }
    let mut count = nv;
    let mut at_vertex: Vec<Vec<usize>> = Vec::with_capacity(nv);
    for (v, rs) in regions.iter().enumerate() {
        let mut ids = vec![v];
        for _ in 1..rs.len() {
            ids.push(count);
            count += 1;
        }
        at_vertex.push(ids);
    }
    let corner = mesh
        .tets
        .iter()
        .zip(&element_class)
        .map(|(t, r)| {
            std::array::from_fn(|c| {
                let v = t[c];
                let k = regions[v]
                    .binary_search(r)
                    .expect("the element's material meets its vertex");
                at_vertex[v][k]
            })
        })
        .collect();
    PressureDofs {
        corner,
        at_vertex,
        count,
    }
}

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
    check_mixed_materials(materials)?;
    let dofs = number_dofs(mesh, supports)?;
    let pd = pressure_dofs(mesh, materials);
    let np = pd.count;
    let total = dofs.free + np;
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
                    Some(dofs.free + pd.corner[e][d - 30])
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
    // Each vertex's pressures right after its displacements.
    let at_vertex = &pd.at_vertex;
    let fill = fill_for(options.ordering, &elements, mesh.nodes.len(), |n| {
        (0..3).filter_map(move |c| map[3 * n + c]).chain(
            at_vertex
                .get(n)
                .into_iter()
                .flatten()
                .map(move |&p| free + p),
        )
    })?;
    let ordering_s = t_ord.elapsed().as_secs_f64();
    let fact: Factorization = factorize_with(&k, &fill, options.par, Method::Ldlt)?;
    let t1 = Instant::now();
    let (c, phi, pressure) = mixed_footprint_compliance(&fact, &dofs, np, &footprint_vectors(mesh));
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
            dofs: 3 * mesh.nodes.len() + np,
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
/// nodes, pressures `p` numbered by [`pressure_dofs`]): at supported unknowns these are the
/// reactions.
pub fn internal_forces(mesh: &TetMesh, materials: &[Material], u: &[f64], p: &[f64]) -> Vec<f64> {
    let pd = pressure_dofs(mesh, materials);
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
                + (0..4)
                    .map(|c| b[c * 30 + r] * p[pd.corner[e][c]])
                    .sum::<f64>();
        }
    }
    f
}
