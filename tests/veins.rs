//! Venous return end to end (issue 19): `studies/venous-return.toml` on the coarse section, its
//! files checked from the files alone, and the `[veins]` keys' bad input, each a located error
//! with exit code 2.

mod common;
use common::{bundled_coarse, cuffsim, ok, repo, write};
use serde_json::Value;
use std::path::Path;

/// The bundled study on the coarse mesh, each (old line prefix, replacement) replacing the
/// first line starting with it.
fn study(edits: &[(&str, &str)]) -> String {
    bundled_coarse("venous-return.toml", edits)
}

/// `veins_flow.csv` as (header, rows).
fn flow_csv(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(dir.join("veins_flow.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    (
        header,
        lines
            .map(|l| l.split(',').map(String::from).collect())
            .collect(),
    )
}

/// The external pressure of a station is the tissue's mean pressure -tr(sigma)/3 at that
/// point as the FE model computes it for a `[tissue] veins` sample point placed there
/// (veins_timeseries.csv, the stresses summed over the footprints and then averaged, where
/// the line sums the footprints' mean pressures): the coupling is the FE's, to 1e-9 of the
/// peak. Station 37 of the deep line: s = 36.5 x 1.98 mm = 72.27 mm from its distal end at
/// z = 1 mm.
#[test]
fn a_stations_external_pressure_is_the_tissues_mean_pressure_there() {
    let dir = tempfile::tempdir().unwrap();
    let text = study(&[(
        "top_end",
        "top_end = \"sliding\"\nveins = [{ name = \"at\", position = [\"20 mm\", \"0 mm\", \"73.27 mm\"] }]",
    )]);
    let file = write(dir.path(), "v.toml", &text);
    ok(&cuffsim(
        &["run", &file, "--no-rerun", "--out", "out"],
        dir.path(),
    ));
    let out = dir.path().join("out");
    let (header, rows) = flow_csv(&out);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let station: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r[col("vein")] == "deep" && r[col("station")] == "37")
        .map(|r| {
            (
                r[col("time_s")].parse().unwrap(),
                r[col("external_pa")].parse().unwrap(),
            )
        })
        .collect();
    let series = std::fs::read_to_string(out.join("veins_timeseries.csv")).unwrap();
    let mut lines = series.lines();
    let h: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (ti, pi) = (
        0,
        h.iter()
            .position(|c| *c == "at_mean_tissue_pressure_pa")
            .unwrap(),
    );
    let point: Vec<(f64, f64)> = lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[ti], v[pi])
        })
        .collect();
    let peak = point.iter().fold(0.0f64, |m, p| m.max(p.1.abs()));
    let mut worst = 0.0f64;
    let mut matched = 0;
    for (t, p) in &station {
        let q = point
            .iter()
            .find(|(tp, _)| tp == t)
            .expect("a sample at the row's time")
            .1;
        worst = worst.max((p - q).abs() / peak);
        matched += 1;
    }
    println!("{matched} rows, peak {peak:.1} Pa, largest difference {worst:.1e} of it");
    assert!(matched > 300 && peak > 1000.0, "{matched} {peak}");
    assert!(worst < 1e-9, "{worst:e}");
}

/// The bundled study runs: every line's figures are physical and its resting flow is the
/// series resistances' by hand, (15 - 8) mmHg over the venules' and the popliteal's
/// resistances, three open valves and the vein's own Poiseuille resistance 8 mu L / (pi r^4)
/// at its resting area (the summary's resting volume over its length).
#[test]
fn the_venous_return_study_empties_and_refills_its_veins() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "v.toml", &study(&[]));
    ok(&cuffsim(
        &["run", &file, "--no-rerun", "--out", "out"],
        dir.path(),
    ));
    let out = dir.path().join("out");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let lines = summary["venous_return"].as_array().unwrap();
    assert_eq!(lines.len(), 2);
    let mmhg = 133.322387415;
    for (line, r_in, r_out) in [(&lines[0], 11.0, 3.0), (&lines[1], 40.0, 12.0)] {
        let f = |k: &str| line[k].as_f64().unwrap_or_else(|| panic!("{k}: {line}"));
        let name = line["name"].as_str().unwrap();
        let area = f("resting_volume_ml") * 1e-6 / f("length_m");
        let mu = 3.5e-3;
        let poiseuille = 8.0 * mu * f("length_m") * std::f64::consts::PI / (area * area);
        let total = (r_in + r_out + 3.0 * 0.01) * mmhg * 1e6 + poiseuille;
        let by_hand = 7.0 * mmhg / total * 1e6;
        let error = (f("resting_flow_ml_s") / by_hand - 1.0).abs();
        println!(
            "{name}: resting flow {:.5} mL/s, by hand {by_hand:.5} ({error:.1e}); expelled {:.2} mL of {:.2}, peak {:.1} cm/s, least A/A0 {:.3}, refill {:.1} s",
            f("resting_flow_ml_s"),
            f("expelled_volume_ml"),
            f("resting_volume_ml"),
            f("peak_velocity_cm_s"),
            f("min_area_ratio"),
            f("refill_time_s")
        );
        // Measured 2.0e-5 and 8.7e-5 (the grid's half cells at the ends); held to 3x.
        assert!(error < 3e-4, "{name}: {error:e}");
        assert!(
            f("emptied_volume_ml") > 0.5 * f("resting_volume_ml"),
            "{name}"
        );
        assert!(f("emptied_volume_ml") < f("resting_volume_ml"), "{name}");
        assert!(
            f("expelled_volume_ml") > 0.5 * f("emptied_volume_ml"),
            "{name}"
        );
        assert!(f("peak_velocity_cm_s") > f("mean_velocity_cm_s"), "{name}");
        assert!(f("mean_velocity_cm_s") > 100.0 * f("resting_flow_ml_s") * 1e-6 / (1.4 * area));
        assert!(
            f("min_area_ratio") < 0.2 && f("max_speed_index") < 1.0,
            "{name}"
        );
        assert!(f("refill_time_s") > 0.0, "{name}");
    }
    let (header, rows) = flow_csv(&out);
    assert_eq!(
        header.join(","),
        "time_s,vein,station,s_m,area_m2,area_ratio,flow_m3_s,velocity_m_s,external_pa,transmural_pa"
    );
    let times: std::collections::BTreeSet<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(rows.len(), times.len() * 200);
    assert!(rows.iter().all(|r| {
        r[2..]
            .iter()
            .chain(&r[..1])
            .all(|v| v.parse::<f64>().unwrap().is_finite())
    }));
}

/// Bad `[veins]` input exits 2 naming the key, and writes nothing.
#[test]
fn bad_vein_input_is_refused_by_key() {
    let dir = tempfile::tempdir().unwrap();
    let deep = "points = [[\"20 mm\", \"0 mm\", \"1 mm\"], [\"20 mm\", \"0 mm\", \"199 mm\"]]";
    type Case<'a> = (Vec<(&'a str, &'a str)>, &'a str, &'a str);
    let cases: Vec<Case> = vec![
        (
            vec![("valves", "valves = [\"250 mm\"]")],
            "veins.lines.valves",
            "lies outside the line",
        ),
        (
            vec![(
                deep,
                "points = [[\"20 mm\", \"0 mm\", \"199 mm\"], [\"20 mm\", \"0 mm\", \"1 mm\"]]",
            )],
            "veins.lines.points",
            "z must increase",
        ),
        (
            vec![(
                deep,
                "points = [[\"70 mm\", \"0 mm\", \"1 mm\"], [\"70 mm\", \"0 mm\", \"199 mm\"]]",
            )],
            "venous return",
            "leaves the tissue",
        ),
        (
            vec![("radius = \"4 mm\"", "radius = \"-4 mm\"")],
            "veins.lines.radius",
            "must be > 0",
        ),
        (
            vec![(
                "wall_modulus",
                "wall_stiffness = \"60 Pa\"\nwall_modulus = \"0.6 MPa\"",
            )],
            "veins.lines.wall_stiffness",
            "not both",
        ),
        (
            vec![("stations", "stations = 2")],
            "veins.stations",
            "[4, 10000]",
        ),
        (
            vec![("stepper", "stepper = \"direct\"")],
            "solver.stepper",
            "[veins]",
        ),
    ];
    for (k, (edits, key, message)) in cases.into_iter().enumerate() {
        let file = write(dir.path(), &format!("bad{k}.toml"), &study(&edits));
        let out = cuffsim(&["run", &file, "--no-rerun", "--out", "never"], dir.path());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {k}: {err}");
        assert!(
            err.contains(key) && err.contains(message),
            "case {k}: {err}"
        );
        assert!(!dir.path().join("never").exists(), "case {k}");
    }
    // The lumped phantom with the bundled [veins]: no stress field to take the pressure from.
    let bundled = std::fs::read_to_string(repo().join("studies/venous-return.toml")).unwrap();
    let veins = &bundled[bundled.find("[veins]").unwrap()..];
    let lumped = std::fs::read_to_string(repo().join("studies/paper-phantom-lumped.toml")).unwrap();
    let file = write(dir.path(), "lumped.toml", &format!("{lumped}\n{veins}"));
    let out = cuffsim(&["run", &file, "--no-rerun", "--out", "never"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("veins.lines") && err.contains("this tissue is lumped"),
        "{err}"
    );
}
