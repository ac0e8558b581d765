//! The foot pump end to end (`studies/foot-pump.toml` on `studies/networks/foot.toml`): a
//! pad under the sole, on a lumped sole, pressing the plantar veins (a sinus pressed by a
//! bladder, `veins.sinuses.bladder`) below the calf's network. Its clinical figures against
//! docs/validation.md, the published orderings of Br J Surg 1993;80:198 (pressure, rate and
//! duration of the compression), and the new keys' bad input. Each run takes about 2.5 s.
//! The same pump on the foot's own FE tissue (`studies/foot-pump-fe.toml` on
//! `studies/networks/foot-fe.toml`), linear and large-strain, against the same page.

use crate::common::{bundled_coarse, cuffsim, network_table, refused_run, repo, run, write};
use serde_json::Value;
use std::path::Path;

/// The bundled study `name` with `edits` as `bundled_coarse` takes them, its network file
/// named by its absolute path (`network`).
fn on_network(name: &str, network: &Path, edits: &[(&str, &str)]) -> String {
    let file = format!("file = \"{}\"", network.display());
    let mut all: Vec<(&str, &str)> = vec![("file = ", &file)];
    all.extend_from_slice(edits);
    bundled_coarse(name, &all)
}

/// `studies/foot-pump.toml` (the lumped sole has no mesh to coarsen) on `network`.
fn foot(network: &Path, edits: &[(&str, &str)]) -> String {
    on_network("foot-pump.toml", network, edits)
}

fn network() -> std::path::PathBuf {
    repo().join("studies/networks/foot.toml")
}

/// The summary of `edits` on the bundled foot pump, on `network`.
fn summary_on(dir: &Path, name: &str, network: &Path, edits: &[(&str, &str)]) -> Value {
    run(dir, name, &foot(network, edits)).0
}

/// The clinical figures of the last cycle of `edits` on the bundled foot pump.
fn clinical(dir: &Path, name: &str, edits: &[(&str, &str)]) -> Value {
    summary_on(dir, name, &network(), edits)["venous_clinical"].clone()
}

/// The bundled network with `from` replaced by `to` in the `[[veins.*]]` entry named `entry`.
fn network_with(dir: &Path, entry: &str, from: &str, to: &str) -> std::path::PathBuf {
    edited_network(dir, &network(), entry, from, to)
}

/// The network file `base` with `from` replaced by `to` in the `[[veins.*]]` entry named
/// `entry`, written to `dir/<entry>.toml` (`base` may be that file).
fn edited_network(
    dir: &Path,
    base: &Path,
    entry: &str,
    from: &str,
    to: &str,
) -> std::path::PathBuf {
    let text = std::fs::read_to_string(base).unwrap();
    let at = text.find(&format!("name = \"{entry}\"")).unwrap();
    let i = at + text[at..].find(from).unwrap();
    let path = dir.join(format!("{entry}.toml"));
    std::fs::write(
        &path,
        format!("{}{to}{}", &text[..i], &text[i + from.len()..]),
    )
    .unwrap();
    path
}

/// `a` within `tol` (relative) of `b`.
fn near(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a / b - 1.0).abs() < tol, "{what}: {a} against {b}");
}

fn f(c: &Value, k: &str) -> f64 {
    c[k].as_f64().unwrap_or_else(|| panic!("{k}: {c}"))
}

/// The rise of the measured vein's flow at its peak over its resting flow, mL/s: (peak -
/// resting velocity) x the resting area, the area from the resting flow over the resting
/// velocity. The common femoral vein's area moves by under 0.1 % through a cycle (its least
/// area ratio 1.192 against 1.193 at rest), so this is the peak flow rise the duplex studies
/// report to that.
fn peak_flow_rise_ml_s(c: &Value) -> f64 {
    let area_cm2 = f(c, "resting_outflow_ml_s") / f(c, "resting_velocity_cm_s");
    (f(c, "peak_velocity_cm_s") - f(c, "resting_velocity_cm_s")) * area_cm2
}

/// The foot pump lands where docs/validation.md says, and its figures move with the pad's
/// pressure, the rate and the duration of the compression as Br J Surg 1993;80:198 found in
/// 20 legs: the peak flow rise grows from 50 to 125 to 200 mmHg (published 9.1, 13.4 and
/// 15.1 mL/s; the model 5.3, 17.9 and 29.9), is higher at 3 compressions a minute than at 6
/// (published 14.8 against 10.1 mL/s; the model 18.8 against 14.6), and does not change from
/// 3 s of compression to 1 s (published: no significant change; the model -1.5 %, held to
/// 4.5 %). If the pad's pressure did not reach the plantar veins, the three pressures would
/// give one figure and the ordering would fail.
#[test]
fn the_foot_pump_lands_where_the_validation_page_says() {
    let dir = tempfile::tempdir().unwrap();
    let summary = summary_on(dir.path(), "base.toml", &network(), &[]);
    let base = &summary["venous_clinical"];
    // The figures docs/validation.md gives (10 cycles, 10 ms samples), each held to 3x its
    // change from 10 to 5 ms samples or 50 to 100 stations, whichever is larger (0.6 % for
    // the volumes, 1.5 % for the peak).
    for (k, v, tol) in [
        ("expelled_volume_ml", 8.32, 0.018),
        ("emptied_volume_ml", 21.36, 0.018),
        ("peak_velocity_cm_s", 17.87, 0.045),
        ("peak_velocity_ratio", 4.55, 0.045),
        ("resting_velocity_cm_s", 3.93, 0.003),
        ("ejection_fraction", 0.198, 0.018),
        ("resting_volume_ml", 107.9, 0.003),
        ("volume_refill_time_s", 15.49, 0.006),
    ] {
        near(f(base, k), v, tol, k);
    }
    assert_eq!(f(base, "refill_time_s"), 0.0, "{base}");
    let pc = summary["bladders"][0]["mean_pc_hold_mmhg"]
        .as_f64()
        .unwrap();
    near(pc, 86.7, 1e-3, "the pad's contact pressure, mmHg");
    // Br J Surg 1993: the peak flow rise against the pad's pressure, ordered as published.
    let pressure = |p: &str| format!("set_pressure = \"{p}\"");
    let rise_at = |name: &str, p: &str| {
        let c = clinical(dir.path(), name, &[("set_pressure", &pressure(p))]);
        peak_flow_rise_ml_s(&c)
    };
    let rises = [
        rise_at("p50.toml", "50 mmHg"),
        rise_at("p125.toml", "125 mmHg"),
        rise_at("p200.toml", "200 mmHg"),
    ];
    for (got, page) in rises.iter().zip([5.3, 17.9, 29.9]) {
        near(*got, page, 0.045, "peak flow rise, mL/s");
    }
    assert!(rises[0] < rises[1] && rises[1] < rises[2], "{rises:?}");
    // Three a minute against six, and 1 s of compression against 3 s.
    let six = clinical(
        dir.path(),
        "six.toml",
        &[("deflate", "deflate = \"7 s\""), ("cycles", "cycles = 20")],
    );
    let (r3, r6) = (peak_flow_rise_ml_s(base), peak_flow_rise_ml_s(&six));
    near(r3, 18.8, 0.045, "3 a minute, mL/s");
    near(r6, 14.6, 0.045, "6 a minute, mL/s");
    assert!(r3 > 1.1 * r6, "3 a minute {r3} mL/s, 6 a minute {r6} mL/s");
    let short = clinical(
        dir.path(),
        "short.toml",
        &[
            ("hold", "hold = \"0.6 s\""),
            ("deflate", "deflate = \"19 s\""),
        ],
    );
    let r1 = peak_flow_rise_ml_s(&short);
    assert!(
        (r1 / r3 - 1.0).abs() < 0.045,
        "1 s {r1} mL/s, 3 s {r3} mL/s"
    );
    // Delis et al.: the foot pump at 180 mmHg, against the calf devices' volumes on the page.
    let at180 = clinical(
        dir.path(),
        "p180.toml",
        &[("set_pressure", &pressure("180 mmHg"))],
    );
    near(f(&at180, "expelled_volume_ml"), 8.96, 0.018, "180 mmHg, mL");
}

/// What the page says the foot pump hinges on moves it as the page says: the plantar veins'
/// outlet resistance (3 -> 6 mmHg s/mL: the peak flow rise at 50, 125 and 200 mmHg +3.3,
/// +11.1 and +19.4 mL/s, still growing 5.9x) and the foot's venules' stiffness (1000 -> 600
/// Pa: the expelled volume 2.7 % lower).
#[test]
fn what_the_foot_pump_hinges_on_moves_it_as_the_page_says() {
    let dir = tempfile::tempdir().unwrap();
    let slower = network_with(
        dir.path(),
        "plantar_veins",
        "\"3 mmHg s/mL\"",
        "\"6 mmHg s/mL\"",
    );
    let rises: Vec<f64> = ["50 mmHg", "125 mmHg", "200 mmHg"]
        .iter()
        .map(|p| {
            let edit = format!("set_pressure = \"{p}\"");
            let name = format!("r6-{}.toml", &p[..3]);
            let c = &summary_on(dir.path(), &name, &slower, &[("set_pressure", &edit)]);
            peak_flow_rise_ml_s(&c["venous_clinical"])
        })
        .collect();
    for (got, page) in rises.iter().zip([3.3, 11.1, 19.4]) {
        near(*got, page, 0.045, "peak flow rise at 6 mmHg s/mL, mL/s");
    }
    near(
        rises[2] / rises[0],
        5.9,
        0.045,
        "its growth from 50 to 200 mmHg",
    );
    let softer = network_with(dir.path(), "plantar_venules", "\"1000 Pa\"", "\"600 Pa\"");
    let c = &summary_on(dir.path(), "k600.toml", &softer, &[])["venous_clinical"];
    near(
        f(c, "expelled_volume_ml"),
        8.32 * (1.0 - 0.027),
        0.006,
        "600 Pa venules, mL",
    );
}

/// `networks/foot.toml` is `networks/calf.toml` but for the foot: the plantar veins' sinus,
/// the foot's venules filling it, and the posterior tibial veins drawing from it instead of
/// from venules of their own. Every other key of every line, junction and sinus is the same.
#[test]
fn the_foot_network_is_the_calf_network_above_the_ankle() {
    let (calf, foot) = (network_table("calf.toml"), network_table("foot.toml"));
    for key in calf.keys().filter(|k| *k != "lines" && *k != "sinuses") {
        assert_eq!(calf[key], foot[key], "veins.{key}");
    }
    let named = |t: &toml::Table, list: &str, skip: &[&str]| -> Vec<toml::Value> {
        (t[list].as_array().unwrap().iter())
            .filter(|l| !skip.contains(&l["name"].as_str().unwrap()))
            .cloned()
            .collect()
    };
    let foot_only = ["plantar_veins", "plantar_venules"];
    assert_eq!(
        named(&calf, "sinuses", &[]),
        named(&foot, "sinuses", &foot_only)
    );
    let tibial = ["posterior_tibial_1_lower", "posterior_tibial_2"];
    let lines = |t: &toml::Table| named(t, "lines", &foot_only);
    let (calf_lines, foot_lines) = (lines(&calf), lines(&foot));
    assert_eq!(calf_lines.len(), foot_lines.len());
    for (c, f) in calf_lines.iter().zip(&foot_lines) {
        let (mut c, mut f) = (c.as_table().unwrap().clone(), f.as_table().unwrap().clone());
        if tibial.contains(&c["name"].as_str().unwrap()) {
            assert_eq!(f.remove("from").unwrap().as_str(), Some("plantar_veins"));
            assert!(c.remove("inlet_pressure").is_some() && c.remove("inlet_resistance").is_some());
        }
        assert_eq!(c, f);
    }
}

/// `networks/foot-fe.toml` is `networks/foot.toml` but where the veins lie: the plantar veins
/// at a point in the foot's sole instead of under the pad's contact pressure, and every other
/// line and sinus beyond the modelled foot (`outside_tissue = true`; the calf's sinuses lose
/// their points in the calf, and the calf's lines are moved 200 mm along the axis, beyond the
/// ball of the foot). Every other key is the same.
#[test]
fn the_fe_foot_network_is_the_foot_network_but_where_the_veins_lie() {
    let (foot, fe) = (network_table("foot.toml"), network_table("foot-fe.toml"));
    for key in foot.keys().filter(|k| *k != "lines" && *k != "sinuses") {
        assert_eq!(foot[key], fe[key], "veins.{key}");
    }
    let entries = |t: &toml::Table, list: &str| -> Vec<toml::Table> {
        (t[list].as_array().unwrap().iter())
            .map(|e| e.as_table().unwrap().clone())
            .collect()
    };
    let outside = Some(&toml::Value::Boolean(true));
    let (foot_sinuses, fe_sinuses) = (entries(&foot, "sinuses"), entries(&fe, "sinuses"));
    assert_eq!(foot_sinuses.len(), fe_sinuses.len());
    for (mut a, mut b) in foot_sinuses.into_iter().zip(fe_sinuses) {
        if a["name"].as_str() == Some("plantar_veins") {
            assert_eq!(a.remove("bladder").and_then(|b| b.as_integer()), Some(1));
            let point = b.remove("point").unwrap();
            assert_eq!(point.as_array().map(|p| p.len()), Some(3));
        } else {
            assert!(a.remove("point").is_some(), "{a:?}");
            assert_eq!(b.remove("outside_tissue").as_ref(), outside, "{b:?}");
        }
        assert_eq!(a, b);
    }
    let (foot_lines, fe_lines) = (entries(&foot, "lines"), entries(&fe, "lines"));
    assert_eq!(foot_lines.len(), fe_lines.len());
    // The calf's veins are drawn 200 mm on along the axis, beyond the ball of the foot.
    let shifted = |points: &toml::Value, dz_mm: f64| -> Vec<[String; 3]> {
        (points.as_array().unwrap().iter())
            .map(|p| {
                let mm = |c: usize| {
                    let text = p[c].as_str().unwrap().strip_suffix(" mm").unwrap();
                    text.parse::<f64>().unwrap() + if c == 2 { dz_mm } else { 0.0 }
                };
                [0, 1, 2].map(|c| format!("{:.3}", mm(c)))
            })
            .collect()
    };
    for (mut a, mut b) in foot_lines.into_iter().zip(fe_lines) {
        a.remove("outside_tissue");
        assert_eq!(b.remove("outside_tissue").as_ref(), outside, "{b:?}");
        let dz = if a["name"].as_str() == Some("plantar_venules") {
            0.0
        } else {
            200.0
        };
        let (pa, pb) = (a.remove("points").unwrap(), b.remove("points").unwrap());
        assert_eq!(shifted(&pa, dz), shifted(&pb, 0.0), "{a:?}");
        assert_eq!(a, b);
    }
}

/// `studies/foot-pump-fe.toml` on the coarse mesh, on `network`.
fn foot_fe(network: &Path, edits: &[(&str, &str)]) -> String {
    on_network("foot-pump-fe.toml", network, edits)
}

/// The foot pump on the foot's own FE tissue lands where docs/validation.md says (the default
/// mesh's figures; the coarse mesh here is within 0.1 % of them for the volumes and 0.4 % for
/// the peak): the sole carries 92 % of the pad's contact pressure to the plantar veins, which
/// empty almost whole either way, so the expelled volume is within 1.5 % of the lumped sole's
/// and the peak velocity 6 % below it. The large-strain tissue moves the expelled volume by
/// -0.5 % (-0.3 % on the coarse mesh). The peak flow rise grows 5.9x from 50 to 200 mmHg, as
/// the lumped sole's 5.7x (published 1.7x). Moved to the dorsum over the bones (y = +22 mm), where
/// little of the pad's pressure reaches, the plantar veins expel 5.93 mL and the test fails.
#[test]
fn the_foot_pump_on_the_foot_s_own_tissue_lands_where_the_validation_page_says() {
    let dir = tempfile::tempdir().unwrap();
    let network = repo().join("studies/networks/foot-fe.toml");
    let (summary, resolved) = run(dir.path(), "fe.toml", &foot_fe(&network, &[]));
    let c = &summary["venous_clinical"];
    // Held as the lumped sole's figures are (3x their change from 10 to 5 ms samples or 50 to
    // 100 stations, that page's), and 2 % more for the mesh.
    for (k, v, tol) in [
        ("expelled_volume_ml", 8.20, 0.018),
        ("compression_volume_ml", 24.09, 0.018),
        ("emptied_volume_ml", 21.42, 0.018),
        ("peak_velocity_ratio", 4.26, 0.045),
        ("ejection_fraction", 0.932, 0.018),
        ("resting_volume_ml", 22.97, 0.003),
        ("resting_velocity_cm_s", 3.93, 0.003),
    ] {
        near(f(c, k), v, tol, k);
    }
    assert_eq!(f(c, "refill_time_s"), 0.0, "{c}");
    assert!(c["volume_refill_time_s"].is_null(), "{c}");
    let pc = summary["bladders"][0]["mean_pc_hold_mmhg"]
        .as_f64()
        .unwrap();
    near(pc, 88.66, 0.004, "the pad's contact pressure, mmHg");
    assert!(
        summary["warnings"]
            .to_string()
            .contains("largest tissue strain is 23")
    );
    // The limb's venous volume is the foot's: the plantar veins alone, at their resting
    // volume by their own law (the calf's veins and sinuses are beyond the foot).
    let nodes = resolved["veins"]["nodes"].as_array().unwrap();
    let outside = nodes.iter().filter(|n| n["outside_tissue"] == true).count();
    assert_eq!(outside, 2, "the calf's two sinuses: {nodes:?}");
    // The pressure the sole carries to the plantar veins' centre: a line through it reads the
    // tissue's mean pressure at its stations (the flow does not change it: one-way coupling).
    let venules = "[[\"-10 mm\", \"-30 mm\", \"-80 mm\"], [\"-10 mm\", \"-10 mm\", \"-5 mm\"]]";
    let through = "[[\"0 mm\", \"-12 mm\", \"30 mm\"], [\"0 mm\", \"-12 mm\", \"150 mm\"]]";
    let probe = edited_network(dir.path(), &network, "plantar_venules", venules, through);
    let inside = "outside_tissue = false";
    let probe = edited_network(
        dir.path(),
        &probe,
        "plantar_venules",
        "outside_tissue = true",
        inside,
    );
    let cycle = [("cycles", "cycles = 1")];
    run(dir.path(), "probe-run.toml", &foot_fe(&probe, &cycle));
    let csv = dir.path().join("out-probe-run.toml/veins_flow.csv");
    let (header, rows) = crate::common::read_csv(&csv);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (t, vein, station, ext) = (
        col("time_s"),
        col("vein"),
        col("station"),
        col("external_pa"),
    );
    // Stations 25 and 26 of 50 straddle z = 90 mm; the hold is from 0.4 to 3 s.
    let held: Vec<f64> = (rows.iter())
        .filter(|r| r[vein] == "plantar_venules" && (r[station] == "25" || r[station] == "26"))
        .filter(|r| (1.0..=2.9).contains(&r[t].parse::<f64>().unwrap()))
        .map(|r| r[ext].parse::<f64>().unwrap() / 133.322)
        .collect();
    assert!(!held.is_empty());
    let mean = held.iter().sum::<f64>() / held.len() as f64;
    near(
        mean / pc,
        0.916,
        0.01,
        "the plantar veins' share of the contact pressure",
    );
    // The peak flow rise at 50, 130 and 200 mmHg: ordered, and growing as the lumped sole's.
    let rise_at = |name: &str, p: &str| {
        let edit = format!("set_pressure = \"{p}\"");
        let (summary, _) = run(
            dir.path(),
            name,
            &foot_fe(&network, &[("set_pressure", &edit)]),
        );
        peak_flow_rise_ml_s(&summary["venous_clinical"])
    };
    let rises = [
        rise_at("fe50.toml", "50 mmHg"),
        peak_flow_rise_ml_s(c),
        rise_at("fe200.toml", "200 mmHg"),
    ];
    for (got, page) in rises.iter().zip([4.8, 17.3, 28.3]) {
        near(*got, page, 0.045, "FE foot: peak flow rise, mL/s");
    }
    near(
        rises[2] / rises[0],
        5.9,
        0.045,
        "FE foot: its growth from 50 to 200 mmHg",
    );
    // Large strain: the same pump on the neo-Hookean tissue.
    let large = [(
        "model = \"fe\"",
        "model = \"fe\"\nmaterial = \"neo_hookean\"",
    )];
    let (ls, _) = run(dir.path(), "large.toml", &foot_fe(&network, &large));
    let cl = &ls["venous_clinical"];
    near(
        f(cl, "expelled_volume_ml") / f(c, "expelled_volume_ml"),
        1.0 - 0.0033,
        0.001,
        "large strain",
    );
    near(
        f(cl, "peak_velocity_ratio"),
        4.18,
        0.045,
        "large strain: peak ratio",
    );
}

/// The sinus' `bladder` key and veins on a lumped tissue: each bad input a located error
/// (exit 2, nothing written).
#[test]
fn a_sinus_pressed_by_a_bladder_is_checked_by_key() {
    let dir = tempfile::tempdir().unwrap();
    let bundled = std::fs::read_to_string(network()).unwrap();
    let sinus = "name = \"plantar_veins\"\nbladder = 1 ";
    assert!(bundled.contains(sinus));
    // (the sinus' line in the network becomes), the key, a word of the message.
    let cases = [
        (
            "name = \"plantar_veins\"\nbladder = 2 ",
            "veins.sinuses.bladder",
            "bladder 2 is not one of the study's 1",
        ),
        (
            "name = \"plantar_veins\"\nbladder = 0 ",
            "veins.sinuses.bladder",
            "numbered from 1",
        ),
        (
            "name = \"plantar_veins\"\nbladder = 1\npoint = [\"0 mm\", \"0 mm\", \"0 mm\"] ",
            "veins.sinuses.point",
            "not both",
        ),
        (
            "name = \"plantar_veins\"\n#",
            "veins.sinuses.point",
            "needs a `point` in the tissue, or the `bladder`",
        ),
        // A sinus beyond the modelled tissue is pressed by nothing.
        (
            "name = \"plantar_veins\"\noutside_tissue = true\nbladder = 1 ",
            "veins.sinuses.bladder",
            "is `outside_tissue`, so nothing presses it",
        ),
        (
            "name = \"plantar_veins\"\noutside_tissue = true\npoint = [\"0 mm\", \"-24 mm\", \"60 mm\"] ",
            "veins.sinuses.point",
            "drop its `point` and `bladder`",
        ),
        // On a lumped tissue a bladder that presses no sinus would press nothing.
        (
            "name = \"plantar_veins\"\npoint = [\"0 mm\", \"-24 mm\", \"60 mm\"] ",
            "veins.sinuses.bladder",
            "bladder 1 presses none",
        ),
    ];
    for (k, (to, key, message)) in cases.into_iter().enumerate() {
        let net = dir.path().join(format!("net{k}.toml"));
        std::fs::write(&net, bundled.replacen(sinus, to, 1)).unwrap();
        let file = write(dir.path(), &format!("bad{k}.toml"), &foot(&net, &[]));
        let err = refused_run(dir.path(), &file, key, message, &format!("case {k}"));
        assert!(err.contains(&format!("net{k}.toml:")), "case {k}: {err}");
    }
}

/// A vein that chokes (u/c > 1, past the 1D model's range) makes the network's Newton step
/// fail: the run exits 1, writes nothing, and names the vein, how collapsed it was and how
/// fast its blood ran. The foot's venules at 20 Pa do so as the plantar veins refill after a
/// 50 mmHg squeeze; at the calf veins' 200 Pa they stay below their wave speed, collapsed to a
/// quarter of their area (docs/validation.md, the foot pump).
#[test]
fn a_vein_that_chokes_is_named_when_the_flow_fails() {
    let dir = tempfile::tempdir().unwrap();
    let squeeze = [("set_pressure", "set_pressure = \"50 mmHg\"")];
    let calf_like = network_with(dir.path(), "plantar_venules", "\"1000 Pa\"", "\"200 Pa\"");
    let summary = summary_on(dir.path(), "calf-like.toml", &calf_like, &squeeze);
    let venules = (summary["venous_return"].as_array().unwrap().iter())
        .find(|v| v["name"] == "plantar_venules")
        .unwrap();
    let f = |k: &str| venules[k].as_f64().unwrap();
    near(
        f("min_area_ratio"),
        0.234,
        0.02,
        "200 Pa: the venules' narrowest",
    );
    near(
        f("max_speed_index"),
        0.653,
        0.02,
        "200 Pa: the venules' fastest u/c",
    );
    let soft = network_with(dir.path(), "plantar_venules", "\"1000 Pa\"", "\"20 Pa\"");
    let file = write(dir.path(), "soft.toml", &foot(&soft, &squeeze));
    let out = cuffsim(&["run", &file, "--no-rerun", "--out", "never"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(!dir.path().join("never").exists());
    for said in [
        "the vein network could not be stepped past t = 20.0",
        "line `plantar_venules` had collapsed to 0.000 of its rest area",
        "a choked vein (u/c > 1) is past the 1D model's range",
        "rerun on finer samples (`solver.output_interval`)",
    ] {
        assert!(err.contains(said), "{said}: {err}");
    }
}

/// The pad as a refill sensor (`refill_timed = "pressure"`), sealed once it has vented: its
/// pressure rises as the plantar veins refill under it, and presses them back. After a long
/// rest (60 s) the flow through the plantar veins is steady, and a steady flow through
/// resistances sets the same pressures whatever presses a compartment: the plantar veins are
/// back at their resting pressure p_rest, and hold the volume their law gives against the
/// pad's plateau contact pressure, K [x^n1 - x^-n2] = p_rest - pc, x = V / V0. Both sides by
/// hand from the resolved law and summary.json's `refill_timed.sensing` (the footprint sees
/// the plantar veins alone, whole: at rest it sees their resting volume). Measured 4.4e-6 off;
/// held to 2e-5. Without the pressing back the plateau is not a two-way one: the pad's
/// rise would be 73 mmHg, not 20.
#[test]
fn a_sealed_pad_and_the_plantar_veins_settle_where_the_sinus_law_says() {
    let dir = tempfile::tempdir().unwrap();
    let (summary, resolved) = run(
        dir.path(),
        "sensed.toml",
        &foot(
            &network(),
            &[
                (
                    "deflate = ",
                    "deflate = \"60 s\"\nrefill_timed = \"pressure\"",
                ),
                ("cycles = ", "cycles = 1"),
            ],
        ),
    );
    let sensing = &summary["refill_timed"]["sensing"];
    let law = (resolved["veins"]["nodes"].as_array().unwrap().iter())
        .find(|n| n["name"] == "plantar_veins")
        .map(|n| n["kind"]["Sinus"].clone())
        .unwrap();
    let (k, n1, n2, v0) = (
        f(&law, "stiffness_pa"),
        f(&law, "n1"),
        f(&law, "n2"),
        f(&law, "volume0_m3") * 1e6,
    );
    let transmural = |v: f64| k * ((v / v0).powf(n1) - (v / v0).powf(-n2));
    let seen: Vec<f64> = (sensing["seen_volume_ml"].as_array().unwrap().iter())
        .map(|v| v.as_f64().unwrap())
        .collect();
    let p_rest = transmural(seen[0]);
    let pc = f(sensing, "plateau_contact_mmhg") * 133.322_387_415;
    let (mut lo, mut hi) = (1e-3 * v0, 10.0 * v0);
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        if transmural(mid) < p_rest - pc {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    near(
        seen[2],
        (lo * hi).sqrt(),
        2e-5,
        "the plantar veins at the plateau",
    );
    assert_eq!(sensing["bladder"], 1);
    assert!(
        f(sensing, "rise_mmhg") < 0.5 * f(sensing, "one_way_rise_mmhg"),
        "{sensing}"
    );
}

/// An optimisation of a refill-timed study times each design by its own probe: maximising
/// the volume an hour over the pad's pressure (50-200 mmHg) with the cycle timed by the
/// plethysmograph, the optimum's figure is a single run's of its optimized.toml, bit for bit.
#[test]
fn a_refill_timed_optimisation_is_a_single_run_of_its_optimum() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = foot(
        &network(),
        &[(
            "deflate = ",
            "deflate = \"40 s\"\nrefill_timed = \"volume\"",
        )],
    );
    write(d, "base.toml", &base);
    let opt = "[study]\nname = \"o\"\nkind = \"optimize\"\n\n[optimize]\nbase = \"base.toml\"\n\
               set = { \"schedule.cycles\" = 2 }\nmax_iterations = 4\n\n\
               [[optimize.variables]]\npath = \"schedule.set_pressure\"\nfrom = \"50 mmHg\"\n\
               to = \"200 mmHg\"\nstart = \"100 mmHg\"\n\n[[optimize.venous]]\n\
               vein = \"clinical\"\nfigure = \"expelled_per_hour_ml\"\ngoal = \"maximise\"\n";
    write(d, "opt.toml", opt);
    crate::common::ok(&cuffsim(&["run", "opt.toml", "--out", "res", "--quiet"], d));
    let read = |p: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(p)).unwrap()).unwrap()
    };
    let best = f(&read("res/summary.json")["venous"][0], "value");
    crate::common::ok(&cuffsim(
        &[
            "run",
            "res/optimized.toml",
            "--out",
            "single",
            "--quiet",
            "--no-rerun",
        ],
        d,
    ));
    let single = read("single/summary.json");
    assert!(
        single["refill_timed"].is_object(),
        "the optimum is refill-timed"
    );
    let again = f(&single["venous_clinical"], "expelled_per_hour_ml");
    assert_eq!(again.to_bits(), best.to_bits(), "{again} vs {best}");
}
