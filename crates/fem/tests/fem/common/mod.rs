//! Shared by the large-strain test modules: the phantom's dimensions, and the plane-strain
//! radial equilibrium ODE of a hollow cylinder on a rigid core, solved by shooting, with the
//! laws' energies written out by hand.

// Each test module uses its own part of this module.
#![allow(dead_code)]

use cuffsim_fem::finite_strain::hyperelastic::{HyperelasticMaterial, MooneyRivlin, NeoHookean};
use cuffsim_fem::finite_strain::newton::{Domain, LargeStrainTissue, NewtonSettings, solve};
use cuffsim_fem::{Formulation, Material, Supports};

/// Core (bone) radius and outer radius of the phantom, m.
pub const A: f64 = 0.015;
pub const B: f64 = 0.055;
pub const E_PA: f64 = 50e3;

pub fn linear(nu: f64) -> Material {
    Material {
        youngs_modulus_pa: E_PA,
        poisson_ratio: nu,
    }
}

/// The plane-strain radial problem solved independently of cuffsim's code: the strain energy
/// `w(l_r, l_t)` in principal stretches (l_z = 1), written by hand below; the reference
/// equilibrium `d W_r / dR + (W_r - W_t) / R = 0` with r(A) = A on the core and the follower
/// condition `W_r = -p r / B` at R = B (Cauchy sigma_rr = -p). The derivatives of w are
/// central differences; the ODE is integrated by RK4 in 4000 steps and the initial slope
/// r'(A) found by the secant method. Returns the outer radial displacement r(B) - B and the
/// radial strain at the core r'(A) - 1, the largest in the cylinder.
pub fn cylinder_ode(w: &dyn Fn(f64, f64) -> f64, p: f64, linear_slope: f64) -> (f64, f64) {
    let h = 1e-5;
    let w_r = |lr: f64, lt: f64| (w(lr + h, lt) - w(lr - h, lt)) / (2.0 * h);
    let w_t = |lr: f64, lt: f64| (w(lr, lt + h) - w(lr, lt - h)) / (2.0 * h);
    let k = 1e-4;
    let w_rr = |lr: f64, lt: f64| (w_r(lr + k, lt) - w_r(lr - k, lt)) / (2.0 * k);
    let w_rt = |lr: f64, lt: f64| (w_r(lr, lt + k) - w_r(lr, lt - k)) / (2.0 * k);
    // State (r, r') in R; r'' from the equilibrium.
    let rhs = |big_r: f64, s: [f64; 2]| -> [f64; 2] {
        let (lr, lt) = (s[1], s[0] / big_r);
        let dlt = (s[1] - lt) / big_r;
        let second = -((w_r(lr, lt) - w_t(lr, lt)) / big_r + w_rt(lr, lt) * dlt) / w_rr(lr, lt);
        [s[1], second]
    };
    let outer_mismatch = |slope: f64| -> (f64, f64) {
        let n = 4000;
        let dr = (B - A) / n as f64;
        let mut s = [A, slope];
        for i in 0..n {
            let r0 = A + i as f64 * dr;
            let k1 = rhs(r0, s);
            let k2 = rhs(
                r0 + dr / 2.0,
                [s[0] + dr / 2.0 * k1[0], s[1] + dr / 2.0 * k1[1]],
            );
            let k3 = rhs(
                r0 + dr / 2.0,
                [s[0] + dr / 2.0 * k2[0], s[1] + dr / 2.0 * k2[1]],
            );
            let k4 = rhs(r0 + dr, [s[0] + dr * k3[0], s[1] + dr * k3[1]]);
            for j in 0..2 {
                s[j] += dr / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        (w_r(s[1], s[0] / B) + p * s[0] / B, s[0] - B)
    };
    // From no strain at the core, and from the linear solution's slope there.
    let (mut s0, mut s1) = (1.0, linear_slope);
    let (mut g0, mut g1) = (outer_mismatch(s0).0, outer_mismatch(s1).0);
    for _ in 0..60 {
        // The differences of w leave g uncertain near 1e-9 p: stop there.
        if g1.abs() < 1e-9 * p || g1 == g0 {
            break;
        }
        let s2 = s1 - g1 * (s1 - s0) / (g1 - g0);
        (s0, g0, s1) = (s1, g1, s2);
        g1 = outer_mismatch(s1).0;
    }
    (outer_mismatch(s1).1, s1 - 1.0)
}

/// The three materials as energies in principal stretches (l_z = 1), by hand from their
/// definitions, with the cuffsim material each stands for.
#[allow(clippy::type_complexity)]
pub fn materials(
    nu: f64,
) -> Vec<(
    &'static str,
    Box<dyn Fn(f64, f64) -> f64>,
    Box<dyn HyperelasticMaterial>,
)> {
    let m = linear(nu);
    let (mu, lambda) = (m.mu(), m.lambda());
    let kappa = E_PA / (3.0 * (1.0 - 2.0 * nu));
    let split = move |c10: f64, c01: f64| {
        move |lr: f64, lt: f64| {
            let j: f64 = lr * lt;
            let i1 = lr * lr + lt * lt + 1.0;
            let i2 = lr * lr * lt * lt + lr * lr + lt * lt;
            c10 * (j.powf(-2.0 / 3.0) * i1 - 3.0)
                + c01 * (j.powf(-4.0 / 3.0) * i2 - 3.0)
                + 0.5 * kappa * (j - 1.0).powi(2)
        }
    };
    vec![
        (
            "neo-Hookean (ln J)",
            Box::new(move |lr: f64, lt: f64| {
                let ln_j = (lr * lt).ln();
                0.5 * mu * (lr * lr + lt * lt - 2.0) - mu * ln_j + 0.5 * lambda * ln_j * ln_j
            }),
            Box::new(NeoHookean::from_linear(&m)),
        ),
        (
            "split neo-Hooke",
            Box::new(split(0.5 * mu, 0.0)),
            Box::new(MooneyRivlin::from_linear(&m, 0.0)),
        ),
        (
            "Mooney-Rivlin",
            Box::new(split(0.35 * mu, 0.15 * mu)),
            Box::new(MooneyRivlin::from_linear(&m, 0.3)),
        ),
    ]
}

/// The neo-Hookean of `linear(0.45)` on a three-band `mesh` (sliding ends) at 0.05, 0 and
/// 0.03 Pa, about 1e-6 strain: the largest |V_i - (C p)_i| over the bands against the largest
/// diagonal volume, with `c` the linear compliance (row-major 3 x 3) of the same mesh and form.
pub fn vanishing_load_error<M: Domain>(mesh: &M, c: &[f64], formulation: Formulation) -> f64 {
    let pressures = [0.05, 0.0, 0.03];
    let t = LargeStrainTissue {
        mesh,
        materials: vec![std::sync::Arc::new(NeoHookean::from_linear(&linear(0.45)))],
        supports: Supports::plane_strain(),
        formulation,
    };
    let solution = solve(&t, &pressures, &NewtonSettings::default()).unwrap();
    let volumes = &solution.steps.last().unwrap().volumes_m3;
    let scale = (0..3)
        .map(|j| (c[j * 3 + j] * pressures[j]).abs())
        .fold(0.0, f64::max);
    (0..3).fold(0.0f64, |w, i| {
        let linear: f64 = (0..3).map(|j| c[i * 3 + j] * pressures[j]).sum();
        w.max((volumes[i] - linear).abs() / scale)
    })
}

/// alpha of the plane-strain Lame solution `u = alpha p (r - A^2 / r)` on the rigid core
/// (u(A) = 0, sigma_rr(B) = -p) at `linear(nu)`: the shooting's first slope is 1 + 2 alpha p.
pub fn lame_alpha(nu: f64) -> f64 {
    let m = linear(nu);
    -1.0 / (2.0 * (m.lambda() + m.mu()) + 2.0 * m.mu() * A * A / (B * B))
}
