//! What every output folder's writers share: the one JSON writer, the frames' sample times, and
//! the process's peak memory that `mesh.json` and `cuffsim load` report.

use serde::Serialize;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Write a value as pretty JSON.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> io::Result<()> {
    let mut w = BufWriter::new(fs::File::create(path)?);
    serde_json::to_writer_pretty(&mut w, value).map_err(io::Error::other)?;
    w.write_all(b"\n")?;
    w.flush()
}

/// The sample indices nearest to every multiple of `interval_s` over the run (the frames).
pub fn frame_indices(t: &[f64], interval_s: f64) -> Vec<usize> {
    let end = *t.last().unwrap_or(&0.0);
    let mut out = Vec::new();
    let mut k = 0usize;
    loop {
        let target = k as f64 * interval_s;
        if target > end + 1e-9 || t.is_empty() {
            break;
        }
        let i = t.partition_point(|&x| x < target).min(t.len() - 1);
        let i = if i > 0 && (t[i] - target).abs() > (target - t[i - 1]).abs() {
            i - 1
        } else {
            i
        };
        out.push(i);
        k += 1;
    }
    out
}

/// Peak resident memory of this process so far, MB (Linux `VmHWM`), if known.
pub fn peak_memory_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace()
        .nth(1)?
        .parse::<f64>()
        .ok()
        .map(|kb| kb / 1024.0)
}
