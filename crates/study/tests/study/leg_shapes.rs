//! Leg shapes against the built-in cylinder: the phantom given as an OBJ surface, as a Gmsh
//! mesh, and as three identical tissue layers must reproduce the compliance of cuffsim's own
//! one-region mesh, and cuffsim's mesh with skin layers the layered Gmsh mesh (each test
//! prints what it measured).

use cuffsim_study::resolve::resolve_str;
use cuffsim_tissue::FeTissue;
use cuffsim_tissue::TissueModel;
use std::path::{Path, PathBuf};

fn studies() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies")
}

/// A study in `studies/` with `edits` (old, new) applied to its text, resolved as if it were
/// a file in `studies/` (relative paths resolve from there).
fn study(name: &str, edits: &[(&str, &str)]) -> FeTissue {
    let path = studies().join(name);
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (old, new) in edits {
        assert!(text.contains(old), "{name} has no `{old}`");
        text = text.replacen(old, new, 1);
    }
    let tissue = resolve_str(&path, &text).unwrap().tissue;
    match tissue.fe() {
        Some(fe) => fe.clone(),
        None => panic!("{name}: not an FE tissue: {tissue:?}"),
    }
}

fn compliance(fe: &FeTissue) -> Vec<f64> {
    let unit = fe.reduce_at_unit_modulus(false).unwrap();
    unit.compliance_at_modulus(fe.reference_modulus_pa())
}

/// Largest |a_ij - b_ij| relative to the largest diagonal entry of b, and the largest
/// relative difference of the diagonals.
fn differences(a: &[f64], b: &[f64]) -> (f64, f64) {
    let n = (b.len() as f64).sqrt() as usize;
    let scale = (0..n).map(|i| b[i * n + i]).fold(0.0, f64::max);
    let entry = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / scale)
        .fold(0.0, f64::max);
    let diagonal = (0..n)
        .map(|i| (a[i * n + i] / b[i * n + i] - 1.0).abs())
        .fold(0.0, f64::max);
    (entry, diagonal)
}

/// The paper phantom as cuffsim meshes it (default preset).
fn builtin_phantom() -> Vec<f64> {
    compliance(&study("paper-phantom.toml", &[]))
}

#[test]
fn a_cylinder_given_as_an_obj_surface_reproduces_the_builtin_cylinder_within_1_percent() {
    let obj = study(
        "paper-phantom.toml",
        &[
            (
                "radius = \"55 mm\"",
                "surface = \"../meshes/phantom-cylinder.obj\"\nsurface_unit = \"mm\"",
            ),
            (
                "length = \"200 mm\"                    # paper: length 200 mm",
                "",
            ),
        ],
    );
    assert!(obj.geometry.surface.is_some());
    let (a, b) = (compliance(&obj), builtin_phantom());
    let (entry, diagonal) = differences(&a, &b);
    println!(
        "OBJ cylinder vs built-in, default preset: largest entry difference {:.3} % of C_max, largest diagonal difference {:.3} %",
        entry * 100.0,
        diagonal * 100.0
    );
    assert!(entry < 0.01 && diagonal < 0.01, "{entry} {diagonal}");
}

/// The three-layer study with every layer given the phantom's material (50 kPa, 0.45).
fn gmsh_phantom() -> FeTissue {
    study(
        "three-layer-limb.toml",
        &[
            (
                "youngs_modulus = \"150 kPa\"",
                "youngs_modulus = \"50 kPa\"",
            ),
            ("youngs_modulus = \"20 kPa\"", "youngs_modulus = \"50 kPa\""),
        ],
    )
}

#[test]
fn the_shipped_gmsh_mesh_matches_the_builtin_mesh_within_2_percent() {
    let gmsh = gmsh_phantom();
    let imported = gmsh.imported.as_ref().unwrap();
    assert_eq!(imported.mesh.region_names.len(), 3);
    assert!(imported.materials.iter().all(|m| *m == gmsh.material));
    let (a, b) = (compliance(&gmsh), builtin_phantom());
    let (entry, diagonal) = differences(&a, &b);
    println!(
        "Gmsh mesh ({} tets) vs cuffsim's default mesh: largest entry difference {:.3} % of C_max, largest diagonal difference {:.3} %",
        imported.mesh.mesh.tets.len(),
        entry * 100.0,
        diagonal * 100.0
    );
    assert!(entry < 0.02 && diagonal < 0.02, "{entry} {diagonal}");
}

/// A smoke test: three layers of one material are the one-region problem by construction
/// (the same elements, and equal materials share their pressures), so this checks only that
/// the region bookkeeping of an imported mesh adds nothing. The real multi-material check is
/// `two_material_cylinder_matches_the_layered_lame_solution` (crates/fem/tests/fem/lame.rs).
#[test]
fn smoke_three_layers_of_one_material_equal_the_one_region_limb() {
    let layered = gmsh_phantom();
    // The same mesh with every element in one region and one material.
    let imported = layered.imported.as_ref().unwrap();
    let mut one = (*imported.mesh).clone();
    one.mesh.regions.iter_mut().for_each(|r| *r = 0);
    one.region_names = vec!["tissue".into()];
    let single = FeTissue {
        imported: Some(cuffsim_tissue::ImportedTissue {
            mesh: std::sync::Arc::new(one),
            materials: vec![layered.material],
        }),
        ..layered.clone()
    };
    let (a, b) = (compliance(&layered), compliance(&single));
    let (entry, diagonal) = differences(&a, &b);
    println!(
        "three identical layers vs one region: largest entry difference {entry:.2e} of C_max, diagonal {diagonal:.2e}"
    );
    assert!(entry < 1e-9 && diagonal < 1e-9, "{entry} {diagonal}");
    // And the layers do matter when they differ: the shipped study's stiff skin and soft fat.
    let shipped = study("three-layer-limb.toml", &[]);
    let c = compliance(&shipped);
    let (entry, _) = differences(&c, &b);
    println!(
        "shipped layers (150 / 20 / 50 kPa) vs one 50 kPa region: {:.1} % of C_max",
        entry * 100.0
    );
    assert!(entry > 0.05, "{entry}");
}

/// C of a study's 3D tissue at its reference modulus under a given ordering, with the
/// factor's size.
fn compliance_ordered(fe: &FeTissue, ordering: cuffsim_fem::Ordering) -> (Vec<f64>, usize) {
    let options = cuffsim_fem::ReductionOptions {
        ordering,
        formulation: fe.formulation,
        ..cuffsim_fem::ReductionOptions::default()
    };
    let mesh = fe.tet_mesh().unwrap();
    let c = cuffsim_fem::compliance(&mesh, &fe.materials(), &fe.supports, &options).unwrap();
    (c.c_m3_pa, c.stats.factor_values)
}

/// Ordering the corner graph instead of the node graph permutes the same linear
/// system, so C must not change beyond rounding; and the factor must stay within 15 % of the
/// node graph's (measured: +6.7 % on the phantom, displacement form; a regression to AMD-like
/// fill would be +60 %).
#[test]
fn the_corner_graph_ordering_leaves_the_compliance_unchanged() {
    let phantom = study(
        "paper-phantom.toml",
        &[("[tissue]", "[tissue]\nformulation = \"displacement\"")],
    );
    for (name, fe) in [
        ("phantom", phantom),
        ("three-layer", study("three-layer-limb.toml", &[])),
    ] {
        let (corner, corner_values) = compliance_ordered(&fe, cuffsim_fem::Ordering::Metis);
        let (nodes, node_values) = compliance_ordered(&fe, cuffsim_fem::Ordering::MetisNodes);
        let (entry, diagonal) = differences(&corner, &nodes);
        let growth = corner_values as f64 / node_values as f64 - 1.0;
        println!(
            "{name}: corner graph vs node graph: largest entry difference {entry:.1e} of C_max, \
             diagonal {diagonal:.1e}; factor values {corner_values} vs {node_values} ({:+.1} %)",
            growth * 100.0
        );
        assert!(
            entry < 1e-10 && diagonal < 1e-10,
            "{name}: {entry} {diagonal}"
        );
        assert!(growth < 0.15, "{name}: factor grew by {growth}");
    }
}

/// cuffsim's own mesh with skin layers against an independent mesh of the same layered
/// limb: the paper phantom with a skin of 5 mm at 150 kPa and fat of 10 mm at 20 kPa over the
/// 50 kPa gel (`[[tissue.regions]]` with `thickness`), against the shipped Gmsh mesh of
/// studies/three-layer-limb.toml, whose volume groups are those layers (made by Gmsh's own
/// mesher, meshes/make_meshes.py). Measured: 0.68 % of C_max on the entries and on the
/// diagonal (the one-region meshes differ by up to 2 %, above); held to 2 %. Without the
/// layers (the one-region 50 kPa phantom) the difference is 14.8 %.
#[test]
fn skin_layers_on_cuffsims_mesh_match_the_layered_gmsh_mesh() {
    let layered = study(
        "paper-phantom.toml",
        &[(
            "top_end = \"sliding\"",
            "top_end = \"sliding\"\nregions = [\n  { name = \"skin\", thickness = \"5 mm\", youngs_modulus = \"150 kPa\" },\n  { name = \"fat\", thickness = \"10 mm\", youngs_modulus = \"20 kPa\" },\n]",
        )],
    );
    assert_eq!(layered.geometry.skin_layers_m, vec![0.005, 0.010]);
    assert_eq!(layered.materials().len(), 3);
    let own = compliance(&layered);
    let gmsh = compliance(&study("three-layer-limb.toml", &[]));
    let (entry, diagonal) = differences(&own, &gmsh);
    let (one_region, _) = differences(&builtin_phantom(), &gmsh);
    println!(
        "skin layers on cuffsim's mesh vs the layered Gmsh mesh: {:.2} % of C_max, diagonal {:.2} %; \
         without the layers {:.1} %",
        entry * 100.0,
        diagonal * 100.0,
        one_region * 100.0
    );
    assert!(entry < 0.02 && diagonal < 0.02, "{entry} {diagonal}");
    assert!(one_region > 0.1, "{one_region}");
}

/// A vein reads the soft tissue's stress, never a rod's: on the calf with its fibula (coarse
/// mesh) a point just outside the fibula's circle but inside an element the mesh gives the
/// rod passes the geometric check of a study's points (`LimbGeometry::contains_m`), and the
/// tissue refuses it when it is read, naming the rod; a point in the muscle is read. The point
/// is found by hand: a corner of a rod element at least 1 mm outside the circle, moved a fifth
/// of the way towards the element's centroid (inside the straight-sided tetrahedron).
#[test]
fn a_station_in_a_rods_elements_is_refused_by_name() {
    use cuffsim_tissue::stations::{StationError, StationTissue};
    let fe = study(
        "calf-sequential-fibula.toml",
        &[("mesh = \"default\"", "mesh = \"coarse\"")],
    );
    let rod = fe.geometry.rods[0];
    let mesh = fe.tet_mesh().unwrap();
    let off = |p: [f64; 3]| (p[0] - rod.offset_m[0]).hypot(p[1] - rod.offset_m[1]);
    let inside_rod_element = (mesh.tets.iter().zip(&mesh.regions))
        .filter(|(_, r)| **r == 1)
        .find_map(|(t, _)| {
            let corners: Vec<[f64; 3]> = t[..4].iter().map(|&n| mesh.nodes[n]).collect();
            let centroid: [f64; 3] =
                std::array::from_fn(|c| corners.iter().map(|p| p[c]).sum::<f64>() / 4.0);
            let far = corners.iter().find(|p| off(**p) > rod.radius_m + 1e-3)?;
            let p: [f64; 3] = std::array::from_fn(|c| 0.8 * far[c] + 0.2 * centroid[c]);
            (off(p) > rod.radius_m && p[2] > 0.01 && p[2] < 0.37).then_some(p)
        })
        .expect("a rod element reaching a millimetre beyond the circle");
    assert!(fe.geometry.contains_m(inside_rod_element));
    let unit = fe.reduce_at_unit_modulus(false).unwrap();
    let tissue = StationTissue::linear_at_modulus(&fe, &unit, fe.reference_modulus_pa());
    let muscle = [-0.02, -0.02, 0.2];
    assert!(tissue.per_pascal(&[&[muscle]], 3).is_ok());
    match tissue.per_pascal(&[&[muscle], &[muscle, inside_rod_element]], 3) {
        Err(StationError::InRod { line, station, rod }) => {
            assert_eq!((line, station, rod.as_str()), (1, 1, "fibula"));
        }
        other => panic!("not refused: {other:?}"),
    }
}
