//! The analytic check of MODEL.md section 5: a hollow cylinder on a fixed bone (a = 15 mm,
//! b = 55 mm), sliding ends (plane strain), uniform pressure on the whole skin. The inward skin
//! displacement is y = p / K_lame, K_lame = 2 [(lambda + mu) b^2 + mu a^2] / (b (b^2 - a^2)).

use cuffsim_fem::{Material, Options, Supports, compliance};
use cuffsim_mesh::{Bone, Footprint, LimbGeometry, Preset, mesh_limb};
use std::f64::consts::PI;

const A: f64 = 0.015;
const B: f64 = 0.055;

fn k_lame(m: &Material) -> f64 {
    let (l, mu) = (m.lambda(), m.mu());
    2.0 * ((l + mu) * B * B + mu * A * A) / (B * (B * B - A * A))
}

/// Mean inward skin displacement per pascal, m/Pa, from the one-footprint compliance.
fn fe_displacement(m: Material, length: f64, h: f64) -> (f64, usize) {
    let g = LimbGeometry::cylinder(
        B,
        length,
        Some(Bone {
            radius_m: A,
            offset_m: [0.0, 0.0],
        }),
    );
    let fp = [Footprint {
        z_center_m: length / 2.0,
        width_m: length,
        sector: None,
    }];
    let mesh = mesh_limb(&g, &fp, h).unwrap();
    let s = Supports::plane_strain();
    let c = compliance(&mesh, &[m], &s, &Options::default()).unwrap();
    (c.c_m3_pa[0] / (2.0 * PI * B * length), c.stats.free_dofs)
}

#[test]
fn lame_cylinder_matches_the_analytic_stiffness_at_the_default_preset() {
    for nu in [0.3, 0.45] {
        let m = Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: nu,
        };
        let h = Preset::Default.element_size_m(B);
        let (y, dofs) = fe_displacement(m, 0.05, h);
        let exact = 1.0 / k_lame(&m);
        let err = (y - exact).abs() / exact;
        println!(
            "nu = {nu}: y/p = {y:e} m/Pa, Lame {exact:e}, relative error {err:e}, {dofs} unknowns"
        );
        assert!(err < 5e-3, "nu = {nu}: relative error {err}");
    }
}

#[test]
fn stress_at_a_sample_point_matches_lame() {
    // Radial, hoop and axial stress of the Lame solution at r = 35 mm under unit pressure, by
    // the displacement form (nu = 0.45) and by the mixed form with its pressure (nu = 0.499).
    for nu in [0.45, 0.499] {
        let m = Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: nu,
        };
        let length = 0.05;
        let g = LimbGeometry::cylinder(
            B,
            length,
            Some(Bone {
                radius_m: A,
                offset_m: [0.0, 0.0],
            }),
        );
        let fp = [Footprint {
            z_center_m: length / 2.0,
            width_m: length,
            sector: None,
        }];
        let mesh = mesh_limb(&g, &fp, 0.008).unwrap();
        let c = compliance(&mesh, &[m], &Supports::plane_strain(), &Options::default()).unwrap();
        assert_eq!(
            c.pressure.is_some(),
            nu >= cuffsim_fem::mixed::MIXED_FROM_NU
        );
        let (l, mu) = (m.lambda(), m.mu());
        let alpha = -1.0 / (2.0 * (l + mu) + 2.0 * mu * A * A / (B * B));
        let beta = -alpha * A * A;
        let r = 0.035;
        let srr = 2.0 * (l + mu) * alpha - 2.0 * mu * beta / (r * r);
        let stt = 2.0 * (l + mu) * alpha + 2.0 * mu * beta / (r * r);
        let szz = 2.0 * l * alpha;
        let at = cuffsim_fem::sample::locate(&mesh, [r, 0.0, 0.02]).expect("inside");
        let sig = cuffsim_fem::sample::stresses(&mesh, &[m], &c.phi, c.pressure.as_deref(), &at)[0];
        // On the x axis: xx is radial, yy is hoop.
        for (got, want) in [(sig[0], srr), (sig[1], stt), (sig[2], szz)] {
            assert!(
                (got - want).abs() < 5e-3,
                "nu {nu}: {got} vs {want} (stress per unit pressure)"
            );
        }
        let p_mean = cuffsim_fem::sample::mean_pressure(&sig);
        assert!((p_mean + (srr + stt + szz) / 3.0).abs() < 5e-3);
        assert!(cuffsim_fem::sample::locate(&mesh, [0.06, 0.0, 0.02]).is_none());
        assert!(
            cuffsim_fem::sample::locate(&mesh, [0.01, 0.0, 0.02]).is_none(),
            "a point in the bone"
        );
    }
}

#[test]
fn mixed_form_matches_lame_near_incompressibility() {
    for nu in [0.49, 0.499, 0.4999] {
        let m = Material {
            youngs_modulus_pa: 50e3,
            poisson_ratio: nu,
        };
        let (y, _) = fe_displacement(m, 0.05, Preset::Default.element_size_m(B));
        let err = (y * k_lame(&m) - 1.0).abs();
        assert!(err < 5e-3, "nu = {nu}: relative error {err}");
    }
}
