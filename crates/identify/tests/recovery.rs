//! Recovery of known orifice parameters from the synthetic records in `tests/data/` (made by an
//! independent RK4 integrator, see `tests/data/make_orifice_records.py`).

use cuffsim_identify::{DischargeRecord, Setup, fit};
use cuffsim_pneumatics::IsoReference;
use std::path::PathBuf;

const P_ATM: f64 = 101_325.0;

fn record(name: &str) -> DischargeRecord {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut time_s = Vec::new();
    let mut chamber_pa = Vec::new();
    for line in text.lines().skip(1) {
        let (t, p) = line.split_once(',').unwrap();
        time_s.push(t.parse().unwrap());
        chamber_pa.push(P_ATM + p.parse::<f64>().unwrap());
    }
    DischargeRecord {
        time_s,
        chamber_pa,
        other_pa: None,
    }
}

fn setup(known_c: Option<f64>) -> Setup {
    Setup {
        volume_m3: 0.25e-3,
        temperature_k: 293.15,
        gas_constant_j_kg_k: 287.05,
        p_atm_pa: P_ATM,
        reference: IsoReference::default(),
        laminar_ratio: 0.999,
        known_conductance_m3_s_pa: known_c,
    }
}

#[test]
fn choked_discharge_without_noise_recovers_c_b_m() {
    let f = fit(&record("orifice-discharge-300kpa.csv"), &setup(None)).unwrap();
    let o = &f.output_error;
    assert!(f.has_choked_points);
    assert!((o.critical_ratio.value - 0.42).abs() < 1e-3, "{o:?}");
    assert!((o.subsonic_index.value - 0.55).abs() < 1e-3, "{o:?}");
    assert!(
        (o.sonic_conductance_m3_s_pa.value - 1.2e-9).abs() < 1e-3 * 1.2e-9,
        "{o:?}"
    );
    // The paper's quick estimate is the starting point, and rougher.
    assert!((f.quick.critical_ratio - 0.42).abs() < 0.1, "{:?}", f.quick);
    assert!(o.residual_rms_pa < 1.0, "{o:?}");
}

#[test]
fn choked_discharge_with_noise_recovers_b_and_m_within_tolerance() {
    let f = fit(&record("orifice-discharge-300kpa-noisy.csv"), &setup(None)).unwrap();
    let o = &f.output_error;
    assert!((o.critical_ratio.value - 0.42).abs() < 0.02, "{o:?}");
    assert!((o.subsonic_index.value - 0.55).abs() < 0.05, "{o:?}");
    // The residual is the noise (sigma = 500 Pa), and the interval covers the truth.
    assert!((o.residual_rms_pa - 500.0).abs() < 25.0, "{o:?}");
    assert!(
        o.critical_ratio.ci95_low < 0.42 && 0.42 < o.critical_ratio.ci95_high,
        "{o:?}"
    );
    assert!(
        o.subsonic_index.ci95_low < 0.55 && 0.55 < o.subsonic_index.ci95_high,
        "{o:?}"
    );
}

#[test]
fn subsonic_discharge_with_known_c_recovers_b_and_m() {
    for (name, tol_b, tol_m) in [
        ("orifice-discharge-45kpa.csv", 1e-3, 1e-3),
        ("orifice-discharge-45kpa-noisy.csv", 0.02, 0.05),
    ] {
        let f = fit(&record(name), &setup(Some(1.2e-9))).unwrap();
        let o = &f.output_error;
        assert!(!f.has_choked_points, "{name}");
        assert!(
            (o.critical_ratio.value - 0.42).abs() < tol_b,
            "{name}: {o:?}"
        );
        assert!(
            (o.subsonic_index.value - 0.55).abs() < tol_m,
            "{name}: {o:?}"
        );
    }
}

#[test]
fn subsonic_discharge_without_c_is_refused() {
    let e = fit(&record("orifice-discharge-45kpa.csv"), &setup(None)).unwrap_err();
    assert!(e.to_string().contains("no choked points"), "{e}");
}
