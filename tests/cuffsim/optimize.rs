//! Optimize and calibrate studies through the binary: a run's files, the optimum as a runnable
//! study, `check`, and bad input rejected with its place in the file and nothing written.

use crate::common::{cuffsim, repo};

/// A folder with the lumped paper study as `base.toml` and an optimize study over it whose
/// `[optimize]` body is `body`.
fn study_dir(body: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        repo().join("studies/paper-phantom-lumped.toml"),
        dir.path().join("base.toml"),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("opt.toml"),
        format!("[study]\nname = \"opt\"\nkind = \"optimize\"\n\n[optimize]\nbase = \"base.toml\"\n{body}"),
    )
    .unwrap();
    dir
}

const GOOD: &str = r#"set = { "schedule.inflate" = "5 s", "schedule.hold" = "25 s" }
[[optimize.variables]]
path = "schedule.mass_flow"
bladders = [[1, 2, 3], [4, 5, 6]]
from = "1 mg/s"
to = "30 mg/s"
[optimize.constraints]
max_pressure = "80 mmHg"
gradient = true
[[optimize.targets]]
bladder = 1
plateau = "40 mmHg"
rise = "5 s"
window = ["0 s", "30 s"]
[[optimize.targets]]
bladder = 6
plateau = "30 mmHg"
rise = "5 s"
window = ["0 s", "30 s"]
"#;

#[test]
fn an_optimize_run_writes_its_files_and_a_runnable_optimum() {
    let dir = study_dir(GOOD);
    let out = cuffsim(&["run", "opt.toml", "--out", "res"], dir.path());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("schedule[1,2,3].mass_flow"), "{stdout}");
    let res = dir.path().join("res");
    for f in ["optimized.toml", "history.csv", "summary.json", "fit.csv"] {
        assert!(res.join(f).is_file(), "{f} missing");
    }
    let history = std::fs::read_to_string(res.join("history.csv")).unwrap();
    assert!(
        history.starts_with("iteration,objective,step,trust_radius,max_violation,clarabel_status")
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("summary.json")).unwrap()).unwrap();
    let q1 = summary["variables"][0]["value"].as_f64().unwrap();
    // The optimum study runs, and its bladder 1 flow is the optimum's.
    let again = cuffsim(
        &["run", "res/optimized.toml", "--out", "again", "--quiet"],
        dir.path(),
    );
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let resolved: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("again/resolved.json")).unwrap(),
    )
    .unwrap();
    let pump = &resolved["bladders"][0]["valving"]["inflation"]["mass_flow_kg_s"];
    assert_eq!(pump.as_f64(), Some(q1));
    // fit.csv: the achieved pc of the targets against their curves.
    let fit = std::fs::read_to_string(res.join("fit.csv")).unwrap();
    assert!(fit.starts_with("time_s,pc1_pa,pc1_target_pa,pc6_pa,pc6_target_pa"));
    // check validates without running.
    let check = cuffsim(&["check", "opt.toml"], dir.path());
    assert!(check.status.success());
    assert!(String::from_utf8_lossy(&check.stderr).contains("2 variables"));
}

/// A rejected study: exit 2, the message names the file and the key, nothing is written.
fn rejected(body: &str, words: &[&str]) {
    let dir = study_dir(body);
    let out = cuffsim(&["run", "opt.toml", "--out", "res"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("opt.toml:"), "{err}");
    for w in words {
        assert!(err.contains(w), "`{w}` missing in: {err}");
    }
    assert!(!dir.path().join("res").exists() && !dir.path().join("res.partial").exists());
}

#[test]
fn bad_optimize_input_is_rejected_before_anything_runs() {
    let target = "[[optimize.targets]]\nbladder = 1\nplateau = \"40 mmHg\"\nrise = \"5 s\"\n";
    let var = |body: &str| format!("[[optimize.variables]]\n{body}\n{target}");
    rejected(
        &var("path = \"bladders.h0\"\nfrom = \"1 mm\"\nto = \"5 mm\"\nstart = \"3 mm\""),
        &["optimize.variables[1].path", "bladders.h0"],
    );
    rejected(
        &var("path = \"bladders.initial_thickness\"\nfrom = \"5 mm\"\nto = \"1 mm\""),
        &["optimize.variables[1].from", "from < to"],
    );
    rejected(
        &var("path = \"bladders.initial_thickness\"\nfrom = \"1 mm\"\nto = \"5 kPa\""),
        &["optimize.variables[1].from", "one dimension"],
    );
    rejected(
        &var(
            "path = \"bladders.initial_thickness\"\nfrom = \"1 mm\"\nto = \"5 mm\"\nstart = \"9 mm\"",
        ),
        &["optimize.variables[1].start", "outside"],
    );
    // A bound the study itself refuses (a mass flow given as a length).
    rejected(
        &var("path = \"schedule.mass_flow\"\nfrom = \"1 mm\"\nto = \"5 mm\"\nstart = \"2 mm\""),
        &["optimize.variables[1].path", "schedule.mass_flow"],
    );
    rejected(
        &var(
            "path = \"bladders.initial_thickness\"\nbladders = [[1, 2], [2, 3]]\nfrom = \"1 mm\"\nto = \"5 mm\"",
        ),
        &["optimize.variables[1].bladders", "two groups"],
    );
    let v = "[[optimize.variables]]\npath = \"schedule.mass_flow\"\nfrom = \"1 mg/s\"\nto = \"30 mg/s\"\n";
    rejected(
        &format!("{v}[[optimize.targets]]\nbladder = 9\nplateau = \"40 mmHg\"\nrise = \"5 s\"\n"),
        &["optimize.targets[1].bladder", "1 to 6"],
    );
    rejected(
        &format!(
            "{v}[[optimize.targets]]\nvein = \"deep\"\nplateau = \"40 mmHg\"\nrise = \"5 s\"\n"
        ),
        &["optimize.targets[1].vein", "no vein points"],
    );
    rejected(
        &format!("{v}[[optimize.targets]]\nbladder = 1\nplateau = \"40 mmHg\"\n"),
        &["optimize.targets[1].rise"],
    );
    rejected(
        &format!("{v}{target}[optimize.constraints]\nmax_pressure = \"-80 mmHg\"\n"),
        &["optimize.constraints.max_pressure", "positive"],
    );
    rejected(
        &format!("{v}{target}[optimize.constraints]\nmax_pressur = \"80 mmHg\"\n"),
        &["max_pressur"],
    );
    rejected(
        &format!(
            "{v}{target}[[optimize.scenarios]]\nname = \"soft\"\nset = {{ \"tissue.stiffness\" = \"-1 Pa/m\" }}\n"
        ),
        &["optimize.scenarios[1].set", "soft"],
    );
    // Venous terms need a base study with [veins] (the lumped paper study has none), and
    // something to optimise.
    rejected(
        &format!(
            "{v}[[optimize.venous]]\nvein = \"deep\"\nfigure = \"expelled_volume_ml\"\ngoal = \"maximise\"\n"
        ),
        &["optimize.venous[1].vein", "no [veins]"],
    );
    rejected(v, &["optimize.targets", "nothing to optimise"]);
    rejected(
        &format!("{v}{target}[optimize.constraints]\nmax_contact_pressure = \"0 mmHg\"\n"),
        &["optimize.constraints.max_contact_pressure", "positive"],
    );
}

/// An FE tissue variable other than E would need a factorisation per evaluation: refused.
#[test]
fn a_variable_that_changes_the_fe_mesh_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("opt.toml"),
        format!(
            "[study]\nname = \"opt\"\nkind = \"optimize\"\n[optimize]\nbase = \"{}\"\n\
             [[optimize.variables]]\npath = \"tissue.poisson_ratio\"\nfrom = 0.3\nto = 0.45\n\
             [[optimize.targets]]\nbladder = 1\nplateau = \"40 mmHg\"\nrise = \"5 s\"\n",
            repo().join("studies/paper-phantom.toml").display()
        ),
    )
    .unwrap();
    let out = cuffsim(&["run", "opt.toml", "--out", "res"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("beyond its Young's modulus"), "{err}");
}
