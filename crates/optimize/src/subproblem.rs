//! The convex subproblem of one trust-region iteration, solved by Clarabel.
//!
//! In the scaled design coordinates xi (every variable mapped onto [0, 1], see
//! [`crate::variables`]) and for a step d, each scenario s contributes the Gauss-Newton model of
//! its least-squares objective, kept in its QR-reduced form `J_s = Q_s R_s`:
//!
//! ```text
//!     F_s(d) = 1/2 ||r_s + J_s d||^2 = 1/2 rest_s + 1/2 ||rho_s + R_s d||^2,
//!              rho_s = Q_s^T r_s,  rest_s = ||r_s||^2 - ||rho_s||^2 >= 0
//! ```
//!
//! The constraints `c(xi) <= 0` enter linearised and elastic (the S-l1-QP of Fletcher): a slack
//! v_i >= 0 per row with `c_i + G_i d <= v_i` and a penalty `mu sum v_i`, so the subproblem is
//! always feasible and an infeasible design problem ends in a best compromise instead of a
//! failed solve. Bounds and the trust region (an infinity-norm box of radius `radius`) are rows
//! of the same nonnegative cone.
//!
//! Mean aggregation minimises `(1/S) sum_s F_s(d)`: a QP. Worst-case aggregation minimises an
//! epigraph variable t with `F_s(d) <= t` for every scenario: one rotated second-order cone per
//! scenario, `||rho_s + R_s d||^2 <= 2 t - rest_s`, written for Clarabel as the standard cone
//! `(t - rest_s/2 + 1/2, rho_s + R_s d, t - rest_s/2 - 1/2)`.
//!
//! Both add the regularisation `1/2 eps ||xi + d - xi_0||^2`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    SupportedConeT::{NonnegativeConeT, SecondOrderConeT},
};
use serde::{Deserialize, Serialize};

/// How several scenarios' objectives are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Aggregation {
    /// The mean over scenarios.
    #[default]
    Mean,
    /// The worst scenario.
    Worst,
}

/// The Gauss-Newton model of one scenario's least squares, reduced by a thin QR of its Jacobian.
#[derive(Debug, Clone)]
pub struct ReducedLeastSquares {
    /// R, n x n, row-major (upper triangular).
    pub r_factor: Vec<f64>,
    /// rho = Q^T r, n.
    pub rho: Vec<f64>,
    /// ||r||^2 - ||rho||^2 (clamped at 0).
    pub rest: f64,
}

impl ReducedLeastSquares {
    /// Reduce residuals `r` (m) and Jacobian `jac` (m x n, row-major).
    pub fn new(r: &[f64], jac: &[f64], n: usize) -> ReducedLeastSquares {
        let m = r.len();
        assert_eq!(jac.len(), m * n);
        if m == 0 || n == 0 {
            return ReducedLeastSquares {
                r_factor: vec![0.0; n * n],
                rho: vec![0.0; n],
                rest: r.iter().map(|x| x * x).sum(),
            };
        }
        // A thin QR needs m >= n; pad with zero rows (they change nothing).
        let rows = m.max(n);
        let j = faer::Mat::<f64>::from_fn(rows, n, |i, k| if i < m { jac[i * n + k] } else { 0.0 });
        let qr = j.qr();
        let q = qr.compute_thin_Q();
        let rr = qr.thin_R();
        let mut rho = vec![0.0; n];
        for k in 0..n {
            rho[k] = (0..m).map(|i| q[(i, k)] * r[i]).sum();
        }
        let mut r_factor = vec![0.0; n * n];
        for i in 0..n {
            for k in i..n {
                r_factor[i * n + k] = rr[(i, k)];
            }
        }
        let total: f64 = r.iter().map(|x| x * x).sum();
        let rest = (total - rho.iter().map(|x| x * x).sum::<f64>()).max(0.0);
        ReducedLeastSquares {
            r_factor,
            rho,
            rest,
        }
    }

    /// 1/2 ||r + J d||^2.
    pub fn value(&self, d: &[f64]) -> f64 {
        let n = d.len();
        let mut acc = self.rest;
        for i in 0..n {
            let v = self.rho[i] + (0..n).map(|k| self.r_factor[i * n + k] * d[k]).sum::<f64>();
            acc += v * v;
        }
        0.5 * acc
    }

    /// J^T J = R^T R, row-major n x n.
    fn gram(&self, n: usize) -> Vec<f64> {
        let mut g = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                g[a * n + b] = (0..n)
                    .map(|i| self.r_factor[i * n + a] * self.r_factor[i * n + b])
                    .sum();
            }
        }
        g
    }

    /// J^T r = R^T rho.
    fn gradient(&self, n: usize) -> Vec<f64> {
        (0..n)
            .map(|a| (0..n).map(|i| self.r_factor[i * n + a] * self.rho[i]).sum())
            .collect()
    }
}

/// Everything one subproblem needs, in scaled coordinates.
#[derive(Debug, Clone)]
pub struct SubproblemInput<'a> {
    /// One reduced model per scenario.
    pub scenarios: &'a [ReducedLeastSquares],
    /// How scenarios combine.
    pub aggregation: Aggregation,
    /// eps of the regularisation.
    pub regularisation: f64,
    /// xi - xi_0 (the regularisation's pull), n.
    pub offset: &'a [f64],
    /// c(xi), the constraint values (<= 0 feasible).
    pub constraints: &'a [f64],
    /// dc/dxi, one row of n per constraint.
    pub constraint_jacobian: &'a [Vec<f64>],
    /// Lower bound of d (lo - xi), n.
    pub lower: &'a [f64],
    /// Upper bound of d (hi - xi), n.
    pub upper: &'a [f64],
    /// Trust radius (infinity norm).
    pub radius: f64,
    /// Penalty mu on constraint violation.
    pub penalty: f64,
}

/// The solved subproblem.
#[derive(Debug, Clone)]
pub struct Step {
    /// The step d, n.
    pub d: Vec<f64>,
    /// The model's merit at d: aggregated objective model + regularisation + penalty terms.
    pub model_merit: f64,
    /// Multiplier of each linearised constraint row (>= 0).
    pub multipliers: Vec<f64>,
    /// Multipliers of the lower and upper bound rows of d (variable bounds and trust region).
    pub bound_multipliers: (Vec<f64>, Vec<f64>),
    /// Clarabel's status.
    pub status: SolverStatus,
}

/// The merit of the model at step `d` (what the subproblem minimises).
pub fn model_merit(input: &SubproblemInput, d: &[f64]) -> f64 {
    let f: Vec<f64> = input.scenarios.iter().map(|s| s.value(d)).collect();
    let obj = aggregate(input.aggregation, &f);
    let reg: f64 = input
        .offset
        .iter()
        .zip(d)
        .map(|(o, x)| (o + x) * (o + x))
        .sum::<f64>()
        * 0.5
        * input.regularisation;
    let pen: f64 = input
        .constraints
        .iter()
        .zip(input.constraint_jacobian)
        .map(|(c, g)| (c + g.iter().zip(d).map(|(a, b)| a * b).sum::<f64>()).max(0.0))
        .sum::<f64>()
        * input.penalty;
    obj + reg + pen
}

/// Mean or worst of per-scenario values.
pub fn aggregate(a: Aggregation, f: &[f64]) -> f64 {
    match a {
        Aggregation::Mean => f.iter().sum::<f64>() / f.len().max(1) as f64,
        Aggregation::Worst => f.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    }
}

/// The objective `1/2 x^T P x + q^T x` over the `nv` variables: P's upper triangle and q.
fn objective(input: &SubproblemInput, nv: usize, worst: bool) -> (CscMatrix<f64>, Vec<f64>) {
    let n = input.offset.len();
    let nc = input.constraints.len();
    let s_count = input.scenarios.len().max(1) as f64;
    let mut p = vec![0.0; n * n];
    let mut q = vec![0.0; nv];
    if !worst {
        for s in input.scenarios {
            let g = s.gram(n);
            let gr = s.gradient(n);
            for i in 0..n * n {
                p[i] += g[i] / s_count;
            }
            for i in 0..n {
                q[i] += gr[i] / s_count;
            }
        }
    } else {
        q[n + nc] = 1.0;
    }
    for i in 0..n {
        p[i * n + i] += input.regularisation;
        q[i] += input.regularisation * input.offset[i];
    }
    for i in 0..nc {
        q[n + i] = input.penalty;
    }
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        for j in i..n {
            if p[i * n + j] != 0.0 {
                pi.push(i);
                pj.push(j);
                pv.push(p[i * n + j]);
            }
        }
    }
    (CscMatrix::new_from_triplets(nv, nv, pi, pj, pv), q)
}

/// The constraints `b - A x in K` in triplets, row by row.
#[derive(Default)]
struct ConstraintRows {
    ai: Vec<usize>,
    aj: Vec<usize>,
    av: Vec<f64>,
    b: Vec<f64>,
}

impl ConstraintRows {
    /// The next row's index.
    fn row(&self) -> usize {
        self.b.len()
    }
    /// An entry of the current row (zeros are not stored).
    fn push(&mut self, c: usize, v: f64) {
        if v != 0.0 {
            self.ai.push(self.b.len());
            self.aj.push(c);
            self.av.push(v);
        }
    }
    /// End the current row with its right-hand side.
    fn end(&mut self, b: f64) {
        self.b.push(b);
    }
}

/// The constraints and their cones: the linearised constraints `G d - v <= -c`, the slacks
/// `-v <= 0`, the bounds and trust region, and for worst-case aggregation one second-order
/// cone per scenario. Returns them with the first rows of the upper and lower bounds.
fn constraints(
    input: &SubproblemInput,
    worst: bool,
) -> (ConstraintRows, Vec<SupportedConeT<f64>>, usize, usize) {
    let n = input.offset.len();
    let nc = input.constraints.len();
    let mut a = ConstraintRows::default();
    for (i, g) in input.constraint_jacobian.iter().enumerate() {
        for k in 0..n {
            a.push(k, g[k]);
        }
        a.push(n + i, -1.0);
        a.end(-input.constraints[i]);
    }
    for i in 0..nc {
        a.push(n + i, -1.0);
        a.end(0.0);
    }
    // Bounds and trust region: d <= min(upper, radius), -d <= min(-lower, radius).
    let upper_rows = a.row();
    for k in 0..n {
        a.push(k, 1.0);
        a.end(input.upper[k].min(input.radius).max(0.0));
    }
    let lower_rows = a.row();
    for k in 0..n {
        a.push(k, -1.0);
        a.end((-input.lower[k]).min(input.radius).max(0.0));
    }
    let mut cones: Vec<SupportedConeT<f64>> = vec![NonnegativeConeT(a.row())];
    if worst {
        let t = n + nc;
        for s in input.scenarios {
            // (t - rest/2 + 1/2, rho + R d, t - rest/2 - 1/2) in SOC.
            a.push(t, -1.0);
            a.end(0.5 - 0.5 * s.rest);
            for i in 0..n {
                for k in 0..n {
                    a.push(k, -s.r_factor[i * n + k]);
                }
                a.end(s.rho[i]);
            }
            a.push(t, -1.0);
            a.end(-0.5 - 0.5 * s.rest);
            cones.push(SecondOrderConeT(n + 2));
        }
    }
    (a, cones, upper_rows, lower_rows)
}

/// Solve the subproblem. Variables, in order: d (n), the slacks v (one per constraint), and for
/// worst-case aggregation the epigraph variable t.
pub fn solve(input: &SubproblemInput) -> Step {
    let n = input.offset.len();
    let nc = input.constraints.len();
    let worst = input.aggregation == Aggregation::Worst && input.scenarios.len() > 1;
    let nv = n + nc + usize::from(worst);
    let (pm, q) = objective(input, nv, worst);
    let (rows, cones, upper_rows, lower_rows) = constraints(input, worst);
    let am = CscMatrix::new_from_triplets(rows.row(), nv, rows.ai, rows.aj, rows.av);
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let failed = |status| Step {
        d: vec![0.0; n],
        model_merit: f64::NAN,
        multipliers: vec![0.0; nc],
        bound_multipliers: (vec![0.0; n], vec![0.0; n]),
        status,
    };
    let Ok(mut solver) = DefaultSolver::new(&pm, &q, &am, &rows.b, &cones, settings) else {
        return failed(SolverStatus::NumericalError);
    };
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return failed(sol.status);
    }
    // Clip round-off outside the box so a step never leaves the bounds.
    let d: Vec<f64> = (0..n)
        .map(|k| {
            sol.x[k]
                .min(input.upper[k].min(input.radius))
                .max(input.lower[k].max(-input.radius))
        })
        .collect();
    let multipliers = sol.z[..nc].to_vec();
    let bound_multipliers = (
        sol.z[lower_rows..lower_rows + n].to_vec(),
        sol.z[upper_rows..upper_rows + n].to_vec(),
    );
    Step {
        model_merit: model_merit(input, &d),
        d,
        multipliers,
        bound_multipliers,
        status: sol.status,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input<'a>(
        sc: &'a [ReducedLeastSquares],
        zeros: &'a [f64],
        c: &'a [f64],
        g: &'a [Vec<f64>],
        lo: &'a [f64],
        hi: &'a [f64],
        agg: Aggregation,
    ) -> SubproblemInput<'a> {
        SubproblemInput {
            scenarios: sc,
            aggregation: agg,
            regularisation: 0.0,
            offset: zeros,
            constraints: c,
            constraint_jacobian: g,
            lower: lo,
            upper: hi,
            radius: 10.0,
            penalty: 1e3,
        }
    }

    #[test]
    fn qr_reduction_reproduces_the_least_squares_value() {
        let r = [1.0, -2.0, 0.5, 3.0];
        let j = [1.0, 0.0, 2.0, 1.0, 0.0, -1.0, 1.0, 1.0];
        let m = ReducedLeastSquares::new(&r, &j, 2);
        for d in [[0.0, 0.0], [0.3, -0.7], [-2.0, 1.5]] {
            let direct: f64 = (0..4)
                .map(|i| {
                    let v = r[i] + j[2 * i] * d[0] + j[2 * i + 1] * d[1];
                    v * v
                })
                .sum::<f64>()
                * 0.5;
            assert!((m.value(&d) - direct).abs() < 1e-12, "{d:?}");
        }
    }

    /// min 1/2 ||d - (2, 1)||^2 s.t. d0 + d1 <= 1: the projection (1, 0), multiplier 1 (KKT:
    /// d - a + lambda (1, 1) = 0).
    #[test]
    fn a_linear_constraint_gets_its_kkt_multiplier() {
        let sc = [ReducedLeastSquares::new(
            &[-2.0, -1.0],
            &[1.0, 0.0, 0.0, 1.0],
            2,
        )];
        let z = [0.0, 0.0];
        let c = [-1.0];
        let g = [vec![1.0, 1.0]];
        let (lo, hi) = ([-10.0, -10.0], [10.0, 10.0]);
        let s = solve(&input(&sc, &z, &c, &g, &lo, &hi, Aggregation::Mean));
        assert_eq!(s.status, SolverStatus::Solved);
        assert!(
            (s.d[0] - 1.0).abs() < 1e-7 && s.d[1].abs() < 1e-7,
            "{:?}",
            s.d
        );
        assert!((s.multipliers[0] - 1.0).abs() < 1e-6, "{:?}", s.multipliers);
    }

    /// Conflicting constraints: the elastic slack gives the least violation, not a failure.
    #[test]
    fn infeasible_linearisations_end_in_the_least_violation() {
        let sc = [ReducedLeastSquares::new(&[0.0], &[0.0], 1)];
        let z = [0.0];
        // d <= -1 and -d <= -1 (d >= 1): violation |d + 1| + |1 - d| >= 2 everywhere in [-1, 1].
        let c = [1.0, 1.0];
        let g = [vec![1.0], vec![-1.0]];
        let (lo, hi) = ([-10.0], [10.0]);
        let s = solve(&input(&sc, &z, &c, &g, &lo, &hi, Aggregation::Mean));
        assert_eq!(s.status, SolverStatus::Solved);
        assert!((s.model_merit - 2e3).abs() < 1e-3, "{}", s.model_merit);
    }

    /// Two scenarios pulling d to -1 and to +3: the mean is at 1, the worst case balances the
    /// two distances at 1 as well but a skewed pair (weights) separates them.
    #[test]
    fn worst_case_balances_the_scenarios() {
        let a = ReducedLeastSquares::new(&[1.0], &[1.0], 1); // 1/2 (1 + d)^2
        let b = ReducedLeastSquares::new(&[-3.0, 0.0], &[1.0, 0.0], 1); // 1/2 (d - 3)^2
        let c = ReducedLeastSquares::new(&[-6.0], &[2.0], 1); // 1/2 (2 d - 6)^2 = 2 (d - 3)^2
        let z = [0.0];
        let (lo, hi) = ([-10.0], [10.0]);
        let none: [f64; 0] = [];
        let g: [Vec<f64>; 0] = [];
        let pair = [a.clone(), b];
        let s = solve(&input(&pair, &z, &none, &g, &lo, &hi, Aggregation::Worst));
        assert!((s.d[0] - 1.0).abs() < 1e-6, "{:?}", s.d);
        // (1 + d)^2 = 4 (d - 3)^2  ->  1 + d = 2 (3 - d)  ->  d = 5/3.
        let pair = [a, c];
        let s = solve(&input(&pair, &z, &none, &g, &lo, &hi, Aggregation::Worst));
        assert!((s.d[0] - 5.0 / 3.0).abs() < 1e-6, "{:?}", s.d);
        let m = solve(&input(&pair, &z, &none, &g, &lo, &hi, Aggregation::Mean));
        // Mean: (1 + d) + 4 (d - 3) = 0 -> d = 11/5.
        assert!((m.d[0] - 2.2).abs() < 1e-6, "{:?}", m.d);
    }

    #[test]
    fn the_trust_region_and_the_bounds_clip_the_step() {
        let sc = [ReducedLeastSquares::new(
            &[-5.0, 5.0],
            &[1.0, 0.0, 0.0, 1.0],
            2,
        )];
        let z = [0.0, 0.0];
        let none: [f64; 0] = [];
        let g: [Vec<f64>; 0] = [];
        let (lo, hi) = ([-10.0, -0.2], [10.0, 10.0]);
        let mut inp = input(&sc, &z, &none, &g, &lo, &hi, Aggregation::Mean);
        inp.radius = 0.5;
        let s = solve(&inp);
        assert!(
            (s.d[0] - 0.5).abs() < 1e-7 && (s.d[1] + 0.2).abs() < 1e-7,
            "{:?}",
            s.d
        );
    }
}
