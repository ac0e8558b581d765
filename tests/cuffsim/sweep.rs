//! Sweeps through the binary: rows against single runs, threads and shards, merge, resume
//! after a kill, and bad sweep input.

use crate::common::{cuffsim, ok, read_csv, repo};
use std::path::Path;
use std::process::{Command, Stdio};

/// A temporary folder holding the paper study (shortened to one 6 s cycle unless `full`) and
/// a sweep over it.
fn sweep_dir_with(sweep_body: &str, full: bool) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let mut base =
        std::fs::read_to_string(repo().join("studies/paper-phantom-lumped.toml")).unwrap();
    if !full {
        base = base
            .replace("inflate = \"20 s\"", "inflate = \"3 s\"")
            .replace("hold = \"10 s\"", "hold = \"1 s\"")
            .replace("deflate = \"8 s\"", "deflate = \"2 s\"");
    }
    std::fs::write(dir.path().join("base.toml"), base).unwrap();
    let text = format!(
        "[study]\nname = \"t\"\nkind = \"sweep\"\n\n[sweep]\nbase = \"base.toml\"\n{sweep_body}"
    );
    std::fs::write(dir.path().join("sweep.toml"), text).unwrap();
    dir
}

fn sweep_dir(sweep_body: &str) -> tempfile::TempDir {
    sweep_dir_with(sweep_body, false)
}

const GRID: &str = r#"mode = "grid"
[[sweep.parameters]]
path = "bladders.initial_thickness"
values = ["2 mm", "3 mm", "4 mm"]
[[sweep.parameters]]
path = "bladders[2].wall_stiffness"
from = "1e6 Pa/m"
to = "3e6 Pa/m"
steps = 2
"#;

#[test]
fn grid_rows_equal_single_runs_whatever_the_threads_and_shards() {
    let dir = sweep_dir(GRID);
    let d = dir.path();
    ok(&cuffsim(
        &[
            "run",
            "sweep.toml",
            "--out",
            "one",
            "--threads",
            "1",
            "--quiet",
        ],
        d,
    ));
    ok(&cuffsim(
        &[
            "run",
            "sweep.toml",
            "--out",
            "two",
            "--threads",
            "2",
            "--quiet",
        ],
        d,
    ));
    let (header, rows) = read_csv(&d.join("one/cases.csv"));
    assert_eq!(rows.len(), 6, "3 x 2 grid");
    assert_eq!(
        std::fs::read(d.join("one/cases.csv")).unwrap(),
        std::fs::read(d.join("two/cases.csv")).unwrap(),
        "thread count changed the rows"
    );
    // The varied values in SI, first parameter slowest.
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let h0: Vec<f64> = rows
        .iter()
        .map(|r| r[col("bladders.initial_thickness")].parse().unwrap())
        .collect();
    assert_eq!(h0, [0.002, 0.002, 0.003, 0.003, 0.004, 0.004]);
    let ka: Vec<f64> = rows
        .iter()
        .map(|r| r[col("bladders[2].wall_stiffness")].parse().unwrap())
        .collect();
    assert_eq!(ka[..2], [1e6, 3e6]);
    // Every row equals a single run of its case file, bit for bit.
    rows_equal_single_runs(d, "one", &header, &rows);
    // The second bladder is stiffer in the even cases: its peak displacement is smaller.
    let y2 = col("b2_peak_y_m");
    let y1 = col("b1_peak_y_m");
    let (a, b): (f64, f64) = (rows[1][y2].parse().unwrap(), rows[1][y1].parse().unwrap());
    assert!(a < b);
    // Three shards merged equal the unsharded folder.
    for i in 0..3 {
        ok(&cuffsim(
            &[
                "run",
                "sweep.toml",
                "--out",
                &format!("shard{i}"),
                "--shard",
                &format!("{i}/3"),
                "--quiet",
            ],
            d,
        ));
        let (_, part) = read_csv(&d.join(format!("shard{i}/cases.csv")));
        assert_eq!(part.len(), 2);
    }
    ok(&cuffsim(
        &["merge", "shard0", "shard1", "shard2", "--out", "merged"],
        d,
    ));
    assert_eq!(
        std::fs::read(d.join("one/cases.csv")).unwrap(),
        std::fs::read(d.join("merged/cases.csv")).unwrap()
    );
    assert!(
        d.join("merged/plots/peak_pc_mmhg-vs-bladders_initial_thickness.svg")
            .exists()
    );
    assert!(
        d.join("merged/plots/peak_pc_mmhg-vs-bladders_initial_thickness.png")
            .exists()
    );
    // A parameter is plotted in the unit its values are written in: the thickness in mm on
    // its axis and its lines' legends (2, 3, 4 mm, not 2e-3 m), the range in Pa/m.
    let plots = d.join("one/plots");
    let svg = |name: &str| std::fs::read_to_string(plots.join(name)).unwrap();
    let thickness = svg("peak_pc_mmhg-vs-bladders_initial_thickness.svg");
    assert!(thickness.contains("bladders.initial_thickness (mm)"));
    assert!(!thickness.contains("e-3"), "a thickness tick in metres");
    let stiffness = svg("peak_pc_mmhg-vs-bladders_2__wall_stiffness.svg");
    assert!(stiffness.contains("bladders[2].wall_stiffness (Pa/m)"));
    assert!(stiffness.contains("bladders.initial_thickness = 3 mm"));
    // Merging shards of another sweep is refused.
    let other = sweep_dir(&GRID.replace("4 mm", "5 mm"));
    ok(&cuffsim(
        &[
            "run",
            "sweep.toml",
            "--out",
            "s",
            "--shard",
            "0/3",
            "--quiet",
        ],
        other.path(),
    ));
    let shard = other.path().join("s");
    let out = cuffsim(
        &["merge", "shard1", shard.to_str().unwrap(), "--out", "bad"],
        d,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("different studies"));
    assert!(!d.join("bad").exists());
}

/// 400 cases of the full 38 s cycle: long enough on one thread to be stopped mid-study.
fn long_sweep() -> tempfile::TempDir {
    sweep_dir_with(
        r#"mode = "latin_hypercube"
samples = 400
seed = 3
[[sweep.parameters]]
path = "schedule.mass_flow"
from = "2 mg/s"
to = "9 mg/s"
"#,
        true,
    )
}

/// Start the sweep of `dir` on one thread into `res`, standard error to `stderr`.
fn spawn_sweep(dir: &Path, stderr: Stdio) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_cuffsim"))
        .args([
            "run",
            "sweep.toml",
            "--out",
            "res",
            "--threads",
            "1",
            "--quiet",
        ])
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

/// Finished case records (`<id>.json`) in a cases folder.
fn records(cases: &Path) -> usize {
    std::fs::read_dir(cases)
        .map(|r| {
            r.filter(|e| {
                e.as_ref()
                    .unwrap()
                    .path()
                    .extension()
                    .is_some_and(|x| x == "json")
            })
            .count()
        })
        .unwrap_or(0)
}

/// Wait (at most a minute) until `n` case records exist.
fn wait_for_records(cases: &Path, n: usize) {
    let t0 = std::time::Instant::now();
    while records(cases) < n && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

#[test]
fn resume_after_a_kill_runs_every_case_exactly_once() {
    let dir = long_sweep();
    let d = dir.path();
    let mut child = spawn_sweep(d, Stdio::null());
    let cases = d.join("res.partial/cases");
    wait_for_records(&cases, 5);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !d.join("res").exists(),
        "an interrupted run must not look finished"
    );
    let before = std::fs::read_dir(&cases).unwrap().count();
    assert!(before > 0);
    let out = cuffsim(&["run", "sweep.toml", "--out", "res", "--resume"], d);
    ok(&out);
    let said = String::from_utf8_lossy(&out.stdout);
    let (_, rows) = read_csv(&d.join("res/cases.csv"));
    assert_eq!(rows.len(), 400);
    let ids: Vec<usize> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert_eq!(
        ids,
        (1..=400).collect::<Vec<_>>(),
        "every case exactly once, in order"
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("res/sweep.json")).unwrap()).unwrap();
    let run_now = manifest["cases_run"].as_u64().unwrap();
    assert!(
        run_now < 400,
        "the resumed run skipped the finished cases: {said}"
    );
    // No corrupted row: the resumed folder equals a clean run.
    ok(&cuffsim(
        &["run", "sweep.toml", "--out", "clean", "--quiet"],
        d,
    ));
    assert_eq!(
        std::fs::read(d.join("res/cases.csv")).unwrap(),
        std::fs::read(d.join("clean/cases.csv")).unwrap()
    );
}

/// A rejected sweep: exit 2, the message names the sweep file and the key, no output.
fn rejected(body: &str, words: &[&str]) {
    let dir = sweep_dir(body);
    let out = cuffsim(&["run", "sweep.toml", "--out", "res"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("sweep.toml:"), "{err}");
    for w in words {
        assert!(err.contains(w), "`{w}` missing in: {err}");
    }
    assert!(!dir.path().join("res").exists() && !dir.path().join("res.partial").exists());
}

#[test]
fn bad_sweep_input_is_rejected_before_any_case_runs() {
    rejected(
        "[[sweep.parameters]]\npath = \"bladders.h0\"\nvalues = [\"3 mm\"]\n",
        &["sweep.parameters[1].path", "`bladders.h0` is not a key"],
    );
    rejected(
        "[[sweep.parameters]]\npath = \"bladders.initial_thickness\"\nvalues = []\n",
        &["bladders.initial_thickness", "empty"],
    );
    rejected(
        "[[sweep.parameters]]\npath = \"bladders.initial_thickness\"\nfrom = \"3 mm\"\nto = \"3 mm\"\nsteps = 3\n",
        &["bladders.initial_thickness", "empty range"],
    );
    // A non-physical value in the range: the case, the path and the resolver's reason.
    rejected(
        "[[sweep.parameters]]\npath = \"bladders.initial_thickness\"\nfrom = \"-1 mm\"\nto = \"3 mm\"\nsteps = 3\n",
        &[
            "sweep.parameters[1]",
            "bladders.initial_thickness = ",
            "> 0 m",
        ],
    );
    rejected(
        "[[sweep.parameters]]\npath = \"bladders[7].wall_stiffness\"\nvalues = [\"1e6 Pa/m\"]\n",
        &["6 bladders"],
    );
    // A choice is words; words and numbers do not mix.
    rejected(
        "[[sweep.parameters]]\npath = \"bladders.shell_reading\"\nvalues = [\"series\", \"3 mm\"]\n",
        &["sweep.parameters[1].values", "not both"],
    );
    // A word the key does not take: the resolver's reason, for the case.
    rejected(
        "[[sweep.parameters]]\npath = \"bladders.shell_reading\"\nvalues = [\"series\", \"tight\"]\n",
        &["sweep.parameters[1]", "shell_reading"],
    );
    // Per-bladder lists are named by labels, one word each; labels name only lists.
    let lists = "[[sweep.parameters]]\npath = \"bladders.initial_thickness\"\nvalues = [[\"2 mm\", \"2 mm\", \"2 mm\", \"2 mm\", \"2 mm\", \"2 mm\"], [\"4 mm\", \"4 mm\", \"4 mm\", \"4 mm\", \"4 mm\", \"4 mm\"]]\n";
    rejected(lists, &["sweep.parameters[1].values", "need `labels`"]);
    rejected(
        &format!("{lists}labels = [\"thin\"]\n"),
        &["sweep.parameters[1].labels", "expected 2 words"],
    );
    rejected(
        "[[sweep.parameters]]\npath = \"bladders.initial_thickness\"\nvalues = [\"2 mm\", \"3 mm\"]\nlabels = [\"a\", \"b\"]\n",
        &["sweep.parameters[1].labels", "not lists"],
    );
    // A plotted figure the cases do not have; a fixed override the study refuses.
    rejected(
        &format!("plot = [\"peak_pc\"]\n{GRID}"),
        &["sweep.plot", "`peak_pc` is not a figure", "peak_pc_mmhg"],
    );
    rejected(
        &format!("set = {{ \"bladders.initial_thickness\" = \"-1 mm\" }}\n{GRID}"),
        &["sweep.set", "> 0 m", "bladders.initial_thickness"],
    );
}

/// List values with labels and fixed overrides: each case's study has the list at its key and
/// the overrides, cases.csv writes the label, and the plots get one line per label.
#[test]
fn list_values_are_labelled_choices_and_set_fixes_keys_in_every_case() {
    let body = r#"set = { "schedule.hold" = "2 s" }
[[sweep.parameters]]
path = "bladders.initial_thickness"
values = [["2 mm", "2 mm", "2 mm", "2 mm", "2 mm", "2 mm"], ["4 mm", "3.5 mm", "3 mm", "2.5 mm", "2 mm", "1.5 mm"]]
labels = ["even", "tapered"]
[[sweep.parameters]]
path = "bladders.wall_stiffness"
values = ["1e6 Pa/m", "2e6 Pa/m"]
"#;
    let dir = sweep_dir(body);
    ok(&cuffsim(
        &["run", "sweep.toml", "--out", "res", "--quiet", "--no-rerun"],
        dir.path(),
    ));
    let (header, rows) = read_csv(&dir.path().join("res/cases.csv"));
    let col = |n: &str| header.iter().position(|h| h == n).unwrap();
    let labels: Vec<&str> = rows
        .iter()
        .map(|r| r[col("bladders.initial_thickness")].as_str())
        .collect();
    assert_eq!(labels, ["even", "even", "tapered", "tapered"]);
    let case3 = std::fs::read_to_string(dir.path().join("res/cases/3.toml")).unwrap();
    let doc: toml::Table = case3.parse().unwrap();
    let h0: Vec<&str> = doc["bladders"]["initial_thickness"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(h0, ["4 mm", "3.5 mm", "3 mm", "2.5 mm", "2 mm", "1.5 mm"]);
    assert_eq!(
        doc["schedule"]["hold"].as_str(),
        Some("2 s"),
        "the override"
    );
    // The tapered case's first bladder is thicker: a different design, not a relabelled one.
    assert_ne!(rows[0][col("b1_peak_p_pa")], rows[2][col("b1_peak_p_pa")]);
    assert_eq!(
        rows[0][col("b5_peak_p_pa")],
        rows[2][col("b5_peak_p_pa")],
        "bladder 5: 2 mm in both"
    );
    let svg = std::fs::read_to_string(
        dir.path()
            .join("res/plots/peak_pc_mmhg-vs-bladders_wall_stiffness.svg"),
    )
    .unwrap();
    assert!(
        svg.contains("even") && svg.contains("tapered"),
        "one line per label"
    );
}

#[test]
fn ctrl_c_keeps_the_finished_cases_and_says_how_to_finish() {
    let dir = long_sweep();
    let d = dir.path();
    let child = spawn_sweep(d, Stdio::piped());
    let cases = d.join("res.partial/cases");
    wait_for_records(&cases, 3);
    // SIGINT, as Ctrl-C sends it.
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("--resume"), "{err}");
    // The finished cases are listed in a complete cases.csv of the partial folder.
    let (_, rows) = read_csv(&d.join("res.partial/cases.csv"));
    assert!(!rows.is_empty() && rows.len() < 400);
    let n_json = records(&cases);
    assert_eq!(rows.len(), n_json);
}

#[test]
fn a_failing_design_is_recorded_and_the_sweep_goes_on() {
    // Case 2 cannot finish in 3 steps: its row carries the reason, case 1 its results.
    let dir = sweep_dir(
        "mode = \"list\"\n[[sweep.parameters]]\npath = \"solver.max_steps\"\nvalues = [1000000, 3]\n",
    );
    let out = cuffsim(&["run", "sweep.toml", "--out", "res"], dir.path());
    ok(&out);
    assert!(String::from_utf8_lossy(&out.stderr).contains("1 of 2 cases failed"));
    let (header, rows) = read_csv(&dir.path().join("res/cases.csv"));
    let err = header.iter().position(|h| h == "error").unwrap();
    let peak = header.iter().position(|h| h == "b1_peak_p_pa").unwrap();
    assert!(rows[0][err].is_empty() && rows[0][peak].parse::<f64>().unwrap() > 1e3);
    assert!(rows[1][err].contains("steps"), "{:?}", rows[1]);
    assert!(rows[1][peak].is_empty());
}

/// Every row of the sweep in `d/<sweep_out>` equals a single run of its `cases/<id>.toml`, bit
/// for bit, in every bladder figure the row has.
fn rows_equal_single_runs(d: &Path, sweep_out: &str, header: &[String], rows: &[Vec<String>]) {
    for row in rows {
        let id = &row[0];
        let out = cuffsim(
            &[
                "run",
                &format!("{sweep_out}/cases/{id}.toml"),
                "--out",
                &format!("single-{id}"),
                "--quiet",
                "--no-rerun",
            ],
            d,
        );
        ok(&out);
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join(format!("single-{id}/summary.json"))).unwrap(),
        )
        .unwrap();
        let mut compared = 0;
        // The bladder figures: the columns b<k>_<figure>.
        for (i, name) in header.iter().enumerate() {
            let Some((b, figure)) = name.split_once('_') else {
                continue;
            };
            let Some(Ok(k)) = b.strip_prefix('b').map(str::parse::<usize>) else {
                continue;
            };
            let want = summary["bladders"][k - 1][figure].as_f64().unwrap();
            let got: f64 = row[i].parse().unwrap();
            assert!(
                got.to_bits() == want.to_bits(),
                "case {id} {name}: {got} vs {want}"
            );
            compared += 1;
        }
        assert!(compared >= 6 * 8);
    }
}

/// FE sweeps share a factorisation between cases only when the
/// unit problem is the same, so every row equals a single run of its case file, on a
/// homogeneous phantom (one shared factorisation over E) and on the three-layer Gmsh mesh
/// (whose regions all give their own E: a new base E changes nothing but the key used to
/// hide it); and the case files name the mesh and surface files so that they run from where
/// they are written (a base in studies/ names ../meshes/...).
#[test]
fn fe_sweep_rows_equal_single_runs_and_case_files_run_where_they_are_written() {
    let short = [
        ("inflate = \"20 s\"", "inflate = \"2 s\""),
        ("hold = \"10 s\"", "hold = \"1 s\""),
        ("deflate = \"8 s\"", "deflate = \"1 s\""),
        ("output_interval = \"10 ms\"", "output_interval = \"0.1 s\""),
        ("mesh = \"default\"", "mesh = \"coarse\""),
    ];
    for (base, mesh, values) in [
        ("paper-phantom.toml", None, "[\"50 kPa\", \"100 kPa\"]"),
        (
            "three-layer-limb.toml",
            Some("three-layer-limb.msh"),
            "[\"50 kPa\", \"100 kPa\"]",
        ),
        ("leg-scan.toml", Some("calf-leg.stl"), "[\"30 kPa\"]"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir_all(d.join("studies")).unwrap();
        std::fs::create_dir_all(d.join("meshes")).unwrap();
        if let Some(m) = mesh {
            std::fs::copy(repo().join("meshes").join(m), d.join("meshes").join(m)).unwrap();
        }
        let mut text = std::fs::read_to_string(repo().join("studies").join(base)).unwrap();
        for (from, to) in short {
            text = text.replace(from, to);
        }
        std::fs::write(d.join("studies").join(base), text).unwrap();
        std::fs::write(
            d.join("sweep.toml"),
            format!(
                "[study]\nname = \"fe\"\nkind = \"sweep\"\n\n[sweep]\nbase = \"studies/{base}\"\n\
                 [[sweep.parameters]]\npath = \"tissue.youngs_modulus\"\nvalues = {values}\n"
            ),
        )
        .unwrap();
        ok(&cuffsim(
            &[
                "run",
                "sweep.toml",
                "--out",
                "out/deeper/sw",
                "--quiet",
                "--no-rerun",
            ],
            d,
        ));
        let (header, rows) = read_csv(&d.join("out/deeper/sw/cases.csv"));
        assert_eq!(rows.len(), values.matches(',').count() + 1, "{base}");
        rows_equal_single_runs(d, "out/deeper/sw", &header, &rows);
        // One factorisation over E on the homogeneous phantom; on the three-layer mesh each E
        // is a new unit problem (its regions give their own moduli).
        let manifest: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join("out/deeper/sw/sweep.json")).unwrap(),
        )
        .unwrap();
        let expected = if mesh.is_none() { 1 } else { rows.len() };
        assert_eq!(manifest["factorisations"], expected, "{base}");
        if rows.len() == 2 {
            // The cases differ where E matters (on the three-layer mesh only the regions
            // without a modulus of their own would take it: none there).
            let col = header.iter().position(|h| h == "b3_peak_y_m").unwrap();
            let (y1, y2): (f64, f64) =
                (rows[0][col].parse().unwrap(), rows[1][col].parse().unwrap());
            println!("{base}: peak y of bladder 3 at the two moduli {y1:e} / {y2:e} m");
            if mesh.is_none() {
                assert!(y2 < y1, "a stiffer phantom moves less");
            } else {
                assert_eq!(y1, y2, "explicit regions: the base E changes nothing");
            }
        }
    }
}

/// A sweep of a refill-timed study times each case by its own probe, as `cuffsim run` does:
/// every case's volume an hour (which its period sets) and its bladders' figures equal a
/// single run of its case file, bit for bit, for the plethysmograph and the cuff's sensor
/// (the foot pump with a 40 s probe rest, two cycles; `refill_timed` the swept choice). Before
/// the sweep timed its cases, a case ran the probe's fixed 43 s cycle (1 293 mL an hour at
/// 130 mmHg against the timed 1 498 mL).
#[test]
fn a_refill_timed_sweep_times_every_case_as_a_single_run_does() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let network = repo().join("studies/networks/foot.toml");
    let base = std::fs::read_to_string(repo().join("studies/foot-pump.toml"))
        .unwrap()
        .replace(
            "deflate = \"17 s\"",
            "deflate = \"40 s\"\nrefill_timed = \"volume\"",
        )
        .replace("cycles = 10", "cycles = 2")
        .replace(
            "file = \"networks/foot.toml\"",
            &format!("file = \"{}\"", network.display()),
        );
    std::fs::write(d.join("base.toml"), base).unwrap();
    let sweep = "[study]\nname = \"timed\"\nkind = \"sweep\"\n\n[sweep]\nbase = \"base.toml\"\n\
                 mode = \"grid\"\n[[sweep.parameters]]\npath = \"schedule.refill_timed\"\n\
                 values = [\"volume\", \"pressure\"]\n";
    std::fs::write(d.join("sweep.toml"), sweep).unwrap();
    ok(&cuffsim(
        &["run", "sweep.toml", "--out", "sw", "--quiet", "--no-rerun"],
        d,
    ));
    let (header, rows) = read_csv(&d.join("sw/cases.csv"));
    let column = header
        .iter()
        .position(|h| h == "clinical.expelled_per_hour_ml")
        .unwrap();
    let mut per_hour = Vec::new();
    for row in &rows {
        let id = &row[0];
        let single = format!("single-{id}");
        let case = format!("sw/cases/{id}.toml");
        ok(&cuffsim(
            &["run", &case, "--out", &single, "--quiet", "--no-rerun"],
            d,
        ));
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join(&single).join("summary.json")).unwrap(),
        )
        .unwrap();
        let want = summary["venous_clinical"]["expelled_per_hour_ml"]
            .as_f64()
            .unwrap();
        let got: f64 = row[column].parse().unwrap();
        assert_eq!(got.to_bits(), want.to_bits(), "case {id}: {got} vs {want}");
        per_hour.push(got);
        for (i, name) in header.iter().enumerate() {
            if let Some(figure) = name.strip_prefix("b1_") {
                let want = summary["bladders"][0][figure].as_f64().unwrap();
                let got: f64 = row[i].parse().unwrap();
                assert_eq!(got.to_bits(), want.to_bits(), "case {id} {name}");
            }
        }
    }
    // Each case timed: the fixed 43 s cycle's 1 293 mL an hour is 13-14 % below either.
    assert!(per_hour.iter().all(|&v| v > 1.1 * 1293.0), "{per_hour:?}");
}
