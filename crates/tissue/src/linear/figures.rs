//! What a run reports of a linear FE tissue (`summary.json`'s `tissue` block): each
//! footprint's effective stiffness, the neighbours' cross-talk, the pressure that reaches the
//! vein points, and the largest strain, from the reduction and the run's trajectory.

use super::reduction::FeReduction;
use crate::resolved::FeTissue;
use serde::Serialize;

/// Cross-talk between two bladders: C_ij / C_ii.
#[derive(Debug, Clone, Serialize)]
pub struct CrossTalk {
    /// Loaded bladder j (1-based).
    pub loaded: usize,
    /// Responding bladder i (1-based).
    pub responding: usize,
    /// C_ij / C_jj: inward volume under i per inward volume under j (negative: i's skin moves
    /// outward).
    pub ratio: f64,
}

/// The pressure that reaches a vein point over the run.
#[derive(Debug, Clone, Serialize)]
pub struct VeinFigures {
    /// Name.
    pub name: String,
    /// Largest mean tissue pressure -tr(sigma)/3 at the point over the run, Pa (a tissue stress,
    /// not a transmural venous pressure: no vein compliance is modelled).
    pub peak_mean_tissue_pressure_pa: f64,
    /// The bladder whose band covers the point's height (1-based), if any.
    pub bladder_above: Option<usize>,
    /// Transmission ratio: mean tissue pressure at the point per pascal of contact pressure on
    /// the bladder above it (from the unit-load solution).
    pub transmission_ratio: Option<f64>,
}

/// What `summary.json` says about an FE tissue.
#[derive(Debug, Clone, Serialize)]
pub struct TissueSummary {
    /// "fe" or "axisymmetric".
    pub model: &'static str,
    /// Effective lumped stiffness of each bladder's footprint, A_k / C_kk, Pa/m.
    pub effective_stiffness_pa_m: Vec<f64>,
    /// Neighbours' cross-talk ratios.
    pub crosstalk: Vec<CrossTalk>,
    /// Vein points.
    pub veins: Vec<VeinFigures>,
    /// Largest principal strain magnitude in the tissue over the sampled times (at every
    /// element's nodes), dimensionless; the model is small-strain and warns above 0.1.
    pub max_strain: Option<f64>,
    /// Where and when that strain is, and which points and times were searched.
    pub max_strain_at: Option<MaxStrain>,
}

/// The largest tissue strain of a run, located.
#[derive(Debug, Clone, Serialize)]
pub struct MaxStrain {
    /// Largest |principal strain|, dimensionless.
    pub strain: f64,
    /// Where, m (axisymmetric: (r, 0, z)).
    pub position_m: [f64; 3],
    /// When, s.
    pub time_s: f64,
    /// The points and times searched.
    pub sampled_at: &'static str,
}

/// The elastic loads z(t) = C^-1 dV(t) at each sample (dV_k = A_k y_k).
pub fn elastic_loads(
    c: &[f64],
    areas: &[f64],
    traj: &cuffsim_dynamics::Trajectory,
) -> Vec<Vec<f64>> {
    let n = areas.len();
    let cm = faer::Mat::from_fn(n, n, |i, j| c[i * n + j]);
    let lu = cm.partial_piv_lu();
    use faer::linalg::solvers::Solve;
    (0..traj.time_s.len())
        .map(|i| {
            let dv = faer::Mat::from_fn(n, 1, |k, _| areas[k] * traj.bladders[k].y_m[i]);
            let z = lu.solve(&dv);
            (0..n).map(|k| z[(k, 0)]).collect()
        })
        .collect()
}

/// Summary figures of an FE tissue over a run, and the vein stresses over time (total stress
/// sum_j pc_j sigma_j, docs/model.md section 5). Strains are checked at up to 200 sample times.
pub fn tissue_summary(
    fe: &FeTissue,
    r: &FeReduction,
    areas: &[f64],
    traj: &cuffsim_dynamics::Trajectory,
) -> (TissueSummary, Vec<Vec<[f64; 6]>>) {
    let c = &r.compliance.c_m3_pa;
    let n = areas.len();
    let crosstalk = (0..n)
        .flat_map(|j| {
            [j.wrapping_sub(1), j + 1]
                .into_iter()
                .filter(move |&i| i < n)
                .map(move |i| CrossTalk {
                    loaded: j + 1,
                    responding: i + 1,
                    ratio: c[i * n + j] / c[j * n + j],
                })
        })
        .collect();
    // Vein stress over time: sigma(t) = sum_j pc_j(t) sigma_j.
    let vein_series: Vec<Vec<[f64; 6]>> = r
        .veins
        .iter()
        .map(|v| {
            (0..traj.time_s.len())
                .map(|i| {
                    let mut s = [0.0; 6];
                    for (j, sj) in v.stress_per_pa.iter().enumerate() {
                        for q in 0..6 {
                            s[q] += traj.bladders[j].pc_pa[i] * sj[q];
                        }
                    }
                    s
                })
                .collect()
        })
        .collect();
    let veins =
        r.veins
            .iter()
            .zip(&vein_series)
            .map(|(v, series)| {
                let above = fe.footprints.iter().position(|f| {
                    f.contains(v.position_m[2], v.position_m[1].atan2(v.position_m[0]))
                });
                VeinFigures {
                    name: v.name.clone(),
                    peak_mean_tissue_pressure_pa: series
                        .iter()
                        .map(cuffsim_fem::small_strain::sample::mean_pressure)
                        .fold(f64::NEG_INFINITY, f64::max),
                    bladder_above: above.map(|k| k + 1),
                    transmission_ratio: above.map(|k| v.mean_pressure_per_pa[k]),
                }
            })
            .collect();
    // Strains at up to 200 of the output samples, at every element's nodes (cuffsim_fem::small_strain::strain).
    let step = (traj.time_s.len() / 200).max(1);
    let loads: Vec<Vec<f64>> = elastic_loads(c, areas, traj)
        .into_iter()
        .step_by(step)
        .collect();
    let peak = r.mesh.peak_strain(&r.compliance.phi, &loads);
    let max_strain = peak.map(|p| MaxStrain {
        strain: p.strain,
        position_m: p.position_m,
        time_s: traj.time_s[p.load_index * step],
        sampled_at: "every node of every element (corners and mid-edges), at up to 200 output times",
    });
    (
        TissueSummary {
            model: fe.model_name(),
            effective_stiffness_pa_m: (0..n).map(|k| areas[k] / c[k * n + k]).collect(),
            crosstalk,
            veins,
            max_strain: max_strain.as_ref().map(|m| m.strain),
            max_strain_at: max_strain,
        },
        vein_series,
    )
}

/// The displacement `u = sum_j z_j phi_j` at mesh nodes `nodes` for elastic loads `z` (Pa),
/// m.
pub fn displacement_at(r: &FeReduction, nodes: &[usize], z: &[f64]) -> Vec<[f64; 3]> {
    nodes
        .iter()
        .map(|&n| {
            let mut v = [0.0; 3];
            for (j, phi) in r.compliance.phi.iter().enumerate() {
                for c in 0..3 {
                    v[c] += z[j] * phi[3 * n + c];
                }
            }
            v
        })
        .collect()
}
