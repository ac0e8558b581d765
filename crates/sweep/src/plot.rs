//! Plots of a sweep: every plotted metric against every varied parameter, as SVG and PNG.
//!
//! One parameter: one line per bladder. Several parameters on a grid: against parameter i, one
//! line per value of the next parameter, the others at their first value, the metric averaged
//! over the bladders. A list or Latin hypercube: points, one colour per bladder.

use crate::run::{CaseResult, Manifest};
use crate::spec::Mode;
use cuffsim_plot::{Figure, tick, write_figure};
use std::collections::BTreeMap;
use std::path::Path;

/// The unit of a metric from its name's suffix.
fn metric_unit(name: &str) -> &'static str {
    for (suffix, unit) in [
        ("_mmhg", "mmHg"),
        ("_pa", "Pa"),
        ("_m", "m"),
        ("_s", "s"),
        ("_kg", "kg"),
    ] {
        if name.ends_with(suffix) {
            return unit;
        }
    }
    ""
}

fn file_stem(metric: &str, path: &str) -> String {
    let clean: String = path
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    format!("{metric}-vs-{clean}")
}

/// The figures of a sweep.
fn figures(m: &Manifest, records: &BTreeMap<usize, CaseResult>) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    let Some(first) = records.values().find(|r| r.error.is_none()) else {
        return out;
    };
    let bladders: Vec<String> = {
        let mut b: Vec<String> = first
            .metrics
            .iter()
            .filter_map(|(n, _)| n.split_once('_').map(|(b, _)| b.to_string()))
            .collect();
        b.dedup();
        b
    };
    let value = |r: &CaseResult, name: &str| {
        r.metrics
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| *v)
            .unwrap_or(f64::NAN)
    };
    let np = m.parameters.len();
    for metric in &m.plot {
        for (i, path) in m.parameters.iter().enumerate() {
            // A choice is a line of the plots against the numbers, not an axis.
            if m.parameter_choices.get(i).is_some_and(|c| !c.is_empty()) && np > 1 {
                continue;
            }
            let x_label = format!(
                "{path} ({})",
                if m.parameter_units[i].is_empty() {
                    "-"
                } else {
                    &m.parameter_units[i]
                }
            );
            let unit = metric_unit(metric);
            let (series, lines, y_label) = if np == 1 || m.mode != Mode::Grid {
                let series = bladders
                    .iter()
                    .map(|b| {
                        let mut pts: Vec<(f64, f64)> = records
                            .values()
                            .map(|r| (r.parameters[i], value(r, &format!("{b}_{metric}"))))
                            .filter(|p| p.1.is_finite())
                            .collect();
                        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                        (format!("bladder {}", &b[1..]), pts)
                    })
                    .collect();
                (
                    series,
                    np == 1 && m.mode == Mode::Grid,
                    format!("{metric} ({unit})"),
                )
            } else {
                // Lines per value of the next parameter, others at their first value.
                let j = (i + 1) % np;
                let firsts: Vec<f64> = (0..np)
                    .map(|k| {
                        records
                            .values()
                            .map(|r| r.parameters[k])
                            .next()
                            .unwrap_or(f64::NAN)
                    })
                    .collect();
                let mut groups: BTreeMap<u64, Vec<(f64, f64)>> = BTreeMap::new();
                let mut labels: BTreeMap<u64, f64> = BTreeMap::new();
                for r in records.values().filter(|r| r.error.is_none()) {
                    if (0..np).any(|k| k != i && k != j && r.parameters[k] != firsts[k]) {
                        continue;
                    }
                    let mean = bladders
                        .iter()
                        .map(|b| value(r, &format!("{b}_{metric}")))
                        .sum::<f64>()
                        / bladders.len() as f64;
                    let key = r.parameters[j].to_bits();
                    groups.entry(key).or_default().push((r.parameters[i], mean));
                    labels.insert(key, r.parameters[j]);
                }
                let series = groups
                    .into_iter()
                    .map(|(k, mut pts)| {
                        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                        let value = if m.parameter_choices.get(j).is_some_and(|c| !c.is_empty()) {
                            m.parameter_text(j, labels[&k])
                        } else {
                            format!("{} {}", tick(labels[&k]), m.parameter_units[j])
                        };
                        (format!("{} = {value}", m.parameters[j]), pts)
                    })
                    .collect();
                (
                    series,
                    true,
                    format!("{metric}, mean over bladders ({unit})"),
                )
            };
            out.push((
                file_stem(metric, path),
                Figure {
                    title: format!("{}: {metric} against {path}", m.study),
                    x_label,
                    y_label,
                    series,
                    lines,
                },
            ));
        }
    }
    out
}

/// Write `plots/<metric>-vs-<parameter>.svg` and `.png` into `dir`.
pub fn write_plots(
    dir: &Path,
    m: &Manifest,
    records: &BTreeMap<usize, CaseResult>,
) -> Result<(), String> {
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| e.to_string())?;
    for (stem, fig) in figures(m, records) {
        write_figure(&plots, &stem, &fig)?;
    }
    Ok(())
}
