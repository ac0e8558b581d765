//! A simulate study's Rerun recording (`recording.rrd`): the bladders' p, pc, y and flow on the
//! `sim_time` timeline, the limb surface deforming (the FE skin, or for a lumped tissue a
//! cylinder whose bands move in by y_k), the bladder bands coloured by their pressure, the vein
//! points with their mean tissue pressure, and the summary as a document.

use crate::fe::{FeMesh, FeReduction};
use crate::output::RunSummary;
use crate::resolve::ResolvedStudy;
use cuffsim_dynamics::Trajectory;
use cuffsim_record::paths;
use cuffsim_record::scene::{self, Band, Surface, SurfaceFrame};
use cuffsim_record::series::{Index, Line, log_lines};
use cuffsim_record::{RecordError, Recorder};

/// The sample indices nearest to every multiple of `interval_s` over the run (the frames).
pub fn frame_indices(t: &[f64], interval_s: f64) -> Vec<usize> {
    let end = *t.last().unwrap_or(&0.0);
    let mut out = Vec::new();
    let mut k = 0usize;
    loop {
        let target = k as f64 * interval_s;
        if target > end + 1e-9 || t.is_empty() {
            break;
        }
        let i = t.partition_point(|&x| x < target).min(t.len() - 1);
        let i = if i > 0 && (t[i] - target).abs() > (target - t[i - 1]).abs() {
            i - 1
        } else {
            i
        };
        out.push(i);
        k += 1;
    }
    out
}

/// Frames of the recording's limb when the study gives no frame interval, s.
pub const DEFAULT_FRAME_INTERVAL_S: f64 = 1.0;

/// The bladders' series, one line per bladder and quantity (SI units, named in the legend).
pub fn log_bladders(rec: &Recorder, traj: &Trajectory) -> Result<(), RecordError> {
    let n = traj.bladders.len();
    let mut lines = Vec::new();
    for (k, b) in traj.bladders.iter().enumerate() {
        let colour = cuffsim_record::colour::line(k, n);
        for (q, unit, values) in [
            ("p", "Pa", &b.p_pa),
            ("pc", "Pa", &b.pc_pa),
            ("y", "m", &b.y_m),
            ("flow", "kg/s", &b.flow_kg_s),
        ] {
            lines.push(Line {
                path: paths::bladder_series(q, k + 1),
                name: format!("{q}{} ({unit})", k + 1),
                colour,
                values,
            });
        }
    }
    log_lines(
        &rec.rec,
        Index::Seconds(paths::SIM_TIME, &traj.time_s),
        &lines,
    )
}

/// A cylinder surface of the limb for a lumped tissue: `n_theta` around, rows at every band
/// edge and quarter band, each band's vertices displaced inward by its y_k.
pub(crate) fn lumped_limb(
    study: &ResolvedStudy,
    traj: &Trajectory,
    frames: &[usize],
) -> (Surface, Vec<SurfaceFrame>) {
    let n_theta = 48;
    let r = study.limb_radius_m;
    let mut zs: Vec<(f64, Option<usize>)> = Vec::new();
    for (k, b) in study.bladder_inputs.iter().enumerate() {
        let (z0, z1) = (
            b.z_center_m - 0.5 * b.width_m,
            b.z_center_m + 0.5 * b.width_m,
        );
        for q in 0..=4 {
            zs.push((z0 + (z1 - z0) * q as f64 / 4.0, Some(k)));
        }
    }
    let mut positions = Vec::new();
    let mut band_of = Vec::new();
    for (z, k) in &zs {
        for j in 0..n_theta {
            let a = std::f64::consts::TAU * j as f64 / n_theta as f64;
            positions.push([r * a.cos(), r * a.sin(), *z]);
            band_of.push(*k);
        }
    }
    let mut triangles = Vec::new();
    for row in 0..zs.len() - 1 {
        if zs[row].1 != zs[row + 1].1 {
            continue; // a seam between bands: leave the gap open
        }
        for j in 0..n_theta {
            let (a, b) = (
                (row * n_theta + j) as u32,
                (row * n_theta + (j + 1) % n_theta) as u32,
            );
            let (c, d) = (a + n_theta as u32, b + n_theta as u32);
            triangles.push([a, b, d]);
            triangles.push([a, d, c]);
        }
    }
    let frames = frames
        .iter()
        .map(|&i| SurfaceFrame {
            time_s: traj.time_s[i],
            displacement_m: positions
                .iter()
                .zip(&band_of)
                .map(|(p, k)| {
                    let y = k.map_or(0.0, |k| traj.bladders[k].y_m[i]);
                    let rho = (p[0] * p[0] + p[1] * p[1]).sqrt();
                    [-y * p[0] / rho, -y * p[1] / rho, 0.0]
                })
                .collect(),
        })
        .collect();
    (
        Surface {
            positions_m: positions,
            triangles,
        },
        frames,
    )
}

/// The FE skin (corner nodes of its quadratic triangles) and its displacement
/// `u = sum_j z_j phi_j` at the frames.
pub(crate) fn fe_skin(
    r: &FeReduction,
    areas: &[f64],
    traj: &Trajectory,
    frames: &[usize],
) -> Option<(Surface, Vec<SurfaceFrame>)> {
    let FeMesh::Tet(mesh) = &r.mesh else {
        return None;
    };
    let (pts, tris, orig, _) = cuffsim_mesh::vtk::skin_surface(mesh);
    let z = crate::fe::elastic_loads(&r.compliance.c_m3_pa, areas, traj);
    // Each 6-node triangle as four linear ones through its mid-side nodes.
    let mut triangles = Vec::new();
    for t in &tris {
        let [a, b, c, ab, bc, ca] = t.map(|i| i as u32);
        triangles.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    let frames = frames
        .iter()
        .map(|&i| SurfaceFrame {
            time_s: traj.time_s[i],
            displacement_m: crate::fe::displacement_at(r, &orig, &z[i]),
        })
        .collect();
    Some((
        Surface {
            positions_m: pts,
            triangles,
        },
        frames,
    ))
}

/// The summary as markdown.
fn summary_markdown(study: &ResolvedStudy, summary: &RunSummary) -> String {
    let mut s = format!(
        "# {}\n\n{}\n\n| bladder | peak p (kPa) | peak pc (mmHg) | hold pc (mmHg) | peak y (mm) | t90 p (s) |\n|---|---|---|---|---|---|\n",
        study.name, study.description
    );
    for b in &summary.bladders {
        s.push_str(&format!(
            "| {} | {:.2} | {:.1} | {:.1} | {:.3} | {:.2} |\n",
            b.bladder,
            b.peak_p_pa / 1e3,
            b.peak_pc_mmhg,
            b.mean_pc_hold_mmhg,
            b.peak_y_m * 1e3,
            b.t90_p_s
        ));
    }
    for w in &summary.warnings {
        s.push_str(&format!("\n**warning**: {w}\n"));
    }
    s.push_str(
        "\nVein values are the mean tissue stress -tr(sigma)/3, a tissue stress, not a transmural venous pressure.\n",
    );
    s
}

/// Log a whole simulate run. `vein_series[i][j]` is the Voigt stress at vein i, sample j.
pub fn log_run(
    rec: &Recorder,
    study: &ResolvedStudy,
    traj: &Trajectory,
    summary: &RunSummary,
    fe: Option<&FeReduction>,
    vein_series: Option<&[Vec<[f64; 6]>]>,
) -> Result<(), RecordError> {
    log_bladders(rec, traj)?;
    let interval = study.frame_interval_s.unwrap_or(DEFAULT_FRAME_INTERVAL_S);
    let frames = frame_indices(&traj.time_s, interval);
    if let Some((surface, frames)) = study.tissue.model().limb_surface(study, fe, traj, &frames) {
        scene::log_surface(&rec.rec, &surface, &frames, None)?;
    }
    let bands: Vec<Band> = study
        .bladder_inputs
        .iter()
        .map(|b| {
            let z = [
                b.z_center_m - 0.5 * b.width_m,
                b.z_center_m + 0.5 * b.width_m,
            ];
            let r = study
                .radius_profile_m
                .iter()
                .map(|p| p[1])
                .fold(study.limb_radius_m, f64::max);
            Band {
                bladder: b.bladder,
                z_m: z,
                radius_m: r + 0.002,
                sector_rad: b.sector_rad,
            }
        })
        .collect();
    let frame_times: Vec<f64> = frames.iter().map(|&i| traj.time_s[i]).collect();
    let p: Vec<Vec<f64>> = traj
        .bladders
        .iter()
        .map(|b| frames.iter().map(|&i| b.p_pa[i]).collect())
        .collect();
    scene::log_bands(&rec.rec, &bands, &frame_times, &p)?;
    if let (Some(r), Some(series)) = (fe, vein_series)
        && !r.veins.is_empty()
    {
        let names: Vec<String> = r.veins.iter().map(|v| v.name.clone()).collect();
        let positions: Vec<[f64; 3]> = r.veins.iter().map(|v| v.position_m).collect();
        let values: Vec<Vec<f64>> = series
            .iter()
            .map(|s| {
                frames
                    .iter()
                    .map(|&i| cuffsim_fem::sample::mean_pressure(&s[i]))
                    .collect()
            })
            .collect();
        scene::log_points(
            &rec.rec,
            paths::VEINS,
            &names,
            &positions,
            &frame_times,
            &values,
        )?;
    }
    scene::log_text(&rec.rec, paths::SUMMARY, &summary_markdown(study, summary))
}
