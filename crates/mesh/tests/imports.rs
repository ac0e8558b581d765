//! Limb surfaces (OBJ/STL) and Gmsh meshes: the shipped files read back to the geometry they
//! were made from, and broken surfaces are refused with the reason.

use cuffsim_mesh::gmsh::{footprint_areas_m2, read_gmsh};
use cuffsim_mesh::surface::{AxisChoice, MAP_ANGLES, limb_from_surface};
use cuffsim_mesh::{CrossSection, FaceKind, LimbGeometry};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn meshes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../meshes")
}

/// An OBJ text from vertices and (0-based) triangles.
fn obj(v: &[[f64; 3]], t: &[[usize; 3]]) -> String {
    let mut s = String::new();
    for p in v {
        writeln!(s, "v {} {} {}", p[0], p[1], p[2]).unwrap();
    }
    for f in t {
        writeln!(s, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1).unwrap();
    }
    s
}

/// A closed prism over a counter-clockwise outline in the xy plane, z from 0 to `h`, with the
/// caps made of the given (counter-clockwise) triangles of outline vertices.
fn prism(outline: &[[f64; 2]], cap: &[[usize; 3]], h: f64) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let n = outline.len();
    let mut v: Vec<[f64; 3]> = outline.iter().map(|p| [p[0], p[1], 0.0]).collect();
    v.extend(outline.iter().map(|p| [p[0], p[1], h]));
    let mut t = Vec::new();
    for i in 0..n {
        let (a, b) = (i, (i + 1) % n);
        t.push([a, b, b + n]);
        t.push([a, b + n, a + n]);
    }
    for c in cap {
        t.push([c[0], c[2], c[1]]);
        t.push([c[0] + n, c[1] + n, c[2] + n]);
    }
    (v, t)
}

/// A faceted cylinder (radius r, length h, m facets) as a prism over a regular polygon.
fn cylinder(r: f64, h: f64, m: usize, shift: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let outline: Vec<[f64; 2]> = (0..m)
        .map(|k| {
            let t = 2.0 * PI * k as f64 / m as f64;
            [r * t.cos(), r * t.sin()]
        })
        .collect();
    let cap: Vec<[usize; 3]> = (1..m - 1).map(|k| [0, k, k + 1]).collect();
    let (mut v, t) = prism(&outline, &cap, h);
    for p in &mut v {
        for i in 0..3 {
            p[i] += shift[i];
        }
    }
    (v, t)
}

fn refused(text: &str, ext: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("limb.{ext}"));
    std::fs::write(&path, text).unwrap();
    limb_from_surface(&path, 1e-3, AxisChoice::Principal)
        .unwrap_err()
        .to_string()
}

#[test]
fn the_shipped_cylinder_obj_is_the_phantom_and_its_axis_is_found() {
    let (map, report) = limb_from_surface(
        &meshes().join("phantom-cylinder.obj"),
        1e-3,
        AxisChoice::Principal,
    )
    .unwrap();
    // 512 facets: the polygon lies between R cos(pi / 512) and R.
    let r = 0.055;
    assert!((report.length_m - 0.2).abs() < 1e-12, "{report:?}");
    assert!(
        report.radius_range_m[0] >= r * (PI / 512.0).cos() - 1e-9
            && report.radius_range_m[1] <= r + 1e-9,
        "{report:?}"
    );
    assert!((report.axis[2] - 1.0).abs() < 1e-9, "{report:?}");
    // Volume and area of the polygonal prism, exactly.
    let m = 512.0;
    let poly = 0.5 * m * r * r * (2.0 * PI / m).sin();
    assert!(
        (report.volume_m3 / (poly * 0.2) - 1.0).abs() < 1e-9,
        "{report:?}"
    );
    let perimeter = m * 2.0 * r * (PI / m).sin();
    assert!((report.area_m2 / (perimeter * 0.2 + 2.0 * poly) - 1.0).abs() < 1e-9);
    assert_eq!(map.radius_m.len(), map.n_z * MAP_ANGLES);
}

#[test]
fn the_shipped_calf_stl_matches_the_two_lobe_leg_it_was_made_from() {
    // make_meshes.py wrote the leg from cuffsim's own two-lobe formula; read back, the
    // sampled skin lies on it to within the STL's facets (240 around, 5 mm rings).
    let (map, report) =
        limb_from_surface(&meshes().join("calf-leg.stl"), 1e-3, AxisChoice::Principal).unwrap();
    let leg = LimbGeometry {
        section: CrossSection {
            aspect: 0.9,
            lobe_height: 0.15,
            ..CrossSection::circle()
        },
        ..LimbGeometry::tapered(vec![[0.0, 0.035], [0.2, 0.05], [0.3, 0.045]], 0.3, None)
    };
    // Tilted by 0.14 degrees, the ends are trimmed by a fraction of a millimetre.
    assert!((report.length_m - 0.3).abs() < 1e-3, "{report:?}");
    // The principal axis of an asymmetric leg is tilted a little from the file's z: use the
    // file's axis through its origin for the comparison.
    let (map_z, _) = limb_from_surface(
        &meshes().join("calf-leg.stl"),
        1e-3,
        AxisChoice::Given {
            direction: [0.0, 0.0, 1.0],
            point_m: Some([0.0, 0.0, 0.0]),
        },
    )
    .unwrap();
    let mut worst: f64 = 0.0;
    for iz in 1..map_z.n_z - 1 {
        let z = 0.3 * iz as f64 / (map_z.n_z - 1) as f64;
        for it in 0..MAP_ANGLES {
            let theta = 2.0 * PI * it as f64 / MAP_ANGLES as f64;
            let rel = map_z.radius_at(theta, z) / leg.skin_radius(theta, z) - 1.0;
            worst = worst.max(rel.abs());
        }
    }
    println!(
        "calf STL vs two-lobe formula: worst radius mismatch {:.2e}; principal axis {:?}",
        worst, report.axis
    );
    assert!(worst < 2e-3, "{worst}");
    assert!(map.n_z > 200);
}

#[test]
fn open_inverted_self_intersecting_and_non_star_shaped_surfaces_are_refused() {
    let (v, mut t) = cylinder(50.0, 200.0, 64, [0.0; 3]);
    // Closed and outward: accepted.
    let dir = tempfile::tempdir().unwrap();
    let ok = dir.path().join("ok.obj");
    std::fs::write(&ok, obj(&v, &t)).unwrap();
    limb_from_surface(&ok, 1e-3, AxisChoice::Principal).unwrap();

    let inverted: Vec<[usize; 3]> = t.iter().map(|f| [f[0], f[2], f[1]]).collect();
    let e = refused(&obj(&v, &inverted), "obj");
    assert!(e.contains("is inverted"), "{e}");

    let mut flipped_one = t.clone();
    flipped_one[5] = [t[5][0], t[5][2], t[5][1]];
    let e = refused(&obj(&v, &flipped_one), "obj");
    assert!(e.contains("not consistently oriented"), "{e}");

    t.remove(7);
    let e = refused(&obj(&v, &t), "obj");
    assert!(e.contains("is open: 3 edges"), "{e}");

    // Two closed cylinders that overlap: each edge is fine, the triangles cross.
    let (v1, t1) = cylinder(50.0, 200.0, 64, [0.0; 3]);
    let (v2, t2) = cylinder(20.0, 100.0, 32, [40.0, 0.0, 50.0]);
    let mut v = v1;
    let base = v.len();
    v.extend(v2);
    let mut t = t1;
    t.extend(t2.iter().map(|f| f.map(|i| i + base)));
    let e = refused(&obj(&v, &t), "obj");
    assert!(e.contains("is self-intersecting"), "{e}");

    // A U-shaped section: rays from the axis cross the skin more than once.
    let u = [
        [-30.0, -30.0],
        [30.0, -30.0],
        [30.0, -20.0],
        [30.0, 30.0],
        [20.0, 30.0],
        [20.0, -20.0],
        [-20.0, -20.0],
        [-20.0, 30.0],
        [-30.0, 30.0],
        [-30.0, -20.0],
    ];
    let cap = [
        [0, 1, 2],
        [0, 2, 5],
        [0, 5, 6],
        [0, 6, 9],
        [2, 3, 4],
        [2, 4, 5],
        [6, 7, 8],
        [6, 8, 9],
    ];
    let (v, t) = prism(&u, &cap, 300.0);
    let e = refused(&obj(&v, &t), "obj");
    assert!(e.contains("is not star-shaped"), "{e}");

    let e = refused("solid nothing\nendsolid nothing\n", "stl");
    assert!(
        e.contains("no triangles") || e.contains("cannot read"),
        "{e}"
    );
    let e = refused("", "ply");
    assert!(e.contains(".obj or .stl"), "{e}");
}

#[test]
fn the_shipped_gmsh_mesh_has_three_layers_six_footprints_and_the_phantom_volume() {
    let m = read_gmsh(&meshes().join("three-layer-limb.msh"), 1.0).unwrap();
    assert_eq!(m.region_names.len(), 3);
    for name in ["skin", "fat", "muscle"] {
        assert!(
            m.region_names.iter().any(|n| n == name),
            "{:?}",
            m.region_names
        );
    }
    assert_eq!(m.mesh.footprints, 6);
    let (r, rb, l) = (0.055, 0.015, 0.2);
    // Each band's area on the curved faces is 2 pi R L / 6 to the faces' accuracy.
    for a in footprint_areas_m2(&m.mesh) {
        let exact = 2.0 * PI * r * l / 6.0;
        assert!((a / exact - 1.0).abs() < 1e-4, "{a} vs {exact}");
    }
    // Volumes per layer (straight-sided tetrahedra: a little under the exact annuli).
    let mut vol = [0.0; 3];
    for (e, t) in m.mesh.tets.iter().enumerate() {
        let x: Vec<[f64; 3]> = t[..4].iter().map(|&i| m.mesh.nodes[i]).collect();
        let d = |i: usize| [0, 1, 2].map(|k| x[i][k] - x[0][k]);
        let (a, b, c) = (d(1), d(2), d(3));
        let v = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]))
            / 6.0;
        assert!(v > 0.0, "element {e} is inverted");
        vol[m.mesh.regions[e] as usize] += v;
    }
    let annulus = |r0: f64, r1: f64| PI * (r1 * r1 - r0 * r0) * l;
    for (k, name) in m.region_names.iter().enumerate() {
        let exact = match name.as_str() {
            "skin" => annulus(0.05, r),
            "fat" => annulus(0.04, 0.05),
            _ => annulus(rb, 0.04),
        };
        assert!(
            (vol[k] / exact - 1.0).abs() < 5e-3,
            "{name}: {} vs {exact}",
            vol[k]
        );
    }
    // Every boundary face is labelled: bone, ends, or a footprint (the bands tile the skin).
    for f in &m.mesh.faces {
        assert!(
            !matches!(f.kind, FaceKind::Skin { footprint: None }),
            "unlabelled face {f:?}"
        );
    }
}

#[test]
fn broken_gmsh_files_are_refused_with_the_reason() {
    let text = std::fs::read_to_string(meshes().join("three-layer-limb.msh")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, s: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, s).unwrap();
        read_gmsh(&p, 1.0).unwrap_err().to_string()
    };
    let e = write("v2.msh", &text.replacen("4.1 0 8", "2.2 0 8", 1));
    assert!(e.contains("MSH version 2.2"), "{e}");
    let e = write("bin.msh", &text.replacen("4.1 0 8", "4.1 1 8", 1));
    assert!(e.contains("binary"), "{e}");
    let e = write("group.msh", &text.replacen("\"bone\"", "\"femur\"", 1));
    assert!(e.contains("surface group `femur`"), "{e}");
    let cut = &text[..text.len() / 2];
    let e = write("cut.msh", cut);
    assert!(e.contains("has no $End") || e.contains("ends early"), "{e}");
}
