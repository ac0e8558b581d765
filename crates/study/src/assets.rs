//! The geometry files a study reads (leg surfaces, Gmsh meshes), each read once and shared by
//! the studies one resolver resolves.

use cuffsim_mesh::surface::{AxisChoice, RadiusMap, SurfaceReport, limb_from_surface};
use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex};

/// The geometry files of studies, each read once and shared: a sweep's cases and an
/// optimiser's evaluations resolve the same files, and sampling a scan casts a few hundred
/// thousand rays. Entries are keyed by the file's path, size and modification time and by how
/// it is read (unit, axis). Owned by whoever resolves related studies (a sweep, an
/// optimisation); a single run reads its files into a fresh one.
#[derive(Debug, Default)]
pub struct Assets {
    surfaces: Mutex<HashMap<String, SurfaceEntry>>,
    meshes: Mutex<HashMap<String, MeshEntry>>,
}

/// The entry of `path` read as `how` in `cache`, loaded on first use.
fn cached<T: Clone>(
    cache: &Mutex<HashMap<String, T>>,
    path: &Path,
    how: String,
    load: impl FnOnce() -> Result<T, String>,
) -> Result<T, String> {
    let meta =
        std::fs::metadata(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let key = format!(
        "{}|{}|{:?}|{how}",
        path.display(),
        meta.len(),
        meta.modified().ok()
    );
    if let Some(e) = cache.lock().expect("cache").get(&key) {
        return Ok(e.clone());
    }
    let value = load()?;
    cache.lock().expect("cache").insert(key, value.clone());
    Ok(value)
}

type SurfaceEntry = Arc<(RadiusMap, SurfaceReport)>;

impl Assets {
    /// A surface's radius map and report, read and sampled once.
    pub(crate) fn surface(
        &self,
        path: &Path,
        unit_m: f64,
        axis: AxisChoice,
    ) -> Result<(RadiusMap, SurfaceReport), String> {
        let e = cached(&self.surfaces, path, format!("{unit_m:e}|{axis:?}"), || {
            limb_from_surface(path, unit_m, axis)
                .map(Arc::new)
                .map_err(|e| e.to_string())
        })?;
        Ok((e.0.clone(), e.1.clone()))
    }

    /// A Gmsh mesh, read once.
    pub(crate) fn gmsh(&self, path: &Path, unit_m: f64) -> Result<MeshEntry, String> {
        cached(&self.meshes, path, format!("{unit_m:e}"), || {
            cuffsim_mesh::gmsh::read_gmsh(path, unit_m)
                .map(Arc::new)
                .map_err(|e| e.to_string())
        })
    }
}

pub(crate) type MeshEntry = Arc<cuffsim_mesh::gmsh::ImportedMesh>;
