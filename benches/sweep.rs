//! Sweep throughput: 1000 lumped cases of the paper study (one 38 s cycle each, the study's
//! 10 ms output), 1000 cases of the FE phantom at the default preset that share one
//! factorisation (a Latin hypercube over the tissue's Young's modulus and the pump flow), and
//! the bundled `studies/venous-timing.toml` as it is (18 cases, each a 44 s cycle with two
//! veins of 100 stations stepped on its 20 ms samples), each on 1 and on 2 case threads.
//!
//! Run: `cargo bench --bench sweep` (`-- lumped`, `-- fe` or `-- venous` for one of them). Prints cases,
//! factorisations, wall time and the parallel speedup. Output goes to a temporary folder.

use cuffsim_sweep::{SweepOptions, prepare, run};
use std::path::Path;

fn sweep(dir: &Path, base: &str, body: &str) -> std::path::PathBuf {
    let path = dir.join("sweep.toml");
    let text = format!(
        "[study]\nname = \"bench\"\nkind = \"sweep\"\n\n[sweep]\nbase = \"{base}\"\n{body}"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn measure(label: &str, file: &Path, out: &Path) {
    let t = std::time::Instant::now();
    let prepared = prepare(file).expect("a valid sweep");
    println!(
        "{label}: {} cases resolved in {:.2} s (values set in place)",
        prepared.cases.len(),
        t.elapsed().as_secs_f64()
    );
    // The route every case took before values were set in place: its document resolved.
    let t = std::time::Instant::now();
    let assets = cuffsim_study::Assets::default();
    for c in &prepared.cases {
        let from_document =
            cuffsim_study::resolve_str_with(Path::new(&c.study.source_file), &c.document, &assets)
                .expect("a case document resolves");
        assert!(from_document == c.study, "case {}: in place differs", c.id);
    }
    println!(
        "{label}: the same cases resolved from their documents in {:.2} s (the route before; each equals its case)",
        t.elapsed().as_secs_f64()
    );
    let mut walls = Vec::new();
    for threads in [1, 2] {
        let options = SweepOptions {
            threads: Some(threads),
            quiet: true,
            ..SweepOptions::default()
        };
        let report = run(&prepared, &out.join(format!("t{threads}")), &options).expect("sweep");
        println!(
            "{label}: {threads} thread(s): {} cases ({} failed), {} factorisation(s) in {:.2} s, cases {:.2} s, {:.2} s in all",
            report.manifest.cases_done,
            report.manifest.cases_failed,
            report.manifest.factorisations,
            report.manifest.factorisation_s,
            report.manifest.cases_s,
            report.wall_s
        );
        walls.push((report.wall_s, report.manifest.cases_s));
    }
    println!(
        "{label}: speedup on 2 threads {:.2}x in all, {:.2}x for the cases",
        walls[0].0 / walls[1].0,
        walls[0].1 / walls[1].1
    );
}

fn main() {
    let which: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let all = which.is_empty();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let tmp = std::env::temp_dir().join(format!("cuffsim-bench-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    if all || which.iter().any(|w| w == "lumped") {
        let file = sweep(
            &tmp,
            root.join("paper-phantom-lumped.toml").to_str().unwrap(),
            r#"mode = "grid"
[[sweep.parameters]]
path = "schedule.mass_flow"
from = "2 mg/s"
to = "9 mg/s"
steps = 40
[[sweep.parameters]]
path = "tissue.stiffness"
from = "1e6 Pa/m"
to = "2e7 Pa/m"
steps = 25
spacing = "log"
"#,
        );
        measure("lumped", &file, &tmp.join("lumped"));
    }
    if all || which.iter().any(|w| w == "fe") {
        let file = sweep(
            &tmp,
            root.join("paper-phantom.toml").to_str().unwrap(),
            r#"mode = "latin_hypercube"
samples = 1000
seed = 1
[[sweep.parameters]]
path = "tissue.youngs_modulus"
from = "30 kPa"
to = "100 kPa"
[[sweep.parameters]]
path = "schedule.mass_flow"
from = "3 mg/s"
to = "7 mg/s"
"#,
        );
        measure("fe", &file, &tmp.join("fe"));
    }
    if all || which.iter().any(|w| w == "venous") {
        measure(
            "venous-timing",
            &root.join("venous-timing.toml"),
            &tmp.join("venous"),
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
