//! Veins on a large-strain tissue: a station's external pressure is the reduced
//! model's mean pressure -tr(sigma)/3 at the station, in the model's equilibrium under the
//! sample's contact pressures. The run reads the state from the response's surface of the
//! reduced coordinates (a cycle's thousands of samples in a second); this test solves the
//! model's equilibrium itself at recorded samples across the cycle (Newton on the reduced
//! unknowns, `ReducedModel::equilibrium`, no surface) and compares. The stress at a point
//! against full-order static solves is `cuffsim-fem`s `tests/fem/reduced.rs`.

use cuffsim_study::resolve_str;
use cuffsim_tissue::stations::StationTissue;
use cuffsim_tissue::venous::ResolvedVeins;
use cuffsim_tissue::venous::{run_on_tissue, sleeve_cycles_with_compression};
use std::path::Path;

/// `studies/venous-return.toml` on the coarse section with the neo-Hookean law of the same
/// E and nu (no retardation: a hyperelastic law refuses it).
fn study() -> cuffsim_study::ResolvedStudy {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies/venous-return.toml");
    let text: Vec<String> = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("retardation_time"))
        .map(|l| match l.split('=').next().unwrap_or("").trim() {
            "mesh" => "mesh = \"coarse\"".to_string(),
            "model" => format!("{l}\nmaterial = \"neo_hookean\""),
            _ => l.to_string(),
        })
        .collect();
    resolve_str(&p, &text.join("\n")).unwrap()
}

#[test]
fn a_stations_external_pressure_is_the_large_strain_models_mean_pressure_there() {
    let study = study();
    let large_strain = study.tissue.large_strain().unwrap();
    let (tissue, _) = cuffsim_tissue::reduced_tissue(&study, false).unwrap();
    let network = study.network(tissue);
    let (traj, run) =
        cuffsim_tissue::large_strain::cycle::run(large_strain, &network, &study.solver).unwrap();
    let (model, response) = (run.model, run.response);
    let veins: &ResolvedVeins = study.veins.as_ref().unwrap();
    let tissue = StationTissue::LargeStrain {
        fe: large_strain.tissue(),
        model: &model,
        response: std::borrow::Cow::Borrowed(&response),
    };
    let runs = run_on_tissue(
        &tissue,
        veins,
        &traj,
        &sleeve_cycles_with_compression(&study.bladders, &traj.time_s),
    )
    .unwrap();
    let (mut worst, mut peak, mut checked) = (0.0f64, 0.0f64, 0);
    for (line, (_, series)) in veins.lines.iter().zip(&runs.lines) {
        let probes: Vec<_> = (model.probes(&line.stations_m).unwrap())
            .into_iter()
            .map(Option::unwrap)
            .collect();
        let rows = series.time_s.len();
        for r in (0..rows).step_by(rows / 25) {
            let t = series.time_s[r];
            let k = traj.time_s.iter().position(|&s| s == t).unwrap();
            let loads: Vec<f64> = (traj.bladders.iter())
                .map(|b| b.pc_pa[k].max(0.0))
                .collect();
            let q = model.equilibrium(&loads, None).unwrap().q;
            for (probe, row) in probes.iter().zip(&series.rows[r]) {
                let s = model.stress_at(probe, &q).unwrap();
                let by_hand = -(s[0] + s[1] + s[2]) / 3.0;
                worst = worst.max((row[2] - by_hand).abs());
                peak = peak.max(by_hand.abs());
                checked += 1;
            }
        }
    }
    println!(
        "{checked} station samples, peak {peak:.1} Pa, largest difference {:.2e} of it",
        worst / peak
    );
    assert!(checked > 4000 && peak > 1000.0, "{checked} {peak}");
    // The surface of q against Newton: measured 2.0e-5 of the peak (degree 4), held to 3x.
    assert!(worst < 6e-5 * peak, "{worst} {peak}");
}
