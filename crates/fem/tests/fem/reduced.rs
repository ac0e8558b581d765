//! The reduced large-strain model against the full-order static solver it reduces:
//! the linear compliance at a vanishing load, the footprint volumes at random pressure
//! combinations inside its range, the Jacobian against differences of its own volumes, and
//! the refusal outside the range.

use cuffsim_fem::finite_strain::hyperelastic::{HyperelasticMaterial, NeoHookean};
use cuffsim_fem::finite_strain::newton::{
    LargeStrainTissue, NewtonSettings, nodal_fields, solve, stress_at,
};
use cuffsim_fem::reduced::{ReducedError, ReducedSettings, build};
use cuffsim_fem::{Formulation, ReductionOptions, Supports};
use cuffsim_mesh::EdgeGrading;
use cuffsim_mesh::axisym::{AxisymMesh, mesh_axisym_sized};
use cuffsim_mesh::{Bone, Footprint, LimbGeometry};
use std::sync::Arc;

use crate::common::{A, B, linear};

/// The phantom's half-section (bone A, skin B), 120 mm long with three bands.
fn section(element_m: f64) -> AxisymMesh {
    let bone = Some(Bone {
        radius_m: A,
        offset_m: [0.0, 0.0],
    });
    mesh_axisym_sized(
        &LimbGeometry::cylinder(B, 0.12, bone),
        &Footprint::tile(0.12, 3),
        element_m,
        element_m,
        EdgeGrading::LargeStrain,
    )
    .unwrap()
}

/// The reduced model of the three-band section, mixed form, default settings (20 kPa).
fn mixed_section_model() -> cuffsim_fem::reduced::ReducedModel {
    section_model(&Arc::new(section(0.008)), Formulation::Mixed)
}

/// The reduced model of `mesh` in `form` (the ln J neo-Hookean at nu 0.45), default settings.
fn section_model(mesh: &Arc<AxisymMesh>, form: Formulation) -> cuffsim_fem::reduced::ReducedModel {
    build(
        mesh.clone(),
        neo_hookean(0.45),
        Supports::plane_strain(),
        form,
        &ReducedSettings::default(),
    )
    .unwrap()
}

/// The linear axisymmetric compliance of `mesh` in `form` (the small-strain code, an
/// independent path from the reduced model's), with its unit-load fields.
fn linear_compliance(mesh: &AxisymMesh, form: Formulation) -> cuffsim_fem::TissueCompliance {
    let options = ReductionOptions {
        formulation: form,
        ..ReductionOptions::default()
    };
    cuffsim_fem::small_strain::axisym::compliance(
        mesh,
        &linear(0.45),
        &Supports::plane_strain(),
        &options,
    )
    .unwrap()
}

fn neo_hookean(nu: f64) -> Vec<Arc<dyn HyperelasticMaterial>> {
    vec![Arc::new(NeoHookean::from_linear(&linear(nu)))]
}

/// Pressures drawn in [0, top] (a fixed sequence).
fn random_pressures(count: usize, n: usize, top: f64) -> Vec<Vec<f64>> {
    let mut x: u64 = 12345;
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..count)
        .map(|_| (0..n).map(|_| top * next()).collect())
        .collect()
}

/// The reduced volumes against full-order static solves at 20 random pressure combinations on
/// every band inside the range (the count), both forms, on the section, and at 3 on a
/// 3D slice; measured at most 1.12e-3 of the largest volume on the section, held to 3e-3 (the
/// issue asks 1e-2).
#[test]
fn the_reduced_model_matches_full_order_static_solves() {
    let section = Arc::new(section(0.008));
    for form in [Formulation::Displacement, Formulation::Mixed] {
        let (worst, strain) = against_full_order(section.clone(), form, 20);
        println!(
            "section, {form:?}: largest volume error {worst:.2e} of the largest volume, \
             peak strain {strain:.2e} of itself"
        );
        assert!(worst < 3e-3, "{worst}");
        // The peak principal strain of the state set on the whole mesh from the reduced
        // coordinates (ReducedModel::fields), against the full solve's; held to 3x the
        // measured figure.
        assert!(strain < 3.0 * STRAIN_MEASURED_SECTION, "{strain}");
    }
}

/// The same on the 3D tetrahedra (a 40 mm slice with two bands, the mixed form): the skin's
/// curved faces and the footprints' lateral strips in the volume cubic. Measured 1.8e-5, held
/// to 6e-5.
#[test]
fn the_reduced_model_matches_full_order_static_solves_in_3d() {
    let bone = Some(Bone {
        radius_m: A,
        offset_m: [0.0, 0.0],
    });
    let mesh = cuffsim_mesh::mesh_limb_graded(
        &LimbGeometry::cylinder(B, 0.04, bone),
        &Footprint::tile(0.04, 2),
        0.012,
        EdgeGrading::LargeStrain,
    )
    .unwrap();
    let (worst, strain) = against_full_order(Arc::new(mesh), Formulation::Mixed, 3);
    println!(
        "3D slice, mixed: largest volume error {worst:.2e} of the largest volume, peak strain \
         {strain:.2e} of itself"
    );
    assert!(worst < 6e-5, "{worst}");
    assert!(strain < 3.0 * STRAIN_MEASURED_3D, "{strain}");
}

/// The peak principal Green-Lagrange strain's largest relative error, measured (section: 1.1e-2
/// displacement form, 3.4e-2 mixed; 3D slice 3.5e-3): a local peak at a band's edge, which the
/// basis of footprint responses resolves less well than the volumes it integrates.
const STRAIN_MEASURED_SECTION: f64 = 3.4e-2;
const STRAIN_MEASURED_3D: f64 = 3.5e-3;

/// The largest footprint-volume error of the reduced model (range 20 kPa, the ln J
/// neo-Hookean at nu 0.45) against [`solve`] at `count` random pressure combinations, over the
/// largest volume; and the largest relative error of the peak principal strain.
fn against_full_order<M: cuffsim_fem::finite_strain::newton::Domain + Send + 'static>(
    mesh: Arc<M>,
    form: Formulation,
    count: usize,
) -> (f64, f64) {
    let settings = ReducedSettings {
        range_pa: 20e3,
        ..ReducedSettings::default()
    };
    let model = build(
        mesh.clone(),
        neo_hookean(0.45),
        Supports::plane_strain(),
        form,
        &settings,
    )
    .unwrap();
    println!("{:?}", model.report);
    let tissue = LargeStrainTissue {
        mesh: mesh.as_ref(),
        materials: neo_hookean(0.45),
        supports: Supports::plane_strain(),
        formulation: form,
    };
    let n = model.footprints();
    let mut worst: f64 = 0.0;
    let mut strain: f64 = 0.0;
    for z in random_pressures(count, n, 20e3) {
        let full = solve(&tissue, &z, &NewtonSettings::default()).unwrap();
        let v_full = &full.steps.last().unwrap().volumes_m3;
        let reduced = model.equilibrium(&z, None).unwrap();
        let largest = v_full.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let err = (v_full.iter().zip(&reduced.volumes_m3))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / largest;
        worst = worst.max(err);
        let e_full = nodal_fields(&tissue, &full)
            .unwrap()
            .peak_principal_strain
            .0;
        let e_reduced = model.fields(&reduced.q).unwrap().peak_principal_strain.0;
        // The peak is the principal strain of largest magnitude, with its sign: where a
        // stretch and a compression of nearly the same size meet at a band's edge, the two
        // solutions may pick either, so their magnitudes are compared.
        strain = strain.max((e_reduced.abs() - e_full.abs()).abs() / e_full.abs());
    }
    (worst, strain)
}

/// At a vanishing load the reduced model is the linear Galerkin model, whose basis holds the
/// exact footprint responses: dV/dz equals the linear axisymmetric compliance (an independent
/// code path, `axisym::compliance`), and V = C z.
#[test]
fn at_a_vanishing_load_the_jacobian_is_the_linear_compliance() {
    let mesh = Arc::new(section(0.008));
    for form in [Formulation::Displacement, Formulation::Mixed] {
        let c = linear_compliance(&mesh, form).c_m3_pa;
        let model = section_model(&mesh, form);
        // At 1e-3 Pa the law's own nonlinearity, of order z / mu, is near 6e-8; much smaller
        // loads meet the stresses' rounding (eps mu) instead.
        let z = [1e-3, 2e-3, 0.5e-3];
        let state = model.equilibrium(&z, None).unwrap();
        let cmax = c.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let jac = (state.jacobian_m3_pa.iter().zip(&c))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / cmax;
        let cz: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| c[3 * i + j] * z[j]).sum())
            .collect();
        let vol = (state.volumes_m3.iter().zip(&cz))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / cz.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        println!("{form:?}: |dV/dz - C| {jac:.1e} of C_max, |V - C z| {vol:.1e}");
        // Measured 2.0e-8 and 1.2e-8.
        assert!(jac < 6e-8 && vol < 4e-8, "{jac} {vol}");
    }
}

/// dV/dz against central differences of the model's own volumes at a load across the range,
/// and the refusal outside it.
#[test]
fn the_jacobian_is_the_derivative_of_the_volumes_and_the_range_is_enforced() {
    let model = mixed_section_model();
    let z = [12e3, 4e3, 17e3];
    let at = model.equilibrium(&z, None).unwrap();
    let h = 1.0;
    let mut worst: f64 = 0.0;
    let scale = at.jacobian_m3_pa.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    for j in 0..3 {
        let mut zp = z;
        let mut zm = z;
        zp[j] += h;
        zm[j] -= h;
        let vp = model.equilibrium(&zp, Some(&at.q)).unwrap().volumes_m3;
        let vm = model.equilibrium(&zm, Some(&at.q)).unwrap().volumes_m3;
        for i in 0..3 {
            let fd = (vp[i] - vm[i]) / (2.0 * h);
            worst = worst.max((fd - at.jacobian_m3_pa[3 * i + j]).abs() / scale);
        }
    }
    println!("dV/dz against differences: {worst:.1e} of its largest entry");
    // Measured 5.7e-11.
    assert!(worst < 2e-10, "{worst}");
    // A load near zero (a bladder lifting off) from the loaded state: the relative residual
    // cannot fall below the deformation gradient's rounding over so small a strain, and the
    // state is accepted at the range's rounding (without that, Newton failed here at a
    // relative residual of 3.2e-5). Its volume is the linear one, the compliance at rest
    // times the load, to that rounding: 1e-7 Pa on 50 kPa is a strain of 2e-12, which F - I
    // holds to 1.1e-16 / 2e-12 = 5.5e-5 of itself. Measured 3.6e-5 from the loaded state and
    // 2.8e-5 from rest (the two differ by rounding alone, 2.1e-6 to 8.8e-6).
    let tiny = [0.0, 0.0, 1e-7];
    let rest = model.equilibrium(&[0.0; 3], None).unwrap();
    let linear = rest.jacobian_m3_pa[8] * tiny[2];
    for start in [Some(at.q.as_slice()), None] {
        let v = model.equilibrium(&tiny, start).unwrap().volumes_m3[2];
        let gap = (v - linear).abs() / linear;
        assert!(linear > 0.0 && gap < 1.1e-4, "{gap:e}");
    }
    let err = model.equilibrium(&[0.0, 25e3, 0.0], None).unwrap_err();
    assert!(
        matches!(err, ReducedError::OutOfRange { footprint: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("0 to 20000 Pa"), "{err}");
}

/// The response surface against the reduced model it stands for, at points it was not fitted
/// to: the error falls with the degree (measured on the three-band section, mixed form, 20 kPa:
/// 5.5e-3, 2.6e-4, 9.8e-5, 1.4e-5, 1.1e-6 of the largest volume for degrees 2 to 6); the
/// runs' degree 4 is held to 3e-4. The surface's own samples and checks mostly start from a
/// solved neighbour; here degree 4 is also held to 3e-4 against equilibria each solved from
/// rest to the default tolerance, at 8 other points (measured 1.21e-4).
#[test]
fn the_response_surface_stands_for_the_reduced_model() {
    let model = mixed_section_model();
    let errors: Vec<f64> = (2..=6)
        .map(|degree| {
            let (_, report) = model.tabulate(degree).unwrap();
            println!("{report:?}");
            report.volume_error
        })
        .collect();
    assert!(errors[2] < 3e-4, "{errors:?}");
    assert!(errors[4] < errors[2] && errors[2] < errors[0], "{errors:?}");
    let (surface, _) = model.tabulate(4).unwrap();
    let n = model.footprints();
    let (mut worst, mut largest) = (0.0f64, 0.0f64);
    for z in random_pressures(8, n, model.range_pa()) {
        let from_rest = model.equilibrium(&z, None).unwrap();
        let mut v = vec![0.0; n];
        surface.evaluate(&z, &mut v, None);
        for (a, b) in v.iter().zip(&from_rest.volumes_m3) {
            worst = worst.max((a - b).abs());
            largest = largest.max(b.abs());
        }
    }
    println!(
        "surface against equilibria from rest: {:.2e}",
        worst / largest
    );
    assert!(worst < 3e-4 * largest, "{:.2e}", worst / largest);
}

/// The stress the reduced model gives at a point (a vein's station), three ways:
/// - at a vanishing load it is the linear stress `sum_j z_j s_j` of the small-strain
///   axisymmetric code (`axisym::stresses_at` on `axisym::compliance`'s unit fields, an
///   independent code path: the linear element's strain and D, not the hyperelastic law), all
///   six components, at points on and off the x-z plane (the turn to the point's angle);
/// - at loads across the range it is the full-order static solve's stress at the same point
///   (`load::stress_at` on `solve`'s state), to the reduced model's own error;
/// - [`ReducedModel::stress_at`] from the element's rows equals `load::stress_at` on the
///   state set on the whole mesh (`ReducedModel::solution`): the probe's restriction to one
///   element changes nothing (a construction check).
#[test]
fn the_stress_at_a_point_is_the_linear_one_at_a_vanishing_load_and_the_full_solves_at_load() {
    let mesh = Arc::new(section(0.008));
    let angle = 0.7f64;
    let points = [
        [0.020, 0.0, 0.06],
        [0.035, 0.0, 0.03],
        [0.050 * angle.cos(), 0.050 * angle.sin(), 0.09],
        [0.030 * angle.cos(), -0.030 * angle.sin(), 0.105],
    ];
    for form in [Formulation::Displacement, Formulation::Mixed] {
        let lin = linear_compliance(&mesh, form);
        let model = section_model(&mesh, form);
        let probes = model.probes(&points).unwrap();
        assert!(
            model.probes(&[[0.06, 0.0, 0.05]]).unwrap()[0].is_none(),
            "outside the skin"
        );
        let z = [1e-3, 2e-3, 0.5e-3];
        let q = model.equilibrium(&z, None).unwrap().q;
        let mut worst: f64 = 0.0;
        for (p, probe) in points.iter().zip(&probes) {
            let per_pa = cuffsim_fem::small_strain::axisym::stresses_at(
                &mesh,
                &linear(0.45),
                &lin.phi,
                lin.pressure.as_deref(),
                *p,
            )
            .unwrap();
            let linear_stress: Vec<f64> = (0..6)
                .map(|c| (0..3).map(|j| z[j] * per_pa[j][c]).sum())
                .collect();
            let reduced = model.stress_at(probe.as_ref().unwrap(), &q).unwrap();
            let scale = linear_stress.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            for c in 0..6 {
                worst = worst.max((reduced[c] - linear_stress[c]).abs() / scale);
            }
        }
        println!("{form:?}: stress at a vanishing load against the linear code: {worst:.1e}");
        // Measured 6.0e-8 (displacement) and 9.2e-9 (mixed): the law's own nonlinearity at
        // 1e-3 Pa, of order z / mu.
        assert!(worst < 2e-7, "{worst}");
    }
    // At load, mixed form (the bundled studies' nu 0.45 takes it).
    let model = mixed_section_model();
    let probes = model.probes(&points).unwrap();
    let tissue = LargeStrainTissue {
        mesh: mesh.as_ref(),
        materials: neo_hookean(0.45),
        supports: Supports::plane_strain(),
        formulation: Formulation::Mixed,
    };
    let (mut worst, mut restricted): (f64, f64) = (0.0, 0.0);
    for z in random_pressures(5, 3, 20e3) {
        let full = solve(&tissue, &z, &NewtonSettings::default()).unwrap();
        let reduced = model.equilibrium(&z, None).unwrap();
        let on_mesh = model.solution(&reduced.q);
        let mean = |s: &[f64; 6]| -(s[0] + s[1] + s[2]) / 3.0;
        let full_p: Vec<f64> = (points.iter())
            .map(|p| mean(&stress_at(&tissue, &full, *p).unwrap().unwrap()))
            .collect();
        let scale = full_p.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        for ((p, probe), f) in points.iter().zip(&probes).zip(&full_p) {
            let probe = probe.as_ref().unwrap();
            let r = model.stress_at(probe, &reduced.q).unwrap();
            worst = worst.max((mean(&r) - f).abs() / scale);
            let whole = stress_at(&tissue, &on_mesh, *p).unwrap().unwrap();
            for c in 0..6 {
                restricted = restricted.max((r[c] - whole[c]).abs() / scale);
            }
        }
    }
    println!(
        "mean pressure at the points against full-order solves: {worst:.2e} of the largest; \
         probe against the whole-mesh state: {restricted:.1e}"
    );
    // Measured 0 (the same bits) and 8.05e-3: a point stress is a local quantity, which the
    // basis of footprint responses resolves less well than the volumes it integrates (1e-3).
    assert!(restricted < 1e-12, "{restricted}");
    assert!(worst < 2.5e-2, "{worst}");
}
