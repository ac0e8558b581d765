//! Output folders that appear whole or not at all, and the files written into them.
//!
//! Results are written into a hidden staging folder beside the target; only when every file is
//! complete is it renamed into place. A failed run leaves no folder behind and never touches a
//! previous good result.

use cuffsim_dynamics::{BladderFigures, EventRecord, RunStats, Trajectory};
use serde::Serialize;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// A folder being written; dropped without [`Staging::commit`] it is removed.
pub struct Staging {
    dir: PathBuf,
    target: PathBuf,
    committed: bool,
}

impl Staging {
    /// Start writing the results that will end up in `target`.
    pub fn new(target: &Path) -> io::Result<Staging> {
        let parent = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        fs::create_dir_all(parent)?;
        let name = target
            .file_name()
            .ok_or_else(|| {
                io::Error::new(
                    io::ErrorKind::InvalidInput,
                    "output path has no folder name",
                )
            })?
            .to_string_lossy()
            .to_string();
        remove_stale_staging(parent, &name);
        let dir = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if dir.exists() {
            fs::remove_dir_all(&dir)?;
        }
        fs::create_dir(&dir)?;
        Ok(Staging {
            dir,
            target: target.to_path_buf(),
            committed: false,
        })
    }

    /// Path of a file inside the staging folder.
    pub fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    /// Move the finished folder into place, replacing a previous result only now. Every file
    /// and folder is flushed to disk first and the parent folder after the rename, so a power
    /// cut leaves either the previous result or the whole new one.
    pub fn commit(mut self) -> io::Result<PathBuf> {
        sync_tree(&self.dir)?;
        if self.target.exists() {
            let old = self.dir.with_extension("old");
            fs::rename(&self.target, &old)?;
            if let Err(e) = fs::rename(&self.dir, &self.target) {
                // Put the previous result back before reporting.
                let _ = fs::rename(&old, &self.target);
                return Err(e);
            }
            fs::remove_dir_all(&old)?;
        } else {
            fs::rename(&self.dir, &self.target)?;
        }
        if let Some(parent) = self.dir.parent() {
            sync_dir(parent)?;
        }
        self.committed = true;
        Ok(self.target.clone())
    }
}

/// Remove the staging folders `.NAME.partial-PID` (and `.NAME.partial-PID.old`) beside an
/// output that were left by processes no longer running (a run killed with SIGKILL cannot
/// clean up). Folders of live processes are left alone: another run may be writing them.
/// Best effort: a folder that cannot be removed is left for the next run.
fn remove_stale_staging(parent: &Path, name: &str) {
    let prefix = format!(".{name}.partial-");
    let Ok(entries) = fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name().to_string_lossy().to_string();
        let Some(rest) = file_name.strip_prefix(&prefix) else {
            continue;
        };
        let pid = rest.strip_suffix(".old").unwrap_or(rest);
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        if pid != std::process::id() && !process_alive(pid) {
            let _ = fs::remove_dir_all(entry.path());
        }
    }
}

/// Whether a process with this id is running (Linux: `/proc/PID` exists). Where `/proc` is
/// missing, every process counts as alive, so nothing is removed.
fn process_alive(pid: u32) -> bool {
    if !Path::new("/proc/self").exists() {
        return true;
    }
    Path::new(&format!("/proc/{pid}")).exists()
}

/// fsync every file below `dir`, then the folders, deepest first.
fn sync_tree(dir: &Path) -> io::Result<()> {
    for entry in fs::read_dir(dir)? {
        let entry = entry?;
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            sync_tree(&path)?;
        } else {
            fs::File::open(&path)?.sync_all()?;
        }
    }
    sync_dir(dir)
}

/// fsync a folder's entries (where the platform can open a folder).
fn sync_dir(dir: &Path) -> io::Result<()> {
    match fs::File::open(dir) {
        Ok(f) => f.sync_all().or(Ok(())),
        Err(_) => Ok(()),
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.dir);
        }
    }
}

pub use cuffsim_tissue::files::write_json;

/// The header of `timeseries.csv`: `time_s`, then per bladder k = 1..n `p{k}_pa`, `pc{k}_pa`,
/// `y{k}_m`, `mass{k}_kg`, `flow{k}_kg_s`.
pub fn timeseries_header(n: usize) -> Vec<String> {
    let mut h = vec!["time_s".to_string()];
    for k in 1..=n {
        for c in ["p", "pc", "y", "mass", "flow"] {
            let unit = match c {
                "p" | "pc" => "pa",
                "y" => "m",
                "mass" => "kg",
                _ => "kg_s",
            };
            h.push(format!("{c}{k}_{unit}"));
        }
    }
    h
}

/// The columns of `timeseries.csv` in its order ([`timeseries_header`]), each the run's own
/// buffer: what the file is written from, and what the Python package hands out without a copy.
pub fn timeseries_columns(traj: &Trajectory) -> Vec<(String, &[f64])> {
    let mut series: Vec<&[f64]> = vec![&traj.time_s];
    for b in &traj.bladders {
        series.extend([
            b.p_pa.as_slice(),
            &b.pc_pa,
            &b.y_m,
            &b.mass_kg,
            &b.flow_kg_s,
        ]);
    }
    timeseries_header(traj.bladders.len())
        .into_iter()
        .zip(series)
        .collect()
}

/// Write `timeseries.csv`. Numbers are written in the shortest form that reads back to the
/// same f64, so files rebuild the run's values exactly.
pub fn write_timeseries(path: &Path, traj: &Trajectory) -> io::Result<()> {
    let mut w = BufWriter::new(fs::File::create(path)?);
    let columns = timeseries_columns(traj);
    let names: Vec<&str> = columns.iter().map(|(n, _)| n.as_str()).collect();
    writeln!(w, "{}", names.join(","))?;
    for i in 0..traj.time_s.len() {
        for (j, (_, column)) in columns.iter().enumerate() {
            if j > 0 {
                write!(w, ",")?;
            }
            write!(w, "{}", column[i])?;
        }
        writeln!(w)?;
    }
    w.flush()
}

/// Facts about the run.
#[derive(Debug, Clone, Serialize)]
pub struct RunFacts {
    /// Integrator counters.
    #[serde(flatten)]
    pub stats: RunStats,
    /// Output samples written.
    pub samples: usize,
    /// Wall time of the simulation, s.
    pub wall_time_s: f64,
    /// cuffsim version.
    pub version: &'static str,
    /// How the tissue was stepped.
    pub stepper: crate::schema::Stepper,
    /// The direct stepper's counters (unknowns, Newton and PCG iterations, timings).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub direct: Option<cuffsim_direct::DirectStats>,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Study name.
    pub study: String,
    /// Per-bladder figures.
    pub bladders: Vec<BladderFigures>,
    /// Events (set pressure reached).
    pub events: Vec<EventRecord>,
    /// Warnings about the physics (lift-off, ...).
    pub warnings: Vec<String>,
    /// Run facts.
    pub run: RunFacts,
    /// What the finite-element tissue adds (absent for a lumped tissue).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tissue: Option<cuffsim_tissue::linear::figures::TissueSummary>,
    /// The large-strain tissue's reduced model (absent for a linear tissue).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub large_strain: Option<cuffsim_tissue::large_strain::LargeStrainSummary>,
    /// `solver.stepper = "direct"` on a large-strain tissue: what the full-order tissue's
    /// static solves cost (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub full_order_tissue: Option<cuffsim_tissue::large_strain::full_order::FullOrderStats>,
    /// `[veins]`: each line's venous-return figures (absent without veins).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub venous_return: Option<Vec<cuffsim_tissue::venous::VeinFigures>>,
    /// `[veins]`: the network's clinical figures (absent without veins).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub venous_clinical: Option<cuffsim_tissue::venous::ClinicalFigures>,
    /// `schedule.refill_timed`: how the cycle was timed (absent for a fixed cycle).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refill_timed: Option<RefillTiming>,
}

/// How a refill-timed run was timed (summary.json's `refill_timed`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefillTiming {
    /// The sensor.
    pub sensor: crate::schema::RefillSensor,
    /// The probe cycle's refill time, s: from the compression's end to the sensor's refill.
    pub refill_time_s: f64,
    /// The compression: from the cycle's start to its last bladder venting, s.
    pub compression_s: f64,
    /// The cycle's period, compression and refill, s.
    pub period_s: f64,
    /// Compressions an hour at that period.
    pub cycles_per_hour: f64,
    /// What the pressure sensor's bladder read (absent for the other sensors).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensing: Option<SensingReport>,
}

/// What a sealed bladder read over the probe cycle's rest (summary.json's
/// `refill_timed.sensing`; docs/guide/veins.md).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensingReport {
    /// The sensing bladder, numbered from 1.
    pub bladder: usize,
    /// When its valve closed after venting (below 1 mmHg), s.
    pub sealed_s: f64,
    /// Its pressure's rise from the seal to its plateau, mmHg.
    pub rise_mmhg: f64,
    /// The rise were it not to press back on the veins (the one-way coupling's), mmHg.
    pub one_way_rise_mmhg: f64,
    /// The sealed bladder's compliance, its air's and its structure's, mL/mmHg.
    pub compliance_ml_mmhg: f64,
    /// Its contact pressure per unit of its pressure.
    pub contact_per_pressure: f64,
    /// The two-way iterations it took.
    pub iterations: usize,
    /// The blood volume its footprint lies over (each vein's volume weighted by the share of
    /// a change in it the footprint feels) at rest, at the seal and at the probe's end, mL.
    pub seen_volume_ml: [f64; 3],
    /// Its contact pressure on the skin at the plateau, with which the sensing presses the
    /// veins it reads, mmHg.
    pub plateau_contact_mmhg: f64,
    /// The whole record, written as `refill_sensor.csv`.
    #[serde(skip)]
    pub record: cuffsim_tissue::venous::SensedRefill,
}

impl SensingReport {
    /// The report of `sensed`.
    pub fn of(sensed: cuffsim_tissue::venous::SensedRefill) -> Self {
        let mmhg = cuffsim_pneumatics::PA_PER_MMHG;
        SensingReport {
            bladder: sensed.bladder + 1,
            sealed_s: sensed.sealed_s,
            rise_mmhg: sensed.rise_pa / mmhg,
            one_way_rise_mmhg: sensed.one_way_rise_pa / mmhg,
            compliance_ml_mmhg: sensed.compliance_m3_pa * 1e6 * mmhg,
            contact_per_pressure: sensed.contact_per_pa,
            iterations: sensed.iterations,
            seen_volume_ml: sensed.seen_m3.map(|v| v * 1e6),
            plateau_contact_mmhg: sensed.plateau_contact_pa / mmhg,
            record: sensed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run killed with SIGKILL must not leave `.NAME.partial-PID` behind for ever.
    #[test]
    fn staging_folders_of_dead_processes_are_removed_and_live_ones_kept() {
        let root = tempfile::tempdir().unwrap();
        // A process id that is certainly dead: a child that has exited and been reaped.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = root.path().join(format!(".res.partial-{dead}"));
        let stale_old = root.path().join(format!(".res.partial-{dead}.old"));
        let other_output = root.path().join(format!(".other.partial-{dead}"));
        // A live process that is not this one: the parent of this test process.
        let live_pid = fs::read_to_string("/proc/self/stat")
            .ok()
            .and_then(|s| {
                s.rsplit(')')
                    .next()?
                    .split_whitespace()
                    .nth(1)?
                    .parse()
                    .ok()
            })
            .unwrap_or(1u32);
        let live = root.path().join(format!(".res.partial-{live_pid}"));
        for d in [&stale, &stale_old, &other_output, &live] {
            fs::create_dir_all(d).unwrap();
            fs::write(d.join("timeseries.csv"), "x").unwrap();
        }
        let target = root.path().join("res");
        let staging = Staging::new(&target).unwrap();
        fs::write(staging.path("summary.json"), "{}").unwrap();
        assert!(
            !stale.exists() && !stale_old.exists(),
            "dead runs' folders removed"
        );
        assert!(live.exists(), "a live run's folder is kept");
        assert!(
            other_output.exists(),
            "another output's folder is not touched"
        );
        staging.commit().unwrap();
        assert_eq!(
            fs::read_to_string(target.join("summary.json")).unwrap(),
            "{}"
        );
    }
}
