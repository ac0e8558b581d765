//! Scalar series, each entity's names, colours and unit logged once (static `SeriesLines`) and
//! its values in one columnar send (`Scalars` over a whole time column):
//!
//! - [`log_lines`]: one entity per line (an optimiser's objective, a sweep's figure);
//! - [`log_group`]: one entity holding several lines of one quantity, one instance per line
//!   (the bladders' pressure: all bladders in `bladders/p`). One time column and one row id
//!   per sample for the whole group instead of per line: a 3800-sample cycle of six bladders
//!   and four quantities is four sends of 3800 rows, not 24.

use crate::error::RecordError;
use rerun::{RecordingStream, Scalars, SeriesLines, TimeColumn};

/// The index a series is logged against.
#[derive(Debug, Clone, Copy)]
pub enum Index<'a> {
    /// A duration timeline, s (`sim_time`).
    Seconds(&'static str, &'a [f64]),
    /// A sequence timeline (`iteration`, `case`).
    Sequence(&'static str, &'a [i64]),
}

impl Index<'_> {
    fn len(&self) -> usize {
        match self {
            Index::Seconds(_, t) => t.len(),
            Index::Sequence(_, t) => t.len(),
        }
    }

    fn column(&self) -> TimeColumn {
        match *self {
            Index::Seconds(name, t) => TimeColumn::new_duration_secs(name, t.iter().copied()),
            Index::Sequence(name, t) => TimeColumn::new_sequence(name, t.iter().copied()),
        }
    }
}

/// One line of a plot.
#[derive(Debug, Clone)]
pub struct Line<'a> {
    /// Entity path.
    pub path: String,
    /// Legend name, with its unit (`p1 (Pa)`).
    pub name: String,
    /// Colour, RGBA.
    pub colour: [u8; 4],
    /// Values, one per index entry (SI unless the name says otherwise).
    pub values: &'a [f64],
}

/// Log `lines` against `index`.
pub fn log_lines(rec: &RecordingStream, index: Index, lines: &[Line]) -> Result<(), RecordError> {
    for line in lines {
        if line.values.len() != index.len() {
            return Err(RecordError::Stream(format!(
                "{}: {} values for {} times",
                line.path,
                line.values.len(),
                index.len()
            )));
        }
        rec.log_static(
            line.path.as_str(),
            &SeriesLines::new()
                .with_names([line.name.as_str()])
                .with_colors([line.colour]),
        )
        .map_err(RecordError::stream)?;
        rec.send_columns(
            line.path.as_str(),
            [index.column()],
            [crate::columns::column(
                crate::columns::scalars(line.values.to_vec()),
                Scalars::descriptor_scalars(),
                std::iter::repeat_n(1, line.values.len()),
            )?],
        )
        .map_err(RecordError::stream)?;
    }
    Ok(())
}

/// Several lines of one quantity in one entity, one instance per line.
#[derive(Debug, Clone)]
pub struct Group<'a> {
    /// Entity path.
    pub path: String,
    /// Legend names, one per line.
    pub names: Vec<String>,
    /// Colours, one per line, RGBA.
    pub colours: Vec<[u8; 4]>,
    /// Each line's values, one per index entry.
    pub values: Vec<&'a [f64]>,
}

/// Log `group` against `index`: row i holds every line's value i, in line order.
pub fn log_group(rec: &RecordingStream, index: Index, group: &Group) -> Result<(), RecordError> {
    let n = group.values.len();
    if group.names.len() != n || group.colours.len() != n {
        return Err(RecordError::Stream(format!(
            "{}: {} lines, {} names, {} colours",
            group.path,
            n,
            group.names.len(),
            group.colours.len()
        )));
    }
    if let Some(v) = group.values.iter().find(|v| v.len() != index.len()) {
        return Err(RecordError::Stream(format!(
            "{}: {} values for {} times",
            group.path,
            v.len(),
            index.len()
        )));
    }
    rec.log_static(
        group.path.as_str(),
        &SeriesLines::new()
            .with_names(group.names.iter().map(String::as_str))
            .with_colors(group.colours.iter().copied()),
    )
    .map_err(RecordError::stream)?;
    let rows = index.len();
    let interleaved: Vec<f64> = (0..rows)
        .flat_map(|i| group.values.iter().map(move |v| v[i]))
        .collect();
    rec.send_columns(
        group.path.as_str(),
        [index.column()],
        [crate::columns::column(
            crate::columns::scalars(interleaved),
            Scalars::descriptor_scalars(),
            std::iter::repeat_n(n, rows),
        )?],
    )
    .map_err(RecordError::stream)?;
    Ok(())
}
