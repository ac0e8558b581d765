//! From a study file as written to a validated, fully resolved study in SI.

use crate::error::{InputError, Source};
use crate::schema::*;
use crate::units::{Dimension, Quantity};
use cuffsim_dynamics::{Bladder, Network, ShellReading, Solver, Tissue};
use cuffsim_pneumatics::orifice::{GeometryEstimate, GeometryModel};
use cuffsim_pneumatics::{
    Air, Inflation, IsoReference, Orifice, Relief, Schedule, Valving,
    sonic_conductance_from_geometry,
};
use serde::Serialize;
use std::ops::Range;
use std::path::Path;

/// The inputs of one bladder as given (SI), before they are combined into the network.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BladderInput {
    /// Bladder number, 1-based (distal first).
    pub bladder: usize,
    /// Band width, m.
    pub width_m: f64,
    /// Band centre along the limb axis, m (bands are laid side by side, centred on the limb).
    pub z_center_m: f64,
    /// Footprint area, m^2.
    pub area_m2: f64,
    /// Initial thickness h0, m.
    pub initial_thickness_m: f64,
    /// Dead volume, m^3.
    pub dead_volume_m3: f64,
    /// Bladder wall stiffness K_a, Pa/m.
    pub wall_stiffness_pa_m: f64,
    /// Shell stiffness K_sh, Pa/m.
    pub shell_stiffness_pa_m: f64,
    /// Wall damping C_a, Pa s/m.
    pub wall_damping_pa_s_m: f64,
    /// Tissue stiffness K_s, Pa/m.
    pub tissue_stiffness_pa_m: f64,
    /// Tissue damping C_s, Pa s/m.
    pub tissue_damping_pa_s_m: f64,
}

/// How the orifice was obtained.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OrificeInput {
    /// Bore diameter, m, if given.
    pub diameter_m: Option<f64>,
    /// Bore length, m, if given.
    pub length_m: Option<f64>,
    /// The geometry estimate, if one was made.
    pub geometry_estimate: Option<GeometryEstimate>,
    /// Where C came from: "given" or "geometry estimate".
    pub sonic_conductance_source: &'static str,
    /// Where b came from.
    pub critical_ratio_source: &'static str,
    /// The orifice as used.
    pub orifice: Orifice,
}

/// A study ready to run: every value in SI, every range checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResolvedStudy {
    /// Study name.
    pub name: String,
    /// Description.
    pub description: String,
    /// The study file it came from.
    pub source_file: String,
    /// Limb radius, m.
    pub limb_radius_m: f64,
    /// Limb length, m.
    pub limb_length_m: f64,
    /// The shell reading.
    pub shell_reading: ShellReading,
    /// Per-bladder inputs.
    pub bladder_inputs: Vec<BladderInput>,
    /// The orifice.
    pub orifice: OrificeInput,
    /// The reduced system that is integrated.
    pub network: Network,
    /// Integration and output settings.
    pub solver: Solver,
    /// cuffsim version that resolved it.
    pub cuffsim_version: &'static str,
}

/// Admissible ranges of a value.
#[derive(Debug, Clone, Copy)]
enum Bound {
    Positive,
    NonNegative,
    /// lo < v < hi
    Open(f64, f64),
    /// lo < v <= hi
    OpenClosed(f64, f64),
    /// lo <= v <= hi
    Closed(f64, f64),
}

impl Bound {
    fn admits(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Bound::Positive => v > 0.0,
                Bound::NonNegative => v >= 0.0,
                Bound::Open(a, b) => v > a && v < b,
                Bound::OpenClosed(a, b) => v > a && v <= b,
                Bound::Closed(a, b) => v >= a && v <= b,
            }
    }

    fn describe(self, unit: &str) -> String {
        let u = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        match self {
            Bound::Positive => format!("> 0{u}"),
            Bound::NonNegative => format!(">= 0{u}"),
            Bound::Open(a, b) => format!("in ({a}, {b}){u}"),
            Bound::OpenClosed(a, b) => format!("in ({a}, {b}]{u}"),
            Bound::Closed(a, b) => format!("in [{a}, {b}]{u}"),
        }
    }
}

fn with_unit(x: f64, unit: &str) -> String {
    if unit.is_empty() {
        format!("{x}")
    } else {
        format!("{x} {unit}")
    }
}

struct Ctx<'a> {
    src: &'a Source,
    n: usize,
}

impl Ctx<'_> {
    fn err(&self, span: Range<usize>, key: &str, msg: impl Into<String>) -> InputError {
        self.src.error_at(span, key, msg)
    }

    fn check<D: Dimension>(&self, v: &SpQ<D>, key: &str, bound: Bound) -> Result<f64, InputError> {
        let x = v.get_ref().si;
        if bound.admits(x) {
            Ok(x)
        } else {
            Err(self.err(
                v.span(),
                key,
                format!(
                    "must be {}, found {}",
                    bound.describe(D::SI_UNIT),
                    with_unit(x, D::SI_UNIT)
                ),
            ))
        }
    }

    fn opt<D: Dimension>(
        &self,
        v: &Option<SpQ<D>>,
        key: &str,
        bound: Bound,
        default: f64,
    ) -> Result<f64, InputError> {
        v.as_ref()
            .map_or(Ok(default), |v| self.check(v, key, bound))
    }

    /// Expand a per-bladder value to n entries, checking each.
    fn per<T: Clone>(&self, v: &Sp<PerBladder<T>>, key: &str) -> Result<Vec<T>, InputError> {
        match v.get_ref() {
            PerBladder::All(x) => Ok(vec![x.clone(); self.n]),
            PerBladder::Each(xs) if xs.len() == self.n => Ok(xs.clone()),
            PerBladder::Each(xs) => Err(self.err(
                v.span(),
                key,
                format!(
                    "expected one value or a list of {} (one per bladder), found a list of {}",
                    self.n,
                    xs.len()
                ),
            )),
        }
    }

    fn per_q<D: Dimension>(
        &self,
        v: &PerQ<D>,
        key: &str,
        bound: Bound,
    ) -> Result<Vec<f64>, InputError> {
        let xs: Vec<Quantity<D>> = self.per(v, key)?;
        xs.iter()
            .enumerate()
            .map(|(k, q)| {
                if bound.admits(q.si) {
                    Ok(q.si)
                } else {
                    let which = if self.n > 1 && matches!(v.get_ref(), PerBladder::Each(_)) {
                        format!(" (bladder {})", k + 1)
                    } else {
                        String::new()
                    };
                    Err(self.err(
                        v.span(),
                        key,
                        format!(
                            "must be {}, found {}{which}",
                            bound.describe(D::SI_UNIT),
                            with_unit(q.si, D::SI_UNIT)
                        ),
                    ))
                }
            })
            .collect()
    }

    fn opt_per_q<D: Dimension>(
        &self,
        v: &Option<PerQ<D>>,
        key: &str,
        bound: Bound,
    ) -> Result<Option<Vec<f64>>, InputError> {
        v.as_ref().map(|v| self.per_q(v, key, bound)).transpose()
    }
}

/// Parse and resolve a study file's text.
pub fn resolve_str(file: &Path, text: &str) -> Result<ResolvedStudy, InputError> {
    let src = Source::new(file, text.to_string());
    let raw: StudyFile = toml::from_str(text).map_err(|e| src.from_toml(&e))?;
    resolve(&src, &raw)
}

/// Read, parse and resolve a study file.
pub fn resolve_file(file: &Path) -> Result<ResolvedStudy, InputError> {
    let text = std::fs::read_to_string(file).map_err(|e| InputError {
        file: file.to_path_buf(),
        line: 0,
        column: 0,
        key: String::new(),
        message: format!("cannot read the study file: {e}"),
    })?;
    resolve_str(file, &text)
}

fn resolve(src: &Source, raw: &StudyFile) -> Result<ResolvedStudy, InputError> {
    let count = raw.bladders.count.as_ref().map_or(6, |c| *c.get_ref());
    if !(1..=64).contains(&count) {
        return Err(src.error_at(
            raw.bladders.count.as_ref().map_or(0..0, |c| c.span()),
            "bladders.count",
            format!("must be an integer in [1, 64], found {count}"),
        ));
    }
    let n = count as usize;
    let cx = Ctx { src, n };
    let name = raw.study.name.get_ref().trim().to_string();
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return Err(cx.err(
            raw.study.name.span(),
            "study.name",
            "must be a non-empty name usable as a folder name (no '/', '\\', no leading '.')",
        ));
    }

    // Air and ISO reference.
    let a = &raw.air;
    let air = Air {
        p_atm_pa: cx.opt(
            &a.atmospheric_pressure,
            "air.atmospheric_pressure",
            Bound::Positive,
            101_325.0,
        )?,
        gas_constant_j_kg_k: cx.opt(
            &a.gas_constant,
            "air.gas_constant",
            Bound::Positive,
            287.05,
        )?,
        temperature_k: cx.opt(&a.temperature, "air.temperature", Bound::Positive, 293.15)?,
        polytropic_index: cx.opt(
            &a.polytropic_index,
            "air.polytropic_index",
            Bound::Closed(1.0, 1.4),
            1.0,
        )?,
    };
    let reference = IsoReference {
        density_kg_m3: cx.opt(
            &a.reference_density,
            "air.reference_density",
            Bound::Positive,
            1.185,
        )?,
        temperature_k: 293.15,
    };

    // Limb and bands.
    let radius = cx.check(&raw.limb.radius, "limb.radius", Bound::Positive)?;
    let length = cx.check(&raw.limb.length, "limb.length", Bound::Positive)?;
    let b = &raw.bladders;
    let widths = cx
        .opt_per_q(&b.width, "bladders.width", Bound::Positive)?
        .unwrap_or_else(|| vec![length / n as f64; n]);
    let total: f64 = widths.iter().sum();
    if total > length * (1.0 + 1e-9) {
        let span = b.width.as_ref().map_or(0..0, |w| w.span());
        return Err(cx.err(
            span,
            "bladders.width",
            format!(
                "the bands are {:.1} mm wide in all but the limb is {:.1} mm long",
                total * 1e3,
                length * 1e3
            ),
        ));
    }
    let mut z = (length - total) / 2.0;
    let centres: Vec<f64> = widths
        .iter()
        .map(|w| {
            let c = z + w / 2.0;
            z += w;
            c
        })
        .collect();
    let areas = cx
        .opt_per_q(&b.area, "bladders.area", Bound::Positive)?
        .unwrap_or_else(|| {
            widths
                .iter()
                .map(|w| 2.0 * std::f64::consts::PI * radius * w)
                .collect()
        });
    let h0 = cx.per_q(
        &b.initial_thickness,
        "bladders.initial_thickness",
        Bound::Positive,
    )?;
    let dead = cx
        .opt_per_q(&b.dead_volume, "bladders.dead_volume", Bound::NonNegative)?
        .unwrap_or_else(|| vec![0.0; n]);
    let ka = cx.per_q(
        &b.wall_stiffness,
        "bladders.wall_stiffness",
        Bound::NonNegative,
    )?;
    let reading = b
        .shell_reading
        .as_ref()
        .map_or(ShellReading::Series, |r| *r.get_ref());
    // In the series reading the shell's stiffness sets its volume compliance A / K_sh: it must
    // be positive. In the laminated reading it only adds to the wall stiffness.
    let ksh_bound = match reading {
        ShellReading::Series => Bound::Positive,
        ShellReading::Laminated => Bound::NonNegative,
    };
    let ksh = cx.per_q(&b.shell_stiffness, "bladders.shell_stiffness", ksh_bound)?;
    let ca = cx
        .opt_per_q(&b.wall_damping, "bladders.wall_damping", Bound::NonNegative)?
        .unwrap_or_else(|| vec![0.0; n]);

    // Tissue.
    let t = &raw.tissue;
    let TissueModel::Lumped = *t.model.get_ref();
    let ks = cx.per_q(&t.stiffness, "tissue.stiffness", Bound::Positive)?;
    let cs = cx
        .opt_per_q(&t.damping, "tissue.damping", Bound::NonNegative)?
        .unwrap_or_else(|| vec![0.0; n]);

    // Orifice.
    let orifice_input = resolve_orifice(&cx, &raw.orifice, &air, &reference)?;
    let orifice = orifice_input.orifice;

    // Schedule and valves.
    let s = &raw.schedule;
    // The paper's 20-10-8 s cycle unless the study says otherwise.
    let phase = |v: &Option<PerQ<crate::units::Time>>, key: &str, default: f64| {
        cx.opt_per_q(v, key, Bound::NonNegative)
            .map(|v| v.unwrap_or_else(|| vec![default; n]))
    };
    let inflate = phase(&s.inflate, "schedule.inflate", 20.0)?;
    let hold = phase(&s.hold, "schedule.hold", 10.0)?;
    let deflate = phase(&s.deflate, "schedule.deflate", 8.0)?;
    let cycles = match &s.cycles {
        None => 1,
        Some(c) if (1..=10_000).contains(c.get_ref()) => *c.get_ref() as u32,
        Some(c) => {
            return Err(cx.err(
                c.span(),
                "schedule.cycles",
                format!("must be an integer in [1, 10000], found {}", c.get_ref()),
            ));
        }
    };
    let delay = cx
        .opt_per_q(&s.delay, "schedule.delay", Bound::NonNegative)?
        .unwrap_or_else(|| vec![0.0; n]);
    for k in 0..n {
        if inflate[k] + hold[k] + deflate[k] <= 0.0 {
            return Err(cx.err(
                s.inflate.as_ref().map_or(0..0, |v| v.span()),
                "schedule.inflate",
                format!("bladder {}: inflate + hold + deflate must be > 0 s", k + 1),
            ));
        }
    }
    let kind = s
        .inflation
        .as_ref()
        .map_or(InflationKind::Pump, |k| *k.get_ref());
    let inflation: Vec<Inflation> = match kind {
        InflationKind::Pump => {
            let Some(q) = &s.mass_flow else {
                return Err(src.error(
                    "schedule.mass_flow",
                    "missing: pump inflation (the default) needs `mass_flow` (for example \"7 mg/s\" or \"0.3 L/min\")",
                ));
            };
            cx.per(q, "schedule.mass_flow")?
                .into_iter()
                .enumerate()
                .map(|(k, f)| {
                    let m = f.mass_flow_kg_s(reference.density_kg_m3);
                    if Bound::NonNegative.admits(m) {
                        Ok(Inflation::Pump { mass_flow_kg_s: m })
                    } else {
                        Err(cx.err(
                            q.span(),
                            "schedule.mass_flow",
                            format!("must be >= 0 kg/s, found {m} kg/s (bladder {})", k + 1),
                        ))
                    }
                })
                .collect::<Result<_, _>>()?
        }
        InflationKind::Supply => {
            let Some(ps) = &s.supply_pressure else {
                return Err(src.error(
                    "schedule.supply_pressure",
                    "missing: supply inflation needs `supply_pressure` (gauge, for example \"60 mmHg\")",
                ));
            };
            cx.per_q(ps, "schedule.supply_pressure", Bound::Positive)?
                .into_iter()
                .map(|p| Inflation::Supply {
                    pressure_pa: p,
                    orifice,
                })
                .collect()
        }
    };
    let set_pressure = cx.opt_per_q(&s.set_pressure, "schedule.set_pressure", Bound::Positive)?;
    let relief_p = cx.opt_per_q(
        &s.relief_pressure,
        "schedule.relief_pressure",
        Bound::Positive,
    )?;
    let relief_g = cx.opt_per_q(
        &s.relief_conductance,
        "schedule.relief_conductance",
        Bound::Positive,
    )?;
    if relief_g.is_some() && relief_p.is_none() {
        return Err(cx.err(
            s.relief_conductance.as_ref().unwrap().span(),
            "schedule.relief_conductance",
            "given without `relief_pressure`: a relief valve needs its cracking pressure",
        ));
    }
    let leak = cx.opt_per_q(
        &s.leak_conductance,
        "schedule.leak_conductance",
        Bound::Positive,
    )?;

    // Solver.
    let sv = &raw.solver;
    let solver = Solver {
        rtol: cx.opt(&sv.rtol, "solver.rtol", Bound::Closed(1e-13, 1e-3), 1e-8)?,
        output_interval_s: cx.opt(
            &sv.output_interval,
            "solver.output_interval",
            Bound::Positive,
            0.01,
        )?,
        max_step_s: cx.opt(
            &sv.max_step,
            "solver.max_step",
            Bound::Positive,
            f64::INFINITY,
        )?,
        end_time_s: sv
            .end_time
            .as_ref()
            .map(|v| cx.check(v, "solver.end_time", Bound::Positive))
            .transpose()?,
        max_steps: match &sv.max_steps {
            None => 10_000_000,
            Some(v) if *v.get_ref() >= 1 => *v.get_ref() as usize,
            Some(v) => {
                return Err(cx.err(
                    v.span(),
                    "solver.max_steps",
                    format!("must be an integer >= 1, found {}", v.get_ref()),
                ));
            }
        },
    };

    let mut bladders = Vec::with_capacity(n);
    let mut inputs = Vec::with_capacity(n);
    for k in 0..n {
        let ws = reading.wall_and_shell(ka[k], ksh[k], areas[k]);
        let relief = relief_p.as_ref().map(|rp| {
            let p_r = rp[k];
            // Default slope: the valve passes the full inflation flow 1 % above cracking.
            let full_flow = match inflation[k] {
                Inflation::Pump { mass_flow_kg_s } => mass_flow_kg_s,
                Inflation::Supply {
                    pressure_pa,
                    orifice,
                } => orifice.forward_flow(
                    &reference,
                    air.p_atm_pa + pressure_pa,
                    air.temperature_k,
                    air.p_atm_pa,
                ),
            };
            Relief {
                pressure_pa: p_r,
                conductance_kg_s_pa: relief_g
                    .as_ref()
                    .map_or((full_flow / (0.01 * p_r)).max(1e-12), |g| g[k]),
            }
        });
        bladders.push(Bladder {
            area_m2: areas[k],
            initial_volume_m3: areas[k] * h0[k] + dead[k],
            wall_stiffness_pa_m: ws.wall_stiffness_pa_m,
            wall_damping_pa_s_m: ca[k],
            shell_compliance_m3_pa: ws.shell_compliance_m3_pa,
            schedule: Schedule {
                inflate_s: inflate[k],
                hold_s: hold[k],
                deflate_s: deflate[k],
                cycles,
                delay_s: delay[k],
            },
            valving: Valving {
                inflation: inflation[k],
                set_pressure_pa: set_pressure.as_ref().map(|v| v[k]),
                relief,
                exhaust: orifice,
                leak: leak.as_ref().map(|c| Orifice {
                    sonic_conductance_m3_s_pa: c[k],
                    ..orifice
                }),
            },
        });
        inputs.push(BladderInput {
            bladder: k + 1,
            width_m: widths[k],
            z_center_m: centres[k],
            area_m2: areas[k],
            initial_thickness_m: h0[k],
            dead_volume_m3: dead[k],
            wall_stiffness_pa_m: ka[k],
            shell_stiffness_pa_m: ksh[k],
            wall_damping_pa_s_m: ca[k],
            tissue_stiffness_pa_m: ks[k],
            tissue_damping_pa_s_m: cs[k],
        });
    }
    let network = Network {
        air,
        reference,
        tissue: Tissue::lumped(&areas, &ks, &cs),
        bladders,
    };
    network
        .validate()
        .map_err(|e| src.error("tissue", e.to_string()))?;
    let end = solver.end_time_s.unwrap_or_else(|| {
        network
            .bladders
            .iter()
            .map(|b| b.schedule.end_s())
            .fold(0.0, f64::max)
    });
    if end / solver.output_interval_s > 2e7 {
        let span = sv.output_interval.as_ref().map_or(0..0, |v| v.span());
        return Err(cx.err(
            span,
            "solver.output_interval",
            format!(
                "{} s of simulation at {} s spacing is more than 2e7 samples: use a coarser interval",
                end, solver.output_interval_s
            ),
        ));
    }

    Ok(ResolvedStudy {
        name,
        description: raw.study.description.clone().unwrap_or_default(),
        source_file: src.file.display().to_string(),
        limb_radius_m: radius,
        limb_length_m: length,
        shell_reading: reading,
        bladder_inputs: inputs,
        orifice: orifice_input,
        network,
        solver,
        cuffsim_version: env!("CARGO_PKG_VERSION"),
    })
}

fn resolve_orifice(
    cx: &Ctx<'_>,
    o: &OrificeSection,
    air: &Air,
    reference: &IsoReference,
) -> Result<OrificeInput, InputError> {
    let d = o
        .diameter
        .as_ref()
        .map(|v| cx.check(v, "orifice.diameter", Bound::Positive))
        .transpose()?;
    let l = o
        .length
        .as_ref()
        .map(|v| cx.check(v, "orifice.length", Bound::Positive))
        .transpose()?;
    let model = GeometryModel {
        discharge_coefficient: cx.opt(
            &o.discharge_coefficient,
            "orifice.discharge_coefficient",
            Bound::OpenClosed(0.0, 1.0),
            GeometryModel::default().discharge_coefficient,
        )?,
        friction_factor: cx.opt(
            &o.friction_factor,
            "orifice.friction_factor",
            Bound::Positive,
            GeometryModel::default().friction_factor,
        )?,
        ..GeometryModel::default()
    };
    let estimate = match (d, l) {
        (Some(d), Some(l)) => Some(sonic_conductance_from_geometry(
            d,
            l,
            air.gas_constant_j_kg_k,
            reference,
            &model,
        )),
        _ => None,
    };
    let (c, c_src) = match (&o.sonic_conductance, estimate) {
        (Some(c), _) => (
            cx.check(c, "orifice.sonic_conductance", Bound::Positive)?,
            "given",
        ),
        (None, Some(e)) => (e.sonic_conductance_m3_s_pa, "geometry estimate"),
        (None, None) => {
            return Err(cx.src.error(
                "orifice.sonic_conductance",
                "missing: give `sonic_conductance`, or both `diameter` and `length` for the geometry estimate",
            ));
        }
    };
    let (b, b_src) = match (&o.critical_ratio, estimate) {
        (Some(b), _) => (
            cx.check(b, "orifice.critical_ratio", Bound::Open(0.0, 1.0))?,
            "given",
        ),
        (None, Some(e)) => (e.critical_ratio, "geometry estimate"),
        (None, None) => {
            return Err(cx.src.error(
                "orifice.critical_ratio",
                "missing: give `critical_ratio` (b in (0, 1)) when C is not estimated from geometry",
            ));
        }
    };
    let m = cx.opt(
        &o.subsonic_index,
        "orifice.subsonic_index",
        Bound::OpenClosed(0.0, 1.0),
        0.5,
    )?;
    let r_lam = cx.opt(
        &o.laminar_ratio,
        "orifice.laminar_ratio",
        Bound::Open(b, 1.0),
        0.999,
    )?;
    Ok(OrificeInput {
        diameter_m: d,
        length_m: l,
        geometry_estimate: estimate,
        sonic_conductance_source: c_src,
        critical_ratio_source: b_src,
        orifice: Orifice {
            sonic_conductance_m3_s_pa: c,
            critical_ratio: b,
            subsonic_index: m,
            laminar_ratio: r_lam,
        },
    })
}
