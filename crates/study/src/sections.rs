//! One resolver per table of a study file (`[air]`, `[schedule]`, `[solver]`; the limb in
//! `limb.rs`, the tissue and the orifice in `resolve.rs`): each reads its table, applies its
//! defaults and checks its ranges, naming the key of any error. `resolve::resolve` calls them
//! in the order of the file's tables, so the first error of a file is the same as before.

use crate::error::InputError;
use crate::resolve::{Bound, Ctx};
use crate::schema::*;
use cuffsim_dynamics::Solver;
use cuffsim_pneumatics::{Air, Inflation, IsoReference, Orifice, Relief, Schedule, Valving};

/// `[air]`: the gas and the ambient (MODEL.md defaults), and the ISO 6358 reference.
pub(crate) fn resolve_air(cx: &Ctx<'_>, a: &AirSection) -> Result<(Air, IsoReference), InputError> {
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
    Ok((air, reference))
}

/// `[schedule]`: each bladder's cycle and valves (the exhaust and leak through `orifice`).
pub(crate) fn resolve_schedule(
    cx: &Ctx<'_>,
    s: &ScheduleSection,
    air: &Air,
    reference: &IsoReference,
    orifice: Orifice,
) -> Result<Vec<(Schedule, Valving)>, InputError> {
    let (src, n) = (cx.src, cx.n);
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
    let mut rows = Vec::with_capacity(n);
    for k in 0..n {
        let relief = relief_p.as_ref().map(|rp| {
            let p_r = rp[k];
            // Default slope: the valve passes the full inflation flow 1 % above cracking.
            let full_flow = match inflation[k] {
                Inflation::Pump { mass_flow_kg_s } => mass_flow_kg_s,
                Inflation::Supply {
                    pressure_pa,
                    orifice,
                } => orifice.forward_flow(
                    reference,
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
        rows.push((
            Schedule {
                inflate_s: inflate[k],
                hold_s: hold[k],
                deflate_s: deflate[k],
                cycles,
                delay_s: delay[k],
            },
            Valving {
                inflation: inflation[k],
                set_pressure_pa: set_pressure.as_ref().map(|v| v[k]),
                relief,
                exhaust: orifice,
                leak: leak.as_ref().map(|c| Orifice {
                    sonic_conductance_m3_s_pa: c[k],
                    ..orifice
                }),
            },
        ));
    }
    Ok(rows)
}

/// `[solver]`: the integration and output settings.
pub(crate) fn resolve_solver(cx: &Ctx<'_>, sv: &SolverSection) -> Result<Solver, InputError> {
    Ok(Solver {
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
    })
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    /// The bundled paper study with `[table] key = value` written in (replacing the key if
    /// the table has it, else added at the table's top).
    fn study_with(table: &str, key: &str, value: &str) -> String {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies/paper-phantom-lumped.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let mut out = Vec::new();
        let mut in_table = false;
        let mut done = false;
        for line in text.lines() {
            let t = line.trim();
            if t.starts_with('[') {
                in_table = t == format!("[{table}]");
                out.push(line.to_string());
                if in_table {
                    out.push(format!("{key} = {value}"));
                    done = true;
                }
                continue;
            }
            if in_table && t.split('=').next().map(str::trim) == Some(key) {
                continue;
            }
            out.push(line.to_string());
        }
        assert!(done, "no [{table}] in the study");
        out.join("\n")
    }

    /// Every section's range errors, one row each: the key named, the line of the value, and
    /// the words of the message.
    #[test]
    fn each_sections_errors_name_the_key_and_what_was_expected() {
        let rows: &[(&str, &str, &str, &[&str])] = &[
            ("air", "atmospheric_pressure", "\"-1 Pa\"", &["> 0 Pa"]),
            ("air", "gas_constant", "0", &["> 0"]),
            ("air", "temperature", "\"-5 K\"", &["> 0 K"]),
            ("air", "polytropic_index", "1.6", &["in [1, 1.4]"]),
            ("air", "reference_density", "0", &["> 0"]),
            ("schedule", "inflate", "\"-1 s\"", &[">= 0 s"]),
            ("schedule", "cycles", "0", &["[1, 10000]"]),
            ("schedule", "delay", "[\"0 s\", \"1 s\"]", &["list of 6"]),
            ("schedule", "mass_flow", "\"-7 mg/s\"", &[">= 0 kg/s"]),
            (
                "schedule",
                "relief_conductance",
                "\"1e-9 kg/(s Pa)\"",
                &["without `relief_pressure`"],
            ),
            ("schedule", "set_pressure", "\"0 kPa\"", &["> 0 Pa"]),
            ("solver", "rtol", "1.0", &["in [0.0000000000001, 0.001]"]),
            ("solver", "output_interval", "\"0 s\"", &["> 0 s"]),
            ("solver", "max_steps", "0", &[">= 1"]),
            ("solver", "end_time", "\"-1 s\"", &["> 0 s"]),
        ];
        for (table, key, value, words) in rows {
            let text = study_with(table, key, value);
            let err = crate::resolve_str(Path::new("s.toml"), &text)
                .expect_err(&format!("{table}.{key} = {value} was accepted"));
            let full = format!("{table}.{key}");
            assert_eq!(err.key, full, "{err}");
            assert!(err.line > 0, "{full}: no line in {err}");
            for w in *words {
                assert!(
                    err.message.contains(w),
                    "{full} = {value}: `{w}` missing in {err}"
                );
            }
        }
    }
}
