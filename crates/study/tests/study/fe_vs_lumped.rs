//! The FE tissue against the lumped model, through the one integrator they share
//! (docs/model.md section 5: the lumped model is the reduced system with C = diag(A_k / K_s,k)).

use cuffsim_dynamics::{IntegrationSettings, Tissue, Trajectory, simulate};
use cuffsim_fem::{Material, ReductionOptions, Supports, compliance};
use cuffsim_mesh::{Bone, Footprint, LimbGeometry, Preset, mesh_limb};
use cuffsim_study::resolve_str;
use std::path::Path;

const A: f64 = 0.015;
const B: f64 = 0.055;

fn paper_text() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies/paper-phantom-lumped.toml");
    std::fs::read_to_string(p).unwrap()
}

fn solver() -> IntegrationSettings {
    IntegrationSettings {
        rtol: 1e-10,
        ..IntegrationSettings::default()
    }
}

/// Largest difference of p, pc and y over the run, each relative to its own peak, on `b`'s
/// sample times: `a` (an FE run, whose bladders can lift off) may hold more rows, a pair at
/// each lift-off or touch-down it located.
fn max_rel_diff(a: &Trajectory, b: &Trajectory) -> [f64; 3] {
    let mut rows = Vec::with_capacity(b.time_s.len());
    let mut from = 0;
    for t in &b.time_s {
        let at = (from..a.time_s.len())
            .find(|&i| a.time_s[i] == *t)
            .unwrap_or_else(|| panic!("no row at t = {t}"));
        rows.push(at);
        from = at + 1;
    }
    let mut out = [0.0f64; 3];
    for (sa, sb) in a.bladders.iter().zip(&b.bladders) {
        for (q, (x, y)) in [
            (&sa.p_pa, &sb.p_pa),
            (&sa.pc_pa, &sb.pc_pa),
            (&sa.y_m, &sb.y_m),
        ]
        .into_iter()
        .enumerate()
        {
            let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let d = (rows.iter().zip(y)).fold(0.0f64, |m, (&i, v)| m.max((x[i] - v).abs()));
            out[q] = out[q].max(d / peak);
        }
    }
    out
}

fn bundled(name: &str) -> (std::path::PathBuf, String) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../studies")
        .join(name);
    let text = std::fs::read_to_string(&p).unwrap();
    (p, text)
}

#[test]
fn one_band_on_a_plane_strain_cylinder_matches_the_lumped_model_with_k_lame() {
    // The bundled regression study: one band over a 50 mm slice on a 15 mm bone, sliding ends.
    let (path, text) = bundled("lumped-vs-fe.toml");
    let study = cuffsim_study::resolve_str(&path, &text).unwrap();
    let Some(fe) = study.tissue.fe() else {
        panic!("an FE study")
    };
    let m = fe.material;
    let k_lame = 2.0 * ((m.lambda() + m.mu()) * B * B + m.mu() * A * A) / (B * (B * B - A * A));
    let (tissue, _) = cuffsim_tissue::reduced_tissue(&study, false).unwrap();
    let area = study.bladders[0].area_m2;
    let lumped = study.network(Tissue::lumped(&[area], &[k_lame], &[0.0]));
    let fe_net = study.network(tissue);
    let d = max_rel_diff(
        &simulate(&fe_net, &solver()).unwrap(),
        &simulate(&lumped, &solver()).unwrap(),
    );
    println!(
        "FE vs lumped (K_s = K_lame): max relative difference p {:e}, pc {:e}, y {:e}",
        d[0], d[1], d[2]
    );
    // docs/verification.md: within 1.5e-5 of the peaks (measured 1.4e-5 in pc); held to about 3x that.
    assert!(d.iter().all(|&x| x < 4.5e-5), "{d:?}");
}

#[test]
fn damped_fe_tissue_settles_on_its_static_equilibrium() {
    // Kelvin-Voigt tissue (tau = 0.5 s) and a long hold: at the end the tissue has caught up,
    // z = pc, so the swept volumes obey dV = C pc (during creep dV = C z differs).
    let (path, text) = bundled("paper-phantom.toml");
    let text = text
        .replace("mesh = \"default\"", "mesh = \"coarse\"")
        .replace("retardation_time = \"0 s\"", "retardation_time = \"0.5 s\"")
        .replace("hold = \"10 s\"", "hold = \"60 s\"");
    let study = cuffsim_study::resolve_str(&path, &text).unwrap();
    let (tissue, _) = cuffsim_tissue::reduced_tissue(&study, false).unwrap();
    let c = tissue.compliance_m3_pa.clone();
    let net = study.network(tissue);
    let tr = simulate(
        &net,
        &IntegrationSettings {
            rtol: 1e-11,
            ..IntegrationSettings::default()
        },
    )
    .unwrap();
    let n = 6;
    // Bladder k holds over [k + 20, k + 80] s: at 80 s all hold, 55 s after the last inflation.
    let i = tr
        .time_s
        .iter()
        .position(|&t| (t - 80.0).abs() < 1e-9)
        .unwrap();
    let j = tr
        .time_s
        .iter()
        .position(|&t| (t - 25.0).abs() < 1e-9)
        .unwrap();
    let residual = |i: usize| -> f64 {
        (0..n)
            .map(|k| {
                let dv = net.bladders[k].area_m2 * tr.bladders[k].y_m[i];
                let cpc: f64 = (0..n).map(|l| c[k * n + l] * tr.bladders[l].pc_pa[i]).sum();
                (dv - cpc).abs() / dv.abs()
            })
            .fold(0.0, f64::max)
    };
    assert!(residual(i) < 1e-9, "equilibrium residual {:e}", residual(i));
    // And it is a real check: at the end of inflation the tissue still creeps.
    assert!(
        residual(j) > 1e-3,
        "no creep at the end of inflation: {:e}",
        residual(j)
    );
}

/// What the neighbours' cross-talk does to the paper study when all six bladders inflate
/// together: the full C against the lumped model calibrated to the same diagonal
/// (K_s = A_k / C_kk). (This test used to compare C forced diagonal with that lumped model,
/// which holds by construction for any C; the FE side is checked against K_lame above.)
#[test]
fn six_bands_cross_talk_changes_the_paper_study_as_the_readme_says() {
    let study = resolve_str(Path::new("paper.toml"), &paper_text()).unwrap();
    let l = 0.2;
    let g = LimbGeometry::cylinder(
        B,
        l,
        Some(Bone {
            radius_m: A,
            offset_m: [0.0, 0.0],
        }),
    );
    let fps: Vec<Footprint> = Footprint::tile(l, 6);
    let mesh = mesh_limb(&g, &fps, Preset::Coarse.element_size_m(B)).unwrap();
    let m = Material {
        youngs_modulus_pa: 50e3,
        poisson_ratio: 0.45,
    };
    let s = Supports::plane_strain();
    let c = compliance(&mesh, &[m], &s, &ReductionOptions::default())
        .unwrap()
        .c_m3_pa;
    let n = 6;
    let areas: Vec<f64> = study.bladders.iter().map(|b| b.area_m2).collect();
    let ks: Vec<f64> = (0..n).map(|k| areas[k] / c[k * n + k]).collect();
    let lumped = study.network(Tissue::lumped(&areas, &ks, &[0.0; 6]));
    let full = study.network(Tissue {
        compliance_m3_pa: c,
        retardation_s: vec![0.0; n],
    });
    let x = max_rel_diff(
        &simulate(&full, &solver()).unwrap(),
        &simulate(&lumped, &solver()).unwrap(),
    );
    println!(
        "cross-talk: max relative change of p {:.3e}, pc {:.3e}, y {:.3e}",
        x[0], x[1], x[2]
    );
    // docs/verification.md: 27.5 % and 43.5 % (measured 0.2754 and 0.4345).
    assert!((x[0] - 0.275).abs() < 0.005, "p changed by {:.4}", x[0]);
    assert!((x[1] - 0.435).abs() < 0.005, "pc changed by {:.4}", x[1]);
}
