//! The factorisation's tuning knobs, one change at a time, on one matrix: the six-band
//! phantom's displacement-form stiffness (R = 55 mm, L = 200 mm, bone 15 mm, sliding ends,
//! E = 50 kPa, nu = 0.45, default preset, 126 700 unknowns). For each variant it prints the
//! ordering's time, the factor's stored values, its flops (CHOLMOD's definition, on the stored
//! pattern) and the numeric factorisation's time in interleaved rounds with their median, so
//! a slow moment of this shared machine falls on every variant alike.
//!
//! Variants: METIS on the whole node graph (the earlier ordering) and on the corner
//! graph (today's), then faer's supernode relaxation (`relax`, see faer's
//! `SymbolicSupernodalParams`) looser and tighter than its default, which is CHOLMOD's.
//!
//! Run: `cargo bench --bench factor_tuning [-- ROUNDS]` (3 rounds by default).

use cuffsim_fem::assembly::system::{ElementSystem, assemble_system};
use cuffsim_fem::assembly::{Fill, Method, factorize_relaxed, fill_for};
use cuffsim_fem::small_strain::solid::SolidSystem;
use cuffsim_fem::{Ordering, ReductionOptions, Supports};
use cuffsim_mesh::Preset;
use std::time::Instant;

mod common;
use common::{PHANTOM_MATERIAL, phantom_mesh};
use cuffsim_fem::assembly::Topology;

struct Variant {
    name: &'static str,
    ordering: Ordering,
    relax: Option<&'static [(usize, f64)]>,
}

const VARIANTS: [Variant; 6] = [
    Variant {
        name: "node graph, default relax",
        ordering: Ordering::MetisNodes,
        relax: None,
    },
    Variant {
        name: "corner graph, default relax",
        ordering: Ordering::Metis,
        relax: None,
    },
    Variant {
        name: "corner graph, relax x2",
        ordering: Ordering::Metis,
        relax: Some(&[(4, 1.0), (16, 0.8), (48, 0.2), (usize::MAX, 0.1)]),
    },
    Variant {
        name: "corner graph, relax /2",
        ordering: Ordering::Metis,
        relax: Some(&[(4, 1.0), (16, 0.4), (48, 0.05), (usize::MAX, 0.025)]),
    },
    Variant {
        name: "corner graph, relax x4",
        ordering: Ordering::Metis,
        relax: Some(&[(4, 1.0), (16, 0.8), (48, 0.4), (usize::MAX, 0.2)]),
    },
    Variant {
        name: "corner graph, no relax",
        ordering: Ordering::Metis,
        relax: Some(&[]),
    },
];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let rounds: usize = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .map_or(3, |a| a.parse().expect("ROUNDS is a number"));
    let mesh = phantom_mesh(Preset::Default);
    let m = [PHANTOM_MATERIAL];
    let system = SolidSystem::new(&mesh, &m, &Supports::plane_strain()).unwrap();
    let k = assemble_system(&system).unwrap();
    let elements: Vec<Vec<usize>> = mesh.tets.iter().map(|t| t.to_vec()).collect();
    let map = &system.dofs().map;
    let fills: Vec<(Fill, f64)> = VARIANTS
        .iter()
        .map(|v| {
            let t0 = Instant::now();
            let fill = fill_for(
                v.ordering,
                &elements,
                mesh.nodes.len(),
                system.mid_edges(),
                |n| (0..3).filter_map(move |c| map[3 * n + c]),
            )
            .unwrap();
            (fill, t0.elapsed().as_secs_f64())
        })
        .collect();
    let corners: std::collections::BTreeSet<usize> = mesh
        .tets
        .iter()
        .flat_map(|t| t[..4].iter().copied())
        .collect();
    println!(
        "{} unknowns, {} nodes, {} of them corners; {} rounds",
        k.nrows(),
        mesh.nodes.len(),
        corners.len(),
        rounds
    );
    let mut times = vec![Vec::new(); VARIANTS.len()];
    let mut sizes = vec![(0usize, 0.0f64); VARIANTS.len()];
    for round in 0..rounds {
        for (i, v) in VARIANTS.iter().enumerate() {
            let f = factorize_relaxed(
                &k,
                &fills[i].0,
                ReductionOptions::default().par,
                Method::Llt,
                v.relax,
            )
            .unwrap();
            println!(
                "  round {} {:<28} numeric {:6.2} s",
                round + 1,
                v.name,
                f.numeric_s
            );
            times[i].push(f.numeric_s);
            sizes[i] = (f.factor_values, f.factor_flops);
        }
    }
    println!(
        "{:<28} {:>8} {:>13} {:>8} {:>10} {:>8}",
        "variant", "order s", "factor vals", "GFLOP", "numeric s", "GFLOP/s"
    );
    for (i, v) in VARIANTS.iter().enumerate() {
        let t = median(times[i].clone());
        println!(
            "{:<28} {:>8.3} {:>13} {:>8.1} {:>10.2} {:>8.1}",
            v.name,
            fills[i].1,
            sizes[i].0,
            sizes[i].1 * 1e-9,
            t,
            sizes[i].1 * 1e-9 / t
        );
    }
}
