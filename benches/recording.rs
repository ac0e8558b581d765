//! What the Rerun recording costs: each bundled study run end to end with and without
//! `recording.rrd`, interleaved, and the difference of the medians against the run without it,
//! after the tissue's reduction (which the run times itself); also the recording's own time in
//! the run (opening and logging it, and waiting for its file after the others) and its size.
//! Targets: <= 25 % for the lumped study, <= 10 % for the FE phantom. The paper's
//! lumped study, and the FE phantom at the default and the fine preset (the fine one: the size
//! bound of a 38 s cycle at fine resolution).
//!
//! Run: `cargo bench --bench recording` (`-- lumped`, `-- default` or `-- fine` for one).

use cuffsim_study::{Recording, resolve_str, run_with};
use std::path::Path;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The run's wall time after the tissue's reduction (measured inside the run), s, and its report.
fn timed_run(
    study: &cuffsim_study::ResolvedStudy,
    out: &Path,
    recording: &Recording,
) -> (f64, cuffsim_study::RunReport) {
    let t = Instant::now();
    let report = run_with(study, out, recording).expect("the run");
    (t.elapsed().as_secs_f64() - report.reduction_s, report)
}

fn measure(label: &str, file: &str, replace: Option<(&str, &str)>, repeats: usize) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("studies")
        .join(file);
    let mut text = std::fs::read_to_string(&path).unwrap();
    if let Some((a, b)) = replace {
        text = text.replace(a, b);
    }
    let study = resolve_str(&path, &text).expect("a bundled study");
    let dir = tempfile::tempdir().unwrap();
    let (mut with, mut without, mut inside, mut reduction) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut size = 0;
    // Interleaved, so drifts of this shared machine fall on both alike.
    for i in 0..repeats {
        let out = dir.path().join(format!("on{i}"));
        let (wall, report) = timed_run(&study, &out, &Recording::default());
        with.push(wall);
        inside.push(report.recording_s);
        reduction.push(report.reduction_s);
        size = std::fs::metadata(out.join("recording.rrd")).unwrap().len();
        let (wall, _) = timed_run(
            &study,
            &dir.path().join(format!("off{i}")),
            &Recording::off(),
        );
        without.push(wall);
    }
    let (on, off) = (median(with), median(without));
    let added = on - off;
    println!(
        "{label}: the recording adds {:.2} ms = {:.1} % to the run after the tissue's reduction \
         ({:.1} ms without a recording; the reduction {:.2} s); its own time in the run {:.2} ms; \
         recording.rrd {:.2} MB (medians of {repeats}, interleaved)",
        added * 1e3,
        100.0 * added / off,
        off * 1e3,
        median(reduction),
        median(inside) * 1e3,
        size as f64 / 1e6
    );
}

fn main() {
    let which: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let all = which.is_empty();
    if all || which.iter().any(|w| w == "lumped") {
        measure(
            "paper-phantom-lumped",
            "paper-phantom-lumped.toml",
            None,
            21,
        );
    }
    if all || which.iter().any(|w| w == "default") {
        measure(
            "paper-phantom (default preset)",
            "paper-phantom.toml",
            None,
            3,
        );
    }
    if all || which.iter().any(|w| w == "fine") {
        measure(
            "paper-phantom (fine preset)",
            "paper-phantom.toml",
            Some(("mesh = \"default\"", "mesh = \"fine\"")),
            1,
        );
    }
}
