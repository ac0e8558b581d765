//! From geometry to the compliance matrix of the six-band phantom (R = 55 mm, L = 200 mm, bone
//! 15 mm, sliding ends, E = 50 kPa, nu = 0.45) at the three mesh presets, with AMD and METIS
//! orderings (METIS on the corner graph, the default; `--nodes`: also on the whole node graph,
//! the earlier ordering). Prints unknowns, nonzeros of K and L, the factorisation's flops (on the stored
//! pattern, CHOLMOD's definition) and the GFLOP/s its numeric phase achieved, and the time of
//! every stage.
//!
//! Run: `cargo bench --bench fe_compliance [-- coarse default fine] [-- --amd] [-- --nodes]
//! [-- --mixed]`
//! (`--mixed`: also the Taylor-Hood mixed form, LDL^T).

use cuffsim_fem::{Formulation, Ordering, ReductionOptions, Supports, compliance};
use cuffsim_mesh::Preset;
use std::time::Instant;

mod common;
use common::{PHANTOM_MATERIAL, peak_rss_mb, phantom_mesh};

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let mut orderings = vec![Ordering::Metis];
    if std::env::args().any(|a| a == "--amd") {
        orderings.insert(0, Ordering::Amd);
    }
    if std::env::args().any(|a| a == "--nodes") {
        orderings.push(Ordering::MetisNodes);
    }
    let formulations = if std::env::args().any(|a| a == "--mixed") {
        vec![Formulation::Displacement, Formulation::Mixed]
    } else {
        vec![Formulation::Displacement]
    };
    let presets: Vec<Preset> = if args.is_empty() {
        vec![Preset::Coarse, Preset::Default, Preset::Fine]
    } else {
        args.iter()
            .map(|a| match a.as_str() {
                "coarse" => Preset::Coarse,
                "default" => Preset::Default,
                "fine" => Preset::Fine,
                other => panic!("unknown preset {other}"),
            })
            .collect()
    };
    let s = Supports::plane_strain();
    println!(
        "{:>8} {:>18} {:>9} {:>11} {:>12} {:>9} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9}",
        "preset",
        "order",
        "unknowns",
        "nnz K low",
        "factor vals",
        "GFLOP",
        "GFLOP/s",
        "mesh s",
        "asm s",
        "order s",
        "symb s",
        "num s",
        "solve s",
        "total s",
        "peak MB"
    );
    for p in presets {
        for (&ordering, &formulation) in orderings
            .iter()
            .flat_map(|o| formulations.iter().map(move |f| (o, f)))
        {
            let t0 = Instant::now();
            let mesh = phantom_mesh(p);
            let mesh_s = t0.elapsed().as_secs_f64();
            let c = compliance(
                &mesh,
                &[PHANTOM_MATERIAL],
                &s,
                &ReductionOptions {
                    ordering,
                    formulation,
                    ..ReductionOptions::default()
                },
            )
            .unwrap();
            let st = c.stats;
            println!(
                "{:>8} {:>18} {:>9} {:>11} {:>12} {:>9.1} {:>7.1} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>9.0}",
                format!("{p:?}").to_lowercase(),
                format!("{ordering:?}/{formulation:?}")
                    .to_lowercase()
                    .replace("displacement", "disp"),
                st.free_dofs,
                st.nnz_k_lower,
                st.factor_values,
                st.factor_flops * 1e-9,
                st.factor_flops * 1e-9 / st.numeric_s,
                mesh_s,
                st.assemble_s,
                st.ordering_s,
                st.symbolic_s,
                st.numeric_s,
                st.solve_s,
                t0.elapsed().as_secs_f64(),
                peak_rss_mb()
            );
        }
    }
}
