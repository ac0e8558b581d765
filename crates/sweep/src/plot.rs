//! Plots of a sweep: every plotted metric against every varied parameter, as SVG and PNG.
//!
//! A figure is a bladder's (`b<k>_<figure>`, every bladder) or a vein line's (`<line>.<figure>`,
//! every line of `[veins]`). One parameter: one line per bladder or vein. Several parameters on
//! a grid: against parameter i, one line per value of the next parameter, the others at their
//! first value, a bladder figure averaged over the bladders and each vein on a plot of its own.
//! A list or Latin hypercube: points, one colour per bladder or vein.

use crate::records::{CaseResult, Manifest};
use crate::spec::Mode;
use cuffsim_plot::{Figure, tick, write_figure};
use std::collections::BTreeMap;
use std::path::Path;

/// The unit of a metric from its name's suffix.
fn metric_unit(name: &str) -> &'static str {
    for (suffix, unit) in [
        ("_cm_s", "cm/s"),
        ("_ml_s", "mL/s"),
        ("_ml", "mL"),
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

/// The columns a plotted figure is drawn from: every bladder's `b<k>_<figure>` (a bladder
/// figure) or every vein line's `<line>.<figure>` (a venous figure) and the network's
/// `clinical.<figure>` (a clinical one), with their legend names.
fn columns_of(first: &CaseResult, figure: &str) -> (Vec<(String, String)>, bool) {
    let bladders: Vec<(String, String)> = (first.metrics.iter())
        .filter_map(|(n, _)| {
            let (head, rest) = n.split_once('_')?;
            let k: usize = head.strip_prefix('b')?.parse().ok()?;
            (rest == figure).then(|| (format!("bladder {k}"), n.clone()))
        })
        .collect();
    if !bladders.is_empty() {
        return (bladders, true);
    }
    let veins = (first.metrics.iter())
        .filter_map(|(n, _)| {
            let (line, rest) = n.rsplit_once('.')?;
            let legend = if line == cuffsim_study::veins_network::NETWORK_FIGURES {
                "the veins' clinical figure".to_string()
            } else {
                format!("vein {line}")
            };
            (rest == figure).then_some((legend, n.clone()))
        })
        .collect();
    (veins, false)
}

/// The figures of a sweep.
fn figures(m: &Manifest, records: &BTreeMap<usize, CaseResult>) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    let Some(first) = records.values().find(|r| r.error.is_none()) else {
        return out;
    };
    let np = m.parameters.len();
    for metric in &m.plot {
        let (columns, of_bladders) = columns_of(first, metric);
        if columns.is_empty() {
            continue;
        }
        for (i, path) in m.parameters.iter().enumerate() {
            // A choice is a line of the plots against the numbers, not an axis.
            if m.parameter_choices.get(i).is_some_and(|c| !c.is_empty()) && np > 1 {
                continue;
            }
            let (x_unit, x_scale) = m.axis_unit(i);
            let x_label = format!("{path} ({x_unit})");
            let unit = metric_unit(metric);
            if np == 1 || m.mode != Mode::Grid {
                let series = (columns.iter())
                    .map(|(label, name)| (label.clone(), points(records, (i, x_scale), name)))
                    .collect();
                out.push((
                    file_stem(metric, path),
                    Figure {
                        title: format!("{}: {metric} against {path}", m.study),
                        x_label,
                        y_label: format!("{metric} ({unit})"),
                        series,
                        lines: np == 1 && m.mode == Mode::Grid,
                    },
                ));
                continue;
            }
            // Lines per value of the next parameter, the others at their first value: the
            // bladders' mean, or each vein on a plot of its own.
            let names: Vec<String> = columns.iter().map(|(_, n)| n.clone()).collect();
            let groups: Vec<(String, String, Vec<String>)> = if of_bladders {
                let label = format!("{metric}, mean over bladders ({unit})");
                vec![(file_stem(metric, path), label, names)]
            } else {
                (columns.iter())
                    .map(|(label, name)| {
                        let stem = file_stem(&name.replace('.', "-"), path);
                        (
                            stem,
                            format!("{label}: {metric} ({unit})"),
                            vec![name.clone()],
                        )
                    })
                    .collect()
            };
            for (stem, y_label, names) in groups {
                let of = if of_bladders {
                    String::new()
                } else {
                    format!("vein {} ", names[0].rsplit_once('.').map_or("", |(l, _)| l))
                };
                out.push((
                    stem,
                    Figure {
                        title: format!("{}: {of}{metric} against {path}", m.study),
                        x_label: x_label.clone(),
                        y_label,
                        series: grid_lines(m, records, i, &names),
                        lines: true,
                    },
                ));
            }
        }
    }
    out
}

/// Metric `name` of every case against parameter `i` in its axis unit (`scale` SI of it),
/// sorted by it.
fn points(
    records: &BTreeMap<usize, CaseResult>,
    (i, scale): (usize, f64),
    name: &str,
) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = records
        .values()
        .map(|r| (r.parameters[i] / scale, value(r, name)))
        .filter(|p| p.1.is_finite())
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts
}

fn value(r: &CaseResult, name: &str) -> f64 {
    r.metrics
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| *v)
        .unwrap_or(f64::NAN)
}

/// A grid's lines against parameter `i`: one per value of the next parameter (the others at
/// their first value), each point the mean of the metrics `names`; each parameter in its axis
/// unit ([`Manifest::axis_unit`]).
fn grid_lines(
    m: &Manifest,
    records: &BTreeMap<usize, CaseResult>,
    i: usize,
    names: &[String],
) -> Vec<(String, Vec<(f64, f64)>)> {
    let np = m.parameters.len();
    let j = (i + 1) % np;
    let ((_, x_scale), (line_unit, line_scale)) = (m.axis_unit(i), m.axis_unit(j));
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
        let mean = names.iter().map(|n| value(r, n)).sum::<f64>() / names.len() as f64;
        let key = r.parameters[j].to_bits();
        groups
            .entry(key)
            .or_default()
            .push((r.parameters[i] / x_scale, mean));
        labels.insert(key, r.parameters[j]);
    }
    groups
        .into_iter()
        .map(|(k, mut pts)| {
            pts.retain(|p| p.1.is_finite());
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let value = if m.parameter_choices.get(j).is_some_and(|c| !c.is_empty()) {
                m.parameter_text(j, labels[&k])
            } else {
                let v = tick(labels[&k] / line_scale);
                if line_unit == "-" {
                    v
                } else {
                    format!("{v} {line_unit}")
                }
            };
            (format!("{} = {value}", m.parameters[j]), pts)
        })
        .collect()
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
