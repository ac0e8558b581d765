//! The lumped limit of the large-strain tissue: one band over the whole of a plane-strain phantom (the section with
//! sliding ends, so every cross-section deforms alike) is a lumped bladder whose tissue spring
//! is the neo-Hookean cylinder's pressure-volume curve. The curve comes from the radial
//! equilibrium ODE solved by shooting (`common::cylinder_ode`, the law's energy written out by
//! hand), not from cuffsim's elements; the bladder's cycle on it is run by the same integrator
//! as the cycle on the reduced large-strain model and its response surface, and the two agree.

use cuffsim_dynamics::{
    Bladder, IntegrationSettings, Network, Tissue, TissueResponse, Trajectory, simulate_on,
};
use cuffsim_fem::Formulation;
use cuffsim_fem::Supports;
use cuffsim_fem::finite_strain::hyperelastic::{HyperelasticMaterial, NeoHookean};
use cuffsim_fem::reduced::response_surface::ResponseSurface;
use cuffsim_fem::reduced::{ReducedSettings, build};
use cuffsim_mesh::axisym::mesh_axisym;
use cuffsim_mesh::{Bone, Footprint, LimbGeometry};
use cuffsim_pneumatics::{Air, Inflation, IsoReference, Orifice, Schedule, Valving};
use std::f64::consts::PI;
use std::sync::Arc;

use crate::common::{A, B, cylinder_ode, lame_alpha, linear, materials};

/// The band's length (the section's), m.
const LENGTH: f64 = 0.02;
const NU: f64 = 0.45;

/// A lumped tissue: the inward volume under the band as a cubic Hermite interpolant of the
/// ODE's curve at equally spaced loads (values and central-difference slopes).
struct Curve {
    step_pa: f64,
    volumes_m3: Vec<f64>,
    slopes_m3_pa: Vec<f64>,
    tau: Vec<f64>,
}

impl Curve {
    fn new(top_pa: f64, intervals: usize) -> Curve {
        let (_, w, _) = materials(NU).into_iter().next().expect("neo-Hookean first");
        let alpha = lame_alpha(NU);
        let volume = |p: f64| {
            if p == 0.0 {
                return 0.0;
            }
            let (u, _) = cylinder_ode(w.as_ref(), p, 1.0 + 2.0 * alpha * p);
            PI * (B * B - (B + u) * (B + u)) * LENGTH
        };
        let step_pa = top_pa / intervals as f64;
        let h = 1.0; // Pa: the ODE's answers are good to about 1e-9 of p
        let loads: Vec<f64> = (0..=intervals).map(|i| i as f64 * step_pa).collect();
        let volumes_m3 = loads.iter().map(|&p| volume(p)).collect();
        let slopes_m3_pa = (loads.iter())
            .map(|&p| {
                if p == 0.0 {
                    // At rest the slope is the linear Lame compliance, 2 pi B L |u|/p.
                    -2.0 * PI * B * LENGTH * alpha * (B - A * A / B)
                } else {
                    (volume(p + h) - volume(p - h)) / (2.0 * h)
                }
            })
            .collect();
        Curve {
            step_pa,
            volumes_m3,
            slopes_m3_pa,
            tau: vec![0.0],
        }
    }

    /// The interpolant and its derivative at z.
    fn at(&self, z: f64) -> (f64, f64) {
        let last = self.volumes_m3.len() - 2;
        let i = ((z / self.step_pa).floor().max(0.0) as usize).min(last);
        let (h, t) = (self.step_pa, z / self.step_pa - i as f64);
        let (v0, v1) = (self.volumes_m3[i], self.volumes_m3[i + 1]);
        let (d0, d1) = (self.slopes_m3_pa[i] * h, self.slopes_m3_pa[i + 1] * h);
        let (t2, t3) = (t * t, t * t * t);
        let value = (2.0 * t3 - 3.0 * t2 + 1.0) * v0
            + (t3 - 2.0 * t2 + t) * d0
            + (-2.0 * t3 + 3.0 * t2) * v1
            + (t3 - t2) * d1;
        let slope = ((6.0 * t2 - 6.0 * t) * v0
            + (3.0 * t2 - 4.0 * t + 1.0) * d0
            + (-6.0 * t2 + 6.0 * t) * v1
            + (3.0 * t2 - 2.0 * t) * d1)
            / h;
        (value, slope)
    }
}

impl TissueResponse for Curve {
    fn footprints(&self) -> usize {
        1
    }
    fn retardation_s(&self) -> &[f64] {
        &self.tau
    }
    fn volumes(&self, z: &[f64], dv: &mut [f64]) {
        dv[0] = self.at(z[0]).0;
    }
    fn jacobian(&self, z: &[f64], jac: &mut [f64]) {
        jac[0] = self.at(z[0]).1;
    }
    fn is_linear(&self) -> bool {
        false
    }
}

/// The reduced model's response surface as a tissue (what `tissue::large_strain` reads).
struct Surface {
    surface: ResponseSurface,
    tau: Vec<f64>,
}

impl TissueResponse for Surface {
    fn footprints(&self) -> usize {
        1
    }
    fn retardation_s(&self) -> &[f64] {
        &self.tau
    }
    fn volumes(&self, z: &[f64], dv: &mut [f64]) {
        self.surface.evaluate(z, dv, None);
    }
    fn jacobian(&self, z: &[f64], jac: &mut [f64]) {
        self.surface.jacobian(z, jac);
    }
    fn is_linear(&self) -> bool {
        false
    }
    fn load_range(&self) -> Option<cuffsim_dynamics::LoadRange> {
        Some(cuffsim_dynamics::LoadRange {
            top_pa: self.surface.range_pa(),
        })
    }
}

/// The paper's bladder on the band: h0 3 mm, laminated walls (K_w 2.5e6 Pa/m), the paper's
/// orifice, its pump flow per footprint area (7 mg/s on 33 mm), 20 s inflation, 10 s hold,
/// 8 s deflation.
fn network() -> Network {
    let area = 2.0 * PI * B * LENGTH;
    let bladder = Bladder {
        area_m2: area,
        initial_volume_m3: area * 3e-3,
        wall_stiffness_pa_m: 2.5e6,
        wall_damping_pa_s_m: 0.0,
        shell_compliance_m3_pa: 0.0,
        schedule: Schedule {
            inflate_s: 20.0,
            hold_s: 10.0,
            deflate_s: 8.0,
            cycles: 1,
            delay_s: 0.0,
        },
        valving: Valving {
            inflation: Inflation::Pump {
                mass_flow_kg_s: 7e-6 * LENGTH / (0.2 / 6.0),
            },
            set_pressure_pa: None,
            relief: None,
            exhaust: Orifice {
                sonic_conductance_m3_s_pa: 1.2e-9,
                critical_ratio: 0.5,
                subsonic_index: 0.5,
                laminar_ratio: 0.999,
            },
            leak: None,
        },
    };
    Network {
        air: Air::default(),
        reference: IsoReference::default(),
        bladders: vec![bladder],
        // Only its shape is read: the runs pass their own tissue.
        tissue: Tissue::lumped(&[area], &[1e6], &[0.0]),
    }
}

/// The largest difference of two runs' p, pc and y, each over its series' largest value.
fn difference(a: &Trajectory, b: &Trajectory) -> f64 {
    assert_eq!(a.time_s, b.time_s);
    let (x, y) = (&a.bladders[0], &b.bladders[0]);
    [(&x.p_pa, &y.p_pa), (&x.pc_pa, &y.pc_pa), (&x.y_m, &y.y_m)]
        .iter()
        .map(|(u, v)| {
            let scale = u.iter().fold(0.0f64, |m, s| m.max(s.abs()));
            (u.iter().zip(v.iter()))
                .map(|(s, t)| (s - t).abs() / scale)
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn one_band_on_the_plane_strain_phantom_is_the_lumped_neo_hookean_cylinder() {
    let net = network();
    let settings = IntegrationSettings {
        rtol: 1e-9,
        ..IntegrationSettings::default()
    };
    // The lumped bladder on the ODE's curve first: its peak load sets the model's range.
    let curve = Curve::new(80e3, 80);
    let lumped = simulate_on(&net, &curve, &settings).unwrap();
    let peak = lumped.bladders[0]
        .pc_pa
        .iter()
        .fold(0.0f64, |m, v| m.max(*v));
    assert!(peak < 80e3, "the curve covers the cycle: {peak}");
    let mesh = mesh_axisym(
        &LimbGeometry::cylinder(
            B,
            LENGTH,
            Some(Bone {
                radius_m: A,
                offset_m: [0.0, 0.0],
            }),
        ),
        &Footprint::tile(LENGTH, 1),
        0.0025,
    )
    .unwrap();
    let material: Arc<dyn HyperelasticMaterial> = Arc::new(NeoHookean::from_linear(&linear(NU)));
    let model = build(
        Arc::new(mesh),
        vec![material],
        Supports::plane_strain(),
        Formulation::Displacement,
        &ReducedSettings {
            range_pa: 1.25 * peak,
            ..ReducedSettings::default()
        },
    )
    .unwrap();
    let (surface, report) = model.tabulate(4).unwrap();
    let reduced = simulate_on(
        &net,
        &Surface {
            surface,
            tau: vec![0.0],
        },
        &settings,
    )
    .unwrap();
    let error = difference(&lumped, &reduced);
    // Not the same by construction: the linear tissue of the same E and nu (the curve's slope
    // at rest) runs far from both.
    let c0 = curve.slopes_m3_pa[0];
    let linear = simulate_on(
        &net,
        &Tissue {
            compliance_m3_pa: vec![c0],
            retardation_s: vec![0.0],
        },
        &settings,
    )
    .unwrap();
    let apart = difference(&lumped, &linear);
    let strain = -cylinder_ode(
        materials(NU)[0].1.as_ref(),
        peak,
        1.0 + 2.0 * lame_alpha(NU) * peak,
    )
    .1;
    println!(
        "peak pc {:.2} kPa (core strain {:.1} %): reduced model against the lumped curve \
         {error:.1e} of each series' largest value, the linear tissue {apart:.1e}; surface \
         {report:?}",
        peak * 1e-3,
        100.0 * strain
    );
    // Measured 3.0e-4 at 48.6 kPa and 20 % strain at the core (the surface's own error
    // against the model is 3.8e-4 of the volume), the linear tissue is 0.21 away; held to 3x.
    assert!(error < 9e-4, "{error}");
    assert!(apart > 30.0 * error, "{apart} against {error}");
}
