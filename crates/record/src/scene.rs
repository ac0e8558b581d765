//! The 3D scene: the limb surface deforming over time (a `Mesh3D` whose triangles are logged
//! once and whose vertex positions and colours are logged per frame), coloured by the skin
//! displacement with a legend beside it; the bladder bands as rings around the limb coloured by
//! their pressure; sample points (veins) coloured and labelled by their value.
//!
//! Frames are decimated by the caller (every `frame_interval` of the study): a 38 s cycle at
//! 1 s is 39 frames of the surface, however fine the time integration's samples are.

use crate::colour::viridis;
use crate::paths;
use crate::sink::RecordError;
use rerun::{LineStrips3D, Mesh3D, Points3D, RecordingStream, TextDocument};

fn stream(e: impl std::fmt::Display) -> RecordError {
    RecordError::Stream(e.to_string())
}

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

/// A bladder band: a ring pair at the band's ends around the limb.
#[derive(Debug, Clone)]
pub struct Band {
    /// Bladder number, 1-based.
    pub bladder: usize,
    /// Band ends along the axis, m.
    pub z_m: [f64; 2],
    /// Radius of the rings (the skin's, a little outside), m.
    pub radius_m: f64,
    /// Angular extent (centre, half-angle), rad; None: all round.
    pub sector_rad: Option<[f64; 2]>,
}

fn f32x3(p: [f64; 3]) -> [f32; 3] {
    [p[0] as f32, p[1] as f32, p[2] as f32]
}

/// Log the surface and its frames, coloured by displacement magnitude on [0, `scale_m`]
/// (the largest over all frames when None), with a legend of five labelled swatches.
pub fn log_surface(
    rec: &RecordingStream,
    surface: &Surface,
    frames: &[SurfaceFrame],
    scale_m: Option<f64>,
) -> Result<(), RecordError> {
    let largest = frames
        .iter()
        .flat_map(|f| f.displacement_m.iter())
        .map(|u| (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt())
        .fold(0.0, f64::max);
    let scale = scale_m.unwrap_or(largest).max(1e-12);
    rec.log_static(
        paths::SKIN,
        &Mesh3D::update_fields().with_triangle_indices(surface.triangles.iter().copied()),
    )
    .map_err(stream)?;
    for f in frames {
        rec.set_duration_secs(paths::SIM_TIME, f.time_s);
        let pos: Vec<[f32; 3]> = surface
            .positions_m
            .iter()
            .zip(&f.displacement_m)
            .map(|(x, u)| f32x3([x[0] + u[0], x[1] + u[1], x[2] + u[2]]))
            .collect();
        let colours: Vec<[u8; 4]> = f
            .displacement_m
            .iter()
            .map(|u| viridis((u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt() / scale))
            .collect();
        rec.log(
            paths::SKIN,
            &Mesh3D::update_fields()
                .with_vertex_positions(pos)
                .with_vertex_colors(colours),
        )
        .map_err(stream)?;
    }
    // The legend: five swatches in a column beside the limb, labelled in mm.
    let (mut xmax, mut zmin, mut zmax) = (f64::MIN, f64::MAX, f64::MIN);
    for p in &surface.positions_m {
        xmax = xmax.max(p[0]);
        zmin = zmin.min(p[2]);
        zmax = zmax.max(p[2]);
    }
    let swatches: Vec<f64> = (0..5).map(|i| i as f64 / 4.0).collect();
    rec.log_static(
        paths::SKIN_LEGEND,
        &Points3D::new(
            swatches
                .iter()
                .map(|s| f32x3([xmax * 1.4, 0.0, zmin + s * (zmax - zmin)])),
        )
        .with_colors(swatches.iter().map(|&s| viridis(s)))
        .with_radii([((zmax - zmin) * 0.03) as f32])
        .with_labels(
            swatches
                .iter()
                .map(|s| format!("|u| {:.2} mm", s * scale * 1e3)),
        ),
    )
    .map_err(stream)?;
    Ok(())
}

/// A ring of `n` points at height z (or the arc of a sector).
fn ring(radius: f64, z: f64, sector: Option<[f64; 2]>) -> Vec<[f32; 3]> {
    let n = 72;
    let (a0, a1) = match sector {
        Some([c, h]) => (c - h, c + h),
        None => (0.0, std::f64::consts::TAU),
    };
    (0..=n)
        .map(|i| {
            let a = a0 + (a1 - a0) * i as f64 / n as f64;
            f32x3([radius * a.cos(), radius * a.sin(), z])
        })
        .collect()
}

/// Log the bands, each coloured by its bladder's pressure at `times_s` (`pressure_pa[k][i]`,
/// normalised by the largest of all).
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
        rec.log_static(
            path.as_str(),
            &LineStrips3D::new([
                ring(band.radius_m, band.z_m[0], band.sector_rad),
                ring(band.radius_m, band.z_m[1], band.sector_rad),
            ])
            .with_radii([0.0008f32])
            .with_labels([format!("bladder {}", band.bladder)]),
        )
        .map_err(stream)?;
        for (t, pk) in times_s.iter().zip(p) {
            rec.set_duration_secs(paths::SIM_TIME, *t);
            rec.log(
                path.as_str(),
                &LineStrips3D::update_fields().with_colors([viridis(pk / largest)]),
            )
            .map_err(stream)?;
        }
    }
    Ok(())
}

/// Log named points with a value per time (`values_pa[i][j]`: point i at time j), coloured on
/// [0, largest] and labelled with the value in mmHg.
pub fn log_points(
    rec: &RecordingStream,
    path: &str,
    names: &[String],
    positions_m: &[[f64; 3]],
    times_s: &[f64],
    values_pa: &[Vec<f64>],
) -> Result<(), RecordError> {
    let largest = values_pa
        .iter()
        .flatten()
        .map(|v| v.abs())
        .fold(0.0, f64::max)
        .max(1e-12);
    rec.log_static(
        path,
        &Points3D::new(positions_m.iter().map(|p| f32x3(*p))).with_radii([0.003f32]),
    )
    .map_err(stream)?;
    for (j, t) in times_s.iter().enumerate() {
        rec.set_duration_secs(paths::SIM_TIME, *t);
        rec.log(
            path,
            &Points3D::update_fields()
                .with_colors(values_pa.iter().map(|v| viridis(v[j].abs() / largest)))
                .with_labels(
                    names
                        .iter()
                        .zip(values_pa)
                        .map(|(n, v)| format!("{n}: {:.1} mmHg", v[j] / 133.322_387_415)),
                ),
        )
        .map_err(stream)?;
    }
    Ok(())
}

/// Log a markdown document (static).
pub fn log_text(rec: &RecordingStream, path: &str, markdown: &str) -> Result<(), RecordError> {
    rec.log_static(path, &TextDocument::from_markdown(markdown))
        .map_err(stream)
}
