//! What every section's resolver shares: the study's source (for located errors), its number
//! of bladders and its geometry files ([`Ctx`]), and the admissible ranges of values
//! ([`Bound`]).

use crate::assets::Assets;
use crate::error::{InputError, Source};
use crate::schema::*;
use crate::units::{Dimension, Quantity};
use std::ops::Range;

/// Admissible ranges of a value.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Bound {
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
    pub(crate) fn admits(self, v: f64) -> bool {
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

pub(crate) struct Ctx<'a> {
    pub(crate) src: &'a Source,
    pub(crate) n: usize,
    pub(crate) assets: &'a Assets,
}

impl Ctx<'_> {
    pub(crate) fn err(&self, span: Range<usize>, key: &str, msg: impl Into<String>) -> InputError {
        self.src.error_at(span, key, msg)
    }

    /// Refuse the first of `keys` (name, and its span when given) that the file gives: the
    /// error names `table.name` at its value and says `why`.
    pub(crate) fn refuse_given(
        &self,
        table: &str,
        keys: &[(&str, Option<Range<usize>>)],
        why: &str,
    ) -> Result<(), InputError> {
        match keys
            .iter()
            .find_map(|(k, span)| span.clone().map(|s| (k, s)))
        {
            Some((key, span)) => Err(self.err(span, &format!("{table}.{key}"), why)),
            None => Ok(()),
        }
    }

    pub(crate) fn check<D: Dimension>(
        &self,
        v: &SpQ<D>,
        key: &str,
        bound: Bound,
    ) -> Result<f64, InputError> {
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

    pub(crate) fn opt<D: Dimension>(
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
    pub(crate) fn per<T: Clone>(
        &self,
        v: &Sp<PerBladder<T>>,
        key: &str,
    ) -> Result<Vec<T>, InputError> {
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

    pub(crate) fn per_q<D: Dimension>(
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

    pub(crate) fn opt_per_q<D: Dimension>(
        &self,
        v: &Option<PerQ<D>>,
        key: &str,
        bound: Bound,
    ) -> Result<Option<Vec<f64>>, InputError> {
        v.as_ref().map(|v| self.per_q(v, key, bound)).transpose()
    }
}
