//! The large-strain static solver on the axisymmetric 6-node triangles, against
//! the same independent solutions as the 3D one (`large_strain.rs`): the plane-strain
//! cylinder's radial equilibrium ODE in both forms, the linear axisymmetric compliance at a
//! vanishing load, exact swept volumes of revolution, and Newton's quadratic convergence.

use cuffsim_fem::finite_strain::hyperelastic::{HyperelasticMaterial, MooneyRivlin, NeoHookean};
use cuffsim_fem::finite_strain::newton::{LargeStrainTissue, NewtonSettings, solve};
use cuffsim_fem::{Formulation, ReductionOptions, Supports};
use cuffsim_mesh::EdgeGrading;
use cuffsim_mesh::axisym::{AxisymMesh, EdgeKind, mesh_axisym_sized};
use cuffsim_mesh::{Bone, Footprint, LimbGeometry};
use std::f64::consts::PI;

use crate::common::{A, B, cylinder_ode, lame_alpha, linear, materials, vanishing_load_error};
use cuffsim_fem::finite_strain::domain::SkinLoads;

/// The phantom's half-section (bone A, skin B) over `length_m` with `bands` equal bands,
/// graded as a large-strain tissue is.
fn section(length_m: f64, bands: usize, element_m: f64) -> AxisymMesh {
    let bone = Some(Bone {
        radius_m: A,
        offset_m: [0.0, 0.0],
    });
    graded(&LimbGeometry::cylinder(B, length_m, bone), bands, element_m)
}

fn graded(g: &LimbGeometry, bands: usize, element_m: f64) -> AxisymMesh {
    let footprints = Footprint::tile(g.length_m, bands);
    mesh_axisym_sized(
        g,
        &footprints,
        element_m,
        element_m,
        EdgeGrading::LargeStrain,
    )
    .unwrap()
}

/// The skin's nodes, each once.
fn skin_nodes(mesh: &AxisymMesh) -> Vec<usize> {
    let mut skin: Vec<usize> = (mesh.edges.iter())
        .filter(|e| matches!(e.kind, EdgeKind::Skin { .. }))
        .flat_map(|e| e.nodes)
        .collect();
    skin.sort_unstable();
    skin.dedup();
    skin
}

/// The mean radial displacement of the skin nodes.
fn skin_displacement(mesh: &AxisymMesh, u: &[f64]) -> f64 {
    let skin = skin_nodes(mesh);
    skin.iter().map(|&n| u[2 * n]).sum::<f64>() / skin.len() as f64
}

/// The plane-strain cylinder (sliding ends: u_z = 0 on both) against the ODE, as the 3D test:
/// the displacement form at nu = 0.45 at about 5, 15 and 25 % strain at the core, and the
/// mixed form at nu = 0.49.
#[test]
fn the_axisymmetric_cylinder_matches_the_radial_equilibrium_ode() {
    let mesh = section(0.01, 1, 0.0025);
    let cases = [
        (0.45, Formulation::Displacement, [10e3, 30e3, 50e3]),
        (0.49, Formulation::Mixed, [45e3, 140e3, 240e3]),
    ];
    let mut worst = 0.0f64;
    for (nu, formulation, pressures) in cases {
        for (name, w, material) in materials(nu) {
            let t = LargeStrainTissue {
                mesh: &mesh,
                materials: vec![material.into()],
                supports: Supports::plane_strain(),
                formulation,
            };
            for p in pressures {
                let alpha = lame_alpha(nu);
                let (exact, core_strain) = cylinder_ode(w.as_ref(), p, 1.0 + 2.0 * alpha * p);
                let solution = solve(&t, &[p], &NewtonSettings::default()).unwrap();
                let fe = skin_displacement(&mesh, &solution.u_m);
                let error = (fe - exact).abs() / exact.abs();
                worst = worst.max(error);
                println!(
                    "{name}, nu {nu}, {formulation:?}, p {:.0} kPa: u_r(B) FE {:.5} mm, ODE {:.5} mm (core strain {:.1} %), error {error:.1e} of u; {} steps",
                    p * 1e-3,
                    fe * 1e3,
                    exact * 1e3,
                    -core_strain * 100.0,
                    solution.steps.len()
                );
            }
        }
    }
    // Measured: at most 1.7e-7 of u (the issue asks 0.5 % of the radius); held to 3x.
    assert!(worst < 5e-7, "{worst}");
}

/// At a load giving about 1e-6 strain the band volumes equal the linear axisymmetric
/// compliance's C p (an independent code path: `axisym::compliance`) to 1e-5, both forms.
#[test]
fn at_a_vanishing_load_the_volumes_are_the_linear_axisymmetric_compliance() {
    let mesh = section(0.06, 3, 0.004);
    let m = linear(0.45);
    for formulation in [Formulation::Displacement, Formulation::Mixed] {
        let options = ReductionOptions {
            formulation,
            ..ReductionOptions::default()
        };
        let c = cuffsim_fem::small_strain::axisym::compliance(
            &mesh,
            &m,
            &Supports::plane_strain(),
            &options,
        )
        .unwrap()
        .c_m3_pa;
        let worst = vanishing_load_error(&mesh, &c, formulation);
        println!("vanishing load, {formulation:?}: largest |V - C p| {worst:.1e} of the largest");
        assert!(worst < 1e-5, "{worst}");
    }
}

/// Swept volumes of revolution against exact values. Moving every node inward by d and along
/// the axis by s sweeps `pi w (B^2 - (B - d)^2)` under a band of width w (the axial shift
/// moves the ring without changing what it encloses); a small smooth displacement sweeps
/// `-b . u` to first order.
#[test]
fn band_volumes_are_the_swept_volumes_of_revolution() {
    let mesh = section(0.06, 3, 0.005);
    let width = 0.02;
    for (d, s) in [(0.004, 0.0), (0.011, -0.003)] {
        let u: Vec<f64> = (0..mesh.nodes.len()).flat_map(|_| [-d, s]).collect();
        let v = mesh.footprint_volumes(&u);
        let exact = PI * width * (B * B - (B - d) * (B - d));
        println!("inward {d} m, along {s} m: V {v:?} m^3, exact {exact:.9e} m^3");
        for vj in v {
            assert!((vj - exact).abs() < 1e-12 * exact, "{vj} vs {exact}");
        }
    }
    let eps = 1e-7;
    let u: Vec<f64> = (mesh.nodes.iter())
        .flat_map(|x| {
            let r = -eps * (1.0 + 0.3 * (90.0 * x[1]).cos()) * x[0] / B;
            [r, 0.2 * eps * (40.0 * x[1]).sin()]
        })
        .collect();
    let b = mesh.footprint_vectors();
    let v = mesh.footprint_volumes(&u);
    for (j, bj) in b.iter().enumerate() {
        let linear = -bj.iter().zip(&u).map(|(a, x)| a * x).sum::<f64>();
        println!(
            "small displacement, band {j}: V {:.9e}, -b . u {linear:.9e}",
            v[j]
        );
        assert!(
            (v[j] - linear).abs() < 1e-5 * linear.abs(),
            "{} vs {linear}",
            v[j]
        );
    }
}

/// Newton converges quadratically on the section too: three bands at unequal pressures, one
/// unloaded, so the edges' load stiffness is unsymmetric and GMRES takes its full tangent.
#[test]
fn newton_converges_quadratically_on_the_section() {
    let mesh = section(0.06, 3, 0.004);
    for formulation in [Formulation::Displacement, Formulation::Mixed] {
        let t = LargeStrainTissue {
            mesh: &mesh,
            materials: vec![std::sync::Arc::new(NeoHookean::from_linear(&linear(0.45)))],
            supports: Supports::plane_strain(),
            formulation,
        };
        let solution = solve(&t, &[20e3, 0.0, 8e3], &NewtonSettings::default()).unwrap();
        let mut checked = 0;
        for step in &solution.steps {
            let r = &step.residuals;
            println!(
                "{formulation:?}, load {:.2}: residuals {:?}",
                step.load_factor, r
            );
            for w in r.windows(2) {
                // Below 1e-13 the residual is at rounding (3e-14 on these meshes, whose
                // band-edge layers are 0.15 h thick).
                if w[0] < 1e-2 && w[1] > 1e-13 {
                    assert!(w[1] < 10.0 * w[0] * w[0], "not quadratic: {r:?}");
                    checked += 1;
                }
            }
        }
        assert!(checked >= 1, "no iteration in the quadratic range");
    }
}

/// The nodal Cauchy stress meets the boundary condition it was solved with: on the skin the
/// follower pressure makes sigma_rr = -p exactly, at every law, in both forms (the mixed
/// form's stress from its pressure unknowns). The radial direction is x in the section's
/// frame. Also the hoop direction is a principal one (no xy or yz shear).
#[test]
fn the_skin_stress_is_the_applied_pressure() {
    let mesh = section(0.01, 1, 0.0025);
    let skin = skin_nodes(&mesh);
    for (nu, formulation, p) in [
        (0.45, Formulation::Displacement, 30e3),
        (0.49, Formulation::Mixed, 140e3),
    ] {
        for (name, _, material) in materials(nu) {
            let t = LargeStrainTissue {
                mesh: &mesh,
                materials: vec![material.into()],
                supports: Supports::plane_strain(),
                formulation,
            };
            let solution = solve(&t, &[p], &NewtonSettings::default()).unwrap();
            let fields = cuffsim_fem::finite_strain::newton::nodal_fields(&t, &solution).unwrap();
            let error = skin.iter().fold(0.0f64, |w, &n| {
                let s = fields.cauchy_pa[n];
                assert!(s[3].abs() + s[5].abs() < 1e-9 * p, "{s:?}");
                w.max((s[0] + p).abs() / p)
            });
            println!(
                "{name}, {formulation:?}, {:.0} kPa: largest |sigma_rr + p| / p on the skin {error:.1e}",
                p * 1e-3
            );
            // Measured: at most 1.6e-5 in the displacement form, 2.4e-6 in the mixed form
            // (from F alone the mixed form's stress was 1.5e-5 off); held to 3x.
            let limit = if formulation == Formulation::Mixed {
                7.5e-6
            } else {
                5e-5
            };
            assert!(error < limit, "{name}, {formulation:?}: {error}");
        }
    }
}

type Law = std::sync::Arc<dyn HyperelasticMaterial>;

/// Mesh convergence of the band volume at about 20 % strain: the paper phantom (six 33.3 mm
/// bands over 200 mm) with band 4 alone at 30 kPa, which presses its 40 mm of tissue in by
/// 8 mm on average (20 %), in the mixed form at the presets' element sizes (R / 3.5, R / 5.5,
/// R / 7) and at R / 14 and R / 28, for the neo-Hookean law in FEBio's form and in the
/// isochoric/volumetric split. The pressure jumps at the band's edges, where the tissue beside
/// the band is drawn in and strained most; the layers graded towards the edges (0.15 h growing
/// by 3) resolve it. Measured: the split form 0.27, 0.095 and 0.033 % from R / 28 at the
/// presets and 0.004 % between R / 14 and R / 28; FEBio's form 0.30, 0.008 and 0.024 %, and
/// 0.02 %; the linear C p 0.47, 0.12 and 0.09 %. Graded at the band edges as at the ends
/// (h/2 growing by 1.5), the split form's default preset is 1.0 % low.
#[test]
fn the_band_volume_converges_under_refinement() {
    let bone = Some(Bone {
        radius_m: A,
        offset_m: [0.0, 0.0],
    });
    let g = LimbGeometry::cylinder(B, 0.2, bone);
    let m = linear(0.45);
    // (name, law, measured errors at the presets, measured change from R / 14 to R / 28)
    let laws: [(&str, Law, [f64; 3], f64); 2] = [
        (
            "split",
            std::sync::Arc::new(MooneyRivlin::from_linear(&m, 0.0)),
            [0.27e-2, 0.095e-2, 0.033e-2],
            0.004e-2,
        ),
        (
            "FEBio",
            std::sync::Arc::new(NeoHookean::from_linear(&m)),
            [0.30e-2, 0.008e-2, 0.024e-2],
            0.02e-2,
        ),
    ];
    let sizes = [3.5, 5.5, 7.0, 14.0, 28.0];
    let meshes: Vec<AxisymMesh> = sizes
        .iter()
        .map(|per_radius| graded(&g, 6, B / per_radius))
        .collect();
    let pressures = [0.0, 0.0, 0.0, 30e3, 0.0, 0.0];
    let band_4 = |mesh: &AxisymMesh, law: &Law| {
        let t = LargeStrainTissue {
            mesh,
            materials: vec![law.clone()],
            supports: Supports::plane_strain(),
            formulation: Formulation::Auto,
        };
        let solution = solve(&t, &pressures, &NewtonSettings::default()).unwrap();
        let linear = cuffsim_fem::finite_strain::newton::linear_volumes(
            &t,
            &pressures,
            cuffsim_fem::Precision::Double,
        )
        .unwrap();
        (solution.steps.last().unwrap().volumes_m3[3], linear[3])
    };
    for (name, law, measured, finest_change) in &laws {
        let (large, linear): (Vec<f64>, Vec<f64>) =
            meshes.iter().map(|mesh| band_4(mesh, law)).unzip();
        let error = |v: &[f64], k: usize| (v[k] - v[4]).abs() / v[4];
        for (k, per_radius) in sizes.iter().enumerate() {
            println!(
                "{name}, h = R / {per_radius}: {:.4} mL, {:.3} % from R / 28; linear {:.4} mL, {:.3} %",
                large[k] * 1e6,
                error(&large, k) * 100.0,
                linear[k] * 1e6,
                error(&linear, k) * 100.0
            );
        }
        // Converged: the last halving changes the volume by a few parts in 1e5.
        assert!(
            error(&large, 3) < 3.0 * finest_change,
            "{name}: R / 14 to R / 28 changes {}",
            error(&large, 3)
        );
        for (k, measured) in measured.iter().enumerate() {
            assert!(
                error(&large, k) < 3.0 * measured,
                "{name}, preset {k}: {}",
                error(&large, k)
            );
        }
        // The default preset within 0.3 % of the converged volume, the grading's purpose.
        assert!(error(&large, 1) < 0.3e-2, "{name}: {}", error(&large, 1));
        for (k, measured) in [0.47e-2, 0.12e-2, 0.09e-2].iter().enumerate() {
            assert!(
                error(&linear, k) < 3.0 * measured,
                "{name}, linear, preset {k}: {}",
                error(&linear, k)
            );
        }
    }
}
