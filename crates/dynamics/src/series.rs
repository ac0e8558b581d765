//! Reading a sampled series between its samples.

/// Linear interpolation in sorted samples `(t, x)` at `at`, flat outside them (NaN with no
/// samples); at a time held twice, the later sample's value.
pub fn interpolate(t: &[f64], x: &[f64], at: f64) -> f64 {
    if t.is_empty() {
        return f64::NAN;
    }
    let i = t.partition_point(|&s| s <= at);
    if i == 0 {
        return x[0];
    }
    if i == t.len() {
        return x[t.len() - 1];
    }
    let (t0, t1) = (t[i - 1], t[i]);
    if t1 == t0 {
        return x[i];
    }
    x[i - 1] + (x[i] - x[i - 1]) * (at - t0) / (t1 - t0)
}
