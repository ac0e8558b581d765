//! `cuffsim load` end to end: the large-strain tissue of a study file under a static
//! pressure, its files checked from the files alone; and the study keys of the hyperelastic
//! materials, each bad input a located error with exit code 2.

use crate::common::{bundled_coarse, cuffsim, ok, repo, write};
use serde_json::Value;
use std::path::Path;
use std::process::Output;

/// The bundled neo-Hookean phantom with `[tissue]`'s lines edited: each (old line prefix,
/// replacement lines) replaces the first line starting with it; the coarse mesh.
fn phantom(edits: &[(&str, &str)]) -> String {
    bundled_coarse("paper-phantom-neo-hookean.toml", edits)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// One CSV file's columns by header name.
fn column(text: &str, name: &str) -> Vec<f64> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

/// The compliance matrix of compliance.csv, row-major.
fn compliance(dir: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(dir.join("compliance.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').skip(1).map(|v| v.parse().unwrap()).collect())
        .collect()
}

/// `cuffsim compliance` and `cuffsim load --pressure "0.05 Pa"` (about 1e-6 strain, one step)
/// of `study`: C (row-major rows) and load_curve.csv.
fn compliance_and_small_load(study: &str, dir: &Path) -> (Vec<Vec<f64>>, String) {
    ok(&cuffsim(&["compliance", study, "--out", "c"], dir));
    let c = compliance(&dir.join("c"));
    ok(&cuffsim(
        &[
            "load",
            study,
            "--pressure",
            "0.05 Pa",
            "--out",
            "small",
            "--quiet",
        ],
        dir,
    ));
    let curve = std::fs::read_to_string(dir.join("small/load_curve.csv")).unwrap();
    (c, curve)
}

/// At a pressure that strains the tissue by about 1e-6 the large-strain volumes are the
/// linear compliance's (the same mesh, the mixed form that nu = 0.45 selects, from `cuffsim
/// compliance`) to 1e-5, and the linear columns of load_curve.csv are C p; at 30 kPa on
/// every band (sliding ends: the plane-strain cylinder) the neo-Hookean band takes 19 % less
/// than C p, the load curve rises with the load, and the files agree.
#[test]
fn load_writes_its_files_and_meets_the_compliance_at_small_load() {
    let dir = tempfile::tempdir().unwrap();
    let study = write(dir.path(), "nh.toml", &phantom(&[]));
    let (c, curve) = compliance_and_small_load(&study, dir.path());
    let n = c.len();
    for k in 0..n {
        let v = *column(&curve, &format!("v{}_m3", k + 1)).last().unwrap();
        let linear: f64 = c[k].iter().map(|ckj| ckj * 0.05).sum();
        let rel = (v - linear).abs() / linear.abs();
        let column = *column(&curve, &format!("v{}_linear_m3", k + 1))
            .last()
            .unwrap();
        let same = (column - linear).abs() / linear.abs();
        println!(
            "bladder {}: V {v:.6e} m^3, C p {linear:.6e} m^3, rel {rel:.2e}; linear column {same:.1e}",
            k + 1
        );
        assert!(rel < 1e-5, "bladder {}: {rel:.2e}", k + 1);
        // The same discretisation solved by another path (fem::system::reduce against
        // fem::load::linear_volumes): rounding only.
        assert!(same < 1e-9, "bladder {}: {same:.1e}", k + 1);
    }

    // 30 kPa in three steps, bladders 1-6 given explicitly.
    let out = cuffsim(
        &[
            "load",
            &study,
            "--pressure",
            "30 kPa",
            "--steps",
            "3",
            "--bladders",
            "1,2,3,4,5,6",
            "--out",
            "full",
        ],
        dir.path(),
    );
    ok(&out);
    let full = dir.path().join("full");
    let curve = std::fs::read_to_string(full.join("load_curve.csv")).unwrap();
    let pressure = column(&curve, "pressure_pa");
    assert_eq!(pressure.len(), 4, "{curve}");
    assert_eq!(pressure[0], 0.0);
    assert!((pressure[3] - 30e3).abs() < 1e-9);
    let v4 = column(&curve, "v4_m3");
    assert!(v4.windows(2).all(|w| w[1] > w[0]), "{v4:?}");
    // Stiffening in volume: each step adds less than the one before.
    assert!(v4[3] - v4[2] < v4[2] - v4[1] && v4[2] - v4[1] < v4[1] - v4[0]);
    let linear: f64 = *column(&curve, "v4_linear_m3").last().unwrap();
    let ratio = v4[3] / linear;
    println!("V4(30 kPa) / C p = {ratio:.6}");
    // 0.80581: the plane-strain neo-Hookean cylinder (R 55 mm, core 15 mm, E 50 kPa, nu 0.45)
    // against its linear (Lame) solution at 30 kPa, from the shooting solution of the radial
    // equilibrium in crates/fem/tests/fem/large_strain.rs (it prints "-19.419 %"). Measured here
    // on the coarse mesh: 0.805805; held to 1e-4 (the reference has five digits).
    assert!((ratio - 0.80581).abs() < 1e-4, "{ratio}");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(full.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["volumes_m3"][3].as_f64().unwrap(), v4[3]);
    assert_eq!(summary["material"][0]["material"], "neo_hookean");
    let iterations: f64 = column(&curve, "newton_iterations").iter().sum();
    assert_eq!(summary["newton_iterations"].as_f64().unwrap(), iterations);
    assert!(column(&curve, "residual").iter().all(|r| *r < 1e-6));
    let vtu = std::fs::read_to_string(full.join("tissue.vtu")).unwrap();
    for field in ["displacement", "green_lagrange_strain", "cauchy_stress_pa"] {
        assert!(vtu.contains(&format!("Name=\"{field}\"")), "{field}");
    }
    assert_eq!(summary["formulation"], "mixed");
    // The default precision, the f32 factor, carried every Newton step (no fall-back).
    assert_eq!(summary["factor_precision"], "mixed");
    for plot in ["load_curve.svg", "load_curve.png"] {
        assert!(
            std::fs::metadata(full.join(plot)).unwrap().len() > 1000,
            "{plot}"
        );
    }
    assert!(!vtu.contains("NaN") && !vtu.contains("inf"));
    let strain = summary["peak_green_lagrange_strain"].as_f64().unwrap();
    assert!(strain < -0.05 && strain > -0.5, "{strain}");
}

/// A bad study edit: (edits of the phantom, the key the error names, what its message says).
type BadCase = (
    Vec<(&'static str, &'static str)>,
    &'static str,
    &'static str,
);

/// The hyperelastic (and contact) keys' bad inputs.
fn bad_material_cases() -> Vec<BadCase> {
    let without_e = [("youngs_modulus", "# no E"), ("poisson_ratio", "# no nu")];
    vec![
        (
            vec![("material", "material = \"rubber\"")],
            "tissue.material",
            "unknown variant `rubber`",
        ),
        (
            vec![("material", "material = \"neo_hookean\"\nc10 = \"5 kPa\"")],
            "tissue.c10",
            "belongs to material = \"mooney_rivlin\"",
        ),
        (
            vec![(
                "material",
                "material = \"neo_hookean\"\nretardation_time = \"1 s\"",
            )],
            "tissue.retardation_time",
            "linear material",
        ),
        (
            vec![(
                "material",
                "material = \"neo_hookean\"\nshear_modulus = \"5 kPa\"",
            )],
            "tissue.shear_modulus",
            "not both",
        ),
        (
            [
                vec![(
                    "material",
                    "material = \"neo_hookean\"\nshear_modulus = \"0 kPa\"\nlame_lambda = \"1 MPa\"",
                )],
                without_e.to_vec(),
            ]
            .concat(),
            "tissue.shear_modulus",
            "must be > 0",
        ),
        (
            [
                vec![(
                    "material",
                    "material = \"mooney_rivlin\"\nc10 = \"-5 kPa\"\nc01 = \"1 kPa\"\nbulk_modulus = \"1 MPa\"",
                )],
                without_e.to_vec(),
            ]
            .concat(),
            "tissue.material",
            "c10 + c01 > 0",
        ),
        (
            [
                vec![(
                    "material",
                    "material = \"ogden\"\nogden_mu = [\"10 kPa\", \"5 kPa\"]\nogden_alpha = [2.0]\nbulk_modulus = \"1 MPa\"",
                )],
                without_e.to_vec(),
            ]
            .concat(),
            "tissue.ogden_alpha",
            "1 exponents for 2",
        ),
        (
            [
                vec![("material", "material = \"mooney_rivlin\"\nc10 = \"5 kPa\"")],
                without_e.to_vec(),
            ]
            .concat(),
            "tissue.bulk_modulus",
            "missing",
        ),
        (
            vec![(
                "material",
                "material = \"mooney_rivlin\"\nc01_share = 1.5",
            )],
            "tissue.c01_share",
            "must be",
        ),
        (
            vec![("model", "model = \"lumped\"\nstiffness = \"1e6 Pa/m\"")],
            "tissue.material",
            "belongs to a finite-element tissue",
        ),
        (
            vec![("material", "material = \"linear\"\nload_range = \"60 kPa\"")],
            "tissue.load_range",
            "belongs to a large-strain material",
        ),
        (
            vec![("material", "material = \"neo_hookean\"\nload_range = \"-5 kPa\"")],
            "tissue.load_range",
            "must be > 0 Pa",
        ),
        (
            vec![("material", "material = \"neo_hookean\"\nload_range = \"5 mm\"")],
            "tissue.load_range",
            "pressure",
        ),
        // Unilateral contact needs the wall's spring (the laminated reading sums both).
        (
            vec![
                ("wall_stiffness", "wall_stiffness = \"0 Pa/m\""),
                ("shell_stiffness", "shell_stiffness = \"0 Pa/m\""),
            ],
            "bladders.wall_stiffness",
            "bladder 1 has no wall stiffness on a finite-element tissue",
        ),
    ]
}

/// The hyperelastic keys: every bad input names file, line and key, and exits 2.
#[test]
fn bad_material_keys_are_located_errors() {
    let dir = tempfile::tempdir().unwrap();
    let cases = bad_material_cases();
    for (i, (edits, key, what)) in cases.iter().enumerate() {
        let path = write(dir.path(), &format!("bad{i}.toml"), &phantom(edits));
        let out = cuffsim(&["check", &path], dir.path());
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "case {i}: {err}");
        assert!(
            err.contains(&format!("bad{i}.toml:")) && err.contains(&format!("key `{key}`")),
            "case {i}: {err}"
        );
        assert!(err.contains(what), "case {i}: {err}");
    }
}

/// `tissue.load_range` fixes the reduced model's range: a cycle that leaves it fails (exit 1)
/// naming the key and the range, with nothing written; within it the run reports where the
/// range came from.
#[test]
fn a_given_load_range_is_kept_and_a_cycle_beyond_it_fails() {
    let dir = tempfile::tempdir().unwrap();
    let study = |range: &str| {
        phantom(&[
            ("model", "model = \"axisymmetric\""),
            (
                "material",
                &format!("material = \"neo_hookean\"\nload_range = \"{range}\""),
            ),
        ])
    };
    let narrow = write(dir.path(), "narrow.toml", &study("20 kPa"));
    let out = cuffsim(
        &["run", &narrow, "--no-rerun", "--out", "never"],
        dir.path(),
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("tissue.load_range = 20.0 kPa") && err.contains("outside the 0 to 20000 Pa"),
        "{err}"
    );
    assert!(!dir.path().join("never").exists());
}

/// The response surface is held to 1e-2 of the largest volume: over a 105 kPa range on the
/// coarse section its degree-4 fit misses the reduced model by 1.66e-2 at its check points,
/// and the run says so (in summary.json's warnings and the large-strain block's, naming
/// `tissue.load_range`), where it was silent before.
#[test]
fn a_surface_beyond_its_tolerance_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(
        dir.path(),
        "wide.toml",
        &phantom(&[
            ("model", "model = \"axisymmetric\""),
            (
                "material",
                "material = \"neo_hookean\"\nload_range = \"105 kPa\"",
            ),
        ]),
    );
    let out = cuffsim(&["run", &file, "--no-rerun", "--out", "wide"], dir.path());
    ok(&out);
    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("wide/summary.json")).unwrap(),
    )
    .unwrap();
    let block = &summary["large_strain"];
    let error = block["response_surface"]["volume_error"].as_f64().unwrap();
    println!("surface volume error over 0-105 kPa: {error:.3e}");
    assert!(error > 1e-2 && error < 3e-2, "{error}");
    let warnings = block["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    let text = warnings[0].as_str().unwrap();
    assert!(
        text.contains(&format!("{error:.2e}")) && text.contains("tissue.load_range"),
        "{text}"
    );
    let run_warnings = summary["warnings"].as_array().unwrap();
    assert!(run_warnings.contains(&warnings[0]), "{run_warnings:?}");
    assert!(stderr(&out).contains(text), "the terminal shows it too");
}

/// The mass column is the trapezoid rule over the flow column but at a squeezed-flat event,
/// where the neighbours squeeze the bladder's last gas out through the wall contact at once:
/// the event writes that mass (`vented_mass_kg`), and timeseries.csv's two rows at the
/// event's time (before and after) differ by exactly it. On the coarse neo-Hookean section
/// bladder 1 is squeezed flat at 31.28 s, venting 2.5e-10 kg.
#[test]
fn a_squeezed_flat_event_writes_the_mass_it_vents() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(
        dir.path(),
        "nh.toml",
        &phantom(&[("model", "model = \"axisymmetric\"")]),
    );
    ok(&cuffsim(
        &["run", &file, "--no-rerun", "--quiet", "--out", "out"],
        dir.path(),
    ));
    let out = dir.path().join("out");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let series = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let time = column(&series, "time_s");
    let mut vented = 0;
    for e in summary["events"].as_array().unwrap() {
        let Some(mass_kg) = e["vented_mass_kg"].as_f64() else {
            assert_ne!(e["kind"], "squeezed_flat", "{e}");
            continue;
        };
        assert_eq!(e["kind"], "squeezed_flat", "{e}");
        let k = e["bladder"].as_u64().unwrap();
        let t = e["time_s"].as_f64().unwrap();
        let mass = column(&series, &format!("mass{k}_kg"));
        let flow = column(&series, &format!("flow{k}_kg_s"));
        let i = time
            .iter()
            .position(|x| *x == t)
            .expect("a row at the event");
        assert_eq!(time[i + 1], t, "a row before and after the event");
        println!("bladder {k} at {t} s: vents {mass_kg:.4e} kg");
        assert!(
            mass_kg > 0.0 && mass_kg < mass[i],
            "{mass_kg} of {}",
            mass[i]
        );
        assert_eq!(
            mass[i] - mass[i + 1],
            mass_kg,
            "the step is the vented mass"
        );
        assert_eq!(flow[i + 1], 0.0, "a flat bladder's valve is shut");
        vented += 1;
    }
    assert!(vented >= 1, "the study squeezes a bladder flat");
}

/// What `load` refuses, before any work: exit 2 and nothing written. `check` names the law
/// and what runs it.
#[test]
fn load_and_run_refuse_what_they_cannot_do() {
    let dir = tempfile::tempdir().unwrap();
    let nh = write(dir.path(), "nh.toml", &phantom(&[]));
    let check = cuffsim(&["check", &nh], dir.path());
    ok(&check);
    assert!(
        stderr(&check)
            .contains("fe tissue (neo_hookean, large strain: `cuffsim run`, sweeps, optimize and calibrate on a reduced model; `cuffsim load` and the direct stepper in full)"),
        "{}",
        stderr(&check)
    );
    let linear = write(
        dir.path(),
        "linear.toml",
        &phantom(&[("material", "material = \"linear\"")]),
    );
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["load", &linear, "--pressure", "1 kPa"], "C p"),
        (
            vec!["load", &nh, "--pressure", "1 kPa", "--bladders", "7"],
            "bladder 7 does not exist",
        ),
        (
            vec!["load", &nh, "--pressure", "1 kPa", "--bladders", "0"],
            "numbered from 1",
        ),
        (vec!["load", &nh, "--pressure=-1 kPa"], "must be positive"),
        (vec!["load", &nh, "--pressure", "1 kg"], "pressure"),
        (
            vec!["load", &nh, "--pressure", "1 kPa", "--steps", "0"],
            "at least 1",
        ),
    ];
    for (args, what) in cases {
        let mut args = args.clone();
        args.extend(["--out", "never"]);
        let out = cuffsim(&args, dir.path());
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(what), "{args:?}: {err}");
        assert!(!dir.path().join("never").exists(), "{args:?}");
    }
}

/// The axisymmetric half-section (tissue.model = "axisymmetric") runs the same solver on
/// 6-node triangles: at 0.05 Pa its volumes are its own `cuffsim compliance`'s C p to 1e-5;
/// at 30 kPa on every band it meets the plane-strain cylinder's ratio as the 3D mesh does; its
/// tissue.vtu is the section with the same fields.
#[test]
fn load_runs_on_the_axisymmetric_section() {
    let dir = tempfile::tempdir().unwrap();
    let text = phantom(&[("model", "model = \"axisymmetric\"")])
        .replace("mesh = \"coarse\"", "mesh = \"default\"");
    let study = write(dir.path(), "axi.toml", &text);
    let (c, curve) = compliance_and_small_load(&study, dir.path());
    for (k, row) in c.iter().enumerate() {
        let v = *column(&curve, &format!("v{}_m3", k + 1)).last().unwrap();
        let linear: f64 = row.iter().map(|ckj| ckj * 0.05).sum();
        let rel = (v - linear).abs() / linear.abs();
        println!(
            "bladder {}: V {v:.6e} m^3, C p {linear:.6e} m^3, rel {rel:.2e}",
            k + 1
        );
        assert!(rel < 1e-5, "bladder {}: {rel:.2e}", k + 1);
    }
    ok(&cuffsim(
        &[
            "load",
            &study,
            "--pressure",
            "30 kPa",
            "--out",
            "full",
            "--quiet",
        ],
        dir.path(),
    ));
    let full = dir.path().join("full");
    let curve = std::fs::read_to_string(full.join("load_curve.csv")).unwrap();
    let (v, linear) = (
        *column(&curve, "v4_m3").last().unwrap(),
        *column(&curve, "v4_linear_m3").last().unwrap(),
    );
    let ratio = v / linear;
    println!("axisymmetric V4(30 kPa) / C p = {ratio:.6}");
    // The ODE's 0.80581 (see the 3D test above); measured 0.805805.
    assert!((ratio - 0.80581).abs() < 1e-4, "{ratio}");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(full.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["element"], "tri6_axisymmetric");
    assert_eq!(summary["formulation"], "mixed");
    let vtu = std::fs::read_to_string(full.join("tissue.vtu")).unwrap();
    for field in ["displacement", "green_lagrange_strain", "cauchy_stress_pa"] {
        assert!(vtu.contains(&format!("Name=\"{field}\"")), "{field}");
    }
    assert!(vtu.contains("NumberOfComponents=\"6\""));
    assert!(!vtu.contains("NaN") && !vtu.contains("inf"));
}

/// `cuffsim run` couples the bladders to the large-strain tissue through its reduced
/// model: the bundled study on the section (peak pc about 49 kPa) runs, reports the model
/// (range, size, the response surface's error against the reduced model) and the tissue at
/// the peaks, and its contact pressures run above the linear tissue's: the neo-Hookean band
/// takes less volume, so the same gas is compressed more (measured +26.8 % at the peak).
/// Bladder 1, deflated first, is squeezed flat by its loaded neighbours and opens again.
#[test]
fn run_couples_the_bladders_to_the_large_strain_section() {
    let dir = tempfile::tempdir().unwrap();
    let text = phantom(&[("model", "model = \"axisymmetric\"")])
        .replace("mesh = \"coarse\"", "mesh = \"default\"");
    let nh = write(dir.path(), "nh.toml", &text);
    let linear = write(
        dir.path(),
        "linear.toml",
        &text.replace("material = \"neo_hookean\"", "material = \"linear\""),
    );
    let peak_pc = |study: &str, out: &str| -> (f64, serde_json::Value) {
        let run = cuffsim(&["run", study, "--no-rerun", "--out", out], dir.path());
        ok(&run);
        let folder = dir.path().join(out);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(folder.join("summary.json")).unwrap())
                .unwrap();
        let peak = (summary["bladders"].as_array().unwrap().iter())
            .map(|b| b["peak_pc_pa"].as_f64().unwrap())
            .fold(0.0f64, f64::max);
        (peak, summary)
    };
    let (large, summary) = peak_pc(&nh, "out-nh");
    let (small, _) = peak_pc(&linear, "out-linear");
    let block = &summary["large_strain"];
    println!("peak pc {large:.0} Pa against linear {small:.0} Pa; {block}");
    assert_eq!(block["element"], "tri6_axisymmetric");
    assert!(block["range_pa"].as_f64().unwrap() >= large);
    // Measured 7.0e-3 of the largest volume over this 54 kPa range (5.5e-4 over 24 kPa).
    assert!(block["response_surface"]["volume_error"].as_f64().unwrap() < 2.1e-2);
    // Measured +26.8 %.
    let rise = large / small - 1.0;
    assert!(rise > 0.15 && rise < 0.4, "{rise}");
    let events: Vec<(u64, &str)> = (summary["events"].as_array().unwrap().iter())
        .filter(|e| e["bladder"] == 1)
        .map(|e| {
            (
                e["time_s"].as_f64().unwrap() as u64,
                e["kind"].as_str().unwrap(),
            )
        })
        .collect();
    assert!(
        events.starts_with(&[(31, "squeezed_flat"), (31, "reopened")]),
        "{events:?}"
    );
    // The tissue at each bladder's peak: the reduced model's volume there against the run's
    // own, read through the response surface (timeseries.csv's A y at that sample).
    let series = std::fs::read_to_string(dir.path().join("out-nh/timeseries.csv")).unwrap();
    let time = column(&series, "time_s");
    let area = 2.0 * std::f64::consts::PI * 0.055 * 0.2 / 6.0;
    let tissue = &block["tissue"];
    let mut worst = 0.0f64;
    for b in tissue["bladders"].as_array().unwrap() {
        let k = b["bladder"].as_u64().unwrap();
        let t = b["time_s"].as_f64().unwrap();
        let i = time.iter().position(|x| (x - t).abs() < 1e-9).unwrap();
        let run_volume = area * column(&series, &format!("y{k}_m"))[i];
        let volume = b["volume_m3"].as_f64().unwrap();
        worst = worst.max((volume - run_volume).abs() / volume);
        // A nearly incompressible band between a bone and its loaded neighbours: they push
        // its skin out, as the linear compliance's negative off-diagonal entries do.
        assert!(b["cross_talk"].as_f64().unwrap() < 0.0, "{b}");
        let secant = b["secant_stiffness_pa_m"].as_f64().unwrap();
        // The definition, A pc / dV (the study's width is 33.333333 mm, not 200/6 mm).
        assert!((secant - area * b["pc_pa"].as_f64().unwrap() / volume).abs() < 1e-6 * secant);
    }
    println!("peak volumes: reduced model against the run's surface {worst:.1e}");
    // Measured 2.8e-3 (the surface's own error: 7.0e-3 of the largest volume at its check
    // points); held to 3x.
    assert!(worst < 8.4e-3, "{worst}");
    let e = tissue["peak_green_lagrange_strain"].as_f64().unwrap();
    assert!(e < -0.05 && e > -0.5, "the bands compress the tissue: {e}");
    assert!((tissue["peak_stretch"].as_f64().unwrap() - (1.0 + 2.0 * e).sqrt()).abs() < 1e-12);
}

/// A sweep over E on the large-strain section shares one reduced model (E-scaling,
/// `cuffsim_tissue::large_strain::shared`): it is trained at the case of the widest range per unit
/// modulus (here 50 kPa), and the 80 kPa case reads it at loads scaled by 50/80. That case
/// against a single run at 80 kPa, which trains its own model at 80 kPa over its own range:
/// the two agree only as far as the scaling law holds (and the two surfaces' errors allow).
#[test]
fn a_large_strain_sweep_over_e_shares_one_model() {
    let dir = tempfile::tempdir().unwrap();
    let text = phantom(&[("model", "model = \"axisymmetric\"")])
        .replace("mesh = \"coarse\"", "mesh = \"default\"");
    write(dir.path(), "base.toml", &text);
    let stiff = write(
        dir.path(),
        "stiff.toml",
        &text.replace("youngs_modulus = \"50 kPa\"", "youngs_modulus = \"80 kPa\""),
    );
    let sweep = write(
        dir.path(),
        "sweep.toml",
        "[study]\nname = \"e\"\nkind = \"sweep\"\n[sweep]\nbase = \"base.toml\"\n\
         [[sweep.parameters]]\npath = \"tissue.youngs_modulus\"\nvalues = [\"50 kPa\", \"80 kPa\"]\n",
    );
    ok(&cuffsim(&["run", &sweep, "--out", "sweep"], dir.path()));
    ok(&cuffsim(
        &["run", &stiff, "--no-rerun", "--out", "single"],
        dir.path(),
    ));
    let manifest: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("sweep/sweep.json")).unwrap(),
    )
    .unwrap();
    let models = manifest["large_strain"].as_array().unwrap();
    assert_eq!(models.len(), 1, "one model for both moduli");
    assert!(
        models[0]["range_from"]
            .as_str()
            .unwrap()
            .starts_with("the widest of 2 runs"),
        "{}",
        models[0]["range_from"]
    );
    let cases = std::fs::read_to_string(dir.path().join("sweep/cases.csv")).unwrap();
    let single: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("single/summary.json")).unwrap(),
    )
    .unwrap();
    let mut worst = 0.0f64;
    for b in single["bladders"].as_array().unwrap() {
        let k = b["bladder"].as_u64().unwrap();
        for figure in ["peak_pc_pa", "peak_y_m"] {
            let own = b[figure].as_f64().unwrap();
            let shared = column(&cases, &format!("b{k}_{figure}"))[1];
            worst = worst.max((shared - own).abs() / own);
        }
    }
    println!("80 kPa on the 50 kPa model against its own: {worst:.1e}");
    // Measured 5.1e-4 (peak y of bladder 5; peak pc within 3.0e-4); held to 3x.
    assert!(worst < 1.5e-3, "{worst}");
}

/// The bundled `large-vs-small-strain.toml` on the section: the flow axis and the material
/// choice (words in cases.csv), one factorisation and one reduced model for the six
/// neo-Hookean cases. Where the two tissues part: the neo-Hookean contact pressure is above
/// the linear one at every flow, by a gap first order in the load at low flow (the laws share
/// their linearisation: halving the load halves it), 29.5 % at 8 mg/s. A neo-Hookean row against
/// a single run at its flow, which trains its own model over its own (6 times narrower) range.
#[test]
fn the_large_vs_small_strain_sweep_parts_with_the_load() {
    let dir = tempfile::tempdir().unwrap();
    let text = phantom(&[("model", "model = \"axisymmetric\"")])
        .replace("mesh = \"coarse\"", "mesh = \"default\"");
    write(dir.path(), "base.toml", &text);
    let sweep = std::fs::read_to_string(repo().join("studies/large-vs-small-strain.toml"))
        .unwrap()
        .replace(
            "base = \"paper-phantom-neo-hookean.toml\"",
            "base = \"base.toml\"",
        );
    let sweep = write(dir.path(), "sweep.toml", &sweep);
    ok(&cuffsim(&["run", &sweep, "--out", "sweep"], dir.path()));
    let one_flow = write(
        dir.path(),
        "one.toml",
        &text.replace("mass_flow = \"7.0 mg/s\"", "mass_flow = \"1 mg/s\""),
    );
    ok(&cuffsim(
        &["run", &one_flow, "--no-rerun", "--out", "one"],
        dir.path(),
    ));
    let manifest: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("sweep/sweep.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(manifest["factorisations"], 1);
    assert_eq!(manifest["large_strain"].as_array().unwrap().len(), 1);
    let cases = std::fs::read_to_string(dir.path().join("sweep/cases.csv")).unwrap();
    let materials: Vec<&str> = cases
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap())
        .collect();
    assert_eq!(materials, ["linear", "neo_hookean"].repeat(6));
    let flows = column(&cases, "schedule.mass_flow");
    let mean_pc: Vec<f64> = (0..12)
        .map(|i| {
            (1..=6)
                .map(|k| column(&cases, &format!("b{k}_peak_pc_pa"))[i])
                .sum::<f64>()
                / 6.0
        })
        .collect();
    let gap: Vec<f64> = (0..6)
        .map(|f| mean_pc[2 * f + 1] / mean_pc[2 * f] - 1.0)
        .collect();
    println!("flows {flows:?}\nrelative gap in the mean peak pc {gap:?}");
    assert!(gap.windows(2).all(|w| w[0] > 0.0 && w[1] > w[0]), "{gap:?}");
    // Measured 1.97 (1.30 % at 0.25 mg/s, 2.55 % at 0.5 mg/s).
    let order = gap[1] / gap[0];
    assert!((order - 2.0).abs() < 0.1, "{order}");
    // Measured 29.5 %.
    assert!(gap[5] > 0.2 && gap[5] < 0.4, "{}", gap[5]);
    let single: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("one/summary.json")).unwrap(),
    )
    .unwrap();
    let row = 5; // 1 mg/s, neo_hookean
    assert!((flows[row] - 1e-6).abs() < 1e-15, "{}", flows[row]);
    let mut worst = 0.0f64;
    for b in single["bladders"].as_array().unwrap() {
        let k = b["bladder"].as_u64().unwrap();
        let own = b["peak_pc_pa"].as_f64().unwrap();
        worst = worst.max((column(&cases, &format!("b{k}_peak_pc_pa"))[row] - own).abs() / own);
    }
    println!("1 mg/s on the sweep's model against its own: {worst:.1e}");
    // Measured 1.4e-3: the shared surface's error at a sixth of its range, far below the
    // 4.9 % gap at this flow; held to 3x.
    assert!(worst < 4.2e-3, "{worst}");
}

/// The reduced model against the full-order tissue (`solver.stepper = "direct"` on a
/// large-strain tissue: every volume a static solve of the whole mesh) on the six-band
/// section, coarse mesh, in a compressed cycle with all six bladders (2 s inflation 0.1 s
/// apart, 1 s hold, 1 s deflation). The same integrator at the same tolerance: the difference
/// is the reduction's. At the paper's pressures (70 mg/s: peak p 61.5 kPa) p and y are held
/// within 1 % of their peaks (the target), and at clinical pressures (9 mg/s: peak pc
/// 50.9 mmHg) within 0.2 %; the figures measured are far inside both, and held to 3x them:
/// p 6.3e-4 and y 4.0e-4 at 70 mg/s, p 3.6e-6 and y 5.3e-6 at 9 mg/s. Each full-order cycle
/// takes about 3 minutes (8 000-8 500 static solves of 1 007 unknowns).
#[test]
fn the_reduced_cycle_follows_the_full_order_tissue() {
    let dir = tempfile::tempdir().unwrap();
    let study = |flow: &str, stepper: &str| {
        phantom(&[
            ("model", "model = \"axisymmetric\""),
            ("inflate", "inflate = \"2 s\""),
            ("hold", "hold = \"1 s\""),
            ("deflate", "deflate = \"1 s\""),
            (
                "delay",
                "delay = [\"0 s\", \"0.1 s\", \"0.2 s\", \"0.3 s\", \"0.4 s\", \"0.5 s\"]",
            ),
            ("mass_flow", &format!("mass_flow = \"{flow}\"")),
            ("output_interval", "output_interval = \"50 ms\""),
            ("stepper", &format!("stepper = \"{stepper}\"")),
        ])
    };
    let series = |out: &str, name: &str| {
        column(
            &std::fs::read_to_string(dir.path().join(out).join("timeseries.csv")).unwrap(),
            name,
        )
    };
    for (flow, held_p, held_y) in [("70 mg/s", 1.9e-3, 1.2e-3), ("9 mg/s", 1.1e-5, 1.6e-5)] {
        let mut worst = (0.0f64, 0.0f64);
        for stepper in ["reduced", "direct"] {
            let file = write(
                dir.path(),
                &format!("{stepper}.toml"),
                &study(flow, stepper),
            );
            ok(&cuffsim(
                &["run", &file, "--no-rerun", "--out", stepper],
                dir.path(),
            ));
        }
        let summary: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("direct/summary.json")).unwrap(),
        )
        .unwrap();
        assert!(
            summary["full_order_tissue"]["volume_solves"]
                .as_u64()
                .unwrap()
                > 1000
        );
        // The lift-off events fall a few microseconds apart on the two: compare the samples
        // both have (every regular one).
        let (ta, tb) = (series("reduced", "time_s"), series("direct", "time_s"));
        assert_eq!(ta.len(), tb.len());
        let rows: Vec<(usize, usize)> = (0..ta.len())
            .filter_map(|i| tb.iter().position(|t| *t == ta[i]).map(|j| (i, j)))
            .collect();
        let regular = (ta.iter())
            .filter(|t| ((*t / 0.05).round() * 0.05 - *t).abs() < 1e-9)
            .count();
        assert!(rows.len() >= regular, "{} of {}", rows.len(), ta.len());
        for k in 1..=6 {
            for (name, w) in [("p", &mut worst.0), ("y", &mut worst.1)] {
                let unit = if name == "p" { "pa" } else { "m" };
                let (a, b) = (
                    series("reduced", &format!("{name}{k}_{unit}")),
                    series("direct", &format!("{name}{k}_{unit}")),
                );
                let peak = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let diff = (rows.iter()).fold(0.0f64, |m, &(i, j)| m.max((a[i] - b[j]).abs()));
                *w = w.max(diff / peak);
            }
        }
        println!(
            "{flow}: reduced against full order, p {:.1e}, y {:.1e} of their peaks",
            worst.0, worst.1
        );
        assert!(worst.0 < held_p && worst.1 < held_y, "{flow}: {worst:?}");
    }
}

/// `studies/three-layer-limb.toml` (skin, fat and muscle from a Gmsh mesh) on its coarse mesh
/// and the neo-Hookean law, its base modulus and the three regions' moduli in kPa.
fn three_layer(base_kpa: f64, regions_kpa: [f64; 3]) -> String {
    let text = std::fs::read_to_string(repo().join("studies/three-layer-limb.toml")).unwrap();
    let text = text.replace(
        "../meshes/three-layer-limb.msh",
        &format!("{}/meshes/three-layer-limb-coarse.msh", repo().display()),
    );
    let mut out = Vec::new();
    for line in text.lines() {
        let region = ["skin", "fat", "muscle"]
            .iter()
            .position(|r| line.trim_start().starts_with(&format!("{{ name = \"{r}\"")));
        if line.starts_with("youngs_modulus = \"50 kPa\"") {
            out.push(format!(
                "youngs_modulus = \"{base_kpa} kPa\"\nmaterial = \"neo_hookean\""
            ));
        } else if let Some(r) = region {
            let name = ["skin", "fat", "muscle"][r];
            out.push(format!(
                "  {{ name = \"{name}\", youngs_modulus = \"{} kPa\", poisson_ratio = 0.45 }},",
                regions_kpa[r]
            ));
        } else {
            out.push(line.to_string());
        }
    }
    out.join("\n") + "\n"
}

/// Why a shared large-strain model over a multi-region mesh may serve every study whose
/// regions keep their ratios to the base modulus, and no other (the key of
/// `cuffsim_tissue::large_strain::shared`, unit-tested there): full-order single solves of
/// `cuffsim load` on the three-layer limb. Every modulus 1.5 times larger under 1.5 times the
/// pressure takes the same volume (the equilibrium scales, to Newton's tolerance: the two
/// solves share no arithmetic but the mesh); the fat alone doubled does not (the key that
/// tells them apart is needed).
#[test]
fn a_multi_region_tissue_scales_with_its_moduli_only_in_fixed_ratios() {
    let dir = tempfile::tempdir().unwrap();
    let volume = |name: &str, base: f64, regions: [f64; 3], pressure: &str| -> f64 {
        let file = write(
            dir.path(),
            &format!("{name}.toml"),
            &three_layer(base, regions),
        );
        ok(&cuffsim(
            &[
                "load",
                &file,
                "--pressure",
                pressure,
                "--bladders",
                "3",
                "--steps",
                "1",
                "--out",
                name,
                "--quiet",
            ],
            dir.path(),
        ));
        let curve = std::fs::read_to_string(dir.path().join(name).join("load_curve.csv")).unwrap();
        *column(&curve, "v3_m3").last().unwrap()
    };
    let base = volume("base", 50.0, [150.0, 20.0, 50.0], "8 kPa");
    let scaled = volume("scaled", 75.0, [225.0, 30.0, 75.0], "12 kPa");
    let fat = volume("fat", 50.0, [150.0, 40.0, 50.0], "8 kPa");
    let (scaled, apart) = ((scaled / base - 1.0).abs(), (fat / base - 1.0).abs());
    println!(
        "band 3 at 8 kPa: {base:.6e} m^3; x1.5 at 12 kPa {scaled:.1e} from it; fat doubled {apart:.1e}"
    );
    // Measured 0 (the two solves land on the same bits); held to Newton's tolerance.
    assert!(scaled < 1e-9, "{scaled:e}");
    assert!(apart > 0.05, "{apart:e}");
}
