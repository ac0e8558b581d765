//! Nested-dissection orderings by METIS (`METIS_NodeND`, METIS 5 built from source by
//! `metis-sys`). For 3D finite-element matrices nested dissection gives far less fill than
//! minimum degree (CHOLMOD with METIS needed 116 M factor entries where AMD
//! needed 213 M on the same 144 k-unknown matrix), and the fill decides the factorisation time.
//!
//! The safe `metis` crate wraps only the partitioners, so this crate makes the one foreign call
//! itself; everything it hands to METIS is checked first.

/// Why an ordering could not be computed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OrderingError {
    /// The graph is malformed.
    #[error("invalid graph: {0}")]
    Graph(String),
    /// METIS returned an error status.
    #[error("METIS_NodeND failed with status {0}")]
    Metis(i32),
}

/// A nested-dissection ordering of the undirected graph in compressed form (`xadj` of length
/// n + 1, neighbours `adjncy[xadj[i]..xadj[i+1]]`, symmetric, without self loops). Returns
/// `perm` with `perm[new] = old`.
pub fn nested_dissection(xadj: &[usize], adjncy: &[usize]) -> Result<Vec<usize>, OrderingError> {
    let n = xadj
        .len()
        .checked_sub(1)
        .ok_or_else(|| OrderingError::Graph("xadj is empty".into()))?;
    if n == 0 {
        return Ok(Vec::new());
    }
    if xadj[0] != 0 || xadj[n] != adjncy.len() || xadj.windows(2).any(|w| w[1] < w[0]) {
        return Err(OrderingError::Graph(
            "xadj is not a valid offset array".into(),
        ));
    }
    if let Some(v) = adjncy.iter().find(|&&v| v >= n) {
        return Err(OrderingError::Graph(format!(
            "neighbour {v} out of range (n = {n})"
        )));
    }
    for i in 0..n {
        if adjncy[xadj[i]..xadj[i + 1]].contains(&i) {
            return Err(OrderingError::Graph(format!("vertex {i} has a self loop")));
        }
    }
    let to_idx = |v: usize| -> Result<metis_sys::idx_t, OrderingError> {
        metis_sys::idx_t::try_from(v)
            .map_err(|_| OrderingError::Graph(format!("{v} does not fit METIS' 32-bit index")))
    };
    let mut nv = to_idx(n)?;
    let mut x: Vec<metis_sys::idx_t> = xadj.iter().map(|&v| to_idx(v)).collect::<Result<_, _>>()?;
    let mut a: Vec<metis_sys::idx_t> = adjncy
        .iter()
        .map(|&v| to_idx(v))
        .collect::<Result<_, _>>()?;
    let mut options = [0 as metis_sys::idx_t; metis_sys::METIS_NOPTIONS as usize];
    let mut perm = vec![0 as metis_sys::idx_t; n];
    let mut iperm = vec![0 as metis_sys::idx_t; n];
    // SAFETY: METIS_SetDefaultOptions writes METIS_NOPTIONS entries into `options`, which has
    // exactly that length.
    let status = unsafe { metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr()) };
    if status != metis_sys::rstatus_et_METIS_OK {
        return Err(OrderingError::Metis(status));
    }
    // SAFETY: `x` has n + 1 offsets into `a` (checked above: monotone, in range, ending at
    // a.len()), every neighbour is < n, `perm` and `iperm` have n entries, `options` has
    // METIS_NOPTIONS entries, and a null `vwgt` means unit weights. METIS reads the graph and
    // writes only perm and iperm.
    let status = unsafe {
        metis_sys::METIS_NodeND(
            &mut nv,
            x.as_mut_ptr(),
            a.as_mut_ptr(),
            std::ptr::null_mut(),
            options.as_mut_ptr(),
            perm.as_mut_ptr(),
            iperm.as_mut_ptr(),
        )
    };
    if status != metis_sys::rstatus_et_METIS_OK {
        return Err(OrderingError::Metis(status));
    }
    let perm: Vec<usize> = perm.into_iter().map(|v| v as usize).collect();
    // A permutation: every index exactly once (METIS' contract, checked rather than trusted).
    let mut seen = vec![false; n];
    for &p in &perm {
        if p >= n || std::mem::replace(&mut seen[p], true) {
            return Err(OrderingError::Graph("METIS returned no permutation".into()));
        }
    }
    Ok(perm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orders_a_grid_graph_as_a_permutation_and_rejects_bad_graphs() {
        // A 20 x 20 grid.
        let k = 20;
        let mut xadj = vec![0];
        let mut adj = Vec::new();
        for i in 0..k {
            for j in 0..k {
                for (di, dj) in [(-1i32, 0i32), (1, 0), (0, -1), (0, 1)] {
                    let (a, b) = (i as i32 + di, j as i32 + dj);
                    if a >= 0 && b >= 0 && a < k as i32 && b < k as i32 {
                        adj.push((a as usize) * k + b as usize);
                    }
                }
                xadj.push(adj.len());
            }
        }
        let p = nested_dissection(&xadj, &adj).unwrap();
        let mut sorted = p.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..k * k).collect::<Vec<_>>());
        assert!(nested_dissection(&[0, 1], &[0]).is_err());
        assert!(nested_dissection(&[0, 1, 1], &[5]).is_err());
    }
}
