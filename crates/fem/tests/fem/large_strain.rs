//! The large-strain static solver against independent solutions: the radial
//! equilibrium ODE of a plane-strain hollow cylinder on a rigid core under a follower
//! pressure, solved here by shooting; the linear compliance at a vanishing load; exact swept
//! volumes; and Newton's quadratic convergence. Each test prints what it measured.

use cuffsim_fem::finite_strain::hyperelastic::{HyperelasticMaterial, NeoHookean};
use cuffsim_fem::finite_strain::newton::{
    LargeStrainTissue, LoadError, NewtonSettings, footprint_volumes, solve,
};
use cuffsim_fem::small_strain::solid::footprint_vectors;
use cuffsim_fem::{Formulation, ReductionOptions, Supports, compliance};
use cuffsim_mesh::{
    Bone, EdgeGrading, FaceKind, Footprint, LimbGeometry, Sector, TetMesh, mesh_limb_graded,
};
use std::f64::consts::PI;

use crate::common::{A, B, cylinder_ode, lame_alpha, linear, materials, vanishing_load_error};

/// The phantom's cross-section (bone A, skin B) over `length_m`, with these footprints and
/// element size, graded as a large-strain tissue is.
fn phantom(length_m: f64, footprints: &[Footprint], element_m: f64) -> TetMesh {
    let bone = Some(Bone {
        radius_m: A,
        offset_m: [0.0, 0.0],
    });
    mesh_limb_graded(
        &LimbGeometry::cylinder(B, length_m, bone),
        footprints,
        element_m,
        EdgeGrading::LargeStrain,
    )
    .unwrap()
}

/// A slice of the phantom, 10 mm long, one footprint over all of its skin, 48 elements around.
fn slice() -> TetMesh {
    phantom(0.01, &Footprint::tile(0.01, 1), 2.0 * PI * B / 48.0)
}

/// The phantom 60 mm long with three 20 mm bands, 12 mm elements.
fn three_bands() -> TetMesh {
    phantom(0.06, &Footprint::tile(0.06, 3), 0.012)
}

fn tissue(mesh: &TetMesh, material: Box<dyn HyperelasticMaterial>) -> LargeStrainTissue<'_> {
    tissue_in(mesh, material, Formulation::Displacement)
}

fn tissue_in(
    mesh: &TetMesh,
    material: Box<dyn HyperelasticMaterial>,
    formulation: Formulation,
) -> LargeStrainTissue<'_> {
    LargeStrainTissue {
        mesh,
        materials: vec![material.into()],
        supports: Supports::plane_strain(),
        formulation,
    }
}

/// The radial displacement of the skin: the mean of |(x, y)| - B over the skin nodes.
fn skin_displacement(mesh: &TetMesh, u: &[f64]) -> f64 {
    let mut skin = vec![false; mesh.nodes.len()];
    for f in &mesh.faces {
        if matches!(f.kind, FaceKind::Skin { .. }) {
            for &n in &f.nodes {
                skin[n] = true;
            }
        }
    }
    let (mut sum, mut count) = (0.0, 0.0);
    for (n, x) in mesh.nodes.iter().enumerate() {
        if skin[n] {
            let (px, py) = (x[0] + u[3 * n], x[1] + u[3 * n + 1]);
            sum += px.hypot(py) - x[0].hypot(x[1]);
            count += 1.0;
        }
    }
    sum / count
}

/// The plane-strain cylinder at pressures giving about 5, 15 and 25 % strain (radial, at the
/// core, where it is largest), in 3D: the skin's radial displacement within 1.5e-5 of the
/// ODE's (the issue asks the outer radius within 0.5 %). The printed volume ratios against
/// the linear solution are the independent figures: the ln J neo-Hookean -19 % at
/// 30 kPa, the (J - 1)^2 split -1.5 %.
#[test]
fn the_plane_strain_cylinder_matches_the_radial_equilibrium_ode() {
    // Measured: at most 4.7e-6 of u (the issue asks 0.5 % of B); held to 3x.
    cylinder_against_the_ode(0.45, Formulation::Displacement, &[10e3, 30e3, 50e3], 1.5e-5);
}

/// The same at nu = 0.49 in the mixed form (which the study's `auto` takes from nu = 0.4).
#[test]
fn the_nearly_incompressible_cylinder_in_the_mixed_form_matches_the_ode() {
    // Measured: at most MIXED_MEASURED of u; held to 3x.
    // Nearly incompressible on a rigid core the annulus strains only as much as its volume
    // changes: about 5, 15 and 25 % radial strain at the core take 45, 140 and 240 kPa.
    cylinder_against_the_ode(
        0.49,
        Formulation::Mixed,
        &[45e3, 140e3, 240e3],
        3.0 * MIXED_MEASURED,
    );
}

/// Measured error of the mixed form at nu = 0.49 (the tolerance above is 3x this).
const MIXED_MEASURED: f64 = 9.5e-6;

fn cylinder_against_the_ode(nu: f64, formulation: Formulation, pressures: &[f64], tolerance: f64) {
    let mesh = slice();
    for (name, w, material) in materials(nu) {
        let t = tissue_in(&mesh, material, formulation);
        for &p in pressures {
            // The Lame solution u = alpha r + beta / r with u(A) = 0 (plane strain): its slope
            // at the core, 1 + 2 alpha p, starts the shooting.
            let alpha = lame_alpha(nu);
            let (exact, core_strain) = cylinder_ode(w.as_ref(), p, 1.0 + 2.0 * alpha * p);
            let solution = solve(&t, &[p], &NewtonSettings::default()).unwrap();
            let fe = skin_displacement(&mesh, &solution.u_m);
            let error = (fe - exact).abs() / exact.abs();
            println!(
                "{name}, nu {nu}, {formulation:?}, p {:.1} kPa: u_r(B) FE {:.4} mm, ODE {:.4} mm (strain {:.1} % at the core, {:.1} % hoop at the skin), error {:.1e} of u, {:.1e} of B; {} load steps",
                p * 1e-3,
                fe * 1e3,
                exact * 1e3,
                -core_strain * 100.0,
                -exact / B * 100.0,
                error,
                (fe - exact).abs() / B,
                solution.steps.len()
            );
            // The linear (Lame) solution and its swept volume, for the record: the volume
            // ratio is pi |u| (2 B - |u|) against 2 pi B |u_lin| per unit length.
            let linear_u = alpha * (B - A * A / B) * p;
            println!(
                "    linear u_r(B) {:.4} mm; volume against the linear one {:+.3} %",
                linear_u * 1e3,
                ((-exact) * (2.0 * B + exact) / (2.0 * B * (-linear_u)) - 1.0) * 100.0
            );
            assert!(error < tolerance, "{name} at {p} Pa: {fe} vs {exact}");
        }
    }
}

/// At a load giving 1e-6 strain the footprint volume is the linear compliance's C p to 1e-5.
#[test]
fn at_a_vanishing_load_the_volumes_are_the_linear_compliance() {
    for formulation in [Formulation::Displacement, Formulation::Mixed] {
        vanishing_load(formulation);
    }
}

fn vanishing_load(formulation: Formulation) {
    let mesh = three_bands();
    let m = linear(0.45);
    let c = compliance(
        &mesh,
        &[m],
        &Supports::plane_strain(),
        &ReductionOptions {
            formulation,
            ..ReductionOptions::default()
        },
    )
    .unwrap()
    .c_m3_pa;
    let worst = vanishing_load_error(&mesh, &c, formulation);
    println!(
        "vanishing load, {formulation:?}: largest |V - C p| {worst:.1e} of the largest volume"
    );
    assert!(worst < 1e-5, "{worst}");
}

/// The swept volume against exact values: a rigid translation d sweeps exactly
/// -d . int n dA under a footprint whatever its size (a prism), and a small displacement
/// sweeps -b . u to first order. The footprint is a 120-degree sector of a band, whose area
/// vector is not zero (a full ring's is).
#[test]
fn footprint_volumes_are_the_swept_volumes() {
    let sector = Footprint {
        z_center_m: 0.02,
        width_m: 0.02,
        sector: Some(Sector {
            center_rad: 0.3,
            half_angle_rad: PI / 3.0,
        }),
    };
    let mesh = phantom(0.04, &[sector], 0.01);
    let b = footprint_vectors(&mesh);
    let area_vector: [f64; 3] =
        std::array::from_fn(|i| (0..mesh.nodes.len()).map(|n| b[0][3 * n + i]).sum());
    for d in [[-0.004, -0.002, 0.001], [-0.02, 0.01, -0.005]] {
        let u: Vec<f64> = (0..mesh.nodes.len()).flat_map(|_| d).collect();
        let v = footprint_volumes(&mesh, &u)[0];
        let exact = -(0..3).map(|i| d[i] * area_vector[i]).sum::<f64>();
        println!("translation {d:?} m: V {v:.9e} m^3, -d . A {exact:.9e} m^3");
        assert!((v - exact).abs() < 1e-12 * exact.abs(), "{v} vs {exact}");
    }
    // A small smooth inward displacement, varying round and along.
    let eps = 1e-7;
    let u: Vec<f64> = mesh
        .nodes
        .iter()
        .flat_map(|x| {
            let s = -eps * (1.0 + 0.3 * (3.0 * x[1].atan2(x[0])).cos());
            [s * x[0] / B, s * x[1] / B, 0.2 * s * x[2] / 0.04]
        })
        .collect();
    let v = footprint_volumes(&mesh, &u)[0];
    let linear = -b[0].iter().zip(&u).map(|(a, b)| a * b).sum::<f64>();
    println!("small displacement: V {v:.9e}, -b . u {linear:.9e}");
    assert!((v - linear).abs() < 1e-5 * linear.abs(), "{v} vs {linear}");
}

/// Newton's method converges quadratically near the solution: each residual is at most a
/// fixed multiple of the square of the one before, once below 1e-2. Three bands at unequal
/// pressures (one unloaded) make the load stiffness unsymmetric at the bands' edges, so this
/// also checks that the refined solve takes the full tangent: with its symmetric part alone
/// the convergence would be linear.
#[test]
fn newton_converges_quadratically() {
    let mesh = three_bands();
    for formulation in [Formulation::Displacement, Formulation::Mixed] {
        println!("{formulation:?}:");
        quadratic(&mesh, formulation);
    }
}

fn quadratic(mesh: &TetMesh, formulation: Formulation) {
    let t = tissue_in(
        mesh,
        Box::new(NeoHookean::from_linear(&linear(0.45))),
        formulation,
    );
    let solution = solve(&t, &[20e3, 0.0, 8e3], &NewtonSettings::default()).unwrap();
    let mut checked = 0;
    for step in &solution.steps {
        let r = &step.residuals;
        let ratios: Vec<f64> = r.windows(2).map(|w| w[1] / (w[0] * w[0])).collect();
        let show = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.1e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        println!(
            "load {:.2}: residuals [{}], r_k+1 / r_k^2 [{}]",
            step.load_factor,
            show(r),
            show(&ratios)
        );
        for w in r.windows(2) {
            // Below 1e-13 the residual is at rounding (3e-14 on these meshes, whose
            // band-edge layers are 0.15 h thick).
            if w[0] < 1e-2 && w[1] > 1e-13 {
                assert!(w[1] < 10.0 * w[0] * w[0], "not quadratic: {r:?}");
                checked += 1;
            }
        }
        assert!(r.len() <= 10, "{} iterations", r.len() - 1);
    }
    assert!(checked >= 1, "no iteration in the quadratic range");
}

/// The tangent factorised in f32 (`Precision::Mixed`, the preconditioner of the Newton step's
/// GMRES) gives the f64 answer: the same Newton iterations and the footprint volumes within
/// 1e-14 of the largest (measured: 3.3e-16), in the mixed form of a nearly incompressible law
/// (nu = 0.49, the quasi-definite L D L^T in f32, the harder case: the displacement form at nu
/// = 0.45 gave 4.3e-16); and the linear volumes beside them, refined to f64 on the f32 factor,
/// likewise (2.2e-16; 2.7e-15 in the displacement form).
#[test]
fn an_f32_tangent_gives_the_f64_newton_answer() {
    use cuffsim_fem::Precision;
    use cuffsim_fem::finite_strain::newton::linear_volumes;
    let mesh = three_bands();
    let load = [20e3, 0.0, 8e3];
    let t = tissue_in(
        &mesh,
        Box::new(NeoHookean::from_linear(&linear(0.49))),
        Formulation::Mixed,
    );
    let run = |precision| {
        let settings = NewtonSettings {
            precision,
            ..NewtonSettings::default()
        };
        let solution = solve(&t, &load, &settings).unwrap();
        // The f32 factor preconditioned every step: no fall-back to f64.
        assert_eq!(solution.factor_precision, Some(precision));
        let iterations: Vec<usize> = solution.steps.iter().map(|s| s.residuals.len()).collect();
        let volumes = solution.steps.last().unwrap().volumes_m3.clone();
        let linear = linear_volumes(&t, &load, precision).unwrap();
        (iterations, volumes, linear)
    };
    let (it64, v64, l64) = run(Precision::Double);
    let (it32, v32, l32) = run(Precision::Mixed);
    let largest_difference = |a: &[f64], b: &[f64]| {
        let top = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
            / top
    };
    let (dv, dl) = (
        largest_difference(&v64, &v32),
        largest_difference(&l64, &l32),
    );
    println!(
        "mixed form, nu 0.49: iterations {it64:?} (f64) {it32:?} (f32); volumes differ by {dv:.1e}, linear volumes by {dl:.1e} of the largest"
    );
    assert_eq!(it64, it32);
    assert!(dv < 1e-14 && dl < 1e-14, "{dv:e} {dl:e}");
}

/// A load step the tissue cannot carry is refused with the load level named, and so is one
/// that does not converge; nothing is returned as a result. The materials' energies grow
/// without bound as J -> 0, so under pressure the tangent loses definiteness before an element
/// inverts: 2 MPa converges in steps of 1/128 on this slice, while 50 MPa in one step is
/// refused at once. (Which element inverts is located by the residual; `load::tests` checks
/// that on an inverted element.)
#[test]
fn a_step_that_cannot_be_carried_or_stalls_is_refused_with_its_load_level() {
    let mesh = slice();
    let t = tissue(&mesh, Box::new(NeoHookean::from_linear(&linear(0.45))));
    let one_step = NewtonSettings {
        steps: 1,
        min_step: 1.0,
        ..NewtonSettings::default()
    };
    let err = solve(&t, &[50e6], &one_step).unwrap_err();
    let text = err.to_string();
    println!("{text}");
    assert!(matches!(err, LoadError::Unstable { .. }), "{err:?}");
    assert!(text.contains("at 100.0 % of the load"), "{text}");
    let stalled = NewtonSettings {
        max_iterations: 1,
        ..one_step
    };
    let err = solve(&t, &[13e3], &stalled).unwrap_err();
    println!("{err}");
    assert!(matches!(err, LoadError::NotConverged { .. }), "{err:?}");
    assert!(
        err.to_string()
            .contains("did not converge at 100.0 % of the load")
    );
}
