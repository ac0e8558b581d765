//! What the Rerun recording costs: each bundled study run end to end with and without
//! `recording.rrd` (the median of several runs), the difference against the run's wall time
//! without the FE factorisation, and the recording's size. The paper's lumped study, and the FE
//! phantom at the default and the fine preset (the fine one: the size bound of a 38 s cycle at
//! fine resolution).
//!
//! Run: `cargo bench --bench recording` (`-- lumped`, `-- default` or `-- fine` for one).

use cuffsim_study::{Recording, resolve_str, run_with};
use std::path::Path;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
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
    let t = Instant::now();
    let factorisation = match cuffsim_study::fe::reduced_tissue(&study, false) {
        Ok((_, Some(_))) => t.elapsed().as_secs_f64(),
        _ => 0.0,
    };
    let mut walls = Vec::new();
    let mut logging = Vec::new();
    let mut size = 0;
    for i in 0..repeats {
        let out = dir.path().join(format!("{i}"));
        let t = Instant::now();
        let report = run_with(&study, &out, &Recording::default()).expect("the run");
        walls.push(t.elapsed().as_secs_f64());
        logging.push(report.recording_s);
        size = std::fs::metadata(out.join("recording.rrd")).unwrap().len();
    }
    let (wall, log) = (median(walls), median(logging));
    let rest = wall - log - factorisation;
    println!(
        "{label}: run {wall:.4} s in all, of it FE reduction {factorisation:.2} s (timed apart) and the \
         recording {:.2} ms = {:.1} % of the run without the factorisation ({:.4} s); recording.rrd {:.2} MB",
        log * 1e3,
        100.0 * log / rest,
        rest,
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
        measure("paper-phantom-lumped", "paper-phantom-lumped.toml", None, 9);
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
