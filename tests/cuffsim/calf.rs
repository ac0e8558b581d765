//! The calf device studies end to end (`studies/calf-*.toml` on `studies/networks/calf.toml`):
//! the clinical figures against the published ones as docs/validation.md states them, and the
//! network's bad input, each a located error with exit code 2.
//!
//! The runs here take the coarse mesh and two cycles (4-5 s each): their figures are within
//! 0.7 % of the bundled studies' (the default mesh, ten cycles; docs/validation.md's table),
//! and the published comparisons hold on either.

use crate::common::{bundled_coarse, cuffsim, network_table, ok, refused_run, repo, run, write};
use serde_json::Value;
use std::path::Path;

/// The bundled calf study `name` on the coarse mesh for two cycles, its network file named by
/// its absolute path (the study is written elsewhere), with `edits` as `bundled_coarse` takes.
fn calf(name: &str, network: &Path, edits: &[(&str, &str)]) -> String {
    let file = format!("file = \"{}\"", network.display());
    let mut all: Vec<(&str, &str)> = vec![("cycles = 10", "cycles = 2"), ("file = ", &file)];
    all.extend_from_slice(edits);
    bundled_coarse(name, &all)
}

/// The bundled network file.
fn network() -> std::path::PathBuf {
    repo().join("studies/networks/calf.toml")
}

/// `calf-sequential-fibula.toml`'s straight fibula, as written there.
const STRAIGHT_FIBULA: &str = "radius = \"5.5 mm\", offset = [\"27 mm\", \"-2 mm\"],";

/// A fibula slanting from beside the ankle to below the knee (the validation page's).
const SLANTING_FIBULA: &str = "course = [[\"0 mm\", \"5.5 mm\", \"27 mm\", \"-2 mm\"], [\"380 mm\", \"6.5 mm\", \"28 mm\", \"-14 mm\"]]";

/// `leg-thigh-sequential.toml`'s bone, the tibia turning into the femur, as written there.
const FEMUR_COURSE: &str = "bone_course = [[\"380 mm\", \"11 mm\", \"0 mm\", \"13.5 mm\"], [\"450 mm\", \"13.5 mm\", \"5 mm\", \"8 mm\"]]";

/// The calf's venous volume (the lines inside the tissue and the sinuses) with every vein at
/// `transmural_pa`, m^3, by hand from the resolved laws (docs/model.md section 9): each line's
/// A/A0 and each sinus' V/V0 solving K [x^n1 - x^-n2] = p by bisection.
fn calf_volume_at(resolved: &Value, transmural_pa: f64) -> f64 {
    let ratio = |law: &Value| {
        let (k, n1, n2) = (
            law["stiffness_pa"].as_f64().unwrap(),
            law["n1"].as_f64().unwrap(),
            law["n2"].as_f64().unwrap(),
        );
        let (mut lo, mut hi) = (1e-3f64, 10.0f64);
        for _ in 0..200 {
            let mid = (lo * hi).sqrt();
            if k * (mid.powf(n1) - mid.powf(-n2)) < transmural_pa {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (lo * hi).sqrt()
    };
    let veins = &resolved["veins"];
    let lines: f64 = (veins["lines"].as_array().unwrap().iter())
        .filter(|l| !l["outside_tissue"].as_bool().unwrap_or(false))
        .map(|l| {
            let law = &l["vein"]["law"];
            l["vein"]["length_m"].as_f64().unwrap() * law["area0_m2"].as_f64().unwrap() * ratio(law)
        })
        .sum();
    let sinuses: f64 = (veins["nodes"].as_array().unwrap().iter())
        .filter_map(|n| n["kind"].get("Sinus"))
        .map(|law| law["volume0_m3"].as_f64().unwrap() * ratio(law))
        .sum();
    lines + sinuses
}

/// A line's resting flow in summary.json's `venous_return`, mL/s.
fn resting_flow(summary: &Value, line: &str) -> f64 {
    (summary["venous_return"].as_array().unwrap().iter())
        .find(|v| v["name"] == line)
        .and_then(|v| v["resting_flow_ml_s"].as_f64())
        .unwrap()
}

/// `v` within `share` of `page` (the figure docs/validation.md states).
fn near(what: &str, v: f64, page: f64, share: f64) {
    assert!(
        (v - page).abs() <= share * page.abs(),
        "{what}: {v} against the page's {page}"
    );
}

/// What the model must reproduce of the published device figures (docs/validation.md):
/// PMID 16355089 measured a sequential device expelling more per compression (121 +- 68 mL
/// against 81 +- 63 mL) and refilling more slowly (25 +- 4 s against 15 +- 2.2 s) than a
/// rapid-inflation one, whose peak velocity rose more (its "expelled" volume the common femoral
/// vein's flow over the compression, `compression_volume_ml`); velocity augmentation at the common
/// femoral vein of 2.26-3.8x (Kakkos et al. 2005; PMID 16355089); and a refill-timed cycle
/// expels more an hour than a fixed one (Kakkos et al.: up to 76 % more). Each figure is also
/// held to 2 % of the value the page states (the coarse, two-cycle runs here land within 0.7 %
/// of the bundled ones). Breaking the physics breaks these: halving every vein's external
/// pressure (a mutation of `tissue::venous::flow`) cut the sequential device's expelled volume
/// from 32.8 to 22.4 mL and failed the first `near`.
#[test]
fn the_devices_land_where_the_validation_page_says() {
    let dir = tempfile::tempdir().unwrap();
    let net = network();
    let (seq_summary, resolved) = run(
        dir.path(),
        "seq.toml",
        &calf("calf-sequential.toml", &net, &[]),
    );
    let (rapid, _) = run(
        dir.path(),
        "rapid.toml",
        &calf("calf-rapid-inflation.toml", &net, &[]),
    );
    let (timed, _) = run(
        dir.path(),
        "timed.toml",
        &calf("calf-refill-timed.toml", &net, &[]),
    );
    let (by_velocity, _) = run(
        dir.path(),
        "velocity.toml",
        &calf(
            "calf-refill-timed.toml",
            &net,
            &[("refill_timed", "refill_timed = \"velocity\"")],
        ),
    );
    let timing = &timed["refill_timed"];
    let (seq, rapid, timed) = (
        &seq_summary["venous_clinical"],
        &rapid["venous_clinical"],
        &timed["venous_clinical"],
    );
    let f = |c: &Value, k: &str| c[k].as_f64().unwrap_or_else(|| panic!("{k}: {c}"));
    // The figures of docs/validation.md.
    let page = [
        (seq, "expelled_volume_ml", 32.86),
        (seq, "refill_time_s", 14.33),
        (seq, "volume_refill_time_s", 33.27),
        (seq, "peak_velocity_cm_s", 10.81),
        (seq, "peak_velocity_ratio", 2.744),
        (seq, "expelled_per_hour_ml", 1972.0),
        (seq, "ejection_fraction", 0.642),
        (seq, "resting_volume_ml", 84.96),
        (seq, "resting_outflow_ml_s", 5.319),
        (seq, "compression_volume_ml", 91.32),
        (rapid, "expelled_volume_ml", 28.01),
        (rapid, "refill_time_s", 12.07),
        (rapid, "volume_refill_time_s", 29.15),
        (rapid, "peak_velocity_cm_s", 20.81),
        (rapid, "peak_velocity_ratio", 5.282),
        (rapid, "expelled_per_hour_ml", 1681.0),
        (rapid, "ejection_fraction", 0.566),
        (rapid, "compression_volume_ml", 61.41),
        (rapid, "compression_volume_per_hour_ml", 3685.0),
        (timed, "expelled_volume_ml", 28.20),
        (timed, "expelled_per_hour_ml", 2289.0),
        (timed, "refill_time_s", 14.48),
        (timed, "volume_refill_time_s", 33.93),
        (timed, "peak_velocity_ratio", 2.683),
        (timed, "ejection_fraction", 0.653),
        (timed, "compression_volume_ml", 86.64),
        (timed, "compression_volume_per_hour_ml", 7031.0),
    ];
    for (c, k, v) in page {
        near(k, f(c, k), v, 0.02);
    }
    near("refill-timed period", f(timing, "period_s"), 44.36, 0.02);
    near("probe refill", f(timing, "refill_time_s"), 33.36, 0.02);
    near(
        "velocity sensor's period",
        f(&by_velocity["refill_timed"], "period_s"),
        25.3,
        0.02,
    );
    near(
        "calf inflow",
        resting_flow(&seq_summary, "popliteal")
            + resting_flow(&seq_summary, "great_saphenous_upper"),
        1.01,
        0.02,
    );
    near(
        "thigh inflow",
        resting_flow(&seq_summary, "thigh_veins"),
        4.31,
        0.02,
    );
    let capacity_ml = calf_volume_at(&resolved, 80.0 * 133.322) * 1e6 - f(seq, "resting_volume_ml");
    near("capacity at 80 mmHg", capacity_ml, 45.7, 0.02);
    published(seq, rapid, timed);
}

/// The published orderings and ranges the devices' clinical figures fall in
/// (docs/validation.md).
fn published(seq: &Value, rapid: &Value, timed: &Value) {
    let f = |c: &Value, k: &str| c[k].as_f64().unwrap_or_else(|| panic!("{k}: {c}"));
    // The published ordering.
    assert!(f(seq, "expelled_volume_ml") > f(rapid, "expelled_volume_ml"));
    assert!(f(seq, "refill_time_s") > f(rapid, "refill_time_s"));
    assert!(f(seq, "expelled_per_hour_ml") > f(rapid, "expelled_per_hour_ml"));
    assert!(f(rapid, "peak_velocity_ratio") > f(seq, "peak_velocity_ratio"));
    assert!(f(timed, "expelled_per_hour_ml") > f(seq, "expelled_per_hour_ml"));
    // Within the published ranges (mean +- 2 SD, or the range reported).
    let within = |what: &str, v: f64, lo: f64, hi: f64| {
        assert!(v >= lo && v <= hi, "{what}: {v} outside [{lo}, {hi}]");
    };
    within(
        "sequential augmentation",
        f(seq, "peak_velocity_ratio"),
        2.0,
        4.0,
    );
    within(
        "sequential expelled",
        f(seq, "expelled_volume_ml"),
        0.0,
        121.0 + 2.0 * 68.0,
    );
    within(
        "rapid expelled",
        f(rapid, "expelled_volume_ml"),
        0.0,
        81.0 + 2.0 * 63.0,
    );
    // PMID 16355089's "volume expelled during compression", the common femoral vein's volume
    // flow over the compression (its resting flow included), lands within one SD of each
    // device's mean, and the sequential device's share over the rapid one's within a tenth of
    // the published 121 / 81; per hour, the refill-timed sequential device (as the published
    // one cycled) and the rapid device at their periods within one SD.
    let (seq_in_all, rapid_in_all) = (
        f(seq, "compression_volume_ml"),
        f(rapid, "compression_volume_ml"),
    );
    within(
        "sequential over the compression",
        seq_in_all,
        121.0 - 68.0,
        121.0 + 68.0,
    );
    within(
        "rapid over the compression",
        rapid_in_all,
        81.0 - 63.0,
        81.0 + 63.0,
    );
    let ratio = (seq_in_all / rapid_in_all) / (121.0 / 81.0);
    within(
        "sequential over rapid against the published",
        ratio,
        0.9,
        1.1,
    );
    within(
        "refill-timed an hour over the compressions",
        f(timed, "compression_volume_per_hour_ml"),
        9685.0 - 5426.0,
        9685.0 + 5426.0,
    );
    within(
        "rapid an hour over the compressions",
        f(rapid, "compression_volume_per_hour_ml"),
        4853.0 - 3658.0,
        4853.0 + 3658.0,
    );
    within(
        "rapid refill",
        f(rapid, "refill_time_s"),
        15.0 - 2.0 * 2.2,
        15.0 + 2.0 * 2.2,
    );
    // The resting common femoral flow against the common femoral artery's inflow (Ultrasound
    // Med Biol 1986;12:777: 350 +- 141 mL/min), which the thigh's inflow was set to meet.
    within(
        "resting outflow, mL/min",
        60.0 * f(seq, "resting_outflow_ml_s"),
        350.0 - 141.0,
        350.0 + 141.0,
    );
}

/// The validation page's "Which volume was measured": a calf that holds the measured 87 mL
/// between rest and 80 mmHg (both sinuses' distension exponent 2.7 for the assumed 4), and a
/// semirecumbent patient's 16 mmHg added to every pressure of the network, each under both
/// devices. The page states these figures (coarse mesh, two cycles, as run here).
#[test]
fn a_fuller_calf_and_a_raised_posture_move_the_volumes_as_the_validation_page_says() {
    let dir = tempfile::tempdir().unwrap();
    let bundled = std::fs::read_to_string(network()).unwrap();
    // The bundled network with each (from, to) replaced at its `count` places.
    let variant = |name: &str, edits: &[(&str, &str, usize)]| {
        let mut text = bundled.clone();
        for &(from, to, count) in edits {
            assert_eq!(text.matches(from).count(), count, "{from}");
            text = text.replace(from, to);
        }
        std::path::PathBuf::from(write(dir.path(), name, &text))
    };
    let fuller = variant(
        "fuller.toml",
        &[("distension_exponent = 4", "distension_exponent = 2.7", 2)],
    );
    let raised = variant(
        "raised.toml",
        &[
            (
                "inlet_pressure = \"15 mmHg\"",
                "inlet_pressure = \"31 mmHg\"",
                9,
            ),
            (
                "outlet_pressure = \"5 mmHg\"",
                "outlet_pressure = \"21 mmHg\"",
                1,
            ),
        ],
    );
    let clinical = |net: &Path, device: &str, name: &str| {
        let (summary, resolved) = run(dir.path(), name, &calf(device, net, &[]));
        (summary["venous_clinical"].clone(), resolved)
    };
    let f = |c: &Value, k: &str| c[k].as_f64().unwrap_or_else(|| panic!("{k}: {c}"));
    let (seq, resolved) = clinical(&fuller, "calf-sequential.toml", "fuller-seq.toml");
    let capacity_ml =
        calf_volume_at(&resolved, 80.0 * 133.322) * 1e6 - f(&seq, "resting_volume_ml");
    near("fuller capacity", capacity_ml, 85.7, 0.02);
    near(
        "fuller resting volume",
        f(&seq, "resting_volume_ml"),
        94.7,
        0.02,
    );
    let (rapid, _) = clinical(&fuller, "calf-rapid-inflation.toml", "fuller-rapid.toml");
    let (raised_seq, _) = clinical(&raised, "calf-sequential.toml", "raised-seq.toml");
    let (raised_rapid, _) = clinical(&raised, "calf-rapid-inflation.toml", "raised-rapid.toml");
    near(
        "raised resting volume",
        f(&raised_seq, "resting_volume_ml"),
        103.0,
        0.02,
    );
    let page = [
        (&seq, "expelled_volume_ml", 33.68),
        (&seq, "refill_time_s", 13.80),
        (&seq, "volume_refill_time_s", 45.58),
        (&rapid, "expelled_volume_ml", 29.99),
        (&rapid, "refill_time_s", 11.12),
        (&rapid, "volume_refill_time_s", 39.33),
        (&raised_seq, "expelled_volume_ml", 25.94),
        (&raised_seq, "refill_time_s", 5.18),
        (&raised_rapid, "expelled_volume_ml", 29.18),
        (&raised_rapid, "refill_time_s", 5.33),
    ];
    for (c, k, v) in page {
        near(k, f(c, k), v, 0.02);
    }
}

/// The network file's bad input, each refused with its file, line and key and nothing written:
/// an unknown node, a loop, a sinus with no outlet, a junction of one end, a line or a sinus
/// outside the tissue, an inlet key on a joined end, a measured line that drains into a node,
/// a reserved line name.
#[test]
fn bad_network_input_is_refused_by_key() {
    let dir = tempfile::tempdir().unwrap();
    let bundled = std::fs::read_to_string(network()).unwrap();
    // (replace this in the network, with this), the key, a word of the message.
    let cases: Vec<(&str, &str, &str, &str)> = vec![
        (
            "to = \"perforator_deep\"\nradius = \"1.75 mm\"",
            "to = \"perforator_dep\"\nradius = \"1.75 mm\"",
            "veins.lines.to",
            "no [[veins.junctions]] or [[veins.sinuses]] name",
        ),
        (
            "from = \"perforator_superficial\"\nto = \"perforator_deep\"",
            "from = \"perforator_superficial\"\nto = \"perforator_superficial\"",
            "veins.lines.to",
            "form a loop",
        ),
        (
            "from = \"soleal_sinus\"\nto = \"popliteal_confluence\"",
            "to = \"popliteal_confluence\"",
            "veins.sinuses.name",
            "has no outlet",
        ),
        (
            "from = \"knee_medial\"\n",
            "",
            "veins.junctions.name",
            "joins one line end only",
        ),
        (
            "points = [[\"0 mm\", \"-16 mm\", \"335 mm\"], [\"0 mm\", \"-18 mm\", \"378 mm\"]]",
            "points = [[\"0 mm\", \"-16 mm\", \"335 mm\"], [\"0 mm\", \"-90 mm\", \"378 mm\"]]",
            "veins.lines.points",
            "line `popliteal` leaves the tissue",
        ),
        (
            "point = [\"0 mm\", \"-24 mm\", \"160 mm\"]",
            "point = [\"0 mm\", \"-90 mm\", \"160 mm\"]",
            "veins.sinuses.point",
            "sinus `soleal_sinus`'s centre (0.0, -90.0, 160.0) mm lies outside",
        ),
        (
            "from = \"perforator_deep\"\nto = \"popliteal_confluence\"",
            "from = \"perforator_deep\"\nto = \"popliteal_confluence\"\ninlet_pressure = \"15 mmHg\"",
            "veins.lines.inlet_pressure",
            "joined to its `from` node",
        ),
        (
            "measured_line = \"common_femoral\"",
            "measured_line = \"popliteal\"",
            "veins.measured_line",
            "drains into a node",
        ),
        (
            "name = \"anterior_tibial\"",
            "name = \"clinical\"",
            "veins.lines.name",
            "clinical figures",
        ),
    ];
    for (k, (from, to, key, message)) in cases.into_iter().enumerate() {
        assert!(
            bundled.contains(from),
            "case {k}: the network has no {from}"
        );
        let net = dir.path().join(format!("net{k}.toml"));
        std::fs::write(&net, bundled.replacen(from, to, 1)).unwrap();
        let file = write(
            dir.path(),
            &format!("bad{k}.toml"),
            &calf("calf-sequential.toml", &net, &[]),
        );
        let err = refused_run(dir.path(), &file, key, message, &format!("case {k}"));
        // Errors found while resolving name the network file and a line in it.
        if key.starts_with("veins.") {
            assert!(err.contains(&format!("net{k}.toml:")), "case {k}: {err}");
        }
    }
}

/// The sleeve timed by its own sensing chamber (`calf-refill-sensed.toml`,
/// `refill_timed = "pressure"`) lands where docs/validation.md says, held to 2 % (the rise to
/// 3 %: the coarse mesh's is 1.7 % below the default's): by default the lower-calf chamber,
/// over the soleal sinus, whose sealed pressure rises by 17.6 mmHg and would rise by 27.4
/// without pressing the veins back; the upper-calf chamber (`sensing_bladder = 3`) senses a
/// later refill. The device's own period in volunteers, 45 s (PMID 16355089: 121 mL a
/// compression, 9 685 mL an hour), lies between the two chambers' (41.9 and 46.3 s). The
/// sensor's record, `refill_sensor.csv`, gives the summary's rise and refill read by hand.
#[test]
fn the_sleeve_senses_the_refill_where_the_validation_page_says() {
    let dir = tempfile::tempdir().unwrap();
    let net = network();
    let (lower, _) = run(
        dir.path(),
        "lower.toml",
        &calf("calf-refill-sensed.toml", &net, &[]),
    );
    let upper_key = "refill_timed = \"pressure\"\nsensing_bladder = 3";
    let (upper, _) = run(
        dir.path(),
        "upper.toml",
        &calf(
            "calf-refill-sensed.toml",
            &net,
            &[("refill_timed", upper_key)],
        ),
    );
    let f = |c: &Value, k: &str| c[k].as_f64().unwrap_or_else(|| panic!("{k}: {c}"));
    let (lt, ut) = (&lower["refill_timed"], &upper["refill_timed"]);
    let (ls, us) = (&lt["sensing"], &ut["sensing"]);
    assert_eq!((&ls["bladder"], &us["bladder"]), (&2.into(), &3.into()));
    near(
        "lower chamber's refill",
        f(lt, "refill_time_s"),
        30.88,
        0.02,
    );
    near("lower chamber's period", f(lt, "period_s"), 41.88, 0.02);
    near("lower chamber's rise", f(ls, "rise_mmhg"), 17.62, 0.03);
    near("its one-way rise", f(ls, "one_way_rise_mmhg"), 27.40, 0.03);
    near("its compliance", f(ls, "compliance_ml_mmhg"), 1.109, 0.02);
    near(
        "upper chamber's refill",
        f(ut, "refill_time_s"),
        35.29,
        0.02,
    );
    near("upper chamber's rise", f(us, "rise_mmhg"), 9.81, 0.03);
    let clinical = &lower["venous_clinical"];
    near(
        "expelled an hour",
        f(clinical, "expelled_per_hour_ml"),
        2342.0,
        0.02,
    );
    // The device's period in volunteers between the two chambers'.
    let device_s = 3600.0 / (9685.0 / 121.0);
    assert!(f(lt, "period_s") < device_s && device_s < f(ut, "period_s"));
    // refill_sensor.csv: its rise ends at the summary's, and re-reading the refill from it by
    // hand (the last sample outside 10 % of the plateau, the crossing interpolated, from the
    // compression's end at 11 s) gives the summary's refill time.
    let csv = std::fs::read_to_string(dir.path().join("out-lower.toml/refill_sensor.csv")).unwrap();
    let mut rows = csv.lines();
    assert_eq!(
        rows.next(),
        Some("time_s,pressure_mmhg,rise_mmhg,seen_volume_ml")
    );
    let rows: Vec<Vec<f64>> = rows
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let plateau = rows.last().unwrap()[2];
    near("the record's plateau", plateau, f(ls, "rise_mmhg"), 1e-12);
    let out = rows
        .iter()
        .rposition(|r| (r[2] - plateau).abs() > 0.1 * plateau)
        .unwrap();
    let (a, b) = (&rows[out], &rows[out + 1]);
    let w = (0.9 * plateau - a[2]) / (b[2] - a[2]);
    let refill = a[0] + w * (b[0] - a[0]) - 11.0;
    near("the record's refill", refill, f(lt, "refill_time_s"), 1e-9);
}

/// The cuff's sensor on the large-strain tissue (`material = "neo_hookean"`): the sealed
/// chamber reads the veins through the reduced model's field about the unloaded limb (the
/// secant to 1 mmHg), and lands beside the linear tissue's (measured 0.3-0.8 % apart on the
/// refill, the rise and the compliance; held to the page's figures at 2 % and 3 %).
#[test]
fn the_sleeve_senses_the_refill_on_the_large_strain_tissue() {
    let dir = tempfile::tempdir().unwrap();
    let neo = "model = \"fe\"\nmaterial = \"neo_hookean\"";
    let text = calf(
        "calf-refill-sensed.toml",
        &network(),
        &[("model = \"fe\"", neo)],
    );
    let (summary, _) = run(dir.path(), "ls.toml", &text);
    assert!(summary["large_strain"].is_object(), "a large-strain run");
    let timing = &summary["refill_timed"];
    let f = |c: &Value, k: &str| c[k].as_f64().unwrap_or_else(|| panic!("{k}: {c}"));
    near("refill", f(timing, "refill_time_s"), 30.88, 0.02);
    near("rise", f(&timing["sensing"], "rise_mmhg"), 17.62, 0.03);
    near(
        "compliance",
        f(&timing["sensing"], "compliance_ml_mmhg"),
        1.109,
        0.02,
    );
}

/// Bad keys around the network in the study file itself, each refused with its key and
/// nothing written: other `[veins]` keys beside `file`, a probe rest too short for the
/// refill, a sensing bladder for a sensor that reads none or one the study lacks, and a
/// refill-timed schedule on a study without veins.
#[test]
fn bad_keys_around_the_network_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file_key = format!("file = \"{}\"", network().display());
    let study_cases: Vec<(&str, String, &str, &str)> = vec![
        (
            "file = ",
            format!("{file_key}\nstations = 10"),
            "veins.file",
            "not here",
        ),
        (
            "deflate = ",
            "deflate = \"5 s\"".to_string(),
            "refill-timed schedule",
            "lengthen schedule.deflate",
        ),
        (
            "refill_timed",
            "refill_timed = \"volume\"\nsensing_bladder = 2".to_string(),
            "schedule.sensing_bladder",
            "only the pressure sensor reads a bladder",
        ),
        (
            "refill_timed",
            "refill_timed = \"pressure\"\nsensing_bladder = 4".to_string(),
            "schedule.sensing_bladder",
            "expected a bladder of the study, 1 to 3",
        ),
    ];
    for (k, (prefix, new, key, message)) in study_cases.into_iter().enumerate() {
        let text = calf("calf-refill-timed.toml", &network(), &[(prefix, &new)]);
        let file = write(dir.path(), &format!("study{k}.toml"), &text);
        refused_run(dir.path(), &file, key, message, &format!("study case {k}"));
    }
    // A refill-timed schedule on a study without veins.
    let phantom = std::fs::read_to_string(repo().join("studies/paper-phantom-lumped.toml"))
        .unwrap()
        .replace("[schedule]", "[schedule]\nrefill_timed = \"velocity\"");
    let file = write(dir.path(), "timed-lumped.toml", &phantom);
    let out = cuffsim(&["check", &file], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("schedule.refill_timed") && err.contains("[veins]"),
        "{err}"
    );
}

/// The bundled calf study `name` run as `file` in `dir` (its summary and resolved.json) and
/// beside it `calf-sequential.toml`, the one-material, one-bone calf, as `one.toml` (its
/// summary; its outputs in `dir/out-one.toml`): the anatomy's effect is the difference.
fn beside_the_one_material_calf(dir: &Path, name: &str, file: &str) -> (Value, Value, Value) {
    let net = network();
    let (summary, resolved) = run(dir, file, &calf(name, &net, &[]));
    let (one, _) = run(dir, "one.toml", &calf("calf-sequential.toml", &net, &[]));
    (summary, resolved, one)
}

/// The sequential sleeve on the calf with its fibula (studies/calf-sequential-fibula.toml: a
/// rod of 5.5 mm of cortical bone beside the tibia) lands where docs/validation.md says, and
/// the rod stiffens the leg as a bone must: on the coarse mesh and two cycles each bladder's
/// own compliance falls by 12.6-14.7 % against the one-bone calf's (held to 4-40 %), while the
/// veins' figures move by at most 2.4 % (the peak velocity ratio; held to 0.8-7 %). A rod that
/// took no elements, or the tissue's material, would leave the compliance as it was and fail.
/// A softer rod spreads a bladder's load less far along the leg (the page's table): at 30 MPa
/// the ankle bladder's compliance is 2.5 % above the bone's (held to 0.8-7.5 %), and on the
/// large-strain tissue (neo-Hookean, the rod too, which does not converge at 17 GPa) the
/// expelled volume lands 0.33 % above the linear tissue's (held to 1 %). A fibula that slants
/// as the bone does lowers the compliances by a few per cent more and moves the veins' figures
/// by 1 % at most.
#[test]
fn the_fibula_stiffens_the_calf_and_lands_where_the_validation_page_says() {
    let dir = tempfile::tempdir().unwrap();
    let net = network();
    let (fibula, resolved, one) =
        beside_the_one_material_calf(dir.path(), "calf-sequential-fibula.toml", "fibula.toml");
    let rods = &resolved["tissue"]["rods"];
    assert_eq!(rods[0]["name"].as_str(), Some("fibula"), "{rods}");
    let own = |name: &str| -> Vec<f64> {
        let (_, rows) =
            crate::common::read_csv(&dir.path().join(format!("out-{name}/compliance.csv")));
        (rows.iter().enumerate())
            .map(|(k, r)| r[k + 1].parse().unwrap())
            .collect()
    };
    for (k, (c, c1)) in own("fibula.toml").iter().zip(own("one.toml")).enumerate() {
        let less = 1.0 - c / c1;
        println!(
            "bladder {}: compliance {less:.4} less with the fibula",
            k + 1
        );
        assert!(
            (0.04..0.40).contains(&less),
            "bladder {}: {less:.4} less",
            k + 1
        );
    }
    let (c, c1) = (&fibula["venous_clinical"], &one["venous_clinical"]);
    let f = |c: &Value, k: &str| c[k].as_f64().unwrap_or_else(|| panic!("{k}: {c}"));
    for (k, v) in [
        ("expelled_volume_ml", 33.13),
        ("refill_time_s", 14.34),
        ("volume_refill_time_s", 33.60),
        ("peak_velocity_ratio", 2.812),
        ("ejection_fraction", 0.647),
    ] {
        near(k, f(c, k), v, 0.02);
    }
    let faster = f(c, "peak_velocity_ratio") / f(c1, "peak_velocity_ratio") - 1.0;
    assert!((0.008..0.07).contains(&faster), "peak ratio {faster:+.4}");
    let soft =
        calf("calf-sequential-fibula.toml", &net, &[]).replacen("\"17000 MPa\"", "\"30 MPa\"", 1);
    let (linear, _) = run(dir.path(), "soft.toml", &soft);
    let softer = own("soft.toml")[0] / own("fibula.toml")[0] - 1.0;
    println!("ankle compliance at 30 MPa: {softer:+.4} against the bone's");
    assert!((0.008..0.075).contains(&softer), "{softer:+.4}");
    let large = soft.replacen(
        "model = \"fe\"",
        "model = \"fe\"\nmaterial = \"neo_hookean\"",
        1,
    );
    let (ls, _) = run(dir.path(), "ls.toml", &large);
    assert!(ls["large_strain"].is_object(), "a large-strain run");
    let e = |s: &Value| f(&s["venous_clinical"], "expelled_volume_ml");
    near("large-strain expelled", e(&ls), e(&linear), 0.01);
    // The fibula's slant (the page's "What is not modelled"): a `course` from (27, -2) mm at
    // the ankle to (28, -14) mm below the knee, 11 to 13 mm across.
    let slanting = calf("calf-sequential-fibula.toml", &net, &[]).replacen(
        STRAIGHT_FIBULA,
        &format!("{SLANTING_FIBULA},"),
        1,
    );
    let (slant, _) = run(dir.path(), "slant.toml", &slanting);
    let lower = (own("slant.toml").iter().zip(own("fibula.toml")))
        .map(|(s, c)| 1.0 - s / c)
        .collect::<Vec<f64>>();
    // Measured on the coarse mesh, two cycles: 1.13, 2.99 and 3.34 % lower, held to 0.7-1.3x.
    for (got, measured) in lower.iter().zip([0.0113, 0.0299, 0.0334]) {
        assert!((got / measured - 1.0).abs() < 0.3, "slanting: {lower:?}");
    }
    // The veins: expelled 0.03 % (held to 0.1 %), the peak ratio +1.0 % (held to 0.3-3 %).
    near("slanting expelled", e(&slant), e(&fibula), 0.001);
    let peak = |s: &Value| f(&s["venous_clinical"], "peak_velocity_ratio");
    let up = peak(&slant) / peak(&fibula) - 1.0;
    assert!((0.003..0.03).contains(&up), "slanting peak ratio {up:+.4}");
}

/// A rod that would not be the model's fibula is refused before anything runs, naming the key
/// (or the vein it would swallow) and what is wrong: over a vein, against the bone, a rod and a
/// layer at once, neither, too close to the skin, and a course given with a radius or an
/// offset, or slanting into the bone.
#[test]
fn bad_rods_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let study = calf("calf-sequential-fibula.toml", &network(), &[]);
    let slant = SLANTING_FIBULA;
    // The slanting fibula alone (in place of the radius and the offset) is a valid study.
    let slanting = study.replacen(STRAIGHT_FIBULA, &format!("{slant},"), 1);
    let file = write(dir.path(), "slanting.toml", &slanting);
    ok(&cuffsim(&["check", &file], dir.path()));
    let cases = [
        (
            (
                "offset = [\"27 mm\", \"-2 mm\"]",
                "offset = [\"22 mm\", \"-6 mm\"]",
            ),
            "veins.lines.points",
            "line `peroneal_2` leaves the tissue",
        ),
        (
            (
                "offset = [\"27 mm\", \"-2 mm\"]",
                "offset = [\"12 mm\", \"5 mm\"]",
            ),
            "tissue.regions.radius",
            "comes within 0.0 mm of the bone",
        ),
        (
            (
                "radius = \"5.5 mm\",",
                "radius = \"5.5 mm\", thickness = \"2 mm\",",
            ),
            "tissue.regions.radius",
            "a rod has a `radius` (or a `course`) instead",
        ),
        (
            ("radius = \"5.5 mm\", ", ""),
            "tissue.regions",
            "give its `thickness` or its `radius`",
        ),
        (
            ("radius = \"5.5 mm\", ", "radius = \"7 mm\", "),
            "tissue.regions.radius",
            "to the skin",
        ),
        // A rod with a course: not with a radius or an offset too, and clear of the bone at
        // every height (this one slants into the tibia at the knee).
        (
            (
                "radius = \"5.5 mm\", ",
                &format!("radius = \"5.5 mm\", {slant}, "),
            ),
            "tissue.regions.radius",
            "of a `radius` or of a `course`, not both",
        ),
        (
            ("radius = \"5.5 mm\", ", &format!("{slant}, ")),
            "tissue.regions.offset",
            "given with `course`",
        ),
        (
            (
                STRAIGHT_FIBULA,
                "course = [[\"0 mm\", \"5.5 mm\", \"27 mm\", \"-2 mm\"], [\"380 mm\", \"5.5 mm\", \"12 mm\", \"5 mm\"]],",
            ),
            "tissue.regions.course",
            "mm of the bone",
        ),
    ];
    for (k, ((from, to), key, message)) in cases.into_iter().enumerate() {
        assert!(study.contains(from), "case {k}");
        let file = write(
            dir.path(),
            &format!("rod{k}.toml"),
            &study.replacen(from, to, 1),
        );
        refused_run(dir.path(), &file, key, message, &format!("rod case {k}"));
    }
}

/// The sequential device on the large-strain tissue (`material = "neo_hookean"`, the same E and
/// nu) runs as the linear one does and lands beside it, as docs/validation.md says: the calf's
/// strain (up to 12 %) is where the two laws part only slightly, and the veins' figures are the
/// squeezed veins', not the tissue's.
#[test]
fn the_sequential_device_runs_on_the_large_strain_tissue() {
    let dir = tempfile::tempdir().unwrap();
    let text = calf(
        "calf-sequential.toml",
        &network(),
        &[(
            "model = \"fe\"",
            "model = \"fe\"\nmaterial = \"neo_hookean\"",
        )],
    );
    let (summary, _) = run(dir.path(), "ls.toml", &text);
    let c = &summary["venous_clinical"];
    let f = |k: &str| c[k].as_f64().unwrap_or_else(|| panic!("{k}: {c}"));
    assert!(summary["large_strain"].is_object(), "a large-strain run");
    near("expelled", f("expelled_volume_ml"), 33.0, 0.02);
    near("peak ratio", f("peak_velocity_ratio"), 2.79, 0.02);
    near("refill", f("refill_time_s"), 14.4, 0.02);
    near("volume refill", f("volume_refill_time_s"), 33.5, 0.02);
}

/// An optimisation of the volume an hour (as studies/optimise-volume-per-hour.toml, on the
/// coarse mesh with the rest alone free, 50 ms samples and three iterations) raises its figure
/// from the start's, and a single run of its optimized.toml gives the optimum's figure bit for
/// bit: the evaluations step the network on the shared reduction as a single run does.
#[test]
fn the_volume_per_hour_optimum_is_a_single_run_of_its_optimized_study() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "base.toml",
        &calf("calf-sequential.toml", &network(), &[]),
    );
    let opt = "[study]\nname = \"vph\"\nkind = \"optimize\"\n\n[optimize]\nbase = \"base.toml\"\nset = { \"solver.output_interval\" = \"50 ms\", \"output.frame_interval\" = \"0 s\" }\nmax_iterations = 3\n\n[[optimize.variables]]\npath = \"schedule.deflate\"\nfrom = \"10 s\"\nto = \"60 s\"\nstart = \"49 s\"\n\n[[optimize.venous]]\nvein = \"clinical\"\nfigure = \"expelled_per_hour_ml\"\ngoal = \"maximise\"\n\n[optimize.constraints]\nmax_contact_pressure = \"45 mmHg\"\n";
    write(dir.path(), "opt.toml", opt);
    ok(&cuffsim(
        &["run", "opt.toml", "--out", "res", "--quiet"],
        dir.path(),
    ));
    let read = |p: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(dir.path().join(p)).unwrap()).unwrap()
    };
    let summary = read("res/summary.json");
    let best = summary["venous"][0]["value"].as_f64().unwrap();
    let start = summary["venous"][0]["start"].as_f64().unwrap();
    let rest = summary["variables"][0]["value"].as_f64().unwrap();
    println!("volume an hour {start} -> {best} mL at a rest of {rest} s");
    assert!(best > 1.1 * start, "{start} -> {best}");
    assert!(rest < 49.0, "a shorter rest: {rest} s");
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
    let single = read("single/summary.json");
    let again = single["venous_clinical"]["expelled_per_hour_ml"]
        .as_f64()
        .unwrap();
    assert_eq!(again.to_bits(), best.to_bits(), "{again} vs {best}");
}

/// The thigh-length sleeve (studies/leg-thigh-sequential.toml on studies/networks/leg.toml,
/// the coarse mesh, two cycles, within 0.2 % of the bundled run) lands where
/// docs/validation.md says, and its figures fall in the published ranges the knee-length
/// sleeve's refill time misses: velocity augmentation within 2-4x (Kakkos et al. 2005; PMID
/// 16355089 up to 3.8x), the refill within 25 +- 2 x 4 s (PMID 16355089), the expelled volume
/// within 121 +- 2 x 68 mL. Against the knee-length sleeve (the page's figures, which
/// `the_devices_land_where_the_validation_page_says` holds) it expels more, peaks higher and
/// refills later: the thigh chamber squeezes the femoral vein and the thigh's veins as well.
/// With those veins taken out of the thigh's tissue (`outside_tissue = true` on the femoral,
/// great saphenous and thigh veins) the expelled volume fell from 39.6 to 30.7 mL and the
/// refill time from 20.6 to 14.1 s, and this test failed. The femur's own section (the
/// study's `bone_course`) moves the figures by under 1 % against the tibia's straight bone.
#[test]
fn the_thigh_length_sleeve_lands_where_the_validation_page_says() {
    let dir = tempfile::tempdir().unwrap();
    let net = repo().join("studies/networks/leg.toml");
    let (summary, _) = run(
        dir.path(),
        "thigh.toml",
        &calf("leg-thigh-sequential.toml", &net, &[]),
    );
    let c = &summary["venous_clinical"];
    let f = |k: &str| c[k].as_f64().unwrap_or_else(|| panic!("{k}: {c}"));
    let page = [
        ("expelled_volume_ml", 39.57),
        ("expelled_per_hour_ml", 2374.0),
        ("peak_velocity_ratio", 3.451),
        ("refill_time_s", 20.60),
        ("volume_refill_time_s", 26.45),
        ("ejection_fraction", 0.522),
        ("resting_volume_ml", 125.4),
        ("compression_volume_ml", 97.97),
        ("compression_volume_per_hour_ml", 5878.0),
    ];
    for (k, v) in page {
        near(k, f(k), v, 0.02);
    }
    let within = |what: &str, v: f64, lo: f64, hi: f64| {
        assert!(v >= lo && v <= hi, "{what}: {v} outside [{lo}, {hi}]");
    };
    within("augmentation", f("peak_velocity_ratio"), 2.0, 4.0);
    within("refill", f("refill_time_s"), 25.0 - 8.0, 25.0 + 8.0);
    within("expelled", f("expelled_volume_ml"), 0.0, 121.0 + 2.0 * 68.0);
    let in_all = f("compression_volume_ml");
    within("over the compression", in_all, 121.0 - 68.0, 121.0 + 68.0);
    // The knee-length sleeve's figures on the page.
    assert!(in_all > 91.32);
    assert!(f("expelled_volume_ml") > 32.86);
    assert!(f("peak_velocity_ratio") > 2.744);
    assert!(f("refill_time_s") > 14.33);
    // The tibia's straight bone continued through the thigh instead of the femur (the page:
    // within 1 %). Measured here: expelled -0.27 %, refill -0.88 %, ejection fraction -0.94 %,
    // each held to a third to three times that; the thigh chamber's contact 13.47 mmHg.
    let straight = calf("leg-thigh-sequential.toml", &net, &[]).replacen(
        FEMUR_COURSE,
        "bone_radius = \"11 mm\"\nbone_offset = [\"0 mm\", \"13.5 mm\"]",
        1,
    );
    let (one_bone, _) = run(dir.path(), "straight.toml", &straight);
    let s = &one_bone["venous_clinical"];
    for (k, measured) in [
        ("expelled_volume_ml", 0.0027),
        ("refill_time_s", 0.0088),
        ("ejection_fraction", 0.0094),
    ] {
        let lower = 1.0 - s[k].as_f64().unwrap() / f(k);
        assert!(
            lower > measured / 3.0 && lower < 3.0 * measured,
            "straight bone: {k} {lower:+.4} lower"
        );
    }
    let pc = one_bone["bladders"][2]["mean_pc_hold_mmhg"]
        .as_f64()
        .unwrap();
    near("straight bone: thigh contact", pc, 13.47, 0.01);
}

/// A bone course (`[tissue] bone_course`) that cannot be the leg's bone is refused before
/// anything runs, naming the key and what is wrong: with `bone_radius` too, one row, a row
/// of three lengths, heights out of order, and a femur too wide for the thigh above the knee.
#[test]
fn bad_bone_courses_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let net = repo().join("studies/networks/leg.toml");
    let study = calf("leg-thigh-sequential.toml", &net, &[]);
    let given = FEMUR_COURSE;
    assert!(study.contains(given));
    let cases = [
        (
            format!("bone_radius = \"11 mm\"\n{given}"),
            "tissue.bone_radius",
            "given with `bone_course`",
        ),
        (
            "bone_course = [[\"380 mm\", \"11 mm\", \"0 mm\", \"13.5 mm\"]]".to_string(),
            "tissue.bone_course",
            "at least 2 rows",
        ),
        (
            given.replace(
                "\"450 mm\", \"13.5 mm\", \"5 mm\"",
                "\"450 mm\", \"13.5 mm\"",
            ),
            "tissue.bone_course",
            "row 2 has 3 lengths",
        ),
        (
            given.replace("450 mm", "350 mm"),
            "tissue.bone_course",
            "z must increase",
        ),
        (
            given.replace("\"13.5 mm\", \"5 mm\"", "\"60 mm\", \"5 mm\""),
            "tissue.bone_course",
            "comes closer than 5 % of the radius",
        ),
    ];
    for (k, (to, key, message)) in cases.into_iter().enumerate() {
        let file = write(
            dir.path(),
            &format!("course{k}.toml"),
            &study.replacen(given, &to, 1),
        );
        refused_run(dir.path(), &file, key, message, &format!("course case {k}"));
    }
}

/// networks/leg.toml is networks/calf.toml below the knee: the same junctions and sinuses,
/// and every line but the four of the thigh the same, key for key.
#[test]
fn the_leg_network_is_the_calf_network_below_the_knee() {
    let (calf, leg) = (network_table("calf.toml"), network_table("leg.toml"));
    let thigh = [
        "femoral",
        "great_saphenous_thigh",
        "thigh_veins",
        "common_femoral",
    ];
    for key in calf.keys().filter(|k| *k != "lines") {
        assert_eq!(calf[key], leg[key], "veins.{key}");
    }
    let below = |t: &toml::Table| -> Vec<toml::Value> {
        (t["lines"].as_array().unwrap().iter())
            .filter(|l| !thigh.contains(&l["name"].as_str().unwrap()))
            .cloned()
            .collect()
    };
    assert_eq!(below(&calf), below(&leg));
    assert_eq!(
        below(&calf).len() + thigh.len(),
        calf["lines"].as_array().unwrap().len()
    );
    assert_eq!(
        calf["lines"].as_array().unwrap().len(),
        leg["lines"].as_array().unwrap().len()
    );
}

/// The sequential sleeve on the calf of skin, fat and muscle (studies/calf-sequential-layered
/// .toml: skin 1.5 mm at 150 kPa, fat 3 mm at 20 kPa, over the 30 kPa muscle) lands where
/// docs/validation.md says, and its layers move the figures from the one-material calf's by
/// as much as the page says: on the coarse mesh and two cycles, the expelled volume 0.41 %
/// lower (held within 3x of that, 0.14-1.2 %) and the refill earlier. The layers' own
/// mechanics are verified against the layered Lame solution and an independent Gmsh mesh
/// (docs/verification.md).
#[test]
fn the_layered_calf_lands_where_the_validation_page_says() {
    let dir = tempfile::tempdir().unwrap();
    let (layered, resolved, one) =
        beside_the_one_material_calf(dir.path(), "calf-sequential-layered.toml", "layered.toml");
    let layers = &resolved["tissue"]["skin_layers"];
    assert_eq!(layers.as_array().map(Vec::len), Some(2), "{layers}");
    let (c, c1) = (&layered["venous_clinical"], &one["venous_clinical"]);
    let f = |c: &Value, k: &str| c[k].as_f64().unwrap_or_else(|| panic!("{k}: {c}"));
    for (k, v) in [
        ("expelled_volume_ml", 32.71),
        ("refill_time_s", 14.23),
        ("volume_refill_time_s", 33.11),
        ("peak_velocity_ratio", 2.753),
        ("ejection_fraction", 0.639),
    ] {
        near(k, f(c, k), v, 0.02);
    }
    let less = 1.0 - f(c, "expelled_volume_ml") / f(c1, "expelled_volume_ml");
    assert!((0.0014..0.012).contains(&less), "expelled {less:e} lower");
    assert!(f(c, "refill_time_s") < f(c1, "refill_time_s"));
}
