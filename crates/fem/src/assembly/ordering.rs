//! The fill-reducing ordering of the factorisation: METIS or AMD on the node graph, each
//! node's unknowns kept together, mid-edge nodes next to their corners.

use crate::error::FemError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The fill-reducing ordering of the Cholesky factorisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Ordering {
    /// faer's approximate minimum degree.
    Amd,
    /// METIS nested dissection (the default: far less fill on 3D meshes than AMD), of the
    /// corner graph of quadratic elements ([`node_order`]).
    #[default]
    Metis,
    /// METIS nested dissection of the whole node graph: 7 % fewer factor values and 1.5 %
    /// fewer flops than [`Ordering::Metis`] on the default phantom, for ten times the
    /// ordering time (0.7 s against 0.06 s; `cargo bench --bench fe_compliance -- --nodes`).
    MetisNodes,
}

/// The ordering as the factorisation takes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fill {
    /// faer's AMD.
    Amd,
    /// A given permutation of the unknowns, `perm[new] = old`.
    Permutation(Vec<usize>),
}

/// METIS nested dissection of a mesh's nodes, `perm[new] = old`.
///
/// With `mid_edges` empty, METIS orders the node graph (nodes sharing an element). For
/// quadratic elements, `mid_edges[i]` names the two corners (local indices) of the element's
/// node `corners + i`, where `corners = element.len() - mid_edges.len()`. Then METIS orders
/// only the corner graph (6 510 of the 46 970 nodes of the default phantom, 12x faster), and
/// every mid-edge node goes just before the earlier-ordered of its two corners.
///
/// That keeps each nested-dissection separator a separator. An edge with one corner inside a
/// subdomain and one on its separator is eliminated with the subdomain, and its elements hold
/// only nodes of the subdomain and the separator. An edge on the separator goes with the
/// separator. The price is 5-7 % more factor values than ordering the node graph, and no
/// measurable numeric time (docs/benchmarks.md, "Ordering and assembly").
pub fn node_order(
    elements: &[Vec<usize>],
    nodes: usize,
    mid_edges: &[(usize, usize)],
) -> Result<Vec<usize>, FemError> {
    if mid_edges.is_empty() {
        return metis_order(elements, nodes);
    }
    let corners = |e: &[usize]| e.len().saturating_sub(mid_edges.len());
    // Compress the corner nodes to 0..nv.
    let mut vertex = vec![usize::MAX; nodes];
    let mut nv = 0;
    for e in elements {
        for &a in &e[..corners(e)] {
            if vertex[a] == usize::MAX {
                vertex[a] = nv;
                nv += 1;
            }
        }
    }
    let corner_graph: Vec<Vec<usize>> = elements
        .iter()
        .map(|e| e[..corners(e)].iter().map(|&a| vertex[a]).collect())
        .collect();
    let vertex_perm = metis_order(&corner_graph, nv)?;
    let mut position = vec![0usize; nv];
    for (new, &old) in vertex_perm.iter().enumerate() {
        position[old] = new;
    }
    // Each node's place: (the earlier corner's position, the later one's) for a mid-edge node;
    // (its own position, after all those) for a corner. The edges of a corner come just
    // before it: eliminated first, they have the lower degree (on the default phantom 0.5 %
    // fewer factor values than after it).
    let mut key = vec![(usize::MAX, 0usize); nodes];
    for e in elements {
        let c = corners(e);
        for &a in &e[..c] {
            key[a] = (position[vertex[a]], usize::MAX);
        }
        for (i, &(a, b)) in mid_edges.iter().enumerate() {
            let (pa, pb) = (position[vertex[e[a]]], position[vertex[e[b]]]);
            key[e[c + i]] = (pa.min(pb), pa.max(pb));
        }
    }
    let mut perm: Vec<usize> = (0..nodes).collect();
    // Nodes in no element (none in a valid mesh) go last, where they cost no fill.
    perm.sort_by_key(|&n| (key[n], n));
    Ok(perm)
}

/// METIS nested dissection of the graph of nodes sharing an element.
fn metis_order(elements: &[Vec<usize>], nodes: usize) -> Result<Vec<usize>, FemError> {
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    for e in elements {
        for &a in e {
            for &b in e {
                if a != b {
                    pairs.push((a as u32, b as u32));
                }
            }
        }
    }
    pairs.par_sort_unstable();
    pairs.dedup();
    let mut xadj = vec![0usize; nodes + 1];
    for &(a, _) in &pairs {
        xadj[a as usize + 1] += 1;
    }
    for i in 0..nodes {
        xadj[i + 1] += xadj[i];
    }
    let adjncy: Vec<usize> = pairs.iter().map(|&(_, b)| b as usize).collect();
    cuffsim_ordering::nested_dissection(&xadj, &adjncy)
        .map_err(|e| FemError::Solver(format!("ordering: {e}")))
}

/// The fill-reducing ordering of unknowns numbered per node: with METIS the nodes are ordered
/// ([`node_order`], on the corner graph where `mid_edges` names the mid-edge nodes) and each
/// node's unknowns (`unknowns(n)`, free ones only) follow together.
pub fn fill_for<I: Iterator<Item = usize>>(
    ordering: Ordering,
    elements: &[Vec<usize>],
    nodes: usize,
    mid_edges: &[(usize, usize)],
    unknowns: impl Fn(usize) -> I,
) -> Result<Fill, FemError> {
    Ok(match ordering {
        Ordering::Amd => Fill::Amd,
        Ordering::Metis | Ordering::MetisNodes => {
            // The whole node graph: as if the elements had no mid-edge nodes.
            let mid_edges = if ordering == Ordering::MetisNodes {
                &[][..]
            } else {
                mid_edges
            };
            let order = node_order(elements, nodes, mid_edges)?;
            Fill::Permutation(order.into_iter().flat_map(unknowns).collect())
        }
    })
}
