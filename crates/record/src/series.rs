//! Scalar series: one entity per line, its name, colour and unit logged once (static
//! `SeriesLines`), its values in one columnar send (`Scalars` over a whole time column), which
//! keeps a 3800-sample, 24-line cycle to a handful of chunks.

use crate::sink::RecordError;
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

fn stream(e: impl std::fmt::Display) -> RecordError {
    RecordError::Stream(e.to_string())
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
        .map_err(stream)?;
        rec.send_columns(
            line.path.as_str(),
            [index.column()],
            Scalars::new(line.values.iter().copied())
                .columns_of_unit_batches()
                .map_err(stream)?,
        )
        .map_err(stream)?;
    }
    Ok(())
}
