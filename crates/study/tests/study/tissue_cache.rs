//! The tissue layer's one cache over study files: runs that share a unit problem share one
//! factorisation and take the same bits a single run does, and large-strain runs share a
//! reduced model exactly when their laws stand in the same ratios to the base modulus.

use cuffsim_dynamics::Tissue;
use cuffsim_study::ResolvedStudy;
use cuffsim_tissue::Reductions;
use cuffsim_tissue::large_strain::shared::ModelKey;
use std::path::Path;

fn bundled(name: &str, edits: &[(&str, &str)]) -> ResolvedStudy {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../studies")
        .join(name);
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (a, b) in edits {
        text = text.replace(a, b);
    }
    cuffsim_study::resolve_str(&path, &text).unwrap()
}

#[test]
fn one_factorisation_per_unit_problem_and_the_single_run_bits() {
    let coarse = ("mesh = \"default\"", "mesh = \"coarse\"");
    let soft = bundled("paper-phantom.toml", &[coarse]);
    let stiff = bundled(
        "paper-phantom.toml",
        &[
            coarse,
            ("youngs_modulus = \"50 kPa\"", "youngs_modulus = \"80 kPa\""),
        ],
    );
    let mut cache = Reductions::new();
    assert!(
        cache.prepare(&soft).unwrap(),
        "a new unit problem is factorised"
    );
    assert!(!cache.prepare(&stiff).unwrap(), "another E shares it");
    assert_eq!(cache.len(), 1);
    for study in [&soft, &stiff] {
        let (single, _) = cuffsim_tissue::reduced_tissue(study, false).unwrap();
        let shared = cache.tissue(study).unwrap();
        let bits = |t: &Tissue| {
            t.compliance_m3_pa
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            bits(&shared),
            bits(&single),
            "the cache's C equals a single run's"
        );
    }
    // A lumped study needs nothing factorised and gets its springs.
    let lumped = bundled("paper-phantom-lumped.toml", &[]);
    assert!(!cache.prepare(&lumped).unwrap());
    let springs = cache.tissue(&lumped).unwrap();
    let n = lumped.bladders.len();
    for (i, b) in lumped.bladder_inputs.iter().enumerate() {
        for j in 0..n {
            let c = springs.compliance_m3_pa[i * n + j];
            let by_hand = if i == j {
                b.area_m2 / b.tissue_stiffness_pa_m.unwrap()
            } else {
                0.0
            };
            assert!((c - by_hand).abs() <= 1e-15 * by_hand.abs(), "C[{i}][{j}]");
        }
    }
    // Another mesh is another unit problem, not prepared yet.
    let finer = bundled(
        "paper-phantom.toml",
        &[("mesh = \"default\"", "mesh = \"fine\"")],
    );
    assert!(cache.tissue(&finer).is_none());
}

/// `studies/three-layer-limb.toml` (skin, fat and muscle from a Gmsh mesh, the coarse one) on
/// the neo-Hookean law with base modulus `base_kpa` and the regions' moduli `regions_kpa`
/// (None: the region is not listed and takes the base modulus), its mesh from `assets` as
/// a sweep's cases take it.
fn three_layer(
    assets: &cuffsim_study::Assets,
    base_kpa: f64,
    regions_kpa: [Option<f64>; 3],
) -> ResolvedStudy {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies/three-layer-limb.toml");
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("three-layer-limb.msh", "three-layer-limb-coarse.msh");
    let mut out = Vec::new();
    for line in text.lines() {
        let region = ["skin", "fat", "muscle"]
            .iter()
            .position(|r| line.trim_start().starts_with(&format!("{{ name = \"{r}\"")));
        if line.starts_with("youngs_modulus = \"50 kPa\"") {
            out.push(format!(
                "youngs_modulus = \"{base_kpa} kPa\"\nmaterial = \"neo_hookean\""
            ));
        } else if let Some(r) = region {
            if let Some(e) = regions_kpa[r] {
                let name = ["skin", "fat", "muscle"][r];
                out.push(format!(
                    "  {{ name = \"{name}\", youngs_modulus = \"{e} kPa\", poisson_ratio = 0.45 }},"
                ));
            }
        } else {
            out.push(line.to_string());
        }
    }
    cuffsim_study::resolve_str_with(&file, &out.join("\n"), assets)
        .unwrap_or_else(|e| panic!("{e}"))
}

fn key(study: &ResolvedStudy) -> ModelKey {
    ModelKey::of(study.tissue.large_strain().expect("a large-strain tissue"))
}

/// A shared large-strain model over a multi-region mesh is keyed by every region's law at
/// unit base modulus: the same ratios between the regions and the base (every modulus
/// doubled, or a region that takes the base modulus) are one model read at another load
/// scale; another ratio, or the same regions under another base, is another model (the
/// load scale E_ref / E is the base's, so it would read the wrong tissue).
#[test]
fn a_multi_region_model_is_keyed_by_every_regions_ratio_to_the_base() {
    let assets = cuffsim_study::Assets::default();
    let base = key(&three_layer(
        &assets,
        50.0,
        [Some(150.0), Some(20.0), Some(50.0)],
    ));
    let doubled = key(&three_layer(
        &assets,
        100.0,
        [Some(300.0), Some(40.0), Some(100.0)],
    ));
    assert!(base == doubled, "equal ratios share one model");
    let muscle_at_base = key(&three_layer(
        &assets,
        100.0,
        [Some(300.0), Some(40.0), None],
    ));
    assert!(
        base == muscle_at_base,
        "an unlisted region follows the base"
    );
    let fat = key(&three_layer(
        &assets,
        50.0,
        [Some(150.0), Some(40.0), Some(50.0)],
    ));
    assert!(base != fat, "another fat-to-base ratio");
    let other_base = key(&three_layer(
        &assets,
        80.0,
        [Some(150.0), Some(20.0), Some(50.0)],
    ));
    assert!(
        base != other_base,
        "the same regions under another base modulus"
    );
    let muscle_follows = key(&three_layer(&assets, 80.0, [Some(150.0), Some(20.0), None]));
    assert!(
        base != muscle_follows,
        "the muscle follows the base, the others do not"
    );
}
