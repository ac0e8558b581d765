//! A single-precision factor of the phantom's stiffness matrix against the double-precision
//! one: the numeric factorisation's time and GFLOP/s in f64 and in f32 on the same matrix and
//! symbolic analysis, the factor's memory, and the six solves of the compliance in double
//! precision by the library's refinement on the f32 factor (`fem::assembly::mixed`, residuals
//! in f64): its steps and its error against the f64 solve. Both factorisations use faer's AMD
//! ordering here on the displacement form; the last line is the library's compliance as
//! `cuffsim compliance` computes it (mixed form, METIS) in both precisions.
//!
//! Run: `cargo bench --bench mixed_precision [-- coarse|default|fine]`.

#[path = "common/mod.rs"]
mod common;

use common::{PHANTOM_MATERIAL, phantom_mesh};
use cuffsim_fem::assembly::Fill;
use cuffsim_fem::assembly::factor::{Method, factor_flops, factorize_numeric, solve_numeric};
use cuffsim_fem::assembly::mixed::factorize_mixed;
use cuffsim_fem::{Formulation, Precision, ReductionOptions, Supports, compliance};
use cuffsim_mesh::Preset;
use faer::sparse::SparseColMat;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::{Mat, Par, Side};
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

/// The compliance of the phantom at `preset` in its default (mixed) form with METIS, as
/// `cuffsim compliance` computes it, in `precision`: C and its stats.
fn phantom_compliance(
    preset: Preset,
    precision: Precision,
) -> (Vec<f64>, cuffsim_fem::assembly::SolveStats) {
    let options = ReductionOptions {
        precision,
        ..ReductionOptions::default()
    };
    let c = compliance(
        &phantom_mesh(preset),
        &[PHANTOM_MATERIAL],
        &Supports::plane_strain(),
        &options,
    )
    .unwrap();
    (c.c_m3_pa, c.stats)
}

/// The library's compliance in both precisions on the same matrix: factor and solve times,
/// the factor's memory, the refinement's steps and C's difference.
fn library_compliance(preset: Preset) {
    let (c64, s64) = phantom_compliance(preset, Precision::Double);
    let (c32, s32) = phantom_compliance(preset, Precision::Mixed);
    let m = s32.mixed_precision.expect("a mixed reduction reports");
    let scale = c64.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let diff = c32
        .iter()
        .zip(&c64)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale;
    println!(
        "compliance ({:?} form, METIS, {} unknowns): f64 factor {:.3} s + solve {:.3} s, {:.0} MB; \
         f32 factor {:.3} s + refined solve {:.3} s ({} steps{}), {:.0} MB: {:.2} of the time; \
         |C_mixed - C_double| {diff:.1e} of C_max",
        s64.formulation,
        s64.free_dofs,
        s64.numeric_s,
        s64.solve_s,
        s64.factor_values as f64 * 8e-6,
        m.f32_numeric_s,
        s32.solve_s,
        m.refinement_steps,
        if m.fell_back_to_double {
            ", fell back to f64"
        } else {
            ""
        },
        m.f32_factor_values as f64 * 4e-6,
        (m.f32_numeric_s + s32.solve_s) / (s64.numeric_s + s64.solve_s),
    );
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
    solve_numeric(&symbolic, &v64, Method::Llt, &mut x64, par);
    let solve64 = t0.elapsed().as_secs_f64();
    let mixed = factorize_mixed(&k, &Fill::Amd, par, Method::Llt).unwrap();
    let t0 = Instant::now();
    let mut x = b.clone();
    let steps = mixed
        .solve_in_place(&mut x)
        .expect("the phantom's K refines");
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
    library_compliance(preset);
}
