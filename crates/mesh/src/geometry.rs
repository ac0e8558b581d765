//! The limb as geometry: length, radius profile, bone, footprints, resolution presets.

use crate::MeshError;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A rigid bone: a hole through the whole limb whose surface is fixed; or a rod's section. A
/// straight one is a cylinder; one with a course ([`Course`]) has this section at each knot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bone {
    /// Bone radius, m.
    pub radius_m: f64,
    /// Offset of the bone axis from the limb axis (x, y), m.
    pub offset_m: [f64; 2],
}

/// A bone's or a rod's course along the limb: its section at heights z (m), z increasing,
/// linear in between and constant beyond the first and the last knot (a tibia that becomes a
/// femur at the knee; a fibula slanting from the ankle to below the knee). Empty: straight.
pub type Course = Vec<(f64, Bone)>;

/// The section at height `z_m` of a bone or rod that is `straight` where `course` is empty.
pub fn section_at(straight: &Bone, course: &[(f64, Bone)], z_m: f64) -> Bone {
    let (Some(first), Some(last)) = (course.first(), course.last()) else {
        return *straight;
    };
    if z_m <= first.0 {
        return first.1;
    }
    for w in course.windows(2) {
        let ((za, a), (zb, b)) = (w[0], w[1]);
        if z_m <= zb {
            let f = (z_m - za) / (zb - za);
            let mix = |p: f64, q: f64| p + f * (q - p);
            return Bone {
                radius_m: mix(a.radius_m, b.radius_m),
                offset_m: [
                    mix(a.offset_m[0], b.offset_m[0]),
                    mix(a.offset_m[1], b.offset_m[1]),
                ],
            };
        }
    }
    last.1
}

/// The limb: axis along z from 0 to `length_m`, in the limb frame (x = 0 degrees, +y = 90
/// degrees; the bundled legs put the shin at +y and the calf at -y).
///
/// The skin is star-shaped from the axis: at height z and angle theta it lies at the distance
/// [`LimbGeometry::skin_radius`] from the axis. Parametric limbs give it as r(z) times a
/// cross-section shape rho(theta); a surface scan gives it as a sampled map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LimbGeometry {
    /// Length, m.
    pub length_m: f64,
    /// Radius profile as (z, r) pairs in m, z increasing, linear in between and constant
    /// beyond the ends; one pair is a cylinder. For a non-circular section r is the half-width
    /// along x. Ignored when `surface` is given.
    pub radius_profile_m: Vec<[f64; 2]>,
    /// The cross-section's shape (default: a circle).
    #[serde(default)]
    pub section: CrossSection,
    /// A skin surface sampled from a triangle surface (overrides the profile and section).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<crate::surface::RadiusMap>,
    /// The bone, if any.
    pub bone: Option<Bone>,
    /// Soft-tissue layers under the skin (the skin itself, the fat), each's thickness, m, from
    /// the skin inward: the 3D mesher puts their interfaces at these depths along its radial
    /// lines and numbers the elements' regions 1, 2, ... from the skin in, 0 below the last.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub skin_layers_m: Vec<f64>,
    /// Stiff rods in the soft tissue, parallel to the axis (a second bone: the fibula), each's
    /// radius and offset from the axis: the 3D mesher gives the elements whose centroid lies
    /// inside rod j the region `1 + skin_layers_m.len() + j`, whose material the study gives.
    /// Unlike [`LimbGeometry::bone`] a rod is not a hole with a fixed surface, so the mesh
    /// approximates it by whole elements (its volume to within about an element's size).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rods: Vec<Bone>,
    /// The bone's course where it is not straight ([`Course`]); `bone` is then its section at
    /// the first knot. Empty: `bone` throughout.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bone_course: Course,
    /// Rod j's course where it is not straight, as `bone_course` (`rods[j]` its first knot's
    /// section); missing or empty: straight.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rod_courses: Vec<Course>,
}

/// A cross-section shape rho(theta), the skin radius relative to r(z): an ellipse of
/// `aspect` = (semi-axis along y) / (semi-axis along x), times `1 + lobe_height * (g(theta -
/// c - s) + g(theta - c + s))` with g(x) = exp(-(x / w)^2): two muscle bellies (the calf's
/// gastrocnemius heads) at c +- s of width w. `aspect = 1, lobe_height = 0` is the circle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CrossSection {
    /// Ratio of the y semi-axis to the x semi-axis, in (0, 1] (or above 1 for a deep limb).
    pub aspect: f64,
    /// Height of each lobe relative to r (0: no lobes).
    pub lobe_height: f64,
    /// Direction between the two lobes, rad (default -pi/2: the back of the leg).
    pub lobe_direction_rad: f64,
    /// Half the angle between the lobes, rad.
    pub lobe_spread_rad: f64,
    /// Angular width w of each lobe, rad.
    pub lobe_width_rad: f64,
}

impl Default for CrossSection {
    fn default() -> Self {
        CrossSection::circle()
    }
}

impl CrossSection {
    /// The circle.
    pub fn circle() -> CrossSection {
        CrossSection {
            aspect: 1.0,
            lobe_height: 0.0,
            lobe_direction_rad: -PI / 2.0,
            lobe_spread_rad: 25f64.to_radians(),
            lobe_width_rad: 25f64.to_radians(),
        }
    }

    /// True for the circle (the section the axisymmetric model and the closed-form areas need).
    pub fn is_circle(&self) -> bool {
        self.aspect == 1.0 && self.lobe_height == 0.0
    }

    /// rho(theta): the skin radius at angle `theta_rad` relative to r(z).
    pub fn rho(&self, theta_rad: f64) -> f64 {
        let (c, s) = (theta_rad.cos(), theta_rad.sin());
        let ellipse = self.aspect / (self.aspect * self.aspect * c * c + s * s).sqrt();
        if self.lobe_height == 0.0 {
            return ellipse;
        }
        let g = |centre: f64| {
            let x = angle_diff(theta_rad, centre) / self.lobe_width_rad;
            (-x * x).exp()
        };
        let lobes = g(self.lobe_direction_rad - self.lobe_spread_rad)
            + g(self.lobe_direction_rad + self.lobe_spread_rad);
        ellipse * (1.0 + self.lobe_height * lobes)
    }

    /// Check the shape's numbers.
    pub fn validate(&self) -> Result<(), MeshError> {
        let bad = |s: String| Err(MeshError::Geometry(s));
        if !(self.aspect > 0.0 && self.aspect <= 4.0) {
            return bad(format!(
                "cross-section aspect must be in (0, 4], found {}",
                self.aspect
            ));
        }
        if !(self.lobe_height >= 0.0 && self.lobe_height <= 1.0) {
            return bad(format!(
                "lobe height must be in [0, 1] (a fraction of the radius), found {}",
                self.lobe_height
            ));
        }
        if self.lobe_height > 0.0
            && !(self.lobe_width_rad > 0.0
                && self.lobe_spread_rad >= 0.0
                && self.lobe_spread_rad < PI
                && self.lobe_direction_rad.is_finite())
        {
            return bad("lobe width must be > 0 and lobe spread in [0, 180) degrees".into());
        }
        Ok(())
    }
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
        LimbGeometry::tapered(vec![[0.0, radius_m]], length_m, bone)
    }

    /// A round limb with the radius profile `radius_profile_m` ((z, r) pairs, m).
    pub fn tapered(
        radius_profile_m: Vec<[f64; 2]>,
        length_m: f64,
        bone: Option<Bone>,
    ) -> LimbGeometry {
        LimbGeometry {
            length_m,
            radius_profile_m,
            section: CrossSection::circle(),
            surface: None,
            bone,
            skin_layers_m: Vec::new(),
            rods: Vec::new(),
            bone_course: Vec::new(),
            rod_courses: Vec::new(),
        }
    }

    /// The bone's section at height `z_m`, if there is a bone.
    pub fn bone_at(&self, z_m: f64) -> Option<Bone> {
        (self.bone.as_ref()).map(|b| section_at(b, &self.bone_course, z_m))
    }

    /// Rod `j`'s section at height `z_m`.
    pub fn rod_section(&self, j: usize, z_m: f64) -> Bone {
        section_at(&self.rods[j], self.rod_course(j), z_m)
    }

    /// Rod `j`'s course (empty: straight).
    fn rod_course(&self, j: usize) -> &[(f64, Bone)] {
        self.rod_courses.get(j).map_or(&[], |c| c.as_slice())
    }

    /// True when the bone and every rod are straight: their sections are the same at every
    /// height.
    fn is_straight(&self) -> bool {
        self.bone_course.is_empty() && self.rod_courses.iter().all(|c| c.is_empty())
    }

    /// Heights inside (0, L) where the bone's or a rod's course has a knot (its section's
    /// kink in z), in order, without repeats.
    pub fn course_knots(&self) -> Vec<f64> {
        let mut zs: Vec<f64> = (std::iter::once(&self.bone_course).chain(&self.rod_courses))
            .flat_map(|c| c.iter().map(|k| k.0))
            .filter(|&z| z > 0.0 && z < self.length_m)
            .collect();
        zs.sort_by(f64::total_cmp);
        zs.dedup();
        zs
    }

    /// True when every cross-section is a circle about the axis (what the axisymmetric
    /// model needs).
    pub fn is_round(&self) -> bool {
        self.surface.is_none() && self.section.is_circle()
    }

    /// Distance of the skin from the axis at angle `theta_rad` and height `z_m`, m.
    pub fn skin_radius(&self, theta_rad: f64, z_m: f64) -> f64 {
        match &self.surface {
            Some(map) => map.radius_at(theta_rad, z_m),
            None => self.radius_at(z_m) * self.section.rho(theta_rad),
        }
    }

    /// True when the point `p_m` (x, y, z) lies in the soft tissue of the exact limb: between
    /// its ends, inside the skin and outside the bone and the rods. A mesh of the limb
    /// approximates these surfaces, so a point within an element's sag of one may still fall
    /// outside the mesh.
    pub fn contains_m(&self, p_m: [f64; 3]) -> bool {
        let [x, y, z] = p_m;
        if !(z >= 0.0 && z <= self.length_m) {
            return false;
        }
        let inside_skin = x.hypot(y) < self.skin_radius(y.atan2(x), z);
        let outside_bone = (self.bone_at(z))
            .is_none_or(|b| (x - b.offset_m[0]).hypot(y - b.offset_m[1]) > b.radius_m);
        inside_skin && outside_bone && self.rod_at(x, y, z).is_none()
    }

    /// Heights where the skin radius has a kink in z (taper knots), inside (0, L).
    pub fn z_knots(&self) -> Vec<f64> {
        let l = self.length_m;
        // A map's rows are a millimetre apart: its kinks are too small to place layers on.
        let zs: Vec<f64> = match &self.surface {
            Some(_) => Vec::new(),
            None => self.radius_profile_m.iter().map(|p| p[0]).collect(),
        };
        zs.into_iter().filter(|&z| z > 0.0 && z < l).collect()
    }

    /// The heights the checks sample: every z knot, the ends and 64 heights between.
    fn sample_heights(&self) -> Vec<f64> {
        let mut zs: Vec<f64> = (0..=64).map(|i| self.length_m * i as f64 / 64.0).collect();
        zs.extend(self.z_knots());
        zs.extend(self.course_knots());
        zs
    }

    /// Skin points (theta, z) on a grid fine enough for extremes and checks: every degree, at
    /// [`LimbGeometry::sample_heights`].
    fn sample_grid(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let zs = self.sample_heights();
        (0..360).flat_map(move |i| {
            let theta = (i as f64).to_radians();
            zs.clone().into_iter().map(move |z| (theta, z))
        })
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
        if self.is_round() {
            return self
                .radius_profile_m
                .iter()
                .map(|p| p[1])
                .fold(0.0, f64::max);
        }
        self.sample_grid()
            .map(|(t, z)| self.skin_radius(t, z))
            .fold(0.0, f64::max)
    }

    /// Smallest skin radius, m.
    pub fn min_radius(&self) -> f64 {
        if self.is_round() {
            return self
                .radius_profile_m
                .iter()
                .map(|p| p[1])
                .fold(f64::INFINITY, f64::min);
        }
        self.sample_grid()
            .map(|(t, z)| self.skin_radius(t, z))
            .fold(f64::INFINITY, f64::min)
    }

    /// Radial wall between the bone and the skin along the mesher's lines (bone point at
    /// angle theta about the bone's centre to skin point at theta about the limb axis):
    /// (thinnest, thickest), m, over the sample grid. None without a bone.
    pub fn wall_range_m(&self) -> Option<(f64, f64)> {
        self.walls_m().map(|(thin, thick, _)| (thin, thick))
    }

    /// [`LimbGeometry::wall_range_m`] with the height of the thinnest wall: (thinnest,
    /// thickest, z of the thinnest), m.
    fn walls_m(&self) -> Option<(f64, f64, f64)> {
        self.bone.as_ref()?;
        let (mut lo, mut hi, mut z_lo) = (f64::INFINITY, 0.0f64, 0.0);
        for (theta, z) in self.sample_grid() {
            let b = self.bone_at(z).expect("a bone");
            let (c, s) = (theta.cos(), theta.sin());
            let r = self.skin_radius(theta, z);
            // Skin point relative to the bone centre, projected on the bone's radial direction.
            let along = (r * c - b.offset_m[0]) * c + (r * s - b.offset_m[1]) * s;
            if along - b.radius_m < lo {
                (lo, z_lo) = (along - b.radius_m, z);
            }
            let d = (r * c - b.offset_m[0] - b.radius_m * c)
                .hypot(r * s - b.offset_m[1] - b.radius_m * s);
            hi = hi.max(d);
        }
        Some((lo, hi, z_lo))
    }

    /// Skin area of the band z in [z0, z1] (within the sector, if given), m^2, integrated on
    /// the curved surface: dA = sqrt(R^2 (1 + R_z^2) + R_theta^2) dtheta dz for the skin at
    /// distance R(theta, z) from the axis. Gauss-Legendre in z between kinks, composite
    /// Gauss-Legendre in theta; on cylinders and cones within 1e-11 of the closed form (the
    /// finite-difference slopes).
    pub fn skin_area_m2(&self, z0: f64, z1: f64, sector: Option<Sector>) -> f64 {
        const GX: [f64; 4] = [
            -0.861_136_311_594_052_6,
            -0.339_981_043_584_856_3,
            0.339_981_043_584_856_3,
            0.861_136_311_594_052_6,
        ];
        const GW: [f64; 4] = [
            0.347_854_845_137_453_9,
            0.652_145_154_862_546_1,
            0.652_145_154_862_546_1,
            0.347_854_845_137_453_9,
        ];
        let (t0, t1) = match sector {
            None => (0.0, 2.0 * PI),
            Some(s) => (
                s.center_rad - s.half_angle_rad,
                s.center_rad + s.half_angle_rad,
            ),
        };
        // Kinks within a nanometre of the band's edges are its edges (a band edge written as
        // 0.19999999 m must not leave an empty panel beside a knot at 0.2 m).
        let mut zs = vec![z0, z1];
        zs.extend(
            self.z_knots()
                .into_iter()
                .filter(|&z| z > z0 + 1e-9 && z < z1 - 1e-9),
        );
        zs.sort_by(f64::total_cmp);
        // Subdivide so that every panel is at most 5 mm tall.
        let mut edges = vec![zs[0]];
        for w in zs.windows(2) {
            let n = ((w[1] - w[0]) / 0.005).ceil().max(1.0) as usize;
            edges.extend((1..=n).map(|i| w[0] + (w[1] - w[0]) * i as f64 / n as f64));
        }
        let n_theta = ((t1 - t0) / (2.0 * PI) * 720.0).ceil().max(8.0) as usize;
        let mut area = 0.0;
        for w in edges.windows(2) {
            let (za, zb) = (w[0], w[1]);
            let hz = (zb - za) * 1e-6;
            for (gz, wz) in GX.iter().zip(GW) {
                let z = 0.5 * (za + zb) + 0.5 * (zb - za) * gz;
                for k in 0..n_theta {
                    let (ta, tb) = (
                        t0 + (t1 - t0) * k as f64 / n_theta as f64,
                        t0 + (t1 - t0) * (k + 1) as f64 / n_theta as f64,
                    );
                    for (gt, wt) in GX.iter().zip(GW) {
                        let t = 0.5 * (ta + tb) + 0.5 * (tb - ta) * gt;
                        let r = self.skin_radius(t, z);
                        let ht = 1e-6;
                        let r_t = (self.skin_radius(t + ht, z) - self.skin_radius(t - ht, z))
                            / (2.0 * ht);
                        let r_z = (self.skin_radius(t, (z + hz).min(zb))
                            - self.skin_radius(t, (z - hz).max(za)))
                            / ((z + hz).min(zb) - (z - hz).max(za));
                        let da = (r * r * (1.0 + r_z * r_z) + r_t * r_t).sqrt();
                        area += da * wz * 0.5 * (zb - za) * wt * 0.5 * (tb - ta);
                    }
                }
            }
        }
        area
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
        if !(self.radius_profile_m.iter().all(|p| p[1] > 0.0)) {
            return bad("every radius of the profile must be > 0 m".into());
        }
        self.section.validate()?;
        if !(self.min_radius() > 0.0) {
            return bad(format!("radius must be > 0 m, found {}", self.min_radius()));
        }
        if !self.bone_course.is_empty() {
            let Some(b) = &self.bone else {
                return bad("a bone course needs a bone (its first knot's section)".into());
            };
            validate_course("the bone", b, &self.bone_course)?;
        }
        if let Some(b) = &self.bone {
            if !(b.radius_m > 0.0) {
                return bad(format!("bone radius must be > 0 m, found {}", b.radius_m));
            }
            // The wall may be thin (a tibia a few mm under the shin) but not vanish: at least
            // 5 % of the local radius everywhere, measured along the mesher's radial lines.
            let (thin, _, z) = self.walls_m().expect("bone");
            // A bone with a course is named by its section where the wall is thinnest.
            let (b, at) = match self.bone_course.is_empty() {
                true => (*b, String::new()),
                false => (
                    self.bone_at(z).expect("a bone"),
                    format!(" at z = {:.1} mm", z * 1e3),
                ),
            };
            let off = b.offset_m[0].hypot(b.offset_m[1]);
            let need = 0.05 * self.min_radius();
            if thin < need {
                return bad(format!(
                    "the bone (radius {:.1} mm, offset {:.1} mm{at}) comes closer than 5 % of the radius ({:.1} mm) to the skin: the thinnest wall is {:.1} mm",
                    b.radius_m * 1e3,
                    off * 1e3,
                    need * 1e3,
                    thin * 1e3
                ));
            }
        }
        self.validate_skin_layers()?;
        self.validate_rods()
    }

    /// Each rod of positive radius, clear of the bone and the other rods, and inside the
    /// tissue below the skin layers at every height, by at least 5 % of the limb's radius (as
    /// the bone's wall).
    fn validate_rods(&self) -> Result<(), MeshError> {
        let bad = |s: String| Err(MeshError::Geometry(s));
        let margin = 0.05 * self.min_radius();
        let depth: f64 = self.skin_layers_m.iter().sum();
        if self.rod_courses.len() > self.rods.len() {
            return bad(format!(
                "{} rod courses for {} rods",
                self.rod_courses.len(),
                self.rods.len()
            ));
        }
        for (j, course) in self.rod_courses.iter().enumerate() {
            validate_course(&format!("rod {}", j + 1), &self.rods[j], course)?;
        }
        // Straight rods beside a straight bone are checked at one height; where the bone or any
        // rod has a course, every rod at every sampled one (a straight rod can meet a bone that
        // grows towards it).
        let heights = match self.is_straight() {
            true => vec![0.0],
            false => self.sample_heights(),
        };
        for j in 0..self.rods.len() {
            for &z in &heights {
                self.rod_clear_at(j, z, margin)?;
            }
            if let Some((theta, z)) = self.rod_reaches_skin(j, depth + margin) {
                let rod = self.rod_section(j, z);
                return bad(format!(
                    "rod {} (radius {:.1} mm at ({:.1}, {:.1}) mm) comes closer than {:.1} mm to the skin (or the layers under it) at z = {:.1} mm, {:.0} deg: at least 5 % of the radius of tissue must cover it",
                    j + 1,
                    rod.radius_m * 1e3,
                    rod.offset_m[0] * 1e3,
                    rod.offset_m[1] * 1e3,
                    margin * 1e3,
                    z * 1e3,
                    theta.to_degrees()
                ));
            }
        }
        Ok(())
    }

    /// Rod `j` at height `z`: of positive radius, and at least `margin` clear of the bone and
    /// of the rods before it.
    fn rod_clear_at(&self, j: usize, z: f64, margin: f64) -> Result<(), MeshError> {
        let bad = |s: String| Err(MeshError::Geometry(s));
        let rod = self.rod_section(j, z);
        let [cx, cy] = rod.offset_m;
        let named = format!(
            "rod {} (radius {:.1} mm at ({:.1}, {:.1}) mm{})",
            j + 1,
            rod.radius_m * 1e3,
            cx * 1e3,
            cy * 1e3,
            match self.is_straight() {
                true => String::new(),
                false => format!(" at z = {:.1} mm", z * 1e3),
            }
        );
        if !(rod.radius_m > 0.0 && cx.is_finite() && cy.is_finite()) {
            return bad(format!("{named}: its radius must be > 0 m"));
        }
        let clear = |other: &Bone| {
            (cx - other.offset_m[0]).hypot(cy - other.offset_m[1]) - rod.radius_m - other.radius_m
        };
        if let Some(b) = self.bone_at(z)
            && clear(&b) < margin
        {
            return bad(format!(
                "{named} comes within {:.1} mm of the bone: leave at least {:.1} mm of tissue between them",
                clear(&b).max(0.0) * 1e3,
                margin * 1e3
            ));
        }
        if let Some(k) = (0..j).find(|&k| clear(&self.rod_section(k, z)) < margin) {
            return bad(format!(
                "{named} comes within {:.1} mm of rod {}: leave at least {:.1} mm of tissue between them",
                clear(&self.rod_section(k, z)).max(0.0) * 1e3,
                k + 1,
                margin * 1e3
            ));
        }
        Ok(())
    }

    /// The first (angle, height) where a point of rod `j`'s circle lies less than `cover_m`
    /// under the skin, along the axis' radial line through it: every 5 degrees of the rod's
    /// circle at [`LimbGeometry::sample_heights`].
    fn rod_reaches_skin(&self, j: usize, cover_m: f64) -> Option<(f64, f64)> {
        for z in self.sample_heights() {
            let rod = self.rod_section(j, z);
            for k in 0..72 {
                let phi = (k as f64 * 5.0).to_radians();
                let x = rod.offset_m[0] + rod.radius_m * phi.cos();
                let y = rod.offset_m[1] + rod.radius_m * phi.sin();
                let theta = y.atan2(x);
                if x.hypot(y) > self.skin_radius(theta, z) - cover_m {
                    return Some((theta, z));
                }
            }
        }
        None
    }

    /// The rod (0-based) whose section at height `z` holds `(x, y)`, if any.
    pub fn rod_at(&self, x: f64, y: f64, z: f64) -> Option<usize> {
        (0..self.rods.len()).find(|&j| {
            let r = self.rod_section(j, z);
            (x - r.offset_m[0]).hypot(y - r.offset_m[1]) < r.radius_m
        })
    }

    /// Each skin layer thicker than 0, and all together leaving at least a tenth of the
    /// thinnest wall (bone to skin, or axis to skin) to the tissue below them.
    fn validate_skin_layers(&self) -> Result<(), MeshError> {
        if let Some(d) = self.skin_layers_m.iter().find(|d| !(**d > 0.0)) {
            return Err(MeshError::Geometry(format!(
                "a skin layer must be thicker than 0 m, found {d}"
            )));
        }
        let depth: f64 = self.skin_layers_m.iter().sum();
        let thin = self.wall_range_m().map_or(self.min_radius(), |w| w.0);
        if depth > 0.9 * thin {
            return Err(MeshError::Geometry(format!(
                "the skin layers reach {:.1} mm under the skin, leaving less than a tenth of the \
                 thinnest wall ({:.1} mm) to the tissue below them",
                depth * 1e3,
                thin * 1e3
            )));
        }
        Ok(())
    }

    /// The radial lines' longest length (bone to skin, or axis to skin), m: where the
    /// mesher's radial parameter is the true fraction of the way.
    pub(crate) fn longest_radial_line_m(&self) -> f64 {
        self.wall_range_m().map_or(self.max_radius(), |w| w.1)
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

/// A course's knots: z increasing, each section of positive radius and finite offset; and a
/// straight section (`straight`, what the code without z reads) equal to its first knot's.
fn validate_course(what: &str, straight: &Bone, course: &[(f64, Bone)]) -> Result<(), MeshError> {
    let bad = |s: String| Err(MeshError::Geometry(s));
    for (k, (z, b)) in course.iter().enumerate() {
        if !(z.is_finite() && b.radius_m > 0.0 && b.offset_m.iter().all(|o| o.is_finite())) {
            return bad(format!(
                "{what}'s course, knot {}: its radius must be > 0 m and its height and offset finite",
                k + 1
            ));
        }
    }
    for (k, w) in course.windows(2).enumerate() {
        if !(w[1].0 > w[0].0) {
            return bad(format!(
                "{what}'s course: the heights must increase, knot {} at z = {:.1} mm after {:.1} mm",
                k + 2,
                w[1].0 * 1e3,
                w[0].0 * 1e3
            ));
        }
    }
    if course.first().is_some_and(|k| k.1 != *straight) {
        return bad(format!(
            "{what}'s section must be its course's first knot's"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rod must keep 5 % of the radius (here 2.5 mm) of tissue from the bone, the other
    /// rods and the skin (below its layers): each limit by hand, just inside and just beyond,
    /// on the cylinder of radius 50 mm with the bone of radius 10 mm at (0, 10) mm.
    #[test]
    fn a_rod_keeps_clear_of_the_bone_the_other_rods_and_the_skin() {
        let bone = Bone {
            radius_m: 0.01,
            offset_m: [0.0, 0.01],
        };
        let rod = |r: f64, x: f64, y: f64| Bone {
            radius_m: r,
            offset_m: [x, y],
        };
        let limb = |rods: Vec<Bone>, layers: Vec<f64>| LimbGeometry {
            rods,
            skin_layers_m: layers,
            ..LimbGeometry::cylinder(0.05, 0.2, Some(bone))
        };
        let fails = |g: LimbGeometry, what: &str| {
            let e = g.validate().expect_err(what).to_string();
            assert!(e.contains(what), "{e}");
        };
        // Bone clearance: centres 20 mm apart, radii 10 + 5 mm leave 5 mm; 17 mm leave 2 mm.
        assert!(
            limb(vec![rod(0.005, 0.0, -0.01)], vec![])
                .validate()
                .is_ok()
        );
        fails(limb(vec![rod(0.005, 0.0, -0.007)], vec![]), "of the bone");
        // The skin: the rod's edge at 47 mm leaves 3 mm; at 48 mm, 2 mm; with a 1 mm layer
        // the 47 mm edge leaves 2 mm under the layer.
        assert!(
            limb(vec![rod(0.005, 0.042, 0.0)], vec![])
                .validate()
                .is_ok()
        );
        fails(limb(vec![rod(0.005, 0.043, 0.0)], vec![]), "to the skin");
        fails(
            limb(vec![rod(0.005, 0.042, 0.0)], vec![0.001]),
            "to the skin",
        );
        // Another rod: centres 14 mm apart, radii 5 + 5 mm leave 4 mm; 12 mm leave 2 mm.
        let pair = |gap: f64| vec![rod(0.005, 0.03, -0.01), rod(0.005, 0.03 - gap, -0.01)];
        assert!(limb(pair(0.014), vec![]).validate().is_ok());
        fails(limb(pair(0.012), vec![]), "of rod 1");
        fails(
            limb(vec![rod(0.0, 0.03, 0.0)], vec![]),
            "radius must be > 0",
        );
        // A rod is not soft tissue: its centre and a point 4.9 mm from it are outside it.
        let g = limb(vec![rod(0.005, 0.03, -0.01)], vec![]);
        assert!(!g.contains_m([0.03, -0.01, 0.1]) && !g.contains_m([0.0349, -0.01, 0.1]));
        assert!(g.contains_m([0.0351, -0.01, 0.1]));
        assert_eq!(g.rod_at(0.03, -0.0149, 0.1), Some(0));
    }

    /// Courses: each limit by hand at one height of the course, just inside and just beyond,
    /// as for a straight bone and rod (5 % of the 50 mm radius, 2.5 mm, of tissue between).
    #[test]
    fn a_course_keeps_clear_at_every_height_and_its_knots_in_order() {
        let section = |r: f64, x: f64, y: f64| Bone {
            radius_m: r,
            offset_m: [x, y],
        };
        let bone = section(0.01, 0.0, 0.0);
        let fails = |g: &LimbGeometry, what: &str| {
            let e = g.validate().expect_err(what).to_string();
            assert!(e.contains(what), "{e}");
        };
        // The bone grows from 10 to 40 mm of radius at the top: a 10 mm wall there is fine,
        // 47 mm leaves 3 mm, and 48 mm leaves 2 mm, under the 2.5 mm the mesher needs.
        let growing = |top_r: f64| LimbGeometry {
            bone_course: vec![(0.0, bone), (0.2, section(top_r, 0.0, 0.0))],
            ..LimbGeometry::cylinder(0.05, 0.2, Some(bone))
        };
        assert!(growing(0.04).validate().is_ok());
        assert!(growing(0.047).validate().is_ok());
        fails(
            &growing(0.048),
            "(radius 48.0 mm, offset 0.0 mm at z = 200.0 mm) comes closer",
        );
        assert_eq!(growing(0.04).bone_at(0.1).unwrap().radius_m, 0.025);
        // A point in the tissue at the bottom is in the bone at the top.
        assert!(growing(0.04).contains_m([0.02, 0.0, 0.01]));
        assert!(!growing(0.04).contains_m([0.02, 0.0, 0.19]));
        // A rod slanting towards the bone: at the top its centre 18 mm from the bone's leaves
        // 3 mm; 17 mm leaves 2 mm, refused by the height where the gap closes.
        let slanting = |top_x: f64| LimbGeometry {
            rods: vec![section(0.005, 0.035, 0.0)],
            rod_courses: vec![vec![
                (0.0, section(0.005, 0.035, 0.0)),
                (0.2, section(0.005, top_x, 0.0)),
            ]],
            ..LimbGeometry::cylinder(0.05, 0.2, Some(bone))
        };
        assert!(slanting(0.018).validate().is_ok());
        // (The first sampled height past the limit names it.)
        fails(
            &slanting(0.017),
            "at z = 196.9 mm) comes within 2.3 mm of the bone",
        );
        assert_eq!(slanting(0.018).rod_at(0.02, 0.0, 0.19), Some(0));
        // A straight rod beside a bone that grows towards it: centres 35 mm apart, radii 5 mm
        // and 27 mm at the top leave 3 mm; 28 mm, 2 mm, refused where the gap closes.
        let beside = |top_r: f64| LimbGeometry {
            rods: vec![section(0.005, 0.035, 0.0)],
            ..growing(top_r)
        };
        assert!(beside(0.027).validate().is_ok());
        fails(
            &beside(0.028),
            "mm at z = 196.9 mm) comes within 2.3 mm of the bone",
        );
        assert_eq!(slanting(0.018).rod_at(0.02, 0.0, 0.01), None);
        // The knots: in order, of positive radius, the first the straight section, and a
        // course only on a bone.
        let mut g = growing(0.04);
        g.bone_course.swap(0, 1);
        g.bone = Some(g.bone_course[0].1);
        fails(&g, "the heights must increase");
        let mut g = growing(0.04);
        g.bone = Some(section(0.02, 0.0, 0.0));
        fails(&g, "must be its course's first knot's");
        let mut g = growing(0.04);
        g.bone = None;
        fails(&g, "a bone course needs a bone");
        let mut g = slanting(0.018);
        g.rod_courses[0][1].1.radius_m = 0.0;
        fails(&g, "rod 1's course, knot 2: its radius must be > 0 m");
    }

    /// A point is in the soft tissue between the ends, inside the skin of the section
    /// (here an ellipse of semi-axes 50 and 25 mm) and outside the bone (radius 10 mm at
    /// (0, 10) mm), and nowhere else: each case by hand.
    #[test]
    fn a_point_is_in_the_tissue_between_skin_bone_and_ends() {
        let bone = Bone {
            radius_m: 0.01,
            offset_m: [0.0, 0.01],
        };
        let g = LimbGeometry {
            section: CrossSection {
                aspect: 0.5,
                ..CrossSection::circle()
            },
            ..LimbGeometry::cylinder(0.05, 0.2, Some(bone))
        };
        for (p, inside) in [
            ([0.03, 0.0, 0.1], true),
            ([-0.045, 0.0, 0.1], true),
            ([0.0, -0.02, 0.1], true),
            // In the bone: 5 mm from its centre.
            ([0.0, 0.015, 0.1], false),
            // Beyond the skin: y semi-axis 25 mm; x semi-axis 50 mm.
            ([0.0, -0.026, 0.1], false),
            ([0.051, 0.0, 0.1], false),
            // Beyond the ends.
            ([0.03, 0.0, -1e-4], false),
            ([0.03, 0.0, 0.2001], false),
        ] {
            assert_eq!(g.contains_m(p), inside, "{p:?}");
        }
    }

    #[test]
    fn skin_area_is_the_cone_area_on_a_taper_and_ramanujans_perimeter_on_an_ellipse() {
        // A taper with a knot inside the band: two frusta, lateral area pi (ra + rb) s each.
        let g = LimbGeometry::tapered(vec![[0.0, 0.04], [0.1, 0.055], [0.2, 0.045]], 0.2, None);
        let frustum = |za: f64, zb: f64| {
            let (ra, rb) = (g.radius_at(za), g.radius_at(zb));
            PI * (ra + rb) * ((zb - za).powi(2) + (rb - ra).powi(2)).sqrt()
        };
        let exact = frustum(0.03, 0.1) + frustum(0.1, 0.17);
        let a = g.skin_area_m2(0.03, 0.17, None);
        assert!((a / exact - 1.0).abs() < 1e-10, "{a} vs {exact}");
        // A sector of half-angle alpha takes alpha / pi of it.
        let s = Sector {
            center_rad: 2.0,
            half_angle_rad: 0.6,
        };
        let a = g.skin_area_m2(0.03, 0.17, Some(s));
        assert!((a / (exact * 0.6 / PI) - 1.0).abs() < 1e-10, "{a}");
        // An elliptical cylinder: perimeter (Ramanujan's second formula, 1e-9 here) times length.
        let e = LimbGeometry {
            section: CrossSection {
                aspect: 0.7,
                ..CrossSection::circle()
            },
            ..LimbGeometry::cylinder(0.05, 0.1, None)
        };
        let (p, q): (f64, f64) = (0.05, 0.035);
        let h = ((p - q) / (p + q)).powi(2);
        let perimeter = PI * (p + q) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()));
        let a = e.skin_area_m2(0.0, 0.1, None);
        assert!(
            (a / (perimeter * 0.1) - 1.0).abs() < 1e-8,
            "{a} vs {}",
            perimeter * 0.1
        );
    }
}
