//! The `cuffsim` binary end to end: the bundled paper study, its output files checked against
//! the gas law and mass conservation from the files alone, and every class of bad input.

use crate::common::{cuffsim, ok, repo};
use serde_json::Value;
use std::path::Path;
use std::process::Output;

fn paper_study() -> String {
    std::fs::read_to_string(repo().join("studies/paper-phantom-lumped.toml")).unwrap()
}

/// Replace the first line starting with `key =` inside `[table]` by `key = value`.
fn set(study: &str, table: &str, key: &str, value: &str) -> String {
    let mut out = Vec::new();
    let mut in_table = false;
    let mut done = false;
    for line in study.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            if in_table && !done {
                out.push(format!("{key} = {value}"));
                done = true;
            }
            in_table = t == format!("[{table}]");
        }
        if in_table && !done && t.split('=').next().map(str::trim) == Some(key) {
            out.push(format!("{key} = {value}"));
            done = true;
            continue;
        }
        out.push(line.to_string());
    }
    if in_table && !done {
        out.push(format!("{key} = {value}"));
    }
    out.join("\n") + "\n"
}

fn remove(study: &str, table: &str, key: &str) -> String {
    let mut in_table = false;
    study
        .lines()
        .filter(|line| {
            let t = line.trim();
            if t.starts_with('[') {
                in_table = t == format!("[{table}]");
            }
            !(in_table && t.split('=').next().map(str::trim) == Some(key))
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

struct Columns {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Columns {
    fn read(path: &Path) -> Columns {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let header = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        Columns { header, rows }
    }
    fn col(&self, name: &str) -> Vec<f64> {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

fn run_study(text: &str) -> (tempfile::TempDir, Output) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("study.toml"), text).unwrap();
    let out = cuffsim(&["run", "study.toml", "--out", "res"], dir.path());
    (dir, out)
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn paper_study_runs_and_its_files_obey_the_gas_law() {
    let (dir, out) = run_study(&paper_study());
    ok(&out);
    let res = dir.path().join("res");
    let ts = Columns::read(&res.join("timeseries.csv"));
    let resolved = json(&res.join("resolved.json"));
    let summary = json(&res.join("summary.json"));
    // The contract: time_s then p, pc, y, mass, flow per bladder.
    let mut expected = vec!["time_s".to_string()];
    for k in 1..=6 {
        for c in [
            "p{k}_pa",
            "pc{k}_pa",
            "y{k}_m",
            "mass{k}_kg",
            "flow{k}_kg_s",
        ] {
            expected.push(c.replace("{k}", &k.to_string()));
        }
    }
    assert_eq!(ts.header, expected);
    let net = &resolved["network"];
    let air = &net["air"];
    let (patm, r, t) = (
        air["p_atm_pa"].as_f64().unwrap(),
        air["gas_constant_j_kg_k"].as_f64().unwrap(),
        air["temperature_k"].as_f64().unwrap(),
    );
    let time = ts.col("time_s");
    for k in 1..=6 {
        let b = &net["bladders"][k - 1];
        let (v0, a, s) = (
            b["initial_volume_m3"].as_f64().unwrap(),
            b["area_m2"].as_f64().unwrap(),
            b["shell_compliance_m3_pa"].as_f64().unwrap(),
        );
        let (p, y, m) = (
            ts.col(&format!("p{k}_pa")),
            ts.col(&format!("y{k}_m")),
            ts.col(&format!("mass{k}_kg")),
        );
        // (p_atm + p) V / (R T) rebuilt from the columns equals the mass column.
        for i in 0..time.len() {
            let rebuilt = (patm + p[i]) * (v0 + a * y[i] + s * p[i]) / (r * t);
            assert!(
                (rebuilt - m[i]).abs() <= 1e-9 * m[i],
                "bladder {k} t = {}: {rebuilt} vs {}",
                time[i],
                m[i]
            );
        }
        // Pump inflation: m(20 s) = m0 + Q t_inflate.
        let q = b["valving"]["inflation"]["mass_flow_kg_s"]
            .as_f64()
            .unwrap();
        let m0 = patm * v0 / (r * t);
        assert!((m[0] - m0).abs() <= 1e-12 * m0);
        let i20 = time.iter().position(|&x| (x - 20.0).abs() < 1e-9).unwrap();
        assert!((m[i20] - (m0 + q * 20.0)).abs() <= 1e-9 * m[i20]);
        // The flow column integrates to the mass column by the trapezoid rule: at a valve
        // switching there are two rows of one time, before and after (
        // with one row, the left limit, the error was 0.56 % of the peak mass).
        let flow = ts.col(&format!("flow{k}_kg_s"));
        let at20: Vec<usize> = (0..time.len()).filter(|&i| time[i] == time[i20]).collect();
        assert_eq!(at20.len(), 2, "bladder {k}: rows at the end of inflation");
        assert_eq!(flow[at20[0]], q, "before the switching: the pump's flow");
        assert!(flow[at20[1]] < q, "after it: the hold's");
        let (mut integral, mut worst) = (0.0, 0.0f64);
        for i in 1..time.len() {
            integral += 0.5 * (flow[i] + flow[i - 1]) * (time[i] - time[i - 1]);
            worst = worst.max((m[0] + integral - m[i]).abs());
        }
        let added = q * 20.0;
        println!(
            "bladder {k}: trapezoid flow vs mass, worst {:.3e} of the added mass",
            worst / added
        );
        // Measured 1.1e-5 (the trapezoid rule's error on the curved deflation); held to 3x.
        assert!(
            worst < 3.5e-5 * added,
            "bladder {k}: {worst:e} kg off, {added:e} kg added"
        );
        // The paper's scale.
        let fig = &summary["bladders"][k - 1];
        let peak_p = fig["peak_p_pa"].as_f64().unwrap();
        let peak_y = fig["peak_y_m"].as_f64().unwrap();
        assert!((40e3..50e3).contains(&peak_p), "peak p {peak_p}");
        assert!((5.5e-3..6.5e-3).contains(&peak_y), "peak y {peak_y}");
        assert_eq!(fig["cycles"].as_array().unwrap().len(), 1);
    }
    assert!(summary["run"]["steps"].as_u64().unwrap() > 0);
    assert!(
        summary["warnings"].as_array().unwrap().is_empty(),
        "{}",
        summary["warnings"]
    );
}

#[test]
fn long_deflation_returns_every_bladder_to_its_rest_mass() {
    let study = set(
        &set(&paper_study(), "schedule", "deflate", "\"60 s\""),
        "schedule",
        "cycles",
        "2",
    );
    let (dir, out) = run_study(&study);
    ok(&out);
    let ts = Columns::read(&dir.path().join("res/timeseries.csv"));
    let summary = json(&dir.path().join("res/summary.json"));
    let m = ts.col("mass3_kg");
    let (m0, m_end) = (m[0], *m.last().unwrap());
    assert!((m_end - m0).abs() <= 1e-7 * m0, "{m_end} vs {m0}");
    // Two cycles, and the second repeats the first (the bladder is empty in between).
    let cycles = summary["bladders"][2]["cycles"].as_array().unwrap();
    assert_eq!(cycles.len(), 2);
    let (a, b) = (
        cycles[0]["peak_p_pa"].as_f64().unwrap(),
        cycles[1]["peak_p_pa"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 1e-6 * a, "{a} vs {b}");
    let residual = summary["bladders"][2]["residual_p_end_deflation_pa"]
        .as_array()
        .unwrap();
    assert_eq!(residual.len(), 2);
    assert!(residual.iter().all(|r| r.as_f64().unwrap().abs() < 1.0));
}

#[test]
fn check_prints_resolved_si_values() {
    let out = cuffsim(&["check", "studies/paper-phantom-lumped.toml"], &repo());
    ok(&out);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let b = &v["bladder_inputs"][0];
    assert!((b["initial_thickness_m"].as_f64().unwrap() - 3e-3).abs() < 1e-15);
    assert!((v["limb_radius_m"].as_f64().unwrap() - 0.055).abs() < 1e-15);
    assert_eq!(
        v["orifice"]["sonic_conductance_source"],
        "geometry estimate"
    );
    // mg/s converted to kg/s.
    let q = v["bladders"][0]["valving"]["inflation"]["mass_flow_kg_s"]
        .as_f64()
        .unwrap();
    assert!((q - 7e-6).abs() < 1e-18);
}

/// Run a broken study: exit code 2, and the message names file, line, column and key.
fn rejected(study: &str, key: &str, words: &[&str]) {
    let (dir, out) = run_study(study);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "expected exit 2 for {key}: {err}"
    );
    assert!(err.contains("study.toml:"), "no file in: {err}");
    assert!(
        err.contains(&format!("key `{key}`")),
        "no key `{key}` in: {err}"
    );
    let loc = err.split("study.toml:").nth(1).unwrap();
    let mut parts = loc.split(':');
    let line: usize = parts
        .next()
        .unwrap()
        .parse()
        .unwrap_or_else(|_| panic!("no line in: {err}"));
    let col: usize = parts
        .next()
        .unwrap()
        .parse()
        .unwrap_or_else(|_| panic!("no column in: {err}"));
    assert!(line >= 1 && col >= 1);
    for w in words {
        assert!(err.contains(w), "`{w}` missing in: {err}");
    }
    assert!(
        !dir.path().join("res").exists(),
        "an output folder was written for bad input"
    );
}

#[test]
fn unknown_keys_wrong_types_and_missing_values_are_located() {
    let s = paper_study();
    rejected(
        &set(&s, "bladders", "wall_stifness", "1.0"),
        "bladders.wall_stifness",
        &["unknown field"],
    );
    rejected(
        &set(&s, "bladders", "count", "\"six\""),
        "bladders.count",
        &["invalid type"],
    );
    rejected(
        &set(&s, "bladders", "initial_thickness", "\"3 kPa\""),
        "bladders.initial_thickness",
        &["unknown unit", "length"],
    );
    rejected(
        &remove(&s, "bladders", "initial_thickness"),
        "bladders.initial_thickness",
        &["missing field"],
    );
    rejected(
        &set(&s, "bladders", "shell_reading", "\"glued\""),
        "bladders.shell_reading",
        &["unknown variant", "series", "laminated"],
    );
    rejected(
        &set(&s, "bladders", "wall_stiffness", "[1e6, 1e6]"),
        "bladders.wall_stiffness",
        &["list of 6"],
    );
}

#[test]
fn non_physical_values_name_the_key_and_the_range() {
    let s = paper_study();
    let cases: &[(&str, &str, &str, &str)] = &[
        ("bladders", "initial_thickness", "\"-1 mm\"", "> 0 m"),
        ("bladders", "initial_thickness", "0", "> 0 m"),
        ("orifice", "critical_ratio", "1.2", "in (0, 1)"),
        ("orifice", "critical_ratio", "0", "in (0, 1)"),
        ("orifice", "subsonic_index", "1.5", "in (0, 1]"),
        ("orifice", "subsonic_index", "0", "in (0, 1]"),
        ("bladders", "wall_stiffness", "\"-1e5 Pa/m\"", ">= 0 Pa/m"),
        ("tissue", "stiffness", "-5e6", "> 0 Pa/m"),
        ("schedule", "mass_flow", "\"-7 mg/s\"", ">= 0 kg/s"),
        ("schedule", "hold", "\"-10 s\"", ">= 0 s"),
        ("air", "polytropic_index", "1.6", "in [1, 1.4]"),
        ("solver", "rtol", "0.5", "in [0.0000000000001, 0.001]"),
    ];
    for (table, key, value, range) in cases {
        rejected(
            &set(&s, table, key, value),
            &format!("{table}.{key}"),
            &["must be", range],
        );
    }
}

#[test]
fn a_failed_run_exits_1_and_keeps_the_previous_result() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("study.toml"), paper_study()).unwrap();
    let ok = cuffsim(
        &["run", "study.toml", "--out", "res", "--quiet"],
        dir.path(),
    );
    assert!(ok.status.success());
    let before = std::fs::read(dir.path().join("res/timeseries.csv")).unwrap();
    // A valid study whose integration cannot finish within its step budget.
    let failing = set(&paper_study(), "solver", "max_steps", "20");
    std::fs::write(dir.path().join("study.toml"), failing).unwrap();
    let bad = cuffsim(&["run", "study.toml", "--out", "res"], dir.path());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(1), "{err}");
    assert!(err.contains("more than") && err.contains("steps"), "{err}");
    // The previous good result is untouched and no partial folder is left.
    assert_eq!(
        std::fs::read(dir.path().join("res/timeseries.csv")).unwrap(),
        before
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn fit_orifice_from_the_binary() {
    let out = cuffsim(
        &[
            "fit-orifice",
            "tests/data/orifice-discharge-300kpa.csv",
            "--volume",
            "0.25 L",
        ],
        &repo(),
    );
    ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("b    =      0.42"), "{text}");
    // Without C and without choked points: a clear input error.
    let out = cuffsim(
        &[
            "fit-orifice",
            "tests/data/orifice-discharge-45kpa.csv",
            "--volume",
            "0.25 L",
        ],
        &repo(),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no choked points"));
    // With C given it works, and writes fit.json when asked.
    let dir = tempfile::tempdir().unwrap();
    let data = repo().join("tests/data/orifice-discharge-45kpa-noisy.csv");
    let out = cuffsim(
        &[
            "fit-orifice",
            data.to_str().unwrap(),
            "--volume",
            "250 mL",
            "--sonic-conductance",
            "0.12 dm^3/(s bar)",
            "--out",
            "fit",
        ],
        dir.path(),
    );
    ok(&out);
    let v = json(&dir.path().join("fit/fit.json"));
    let b = v["fit"]["output_error"]["critical_ratio"]["value"]
        .as_f64()
        .unwrap();
    assert!((b - 0.42).abs() < 0.02, "{b}");
    // A missing column is an input error naming the columns.
    let out = cuffsim(
        &[
            "fit-orifice",
            data.to_str().unwrap(),
            "--volume",
            "1 L",
            "--chamber-column",
            "p_pa",
        ],
        dir.path(),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no column `p_pa`"));
}

/// A laminar ratio that leaves the critical ratio no room used to
/// panic in `f64::clamp` (exit 101); gauge records read as absolute used to suggest a
/// `--gauge` flag that does not exist.
#[test]
fn fit_orifice_refuses_a_tiny_laminar_ratio_and_names_real_flags() {
    let data = "tests/data/orifice-discharge-300kpa.csv";
    for ratio in ["0.001", "0.002", "0"] {
        let out = cuffsim(
            &[
                "fit-orifice",
                data,
                "--volume",
                "0.25 L",
                "--laminar-ratio",
                ratio,
            ],
            &repo(),
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "--laminar-ratio {ratio}: {err}");
        assert!(
            err.contains("--laminar-ratio") && err.contains("0.002"),
            "{err}"
        );
    }
    // Just above the limit the fit runs (b is then pinned near its upper bound).
    let out = cuffsim(
        &[
            "fit-orifice",
            data,
            "--volume",
            "0.25 L",
            "--laminar-ratio",
            "0.01",
        ],
        &repo(),
    );
    assert_ne!(
        out.status.code(),
        Some(101),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A gauge record that ends at 0 Pa, read as absolute.
    let dir = tempfile::tempdir().unwrap();
    let rows: String = (0..20)
        .map(|i| format!("{},{}\n", i as f64 * 0.1, 19 - i))
        .collect();
    std::fs::write(
        dir.path().join("gauge.csv"),
        format!("time_s,p1_pa\n{rows}"),
    )
    .unwrap();
    let out = cuffsim(
        &[
            "fit-orifice",
            "gauge.csv",
            "--volume",
            "0.25 L",
            "--absolute",
        ],
        dir.path(),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        !err.contains("--gauge") && err.contains("--absolute"),
        "{err}"
    );
}

fn fe_study() -> String {
    let s = std::fs::read_to_string(repo().join("studies/paper-phantom.toml")).unwrap();
    set(&s, "tissue", "mesh", "\"coarse\"")
}

#[test]
fn compliance_writes_a_symmetric_matrix_mesh_report_vtu_and_matrix_market() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("study.toml"), fe_study()).unwrap();
    let out = cuffsim(
        &[
            "compliance",
            "study.toml",
            "--out",
            "c",
            "--export-matrix",
            "K.mtx",
        ],
        dir.path(),
    );
    ok(&out);
    let c = Columns::read(&dir.path().join("c/compliance.csv"));
    let expected: Vec<String> = std::iter::once("bladder".to_string())
        .chain((1..=6).map(|k| format!("c{k}_m3_pa")))
        .collect();
    assert_eq!(c.header, expected);
    assert_eq!(c.rows.len(), 6);
    for i in 0..6 {
        assert_eq!(c.rows[i][0], (i + 1) as f64);
        assert!(c.rows[i][i + 1] > 0.0);
        for j in 0..6 {
            let (a, b) = (c.rows[i][j + 1], c.rows[j][i + 1]);
            assert!(
                (a - b).abs() <= 1e-10 * c.rows[i][i + 1],
                "C not symmetric at {i},{j}"
            );
        }
    }
    let mesh = json(&dir.path().join("c/mesh.json"));
    let free = mesh["solve"]["free_dofs"].as_u64().unwrap();
    assert!(mesh["quality"]["min_dihedral_deg"].as_f64().unwrap() > 2.0);
    assert_eq!(mesh["solve"]["ordering"], "metis");
    for key in [
        "assemble_s",
        "ordering_s",
        "symbolic_s",
        "numeric_s",
        "solve_s",
    ] {
        assert!(mesh["solve"][key].as_f64().unwrap() >= 0.0, "{key}");
    }
    let mtx = std::fs::read_to_string(dir.path().join("K.mtx")).unwrap();
    let mut lines = mtx.lines();
    assert_eq!(
        lines.next().unwrap(),
        "%%MatrixMarket matrix coordinate real symmetric"
    );
    let size: Vec<u64> = lines
        .find(|l| !l.starts_with('%'))
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!((size[0], size[1]), (free, free));
    assert_eq!(size[2], mesh["solve"]["nnz_k_lower"].as_u64().unwrap());
    let vtu = std::fs::read_to_string(dir.path().join("c/tissue.vtu")).unwrap();
    assert!(vtu.contains(&format!("NumberOfCells=\"{}\"", mesh["elements"])));
    assert!(vtu.contains("displacement_per_pa_bladder6"));
    let veins_text = std::fs::read_to_string(dir.path().join("c/veins.csv")).unwrap();
    assert_eq!(veins_text.lines().count(), 1 + 2 * 6);
}

#[test]
fn compliance_of_a_lumped_study_and_bad_fe_inputs_are_input_errors() {
    let out = cuffsim(
        &["compliance", "studies/paper-phantom-lumped.toml"],
        &repo(),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("tissue.model"));
    let s = fe_study();
    rejected(
        &set(&s, "tissue", "poisson_ratio", "0.5"),
        "tissue.poisson_ratio",
        &["in (-1, 0.5)"],
    );
    rejected(
        &set(&s, "tissue", "youngs_modulus", "\"-5 kPa\""),
        "tissue.youngs_modulus",
        &["> 0 Pa"],
    );
    // Without the bone, sliding ends leave rigid-body motions free.
    rejected(
        &remove(&s, "tissue", "bone_radius"),
        "tissue.bottom_end",
        &["clamp an end"],
    );
    rejected(
        &set(&s, "tissue", "stiffness", "5e6"),
        "tissue.stiffness",
        &["lumped tissue"],
    );
    rejected(
        &set(
            &remove(&s, "tissue", "bone_radius"),
            "tissue",
            "bone_offset",
            "[\"1 mm\", \"0 mm\"]",
        ),
        "tissue.bone_offset",
        &["without `bone_radius`"],
    );
    // A vein outside the limb is found when meshing: still an input error.
    let outside = s.replace(
        "position = [\"45 mm\", \"0 mm\", \"116.7 mm\"]",
        "position = [\"70 mm\", \"0 mm\", \"116.7 mm\"]",
    );
    let (dir, out) = run_study(&outside);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("vein `superficial`"));
    assert!(!dir.path().join("res").exists());
}

#[test]
fn fe_run_writes_the_lumped_columns_and_the_tissue_files() {
    let (dir, out) = run_study(&fe_study());
    ok(&out);
    let res = dir.path().join("res");
    for f in [
        "timeseries.csv",
        "summary.json",
        "resolved.json",
        "compliance.csv",
        "mesh.json",
        "tissue.vtu",
    ] {
        assert!(res.join(f).exists(), "{f}");
    }
    let ts = Columns::read(&res.join("timeseries.csv"));
    let resolved = json(&res.join("resolved.json"));
    let summary = json(&res.join("summary.json"));
    let t = &summary["tissue"];
    assert_eq!(t["effective_stiffness_pa_m"].as_array().unwrap().len(), 6);
    assert_eq!(t["crosstalk"].as_array().unwrap().len(), 10);
    assert_eq!(t["veins"][1]["name"], "deep");
    assert_eq!(t["veins"][1]["bladder_above"], 4);
    assert!(t["max_strain"].as_f64().unwrap() > 0.0);
    // Vein stresses over time: the mean tissue pressure is sum_j pc_j(t) times the unit-load
    // mean pressures of veins.csv.
    let vs = Columns::read(&res.join("veins_timeseries.csv"));
    let unit: Vec<f64> = std::fs::read_to_string(res.join("veins.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .filter(|l| l.starts_with("deep,"))
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(unit.len(), 6);
    let deep = vs.col("deep_mean_tissue_pressure_pa");
    for i in (0..deep.len()).step_by(97) {
        let want: f64 = (0..6)
            .map(|j| unit[j] * ts.col(&format!("pc{}_pa", j + 1))[i])
            .sum();
        assert!(
            (deep[i] - want).abs() <= 1e-9 * want.abs().max(1.0),
            "{} vs {want}",
            deep[i]
        );
    }
    // Skin frames every second (the default) of the 43 s sequential run, listed in skin.pvd.
    let pvd = std::fs::read_to_string(res.join("skin.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 44);
    let frame = std::fs::read_to_string(res.join("frames/skin_0020.vtu")).unwrap();
    assert!(frame.contains("Name=\"displacement_m\"") && frame.contains("Name=\"footprint\""));
    // The integrated network carries the FE compliance, not a diagonal.
    let c = resolved["network"]["tissue"]["compliance_m3_pa"]
        .as_array()
        .unwrap();
    assert_eq!(c.len(), 36);
    assert!(c[1].as_f64().unwrap() != 0.0);
    // Mass bookkeeping holds for the FE tissue too. The gas volume is V0 + A y_wall with the
    // wall's displacement y_wall = (p - pc) / K_w (laminated: no shell volume), which is the
    // skin's y in contact and p / K_w where the skin has left the bladder (pc = 0).
    let net = &resolved["network"];
    let (patm, r, t) = (101_325.0, 287.05, 293.15);
    let b = &net["bladders"][2];
    let v0 = b["initial_volume_m3"].as_f64().unwrap();
    let a = b["area_m2"].as_f64().unwrap();
    let kw = b["wall_stiffness_pa_m"].as_f64().unwrap();
    let (p, pc, y, m) = (
        ts.col("p3_pa"),
        ts.col("pc3_pa"),
        ts.col("y3_m"),
        ts.col("mass3_kg"),
    );
    for i in 0..p.len() {
        let wall = (p[i] - pc[i]) / kw;
        let rebuilt = (patm + p[i]) * (v0 + a * wall) / (r * t);
        assert!((rebuilt - m[i]).abs() <= 1e-9 * m[i], "sample {i}");
        if pc[i] > 0.0 {
            assert!(
                (wall - y[i]).abs() <= 1e-9 * y[i].abs().max(1e-6),
                "sample {i}"
            );
        } else {
            assert!(
                wall <= y[i] + 1e-12,
                "the wall is inside the skin at sample {i}"
            );
        }
    }
}

#[test]
fn a_tapered_limb_meshes_and_its_band_areas_are_the_frusta() {
    let s = fe_study().replace(
        "radius = \"55 mm\"                     # paper: diameter 110 mm",
        "radius_profile = [[\"0 mm\", \"45 mm\"], [\"120 mm\", \"55 mm\"], [\"200 mm\", \"50 mm\"]]",
    );
    assert!(
        s.contains("radius_profile"),
        "the study text changed: update this test"
    );
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("study.toml"), &s).unwrap();
    let out = cuffsim(&["compliance", "study.toml", "--out", "c"], dir.path());
    ok(&out);
    let resolved = json(&dir.path().join("c/resolved.json"));
    // Band 1 spans z in [0, 33.3] mm where r goes 45 -> 47.78 mm: a frustum.
    let b1 = &resolved["bladder_inputs"][0];
    let (zc, w) = (
        b1["z_center_m"].as_f64().unwrap(),
        b1["width_m"].as_f64().unwrap(),
    );
    let r = |z: f64| 0.045 + 0.010 * z / 0.12;
    let (r0, r1) = (r(zc - w / 2.0), r(zc + w / 2.0));
    let frustum = std::f64::consts::PI * (r0 + r1) * (w * w + (r1 - r0).powi(2)).sqrt();
    let a = resolved["bladder_inputs"][0]["area_m2"].as_f64().unwrap();
    assert!((a - frustum).abs() < 1e-12, "{a} vs {frustum}");
    let mesh = json(&dir.path().join("c/mesh.json"));
    assert!(mesh["quality"]["min_dihedral_deg"].as_f64().unwrap() > 5.0);
    // Both radius and profile is an error naming the key.
    let both = s.replace("[limb]\n", "[limb]\nradius = \"50 mm\"\n");
    rejected(&both, "limb.radius_profile", &["not both"]);
}

#[test]
fn the_axisymmetric_model_gives_the_same_outputs_and_agrees_with_3d() {
    let s = set(&fe_study(), "tissue", "model", "\"axisymmetric\"");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("study.toml"), &s).unwrap();
    let out = cuffsim(&["compliance", "study.toml", "--out", "axi"], dir.path());
    ok(&out);
    std::fs::write(dir.path().join("study3.toml"), fe_study()).unwrap();
    let out = cuffsim(&["compliance", "study3.toml", "--out", "3d"], dir.path());
    ok(&out);
    for f in ["compliance.csv", "mesh.json", "tissue.vtu", "veins.csv"] {
        assert!(dir.path().join("axi").join(f).exists(), "{f}");
    }
    assert_eq!(
        json(&dir.path().join("axi/mesh.json"))["model"],
        "axisymmetric"
    );
    // The diagonal of C at the coarse preset: the two models within 1 %.
    let (a, b) = (
        Columns::read(&dir.path().join("axi/compliance.csv")),
        Columns::read(&dir.path().join("3d/compliance.csv")),
    );
    for k in 0..6 {
        let (x, y) = (a.rows[k][k + 1], b.rows[k][k + 1]);
        assert!(
            (x - y).abs() < 0.01 * x,
            "C[{k}][{k}] axisymmetric {x:e} vs 3D {y:e}"
        );
    }
    // Vein stresses of both: the deep vein's mean pressure under bladder 4 within 5 %.
    let mean = |dir: &Path| -> f64 {
        std::fs::read_to_string(dir.join("veins.csv"))
            .unwrap()
            .lines()
            .find(|l| l.starts_with("deep,") && l.split(',').nth(4) == Some("4"))
            .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
            .unwrap()
    };
    let (ma, m3) = (mean(&dir.path().join("axi")), mean(&dir.path().join("3d")));
    assert!(
        (ma - m3).abs() < 0.05 * ma.abs(),
        "deep vein: axisymmetric {ma} vs 3D {m3}"
    );
}

/// The phantom on a very coarse mesh and a compressed cycle, in the displacement form: small
/// enough for the direct stepper to run in seconds.
fn small_direct_study() -> String {
    let mut s = fe_study();
    for (table, key, value) in [
        ("tissue", "element_size", "\"30 mm\""),
        ("tissue", "formulation", "\"displacement\""),
        ("schedule", "inflate", "\"0.5 s\""),
        ("schedule", "hold", "\"0.25 s\""),
        ("schedule", "deflate", "\"0.5 s\""),
        (
            "schedule",
            "delay",
            "[\"0 s\", \"0.05 s\", \"0.1 s\", \"0.15 s\", \"0.2 s\", \"0.25 s\"]",
        ),
        ("solver", "output_interval", "\"0.125 s\""),
    ] {
        s = set(&s, table, key, value);
    }
    s
}

#[test]
fn direct_stepper_runs_from_a_study_and_writes_the_same_columns() {
    let reduced_text = small_direct_study();
    let direct_text = set(&reduced_text, "solver", "stepper", "\"direct\"");
    let (rdir, rout) = run_study(&reduced_text);
    let (ddir, dout) = run_study(&direct_text);
    for out in [&rout, &dout] {
        ok(out);
    }
    let (r, d) = (rdir.path().join("res"), ddir.path().join("res"));
    let (tr, td) = (
        Columns::read(&r.join("timeseries.csv")),
        Columns::read(&d.join("timeseries.csv")),
    );
    assert_eq!(tr.header, td.header);
    // The reduced path also writes a row pair at each located event (lift-off, touch-down):
    // the rows at the direct stepper's times, in order.
    let (times_r, times_d) = (tr.col("time_s"), td.col("time_s"));
    let mut rows = Vec::new();
    let mut from = 0;
    for t in &times_d {
        let at = (from..times_r.len())
            .find(|&i| times_r[i] == *t)
            .unwrap_or_else(|| panic!("no reduced row at t = {t}"));
        rows.push(at);
        from = at + 1;
    }
    // Same physics at the study's tolerance (rtol 1e-8), unilateral contact in both: p and pc
    // within 1e-5 of their peaks.
    for k in 1..=6 {
        for column in [format!("p{k}_pa"), format!("pc{k}_pa")] {
            let (a, b) = (tr.col(&column), td.col(&column));
            let peak = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (&i, y) in rows.iter().zip(&b) {
                let x = a[i];
                assert!((x - y).abs() <= 1e-5 * peak, "{column}: {x} vs {y}");
            }
        }
    }
    // The skin leaves some bladders at the end of deflation in both, and contact is never
    // tensile.
    let lifted = (1..=6)
        .flat_map(|k| td.col(&format!("pc{k}_pa")))
        .filter(|pc| *pc == 0.0)
        .count();
    let tensile = (1..=6)
        .flat_map(|k| td.col(&format!("pc{k}_pa")))
        .any(|pc| pc < 0.0);
    println!("direct: {lifted} lifted samples");
    assert!(lifted > 0 && !tensile, "{lifted} lifted, tensile {tensile}");
    let events = json(&r.join("summary.json"))["events"].clone();
    assert!(events.to_string().contains("lift_off"), "{events}");
    let summary = json(&d.join("summary.json"));
    assert_eq!(summary["run"]["stepper"], "direct");
    assert!(summary["run"]["direct"]["pcg_iterations"].as_u64().unwrap() > 0);
    assert!(summary.get("tissue").is_none());
    assert!(!d.join("compliance.csv").exists());
    assert_eq!(json(&r.join("summary.json"))["run"]["stepper"], "reduced");
}

#[test]
fn direct_stepper_refuses_what_it_cannot_step() {
    // A lumped tissue, and the mixed form that nu = 0.45 selects by default.
    rejected(
        &set(&paper_study(), "solver", "stepper", "\"direct\""),
        "solver.stepper",
        &["tissue.model"],
    );
    rejected(
        &set(&fe_study(), "solver", "stepper", "\"direct\""),
        "solver.stepper",
        &["tissue.formulation = \"displacement\""],
    );
    rejected(
        &set(&small_direct_study(), "solver", "stepper", "\"implicit\""),
        "solver.stepper",
        &["reduced", "direct"],
    );
}

#[test]
fn every_bundled_study_checks() {
    let mut n = 0;
    for entry in std::fs::read_dir(repo().join("studies")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let rel = format!("studies/{}", path.file_name().unwrap().to_string_lossy());
            let out = cuffsim(&["check", &rel], &repo());
            assert!(
                out.status.success(),
                "{rel}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            n += 1;
        }
    }
    assert!(n >= 14, "only {n} studies found");
}

#[test]
fn leg_shape_inputs_are_located_errors() {
    let s = paper_study();
    let quoted = |p: &Path| format!("\"{}\"", p.display());
    let obj = quoted(&repo().join("meshes/phantom-cylinder.obj"));
    let surface_only = remove(
        &remove(&set(&s, "limb", "surface", &obj), "limb", "radius"),
        "limb",
        "length",
    );
    rejected(
        &surface_only,
        "limb.surface_unit",
        &["carry no unit", "\"mm\""],
    );
    rejected(
        &set(
            &set(&s, "limb", "surface", &obj),
            "limb",
            "surface_unit",
            "\"mm\"",
        ),
        "limb.radius",
        &["comes from the surface"],
    );
    rejected(
        &set(&surface_only, "limb", "surface_unit", "\"furlong\""),
        "limb.surface_unit",
        &["unknown unit"],
    );
    // An open surface: the phantom cylinder without its last face.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("meshes/phantom-cylinder.obj")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.pop();
    let open = dir.path().join("open.obj");
    std::fs::write(&open, lines.join("\n")).unwrap();
    rejected(
        &set(
            &set(&surface_only, "limb", "surface", &quoted(&open)),
            "limb",
            "surface_unit",
            "\"mm\"",
        ),
        "limb.surface",
        &["open.obj", "is open: 3 edges"],
    );
    rejected(
        &set(&s, "limb", "section", "{ shape = \"ellipse\" }"),
        "limb.section.aspect",
        &["missing", "ellipse"],
    );
    rejected(
        &set(
            &s,
            "limb",
            "section",
            "{ shape = \"two_lobe\", lobe_height = 1.5 }",
        ),
        "limb.section.lobe_height",
        &["must be in (0, 1]"],
    );
    // A Gmsh study naming a region its mesh does not have.
    let three = std::fs::read_to_string(repo().join("studies/three-layer-limb.toml"))
        .unwrap()
        .replace(
            "\"../meshes/three-layer-limb.msh\"",
            &quoted(&repo().join("meshes/three-layer-limb.msh")),
        );
    rejected(
        &three.replacen("{ name = \"fat\"", "{ name = \"fatt\"", 1),
        "tissue.regions.name",
        &["no region `fatt`", "its regions are"],
    );
    rejected(
        &three.replacen("mesh_unit = \"m\"\n", "", 1),
        "tissue.mesh_unit",
        &["missing"],
    );
    rejected(
        &three.replacen(
            "mesh_unit = \"m\"",
            "mesh_unit = \"m\"\nbone_radius = \"15 mm\"",
            1,
        ),
        "tissue.bone_radius",
        &["belongs to cuffsim's mesher"],
    );
}

/// Layers under the skin of cuffsim's own mesh: a region there needs its thickness, a mesh
/// file's region has none, the layers must leave a tenth of the thinnest wall, each is named
/// once, and they are meshed in 3D only; each a located error.
#[test]
fn skin_layer_inputs_are_located_errors() {
    let quoted = |p: &Path| format!("\"{}\"", p.display());
    let three = std::fs::read_to_string(repo().join("studies/three-layer-limb.toml"))
        .unwrap()
        .replace(
            "\"../meshes/three-layer-limb.msh\"",
            &quoted(&repo().join("meshes/three-layer-limb.msh")),
        );
    let layer = |extra: &str| format!("{{ name = \"skin\", youngs_modulus = \"150 kPa\"{extra} }}");
    let s = std::fs::read_to_string(repo().join("studies/paper-phantom.toml")).unwrap();
    rejected(
        &set(&s, "tissue", "regions", &format!("[{}]", layer(""))),
        "tissue.regions",
        &["a layer under the skin or a rod: give its `thickness` or its `radius`"],
    );
    rejected(
        &three.replacen(
            "{ name = \"fat\",",
            "{ name = \"fat\", thickness = \"10 mm\",",
            1,
        ),
        "tissue.regions.thickness",
        &["its own volume groups"],
    );
    rejected(
        &three.replacen(
            "{ name = \"fat\",",
            "{ name = \"fat\", radius = \"5 mm\",",
            1,
        ),
        "tissue.regions.radius",
        &["its own volume groups", "leave out `radius`"],
    );
    let two = |a: &str, b: &str| {
        format!(
            "[{}, {{ name = \"{b}\", thickness = \"20 mm\" }}]",
            layer(&format!(", thickness = \"{a}\""))
        )
    };
    rejected(
        &set(&s, "tissue", "regions", &two("30 mm", "fat")),
        "tissue.regions.thickness",
        &["reach 50.0 mm under the skin", "thinnest wall (40.0 mm)"],
    );
    rejected(
        &set(&s, "tissue", "regions", &two("2 mm", "skin")),
        "tissue.regions.name",
        &["listed twice"],
    );
    rejected(
        &set(
            &set(&s, "tissue", "model", "\"axisymmetric\""),
            "tissue",
            "regions",
            &two("2 mm", "fat"),
        ),
        "tissue.regions",
        &["meshed in 3D only"],
    );
    rejected(
        &set(&paper_study(), "tissue", "regions", &two("2 mm", "fat")),
        "tissue.regions",
        &["belongs to a finite-element tissue"],
    );
}

/// What the FE tissue refuses at resolution, with the
/// reason, and what it now accepts.
#[test]
fn fe_tissue_inputs_the_review_found_are_refused_or_accepted() {
    // 5: a user-given area would replace the footprint area C was computed on.
    rejected(
        &set(&fe_study(), "bladders", "area", "\"0.0115 m^2\""),
        "bladders.area",
        &["footprint", "leave out `bladders.area`"],
    );
    // 8: the mixed form at nu = 0 (lambda = 0): refused with the reason, not a ZeroPivot.
    rejected(
        &set(
            &set(&fe_study(), "tissue", "formulation", "\"mixed\""),
            "tissue",
            "poisson_ratio",
            "0.0",
        ),
        "tissue.formulation",
        &["nu > 0", "displacement form"],
    );
    // 9: the axisymmetric model takes the mixed form when asked (it uses it under auto).
    let axisym = set(
        &set(&fe_study(), "tissue", "model", "\"axisymmetric\""),
        "tissue",
        "formulation",
        "\"mixed\"",
    );
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("study.toml"), &axisym).unwrap();
    let out = cuffsim(&["check", "study.toml"], dir.path());
    ok(&out);
    // 10: the direct stepper on a Gmsh mesh whose base nu is 0.3 but whose skin region has
    // nu = 0.45: the reduced path would take the mixed form there, so it is refused.
    let layered = std::fs::read_to_string(repo().join("studies/three-layer-limb.toml"))
        .unwrap()
        .replace(
            "mesh_file = \"../meshes/three-layer-limb.msh\"",
            &format!(
                "mesh_file = \"{}\"",
                repo().join("meshes/three-layer-limb.msh").display()
            ),
        )
        .replace("poisson_ratio = 0.45\n", "poisson_ratio = 0.3\n")
        .replace(
            "\"20 kPa\", poisson_ratio = 0.45",
            "\"20 kPa\", poisson_ratio = 0.3",
        )
        .replace(
            "\"50 kPa\", poisson_ratio = 0.45",
            "\"50 kPa\", poisson_ratio = 0.3",
        );
    rejected(
        &set(&layered, "solver", "stepper", "\"direct\""),
        "solver.stepper",
        &["nu = 0.45", "tissue.formulation = \"displacement\""],
    );
}

/// A run that `solver.end_time` cuts off inside a cycle reports only the
/// complete cycles' figures and names the cut one.
#[test]
fn a_cycle_cut_off_by_the_end_time_is_marked_incomplete() {
    let s = set(
        &set(&paper_study(), "schedule", "cycles", "2"),
        "solver",
        "end_time",
        "\"50 s\"",
    );
    let (dir, out) = run_study(&s);
    ok(&out);
    let summary = json(&dir.path().join("res/summary.json"));
    for b in summary["bladders"].as_array().unwrap() {
        let cycles = b["cycles"].as_array().unwrap();
        assert_eq!(cycles.len(), 1, "only the first 38 s cycle is complete");
        assert_eq!(b["incomplete_cycle"]["cycle"], 2);
        assert_eq!(b["incomplete_cycle"]["run_end_s"].as_f64(), Some(50.0));
        let residuals = b["residual_p_end_deflation_pa"].as_array().unwrap();
        assert_eq!(residuals.len(), 1);
        assert_eq!(residuals[0], cycles[0]["residual_p_end_deflation_pa"]);
        for key in ["peak_p_pa", "mean_pc_hold_pa", "t90_p_s"] {
            assert!(
                b[key].as_f64().is_some_and(f64::is_finite),
                "{key}: {}",
                b[key]
            );
        }
        assert_eq!(b["mean_pc_hold_pa"], cycles[0]["mean_pc_hold_pa"]);
    }
}

/// The axisymmetric tissue has the same strain figure (and warning) as
/// the 3D model. The phantom's compressed cycle in both: each reports where and when its
/// largest strain is, and the two agree to the discretisation (the peak sits at a band's
/// edge, where the pressure jumps).
#[test]
fn axisymmetric_runs_report_the_largest_strain_as_3d_runs_do() {
    let mut strains = Vec::new();
    for model in ["\"fe\"", "\"axisymmetric\""] {
        let s = set(
            &set(
                &set(
                    &set(&fe_study(), "tissue", "model", model),
                    "schedule",
                    "inflate",
                    "\"3 s\"",
                ),
                "schedule",
                "delay",
                "\"0 s\"",
            ),
            "solver",
            "output_interval",
            "\"0.1 s\"",
        );
        let (dir, out) = run_study(&s);
        ok(&out);
        let summary = json(&dir.path().join("res/summary.json"));
        let t = &summary["tissue"];
        let e = t["max_strain"].as_f64().expect("a strain figure");
        assert_eq!(t["max_strain_at"]["strain"].as_f64(), Some(e));
        let r = t["max_strain_at"]["position_m"][0].as_f64().unwrap();
        println!(
            "{model}: largest strain {e:.4} at x = {r:.4} m, t = {} s",
            t["max_strain_at"]["time_s"]
        );
        assert!(e > 0.0 && e < 1.0);
        strains.push(e);
    }
    let ratio = strains[1] / strains[0];
    assert!(
        (0.7..1.3).contains(&ratio),
        "axisymmetric / 3D largest strain {ratio}"
    );
}

/// The study kind is read once, for every command: an unknown kind is a located input error
/// naming the four kinds, and a sweep where a simulate study belongs says so.
#[test]
fn the_study_kind_is_read_once_and_located() {
    rejected(
        &set(&paper_study(), "study", "kind", "\"simulation\""),
        "study.kind",
        &[
            "unknown variant",
            "simulate",
            "sweep",
            "optimize",
            "calibrate",
        ],
    );
    let out = cuffsim(&["compliance", "studies/paper-fig10-b-fe.toml"], &repo());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("key `study.kind`") && err.contains("found a `sweep` study"),
        "{err}"
    );
    let out = cuffsim(&["run", "no-such-study.toml"], &repo());
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read the file"));
}
