//! The singly diagonally implicit Runge-Kutta method the direct stepper uses: Hairer and
//! Wanner's SDIRK of order 4 with an embedded order-3 solution (Solving ODEs II, section IV.6,
//! Table 6.5). Five stages with the same diagonal gamma = 1/4, so every stage's Newton matrix
//! is the same; L-stable and stiffly accurate (the last stage is the solution), which is what
//! lets it integrate the index-1 system of a tissue without retardation (tau = 0, the
//! displacement field then algebraic).

/// Number of stages.
pub const STAGES: usize = 5;

/// The diagonal coefficient gamma.
pub const GAMMA: f64 = 0.25;

/// Stage times c_i (fractions of the step).
pub const C: [f64; STAGES] = [0.25, 0.75, 11.0 / 20.0, 0.5, 1.0];

/// The strictly lower part of the Butcher matrix, a_ij for j < i (the diagonal is GAMMA).
pub const A: [[f64; STAGES]; STAGES] = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [0.5, 0.0, 0.0, 0.0, 0.0],
    [17.0 / 50.0, -1.0 / 25.0, 0.0, 0.0, 0.0],
    [371.0 / 1360.0, -137.0 / 2720.0, 15.0 / 544.0, 0.0, 0.0],
    [25.0 / 24.0, -49.0 / 48.0, 125.0 / 16.0, -85.0 / 12.0, 0.0],
];

/// Weights of the order-4 solution (the last row of the Butcher matrix: stiffly accurate).
pub const B: [f64; STAGES] = [25.0 / 24.0, -49.0 / 48.0, 125.0 / 16.0, -85.0 / 12.0, 0.25];

/// Weights of the embedded order-3 solution.
pub const B_HAT: [f64; STAGES] = [59.0 / 48.0, -17.0 / 96.0, 225.0 / 32.0, -85.0 / 12.0, 0.0];

/// The full Butcher matrix entry a_ij (diagonal included).
pub fn a(i: usize, j: usize) -> f64 {
    if i == j { GAMMA } else { A[i][j] }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// sum_i w_i phi_i for a weight vector and a stage vector.
    fn dot(w: &[f64; STAGES], v: &[f64; STAGES]) -> f64 {
        w.iter().zip(v).map(|(a, b)| a * b).sum()
    }

    /// (A v)_i with the full matrix.
    fn a_times(v: &[f64; STAGES]) -> [f64; STAGES] {
        std::array::from_fn(|i| (0..STAGES).map(|j| a(i, j) * v[j]).sum())
    }

    #[test]
    fn rows_sum_to_the_stage_times() {
        let ones = [1.0; STAGES];
        let ac = a_times(&ones);
        for i in 0..STAGES {
            assert!((ac[i] - C[i]).abs() < 1e-15, "row {i}");
        }
        // Stiffly accurate: the weights are the last row.
        for j in 0..STAGES {
            assert_eq!(B[j], a(STAGES - 1, j));
        }
    }

    #[test]
    fn order_conditions_hold_to_order_four_and_three() {
        // The eight trees up to order 4; the embedded weights satisfy the four up to order 3.
        let ones = [1.0; STAGES];
        let c2: [f64; STAGES] = C.map(|c| c * c);
        let c3: [f64; STAGES] = C.map(|c| c * c * c);
        let ac = a_times(&C);
        let ac2 = a_times(&c2);
        let aac = a_times(&ac);
        let cac: [f64; STAGES] = std::array::from_fn(|i| C[i] * ac[i]);
        let conditions = |w: &[f64; STAGES]| {
            [
                (dot(w, &ones), 1.0),
                (dot(w, &C), 0.5),
                (dot(w, &c2), 1.0 / 3.0),
                (dot(w, &ac), 1.0 / 6.0),
                (dot(w, &c3), 0.25),
                (dot(w, &cac), 0.125),
                (dot(w, &ac2), 1.0 / 12.0),
                (dot(w, &aac), 1.0 / 24.0),
            ]
        };
        for (k, (got, want)) in conditions(&B).into_iter().enumerate() {
            assert!(
                (got - want).abs() < 1e-14,
                "order-4 weights, condition {k}: {got} vs {want}"
            );
        }
        for (k, (got, want)) in conditions(&B_HAT).into_iter().take(4).enumerate() {
            assert!(
                (got - want).abs() < 1e-14,
                "order-3 weights, condition {k}: {got} vs {want}"
            );
        }
        // The embedded solution is genuinely of order 3: it misses an order-4 condition.
        let misses = conditions(&B_HAT)
            .into_iter()
            .skip(4)
            .any(|(got, want)| (got - want).abs() > 1e-6);
        assert!(misses);
    }

    #[test]
    fn l_stable_stability_function_vanishes_at_infinity() {
        // R(z) = 1 + z b^T (I - z A)^-1 1; stiffly accurate with an invertible A gives R(-inf) = 0.
        // Evaluate at z = -1e8 by forward substitution of the lower-triangular (I - z A).
        let z = -1e8;
        let mut k = [0.0; STAGES];
        for i in 0..STAGES {
            let s: f64 = (0..i).map(|j| A[i][j] * k[j]).sum();
            k[i] = (1.0 + z * s) / (1.0 - z * GAMMA);
        }
        let r = 1.0 + z * dot(&B, &k);
        assert!(r.abs() < 1e-6, "R(-1e8) = {r}");
    }
}
