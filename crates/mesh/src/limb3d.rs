//! The structured 3D limb mesher: cross-section, z-layers, prisms split into tetrahedra.

use crate::geometry::{Footprint, LimbGeometry};
use crate::{BoundaryFace, FaceKind, MeshError, TET_EDGES, TetMesh};
use std::collections::HashMap;
use std::f64::consts::PI;

/// A node of the cross-section: angle about the limb axis and radial parameter t in [0, 1]
/// (0 at the axis or the bone, 1 on the skin).
#[derive(Debug, Clone, Copy)]
struct SectionNode {
    theta: f64,
    t: f64,
}

struct Section {
    nodes: Vec<SectionNode>,
    tris: Vec<[usize; 3]>,
    /// The tissue region of each triangle: 0 below the skin layers, k in the k-th from the skin.
    regions: Vec<u32>,
}

/// How the layers of an interval grade towards one of its ends, weakest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Grading {
    /// Uniform layers up to the end.
    None,
    /// The skin, the limb's ends, taper knots and footprint edges under
    /// [`EdgeGrading::Linear`]: layers of h/2 there growing by 1.5 up to h.
    Surface,
    /// A footprint's edge inside the limb under [`EdgeGrading::LargeStrain`]: layers of 0.15 h
    /// there growing by 3 up to h.
    BandEdge,
}

/// How the layers grade towards a footprint's edge inside the limb, where the pressure jumps
/// and the displacement is singular along the edge's circle on the skin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EdgeGrading {
    /// Layers of h/2 at the edge growing by 1.5, as at the limb's ends: the linear compliance
    /// of the paper phantom at the default preset is then 0.11 % below its converged value on
    /// the diagonal and 1.2 % on neighbouring bands' entries (`LargeStrain` grading leaves the
    /// edges' elements flat, which costs it: 0.18 % and 2.1 %).
    #[default]
    Linear,
    /// Layers of 0.15 h at the edge growing by 3, the middle of a band up to 1.1 h: the tissue
    /// beside a band is drawn in and strained most at its edges, and at large strain the volume
    /// converges only as h^0.6 under `Linear` grading (the default preset 0.9 % low for one band
    /// at 30 kPa on the paper phantom, split neo-Hooke form). Graded so, it is within 0.1 %,
    /// for one more layer per band (`benches/large_strain_convergence.rs`; the section's
    /// refinement test `the_band_volume_converges_under_refinement` holds it).
    LargeStrain,
}

impl Grading {
    /// (first layer / h, growth from layer to layer), or None for uniform layers.
    fn first_and_growth(self) -> Option<(f64, f64)> {
        match self {
            Grading::None => None,
            Grading::Surface => Some((0.5, 1.5)),
            Grading::BandEdge => Some((0.15, 3.0)),
        }
    }
}

/// Band edges, taper knots, the bone's and the rods' course knots and the ends, with layers of
/// at most `h` between them.
pub(crate) fn z_layers_for(
    g: &LimbGeometry,
    footprints: &[Footprint],
    h: f64,
    edge_grading: EdgeGrading,
) -> Vec<f64> {
    let l = g.length_m;
    let edge = match edge_grading {
        EdgeGrading::Linear => Grading::Surface,
        EdgeGrading::LargeStrain => Grading::BandEdge,
    };
    let mut breaks: Vec<(f64, Grading)> = vec![(0.0, Grading::Surface), (l, Grading::Surface)];
    for f in footprints {
        breaks.push((f.z_center_m - 0.5 * f.width_m, edge));
        breaks.push((f.z_center_m + 0.5 * f.width_m, edge));
    }
    breaks.extend(g.z_knots().into_iter().map(|z| (z, Grading::Surface)));
    // A layer on each knot of a bone's or rod's course, so the bone's surface is exact there.
    breaks.extend(g.course_knots().into_iter().map(|z| (z, Grading::None)));
    // A band edge at an end of the limb is the end itself: the pressure does not jump along
    // the skin there.
    breaks.iter_mut().for_each(|(z, grading)| {
        *z = z.clamp(0.0, l);
        if *z <= 1e-6 * l || *z >= l * (1.0 - 1e-6) {
            *grading = Grading::Surface;
        }
    });
    breaks.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Edges closer than a micrometre per metre of limb are one edge (a band width written
    // with six digits must not leave a sliver layer), graded as the stronger of the two.
    breaks.dedup_by(|later, kept| {
        let same = (later.0 - kept.0).abs() <= 1e-6 * l;
        if same && later.1 > kept.1 {
            kept.1 = later.1;
        }
        same
    });
    let mut z = vec![0.0];
    for w in breaks.windows(2) {
        let (z0, z1) = (w[0].0, w[1].0);
        // The middle of a band, away from its edges, is smooth: its layers may be a tenth
        // coarser.
        let interior_h = if w[0].1 == Grading::BandEdge || w[1].1 == Grading::BandEdge {
            1.1 * h
        } else {
            h
        };
        let f = graded(z1 - z0, h, (w[0].1, w[1].1), interior_h);
        z.extend(f[1..].iter().enumerate().map(|(i, t)| {
            if i + 2 == f.len() {
                z1
            } else {
                z0 + (z1 - z0) * t
            }
        }));
    }
    z
}

/// Layer boundaries (fractions of an interval of length `len`, from 0 to 1) for element size
/// `h`, graded towards its (start, end) as `ends` say, uniform layers of at most `interior_h`
/// between. A pressure that jumps at a band edge makes the displacement singular along the
/// edge's circle on the skin, and the finer layers at the edges and under the skin are what
/// makes the band compliance and its cross-talk converge. The smallest layer stays a fixed
/// fraction of h, so refinement never makes slivers.
pub(crate) fn graded(len: f64, h: f64, ends: (Grading, Grading), interior_h: f64) -> Vec<f64> {
    let grades = [ends.0.first_and_growth(), ends.1.first_and_growth()];
    let mut s: [f64; 2] = std::array::from_fn(|k| grades[k].map_or(h, |(first, _)| first * h));
    let (mut head, mut tail) = (Vec::new(), Vec::new());
    let mut remaining = len;
    loop {
        let active: Vec<usize> = (0..2).filter(|&k| s[k] < h).collect();
        let step: f64 = active.iter().map(|&k| s[k]).sum();
        if active.is_empty() || remaining <= step + h {
            break;
        }
        for &k in &active {
            if k == 0 {
                head.push(s[k])
            } else {
                tail.push(s[k])
            }
            s[k] = (s[k] * grades[k].map_or(1.0, |(_, growth)| growth)).min(h);
        }
        remaining -= step;
    }
    let n_mid = (remaining / interior_h - 1e-9).ceil().max(1.0) as usize;
    let mut sizes = head;
    sizes.extend(std::iter::repeat_n(remaining / n_mid as f64, n_mid));
    sizes.extend(tail.into_iter().rev());
    let mut x = 0.0;
    let mut out = vec![0.0];
    for (i, d) in sizes.iter().enumerate() {
        x += d;
        out.push(if i + 1 == sizes.len() { 1.0 } else { x / len });
    }
    out
}

/// Every sector edge angle in [0, 2 pi).
fn sector_edges(footprints: &[Footprint]) -> Vec<f64> {
    let mut e: Vec<f64> = footprints
        .iter()
        .filter_map(|f| f.sector)
        .flat_map(|s| {
            [
                s.center_rad - s.half_angle_rad,
                s.center_rad + s.half_angle_rad,
            ]
        })
        .map(|a| a.rem_euclid(2.0 * PI))
        .collect();
    e.sort_by(f64::total_cmp);
    e.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    e
}

/// Move the nearest angle of an increasing periodic list onto each sector edge.
fn snap_angles(thetas: &mut [f64], edges: &[f64]) -> Result<(), MeshError> {
    let n = thetas.len();
    let mut taken = vec![false; n];
    for &e in edges {
        let i = (0..n)
            .min_by(|&a, &b| {
                crate::geometry::angle_diff(thetas[a], e)
                    .abs()
                    .total_cmp(&crate::geometry::angle_diff(thetas[b], e).abs())
            })
            .unwrap();
        if taken[i] {
            return Err(MeshError::Geometry(format!(
                "two sector edges fall on one node at {:.1} degrees: refine the mesh or widen the sectors",
                e.to_degrees()
            )));
        }
        taken[i] = true;
        // Keep the list increasing: the edge value in the node's own turn of the circle.
        thetas[i] += crate::geometry::angle_diff(e, thetas[i]);
    }
    Ok(())
}

fn signed_area(s: &Section, t: &[usize; 3]) -> f64 {
    let p = |i: usize| {
        let n = s.nodes[i];
        (n.t * n.theta.cos() + 0.0, n.t * n.theta.sin())
    };
    let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
    (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)
}

/// Triangulate the strip between two concentric rings (each starting at angle 0, increasing).
fn zipper(s: &mut Section, inner: &[usize], outer: &[usize]) {
    let (mi, mo) = (inner.len(), outer.len());
    let theta = |s: &Section, ring: &[usize], k: usize| {
        let m = ring.len();
        s.nodes[ring[k % m]].theta + if k >= m { 2.0 * PI } else { 0.0 }
    };
    if mi == 1 {
        for o in 0..mo {
            s.tris.push([inner[0], outer[o], outer[(o + 1) % mo]]);
        }
        return;
    }
    let (mut i, mut o) = (0, 0);
    while i < mi || o < mo {
        let ti = theta(s, inner, i + 1);
        let to = theta(s, outer, o + 1);
        if o < mo && (i >= mi || to <= ti) {
            s.tris
                .push([inner[i % mi], outer[o % mo], outer[(o + 1) % mo]]);
            o += 1;
        } else {
            s.tris
                .push([inner[i % mi], outer[o % mo], inner[(i + 1) % mi]]);
            i += 1;
        }
    }
}

/// Concentric rings around a proper core: ring j has 6 j nodes at t = j / n.
fn core_section(n: usize, edges: &[f64]) -> Result<Section, MeshError> {
    let mut s = Section {
        nodes: vec![SectionNode { theta: 0.0, t: 0.0 }],
        tris: Vec::new(),
        regions: Vec::new(),
    };
    let mut prev = vec![0usize];
    for j in 1..=n {
        let m = 6 * j;
        let mut thetas: Vec<f64> = (0..m).map(|i| 2.0 * PI * i as f64 / m as f64).collect();
        if j == n {
            snap_angles(&mut thetas, edges)?;
        }
        let ring: Vec<usize> = thetas
            .iter()
            .map(|&theta| {
                s.nodes.push(SectionNode {
                    theta,
                    t: j as f64 / n as f64,
                });
                s.nodes.len() - 1
            })
            .collect();
        zipper(&mut s, &prev, &ring);
        prev = ring;
    }
    Ok(s)
}

/// An O-grid from the bone (t = 0) to the skin (t = 1): rings at the radial fractions `ts`,
/// `nt` nodes each.
fn annulus_section(ts: &[f64], nt: usize, edges: &[f64]) -> Result<Section, MeshError> {
    let nr = ts.len() - 1;
    let mut thetas: Vec<f64> = (0..nt).map(|i| 2.0 * PI * i as f64 / nt as f64).collect();
    snap_angles(&mut thetas, edges)?;
    let mut s = Section {
        nodes: Vec::new(),
        tris: Vec::new(),
        regions: Vec::new(),
    };
    for ir in 0..=nr {
        for &theta in &thetas {
            s.nodes.push(SectionNode { theta, t: ts[ir] });
        }
    }
    let id = |ir: usize, it: usize| ir * nt + it % nt;
    for ir in 0..nr {
        for it in 0..nt {
            let (a, b, c, d) = (
                id(ir, it),
                id(ir, it + 1),
                id(ir + 1, it + 1),
                id(ir + 1, it),
            );
            s.tris.push([a, b, c]);
            s.tris.push([a, c, d]);
        }
    }
    Ok(s)
}

/// Split the prism (bottom v0 v1 v2, top v3 v4 v5 above them) into three tetrahedra whose quad
/// faces are cut by the diagonal through each face's smallest vertex index (Dompierre et al.,
/// "How to subdivide pyramids, prisms and hexahedra into tetrahedra", 1999).
fn split_prism(v: [usize; 6]) -> [[usize; 4]; 3] {
    let m = (0..6).min_by_key(|&i| v[i]).unwrap();
    // Relabel so the smallest vertex is w0: flip top and bottom if needed, then rotate.
    let flip = if m >= 3 { 3 } else { 0 };
    let s = m % 3;
    let w: [usize; 6] = std::array::from_fn(|i| {
        let level = (i / 3) * 3;
        let pos = (i % 3 + s) % 3;
        v[(level + flip) % 6 + pos]
    });
    let top = [w[0], w[3], w[4], w[5]];
    let min_quad = *[w[1], w[2], w[4], w[5]].iter().min().unwrap();
    if min_quad == w[1] || min_quad == w[5] {
        [top, [w[0], w[1], w[2], w[5]], [w[0], w[1], w[5], w[4]]]
    } else {
        [top, [w[0], w[1], w[2], w[4]], [w[0], w[2], w[5], w[4]]]
    }
}

fn volume6(x: &[[f64; 3]], t: &[usize; 4]) -> f64 {
    let d = |i: usize| {
        let (a, b) = (x[t[i]], x[t[0]]);
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    };
    let (a, b, c) = (d(1), d(2), d(3));
    a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
        + a[2] * (b[0] * c[1] - b[1] * c[0])
}

/// Where the section's radial parameter t puts a node along its radial line (from the bone or
/// the axis, t = 0, to the skin, t = 1) when the limb has skin layers: the interface below the
/// k-th layer at parameter `t[k]` lies at depth `depth_m[k]` under the skin on every line,
/// whatever its length, the tissue below the last stretched over the rest. The parameters are
/// the depths' fractions of the longest line, so that line is divided as its parameters say.
struct RadialMap {
    /// Each interface's parameter, from the skin inward (decreasing).
    t: Vec<f64>,
    /// Each interface's depth under the skin, m (increasing).
    depth_m: Vec<f64>,
}

impl RadialMap {
    /// The map of `g`'s skin layers, or None without them (then t is the fraction itself).
    fn of(g: &LimbGeometry) -> Option<RadialMap> {
        if g.skin_layers_m.is_empty() {
            return None;
        }
        let longest = g.longest_radial_line_m();
        let depth_m: Vec<f64> = (g.skin_layers_m.iter())
            .scan(0.0, |d, t| {
                *d += t;
                Some(*d)
            })
            .collect();
        let t = depth_m.iter().map(|d| 1.0 - d / longest).collect();
        Some(RadialMap { t, depth_m })
    }

    /// The fraction of the way along a radial line `len_m` long at parameter `t`.
    fn fraction(&self, t: f64, len_m: f64) -> f64 {
        let n = self.t.len();
        if t <= self.t[n - 1] {
            return t / self.t[n - 1] * (len_m - self.depth_m[n - 1]) / len_m;
        }
        // Between interface k (or the skin, parameter 1 at depth 0) and the one below it.
        let k = self
            .t
            .iter()
            .position(|&tk| t > tk)
            .expect("t above the last");
        let (t_out, d_out) = if k == 0 {
            (1.0, 0.0)
        } else {
            (self.t[k - 1], self.depth_m[k - 1])
        };
        let w = (t - self.t[k]) / (t_out - self.t[k]);
        1.0 - (self.depth_m[k] + w * (d_out - self.depth_m[k])) / len_m
    }
}

/// The skin layers added to a section built from the bone (or the axis) to the skin: its
/// rings moved below the last layer, then each layer's rings outside them, on the outer ring's
/// angles, at most h / 2 apart across the layer (the skin's grading), in the layer's region.
fn add_skin_layers(section: &mut Section, map: &RadialMap, g: &LimbGeometry, h: f64) {
    let below = *map.t.last().expect("a layer");
    let outer: Vec<usize> = (0..section.nodes.len())
        .filter(|&i| section.nodes[i].t == 1.0)
        .collect();
    for n in &mut section.nodes {
        n.t *= below;
    }
    let mut ring = outer;
    for k in (0..map.t.len()).rev() {
        let t_out = if k == 0 { 1.0 } else { map.t[k - 1] };
        let rings = (g.skin_layers_m[k] / (0.5 * h)).ceil().max(1.0) as usize;
        for j in 1..=rings {
            let t = if j == rings {
                t_out
            } else {
                map.t[k] + (t_out - map.t[k]) * j as f64 / rings as f64
            };
            let next: Vec<usize> = (ring.iter())
                .map(|&i| {
                    section.nodes.push(SectionNode {
                        theta: section.nodes[i].theta,
                        t,
                    });
                    section.nodes.len() - 1
                })
                .collect();
            let m = ring.len();
            for i in 0..m {
                let (a, b, c, d) = (ring[i], ring[(i + 1) % m], next[(i + 1) % m], next[i]);
                section.tris.push([a, b, c]);
                section.tris.push([a, c, d]);
                section.regions.extend([k as u32 + 1; 2]);
            }
            ring = next;
        }
    }
}

/// The cross-section the layers repeat, with counter-clockwise triangles (the prisms then
/// split with positive volumes mostly; checked when they are split).
fn cross_section(
    g: &LimbGeometry,
    edges: &[f64],
    h: f64,
    map: Option<&RadialMap>,
) -> Result<Section, MeshError> {
    let r_max = g.max_radius();
    let mut section = match &g.bone {
        None => core_section(((r_max / h).ceil() as usize).max(2), edges)?,
        Some(_) => {
            // Radial layers graded towards the skin, sized on the thinnest wall so that no
            // element there is flatter than the grading intends.
            let (thin, thick) = g.wall_range_m().expect("bone");
            // Where the wall is thinner than an element (a tibia under the shin) its layers
            // are already finer than the skin grading would make them, and grading it again
            // would leave layers a twentieth of h thick there (dihedral angles near 3
            // degrees): grade towards the skin only where the wall is thick.
            let skin = if thin >= h {
                Grading::Surface
            } else {
                Grading::None
            };
            let ts = graded(
                thin,
                h * thin / thick,
                (Grading::None, skin),
                h * thin / thick,
            );
            let nt = ((2.0 * PI * r_max / h).ceil() as usize).max(12);
            annulus_section(&ts, nt, edges)?
        }
    };
    section.regions = vec![0; section.tris.len()];
    if let Some(map) = map {
        add_skin_layers(&mut section, map, g, h);
    }
    let tris: Vec<[usize; 3]> = section
        .tris
        .iter()
        .map(|t| {
            if signed_area(&section, t) < 0.0 {
                [t[0], t[2], t[1]]
            } else {
                *t
            }
        })
        .collect();
    section.tris = tris;
    Ok(section)
}

/// The corner vertices, layer by layer: each section node at its fraction `t` of the way from
/// the bone (or the axis) to the skin at its angle.
fn layer_vertices(
    g: &LimbGeometry,
    section: &Section,
    zs: &[f64],
    map: Option<&RadialMap>,
) -> Vec<[f64; 3]> {
    let mut nodes: Vec<[f64; 3]> = Vec::with_capacity(section.nodes.len() * zs.len());
    for &z in zs {
        for sn in &section.nodes {
            let (c, s) = (sn.theta.cos(), sn.theta.sin());
            let r = g.skin_radius(sn.theta, z);
            let xy = match &g.bone_at(z) {
                None => {
                    let f = map.map_or(sn.t, |m| m.fraction(sn.t, r));
                    [f * r * c, f * r * s]
                }
                Some(b) => {
                    let inner = [
                        b.offset_m[0] + b.radius_m * c,
                        b.offset_m[1] + b.radius_m * s,
                    ];
                    let (dx, dy) = (r * c - inner[0], r * s - inner[1]);
                    let f = map.map_or(sn.t, |m| m.fraction(sn.t, dx.hypot(dy)));
                    [inner[0] + f * dx, inner[1] + f * dy]
                }
            };
            nodes.push([xy[0], xy[1], z]);
        }
    }
    nodes
}

/// The corner tetrahedra: each prism between layers split in three, positively oriented.
fn prism_tets(section: &Section, nodes: &[[f64; 3]], layers: usize) -> Vec<[usize; 4]> {
    let n2 = section.nodes.len();
    let mut corners: Vec<[usize; 4]> = Vec::with_capacity(3 * section.tris.len() * (layers - 1));
    for k in 0..layers - 1 {
        for t in &section.tris {
            let v = [
                t[0] + k * n2,
                t[1] + k * n2,
                t[2] + k * n2,
                t[0] + (k + 1) * n2,
                t[1] + (k + 1) * n2,
                t[2] + (k + 1) * n2,
            ];
            for mut tet in split_prism(v) {
                if volume6(nodes, &tet) < 0.0 {
                    tet.swap(1, 2);
                }
                corners.push(tet);
            }
        }
    }
    corners
}

/// The 10-node tetrahedra: one mid-side node per edge, appended to `nodes`.
fn with_mid_edge_nodes(nodes: &mut Vec<[f64; 3]>, corners: &[[usize; 4]]) -> Vec<[usize; 10]> {
    let mut edge_node: HashMap<(usize, usize), usize> = HashMap::with_capacity(corners.len() * 2);
    let mut tets = Vec::with_capacity(corners.len());
    for c in corners {
        let mut t = [0usize; 10];
        t[..4].copy_from_slice(c);
        for (e, (a, b)) in TET_EDGES.iter().enumerate() {
            let key = (c[*a].min(c[*b]), c[*a].max(c[*b]));
            let id = *edge_node.entry(key).or_insert_with(|| {
                let (p, q) = (nodes[key.0], nodes[key.1]);
                nodes.push([
                    (p[0] + q[0]) / 2.0,
                    (p[1] + q[1]) / 2.0,
                    (p[2] + q[2]) / 2.0,
                ]);
                nodes.len() - 1
            });
            t[4 + e] = id;
        }
        tets.push(t);
    }
    tets
}

/// The boundary faces (faces of exactly one element, oriented outward), each named by the
/// surface it lies on: an end, the skin (with the footprint holding its centre) or the bone.
fn named_boundary_faces(
    g: &LimbGeometry,
    footprints: &[Footprint],
    (section, layers): (&Section, usize),
    nodes: &[[f64; 3]],
    tets: &[[usize; 10]],
) -> Result<Vec<BoundaryFace>, MeshError> {
    let n2 = section.nodes.len();
    let is_skin = |v: usize| section.nodes[v % n2].t == 1.0;
    let is_bone = |v: usize| g.bone.is_some() && section.nodes[v % n2].t == 0.0;
    let boundary = crate::boundary::boundary_faces(tets);
    let z_last = layers - 1;
    let mut faces = Vec::with_capacity(boundary.len());
    for nodes6 in boundary {
        let f = [nodes6[0], nodes6[1], nodes6[2]];
        let all = |p: &dyn Fn(usize) -> bool| f.iter().all(|&v| p(v));
        let kind = if all(&|v| v / n2 == 0) {
            FaceKind::EndBottom
        } else if all(&|v| v / n2 == z_last) {
            FaceKind::EndTop
        } else if all(&is_skin) {
            let c: [f64; 3] =
                std::array::from_fn(|i| f.iter().map(|&v| nodes[v][i]).sum::<f64>() / 3.0);
            let theta = c[1].atan2(c[0]);
            FaceKind::Skin {
                footprint: footprints.iter().position(|fp| fp.contains(c[2], theta)),
            }
        } else if all(&is_bone) {
            FaceKind::Bone
        } else {
            return Err(MeshError::Geometry(format!(
                "boundary face {f:?} is on no known surface"
            )));
        };
        faces.push(BoundaryFace {
            nodes: nodes6,
            kind,
        });
    }
    Ok(faces)
}

/// Curved boundaries: the mid-side nodes of skin and bone edges moved onto the exact surfaces.
fn snap_to_surfaces(g: &LimbGeometry, faces: &[BoundaryFace], nodes: &mut [[f64; 3]]) {
    for f in faces {
        for &m in &f.nodes[3..] {
            let p = nodes[m];
            match f.kind {
                FaceKind::Skin { .. } => {
                    let r = p[0].hypot(p[1]);
                    let s = g.skin_radius(p[1].atan2(p[0]), p[2]) / r;
                    nodes[m] = [p[0] * s, p[1] * s, p[2]];
                }
                FaceKind::Bone => {
                    let b = g.bone_at(p[2]).expect("a bone face has a bone");
                    let (dx, dy) = (p[0] - b.offset_m[0], p[1] - b.offset_m[1]);
                    let s = b.radius_m / dx.hypot(dy);
                    nodes[m] = [b.offset_m[0] + dx * s, b.offset_m[1] + dy * s, p[2]];
                }
                _ => {}
            }
        }
    }
}

/// Mesh a limb with 10-node tetrahedra of size about `element_size_m`, conforming to every
/// footprint edge, graded there for the linear compliance. See the crate documentation for
/// the construction.
pub fn mesh_limb(
    g: &LimbGeometry,
    footprints: &[Footprint],
    element_size_m: f64,
) -> Result<TetMesh, MeshError> {
    mesh_limb_graded(g, footprints, element_size_m, EdgeGrading::Linear)
}

/// The rods' regions: each tetrahedron whose corners' centroid lies inside rod j (in x, y, at
/// the centroid's height: a rod's section there) takes region `1 + layers + j`, after the skin
/// layers'.
fn mark_rods(g: &LimbGeometry, nodes: &[[f64; 3]], corners: &[[usize; 4]], regions: &mut [u32]) {
    let first = 1 + g.skin_layers_m.len() as u32;
    for (region, tet) in regions.iter_mut().zip(corners) {
        let [x, y, z] = [0, 1, 2].map(|c| tet.iter().map(|&v| nodes[v][c]).sum::<f64>() / 4.0);
        if let Some(j) = g.rod_at(x, y, z) {
            *region = first + j as u32;
        }
    }
}

/// [`mesh_limb`] with the layers graded towards the footprints' edges as `edge_grading` says.
pub fn mesh_limb_graded(
    g: &LimbGeometry,
    footprints: &[Footprint],
    element_size_m: f64,
    edge_grading: EdgeGrading,
) -> Result<TetMesh, MeshError> {
    g.validate()?;
    for (i, f) in footprints.iter().enumerate() {
        f.validate(i, g)?;
    }
    let h = element_size_m;
    if !(h > 0.0 && h < g.length_m.max(g.max_radius()) * 2.0) {
        return Err(MeshError::Geometry(format!(
            "element size {h} m is not usable"
        )));
    }
    let zs = z_layers_for(g, footprints, h, edge_grading);
    // The skin layers' map, once: its longest radial line samples the whole skin.
    let map = RadialMap::of(g);
    let section = cross_section(g, &sector_edges(footprints), h, map.as_ref())?;
    let mut nodes = layer_vertices(g, &section, &zs, map.as_ref());
    let vertices = nodes.len();
    let corners = prism_tets(&section, &nodes, zs.len());
    let tets = with_mid_edge_nodes(&mut nodes, &corners);
    let faces = named_boundary_faces(g, footprints, (&section, zs.len()), &nodes, &tets)?;
    snap_to_surfaces(g, &faces, &mut nodes);
    // prism_tets' order: each z-layer's triangles in turn, three tetrahedra each.
    let mut regions: Vec<u32> = (0..zs.len() - 1)
        .flat_map(|_| section.regions.iter().flat_map(|&r| [r; 3]))
        .collect();
    mark_rods(g, &nodes, &corners, &mut regions);
    let mesh = TetMesh {
        regions,
        nodes,
        tets,
        faces,
        footprints: footprints.len(),
        vertices,
    };
    crate::quality::check(&mesh)?;
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Bone, Sector};

    /// The layers beside each footprint edge inside the limb: 0.15 h thick under
    /// `LargeStrain` grading, growing by at most 3, the rest no thicker than 1.1 h; h/2 under
    /// `Linear` grading and at the limb's ends under either (the end is no pressure jump).
    #[test]
    fn layers_grade_towards_band_edges_as_the_physics_asks() {
        let g = LimbGeometry::cylinder(0.055, 0.2, None);
        let bands = Footprint::tile(0.2, 6);
        let h = 0.01;
        // (grading, the layers beside an edge, the thickest layer, layers in all)
        for (grading, first_at_edge, largest, count) in [
            (EdgeGrading::Linear, 0.5 * h, h, 30),
            (EdgeGrading::LargeStrain, 0.15 * h, 1.1 * h, 36),
        ] {
            let z = z_layers_for(&g, &bands, h, grading);
            let thickness: Vec<f64> = z.windows(2).map(|w| w[1] - w[0]).collect();
            let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
            assert!(
                close(thickness[0], 0.5 * h),
                "{grading:?}: {}",
                thickness[0]
            );
            assert!(close(*thickness.last().unwrap(), 0.5 * h));
            for edge in 1..6 {
                let z_edge = 0.2 * edge as f64 / 6.0;
                let k = z
                    .iter()
                    .position(|&zk| close(zk, z_edge))
                    .expect("edge on a layer");
                assert!(
                    close(thickness[k - 1], first_at_edge),
                    "{grading:?}, edge {edge}"
                );
                assert!(
                    close(thickness[k], first_at_edge),
                    "{grading:?}, edge {edge}"
                );
            }
            for w in thickness.windows(2) {
                assert!(
                    w[1] / w[0] <= 3.0 + 1e-9 && w[0] / w[1] <= 3.0 + 1e-9,
                    "{w:?}"
                );
            }
            assert!(thickness.iter().all(|&t| t <= largest + 1e-12));
            // One more layer a band for the large-strain grading, as its documentation says.
            assert_eq!(thickness.len(), count, "{grading:?}");
        }
    }

    /// Twice the area vector of a face's straight corner triangle.
    fn flat_normal(m: &TetMesh, f: &crate::BoundaryFace) -> [f64; 3] {
        let (a, b, c) = (
            m.nodes[f.nodes[0]],
            m.nodes[f.nodes[1]],
            m.nodes[f.nodes[2]],
        );
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    }

    fn total_volume(m: &TetMesh) -> f64 {
        m.tets
            .iter()
            .map(|t| volume6(&m.nodes, &[t[0], t[1], t[2], t[3]]) / 6.0)
            .sum()
    }

    #[test]
    fn prism_split_conforms_and_fills_the_prism() {
        // Every permutation of indices: three tets whose volumes add to the prism's.
        let x = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [0.0, 1.0, 1.0],
        ];
        let perms = [
            [0, 1, 2, 3, 4, 5],
            [5, 4, 3, 2, 1, 0],
            [3, 0, 4, 1, 5, 2],
            [2, 5, 0, 4, 1, 3],
        ];
        for p in perms {
            // Node i of the prism gets index p[i]: positions permuted accordingly.
            let mut xs = vec![[0.0; 3]; 6];
            for i in 0..6 {
                xs[p[i]] = x[i];
            }
            let tets = split_prism(p);
            let v: f64 = tets.iter().map(|t| volume6(&xs, t).abs() / 6.0).sum();
            assert!((v - 0.5).abs() < 1e-14, "{p:?}: {v}");
            for t in tets {
                assert!(
                    volume6(&xs, &t).abs() > 1e-12,
                    "degenerate tet {t:?} for {p:?}"
                );
            }
        }
    }

    #[test]
    fn footprints_tile_the_skin_and_faces_close_the_body() {
        let g = LimbGeometry::cylinder(
            0.055,
            0.2,
            Some(Bone {
                radius_m: 0.015,
                offset_m: [0.0, 0.0],
            }),
        );
        let fps: Vec<Footprint> = (0..6)
            .map(|k| Footprint {
                z_center_m: 0.2 / 6.0 * (k as f64 + 0.5),
                width_m: 0.2 / 6.0,
                sector: None,
            })
            .collect();
        let m = mesh_limb(&g, &fps, 0.012).unwrap();
        // Every skin face lies under exactly one of the tiling bands.
        for f in &m.faces {
            if let FaceKind::Skin { footprint } = f.kind {
                assert!(footprint.is_some());
            }
        }
        // The closed surface has zero net area vector: sum of face normals (flat) vanishes.
        let mut s = [0.0; 3];
        for f in &m.faces {
            let n = flat_normal(&m, f);
            for i in 0..3 {
                s[i] += n[i];
            }
        }
        assert!(s.iter().all(|c| c.abs() < 1e-12), "{s:?}");
        // Volume of the straight-sided mesh approaches the annulus volume from below.
        let exact = PI * (0.055f64.powi(2) - 0.015f64.powi(2)) * 0.2;
        let v = total_volume(&m);
        assert!(v < exact && v > 0.98 * exact, "{v} vs {exact}");
    }

    #[test]
    fn sectors_conform_and_a_core_mesh_has_no_axis_degeneracy() {
        let g = LimbGeometry::cylinder(0.05, 0.1, None);
        let fp = [Footprint {
            z_center_m: 0.05,
            width_m: 0.03,
            sector: Some(Sector {
                center_rad: 0.3,
                half_angle_rad: 0.7,
            }),
        }];
        let m = mesh_limb(&g, &fp, 0.01).unwrap();
        // The footprint's flat area approximates the sector band area w * 2 alpha R from below.
        let area: f64 = m
            .faces
            .iter()
            .filter(|f| f.kind == FaceKind::Skin { footprint: Some(0) })
            .map(|f| {
                let n = flat_normal(&m, f);
                0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
            })
            .sum();
        let exact = 0.03 * 1.4 * 0.05;
        assert!(area < exact && area > 0.99 * exact, "{area} vs {exact}");
        let q = crate::quality(&m);
        assert!(q.min_dihedral_deg > 10.0, "{q:?}");
    }

    #[test]
    fn tapered_limb_and_offset_bone_mesh_to_the_right_volume() {
        // A calf-like taper 40 -> 55 -> 45 mm over 300 mm, bone offset 8 mm towards +y.
        let g = LimbGeometry::tapered(
            vec![[0.0, 0.04], [0.18, 0.055], [0.3, 0.045]],
            0.3,
            Some(Bone {
                radius_m: 0.012,
                offset_m: [0.0, 0.008],
            }),
        );
        let m = mesh_limb(&g, &[], 0.006).unwrap();
        // Frusta minus the bone cylinder; the straight-sided volume approaches it from below.
        let frustum = |h: f64, r1: f64, r2: f64| PI * h * (r1 * r1 + r1 * r2 + r2 * r2) / 3.0;
        let exact =
            frustum(0.18, 0.04, 0.055) + frustum(0.12, 0.055, 0.045) - PI * 0.012f64.powi(2) * 0.3;
        let v = total_volume(&m);
        assert!(v < exact && v > 0.99 * exact, "{v} vs {exact}");
        // Skin nodes lie on the taper, bone nodes on the offset bone circle.
        for f in &m.faces {
            for &n in &f.nodes {
                let p = m.nodes[n];
                match f.kind {
                    FaceKind::Skin { .. } => {
                        assert!((p[0].hypot(p[1]) - g.radius_at(p[2])).abs() < 1e-12)
                    }
                    FaceKind::Bone => assert!((p[0].hypot(p[1] - 0.008) - 0.012).abs() < 1e-12),
                    _ => {}
                }
            }
        }
        let q = crate::quality(&m);
        assert!(
            q.min_dihedral_deg > 5.0 && q.min_jacobian_ratio > 0.5,
            "{q:?}"
        );
    }

    #[test]
    fn elliptical_limb_has_the_ellipse_volume_and_its_skin_on_the_ellipse() {
        // Semi-axes 50 mm (x) and 35 mm (y), 120 mm long, clamped end (no bone).
        let g = LimbGeometry {
            section: crate::CrossSection {
                aspect: 0.7,
                ..crate::CrossSection::circle()
            },
            ..LimbGeometry::cylinder(0.05, 0.12, None)
        };
        let m = mesh_limb(&g, &Footprint::tile(0.12, 3), 0.008).unwrap();
        let exact = PI * 0.05 * 0.035 * 0.12;
        let v = total_volume(&m);
        assert!(v < exact && v > 0.99 * exact, "{v} vs {exact}");
        for f in &m.faces {
            if let FaceKind::Skin { .. } = f.kind {
                for &n in &f.nodes {
                    let p = m.nodes[n];
                    let e = (p[0] / 0.05).powi(2) + (p[1] / 0.035).powi(2);
                    assert!((e - 1.0).abs() < 1e-12, "node {n} off the ellipse: {e}");
                }
            }
        }
    }

    /// The elements of region `r`: their volume, and the centroid of that volume in (x, y).
    fn region_volume(m: &TetMesh, r: u32) -> (f64, [f64; 2]) {
        let (mut v, mut c) = (0.0, [0.0; 2]);
        for (t, _) in m.tets.iter().zip(&m.regions).filter(|(_, g)| **g == r) {
            let dv = volume6(&m.nodes, &[t[0], t[1], t[2], t[3]]) / 6.0;
            v += dv;
            for (k, ck) in c.iter_mut().enumerate() {
                *ck += dv * (0..4).map(|i| m.nodes[t[i]][k]).sum::<f64>() / 4.0;
            }
        }
        (v, c.map(|ck| ck / v))
    }

    #[test]
    fn a_rod_takes_the_elements_inside_it_and_converges_to_its_cylinder() {
        // The fibula beside the tibia of `leg_with_tibia`: 7 mm radius at (24, -2) mm, under a
        // skin layer of 2 mm. Its elements' volume against pi r^2 L, and their centroid
        // against the rod's axis, as the mesh refines.
        let mut g = leg_with_tibia(0.004);
        g.skin_layers_m = vec![0.002];
        let rod = Bone {
            radius_m: 0.007,
            offset_m: [0.024, -0.002],
        };
        g.rods = vec![rod];
        let exact = PI * 0.007f64.powi(2) * g.length_m;
        let mut errors = Vec::new();
        for h in [0.016, 0.011, 0.008, 0.0055] {
            let m = mesh_limb(&g, &[], h).unwrap();
            let (v, c) = region_volume(&m, 2);
            // The rod's region holds only elements whose centroid is inside it: none reaches
            // further than an element from its axis.
            for (t, _) in m.tets.iter().zip(&m.regions).filter(|(_, r)| **r == 2) {
                for &n in &t[..4] {
                    let p = m.nodes[n];
                    assert!(
                        (p[0] - 0.024).hypot(p[1] + 0.002) < 0.007 + 1.5 * h,
                        "{p:?}"
                    );
                }
            }
            let off = (c[0] - 0.024).hypot(c[1] + 0.002);
            errors.push((h, v / exact - 1.0, off));
        }
        // Measured: -7.4 %, -3.1 %, +1.0 %, +0.8 % and 0.46, 0.16, 0.06, 0.06 mm; each held to
        // about twice its own figure, so a rod that loses its elements shows.
        let held = [
            (0.15, 0.0009),
            (0.06, 0.0003),
            (0.02, 0.00012),
            (0.016, 0.00012),
        ];
        for ((h, dv, off), (dv_max, off_max)) in errors.iter().zip(held) {
            assert!(
                dv.abs() < dv_max && *off < off_max,
                "h = {h}: volume {dv:+.4}, centroid {off:.2e} m"
            );
        }
    }

    /// A bone whose section changes along the limb (radius 10 -> 12 -> 14 mm, its axis from
    /// (0, 5) to (0, 10) to (5, 0) mm, a knot at mid-length) in a 50 mm cylinder: the tissue's
    /// volume against the cylinder's less the bone's frusta, by hand from the rows (the bone's
    /// section in each plane is a circle of its radius there, wherever its axis lies), every
    /// bone node on the bone's circle at its own height, and a layer on the knot.
    #[test]
    fn a_bone_with_a_course_meshes_to_its_volume_and_its_surface() {
        let knot = |z: f64, r: f64, x: f64, y: f64| {
            let section = Bone {
                radius_m: r,
                offset_m: [x, y],
            };
            (z, section)
        };
        let course = vec![
            knot(0.0, 0.010, 0.0, 0.005),
            knot(0.15, 0.012, 0.0, 0.010),
            knot(0.3, 0.014, 0.005, 0.0),
        ];
        let mut g = LimbGeometry::cylinder(0.05, 0.3, Some(course[0].1));
        g.bone_course = course;
        let m = mesh_limb(&g, &[], 0.006).unwrap();
        // pi R^2 L less pi h (ra^2 + ra rb + rb^2) / 3 for each piece of the bone.
        let frustum = |h: f64, ra: f64, rb: f64| PI * h * (ra * ra + ra * rb + rb * rb) / 3.0;
        let exact =
            PI * 0.05f64.powi(2) * 0.3 - frustum(0.15, 0.010, 0.012) - frustum(0.15, 0.012, 0.014);
        let v = total_volume(&m);
        // The straight-sided elements cut the skin's and the bone's arcs, so the volume comes
        // from below: measured -0.23 %, held to 0.7 %.
        assert!(v < exact && v > 0.993 * exact, "{v} vs {exact}");
        for f in m.faces.iter().filter(|f| f.kind == FaceKind::Bone) {
            for &n in &f.nodes {
                let p = m.nodes[n];
                let b = g.bone_at(p[2]).unwrap();
                let off = (p[0] - b.offset_m[0]).hypot(p[1] - b.offset_m[1]);
                assert!(
                    (off - b.radius_m).abs() < 1e-12,
                    "{p:?}: {off} vs {}",
                    b.radius_m
                );
            }
        }
        assert!(m.nodes.iter().any(|p| p[2] == 0.15), "a layer on the knot");
        let q = crate::quality(&m);
        assert!(
            q.min_dihedral_deg > 5.0 && q.min_jacobian_ratio > 0.5,
            "{q:?}"
        );
    }

    /// A rod that slants (the fibula from beside the ankle to below the knee): the rod of
    /// `a_rod_takes_the_elements_inside_it_and_converges_to_its_cylinder` with its axis moving
    /// from (24, -2) mm at the ankle to (18, -10) mm at the top. Its section in each plane is a
    /// circle of 7 mm, so its volume is pi r^2 L and its centroid the mean of its ends' axes;
    /// every element it takes has its corners within an element of its axis at their height.
    #[test]
    fn a_slanting_rod_takes_the_elements_inside_its_course() {
        let mut g = leg_with_tibia(0.004);
        g.skin_layers_m = vec![0.002];
        let (bottom, top) = ([0.024, -0.002], [0.018, -0.010]);
        let section = |offset_m: [f64; 2]| Bone {
            radius_m: 0.007,
            offset_m,
        };
        g.rods = vec![section(bottom)];
        g.rod_courses = vec![vec![(0.0, section(bottom)), (g.length_m, section(top))]];
        let h = 0.0055;
        let m = mesh_limb(&g, &[], h).unwrap();
        let (v, c) = region_volume(&m, 2);
        let exact = PI * 0.007f64.powi(2) * g.length_m;
        let mean = [0.5 * (bottom[0] + top[0]), 0.5 * (bottom[1] + top[1])];
        let off = (c[0] - mean[0]).hypot(c[1] - mean[1]);
        // Measured: volume +0.17 %, centroid 0.060 mm off; held to 3x.
        assert!(
            (v / exact - 1.0).abs() < 0.005 && off < 1.8e-4,
            "{v} vs {exact}, {off}"
        );
        for (t, _) in m.tets.iter().zip(&m.regions).filter(|(_, r)| **r == 2) {
            for &n in &t[..4] {
                let p = m.nodes[n];
                let f = p[2] / g.length_m;
                let axis = [0, 1].map(|k| bottom[k] + f * (top[k] - bottom[k]));
                assert!(
                    (p[0] - axis[0]).hypot(p[1] - axis[1]) < 0.007 + 1.5 * h,
                    "{p:?}"
                );
            }
        }
    }

    /// A calf: two-lobe section on a taper, with the tibia `gap` under the front (+y) skin.
    fn leg_with_tibia(gap: f64) -> LimbGeometry {
        let section = crate::CrossSection {
            aspect: 0.9,
            lobe_height: 0.15,
            ..crate::CrossSection::circle()
        };
        let mut g = LimbGeometry {
            section,
            ..LimbGeometry::tapered(vec![[0.0, 0.035], [0.2, 0.05], [0.3, 0.045]], 0.3, None)
        };
        // The front skin's lowest distance from the axis is at the ankle: r(0) * rho(90 deg).
        let front = 0.035 * section.rho(PI / 2.0);
        let bone_r = 0.011;
        g.bone = Some(Bone {
            radius_m: bone_r,
            offset_m: [0.0, front - gap - bone_r],
        });
        g
    }

    #[test]
    fn a_tibia_5_to_10_mm_under_the_shin_meshes_without_slivers() {
        for gap in [0.005, 0.0075, 0.01] {
            let g = leg_with_tibia(gap);
            let (thin, _) = g.wall_range_m().unwrap();
            assert!((thin - gap).abs() < 1e-9, "thinnest wall {thin} vs {gap}");
            let m = mesh_limb(&g, &Footprint::tile(0.3, 6), 0.05 / 5.5).unwrap();
            let q = crate::quality(&m);
            // The mesher refuses anything past its limits; these legs stay well inside them.
            assert!(
                q.min_dihedral_deg >= 2.0 * crate::quality::MIN_DIHEDRAL_DEG
                    && q.min_jacobian_ratio >= 2.0 * crate::quality::MIN_JACOBIAN_RATIO,
                "gap {gap}: {q:?}"
            );
            assert!(q.max_dihedral_deg < 178.0, "gap {gap}: {q:?}");
            println!(
                "tibia {:.1} mm under the shin: {} elements, dihedral {:.1}..{:.1} deg, Jacobian ratio {:.3}",
                gap * 1e3,
                m.tets.len(),
                q.min_dihedral_deg,
                q.max_dihedral_deg,
                q.min_jacobian_ratio
            );
        }
    }

    #[test]
    fn a_bone_through_the_skin_is_refused() {
        let g = leg_with_tibia(0.001);
        let e = mesh_limb(&g, &[], 0.01).unwrap_err();
        assert!(e.to_string().contains("thinnest wall is 1.0 mm"), "{e}");
    }

    /// Skin layers of 2 and 8 mm on a round limb (R = 55 mm, 150 mm long), on a centred bone
    /// (a = 15 mm) and on none: every element's corners lie within its region's depths under
    /// the skin, and each region's volume, summed over the straight corner tetrahedra, is the
    /// polygonal annulus its interfaces bound (the O-grid's rings are regular polygons of nt
    /// vertices on circles; area (nt / 2) r^2 sin(2 pi / nt), by hand) times the length. The
    /// skin's polygon is the ring of vertices on r = R.
    #[test]
    fn skin_layers_lie_at_their_depths_and_bound_their_regions() {
        let (r_skin, length, layers) = (0.055, 0.15, [0.002, 0.008]);
        let depths = [0.0, 0.002, 0.010];
        for bone in [
            Some(Bone {
                radius_m: 0.015,
                offset_m: [0.0, 0.0],
            }),
            None,
        ] {
            let mut g = LimbGeometry::cylinder(r_skin, length, bone);
            g.skin_layers_m = layers.to_vec();
            let fp = Footprint::tile(length, 3);
            let mesh = mesh_limb(&g, &fp, 0.012).unwrap();
            let depth = |v: usize| r_skin - mesh.nodes[v][0].hypot(mesh.nodes[v][1]);
            let mut volume = [0.0f64; 3];
            for (t, &region) in mesh.tets.iter().zip(&mesh.regions) {
                let k = region as usize;
                let (lo, hi) = match k {
                    0 => (depths[2], r_skin),
                    _ => (depths[k - 1], depths[k]),
                };
                for &v in &t[..4] {
                    let d = depth(v);
                    assert!(d >= lo - 1e-12 && d <= hi + 1e-12, "region {k}: depth {d}");
                }
                let corners: [usize; 4] = std::array::from_fn(|i| t[i]);
                volume[k] += volume6(&mesh.nodes, &corners) / 6.0;
            }
            let nt = (0..mesh.vertices)
                .filter(|&v| mesh.nodes[v][2] == 0.0 && depth(v).abs() < 1e-12)
                .count();
            let polygon = |r: f64| 0.5 * nt as f64 * r * r * (2.0 * PI / nt as f64).sin();
            let inner = bone.map_or(0.0, |_| polygon(0.015));
            let expected = [
                polygon(r_skin - depths[2]) - inner,
                polygon(r_skin) - polygon(r_skin - depths[1]),
                polygon(r_skin - depths[1]) - polygon(r_skin - depths[2]),
            ];
            for k in 0..3 {
                let err = (volume[k] / (expected[k] * length) - 1.0).abs();
                assert!(err < 1e-12, "bone {bone:?}, region {k}: relative {err:e}");
            }
        }
    }

    /// A layer of no thickness, or layers reaching through nine tenths of the thinnest wall,
    /// are refused by the geometry's check.
    #[test]
    fn skin_layers_that_do_not_fit_are_refused() {
        let mut g = leg_with_tibia(0.01);
        g.skin_layers_m = vec![0.002, 0.0];
        let e = mesh_limb(&g, &[], 0.01).unwrap_err();
        assert!(e.to_string().contains("thicker than 0 m"), "{e}");
        g.skin_layers_m = vec![0.002, 0.0075];
        let e = mesh_limb(&g, &[], 0.01).unwrap_err();
        assert!(e.to_string().contains("reach 9.5 mm under the skin"), "{e}");
    }
}
