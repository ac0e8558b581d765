//! The 3D scene and its colour bar, logged in bulk (one columnar send per entity, whatever the
//! number of frames):
//!
//! - the limb surface deforming over time: a `Mesh3D` whose triangles are logged once and
//!   whose vertex positions and colours (the displacement magnitude on the viridis map) are
//!   sent as one column over the frames; the undeformed limb's outline (cuts of the rest
//!   surface) beside it, so the deformation reads against where the skin was;
//! - the colour bar of the map, a 2D image with tick labels in mm, for a view of its own (a
//!   legend among the 3D objects overlaps them from most viewpoints);
//! - the bladder bands, in each bladder's own colour (the colour of its lines on every plot),
//!   their line width growing with the bladder's pressure; one number beside each band;
//! - sample points (veins) as small spheres with one name each, coloured by their value.
//!
//! Frames are decimated by the caller (every `frame_interval` of the study): a 38 s cycle at
//! 1 s is 39 frames of the surface, however fine the time integration's samples are.

use crate::colour::viridis;
use crate::columns;
use crate::error::RecordError;
use crate::paths;
use rerun::{
    Image, LineStrips3D, Mesh3D, Points2D, Points3D, RecordingStream, TextDocument, TimeColumn,
    ViewCoordinates,
};

/// A triangulated surface, m.
#[derive(Debug, Clone)]
pub struct Surface {
    /// Vertex positions at rest, m.
    pub positions_m: Vec<[f64; 3]>,
    /// Triangles (vertex indices, outward).
    pub triangles: Vec<[u32; 3]>,
}

/// One frame of the surface.
#[derive(Debug, Clone)]
pub struct SurfaceFrame {
    /// Time, s.
    pub time_s: f64,
    /// Displacement of each vertex, m.
    pub displacement_m: Vec<[f64; 3]>,
}

/// A bladder band around the limb.
#[derive(Debug, Clone)]
pub struct Band {
    /// Bladder number, 1-based.
    pub bladder: usize,
    /// The band's edges: polylines around the limb (each a list of points), m.
    pub edges_m: Vec<Vec<[f64; 3]>>,
    /// Where its number is written, m.
    pub label_at_m: [f64; 3],
    /// Its colour (the bladder's line colour), RGBA.
    pub colour: [u8; 4],
}

fn f32x3(p: [f64; 3]) -> [f32; 3] {
    [p[0] as f32, p[1] as f32, p[2] as f32]
}

fn norm(u: &[f64; 3]) -> f64 {
    (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt()
}

/// The scene's axes: z along the limb, up (the viewer's default camera then sees the limb
/// standing, side on).
pub fn log_axes(rec: &RecordingStream) -> Result<(), RecordError> {
    rec.log_static(paths::LIMB, &ViewCoordinates::RIGHT_HAND_Z_UP())
        .map_err(RecordError::stream)
}

/// Log the surface and its frames, coloured by displacement magnitude on [0, `scale_m`]
/// (the largest over all frames when None), the undeformed outline, and the colour bar.
pub fn log_surface(
    rec: &RecordingStream,
    surface: &Surface,
    frames: &[SurfaceFrame],
    scale_m: Option<f64>,
) -> Result<(), RecordError> {
    let largest = frames
        .iter()
        .flat_map(|f| f.displacement_m.iter())
        .map(norm)
        .fold(0.0, f64::max);
    let scale = scale_m.unwrap_or(largest).max(1e-12);
    rec.log_static(
        paths::SKIN,
        &Mesh3D::update_fields().with_triangle_indices(surface.triangles.iter().copied()),
    )
    .map_err(RecordError::stream)?;
    let n = surface.positions_m.len();
    let mut positions = Vec::with_capacity(n * frames.len());
    let mut colours = Vec::with_capacity(n * frames.len());
    for f in frames {
        for (x, u) in surface.positions_m.iter().zip(&f.displacement_m) {
            positions.push(f32x3([x[0] + u[0], x[1] + u[1], x[2] + u[2]]));
            colours.push(viridis(norm(u) / scale));
        }
    }
    let times = TimeColumn::new_duration_secs(paths::SIM_TIME, frames.iter().map(|f| f.time_s));
    let rows = || std::iter::repeat_n(n, frames.len());
    rec.send_columns(
        paths::SKIN,
        [times],
        [
            columns::column(
                columns::positions(&positions)?,
                Mesh3D::descriptor_vertex_positions(),
                rows(),
            )?,
            columns::column(
                columns::colours(&colours),
                Mesh3D::descriptor_vertex_colors(),
                rows(),
            )?,
        ],
    )
    .map_err(RecordError::stream)?;
    log_rest_outline(rec, surface)?;
    log_colour_bar(rec, scale * 1e3)
}

/// Where a plane `n . x = d` cuts the surface: one segment per triangle it crosses.
pub fn cut(surface: &Surface, normal: [f64; 3], d: f64) -> Vec<[[f64; 3]; 2]> {
    let s = |p: &[f64; 3]| normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2] - d;
    let mut out = Vec::new();
    for t in &surface.triangles {
        let p = t.map(|i| surface.positions_m[i as usize]);
        let v = p.map(|q| s(&q));
        let mut hits = Vec::with_capacity(2);
        for (a, b) in [(0, 1), (1, 2), (2, 0)] {
            if (v[a] < 0.0) != (v[b] < 0.0) {
                let f = v[a] / (v[a] - v[b]);
                hits.push([0, 1, 2].map(|k| p[a][k] + f * (p[b][k] - p[a][k])));
            }
        }
        if let [a, b] = hits[..] {
            out.push([a, b]);
        }
    }
    out
}

/// The undeformed limb's outline: its cuts by the planes x = 0 and y = 0 (the silhouettes seen
/// from the front and the side), thin and grey.
fn log_rest_outline(rec: &RecordingStream, surface: &Surface) -> Result<(), RecordError> {
    let mut strips: Vec<Vec<[f32; 3]>> = Vec::new();
    for normal in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        strips.extend(
            cut(surface, normal, 0.0)
                .into_iter()
                .map(|[a, b]| vec![f32x3(a), f32x3(b)]),
        );
    }
    rec.log_static(
        paths::SKIN_REST,
        &LineStrips3D::new(strips)
            .with_colors([[150u8, 150, 150, 255]])
            .with_radii([rerun::Radius::new_ui_points(1.0)]),
    )
    .map_err(RecordError::stream)
}

/// The colour bar: a vertical viridis image (0 at the bottom), with labelled ticks at 0, 1/4,
/// ..., 1 of `scale_mm` to its right.
fn log_colour_bar(rec: &RecordingStream, scale_mm: f64) -> Result<(), RecordError> {
    let (w, h) = (24u32, 256u32);
    let mut rgba = Vec::with_capacity((w * h * 4) as usize);
    for row in 0..h {
        let c = viridis(1.0 - row as f64 / (h - 1) as f64);
        for _ in 0..w {
            rgba.extend_from_slice(&c);
        }
    }
    rec.log_static(
        format!("{}/bar", paths::COLOUR_BAR),
        &Image::from_rgba32(rgba, [w, h]),
    )
    .map_err(RecordError::stream)?;
    let ticks: Vec<f64> = (0..5).map(|i| i as f64 / 4.0).collect();
    rec.log_static(
        format!("{}/ticks", paths::COLOUR_BAR),
        &Points2D::new(
            ticks
                .iter()
                .map(|s| [w as f32 + 4.0, (1.0 - *s as f32) * (h - 1) as f32]),
        )
        .with_radii([2.0f32])
        .with_colors([[220u8, 220, 220, 255]])
        .with_labels(ticks.iter().map(|s| format!("{:.2} mm", s * scale_mm)))
        .with_show_labels(true),
    )
    .map_err(RecordError::stream)
}

/// A ring of `n` points at height z (or the arc of a sector centre +- half-angle), radius m.
pub fn ring(radius: f64, z: f64, sector: Option<[f64; 2]>) -> Vec<[f64; 3]> {
    let n = 72;
    let (a0, a1) = match sector {
        Some([c, h]) => (c - h, c + h),
        None => (0.0, std::f64::consts::TAU),
    };
    (0..=n)
        .map(|i| {
            let a = a0 + (a1 - a0) * i as f64 / n as f64;
            [radius * a.cos(), radius * a.sin(), z]
        })
        .collect()
}

/// The line width of a band at pressure p of the largest `largest`, m: 0.4 mm empty to 2.4 mm
/// at the largest pressure of the run.
fn band_width_m(p: f64, largest: f64) -> f32 {
    (0.0004 + 0.002 * (p / largest).clamp(0.0, 1.0)) as f32
}

/// Log the bands in their bladders' colours, each one's line width following its pressure at
/// `times_s` (`pressure_pa[k][i]`, on the largest of all), and their numbers.
pub fn log_bands(
    rec: &RecordingStream,
    bands: &[Band],
    times_s: &[f64],
    pressure_pa: &[Vec<f64>],
) -> Result<(), RecordError> {
    let largest = pressure_pa
        .iter()
        .flatten()
        .copied()
        .fold(0.0, f64::max)
        .max(1e-12);
    for (band, p) in bands.iter().zip(pressure_pa) {
        let path = paths::band(band.bladder);
        let strips = band.edges_m.len();
        rec.log_static(
            path.as_str(),
            &LineStrips3D::new(
                band.edges_m
                    .iter()
                    .map(|e| e.iter().map(|q| f32x3(*q)).collect::<Vec<_>>()),
            )
            .with_colors([band.colour]),
        )
        .map_err(RecordError::stream)?;
        let radii: Vec<f32> = p
            .iter()
            .flat_map(|pk| std::iter::repeat_n(band_width_m(*pk, largest), strips))
            .collect();
        rec.send_columns(
            path.as_str(),
            [TimeColumn::new_duration_secs(
                paths::SIM_TIME,
                times_s.iter().copied(),
            )],
            LineStrips3D::update_fields()
                .with_radii(radii)
                .columns(std::iter::repeat_n(strips, times_s.len()))
                .map_err(RecordError::stream)?,
        )
        .map_err(RecordError::stream)?;
    }
    rec.log_static(
        paths::BAND_LABELS,
        &Points3D::new(bands.iter().map(|b| f32x3(b.label_at_m)))
            .with_colors(bands.iter().map(|b| b.colour))
            .with_radii([rerun::Radius::new_ui_points(3.0)])
            .with_labels(bands.iter().map(|b| b.bladder.to_string()))
            .with_show_labels(true),
    )
    .map_err(RecordError::stream)
}

/// Log named points inside the limb (veins) as small spheres coloured per time by their value
/// (`values[i][j]`: point i at time j, on [0, largest |value|]), each named once at the end of a
/// leader line that runs out of the limb on its -x side to `label_at_m[i]` (points close
/// together inside the limb would otherwise have their names drawn over each other).
pub fn log_points(
    rec: &RecordingStream,
    path: &str,
    names: &[String],
    positions_m: &[[f64; 3]],
    label_at_m: &[[f64; 3]],
    times_s: &[f64],
    values: &[Vec<f64>],
) -> Result<(), RecordError> {
    let largest = values
        .iter()
        .flatten()
        .map(|v| v.abs())
        .fold(0.0, f64::max)
        .max(1e-12);
    rec.log_static(
        path,
        &Points3D::new(positions_m.iter().map(|p| f32x3(*p))).with_radii([0.003f32]),
    )
    .map_err(RecordError::stream)?;
    rec.log_static(
        format!("{path}/leaders"),
        &LineStrips3D::new(
            positions_m
                .iter()
                .zip(label_at_m)
                .map(|(a, b)| vec![f32x3(*a), f32x3(*b)]),
        )
        .with_colors([[200u8, 200, 200, 255]])
        .with_radii([rerun::Radius::new_ui_points(1.0)]),
    )
    .map_err(RecordError::stream)?;
    rec.log_static(
        format!("{path}/names"),
        &Points3D::new(label_at_m.iter().map(|p| f32x3(*p)))
            .with_radii([rerun::Radius::new_ui_points(2.0)])
            .with_colors([[200u8, 200, 200, 255]])
            .with_labels(names.iter().cloned())
            .with_show_labels(true),
    )
    .map_err(RecordError::stream)?;
    let colours: Vec<[u8; 4]> = (0..times_s.len())
        .flat_map(|j| values.iter().map(move |v| viridis(v[j].abs() / largest)))
        .collect();
    rec.send_columns(
        path,
        [TimeColumn::new_duration_secs(
            paths::SIM_TIME,
            times_s.iter().copied(),
        )],
        Points3D::update_fields()
            .with_colors(colours)
            .columns(std::iter::repeat_n(names.len(), times_s.len()))
            .map_err(RecordError::stream)?,
    )
    .map_err(RecordError::stream)
}

/// Log tubes through the limb (veins) as line strips, one per segment between consecutive
/// stations, at `path/<name>`: per time, each segment coloured by its value (`values[i][j][k]`:
/// tube i, time j, station k, on [0, the largest value]) and as thick as the tube's radius
/// (`radii_m[i][j][k]`, at least 0.5 mm so a collapsed vein stays visible).
pub fn log_tubes(
    rec: &RecordingStream,
    path: &str,
    names: &[String],
    stations_m: &[Vec<[f64; 3]>],
    times_s: &[f64],
    values: &[Vec<Vec<f64>>],
    radii_m: &[Vec<Vec<f64>>],
) -> Result<(), RecordError> {
    let largest = (values.iter().flatten().flatten())
        .map(|v| v.abs())
        .fold(0.0, f64::max)
        .max(1e-12);
    for (i, name) in names.iter().enumerate() {
        let at = format!("{path}/{name}");
        let stations = &stations_m[i];
        let segments = stations.len().saturating_sub(1);
        rec.log_static(
            at.as_str(),
            &LineStrips3D::new(stations.windows(2).map(|w| vec![f32x3(w[0]), f32x3(w[1])])),
        )
        .map_err(RecordError::stream)?;
        // A segment between stations k and k + 1 takes their mean.
        let mean = |v: &[f64], k: usize| 0.5 * (v[k] + v[k + 1]);
        let colours: Vec<[u8; 4]> = (values[i].iter())
            .flat_map(|v| (0..segments).map(move |k| viridis(mean(v, k).abs() / largest)))
            .collect();
        let radii: Vec<f32> = (radii_m[i].iter())
            .flat_map(|r| (0..segments).map(move |k| mean(r, k).max(5e-4) as f32))
            .collect();
        rec.send_columns(
            at.as_str(),
            [TimeColumn::new_duration_secs(
                paths::SIM_TIME,
                times_s.iter().copied(),
            )],
            LineStrips3D::update_fields()
                .with_colors(colours)
                .with_radii(radii)
                .columns(std::iter::repeat_n(segments, times_s.len()))
                .map_err(RecordError::stream)?,
        )
        .map_err(RecordError::stream)?;
    }
    Ok(())
}

/// Log a markdown document (static).
pub fn log_text(rec: &RecordingStream, path: &str, markdown: &str) -> Result<(), RecordError> {
    rec.log_static(path, &TextDocument::from_markdown(markdown))
        .map_err(RecordError::stream)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed cylinder of radius 1 and height 2, as quads split in two.
    fn cylinder(n: usize) -> Surface {
        let mut positions_m = Vec::new();
        for z in [0.0, 2.0] {
            for j in 0..n {
                let a = std::f64::consts::TAU * j as f64 / n as f64;
                positions_m.push([a.cos(), a.sin(), z]);
            }
        }
        let mut triangles = Vec::new();
        for j in 0..n {
            let (a, b) = (j as u32, ((j + 1) % n) as u32);
            triangles.push([a, b, b + n as u32]);
            triangles.push([a, b + n as u32, a + n as u32]);
        }
        Surface {
            positions_m,
            triangles,
        }
    }

    #[test]
    fn a_plane_through_the_axis_cuts_a_cylinder_along_two_lines() {
        // Independent: the cut of x^2 + y^2 = 1 by x = 0 is the lines (0, +-1, z); a polygon of
        // an even number of sides has a vertex there, an odd one has an edge at cos(pi/n).
        let s = cylinder(16);
        let segs = cut(&s, [1.0, 0.0, 0.0], 1e-9);
        assert!(!segs.is_empty());
        let length: f64 = segs
            .iter()
            .map(|[a, b]| {
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            })
            .sum();
        // Both lines, full height, through the quads' diagonals or edges: at least 2 x 2.
        assert!(length >= 4.0 - 1e-9, "{length}");
        for [a, b] in &segs {
            assert!(a[0].abs() < 1e-6 && b[0].abs() < 1e-6);
            assert!((a[1].abs() - 1.0).abs() < 0.02 && (b[1].abs() - 1.0).abs() < 0.02);
        }
        // A plane that misses it cuts nothing.
        assert!(cut(&s, [1.0, 0.0, 0.0], 1.5).is_empty());
    }

    #[test]
    fn ring_closes_and_sectors_span_their_angle() {
        let r = ring(0.05, 0.1, None);
        let (a, b) = (r[0], r[r.len() - 1]);
        assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
        let s = ring(0.05, 0.1, Some([0.0, 0.5]));
        let a0 = s[0][1].atan2(s[0][0]);
        let a1 = s[s.len() - 1][1].atan2(s[s.len() - 1][0]);
        assert!((a0 + 0.5).abs() < 1e-12 && (a1 - 0.5).abs() < 1e-12);
        assert!(band_width_m(0.0, 1.0) < band_width_m(1.0, 1.0));
    }
}
