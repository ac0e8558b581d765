//! A single-precision factor of the phantom's stiffness matrix against the double-precision
//! one: the numeric factorisation's time and GFLOP/s in f64 and in f32 on the same matrix and
//! symbolic analysis, the factor's memory, and the six solves of the compliance in double
//! precision by iterative refinement on the f32 factor (residuals in f64): its steps and its
//! error against the f64 solve. The measurement the mixed-precision design starts from; both
//! factorisations use faer's AMD ordering here (the library's METIS ordering needs the mesh's
//! numbering), so compare the two columns with each other, not with `fe_compliance`.
//!
//! Run: `cargo bench --bench mixed_precision [-- coarse|default|fine]`.

#[path = "common/mod.rs"]
mod common;

use common::{PHANTOM_MATERIAL, phantom_mesh};
use cuffsim_fem::assembly::factor::{Method, factor_flops, factorize_numeric};
use cuffsim_fem::{Formulation, ReductionOptions, Supports, compliance};
use cuffsim_mesh::Preset;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::SparseColMat;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::{Conj, Mat, Par, Side};
use rayon::prelude::*;
use std::time::Instant;

/// y = K x for the symmetric K stored as its lower triangle, in f64.
fn symmetric_product(k: &SparseColMat<usize, f64>, x: &[f64], y: &mut [f64]) {
    y.fill(0.0);
    let (cols, rows, vals) = (k.col_ptr(), k.row_idx(), k.val());
    for j in 0..k.ncols() {
        for p in cols[j]..cols[j + 1] {
            let (i, a) = (rows[p], vals[p]);
            y[i] += a * x[j];
            if i != j {
                y[j] += a * x[i];
            }
        }
    }
}

/// The numeric L L^T of `k` (values of type T) on `symbolic` by the library's factorisation,
/// its time, s.
fn factor<T: faer::traits::ComplexField>(
    symbolic: &SymbolicCholesky<usize>,
    k: &SparseColMat<usize, T>,
    par: Par,
) -> (Vec<T>, f64) {
    let mut values = vec![T::zero_impl(); symbolic.len_val()];
    let seconds = factorize_numeric(symbolic, &mut values, k, par, Method::Llt)
        .expect("the phantom's K is positive definite");
    (values, seconds)
}

fn solve<T: faer::traits::ComplexField>(
    symbolic: &SymbolicCholesky<usize>,
    values: &[T],
    rhs: &mut Mat<T>,
    par: Par,
) {
    let llt = LltRef::new(symbolic, values);
    let mut mem = MemBuffer::new(symbolic.solve_in_place_scratch::<T>(rhs.ncols(), par));
    llt.solve_in_place_with_conj(Conj::No, rhs.as_mut(), par, MemStack::new(&mut mem));
}

/// The phantom's stiffness matrix at `preset` (displacement form, free unknowns, lower
/// triangle).
fn phantom_matrix(preset: Preset) -> SparseColMat<usize, f64> {
    let options = ReductionOptions {
        formulation: Formulation::Displacement,
        keep_matrix: true,
        ..ReductionOptions::default()
    };
    let mesh = phantom_mesh(preset);
    let c = compliance(
        &mesh,
        &[PHANTOM_MATERIAL],
        &Supports::plane_strain(),
        &options,
    )
    .unwrap();
    c.matrix.expect("kept")
}

/// Six right-hand sides: smooth fields through K, so each answer is known to rounding.
fn right_hand_sides(k: &SparseColMat<usize, f64>, columns: usize) -> Mat<f64> {
    let n = k.nrows();
    let mut b = Mat::<f64>::zeros(n, columns);
    let mut y = vec![0.0; n];
    for j in 0..columns {
        let x: Vec<f64> = (0..n)
            .map(|i| ((i * (j + 1)) as f64 * 1e-3).sin() * 1e-3)
            .collect();
        symmetric_product(k, &x, &mut y);
        for i in 0..n {
            b[(i, j)] = y[i];
        }
    }
    b
}

/// The largest 2-norm of the columns of `m`.
fn largest_norm(m: &Mat<f64>) -> f64 {
    (0..m.ncols())
        .map(|j| {
            (0..m.nrows())
                .map(|i| m[(i, j)].powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

/// The refinement: x = 0, r = b; repeat dx = L^-T L^-1 r on the f32 factor, x += dx,
/// r = b - K x in f64 (a right-hand side per thread), until r is 1e-13 of b. The answer and
/// its steps.
fn refine(
    symbolic: &SymbolicCholesky<usize>,
    factor32: &[f32],
    k: &SparseColMat<usize, f64>,
    b: &Mat<f64>,
    par: Par,
) -> (Mat<f64>, usize) {
    let (n, columns) = (b.nrows(), b.ncols());
    let mut x = Mat::<f64>::zeros(n, columns);
    let mut r = b.clone();
    let norm_b = largest_norm(b);
    let mut steps = 0;
    for _ in 0..30 {
        steps += 1;
        let mut d = Mat::<f32>::from_fn(n, columns, |i, j| r[(i, j)] as f32);
        solve(symbolic, factor32, &mut d, par);
        for j in 0..columns {
            for i in 0..n {
                x[(i, j)] += d[(i, j)] as f64;
            }
        }
        let residuals: Vec<Vec<f64>> = (0..columns)
            .into_par_iter()
            .map(|j| {
                let xj: Vec<f64> = (0..n).map(|i| x[(i, j)]).collect();
                let mut kx = vec![0.0; n];
                symmetric_product(k, &xj, &mut kx);
                (0..n).map(|i| b[(i, j)] - kx[i]).collect()
            })
            .collect();
        for (j, rj) in residuals.iter().enumerate() {
            for i in 0..n {
                r[(i, j)] = rj[i];
            }
        }
        if largest_norm(&r) < 1e-13 * norm_b {
            break;
        }
    }
    (x, steps)
}

/// The largest difference between `x` and `reference`, per column relative to its largest
/// entry, over the columns.
fn largest_error(x: &Mat<f64>, reference: &Mat<f64>) -> f64 {
    (0..x.ncols())
        .map(|j| {
            let (mut e, mut s) = (0.0f64, 0.0f64);
            for i in 0..x.nrows() {
                e = e.max((x[(i, j)] - reference[(i, j)]).abs());
                s = s.max(reference[(i, j)].abs());
            }
            e / s
        })
        .fold(0.0, f64::max)
}

fn main() {
    let preset = match std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .as_deref()
    {
        Some("coarse") => Preset::Coarse,
        Some("fine") => Preset::Fine,
        _ => Preset::Default,
    };
    let par = Par::rayon(0);
    let k = phantom_matrix(preset);
    let n = k.nrows();
    let symbolic = factorize_symbolic_cholesky(
        k.symbolic(),
        Side::Lower,
        SymmetricOrdering::Amd,
        CholeskySymbolicParams::default(),
    )
    .unwrap();
    let k32 = SparseColMat::<usize, f32>::new(
        k.symbolic().to_owned().unwrap(),
        k.val().iter().map(|&v| v as f32).collect(),
    );
    let flops = factor_flops(symbolic.raw());
    let b = right_hand_sides(&k, 6);
    let (mut best64, mut best32) = (f64::INFINITY, f64::INFINITY);
    let (mut v64, mut v32) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        let (v, t) = factor(&symbolic, &k, par);
        (v64, best64) = (v, best64.min(t));
        let (v, t) = factor(&symbolic, &k32, par);
        (v32, best32) = (v, best32.min(t));
    }
    let t0 = Instant::now();
    let mut x64 = b.clone();
    solve(&symbolic, &v64, &mut x64, par);
    let solve64 = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let (x, steps) = refine(&symbolic, &v32, &k, &b, par);
    let refine_s = t0.elapsed().as_secs_f64();
    let error = largest_error(&x, &x64);
    println!(
        "{preset:?} phantom, displacement form, AMD: {n} unknowns, factor {} values ({:.0} MB in f64, {:.0} MB in f32), {:.1} GFLOP",
        v64.len(),
        v64.len() as f64 * 8e-6,
        v32.len() as f64 * 4e-6,
        flops * 1e-9
    );
    println!(
        "numeric factorisation (best of 3): f64 {best64:.3} s ({:.1} GFLOP/s), f32 {best32:.3} s ({:.1} GFLOP/s): f32/f64 {:.2}",
        flops * 1e-9 / best64,
        flops * 1e-9 / best32,
        best32 / best64
    );
    println!(
        "six solves: f64 {solve64:.3} s; f32 with refinement in f64 {refine_s:.3} s, {steps} steps, largest difference from the f64 solve {error:.1e} of its largest entry"
    );
    println!(
        "factor and solves: f64 {:.3} s, f32 refined {:.3} s: {:.2}",
        best64 + solve64,
        best32 + refine_s,
        (best32 + refine_s) / (best64 + solve64)
    );
}
