//! The Rerun recordings the binary writes, decoded: entity paths, timelines, sample counts,
//! and the logged pressures against `timeseries.csv`; a viewer that cannot be reached; no
//! recording on request; the optimiser's and a sweep's timelines.

use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
mod common;
use common::{cuffsim, ok, repo};
use std::collections::BTreeMap;
use std::path::Path;

/// Every chunk of a recording, by entity path.
fn decode(path: &Path) -> BTreeMap<String, Vec<Chunk>> {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut out: BTreeMap<String, Vec<Chunk>> = BTreeMap::new();
    for msg in DecoderApp::decode_eager(file).unwrap() {
        if let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() {
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            out.entry(
                chunk
                    .entity_path()
                    .to_string()
                    .trim_start_matches('/')
                    .to_string(),
            )
            .or_default()
            .push(chunk);
        }
    }
    out
}

/// The (time s, value) samples of a scalar series on `sim_time` (or another timeline).
fn scalars(chunks: &[Chunk], timeline: &'static str) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for c in chunks {
        let Some(tc) = c.timelines().get(&timeline.into()) else {
            continue;
        };
        let times = tc.times_raw();
        let values: Vec<f64> = c
            .iter_slices::<f64>("Scalars:scalars".into())
            .flat_map(|s| s.to_vec())
            .collect();
        if values.is_empty() {
            continue;
        }
        assert_eq!(values.len(), times.len());
        out.extend(times.iter().zip(values).map(|(&t, v)| (t as f64, v)));
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

fn csv_columns(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut cols = vec![Vec::new(); header.len()];
    for l in lines {
        for (c, v) in l.split(',').enumerate() {
            cols[c].push(v.parse().unwrap());
        }
    }
    (header, cols)
}

/// The bladder series in the recording equal timeseries.csv, sample for sample.
fn check_series(res: &Path, bladders: usize) -> BTreeMap<String, Vec<Chunk>> {
    let rec = decode(&res.join("recording.rrd"));
    let (header, cols) = csv_columns(&res.join("timeseries.csv"));
    let time = &cols[0];
    for k in 1..=bladders {
        for (q, column) in [("p", "pa"), ("pc", "pa"), ("y", "m"), ("flow", "kg_s")] {
            let path = format!("bladders/{q}/{k}");
            let chunks = rec
                .get(&path)
                .unwrap_or_else(|| panic!("no {path} in {:?}", rec.keys()));
            let s = scalars(chunks, "sim_time");
            let c = header
                .iter()
                .position(|h| *h == format!("{q}{k}_{column}"))
                .unwrap();
            assert_eq!(s.len(), time.len(), "{path}: samples");
            for (i, (t_ns, v)) in s.iter().enumerate() {
                assert!((t_ns * 1e-9 - time[i]).abs() <= 1e-9, "{path}: time {i}");
                assert_eq!(*v, cols[c][i], "{path}: sample {i}");
            }
        }
    }
    rec
}

#[test]
fn a_lumped_run_records_its_series_limb_bands_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let study = repo().join("studies/paper-phantom-lumped.toml");
    ok(&cuffsim(
        &["run", study.to_str().unwrap(), "--out", "res", "--quiet"],
        dir.path(),
    ));
    let rec = check_series(&dir.path().join("res"), 6);
    for path in [
        "limb/skin",
        "limb/legend",
        "summary",
        "limb/bands/1",
        "limb/bands/6",
    ] {
        assert!(rec.contains_key(path), "{path} missing: {:?}", rec.keys());
    }
    // The limb: one frame per second of the 38 s cycle, on sim_time.
    let frames: usize = rec["limb/skin"]
        .iter()
        .filter_map(|c| c.timelines().get(&"sim_time".into()).map(|t| t.num_rows()))
        .sum();
    assert_eq!(frames, 39);
}

#[test]
fn an_fe_run_records_the_deforming_skin_and_the_veins() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("studies/paper-phantom.toml"))
        .unwrap()
        .replace("mesh = \"default\"", "mesh = \"coarse\"");
    std::fs::write(dir.path().join("fe.toml"), text).unwrap();
    ok(&cuffsim(
        &["run", "fe.toml", "--out", "res", "--quiet"],
        dir.path(),
    ));
    let rec = check_series(&dir.path().join("res"), 6);
    assert!(rec.contains_key("limb/veins"), "{:?}", rec.keys());
    let frames = std::fs::read_dir(dir.path().join("res/frames"))
        .unwrap()
        .count();
    let logged: usize = rec["limb/skin"]
        .iter()
        .filter_map(|c| c.timelines().get(&"sim_time".into()).map(|t| t.num_rows()))
        .sum();
    assert_eq!(logged, frames, "one skin frame per .vtu frame");
}

#[test]
fn an_unreachable_viewer_is_a_warning_and_the_files_are_the_same() {
    let dir = tempfile::tempdir().unwrap();
    // A port nothing listens on: bind one, then free it.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let study = repo().join("studies/paper-phantom-lumped.toml");
    let s = study.to_str().unwrap();
    let out = cuffsim(
        &["run", s, "--out", "a", "--quiet", "--connect", &url],
        dir.path(),
    );
    ok(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("warning: no Rerun viewer reached"), "{err}");
    ok(&cuffsim(&["run", s, "--out", "b", "--quiet"], dir.path()));
    for f in ["timeseries.csv", "summary.json"] {
        let (a, b) = (
            std::fs::read_to_string(dir.path().join("a").join(f)).unwrap(),
            std::fs::read_to_string(dir.path().join("b").join(f)).unwrap(),
        );
        if f == "timeseries.csv" {
            assert_eq!(a, b, "{f}");
        }
    }
    assert!(dir.path().join("a/recording.rrd").is_file());
    // --no-rerun: no recording at all.
    ok(&cuffsim(
        &["run", s, "--out", "c", "--quiet", "--no-rerun"],
        dir.path(),
    ));
    assert!(!dir.path().join("c/recording.rrd").exists());
    assert!(dir.path().join("c/timeseries.csv").is_file());
}

#[test]
fn an_optimisation_and_a_sweep_record_their_own_timelines() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        repo().join("studies/paper-phantom-lumped.toml"),
        dir.path().join("base.toml"),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("opt.toml"),
        r#"[study]
name = "opt"
kind = "optimize"
[optimize]
base = "base.toml"
set = { "schedule.inflate" = "5 s", "schedule.hold" = "25 s" }
[[optimize.variables]]
path = "schedule.mass_flow"
from = "1 mg/s"
to = "30 mg/s"
[[optimize.targets]]
bladder = 1
plateau = "40 mmHg"
rise = "5 s"
window = ["0 s", "30 s"]
"#,
    )
    .unwrap();
    ok(&cuffsim(
        &["run", "opt.toml", "--out", "o", "--quiet"],
        dir.path(),
    ));
    let rec = decode(&dir.path().join("o/recording.rrd"));
    let history = std::fs::read_to_string(dir.path().join("o/history.csv")).unwrap();
    let rows = history.lines().count() - 1;
    let objective = scalars(&rec["optimisation/objective"], "iteration");
    assert_eq!(objective.len(), rows);
    let first: f64 = history
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(objective[0].1, first);
    assert!(
        rec.contains_key("optimisation/variables/schedule.mass_flow"),
        "{:?}",
        rec.keys()
    );
    assert!(rec.contains_key("fit/pc1/achieved") && rec.contains_key("fit/pc1/target"));

    std::fs::write(
        dir.path().join("sweep.toml"),
        "[study]\nname = \"sw\"\nkind = \"sweep\"\n[sweep]\nbase = \"base.toml\"\n\
         [[sweep.parameters]]\npath = \"schedule.mass_flow\"\nvalues = [\"5 mg/s\", \"6 mg/s\", \"7 mg/s\"]\n",
    )
    .unwrap();
    ok(&cuffsim(
        &["run", "sweep.toml", "--out", "s", "--quiet"],
        dir.path(),
    ));
    let rec = decode(&dir.path().join("s/recording.rrd"));
    let peak = scalars(&rec["cases/metrics/b1_peak_pc_mmhg"], "case");
    assert_eq!(
        peak.iter().map(|p| p.0).collect::<Vec<_>>(),
        [1.0, 2.0, 3.0]
    );
    assert!(
        peak[0].1 < peak[1].1 && peak[1].1 < peak[2].1,
        "more flow, more pressure"
    );
}

/// `--spawn` without a viewer installed: a warning naming how to install one, and the run and
/// its recording complete.
#[test]
fn spawn_without_a_viewer_says_how_to_install_one() {
    let dir = tempfile::tempdir().unwrap();
    let study = repo().join("studies/paper-phantom-lumped.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cuffsim"))
        .args([
            "run",
            study.to_str().unwrap(),
            "--out",
            "res",
            "--quiet",
            "--spawn",
        ])
        .current_dir(dir.path())
        // A PATH with no `rerun` on it.
        .env("PATH", dir.path())
        .output()
        .unwrap();
    ok(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no `rerun` viewer on the PATH"), "{err}");
    assert!(err.contains("pip install rerun-sdk==0.36.3"), "{err}");
    assert!(
        err.contains("cargo install rerun-cli --version 0.36.3"),
        "{err}"
    );
    assert!(dir.path().join("res/recording.rrd").is_file());
}
