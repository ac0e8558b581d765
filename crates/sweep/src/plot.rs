//! Plots of a sweep: every plotted metric against every varied parameter, as SVG and PNG.
//!
//! One parameter: one line per bladder. Several parameters on a grid: against parameter i, one
//! line per value of the next parameter, the others at their first value, the metric averaged
//! over the bladders. A list or Latin hypercube: points, one colour per bladder.

use crate::run::{CaseResult, Manifest};
use crate::spec::Mode;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

/// The bundled DejaVu Sans (its licence beside it in assets/), so plots render text on any
/// machine without system fonts.
fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/DejaVuSans.ttf");
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .unwrap_or_else(|_| panic!("the bundled font is valid"));
    });
}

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

struct Figure {
    title: String,
    x_label: String,
    y_label: String,
    series: Vec<(String, Vec<(f64, f64)>)>,
    lines: bool,
}

fn bounds(points: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in points.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.05 * lo.abs().max(1e-12)
    };
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    f: &Figure,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (x0, x1) = bounds(f.series.iter().flat_map(|s| s.1.iter().map(|p| p.0)));
    let (y0, y1) = bounds(f.series.iter().flat_map(|s| s.1.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(&root)
        .caption(&f.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(95)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(&f.x_label)
        .y_desc(&f.y_label)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, (name, pts)) in f.series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        if f.lines {
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        let s = chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(|e| e.to_string())?;
        if !f.lines {
            s.label(name)
                .legend(move |(x, y)| Circle::new((x + 9, y), 3, color.filled()));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// A tick label: plain between 0.01 and 10 000, otherwise in powers of ten.
fn tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&v.abs()) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.2e}")
    }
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
                        (
                            format!(
                                "{} = {} {}",
                                m.parameters[j],
                                tick(labels[&k]),
                                m.parameter_units[j]
                            ),
                            pts,
                        )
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
    register_font();
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| e.to_string())?;
    for (stem, fig) in figures(m, records) {
        let svg = plots.join(format!("{stem}.svg"));
        draw(SVGBackend::new(&svg, (900, 600)).into_drawing_area(), &fig)?;
        let png = plots.join(format!("{stem}.png"));
        draw(
            BitMapBackend::new(&png, (900, 600)).into_drawing_area(),
            &fig,
        )?;
    }
    Ok(())
}
