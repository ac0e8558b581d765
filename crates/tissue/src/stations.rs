//! The stress a vein reads from the tissue around it: the mean tissue pressure -tr(sigma)/3 at
//! each station of each vein line at each sample of a run (docs/model.md section 9), from a linear
//! tissue's unit-load fields or a large-strain tissue's reduced model; zero in a tissue without
//! a field (the lumped springs). One-way coupling: the veins' collapse does not change the
//! tissue's stress.

use crate::large_strain::LargeStrainResponse;
use crate::linear::reduction::{FeReduction, fields_at_modulus};
use crate::mesh::FeMesh;
use crate::resolved::FeTissue;
use cuffsim_dynamics::Trajectory;
use cuffsim_fem::reduced::{ReducedError, ReducedModel, StressProbe};
use cuffsim_fem::small_strain::sample::mean_pressure;
use rayon::prelude::*;
use std::borrow::Cow;

/// Why the stations' pressures could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StationError {
    /// Station `station` of line `line` lies outside the tissue (an input problem).
    #[error("station {station} of line {line} lies outside the tissue")]
    Outside {
        /// The line, 0-based.
        line: usize,
        /// The station, 0-based.
        station: usize,
    },
    /// Station `station` of line `line` lies in an element of a rod (an input problem): the
    /// rod's stress is not the soft tissue's a vein reads.
    #[error("station {station} of line {line} lies in rod `{rod}`")]
    InRod {
        /// The line, 0-based.
        line: usize,
        /// The station, 0-based.
        station: usize,
        /// The rod's name.
        rod: String,
    },
    /// The large-strain tissue gave no state at a sample.
    #[error("the large-strain tissue's stress at the vein stations at t = {time_s:.6} s: {why}")]
    Tissue {
        /// The sample.
        time_s: f64,
        /// Why.
        why: String,
    },
}

/// The tissue a run's vein stations read their external pressure from.
pub enum StationTissue<'a> {
    /// A linear finite-element tissue: the unit-load fields on `mesh` at `fe`'s modulus; the
    /// pressure is `sum_j pc_j(t) m_j`.
    Linear {
        /// The tissue (its materials).
        fe: &'a FeTissue,
        /// Its mesh.
        mesh: &'a FeMesh,
        /// The displacements under a unit pressure on each footprint, m/Pa.
        phi: Cow<'a, [Vec<f64>]>,
        /// In the mixed form, the pressures under a unit pressure on each footprint, Pa/Pa.
        pressure: Option<&'a [Vec<f64>]>,
    },
    /// A large-strain tissue: its reduced model's state under each sample's contact
    /// pressures, from `response`'s surface of its coordinates, read at the response's load
    /// scale s = E_ref / E (every modulus proportional to E: the stress under p on E is the
    /// one under s p on E_ref, over s).
    LargeStrain {
        /// The tissue (its regions).
        fe: &'a FeTissue,
        /// The model, trained at E_ref.
        model: &'a ReducedModel,
        /// The tissue the cycle ran on: the model's surfaces at the run's load scale.
        response: Cow<'a, LargeStrainResponse>,
    },
    /// A tissue without a field inside the limb (the lumped springs under the bladders): every
    /// station reads 0, and the veins feel a bladder only through a sinus it presses.
    Unloaded,
}

impl<'a> StationTissue<'a> {
    /// A linear tissue from its reduction at its own modulus (a single run's).
    pub fn linear(fe: &'a FeTissue, r: &'a FeReduction) -> Self {
        StationTissue::Linear {
            fe,
            mesh: &r.mesh,
            phi: Cow::Borrowed(&r.compliance.phi),
            pressure: r.compliance.pressure.as_deref(),
        }
    }

    /// A linear tissue from a reduction at unit modulus (a sweep's or an optimiser's shared
    /// one), its fields scaled to `youngs_modulus_pa` as
    /// [`FeReduction::scale_to_modulus`] scales a single run's: the same bits as that run.
    pub fn linear_at_modulus(
        fe: &'a FeTissue,
        unit: &'a FeReduction,
        youngs_modulus_pa: f64,
    ) -> Self {
        StationTissue::Linear {
            fe,
            mesh: &unit.mesh,
            phi: Cow::Owned(fields_at_modulus(&unit.compliance.phi, youngs_modulus_pa)),
            pressure: unit.compliance.pressure.as_deref(),
        }
    }

    /// The mean tissue pressure at every station of every line of `lines` at every sample of
    /// `traj`, Pa: per line, per sample, per station.
    pub fn mean_pressures(
        &self,
        lines: &[&[[f64; 3]]],
        traj: &Trajectory,
    ) -> Result<Vec<Vec<Vec<f64>>>, StationError> {
        match self {
            StationTissue::Linear {
                fe,
                mesh,
                phi,
                pressure,
            } => (lines.iter().enumerate())
                .map(|(l, stations)| {
                    linear_pressures(fe, mesh, (phi, *pressure), (l, stations), traj)
                })
                .collect(),
            StationTissue::LargeStrain {
                fe,
                model,
                response,
            } => large_strain_pressures((fe, model), response, lines, traj),
            StationTissue::Unloaded => Ok((lines.iter())
                .map(|stations| vec![vec![0.0; stations.len()]; traj.time_s.len()])
                .collect()),
        }
    }

    /// The mean tissue pressure at every station of every line of `lines` per pascal of
    /// contact pressure on each of the `footprints` footprints, about the unloaded limb, Pa/Pa:
    /// per line, per station, per footprint. By reciprocity it is also the volume the skin
    /// under a footprint is pushed out by per unit of volume a vein gains at the station (a
    /// point dilatation's work against the footprint's load; docs/model.md section 9). Linear
    /// tissue: its unit fields; large strain: the secant to 1 mmHg; lumped: 0.
    pub fn per_pascal(
        &self,
        lines: &[&[[f64; 3]]],
        footprints: usize,
    ) -> Result<Vec<Vec<Vec<f64>>>, StationError> {
        match self {
            StationTissue::Linear {
                fe,
                mesh,
                phi,
                pressure,
            } => (lines.iter().enumerate())
                .map(|(l, stations)| linear_per_pascal(fe, mesh, (phi, *pressure), (l, stations)))
                .collect(),
            StationTissue::LargeStrain {
                fe,
                model,
                response,
            } => large_strain_per_pascal((fe, model), response, lines, footprints),
            StationTissue::Unloaded => Ok((lines.iter())
                .map(|stations| vec![vec![0.0; footprints]; stations.len()])
                .collect()),
        }
    }
}

/// The contact pressure the large-strain tissue's per-pascal fields are read at, Pa (1 mmHg):
/// small against the loads its response surface is trained on, as large as the pressures a
/// sealed bladder senses.
const UNIT_LOAD_PA: f64 = cuffsim_pneumatics::PA_PER_MMHG;

/// Station `station` of line `line` in an element of `region`: its error when that is a rod
/// of `fe` (a vein reads the soft tissue's stress, never a bone's).
fn in_soft_tissue(
    fe: &FeTissue,
    (line, station): (usize, usize),
    region: usize,
) -> Result<(), StationError> {
    let first = 1 + fe.skin_layers.len();
    match region.checked_sub(first).and_then(|j| fe.rods.get(j)) {
        Some(rod) => Err(StationError::InRod {
            line,
            station,
            rod: rod.name.clone(),
        }),
        None => Ok(()),
    }
}

/// One line's mean tissue pressure per pascal of contact pressure on each footprint on a
/// linear tissue: per station, per footprint.
fn linear_per_pascal(
    fe: &FeTissue,
    mesh: &FeMesh,
    (phi, pressure): (&[Vec<f64>], Option<&[Vec<f64>]>),
    (line, stations): (usize, &[[f64; 3]]),
) -> Result<Vec<Vec<f64>>, StationError> {
    let materials = fe.materials();
    (stations.iter().enumerate())
        .map(|(station, &p)| {
            if !fe.rods.is_empty()
                && let Some(at) = mesh.locate(p)
            {
                in_soft_tissue(fe, (line, station), mesh.region(at.element))?;
            }
            let stresses = mesh.stresses_at(&materials, phi, pressure, p);
            let mean = stresses.map(|s| s.iter().map(mean_pressure).collect());
            mean.ok_or(StationError::Outside { line, station })
        })
        .collect()
}

/// The large-strain tissue's mean pressure per pascal about the unloaded limb: the secant
/// from no load to [`UNIT_LOAD_PA`] on each footprint alone. Per line, per station, per
/// footprint.
fn large_strain_per_pascal(
    (fe, model): (&FeTissue, &ReducedModel),
    response: &LargeStrainResponse,
    lines: &[&[[f64; 3]]],
    footprints: usize,
) -> Result<Vec<Vec<Vec<f64>>>, StationError> {
    fn tissue(e: impl std::fmt::Display) -> StationError {
        StationError::Tissue {
            time_s: 0.0,
            why: e.to_string(),
        }
    }
    let scale = response.load_scale();
    let states: Vec<Vec<f64>> = (0..=footprints)
        .map(|j| {
            let loads: Vec<f64> = (0..footprints)
                .map(|i| if i + 1 == j { UNIT_LOAD_PA } else { 0.0 })
                .collect();
            let mut q = vec![0.0; model.reduced_size()];
            response.state(&loads, &mut q);
            q
        })
        .collect();
    (lines.iter().enumerate())
        .map(|(line, stations)| {
            let found = model.probes(stations).map_err(tissue)?;
            (found.into_iter().enumerate())
                .map(|(station, probe)| {
                    let probe = probe.ok_or(StationError::Outside { line, station })?;
                    in_soft_tissue(fe, (line, station), probe.region())?;
                    let at = |q: &[f64]| -> Result<f64, StationError> {
                        Ok(mean_pressure(&model.stress_at(&probe, q).map_err(tissue)?) / scale)
                    };
                    let unloaded = at(&states[0])?;
                    (1..=footprints)
                        .map(|j| Ok((at(&states[j])? - unloaded) / UNIT_LOAD_PA))
                        .collect()
                })
                .collect()
        })
        .collect()
}

/// One line's pressures on a linear tissue: sum_j pc_j(t) m_j, with m_j the mean tissue
/// pressure per pascal of contact pressure on footprint j. Per sample, per station.
fn linear_pressures(
    fe: &FeTissue,
    mesh: &FeMesh,
    fields: (&[Vec<f64>], Option<&[Vec<f64>]>),
    line: (usize, &[[f64; 3]]),
    traj: &Trajectory,
) -> Result<Vec<Vec<f64>>, StationError> {
    let per_pa = linear_per_pascal(fe, mesh, fields, line)?;
    Ok((0..traj.time_s.len())
        .map(|k| {
            per_pa
                .iter()
                .map(|m| {
                    (m.iter().zip(&traj.bladders))
                        .map(|(mj, b)| mj * b.pc_pa[k])
                        .sum()
                })
                .collect()
        })
        .collect())
}

/// The large-strain tissue's pressures: per sample the model's state under the contact
/// pressures (tensile ones as 0: the skin is free there) from the response's surface of the
/// reduced coordinates, then -tr(sigma)/3 at each station from that state
/// ([`ReducedModel::stress_at`]). Per line, per sample, per station.
fn large_strain_pressures(
    (fe, model): (&FeTissue, &ReducedModel),
    response: &LargeStrainResponse,
    lines: &[&[[f64; 3]]],
    traj: &Trajectory,
) -> Result<Vec<Vec<Vec<f64>>>, StationError> {
    let t0 = traj.time_s.first().copied().unwrap_or(0.0);
    let probes: Vec<Vec<StressProbe>> = (lines.iter().enumerate())
        .map(|(line, stations)| {
            let found = model.probes(stations).map_err(|e| StationError::Tissue {
                time_s: t0,
                why: e.to_string(),
            })?;
            (found.into_iter().enumerate())
                .map(|(station, probe)| {
                    let probe = probe.ok_or(StationError::Outside { line, station })?;
                    in_soft_tissue(fe, (line, station), probe.region())?;
                    Ok(probe)
                })
                .collect()
        })
        .collect::<Result<_, _>>()?;
    let scale = response.load_scale();
    // Samples are independent (each state from the surface): in parallel.
    let per_sample: Vec<Vec<Vec<f64>>> = (0..traj.time_s.len())
        .into_par_iter()
        .map(|k| {
            let loads: Vec<f64> = (traj.bladders.iter())
                .map(|b| b.pc_pa[k].max(0.0))
                .collect();
            let mut q = vec![0.0; model.reduced_size()];
            response.state(&loads, &mut q);
            (probes.iter())
                .map(|line_probes| {
                    (line_probes.iter())
                        .map(|probe| {
                            // sigma on E is sigma on E_ref under s p, over s.
                            let sigma = model.stress_at(probe, &q)?;
                            Ok(mean_pressure(&sigma) / scale)
                        })
                        .collect::<Result<Vec<f64>, ReducedError>>()
                })
                .collect::<Result<_, _>>()
                .map_err(|e| StationError::Tissue {
                    time_s: traj.time_s[k],
                    why: e.to_string(),
                })
        })
        .collect::<Result<_, _>>()?;
    // Per line, per sample.
    let mut out: Vec<Vec<Vec<f64>>> = vec![Vec::with_capacity(per_sample.len()); probes.len()];
    for rows in per_sample {
        for (series, row) in out.iter_mut().zip(rows) {
            series.push(row);
        }
    }
    Ok(out)
}
