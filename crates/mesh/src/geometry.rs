//! The limb as geometry: length, radius profile, bone, footprints, resolution presets.

use crate::MeshError;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A rigid bone: a cylindrical hole through the whole limb whose surface is fixed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bone {
    /// Bone radius, m.
    pub radius_m: f64,
    /// Offset of the bone axis from the limb axis (x, y), m.
    pub offset_m: [f64; 2],
}

/// The limb: axis along z from 0 to `length_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LimbGeometry {
    /// Length, m.
    pub length_m: f64,
    /// Radius profile as (z, r) pairs in m, z increasing, linear in between and constant
    /// beyond the ends; one pair is a cylinder.
    pub radius_profile_m: Vec<[f64; 2]>,
    /// The bone, if any.
    pub bone: Option<Bone>,
}

/// An angular sector of a footprint, about the limb axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sector {
    /// Centre angle, rad (0 = +x).
    pub center_rad: f64,
    /// Half-angle, rad, in (0, pi).
    pub half_angle_rad: f64,
}

/// A bladder footprint on the skin: the band `z in [z_center - w/2, z_center + w/2]`, all
/// round or within a sector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Footprint {
    /// Band centre, m.
    pub z_center_m: f64,
    /// Band width, m.
    pub width_m: f64,
    /// Angular sector; `None` is the full circumference.
    pub sector: Option<Sector>,
}

/// Named resolutions: the element size relative to the limb radius.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// h = R / 3.5 (quick looks, tests).
    Coarse,
    /// h = R / 5.5: the six-band phantom on a bone gets about 133 000 unknowns (mixed form).
    #[default]
    Default,
    /// h = R / 7: about 240 000 unknowns on the phantom (mixed form).
    Fine,
}

impl Preset {
    /// Element size for a limb of largest radius `radius_m`, m.
    pub fn element_size_m(self, radius_m: f64) -> f64 {
        radius_m
            / match self {
                Preset::Coarse => 3.5,
                Preset::Default => 5.5,
                Preset::Fine => 7.0,
            }
    }
}

impl LimbGeometry {
    /// A straight cylinder.
    pub fn cylinder(radius_m: f64, length_m: f64, bone: Option<Bone>) -> LimbGeometry {
        LimbGeometry {
            length_m,
            radius_profile_m: vec![[0.0, radius_m]],
            bone,
        }
    }

    /// Skin radius at height z, m.
    pub fn radius_at(&self, z: f64) -> f64 {
        let p = &self.radius_profile_m;
        if z <= p[0][0] {
            return p[0][1];
        }
        for w in p.windows(2) {
            if z <= w[1][0] {
                let f = (z - w[0][0]) / (w[1][0] - w[0][0]);
                return w[0][1] + f * (w[1][1] - w[0][1]);
            }
        }
        p[p.len() - 1][1]
    }

    /// Largest skin radius, m.
    pub fn max_radius(&self) -> f64 {
        self.radius_profile_m
            .iter()
            .map(|p| p[1])
            .fold(0.0, f64::max)
    }

    /// Smallest skin radius, m.
    pub fn min_radius(&self) -> f64 {
        self.radius_profile_m
            .iter()
            .map(|p| p[1])
            .fold(f64::INFINITY, f64::min)
    }

    /// Check lengths, radii, and that the bone fits inside the skin everywhere.
    pub fn validate(&self) -> Result<(), MeshError> {
        let bad = |s: String| Err(MeshError::Geometry(s));
        if !(self.length_m > 0.0) {
            return bad(format!("length must be > 0 m, found {}", self.length_m));
        }
        if self.radius_profile_m.is_empty() {
            return bad("the radius profile is empty".into());
        }
        for w in self.radius_profile_m.windows(2) {
            if !(w[1][0] > w[0][0]) {
                return bad(format!(
                    "radius profile z values must increase ({} then {})",
                    w[0][0], w[1][0]
                ));
            }
        }
        if !(self.min_radius() > 0.0) {
            return bad(format!("radius must be > 0 m, found {}", self.min_radius()));
        }
        if let Some(b) = &self.bone {
            let off = b.offset_m[0].hypot(b.offset_m[1]);
            if !(b.radius_m > 0.0) {
                return bad(format!("bone radius must be > 0 m, found {}", b.radius_m));
            }
            if off + b.radius_m >= 0.95 * self.min_radius() {
                return bad(format!(
                    "the bone (radius {:.1} mm, offset {:.1} mm) comes closer than 5 % of the radius to the skin (radius {:.1} mm)",
                    b.radius_m * 1e3,
                    off * 1e3,
                    self.min_radius() * 1e3
                ));
            }
        }
        Ok(())
    }
}

impl Footprint {
    /// `n` full bands of equal width tiling a limb of length `length_m`, distal first.
    pub fn tile(length_m: f64, n: usize) -> Vec<Footprint> {
        (0..n)
            .map(|k| Footprint {
                z_center_m: length_m / n as f64 * (k as f64 + 0.5),
                width_m: length_m / n as f64,
                sector: None,
            })
            .collect()
    }

    /// True when a skin point at height z and angle theta lies on this footprint.
    pub fn contains(&self, z: f64, theta: f64) -> bool {
        let (lo, hi) = (
            self.z_center_m - 0.5 * self.width_m,
            self.z_center_m + 0.5 * self.width_m,
        );
        if z < lo || z > hi {
            return false;
        }
        self.sector
            .is_none_or(|s| angle_diff(theta, s.center_rad).abs() <= s.half_angle_rad)
    }

    /// Check the footprint against the limb.
    pub fn validate(&self, index: usize, g: &LimbGeometry) -> Result<(), MeshError> {
        let bad = |reason: String| {
            Err(MeshError::Footprint {
                index: index + 1,
                reason,
            })
        };
        if !(self.width_m > 0.0) {
            return bad(format!("width must be > 0 m, found {}", self.width_m));
        }
        let (lo, hi) = (
            self.z_center_m - 0.5 * self.width_m,
            self.z_center_m + 0.5 * self.width_m,
        );
        if lo < -1e-12 || hi > g.length_m + 1e-12 {
            return bad(format!(
                "the band z in [{:.1}, {:.1}] mm leaves the limb [0, {:.1}] mm",
                lo * 1e3,
                hi * 1e3,
                g.length_m * 1e3
            ));
        }
        if let Some(s) = &self.sector
            && !(s.half_angle_rad > 0.0 && s.half_angle_rad < PI)
        {
            return bad(format!(
                "sector half-angle must be in (0, pi), found {}",
                s.half_angle_rad
            ));
        }
        Ok(())
    }
}

/// `a - b` wrapped into (-pi, pi].
pub fn angle_diff(a: f64, b: f64) -> f64 {
    let mut d = (a - b) % (2.0 * PI);
    if d > PI {
        d -= 2.0 * PI;
    } else if d <= -PI {
        d += 2.0 * PI;
    }
    d
}
