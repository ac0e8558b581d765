//! Recovery: a target produced by a known design is recovered from a distant start to 1e-4
//! relative in h0, Q and each shell reading's determined stiffness, on the lumped and on the FE
//! tissue; calibration recovers K_s and the orifice's b, m from a synthetic record.

use crate::common::*;

fn q(s: &str) -> toml::Value {
    s.into()
}

/// A recovery file: `variables` as (path, from, to, start), targets every bladder's pc in
/// `record`.
fn recovery_file(
    dir: &std::path::Path,
    name: &str,
    base: &std::path::Path,
    variables: &[(&str, &str, &str, &str)],
    record: &std::path::Path,
) -> std::path::PathBuf {
    let mut text = format!(
        "[study]\nname = \"{name}\"\nkind = \"optimize\"\n[optimize]\nbase = \"{}\"\ntolerance = \"1e-6 mmHg\"\n",
        base.display()
    );
    for (path, from, to, start) in variables {
        text.push_str(&format!(
            "[[optimize.variables]]\npath = \"{path}\"\nfrom = \"{from}\"\nto = \"{to}\"\nstart = \"{start}\"\n"
        ));
    }
    text.push_str(&record_targets(record, 6));
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    file
}

const H0: (&str, &str, &str, &str) = ("bladders.initial_thickness", "1 mm", "10 mm", "2 mm");
const KA: (&str, &str, &str, &str) = (
    "bladders.wall_stiffness",
    "1e5 Pa/m",
    "1e7 Pa/m",
    "6e5 Pa/m",
);
const KSH: (&str, &str, &str, &str) = (
    "bladders.shell_stiffness",
    "1e5 Pa/m",
    "1e7 Pa/m",
    "8e6 Pa/m",
);
const Q: (&str, &str, &str, &str) = ("schedule.mass_flow", "1 mg/s", "20 mg/s", "12 mg/s");

/// The series reading: h0, K_sh and Q recovered from the contact pressures (K_a as in the
/// truth); with K_a free as well, pc(t) determines the four only weakly, and the report says so.
#[test]
fn lumped_series_design_is_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let truth = [
        ("bladders.shell_reading", q("series")),
        ("bladders.initial_thickness", q("4 mm")),
        ("bladders.wall_stiffness", q("2e6 Pa/m")),
        ("bladders.shell_stiffness", q("3e6 Pa/m")),
        ("schedule.mass_flow", q("6 mg/s")),
    ];
    let doc = study_doc("paper-phantom-lumped.toml", &truth);
    let record = record_of(dir.path(), "truth", &doc);
    // The base: the truth's K_a, the other three at the distant starts of the file.
    let base = write_doc(dir.path(), "base.toml", &doc);
    let file = recovery_file(dir.path(), "series", &base, &[H0, KSH, Q], &record);
    let s = run(&file);
    for (name, want) in [
        ("bladders.initial_thickness", 4e-3),
        ("bladders.shell_stiffness", 3e6),
        ("schedule.mass_flow", 6e-6),
    ] {
        let got = value(&s, name);
        assert!(
            rel(got, want) < 1e-4,
            "{name}: {got:e} vs {want:e} ({:?})",
            s.stop_reason
        );
    }
    assert_eq!(s.status, "optimal", "{}", s.status_message);
    assert!(s.identifiability.as_ref().unwrap().undetermined.is_empty());

    let file = recovery_file(dir.path(), "series-all", &base, &[H0, KA, KSH, Q], &record);
    let s = run(&file);
    eprintln!(
        "series, all four free: {:?} ({:?}, rms {:.2e} mmHg), weak: {:?}",
        s.variables.iter().map(|v| v.value).collect::<Vec<_>>(),
        s.stop_reason,
        s.targets
            .iter()
            .map(|t| t.rms_mismatch_mmhg)
            .fold(0.0, f64::max),
        s.identifiability.as_ref().unwrap().weak_directions
    );
    let weak = &s.identifiability.as_ref().unwrap().weak_directions;
    assert!(
        weak.iter().any(|w| {
            let names: Vec<&str> = w.relative_change.iter().map(|(n, _)| n.as_str()).collect();
            names.contains(&"bladders.initial_thickness")
                && names.contains(&"bladders.shell_stiffness")
        }),
        "the weak h0 / K_sh direction is not reported: {:?}",
        s.identifiability
    );
}

/// The laminated reading determines only K_a + K_sh: the pair is reported, the sum recovered.
#[test]
fn lumped_laminated_design_recovers_the_sum_and_reports_the_pair() {
    let dir = tempfile::tempdir().unwrap();
    let truth = [
        ("bladders.initial_thickness", q("4 mm")),
        ("bladders.wall_stiffness", q("2e6 Pa/m")),
        ("bladders.shell_stiffness", q("1e6 Pa/m")),
        ("schedule.mass_flow", q("6 mg/s")),
    ];
    let record = record_of(
        dir.path(),
        "truth",
        &study_doc("paper-phantom-lumped.toml", &truth),
    );
    let file = recovery_file(
        dir.path(),
        "recover-laminated",
        &studies().join("paper-phantom-lumped.toml"),
        &[
            ("bladders.initial_thickness", "1 mm", "10 mm", "7 mm"),
            (
                "bladders.wall_stiffness",
                "1e5 Pa/m",
                "1e7 Pa/m",
                "5e5 Pa/m",
            ),
            (
                "bladders.shell_stiffness",
                "1e5 Pa/m",
                "1e7 Pa/m",
                "4e5 Pa/m",
            ),
            ("schedule.mass_flow", "1 mg/s", "20 mg/s", "3 mg/s"),
        ],
        &record,
    );
    let s = run(&file);
    let sum = value(&s, "bladders.wall_stiffness") + value(&s, "bladders.shell_stiffness");
    assert!(rel(sum, 3e6) < 1e-4, "K_a + K_sh = {sum:e}");
    assert!(rel(value(&s, "bladders.initial_thickness"), 4e-3) < 1e-4);
    assert!(rel(value(&s, "schedule.mass_flow"), 6e-6) < 1e-4);
    let pair = s
        .identifiability
        .as_ref()
        .unwrap()
        .undetermined
        .iter()
        .find(|u| u.variables == ["bladders.wall_stiffness", "bladders.shell_stiffness"])
        .unwrap_or_else(|| panic!("pair not reported: {:?}", s.identifiability));
    assert_eq!(
        pair.determined.as_deref(),
        Some("1.000e0 * bladders.wall_stiffness + 1.000e0 * bladders.shell_stiffness")
    );
}

/// The FE phantom (coarse mesh, bladders inflated together): h0, K_sh (series) and Q
/// recovered through the compliance matrix, cross-talk included; a deep-vein target taken from
/// the study's own vein output is met as well.
#[test]
fn fe_design_is_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let common = [
        ("tissue.mesh", q("coarse")),
        ("bladders.shell_reading", q("series")),
        ("schedule.delay", q("0 s")),
    ];
    let mut truth_set = common.to_vec();
    truth_set.extend([
        ("bladders.initial_thickness", q("4 mm")),
        ("bladders.shell_stiffness", q("2e6 Pa/m")),
        ("schedule.mass_flow", q("6 mg/s")),
    ]);
    let record = record_of(
        dir.path(),
        "truth",
        &study_doc("paper-phantom.toml", &truth_set),
    );
    let base = write_doc(
        dir.path(),
        "base.toml",
        &study_doc("paper-phantom.toml", &common),
    );
    let file = recovery_file(
        dir.path(),
        "recover-fe",
        &base,
        &[
            H0,
            (
                "bladders.shell_stiffness",
                "1e5 Pa/m",
                "1e7 Pa/m",
                "6e5 Pa/m",
            ),
            Q,
        ],
        &record,
    );
    // The deep vein's mean tissue pressure, as the study's own veins_timeseries.csv wrote it:
    // the optimiser's vein series must agree with it.
    let mut text = std::fs::read_to_string(&file).unwrap();
    text.push_str(&format!(
        "[[optimize.targets]]\nvein = \"deep\"\nfile = \"{}\"\n",
        record.with_file_name("veins_timeseries.csv").display()
    ));
    std::fs::write(&file, text).unwrap();
    let s = run(&file);
    assert_eq!(s.factorisations, 1);
    let vein = s.targets.iter().find(|t| t.series == "vein_deep").unwrap();
    assert!(
        vein.rms_mismatch_mmhg < 1e-6,
        "vein mismatch {} mmHg",
        vein.rms_mismatch_mmhg
    );
    for (name, want) in [
        ("bladders.initial_thickness", 4e-3),
        ("bladders.shell_stiffness", 2e6),
        ("schedule.mass_flow", 6e-6),
    ] {
        let got = value(&s, name);
        assert!(
            rel(got, want) < 1e-4,
            "{name}: {got:e} vs {want:e} ({:?})",
            s.stop_reason
        );
    }
}

/// The record with independent Gaussian noise of `sigma_pa` on every p and pc column
/// (Box-Muller over a fixed-seed xorshift: the same record every run).
fn noisy(record: &std::path::Path, sigma_pa: f64, out: &std::path::Path) {
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut r = csv::Reader::from_path(record).unwrap();
    let header = r.headers().unwrap().clone();
    let mut w = csv::Writer::from_path(out).unwrap();
    w.write_record(&header).unwrap();
    for rec in r.records() {
        let rec = rec.unwrap();
        let row: Vec<String> = rec
            .iter()
            .zip(header.iter())
            .map(|(v, h)| {
                let x: f64 = v.parse().unwrap();
                if h.starts_with('p') && h.ends_with("_pa") {
                    let (u1, u2) = (uniform(), uniform());
                    let z = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
                    (x + sigma_pa * z).to_string()
                } else {
                    v.to_string()
                }
            })
            .collect();
        w.write_record(&row).unwrap();
    }
    w.flush().unwrap();
}

fn calibrate_file(
    dir: &std::path::Path,
    name: &str,
    record: &std::path::Path,
) -> std::path::PathBuf {
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(
        &file,
        format!(
            r#"[study]
name = "{name}"
kind = "calibrate"
[calibrate]
base = "{}"
record = "{}"
[[calibrate.variables]]
path = "tissue.stiffness"
from = "5e5 Pa/m"
to = "5e7 Pa/m"
start = "1e7 Pa/m"
[[calibrate.variables]]
path = "orifice.critical_ratio"
from = 0.05
to = 0.95
start = 0.6
[[calibrate.variables]]
path = "orifice.subsonic_index"
from = 0.1
to = 1.0
start = 0.4
"#,
            studies().join("paper-phantom-lumped.toml").display(),
            record.display()
        ),
    )
    .unwrap();
    file
}

/// Calibration: K_s and the orifice's b and m fitted to a synthetic rig record (p and pc of
/// every bladder) from a distant start: exact data give the truth to 1e-4; data with 30 Pa of
/// white noise give the noise level back as the residual and intervals that hold the truth
/// (each estimate within 3 of its standard errors).
#[test]
fn calibrate_recovers_tissue_stiffness_and_orifice() {
    let dir = tempfile::tempdir().unwrap();
    let truth = [
        ("tissue.stiffness", q("3.5e6 Pa/m")),
        ("orifice.critical_ratio", toml::Value::Float(0.42)),
        ("orifice.subsonic_index", toml::Value::Float(0.63)),
    ];
    let record = record_of(
        dir.path(),
        "rig",
        &study_doc("paper-phantom-lumped.toml", &truth),
    );
    let want = [
        ("tissue.stiffness", 3.5e6),
        ("orifice.critical_ratio", 0.42),
        ("orifice.subsonic_index", 0.63),
    ];
    let s = run(&calibrate_file(dir.path(), "exact", &record));
    for (name, want) in want {
        let v = value(&s, name);
        assert!(rel(v, want) < 1e-4, "{name}: {v:e} vs {want:e}");
    }

    let sigma = 30.0;
    let noisy_record = dir.path().join("rig-noisy.csv");
    noisy(&record, sigma, &noisy_record);
    let s = run(&calibrate_file(dir.path(), "noisy", &noisy_record));
    for (name, want) in want {
        let v = s.variables.iter().find(|v| v.name == name).unwrap();
        let [lo, hi] = v.interval_95.expect("an interval");
        // Log-scaled: the interval is symmetric in ln x.
        let sd_ln = (hi / lo).ln() / (2.0 * 1.959_963_984_540_054);
        let z = (v.value / want).ln() / sd_ln;
        eprintln!(
            "{name}: {:e} (95 %: {lo:e} .. {hi:e}), truth {want:e}, z = {z:.2}",
            v.value
        );
        assert!(
            z.abs() < 3.0,
            "{name}: {} vs truth {want}, z = {z:.2} ([{lo}, {hi}])",
            v.value
        );
    }
    for (col, r) in &s.residual_rms_pa {
        assert!(
            (r / sigma - 1.0).abs() < 0.1,
            "{col}: residual {r} Pa vs noise {sigma} Pa"
        );
    }
}

/// Calibration on the large-strain section (its E scaling): E fitted to a record made
/// by a single run at 60 kPa, which trains its own reduced model at 60 kPa. The calibration
/// trains one model at its start, 45 kPa, and reads it at every trial E through the load scale
/// 45 / E: no retraining, and the truth back as far as the two models agree.
#[test]
fn calibrate_recovers_e_of_a_large_strain_tissue_on_one_model() {
    let dir = tempfile::tempdir().unwrap();
    let section = [
        ("tissue.model", q("axisymmetric")),
        ("schedule.cycles", toml::Value::Integer(1)),
    ];
    let mut truth = study_doc("paper-phantom-neo-hookean.toml", &section);
    cuffsim_study::document::set_path(&mut truth, "tissue.youngs_modulus", q("60 kPa"), 6).unwrap();
    let record = record_of(dir.path(), "rig", &truth);
    let base = write_doc(
        dir.path(),
        "base.toml",
        &study_doc("paper-phantom-neo-hookean.toml", &section),
    );
    let file = dir.path().join("fit.toml");
    std::fs::write(
        &file,
        format!(
            "[study]\nname = \"fit\"\nkind = \"calibrate\"\n[calibrate]\nbase = \"{}\"\nrecord = \"{}\"\n\
             [[calibrate.variables]]\npath = \"tissue.youngs_modulus\"\nfrom = \"20 kPa\"\nto = \"150 kPa\"\nstart = \"45 kPa\"\n",
            base.display(),
            record.display()
        ),
    )
    .unwrap();
    let s = run(&file);
    let e = value(&s, "tissue.youngs_modulus");
    eprintln!(
        "E = {e:.1} Pa from a 60 kPa record ({} evaluations)",
        s.evaluations
    );
    assert_eq!(s.factorisations, 1);
    // Measured 5.5e-5 (59 996.7 Pa, 15 evaluations); held to about 3x.
    assert!(rel(e, 60e3) < 2e-4, "{e}");
}
