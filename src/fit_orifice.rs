//! `cuffsim fit-orifice`: identify C, b, m from a charge or discharge record (docs/model.md section 3).

use crate::Failure;
use cuffsim_identify::{DischargeRecord, OrificeFit, Setup};
use cuffsim_pneumatics::IsoReference;
use cuffsim_study::output::{Staging, write_json};
use cuffsim_study::units::{self, Dimension};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Arguments of `cuffsim fit-orifice`.
#[derive(clap::Args)]
pub struct Args {
    /// The record: a CSV file with a header row.
    data: PathBuf,
    /// Volume of the rigid test chamber, e.g. "0.25 L" or "2.5e-4" (m^3).
    #[arg(long)]
    volume: String,
    /// Sonic conductance C if known (then only b and m are fitted), e.g. "1.2e-9" (m^3/(s Pa))
    /// or "0.12 dm^3/(s bar)". Needed when the record has no choked points.
    #[arg(long)]
    sonic_conductance: Option<String>,
    /// Column of the time, in seconds.
    #[arg(long, default_value = "time_s")]
    time_column: String,
    /// Column of the chamber pressure.
    #[arg(long, default_value = "p1_pa")]
    chamber_column: String,
    /// Column of the pressure on the other side of the orifice (default: the atmosphere).
    #[arg(long)]
    other_column: Option<String>,
    /// Unit of the pressure columns: Pa, kPa, bar, mmHg, psi, ...
    #[arg(long, default_value = "Pa")]
    pressure_unit: String,
    /// The pressure columns are absolute (default: gauge, as differential sensors read).
    #[arg(long)]
    absolute: bool,
    /// Gas temperature, e.g. "20 degC" (default 293.15 K).
    #[arg(long, default_value = "293.15 K")]
    temperature: String,
    /// Ambient absolute pressure (default 101325 Pa).
    #[arg(long, default_value = "101325 Pa")]
    atmospheric_pressure: String,
    /// ISO 6358 reference density rho0 (default 1.185 kg/m^3).
    #[arg(long, default_value = "1.185 kg/m^3")]
    reference_density: String,
    /// Laminar ratio of the orifice model (default 0.999).
    #[arg(long, default_value_t = 0.999)]
    laminar_ratio: f64,
    /// Write `fit.json` into this folder.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn quantity<D: Dimension>(flag: &str, v: &str) -> Result<f64, Failure> {
    let x = units::parse_with_unit::<D>(v).map_err(|e| Failure::Input(format!("--{flag}: {e}")))?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(Failure::Input(format!("--{flag}: must be > 0, found {v}")))
    }
}

/// Read the record's columns, with file and line in every error.
fn read_record(args: &Args, p_atm: f64, scale: f64) -> Result<DischargeRecord, Failure> {
    let file = args.data.display();
    let bad = |msg: String| Failure::Input(format!("{file}: {msg}"));
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(&args.data)
        .map_err(|e| bad(e.to_string()))?;
    let headers = rdr.headers().map_err(|e| bad(e.to_string()))?.clone();
    let col = |name: &str| {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            bad(format!(
                "no column `{name}`; the columns are: {}",
                headers.iter().collect::<Vec<_>>().join(", ")
            ))
        })
    };
    let (ct, cc) = (col(&args.time_column)?, col(&args.chamber_column)?);
    let co = args.other_column.as_deref().map(col).transpose()?;
    let offset = if args.absolute { 0.0 } else { p_atm };
    let (mut time_s, mut chamber_pa, mut other_pa) = (Vec::new(), Vec::new(), Vec::new());
    for (i, row) in rdr.records().enumerate() {
        let line = i + 2;
        let row = row.map_err(|e| bad(format!("line {line}: {e}")))?;
        let num = |c: usize, name: &str| -> Result<f64, Failure> {
            let s = row.get(c).unwrap_or("");
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    bad(format!(
                        "line {line}, column `{name}`: expected a number, found \"{s}\""
                    ))
                })
        };
        time_s.push(num(ct, &args.time_column)?);
        chamber_pa.push(offset + scale * num(cc, &args.chamber_column)?);
        if let Some(co) = co {
            other_pa.push(offset + scale * num(co, args.other_column.as_deref().unwrap())?);
        }
    }
    Ok(DischargeRecord {
        time_s,
        chamber_pa,
        other_pa: co.map(|_| other_pa),
    })
}

#[derive(Serialize)]
struct FitFile<'a> {
    data: String,
    setup: &'a Setup,
    fit: &'a OrificeFit,
}

/// Run the command.
pub fn main(args: &Args) -> Result<(), Failure> {
    let volume = quantity::<units::Volume>("volume", &args.volume)?;
    let temperature = quantity::<units::Temperature>("temperature", &args.temperature)?;
    let p_atm = quantity::<units::Pressure>("atmospheric-pressure", &args.atmospheric_pressure)?;
    let rho0 = quantity::<units::Density>("reference-density", &args.reference_density)?;
    let scale = units::parse_with_unit::<units::Pressure>(&format!("1 {}", args.pressure_unit))
        .map_err(|e| Failure::Input(format!("--pressure-unit: {e}")))?;
    let known_c = args
        .sonic_conductance
        .as_deref()
        .map(|c| quantity::<units::Conductance>("sonic-conductance", c))
        .transpose()?;
    let min_ratio = cuffsim_identify::MIN_LAMINAR_RATIO;
    if !(args.laminar_ratio > min_ratio && args.laminar_ratio < 1.0) {
        return Err(Failure::Input(format!(
            "--laminar-ratio: must be in ({min_ratio}, 1), found {} (the critical ratio b is \
             fitted below it)",
            args.laminar_ratio
        )));
    }
    let record = read_record(args, p_atm, scale)?;
    cuffsim_identify::check_record(&record)
        .map_err(|e| Failure::Input(format!("{}: {e}", args.data.display())))?;
    let setup = Setup {
        volume_m3: volume,
        temperature_k: temperature,
        gas_constant_j_kg_k: 287.05,
        p_atm_pa: p_atm,
        reference: IsoReference {
            density_kg_m3: rho0,
            ..IsoReference::default()
        },
        laminar_ratio: args.laminar_ratio,
        known_conductance_m3_s_pa: known_c,
    };
    let fit = cuffsim_identify::fit(&record, &setup).map_err(|e| match e {
        cuffsim_identify::FitError::Simulation(_) => Failure::Run(e.to_string()),
        _ => Failure::Input(format!("{}: {e}", args.data.display())),
    })?;
    print_fit(&fit);
    if let Some(out) = &args.out {
        write_fit(out, &args.data, &setup, &fit)
            .map_err(|e| Failure::Run(format!("{}: {e}", out.display())))?;
        println!("written: {}", out.join("fit.json").display());
    }
    Ok(())
}

fn write_fit(out: &Path, data: &Path, setup: &Setup, fit: &OrificeFit) -> std::io::Result<()> {
    let staging = Staging::new(out)?;
    write_json(
        &staging.path("fit.json"),
        &FitFile {
            data: data.display().to_string(),
            setup,
            fit,
        },
    )?;
    staging.commit().map(|_| ())
}

fn print_fit(f: &OrificeFit) {
    let q = &f.quick;
    let o = &f.output_error;
    println!(
        "conductance-ratio estimate (paper Eqs 10-13): C = {:.4e} m^3/(s Pa) ({} choked points), b = {:.4}, m = {:.4} \
         ({} subsonic points, rms {:.3e})",
        q.sonic_conductance_m3_s_pa,
        q.choked_points,
        q.critical_ratio,
        q.subsonic_index,
        q.subsonic_points,
        q.residual_rms
    );
    println!(
        "output-error fit ({} points, {} iterations, {}):",
        o.points_used, o.iterations, o.stop_reason
    );
    let row = |name: &str, e: &cuffsim_identify::Estimate, fmt: fn(f64) -> String| {
        println!(
            "  {name:<4} = {:>12}   95 % interval [{}, {}]",
            fmt(e.value),
            fmt(e.ci95_low),
            fmt(e.ci95_high)
        );
    };
    row("C", &o.sonic_conductance_m3_s_pa, |v| format!("{v:.5e}"));
    row("b", &o.critical_ratio, |v| format!("{v:.5}"));
    row("m", &o.subsonic_index, |v| format!("{v:.5}"));
    row("P0", &o.initial_pressure_pa, |v| format!("{v:.1}"));
    println!(
        "  residual rms {:.3} Pa; choked points {}",
        o.residual_rms_pa,
        if f.has_choked_points {
            "present"
        } else {
            "absent (C given)"
        }
    );
}
