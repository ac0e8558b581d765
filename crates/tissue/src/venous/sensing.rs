//! A refill sensor in the cuff (docs/model.md section 9): what a controller reads from a
//! bladder's own pressure as the veins under it refill.
//!
//! After the compression the sensing bladder vents and, below [`SEAL_PA`], its valve closes.
//! As the veins refill the limb swells under its footprint, and the sealed air is squeezed:
//! by reciprocity a vein that gains a volume dV at a point pushes the skin out under the
//! footprint by m dV, m the tissue's mean pressure there per pascal on the footprint (the
//! field the veins read their external pressure from, [`StationTissue::per_pascal`]), so the
//! footprint sees W = sum m A dx over the cells plus sum m V over the sinuses. The bladder's
//! pressure rises by dp = dW / C_b, where C_b is the sealed bladder's compliance: its gas's,
//! V / P (isothermal: the refill takes seconds, the air lies on the skin), and its structure's
//! ([`SealedStructure`]). That rise presses back on the veins (g dp of contact pressure),
//! slowing their refill: the coupling is two-way here, solved by fixed-point iteration over
//! the probe's rest with Aitken's relaxation (Irons and Tuck 1969; as partitioned
//! fluid-structure solvers do, Kuttler and Wall, Comput Mech 2008;43:61). The sensor's refill is when the rise is within 10 % of its
//! plateau (the rise at the probe's end), the band the other sensors use.
//!
//! Left out: the air's temperature. Morris, Griffiths and Woodcock (J Med Eng Technol
//! 2002;26:111) found a real cuff's sealed-air pressure driven more by its warming than by the
//! limb; this sensor is the limb's part alone.

use super::clinical::{SenseWeights, back_to_rest};
use super::cycles::TimedCycle;
use super::error::VenousError;
use super::flow::{asked_of_tissue, external_pressures, run_on_external, tissue_points};
use super::lines::ResolvedVeins;
use crate::stations::StationTissue;
use cuffsim_dynamics::series::interpolate;
use cuffsim_dynamics::{BladderSeries, Trajectory};
use cuffsim_pneumatics::PA_PER_MMHG;

/// Below this gauge pressure the vented sensing bladder's valve closes, Pa (1 mmHg; assumed).
pub const SEAL_PA: f64 = PA_PER_MMHG;

/// The largest number of two-way iterations.
const MAX_ITERATIONS: usize = 60;

/// What the sensing bladder read over the probe cycle's rest.
#[derive(Debug, Clone, PartialEq)]
pub struct SensedRefill {
    /// The sensing bladder, 0-based.
    pub bladder: usize,
    /// When its valve closed, s.
    pub sealed_s: f64,
    /// From the compression's end until its pressure's rise is within 10 % of the plateau, s
    /// (None: the rise had not settled by the probe's end).
    pub refill_time_s: Option<f64>,
    /// The rise's plateau (at the probe's end), Pa.
    pub rise_pa: f64,
    /// The plateau were the rise not to press back on the veins (one-way), Pa.
    pub one_way_rise_pa: f64,
    /// The sealed bladder's compliance C_b, m^3/Pa.
    pub compliance_m3_pa: f64,
    /// Its contact pressure per pascal of its pressure, g.
    pub contact_per_pa: f64,
    /// Two-way iterations to convergence.
    pub iterations: usize,
    /// The blood volume the footprint sees (W) at rest, at the seal and at the probe's end,
    /// m^3.
    pub seen_m3: [f64; 3],
    /// The footprint's contact pressure at the plateau, Pa: the seal's plus g times the rise.
    pub plateau_contact_pa: f64,
    /// The sensed record from the seal on: times, s, and gauge pressures, Pa.
    pub time_s: Vec<f64>,
    /// Gauge pressure at each of `time_s`, Pa.
    pub pressure_pa: Vec<f64>,
    /// The blood volume the footprint sees at each of `time_s`, m^3.
    pub seen_record_m3: Vec<f64>,
}

impl SensedRefill {
    /// Write the record as CSV (`refill_sensor.csv`): `time_s`, `pressure_mmhg` (the sealed
    /// bladder's gauge pressure), `rise_mmhg` (since the seal) and `seen_volume_ml`.
    pub fn write_csv(&self, path: &std::path::Path) -> std::io::Result<()> {
        use std::io::Write;
        let mmhg = PA_PER_MMHG;
        let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(w, "time_s,pressure_mmhg,rise_mmhg,seen_volume_ml")?;
        let sealed = self.pressure_pa.first().copied().unwrap_or(0.0);
        let mut last = f64::NEG_INFINITY;
        for ((t, p), v) in (self.time_s.iter().zip(&self.pressure_pa)).zip(&self.seen_record_m3) {
            // A switching's sample is held twice (its left and right limits): one row.
            if *t > last {
                writeln!(w, "{t},{},{},{}", p / mmhg, (p - sealed) / mmhg, v * 1e6)?;
            }
            last = *t;
        }
        w.flush()
    }
}

/// Why a bladder could not sense: an input error, naming the bladder (1-based).
fn cannot(bladder: usize, why: impl Into<String>) -> VenousError {
    VenousError::Sensing {
        bladder: bladder + 1,
        why: why.into(),
    }
}

/// What each bladder's footprint sees of the veins ([`SenseWeights`]), per bladder.
pub fn sense_weights(
    tissue: &StationTissue<'_>,
    veins: &ResolvedVeins,
    bladders: usize,
) -> Result<Vec<SenseWeights>, VenousError> {
    let (inside, centres) = asked_of_tissue(veins);
    let points = tissue_points(veins, &inside, &centres);
    let per_pa = (tissue.per_pascal(&points, bladders))
        .map_err(|e| super::flow::station_error(veins, &inside, e))?;
    let (line_fields, centre_fields) = per_pa.split_at(inside.len());
    Ok((0..bladders)
        .map(|b| {
            let mut fields = line_fields.iter();
            let lines = (veins.lines.iter())
                .map(|l| match l.outside_tissue {
                    true => vec![0.0; l.stations_m.len()],
                    false => (fields.next().expect("a field per line inside").iter())
                        .map(|m| m[b])
                        .collect(),
                })
                .collect();
            let mut centres = centre_fields.iter();
            let nodes = (veins.nodes.iter())
                .map(|n| match (n.point_m, n.bladder) {
                    (Some(_), _) => centres.next().expect("a field per centre")[0][b],
                    // A pad's own sinus takes its whole contact pressure, and gives it back.
                    (None, Some(pad)) => f64::from(u8::from(pad == b)),
                    (None, None) => 0.0,
                })
                .collect();
            SenseWeights { lines, nodes }
        })
        .collect())
}

/// The bladder whose footprint sees the most of the veins' unstressed volume (sum of m A0 dx
/// and m V0): the default sensing bladder.
pub fn most_sensing(veins: &ResolvedVeins, weights: &[SenseWeights]) -> usize {
    let seen = |w: &SenseWeights| -> f64 {
        let lines: f64 = (veins.lines.iter().zip(&w.lines))
            .map(|(l, m)| {
                let dx = l.vein.length_m / m.len() as f64;
                m.iter().sum::<f64>() * l.vein.law.area0_m2 * dx
            })
            .sum();
        let nodes: f64 = (veins.nodes.iter().zip(&w.nodes))
            .map(|(n, m)| match n.kind {
                cuffsim_veins::NodeKind::Sinus(law) => m * law.volume0_m3,
                cuffsim_veins::NodeKind::Junction => 0.0,
            })
            .sum();
        lines + nodes
    };
    (0..weights.len())
        .max_by(|&a, &b| seen(&weights[a]).total_cmp(&seen(&weights[b])))
        .unwrap_or(0)
}

/// A bladder's structure as its sealed air sees it, about the unloaded limb with its
/// neighbours free: how much its volume grows per pascal and how much of a pascal reaches the
/// skin. Statics of docs/model.md section 4 on the tissue's compliance C_bb (section 5):
/// pc = p - K_w y, A y = C_bb pc, so g = pc / p = 1 / (1 + K_w C_bb / A), and
/// dV/dp = C_bb g + s (s the series shell's compliance, 0 laminated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SealedStructure {
    /// dV/dp of the bladder's structure, m^3/Pa.
    pub compliance_m3_pa: f64,
    /// Its contact pressure per pascal of its pressure, g.
    pub contact_per_pa: f64,
}

impl SealedStructure {
    /// The structure of a bladder of footprint `area_m2` with wall stiffness `wall_pa_m`
    /// (K_w) and shell compliance `shell_m3_pa` (s) on a footprint compliance
    /// `footprint_m3_pa` (C_bb).
    pub fn of(footprint_m3_pa: f64, wall_pa_m: f64, area_m2: f64, shell_m3_pa: f64) -> Self {
        let g = 1.0 / (1.0 + wall_pa_m * footprint_m3_pa / area_m2);
        SealedStructure {
            compliance_m3_pa: footprint_m3_pa * g + shell_m3_pa,
            contact_per_pa: g,
        }
    }
}

/// The sensing bladder `bladder` (None: [`most_sensing`]) over the probe `cycle` of `traj`,
/// each bladder's structure in `structures`, the air at atmospheric pressure `p_atm_pa`: when
/// it sealed, its pressure from then on with the veins' refill pressing it and it pressing
/// them back, and the refill it reads.
pub fn sense_refill(
    tissue: &StationTissue<'_>,
    veins: &ResolvedVeins,
    traj: &Trajectory,
    cycle: &TimedCycle,
    structures: &[SealedStructure],
    (bladder, p_atm_pa): (Option<usize>, f64),
) -> Result<SensedRefill, VenousError> {
    let weights = sense_weights(tissue, veins, traj.bladders.len())?;
    let b = bladder.unwrap_or_else(|| most_sensing(veins, &weights));
    let weights = &weights[b];
    let series = &traj.bladders[b];
    let time = &traj.time_s;
    let from = cycle.compression_end_s;
    let Some(seal) = (0..time.len()).find(|&k| time[k] >= from && series.p_pa[k] <= SEAL_PA) else {
        return Err(cannot(
            b,
            "it did not vent below 1 mmHg in the probe cycle's rest",
        ));
    };
    // The air's compliance, V / P (isothermal: the refill takes seconds, the air lies on
    // the skin), and the structure's.
    let air = series.volume_m3[seal] / (p_atm_pa + series.p_pa[seal]);
    let compliance = air + structures[b].compliance_m3_pa;
    let g = structures[b].contact_per_pa;
    let base = external_pressures(tissue, veins, traj)?;
    let mut external = base.clone();
    // The sinuses' weights in the order `external` holds them, after the lines.
    let sinuses: Vec<f64> = (veins.nodes.iter().zip(&weights.nodes))
        .filter(|(n, _)| n.is_sinus())
        .map(|(_, m)| *m)
        .collect();
    let cycles = std::slice::from_ref(cycle);
    let mut rise = vec![0.0; time.len() - seal];
    let mut residual_prev: Option<Vec<f64>> = None;
    let mut omega = 1.0;
    let mut one_way = None;
    for iteration in 1..=MAX_ITERATIONS {
        press_back(
            &mut external,
            &base,
            (weights, &sinuses),
            (series, seal, g),
            &rise,
        );
        let (_, trace) = run_on_external(veins, traj, &external, cycles, Some(weights))?;
        // The network records the samples it stepped to; between them it was quiet.
        let seen = |t: f64| interpolate(&trace.time_s, &trace.sensed_m3, t);
        let sealed = seen(time[seal]);
        let next: Vec<f64> = (seal..time.len())
            .map(|k| (seen(time[k]) - sealed) / compliance)
            .collect();
        one_way.get_or_insert(*next.last().unwrap_or(&0.0));
        let residual: Vec<f64> = next.iter().zip(&rise).map(|(n, r)| n - r).collect();
        let size = next.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let error = residual.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        if error <= 1e-6 * size + 1e-6 {
            let plateau = *next.last().unwrap_or(&0.0);
            if !(plateau > 0.0) {
                return Err(cannot(b, "its footprint sees none of the veins' refill"));
            }
            let t = &time[seal..];
            return Ok(SensedRefill {
                bladder: b,
                sealed_s: time[seal],
                // Within REFILL_BAND of the plateau, as the other sensors are of their rest.
                refill_time_s: back_to_rest(t, &next, plateau, from),
                rise_pa: plateau,
                one_way_rise_pa: one_way.unwrap_or(plateau),
                compliance_m3_pa: compliance,
                contact_per_pa: g,
                iterations: iteration,
                seen_m3: [seen(time[0]), sealed, seen(time[time.len() - 1])],
                plateau_contact_pa: series.pc_pa[seal] + g * plateau,
                time_s: t.to_vec(),
                pressure_pa: next.iter().map(|r| series.p_pa[seal] + r).collect(),
                seen_record_m3: t.iter().map(|&t| seen(t)).collect(),
            });
        }
        // Aitken's relaxation factor from the last two residuals.
        if let Some(prev) = &residual_prev {
            let dr: Vec<f64> = residual.iter().zip(prev).map(|(r, p)| r - p).collect();
            let dot: f64 = prev.iter().zip(&dr).map(|(p, d)| p * d).sum();
            let norm: f64 = dr.iter().map(|d| d * d).sum();
            if norm > 0.0 {
                omega = -omega * dot / norm;
            }
        }
        for (r, e) in rise.iter_mut().zip(&residual) {
            *r += omega * e;
        }
        residual_prev = Some(residual);
    }
    Err(VenousError::SensingDiverged {
        bladder: b + 1,
        iterations: MAX_ITERATIONS,
    })
}

/// `external` = `base` plus the sealed bladder's pressing: from the seal on, its footprint's
/// contact pressure is the seal's plus g times the rise, where the probe's own vents on, and
/// each station and sinus (`sinuses`: their weights) reads m times the difference.
fn press_back(
    external: &mut [Vec<Vec<f64>>],
    base: &[Vec<Vec<f64>>],
    (weights, sinuses): (&SenseWeights, &[f64]),
    (series, seal, g): (&BladderSeries, usize, f64),
    rise: &[f64],
) {
    let lines = weights.lines.len();
    for (k, r) in rise.iter().enumerate() {
        let at = seal + k;
        let extra = series.pc_pa[seal] - series.pc_pa[at] + g * r;
        for (l, m) in weights.lines.iter().enumerate() {
            let (e, b) = (&mut external[l][at], &base[l][at]);
            for i in 0..e.len() {
                e[i] = b[i] + m[i] * extra;
            }
        }
        for (s, m) in sinuses.iter().enumerate() {
            external[lines + s][at][0] = base[lines + s][at][0] + m * extra;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::SealedStructure;

    /// The lumped structure by hand (docs/model.md section 4, the series reading): pc = p - K_a y
    /// and pc = K_s y give y = p / (K_a + K_s), so the gas gains dV/dp = A / (K_a + K_s) from
    /// the skin and A / K_sh from the shell, and g = pc / p = K_s / (K_a + K_s).
    #[test]
    fn a_lumped_bladders_sealed_structure_is_its_springs_in_series() {
        let (area, k_s, k_a, k_sh) = (0.012, 5e6, 1.5e6, 1e6);
        let s = SealedStructure::of(area / k_s, k_a, area, area / k_sh);
        let by_hand = area / (k_a + k_s) + area / k_sh;
        assert!((s.compliance_m3_pa - by_hand).abs() <= 1e-14 * by_hand);
        assert!((s.contact_per_pa - k_s / (k_a + k_s)).abs() <= 1e-14);
    }
}
