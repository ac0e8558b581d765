//! Venous return end to end: `studies/venous-return.toml` on the coarse section, its
//! files checked from the files alone, and the `[veins]` keys' bad input, each a located error
//! with exit code 2.

use crate::common::{bundled_coarse, cuffsim, ok, read_csv, refused_run, repo, write};
use serde_json::Value;
use std::path::Path;

/// The bundled study on the coarse mesh, each (old line prefix, replacement) replacing the
/// first line starting with it.
fn study(edits: &[(&str, &str)]) -> String {
    bundled_coarse("venous-return.toml", edits)
}

/// Run the sweep case file `res/cases/<id>.toml` in `dir` as a single run into
/// `single-<id>`; that folder's name.
fn run_case(dir: &Path, id: &str) -> String {
    let single = format!("single-{id}");
    ok(&cuffsim(
        &[
            "run",
            &format!("res/cases/{id}.toml"),
            "--out",
            &single,
            "--quiet",
            "--no-rerun",
        ],
        dir,
    ));
    single
}

/// `veins_flow.csv` as (header, rows).
fn flow_csv(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    read_csv(&dir.join("veins_flow.csv"))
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

/// The venous figures are a cycle's, not the run's: with `cycles = 2` each cycle has its own
/// figures, the top level is the last complete cycle's, and a second cycle expels about what
/// the first does (the veins refill between them) instead of the run's total (9.50 mL and
/// 18.89 mL when the figures were the run's). The cycles meet without a gap, and each
/// figure's time lies inside its own cycle.
#[test]
fn the_venous_figures_are_per_cycle_with_the_last_complete_one_on_top() {
    let dir = tempfile::tempdir().unwrap();
    let summary = |name: &str, edits: &[(&str, &str)]| -> Value {
        let file = write(dir.path(), &format!("{name}.toml"), &study(edits));
        ok(&cuffsim(
            &["run", &file, "--no-rerun", "--quiet", "--out", name],
            dir.path(),
        ));
        serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(name).join("summary.json")).unwrap(),
        )
        .unwrap()
    };
    let one = summary("one", &[]);
    let two = summary("two", &[("cycles", "cycles = 2")]);
    for (a, b) in one["venous_return"]
        .as_array()
        .unwrap()
        .iter()
        .zip(two["venous_return"].as_array().unwrap())
    {
        let name = a["name"].as_str().unwrap();
        let f = |v: &Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{name} {k}: {v}"));
        let cycles = b["cycles"].as_array().unwrap();
        assert_eq!(cycles.len(), 2, "{name}");
        assert!(b.get("incomplete_cycle").is_none(), "{name}: both complete");
        assert_eq!(a["cycles"].as_array().unwrap().len(), 1, "{name}");
        // The top level is the last complete cycle's, every figure of it.
        for (k, v) in cycles[1].as_object().unwrap() {
            assert_eq!(&b[k], v, "{name} {k}");
        }
        assert_eq!(b["cycle"], 2, "{name}: cycles are numbered from 1");
        // A one-cycle run's figures are its only cycle's.
        for (k, v) in a["cycles"][0].as_object().unwrap() {
            assert_eq!(&a[k], v, "{name} {k}");
        }
        let first = f(&cycles[0], "expelled_volume_ml");
        let second = f(b, "expelled_volume_ml");
        println!(
            "{name}: one-cycle run {:.6} mL; two cycles {first:.6} + {second:.6} mL",
            f(a, "expelled_volume_ml")
        );
        // The second cycle expels about as much as the first (1.2 % less for the deep vein,
        // 0.7 % for the superficial: the first starts from rest; held to 3x), not twice it.
        assert!(
            (second / first - 1.0).abs() < 0.036,
            "{name}: {first} {second}"
        );
        // The first cycle of two is a one-cycle run's, but for what that run expels after the
        // second cycle would have begun.
        let one_cycle = f(a, "expelled_volume_ml");
        assert!(
            (first / one_cycle - 1.0).abs() < 1e-3,
            "{name}: {first} {one_cycle}"
        );
        assert!(f(&cycles[0], "end_s") == f(&cycles[1], "start_s"), "{name}");
        for c in cycles {
            let (start, end) = (f(c, "start_s"), f(c, "end_s"));
            for k in ["peak_velocity_time_s", "min_area_time_s"] {
                let t = f(c, k);
                assert!(
                    start <= t && t <= end,
                    "{name} {k} {t} not in [{start}, {end}]"
                );
            }
        }
        assert!(
            f(b, "peak_velocity_time_s") > f(&cycles[0], "end_s"),
            "{name}"
        );
    }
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
            "veins.lines.points",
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
        refused_run(dir.path(), &file, key, message, &format!("case {k}"));
    }
    // The lumped phantom with the bundled [veins]: no stress field to take the pressure from,
    // and no bladder pressing a sinus (veins.sinuses.bladder) to take it from instead.
    let bundled = std::fs::read_to_string(repo().join("studies/venous-return.toml")).unwrap();
    let veins = &bundled[bundled.find("[veins]").unwrap()..];
    let lumped = std::fs::read_to_string(repo().join("studies/paper-phantom-lumped.toml")).unwrap();
    let file = write(dir.path(), "lumped.toml", &format!("{lumped}\n{veins}"));
    let out = cuffsim(&["run", &file, "--no-rerun", "--out", "never"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("veins.sinuses.bladder")
            && err.contains("the lumped tissue has no stress inside the limb")
            && err.contains("bladder 1 presses none"),
        "{err}"
    );
}

/// A sweep over a study with `[veins]` gives every line's figures as columns `<line>.<figure>`,
/// each equal bit for bit to summary.json's `venous_return` of a single run of its case file
/// (the sweep's shared unit-modulus reduction is scaled as a single run's), plots a vein
/// figure with a line per vein, and a clinical figure of the veins with its line.
#[test]
fn a_sweeps_venous_columns_equal_single_runs_of_its_cases() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "base.toml", &study(&[]));
    write(
        dir.path(),
        "sweep.toml",
        "[study]\nname = \"vs\"\nkind = \"sweep\"\n\n[sweep]\nbase = \"base.toml\"\nplot = [\"expelled_volume_ml\", \"expelled_per_hour_ml\"]\n\n[[sweep.parameters]]\npath = \"schedule.onset_interval\"\nvalues = [\"0 s\", \"2 s\"]\n",
    );
    ok(&cuffsim(
        &["run", "sweep.toml", "--out", "res", "--quiet", "--no-rerun"],
        dir.path(),
    ));
    let (header, rows) = read_csv(&dir.path().join("res/cases.csv"));
    assert_eq!(rows.len(), 2);
    let mut compared = 0;
    for row in &rows {
        let id = &row[0];
        let single = run_case(dir.path(), id);
        let summary: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(&single).join("summary.json")).unwrap(),
        )
        .unwrap();
        for (i, name) in header.iter().enumerate() {
            let Some((line, figure)) = name.split_once('.') else {
                continue;
            };
            let lines = summary["venous_return"].as_array().unwrap();
            // A parameter's path (`schedule.onset_interval`) is not a line.
            let Some(f) = lines.iter().find(|l| l["name"] == line) else {
                continue;
            };
            match f[figure].as_f64() {
                Some(want) => {
                    let got: f64 = row[i].parse().unwrap();
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "case {id} {name}: {got} vs {want}"
                    );
                }
                None => assert_eq!(row[i], "", "case {id} {name}: no value, an empty cell"),
            }
            compared += 1;
        }
    }
    assert_eq!(compared, 2 * 2 * 12, "12 figures of 2 lines in 2 cases");
    // The onsets matter to the veins: all at once and 2 s apart expel different volumes.
    let col = header
        .iter()
        .position(|h| *h == "deep.expelled_volume_ml")
        .unwrap();
    assert_ne!(rows[0][col], rows[1][col]);
    let svg = std::fs::read_to_string(
        dir.path()
            .join("res/plots/expelled_volume_ml-vs-schedule_onset_interval.svg"),
    )
    .unwrap();
    assert!(
        svg.contains("vein deep") && svg.contains("vein superficial"),
        "a line per vein"
    );
    let clinical = std::fs::read_to_string(
        dir.path()
            .join("res/plots/expelled_per_hour_ml-vs-schedule_onset_interval.svg"),
    )
    .unwrap();
    assert!(
        clinical.contains("clinical figure") && !clinical.contains("vein deep"),
        "the clinical column alone"
    );
}

/// The controller's cycle of studies/venous-timing.toml and optimise-venous.toml on the coarse
/// section: fast fill to a set pressure, hold, every chamber vented together.
const CONTROLLER: &str = r#"set = { "schedule.inflate" = "2 s", "schedule.hold" = "12 s", "schedule.deflate" = "30 s", "schedule.mass_flow" = "30 mg/s", "schedule.release" = "together", "schedule.set_pressure" = "45 mmHg", "solver.output_interval" = "20 ms" }"#;

/// A venous goal under a contact-pressure limit: maximise the deep vein's expelled volume over
/// the onset interval and a common set pressure with pc <= 40 mmHg. More pressure expels more,
/// so the limit is active at the optimum (its peak pc within 1e-3 of 40 mmHg, never above);
/// the optimum expels at least as much as the best of an independent scan of the onset
/// interval (a sweep, 0 to 2 s in 0.125 s steps) at the optimum's pressure; and the summary's
/// figure is a single run's of optimized.toml, bit for bit.
#[test]
fn a_venous_goal_beats_a_scan_and_meets_its_contact_pressure_limit() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "base.toml", &study(&[]));
    let opt = format!(
        "[study]\nname = \"ov\"\nkind = \"optimize\"\n\n[optimize]\nbase = \"base.toml\"\n{CONTROLLER}\nmax_iterations = 30\n\n[[optimize.variables]]\npath = \"schedule.onset_interval\"\nfrom = \"0 s\"\nto = \"2 s\"\nstart = \"1 s\"\n\n[[optimize.variables]]\npath = \"schedule.set_pressure\"\nfrom = \"20 mmHg\"\nto = \"90 mmHg\"\n\n[[optimize.venous]]\nvein = \"deep\"\nfigure = \"expelled_volume_ml\"\ngoal = \"maximise\"\n\n[optimize.constraints]\nmax_contact_pressure = \"40 mmHg\"\n"
    );
    write(dir.path(), "opt.toml", &opt);
    ok(&cuffsim(
        &["run", "opt.toml", "--out", "res", "--quiet"],
        dir.path(),
    ));
    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("res/summary.json")).unwrap(),
    )
    .unwrap();
    let best = summary["venous"][0]["value"].as_f64().unwrap();
    let start = summary["venous"][0]["start"].as_f64().unwrap();
    assert!(best > start, "the goal improved: {start} -> {best}");
    assert!(
        summary.get("identifiability").is_none(),
        "no identifiability for a goal alone"
    );
    let onset = summary["variables"][0]["value"].as_f64().unwrap();
    let pressure = summary["variables"][1]["value"].as_f64().unwrap();
    // The optimum as a single run: its figure and its peak contact pressure.
    ok(&cuffsim(
        &[
            "run",
            "res/optimized.toml",
            "--out",
            "single",
            "--quiet",
            "--no-rerun",
        ],
        dir.path(),
    ));
    let single: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("single/summary.json")).unwrap(),
    )
    .unwrap();
    let again = single["venous_return"][0]["expelled_volume_ml"]
        .as_f64()
        .unwrap();
    assert_eq!(again.to_bits(), best.to_bits(), "{again} vs {best}");
    let peak_pc = (single["bladders"].as_array().unwrap().iter())
        .map(|b| b["peak_pc_mmhg"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!(
        (40.0 * (1.0 - 1e-3)..=40.0 * (1.0 + 1e-6)).contains(&peak_pc),
        "the limit is active: peak pc {peak_pc} mmHg"
    );
    // The scan at the optimum's pressure.
    let sweep = format!(
        "[study]\nname = \"scan\"\nkind = \"sweep\"\n\n[sweep]\nbase = \"base.toml\"\n{}\n\n[[sweep.parameters]]\npath = \"schedule.onset_interval\"\nfrom = \"0 s\"\nto = \"2 s\"\nsteps = 17\n",
        CONTROLLER.replace("\"45 mmHg\"", &format!("\"{pressure} Pa\""))
    );
    write(dir.path(), "scan.toml", &sweep);
    ok(&cuffsim(
        &["run", "scan.toml", "--out", "scan", "--quiet", "--no-rerun"],
        dir.path(),
    ));
    let text = std::fs::read_to_string(dir.path().join("scan/cases.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (ci, cv) = (
        col("schedule.onset_interval"),
        col("deep.expelled_volume_ml"),
    );
    let scan: Vec<(f64, f64)> = lines
        .map(|l| {
            let r: Vec<&str> = l.split(',').collect();
            (r[ci].parse().unwrap(), r[cv].parse().unwrap())
        })
        .collect();
    let (at, most) = scan
        .iter()
        .copied()
        .fold((0.0, f64::MIN), |m, p| if p.1 > m.1 { p } else { m });
    println!(
        "optimum {best} mL (start {start}) at {onset} s and {pressure} Pa, peak pc {peak_pc} mmHg; scan's best {most} mL at {at} s"
    );
    assert!(
        best >= most * (1.0 - 1e-4),
        "optimum {best} mL at {onset} s, scan's best {most} mL at {at} s"
    );
    assert!(
        (onset - at).abs() <= 0.125 + 1e-9,
        "optimum at {onset} s, scan's best at {at} s"
    );
}

/// studies/venous-timing.toml as bundled, against what docs/guide/veins.md reports of it and compares
/// with Kamm et al. 1986 and Dai et al. 1999: uniform compression (every chamber at once, no
/// gradient) expels clearly less from the deep vein than the best sequential cycle (at least
/// 12 % less; 18 % when measured); the best onset interval lies in 0.25-0.5 s (Kamm: 0-0.5 s);
/// longer intervals expel less and less; with the gradient the best cycle expels more than
/// without; and uniform compression gives a higher peak velocity than graded sequential
/// compression at the same intervals (Dai: slightly higher; here far higher, docs/guide/veins.md says why).
#[test]
fn the_timing_study_orders_uniform_and_sequential_compression_as_the_readme_says() {
    let dir = tempfile::tempdir().unwrap();
    let file = repo().join("studies/venous-timing.toml");
    ok(&cuffsim(
        &[
            "run",
            file.to_str().unwrap(),
            "--out",
            "res",
            "--quiet",
            "--no-rerun",
        ],
        dir.path(),
    ));
    let text = std::fs::read_to_string(dir.path().join("res/cases.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    let get = |dt: f64, profile: &str, figure: &str| -> f64 {
        let r = (rows.iter())
            .find(|r| {
                r[col("schedule.onset_interval")].parse::<f64>().unwrap() == dt
                    && r[col("schedule.set_pressure")] == profile
            })
            .unwrap_or_else(|| panic!("no case {dt} s {profile}"));
        r[col(figure)].parse().unwrap()
    };
    let expelled = |dt, p| get(dt, p, "deep.expelled_volume_ml");
    let peak = |dt, p| get(dt, p, "deep.peak_velocity_cm_s");
    let intervals = [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0];
    let (best_dt, best) = (intervals.iter())
        .flat_map(|&dt| ["uniform", "graded"].map(|p| (dt, expelled(dt, p))))
        .fold((0.0, f64::MIN), |m, x| if x.1 > m.1 { x } else { m });
    let uniform = expelled(0.0, "uniform");
    println!("uniform {uniform} mL; best {best} mL at {best_dt} s");
    assert!(
        uniform < 0.88 * best,
        "uniform {uniform} against the best {best}"
    );
    assert!((0.25..=0.5).contains(&best_dt), "best at {best_dt} s");
    for p in ["uniform", "graded"] {
        for w in intervals[2..].windows(2) {
            assert!(
                expelled(w[1], p) < expelled(w[0], p),
                "{p}: {} s to {} s",
                w[0],
                w[1]
            );
        }
    }
    let best_of = |p| {
        intervals
            .iter()
            .map(|&dt| expelled(dt, p))
            .fold(f64::MIN, f64::max)
    };
    assert!(best_of("graded") > best_of("uniform"));
    for dt in [0.0, 0.25, 0.5, 0.75, 1.0] {
        assert!(
            peak(dt, "uniform") > peak(dt, "graded"),
            "peak velocity at {dt} s"
        );
    }
    assert!(peak(0.0, "uniform") > 1.2 * peak(0.5, "graded"));
}

/// Veins on a large-strain tissue, end to end: a sweep over the tissue's modulus (50 and
/// 70 kPa, the neo-Hookean law) runs both cases on one reduced model trained at the first
/// case's modulus, the second read at load scale 50/70 (its stresses over that scale), and
/// every venous column agrees with a single run of the case file, which trains its own model
/// at its own modulus and range: the scaling of the shared model is the physics', to the
/// surfaces' error (not bit for bit: another range, another fit). The single runs'
/// veins_flow.csv rows are finite.
#[test]
fn veins_on_a_large_strain_tissue_share_its_model_across_moduli() {
    let dir = tempfile::tempdir().unwrap();
    let base = study(&[
        (
            "model = ",
            "model = \"axisymmetric\"\nmaterial = \"neo_hookean\"",
        ),
        ("retardation_time", ""),
    ]);
    write(dir.path(), "base.toml", &base);
    write(
        dir.path(),
        "sweep.toml",
        "[study]\nname = \"ls\"\nkind = \"sweep\"\n\n[sweep]\nbase = \"base.toml\"\n\n[[sweep.parameters]]\npath = \"tissue.youngs_modulus\"\nvalues = [\"50 kPa\", \"70 kPa\"]\n",
    );
    ok(&cuffsim(
        &["run", "sweep.toml", "--out", "res", "--quiet", "--no-rerun"],
        dir.path(),
    ));
    let (header, rows) = read_csv(&dir.path().join("res/cases.csv"));
    assert_eq!(rows.len(), 2);
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("res/sweep.json")).unwrap())
            .unwrap();
    assert_eq!(
        manifest["large_strain"].as_array().unwrap().len(),
        1,
        "one model"
    );
    let mut worst: f64 = 0.0;
    for row in &rows {
        let id = &row[0];
        let single = run_case(dir.path(), id);
        let out = dir.path().join(&single);
        let summary: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert!(summary["large_strain"].is_object(), "a large-strain run");
        let (fh, flow) = flow_csv(&out);
        let ext = fh.iter().position(|h| h == "external_pa").unwrap();
        assert!(
            flow.iter()
                .all(|r| r[ext].parse::<f64>().unwrap().is_finite())
        );
        for figure in [
            "expelled_volume_ml",
            "emptied_volume_ml",
            "peak_velocity_cm_s",
        ] {
            for line in ["deep", "superficial"] {
                let name = format!("{line}.{figure}");
                let i = header.iter().position(|h| *h == name).unwrap();
                let got: f64 = row[i].parse().unwrap();
                let lines = summary["venous_return"].as_array().unwrap();
                let f = lines.iter().find(|l| l["name"] == line).unwrap();
                let want = f[figure].as_f64().unwrap();
                worst = worst.max((got - want).abs() / want.abs());
            }
        }
    }
    println!("sweep on the shared model against single runs: {worst:.2e} at most");
    // Measured 1.31e-6 with every NNLS step scanning all columns, 4.88e-6 since the steps
    // between scans choose among the last scan's largest: the two models are
    // separate fits (another range, other sampled elements, each within 1e-4 of its
    // training forces), so this is their difference, not the scaling's; held to 3x.
    assert!(worst < 1.5e-5, "{worst}");
}
