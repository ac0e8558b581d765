//! Limb geometry from a closed triangle surface (a body scan, or a CAD model) in OBJ or STL.
//!
//! The surface is read, checked (closed, consistently and outwardly oriented, free of
//! self-intersections), put in the limb frame (axis given, or the principal axis of the enclosed
//! solid), and sampled once into a [`RadiusMap`]: the distance from the axis to the skin on a
//! grid of angles and heights, found by casting rays from the axis with parry3d. The mesher then
//! places the skin where the map says, exactly as it does for parametric limbs. A cross-section
//! that a ray from the axis leaves and re-enters is not star-shaped and is refused.

use crate::MeshError;
use parry3d_f64::math::{Matrix, Pose, SymmetricEigen3, Vector};
use parry3d_f64::partitioning::BvhWorkspace;
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::{TriMesh, Triangle};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::Path;

/// Angles per turn in a [`RadiusMap`] (every half degree).
pub const MAP_ANGLES: usize = 720;
/// Largest height step of a [`RadiusMap`], m.
pub const MAP_DZ_M: f64 = 0.001;

/// The skin as a distance from the limb axis on a grid: `MAP_ANGLES` angles per turn from 0
/// and `n_z` heights from 0 to `length_m`, bilinear in between (periodic in angle).
#[derive(Debug, Clone, PartialEq)]
pub struct RadiusMap {
    /// Where it came from (file name), for reports.
    pub source: String,
    /// Heights, evenly spaced from 0 to the limb length.
    pub n_z: usize,
    /// Limb length, m.
    pub length_m: f64,
    /// Radii, m, row-major by height: `radius_m[iz * MAP_ANGLES + itheta]`.
    pub radius_m: std::sync::Arc<[f64]>,
}

impl Serialize for RadiusMap {
    /// The source, the grid and a checksum of the radii (the radii themselves are too many
    /// for a report, and the checksum tells two maps apart).
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for r in self.radius_m.iter() {
            for b in r.to_bits().to_le_bytes() {
                h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
        }
        let mut st = s.serialize_struct("RadiusMap", 5)?;
        st.serialize_field("source", &self.source)?;
        st.serialize_field("n_theta", &MAP_ANGLES)?;
        st.serialize_field("n_z", &self.n_z)?;
        st.serialize_field("length_m", &self.length_m)?;
        st.serialize_field("radius_checksum", &format!("{h:016x}"))?;
        st.end()
    }
}

impl<'de> serde::Deserialize<'de> for RadiusMap {
    /// A map is made from its surface file, never read back from a report.
    fn deserialize<D: serde::Deserializer<'de>>(_: D) -> Result<Self, D::Error> {
        Err(serde::de::Error::custom(
            "a radius map is sampled from its surface file, not deserialised",
        ))
    }
}

impl RadiusMap {
    /// Skin distance from the axis at angle `theta_rad`, height `z_m` (clamped to the limb), m.
    pub fn radius_at(&self, theta_rad: f64, z_m: f64) -> f64 {
        let u = theta_rad.rem_euclid(2.0 * PI) / (2.0 * PI) * MAP_ANGLES as f64;
        let i0 = (u.floor() as usize) % MAP_ANGLES;
        let i1 = (i0 + 1) % MAP_ANGLES;
        let fu = u - u.floor();
        let v = (z_m / self.length_m).clamp(0.0, 1.0) * (self.n_z - 1) as f64;
        let j0 = (v.floor() as usize).min(self.n_z - 2);
        let fv = v - j0 as f64;
        let at = |j: usize, i: usize| self.radius_m[j * MAP_ANGLES + i];
        let row = |j: usize| at(j, i0) * (1.0 - fu) + at(j, i1) * fu;
        row(j0) * (1.0 - fv) + row(j0 + 1) * fv
    }
}

/// How the limb axis is found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AxisChoice {
    /// The principal axis of the enclosed solid with the largest spread, through its centroid.
    Principal,
    /// A given direction through a given point (file coordinates, after the unit scale), m.
    Given {
        /// Direction (need not be unit).
        direction: [f64; 3],
        /// A point on the axis, m; None: the solid's centroid.
        point_m: Option<[f64; 3]>,
    },
}

/// What was read and found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SurfaceReport {
    /// Triangles after merging duplicate vertices.
    pub triangles: usize,
    /// Distinct vertices.
    pub vertices: usize,
    /// Enclosed volume, m^3.
    pub volume_m3: f64,
    /// Surface area, m^2 (caps included).
    pub area_m2: f64,
    /// Limb axis direction in file coordinates (unit).
    pub axis: [f64; 3],
    /// Point of the axis at the limb's z = 0, file coordinates, m.
    pub origin_m: [f64; 3],
    /// Limb length along the axis, m (after trimming).
    pub length_m: f64,
    /// Cut off the bottom and the top end where the end is not square to the axis, m.
    pub trimmed_m: [f64; 2],
    /// Smallest and largest skin distance from the axis, m.
    pub radius_range_m: [f64; 2],
}

/// A closed surface read from a file: vertices (m, file coordinates) and outward triangles.
#[derive(Debug, Clone)]
pub struct Surface {
    /// Vertex positions, m.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[usize; 3]>,
}

fn err(path: &Path, what: String) -> MeshError {
    MeshError::Geometry(format!("surface {}: {what}", path.display()))
}

/// Read an OBJ or STL (binary or ASCII) surface; coordinates times `unit_m` (the file's
/// length unit in metres). Vertices with equal coordinates are merged.
pub fn read_surface(path: &Path, unit_m: f64) -> Result<Surface, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let (raw, tris): (Vec<[f64; 3]>, Vec<[usize; 3]>) = match ext.as_deref() {
        Some("obj") => {
            let opts = tobj::LoadOptions {
                triangulate: true,
                ..Default::default()
            };
            let (models, _) =
                tobj::load_obj(path, &opts).map_err(|e| err(path, format!("cannot read: {e}")))?;
            let mut v = Vec::new();
            let mut t = Vec::new();
            for m in models {
                let base = v.len();
                v.extend(m.mesh.positions.chunks_exact(3).map(|p| [p[0], p[1], p[2]]));
                t.extend(m.mesh.indices.chunks_exact(3).map(|c| {
                    [
                        base + c[0] as usize,
                        base + c[1] as usize,
                        base + c[2] as usize,
                    ]
                }));
            }
            (v, t)
        }
        Some("stl") => {
            let mut f =
                std::fs::File::open(path).map_err(|e| err(path, format!("cannot open: {e}")))?;
            let m = stl_io::read_stl(&mut f).map_err(|e| err(path, format!("cannot read: {e}")))?;
            (
                m.vertices
                    .iter()
                    .map(|p| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])])
                    .collect(),
                m.faces.iter().map(|f| f.vertices).collect(),
            )
        }
        _ => {
            return Err(err(
                path,
                "expected a .obj or .stl file (by its extension)".into(),
            ));
        }
    };
    if tris.is_empty() {
        return Err(err(path, "has no triangles".into()));
    }
    // Merge equal vertices (STL repeats every vertex per triangle; OBJ may too).
    let mut index: HashMap<[u64; 3], usize> = HashMap::with_capacity(raw.len());
    let mut vertices = Vec::new();
    let map: Vec<usize> = raw
        .iter()
        .map(|p| {
            let key = p.map(f64::to_bits);
            *index.entry(key).or_insert_with(|| {
                vertices.push(p.map(|c| c * unit_m));
                vertices.len() - 1
            })
        })
        .collect();
    let triangles = tris
        .iter()
        .map(|t| t.map(|i| map[i]))
        .collect::<Vec<[usize; 3]>>();
    Ok(Surface {
        vertices,
        triangles,
    })
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
fn v3(a: [f64; 3]) -> Vector {
    Vector::new(a[0], a[1], a[2])
}

/// Check that the surface bounds a solid: no degenerate triangle, every edge shared by exactly
/// two triangles that traverse it in opposite directions (closed, manifold, consistently
/// oriented), a positive enclosed volume (outward), and no two triangles crossing. The error
/// says which test failed and where. Returns the checked surface as a parry3d mesh (its BVH
/// built once, for the crossing test and then for the rays).
pub fn check_closed_outward(path: &Path, s: &Surface) -> Result<TriMesh, MeshError> {
    let x = &s.vertices;
    let scale = {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for p in x {
            for i in 0..3 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        norm(sub(hi, lo))
    };
    for (k, t) in s.triangles.iter().enumerate() {
        let a = norm(cross(sub(x[t[1]], x[t[0]]), sub(x[t[2]], x[t[0]])));
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || !(a > 1e-14 * scale * scale) {
            return Err(err(
                path,
                format!("triangle {} is degenerate (zero area)", k + 1),
            ));
        }
    }
    // Directed edges: in a closed, consistently oriented surface each appears once and its
    // reverse once.
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    for (k, t) in s.triangles.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            if let Some(other) = directed.insert((a, b), k) {
                return Err(err(
                    path,
                    format!(
                        "triangles {} and {} run along the edge between vertices {} and {} in the same direction: the surface is not consistently oriented (or not manifold)",
                        other + 1,
                        k + 1,
                        a + 1,
                        b + 1
                    ),
                ));
            }
        }
    }
    let open = directed
        .keys()
        .filter(|(a, b)| !directed.contains_key(&(*b, *a)))
        .count();
    if open > 0 {
        let (a, b) = directed
            .keys()
            .filter(|(a, b)| !directed.contains_key(&(*b, *a)))
            .min()
            .copied()
            .unwrap();
        let p = x[a];
        return Err(err(
            path,
            format!(
                "is open: {open} edges belong to one triangle only (the first from vertex {} to {}, at ({:.4}, {:.4}, {:.4}) m); a limb surface must be closed (cap the ends)",
                a + 1,
                b + 1,
                p[0],
                p[1],
                p[2]
            ),
        ));
    }
    let volume = signed_volume(s);
    if !(volume > 0.0) {
        return Err(err(
            path,
            format!(
                "is inverted: its triangles face inward (enclosed volume {volume:.3e} m^3 is not positive); reverse the winding of every triangle"
            ),
        ));
    }
    // Self-intersection: candidate pairs from the BVH, exact test on pairs sharing no vertex.
    let mesh = trimesh(s)?;
    let tris: Vec<Triangle> = mesh.triangles().collect();
    let mut crossing: Option<(u32, u32)> = None;
    let mut ws = BvhWorkspace::default();
    mesh.bvh()
        .traverse_bvtt_single_tree::<false>(&mut ws, &mut |i, j| {
            if crossing.is_some() || i == j {
                return;
            }
            let (ti, tj) = (s.triangles[i as usize], s.triangles[j as usize]);
            if ti.iter().any(|v| tj.contains(v)) {
                return;
            }
            let hit = parry3d_f64::query::intersection_test(
                &Pose::IDENTITY,
                &tris[i as usize],
                &Pose::IDENTITY,
                &tris[j as usize],
            )
            .is_ok_and(|r| r.intersecting);
            if hit {
                crossing = Some((i.min(j), i.max(j)));
            }
        });
    if let Some((i, j)) = crossing {
        return Err(err(
            path,
            format!(
                "is self-intersecting: triangles {} and {} cross",
                i + 1,
                j + 1
            ),
        ));
    }
    Ok(mesh)
}

fn trimesh(s: &Surface) -> Result<TriMesh, MeshError> {
    TriMesh::new(
        s.vertices.iter().map(|p| v3(*p)).collect(),
        s.triangles.iter().map(|t| t.map(|i| i as u32)).collect(),
    )
    .map_err(|e| MeshError::Geometry(format!("surface: {e}")))
}

/// Enclosed volume by the divergence theorem, m^3 (positive for an outward surface).
pub fn signed_volume(s: &Surface) -> f64 {
    s.triangles
        .iter()
        .map(|t| {
            let (a, b, c) = (s.vertices[t[0]], s.vertices[t[1]], s.vertices[t[2]]);
            dot(a, cross(b, c)) / 6.0
        })
        .sum()
}

/// Centroid (m) and covariance (m^2) of the enclosed solid, from the signed tetrahedra
/// (origin, a, b, c): integral of x x^T over a tetrahedron with one vertex at the origin is
/// V/20 (sum of v v^T over its vertices + (sum v)(sum v)^T).
fn moments(s: &Surface) -> (f64, [f64; 3], [[f64; 3]; 3]) {
    let mut vol = 0.0;
    let mut first = [0.0; 3];
    let mut second = [[0.0; 3]; 3];
    for t in &s.triangles {
        let p = [s.vertices[t[0]], s.vertices[t[1]], s.vertices[t[2]]];
        let v = dot(p[0], cross(p[1], p[2])) / 6.0;
        vol += v;
        let sum: [f64; 3] = std::array::from_fn(|i| p[0][i] + p[1][i] + p[2][i]);
        for i in 0..3 {
            first[i] += v * sum[i] / 4.0;
            for j in 0..3 {
                let vv: f64 = p.iter().map(|q| q[i] * q[j]).sum();
                second[i][j] += v / 20.0 * (vv + sum[i] * sum[j]);
            }
        }
    }
    let c = first.map(|f| f / vol);
    let cov: [[f64; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|j| second[i][j] / vol - c[i] * c[j]));
    (vol, c, cov)
}

/// The limb's axis, a unit direction and a point on it: as given, or the surface's principal
/// axis of largest spread through its centroid (which must stand out from the other two).
fn limb_axis(
    path: &Path,
    axis: AxisChoice,
    centroid: [f64; 3],
    cov: &[[f64; 3]; 3],
) -> Result<([f64; 3], [f64; 3]), MeshError> {
    match axis {
        AxisChoice::Given { direction, point_m } => {
            let n = norm(direction);
            if !(n > 0.0) {
                return Err(err(path, "the axis direction is zero".into()));
            }
            Ok((direction.map(|c| c / n), point_m.unwrap_or(centroid)))
        }
        AxisChoice::Principal => {
            let m = Matrix::from_cols_array_2d(cov);
            let e = SymmetricEigen3::new(m);
            let ev = [e.eigenvalues.x, e.eigenvalues.y, e.eigenvalues.z];
            // Ascending: the long axis is the last; it must stand out from the other two.
            if !(ev[2] > 1.5 * ev[1]) {
                return Err(err(
                    path,
                    format!(
                        "the principal axes do not single out a limb axis (spreads {:.3e}, {:.3e}, {:.3e} m^2): give `axis`",
                        ev[0], ev[1], ev[2]
                    ),
                ));
            }
            let a = e.eigenvectors.z_axis;
            let mut d = [a.x, a.y, a.z];
            let big = (0..3)
                .max_by(|&i, &j| d[i].abs().total_cmp(&d[j].abs()))
                .unwrap();
            if d[big] < 0.0 {
                d = d.map(|c| -c);
            }
            let n = norm(d);
            Ok((d.map(|c| c / n), centroid))
        }
    }
}

/// Rays from the limb's axis to its skin, in the file's coordinates (where the mesh was
/// checked): the point of the axis at local height z, towards local angle theta. The limb
/// frame has z along the axis, x the file's x (or y) made normal to it, y = z cross x.
struct AxisRays<'a> {
    mesh: &'a TriMesh,
    point: [f64; 3],
    ex: [f64; 3],
    ey: [f64; 3],
    ez: [f64; 3],
    /// The frame's x, y and z as parry's vectors, for casting.
    frame_v: (Vector, Vector, Vector),
    /// Longer than any ray inside the limb, m.
    reach: f64,
}

impl<'a> AxisRays<'a> {
    fn new(mesh: &'a TriMesh, dir: [f64; 3], point: [f64; 3]) -> AxisRays<'a> {
        let ez = dir;
        let pick = if dir[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let ex = {
            let p = sub(pick, ez.map(|c| c * dot(pick, ez)));
            let n = norm(p);
            p.map(|c| c / n)
        };
        let ey = cross(ez, ex);
        AxisRays {
            mesh,
            point,
            ex,
            ey,
            ez,
            frame_v: (v3(ex), v3(ey), v3(ez)),
            reach: 0.0,
        }
    }

    /// `p` in the limb frame.
    fn local(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.point);
        [dot(d, self.ex), dot(d, self.ey), dot(d, self.ez)]
    }

    /// The first crossing of the skin by the ray from the axis at (theta, z): its distance,
    /// the axial component of the face's normal there, and whether the ray crosses again
    /// further out. A ray through an edge or vertex of the triangulation can slip between the
    /// two faces: then the angle is nudged by 1e-7 rad either way.
    fn cast(&self, theta: f64, z: f64) -> Option<(f64, f64, bool)> {
        let (ex_v, ey_v, axis_v) = self.frame_v;
        let reach = self.reach;
        for nudge in [0.0, 1e-7, -1e-7] {
            let d = ex_v * (theta + nudge).cos() + ey_v * (theta + nudge).sin();
            let ray = Ray::new(v3(self.point) + axis_v * z, d);
            if let Some(hit) = self.mesh.cast_local_ray_and_get_normal(&ray, reach, false) {
                let t = hit.time_of_impact;
                let again = Ray::new(ray.point_at(t + 1e-7 * reach), d);
                let crosses_again = self.mesh.cast_local_ray(&again, reach, false).is_some();
                return Some((t, hit.normal.dot(axis_v).abs(), crosses_again));
            }
        }
        None
    }

    /// The skin's distance from the axis at (theta, z), or the error saying why there is no
    /// one distance (`at` names the place).
    fn radius(
        &self,
        path: &Path,
        theta: f64,
        z: f64,
        at: &dyn Fn() -> String,
    ) -> Result<f64, MeshError> {
        match self.cast(theta, z) {
            None => Err(err(
                path,
                format!(
                    "a ray from the axis {} meets no skin: the axis leaves the limb (give `axis` through it)",
                    at()
                ),
            )),
            Some((_, _, true)) => Err(err(
                path,
                format!(
                    "is not star-shaped from the limb axis: the ray {} crosses the skin more than once",
                    at()
                ),
            )),
            Some((t, _, false)) => Ok(t),
        }
    }

    /// Whether every ray of a 5-degree fan at height z meets the side (its face within 60
    /// degrees of parallel to the axis), not a cap.
    fn side_everywhere(&self, z: f64) -> bool {
        (0..72).all(|k| {
            let theta = 2.0 * PI * k as f64 / 72.0;
            matches!(self.cast(theta, z), Some((_, nz, false)) if nz < 0.5)
        })
    }
}

/// Where the limb starts and ends along its axis, between the surface's extremes `z0` and
/// `z1`: where an end is not cut square to the axis (a scan's cut, a tilted principal axis),
/// the rays near it meet the cap, not the side, and the limb starts where every ray of a
/// fan meets the side ([`AxisRays::side_everywhere`]), within a quarter of the length.
fn trimmed_ends(path: &Path, rays: &AxisRays, z0: f64, z1: f64) -> Result<(f64, f64), MeshError> {
    let length = z1 - z0;
    let step = (length / 2000.0).max(1e-5);
    let inset = 1e-4 * length;
    let end = |from: f64, dir: f64| -> Result<f64, MeshError> {
        let mut z = from;
        while (z - from).abs() < 0.25 * length {
            if rays.side_everywhere(z) {
                return Ok(z);
            }
            z += dir * step;
        }
        Err(err(
            path,
            format!(
                "the {} end is not cut across the limb axis within a quarter of the length (or the axis leaves the limb there): give `axis`",
                if dir > 0.0 { "bottom" } else { "top" }
            ),
        ))
    };
    let lo = end(z0 + inset, 1.0)?;
    let hi = end(z1 - inset, -1.0)?;
    let trim_lo = if lo > z0 + inset { lo } else { z0 };
    let trim_hi = if hi < z1 - inset { hi } else { z1 };
    Ok((trim_lo, trim_hi))
}

/// The surface's area, m^2.
fn surface_area(s: &Surface) -> f64 {
    s.triangles
        .iter()
        .map(|t| {
            0.5 * norm(cross(
                sub(s.vertices[t[1]], s.vertices[t[0]]),
                sub(s.vertices[t[2]], s.vertices[t[0]]),
            ))
        })
        .sum()
}

/// Read, check and sample a limb surface into the radius map the mesher uses.
pub fn limb_from_surface(
    path: &Path,
    unit_m: f64,
    axis: AxisChoice,
) -> Result<(RadiusMap, SurfaceReport), MeshError> {
    let s = read_surface(path, unit_m)?;
    let mesh = check_closed_outward(path, &s)?;
    let (volume, centroid, cov) = moments(&s);
    let (dir, point) = limb_axis(path, axis, centroid, &cov)?;
    let mut rays = AxisRays::new(&mesh, dir, point);
    let local: Vec<[f64; 3]> = s.vertices.iter().map(|p| rays.local(*p)).collect();
    let z0 = local.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    let z1 = local.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max);
    let length = z1 - z0;
    rays.reach = 10.0 * (length + local.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max));
    // Star-shaped from the axis at all? Ask at mid-length first, so that a limb that is not
    // hears that rather than a complaint about its ends.
    let mid = 0.5 * (z0 + z1);
    for k in 0..72 {
        let theta = 2.0 * PI * k as f64 / 72.0;
        let at = || format!("at {:.1} degrees, mid-length", theta.to_degrees());
        rays.radius(path, theta, mid, &at)?;
    }
    let inset = 1e-4 * length;
    let (trim_lo, trim_hi) = trimmed_ends(path, &rays, z0, z1)?;
    let length = trim_hi - trim_lo;
    let n_z = ((length / MAP_DZ_M).ceil() as usize).max(2) + 1;
    let radius: Result<Vec<f64>, MeshError> = (0..n_z * MAP_ANGLES)
        .into_par_iter()
        .map(|k| {
            let (iz, it) = (k / MAP_ANGLES, k % MAP_ANGLES);
            let z = trim_lo + (length * iz as f64 / (n_z - 1) as f64).clamp(inset, length - inset);
            let theta = 2.0 * PI * it as f64 / MAP_ANGLES as f64;
            let at = || {
                format!(
                    "at {:.1} degrees, {:.1} mm along the axis",
                    theta.to_degrees(),
                    (z - trim_lo) * 1e3
                )
            };
            rays.radius(path, theta, z, &at)
        })
        .collect();
    let radius_m = radius?;
    let r_lo = radius_m.iter().copied().fold(f64::INFINITY, f64::min);
    let r_hi = radius_m.iter().copied().fold(0.0, f64::max);
    let origin = [0, 1, 2].map(|i| point[i] + dir[i] * trim_lo);
    let source = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    Ok((
        RadiusMap {
            source,
            n_z,
            length_m: length,
            radius_m: radius_m.into(),
        },
        SurfaceReport {
            triangles: s.triangles.len(),
            vertices: s.vertices.len(),
            volume_m3: volume,
            area_m2: surface_area(&s),
            axis: dir,
            origin_m: origin,
            length_m: length,
            trimmed_m: [trim_lo - z0, z1 - trim_hi],
            radius_range_m: [r_lo, r_hi],
        },
    ))
}
