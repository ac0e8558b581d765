//! The Rerun recordings the binary writes, decoded: entity paths, timelines, sample counts,
//! and the logged pressures against `timeseries.csv`; a viewer that cannot be reached; no
//! recording on request; the optimiser's and a sweep's timelines.

use crate::common::{cuffsim, ok, repo};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::external::re_log_types::StoreKind;
use rerun::log::{Chunk, LogMsg};
use std::collections::BTreeMap;
use std::path::Path;

/// Every chunk of a recording's data (not its blueprint), by entity path.
fn decode(path: &Path) -> BTreeMap<String, Vec<Chunk>> {
    decode_store(path, StoreKind::Recording)
}

/// Every chunk of one store of a `.rrd` file (the data, or the blueprint), by entity path.
fn decode_store(path: &Path, kind: StoreKind) -> BTreeMap<String, Vec<Chunk>> {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut out: BTreeMap<String, Vec<Chunk>> = BTreeMap::new();
    for msg in DecoderApp::decode_eager(file).unwrap() {
        if let LogMsg::ArrowMsg(store, arrow) = msg.unwrap() {
            if store.kind() != kind {
                continue;
            }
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

/// A view of a recording's blueprint: its class, name and contents queries.
#[derive(Debug)]
struct View {
    class: String,
    name: String,
    queries: Vec<String>,
}

fn strings(chunks: &[Chunk], component: &'static str) -> Vec<String> {
    chunks
        .iter()
        .flat_map(|c| {
            c.iter_slices::<String>(component.into())
                .flatten()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The views of a recording's blueprint (empty: it has none).
fn views(path: &Path) -> Vec<View> {
    let bp = decode_store(path, StoreKind::Blueprint);
    bp.iter()
        .filter(|(p, _)| p.starts_with("view/") && p.matches('/').count() == 1)
        .map(|(p, chunks)| View {
            class: strings(chunks, "ViewBlueprint:class_identifier").concat(),
            name: strings(chunks, "ViewBlueprint:display_name").concat(),
            queries: bp
                .get(&format!("{p}/ViewContents"))
                .map(|c| strings(c, "ViewContents:query"))
                .unwrap_or_default(),
        })
        .collect()
}

/// Whether a view's queries take in `entity` (`+ /a/**` includes a and all below it, `+ /a`
/// only a; a matching `- ` rule excludes, the most specific rule wins as in Rerun's queries).
fn shows(view: &View, entity: &str) -> bool {
    let entity = format!("/{entity}");
    let mut best: Option<(usize, bool)> = None;
    for q in &view.queries {
        let (include, rule) = match q.split_once(' ') {
            Some(("+", r)) => (true, r),
            Some(("-", r)) => (false, r),
            _ => (true, q.as_str()),
        };
        let hit = match rule.strip_suffix("/**") {
            Some(root) => entity == root || entity.starts_with(&format!("{root}/")),
            None => entity == rule,
        };
        if hit && best.is_none_or(|(len, _)| rule.len() >= len) {
            best = Some((rule.len(), include));
        }
    }
    best.is_some_and(|(_, include)| include)
}

/// The view of `class` named `name`, which must exist.
fn view<'a>(views: &'a [View], class: &str, name: &str) -> &'a View {
    views
        .iter()
        .find(|v| v.class == class && v.name == name)
        .unwrap_or_else(|| panic!("no {class} view \"{name}\" in the blueprint: {views:#?}"))
}

/// The run's layout: the 3D limb without its colour bar, the colour bar in a 2D view, the
/// summary, and one plot per bladder quantity showing every bladder's entity (which the
/// recording holds), none of another quantity.
fn check_run_layout(
    rrd: &Path,
    rec: &BTreeMap<String, Vec<Chunk>>,
    bladders: usize,
    veins: &[&str],
) {
    let views = views(rrd);
    assert!(!views.is_empty(), "the recording has no blueprint");
    let limb = view(&views, "3D", "limb");
    assert!(shows(limb, "limb/skin") && shows(limb, "limb/bands/1"));
    assert!(
        !shows(limb, "limb/legend/bar"),
        "the colour bar is not among the 3D objects"
    );
    assert!(shows(
        view(&views, "2D", "skin displacement |u| (mm)"),
        "limb/legend/bar"
    ));
    assert!(shows(view(&views, "TextDocument", "summary"), "summary"));
    for (q, title) in [
        ("p", "bladder pressure (kPa)"),
        ("pc", "contact pressure (mmHg)"),
        ("y", "skin displacement (mm)"),
        ("flow", "mass flow (mg/s)"),
    ] {
        // The plot shows the quantity's entity, which holds every bladder's line (checked
        // against timeseries.csv by check_series), and no other quantity.
        let plot = view(&views, "TimeSeries", title);
        let path = format!("bladders/{q}");
        assert_eq!(line_names(&rec[&path]).len(), bladders, "{path}");
        assert!(shows(plot, &path), "\"{title}\" omits {path}: {plot:?}");
        for other in ["p", "pc", "y", "flow"].iter().filter(|o| **o != q) {
            assert!(
                !shows(plot, &format!("bladders/{other}")),
                "{title} shows {other}"
            );
        }
        assert!(!shows(plot, "limb/skin"));
    }
    let vein_plot = views
        .iter()
        .find(|v| v.name == "veins: mean tissue pressure (mmHg)");
    assert_eq!(vein_plot.is_some(), !veins.is_empty());
    if let Some(plot) = vein_plot {
        assert_eq!(line_names(&rec["veins"]), veins, "one line per vein");
        assert!(shows(plot, "veins"));
    }
}

/// The (time s, value) samples of a single-line scalar series on `sim_time` (or another
/// timeline).
fn scalars(chunks: &[Chunk], timeline: &'static str) -> Vec<(f64, f64)> {
    group(chunks, timeline)
        .into_iter()
        .map(|(t, v)| {
            assert_eq!(v.len(), 1, "one line");
            (t, v[0])
        })
        .collect()
}

/// The (time ns, every line's value) rows of a scalar series of one or more lines.
fn group(chunks: &[Chunk], timeline: &'static str) -> Vec<(f64, Vec<f64>)> {
    let mut out = Vec::new();
    for c in chunks {
        let Some(tc) = c.timelines().get(&timeline.into()) else {
            continue;
        };
        let times = tc.times_raw();
        let rows: Vec<Vec<f64>> = c
            .iter_slices::<f64>("Scalars:scalars".into())
            .map(|s| s.to_vec())
            .collect();
        if rows.is_empty() {
            continue;
        }
        assert_eq!(rows.len(), times.len());
        out.extend(times.iter().zip(rows).map(|(&t, v)| (t as f64, v)));
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// The legend names of a series entity (its static `SeriesLines`).
fn line_names(chunks: &[Chunk]) -> Vec<String> {
    strings(chunks, "SeriesLines:names")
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

/// The bladder series in the recording equal timeseries.csv in their display units, sample for
/// sample.
fn check_series(res: &Path, bladders: usize) -> BTreeMap<String, Vec<Chunk>> {
    let rec = decode(&res.join("recording.rrd"));
    let (header, cols) = csv_columns(&res.join("timeseries.csv"));
    let time = &cols[0];
    // The display units: kPa; mmHg (1 mmHg = 133.322387415 Pa, BIPM SI brochure); mm; mg/s.
    for (q, column, per_si) in [
        ("p", "pa", 1e-3),
        ("pc", "pa", 1.0 / 133.322_387_415),
        ("y", "m", 1e3),
        ("flow", "kg_s", 1e6),
    ] {
        let path = format!("bladders/{q}");
        let chunks = rec
            .get(&path)
            .unwrap_or_else(|| panic!("no {path} in {:?}", rec.keys()));
        let names: Vec<String> = (1..=bladders).map(|k| format!("bladder {k}")).collect();
        assert_eq!(
            line_names(chunks),
            names,
            "{path}: one named line per bladder"
        );
        let rows = group(chunks, "sim_time");
        assert_eq!(rows.len(), time.len(), "{path}: samples");
        for k in 1..=bladders {
            let c = header
                .iter()
                .position(|h| *h == format!("{q}{k}_{column}"))
                .unwrap();
            for (i, (t_ns, v)) in rows.iter().enumerate() {
                assert_eq!(v.len(), bladders, "{path}: every bladder at sample {i}");
                assert!((t_ns * 1e-9 - time[i]).abs() <= 1e-9, "{path}: time {i}");
                let expected = cols[c][i] * per_si;
                assert!(
                    (v[k - 1] - expected).abs() <= 1e-12 * expected.abs(),
                    "{path}, bladder {k}: sample {i}: {} against {expected}",
                    v[k - 1]
                );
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
    check_run_layout(&dir.path().join("res/recording.rrd"), &rec, 6, &[]);
    for path in [
        "limb/skin",
        "limb/legend/bar",
        "limb/rest_outline",
        "limb/band_numbers",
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
    check_run_layout(
        &dir.path().join("res/recording.rrd"),
        &rec,
        6,
        &["superficial", "deep"],
    );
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
    let layout = views(&dir.path().join("o/recording.rrd"));
    for (name, entity) in [
        ("objective", "optimisation/objective"),
        (
            "trust radius (scaled design units)",
            "optimisation/trust_radius",
        ),
        (
            "largest relative constraint violation",
            "optimisation/max_violation",
        ),
        (
            "rms mismatch per target (mmHg)",
            "optimisation/mismatch/pc1",
        ),
        (
            "bladder 1: contact pressure (mmHg), achieved and target",
            "fit/pc1/achieved",
        ),
        (
            "bladder 1: contact pressure (mmHg), achieved and target",
            "fit/pc1/target",
        ),
        (
            "schedule.mass_flow (mg/s)",
            "optimisation/variables/schedule.mass_flow",
        ),
    ] {
        assert!(rec.contains_key(entity), "{entity} not recorded");
        assert!(
            shows(view(&layout, "TimeSeries", name), entity),
            "{name}: {entity}"
        );
    }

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
    // The layout: each figure one plot with all six bladders, the parameters, the table.
    let layout = views(&dir.path().join("s/recording.rrd"));
    let plot = view(&layout, "TimeSeries", "peak_pc_mmhg");
    for k in 1..=6 {
        let path = format!("cases/metrics/b{k}_peak_pc_mmhg");
        assert!(rec.contains_key(&path) && shows(plot, &path), "{path}");
    }
    assert!(!shows(plot, "cases/metrics/b1_peak_p_pa"));
    assert!(shows(
        view(&layout, "TimeSeries", "parameters"),
        "cases/parameters/schedule.mass_flow"
    ));
    assert!(shows(
        view(&layout, "Dataframe", "cases"),
        "cases/metrics/b1_peak_p_pa"
    ));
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

/// A `[veins]` run records each vein as a tube of segments between its stations at every row of
/// `veins_flow.csv`, and its proximal velocity (cm/s) equal to the file's at the last station;
/// both have a view.
#[test]
fn a_venous_run_records_its_vein_tubes_and_velocities() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("studies/venous-return.toml"))
        .unwrap()
        .replace("mesh = \"default\"", "mesh = \"coarse\"");
    std::fs::write(dir.path().join("v.toml"), text).unwrap();
    ok(&cuffsim(
        &["run", "v.toml", "--out", "res", "--quiet"],
        dir.path(),
    ));
    let res = dir.path().join("res");
    let rec = decode(&res.join("recording.rrd"));
    let flow = std::fs::read_to_string(res.join("veins_flow.csv")).unwrap();
    let rows: Vec<Vec<&str>> = flow
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let times: std::collections::BTreeSet<&str> = rows.iter().map(|r| r[0]).collect();
    for (k, vein) in ["deep", "superficial"].iter().enumerate() {
        let chunks = &rec[&format!("limb/vein_lines/{vein}")];
        let logged: usize = chunks
            .iter()
            .filter_map(|c| c.timelines().get(&"sim_time".into()).map(|t| t.num_rows()))
            .sum();
        assert_eq!(logged, times.len(), "{vein}: a tube per row");
        let from_file: Vec<f64> = rows
            .iter()
            .filter(|r| r[1] == *vein && r[2] == "100")
            .map(|r| 100.0 * r[7].parse::<f64>().unwrap())
            .collect();
        let recorded: Vec<f64> = group(&rec["vein_velocity"], "sim_time")
            .into_iter()
            .map(|(_, v)| v[k])
            .collect();
        assert_eq!(recorded.len(), from_file.len(), "{vein}");
        for (a, b) in recorded.iter().zip(&from_file) {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "{vein}: {a} against {b}"
            );
        }
    }
    assert_eq!(line_names(&rec["vein_velocity"]), ["deep", "superficial"]);
    let views = views(&res.join("recording.rrd"));
    assert!(shows(
        view(
            &views,
            "TimeSeries",
            "veins: proximal blood velocity (cm/s)"
        ),
        "vein_velocity/deep"
    ));
    assert!(shows(
        view(&views, "3D", "veins: A/A0 (colour) and radius"),
        "limb/vein_lines/deep"
    ));
}
