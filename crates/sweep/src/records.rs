//! What a sweep's folder holds besides its tables: `sweep.json` ([`Manifest`]) and each
//! finished case's record (`cases/<id>.json`, [`CaseResult`]), read back to resume, merge
//! and plot.

use crate::spec::Mode;
use serde::{Deserialize, Serialize};

/// `sweep.json`: what a folder holds, enough to merge shards and re-plot without the file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    /// Study name.
    pub study: String,
    /// Hash of the sweep.
    pub sweep_hash: String,
    /// Cases in the whole sweep.
    pub total_cases: usize,
    /// Parameter paths, in column order.
    pub parameters: Vec<String>,
    /// Their SI units.
    pub parameter_units: Vec<String>,
    /// The unit each parameter's values are written in (`"mmHg"` for `"45 mmHg"`), the unit of
    /// its plots' axes; empty for a bare number or a choice, and absent for the SI unit.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parameter_written_units: Vec<String>,
    /// The words of each parameter that is a choice (`tissue.material = ["linear",
    /// "neo_hookean"]`), in the order of their indices; empty for a number.
    #[serde(default, skip_serializing_if = "no_choices")]
    pub parameter_choices: Vec<Vec<String>>,
    /// How the cases were formed.
    pub mode: Mode,
    /// Metrics plotted.
    pub plot: Vec<String>,
    /// The shard `[i, n]` this folder holds, if any.
    pub shard: Option<[usize; 2]>,
    /// Cases in this folder.
    pub cases_done: usize,
    /// Cases run by the last invocation (the rest were resumed or merged).
    pub cases_run: usize,
    /// FE factorisations the last invocation made.
    pub factorisations: usize,
    /// True when every case of the folder's share is done.
    pub complete: bool,
    /// Cases done whose design failed (see the `error` column of cases.csv).
    #[serde(default)]
    pub cases_failed: usize,
    /// Wall time of the FE factorisations of the last invocation, s.
    #[serde(default)]
    pub factorisation_s: f64,
    /// Wall time of running the cases (in parallel), s.
    #[serde(default)]
    pub cases_s: f64,
    /// The reduced large-strain models the last invocation built (one per distinct
    /// large-strain tissue at unit modulus; `summary.json`'s `large_strain` block without the
    /// tissue at the peaks). Their build time is in `factorisation_s`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub large_strain: Vec<serde_json::Value>,
}

fn no_choices(choices: &[Vec<String>]) -> bool {
    choices.iter().all(Vec::is_empty)
}

impl Manifest {
    /// Parameter `i`'s value `si` as cases.csv and the plots write it: the word of a choice,
    /// the number otherwise.
    pub fn parameter_text(&self, i: usize, si: f64) -> String {
        (self.parameter_choices.get(i))
            .and_then(|words| words.get(si as usize).filter(|_| si >= 0.0))
            .cloned()
            .unwrap_or_else(|| format!("{si}"))
    }

    /// Parameter `i`'s axis unit and the SI value of one of it: the unit its values are written
    /// in, else its SI unit ("-" for a bare number).
    pub fn axis_unit(&self, i: usize) -> (String, f64) {
        let written = (self.parameter_written_units.get(i))
            .filter(|u| !u.is_empty())
            .and_then(|u| {
                let (si, _) = cuffsim_study::units::to_si_any(&format!("1 {u}")).ok()?;
                (si.is_finite() && si > 0.0).then(|| (u.clone(), si))
            });
        written.unwrap_or_else(|| match self.parameter_units.get(i) {
            Some(u) if !u.is_empty() => (u.clone(), 1.0),
            _ => ("-".to_string(), 1.0),
        })
    }
}

/// One finished case, as stored in `cases/<id>.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CaseResult {
    /// Case number.
    pub case: usize,
    /// Content hash of the resolved case.
    pub hash: String,
    /// Parameter values in SI, in parameter order.
    pub parameters: Vec<f64>,
    /// Metric name (`b<k>_<figure>`) and value, in column order (empty if the case failed). A
    /// figure the run did not reach is NaN (a refill time), which JSON writes as null.
    #[serde(deserialize_with = "metrics_with_nan")]
    pub metrics: Vec<(String, f64)>,
    /// Why the case has no results (a bladder squeezed flat, a step budget exhausted): a
    /// sweep records a failing design and goes on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// `CaseResult::metrics` as written: a null (serde_json's NaN) read back as NaN, so that
/// `--resume` keeps a case with a figure its run did not reach instead of running it again.
fn metrics_with_nan<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Vec<(String, f64)>, D::Error> {
    let read: Vec<(String, Option<f64>)> = Deserialize::deserialize(d)?;
    Ok((read.into_iter())
        .map(|(k, v)| (k, v.unwrap_or(f64::NAN)))
        .collect())
}
