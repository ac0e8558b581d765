//! The study file as written (TOML), before resolution to SI and validation.
//!
//! Every table rejects unknown keys. Values keep their spans so that validation errors point at
//! the line and column of the offending value. Per-bladder values are one value for all bladders
//! or a list with one value per bladder.

use crate::units::*;
use serde::Deserialize;
use serde::de::value::{F64Deserializer, I64Deserializer, StrDeserializer, U64Deserializer};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use std::fmt;
use std::marker::PhantomData;
use toml::Spanned;

/// One value for every bladder, or one per bladder.
#[derive(Debug, Clone, PartialEq)]
pub enum PerBladder<T> {
    /// The same value for all bladders.
    All(T),
    /// A value for each bladder, in order 1..n.
    Each(Vec<T>),
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for PerBladder<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = PerBladder<T>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(
                    f,
                    "one value for all bladders, or a list with one value per bladder"
                )
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
                T::deserialize(F64Deserializer::<E>::new(v)).map(PerBladder::All)
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
                T::deserialize(I64Deserializer::<E>::new(v)).map(PerBladder::All)
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
                T::deserialize(U64Deserializer::<E>::new(v)).map(PerBladder::All)
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
                T::deserialize(StrDeserializer::<E>::new(v)).map(PerBladder::All)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some(v) = seq.next_element::<T>()? {
                    out.push(v);
                }
                Ok(PerBladder::Each(out))
            }
        }
        d.deserialize_any(V(PhantomData))
    }
}

/// A located value.
pub type Sp<T> = Spanned<T>;
/// A located per-bladder quantity.
pub type PerQ<D> = Sp<PerBladder<Quantity<D>>>;
/// A located scalar quantity.
pub type SpQ<D> = Sp<Quantity<D>>;

/// The whole study file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// `[study]`: name and kind.
    pub study: StudySection,
    /// `[air]`: gas and ambient (all optional).
    #[serde(default)]
    pub air: AirSection,
    /// `[limb]`: limb geometry.
    pub limb: LimbSection,
    /// `[bladders]`: the sleeve's bladders.
    pub bladders: BladdersSection,
    /// `[tissue]`: the tissue model.
    pub tissue: TissueSection,
    /// `[orifice]`: the valve orifice (exhaust, and supply in supply mode).
    pub orifice: OrificeSection,
    /// `[schedule]`: phases and inflation.
    pub schedule: ScheduleSection,
    /// `[solver]`: tolerances and output sampling (all optional).
    #[serde(default)]
    pub solver: SolverSection,
    /// `[output]`: what is written besides the tables (all optional).
    #[serde(default)]
    pub output: OutputSection,
    /// `[veins]`: blood flow in collapsible veins squeezed by the tissue (optional).
    pub veins: Option<VeinsSection>,
}

/// The limb's posture, as the angle of its axis (distal to proximal) above the horizontal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Posture {
    /// Lying: 0 deg.
    Supine,
    /// Sitting, the lower leg hanging: 90 deg (the column above the knee is the outlet's
    /// pressure).
    Seated,
    /// Standing: 90 deg.
    Standing,
}

/// `[veins]`: blood flow in collapsible veins (docs/model.md section 9).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VeinsSection {
    /// A file whose `[veins]` table is this one (relative to the study file's folder): a
    /// network several studies share. The study's `[veins]` then holds nothing else.
    pub file: Option<Sp<String>>,
    /// Blood density (default 1050 kg/m^3).
    pub blood_density: Option<SpQ<Density>>,
    /// Blood's dynamic viscosity (default 3.5 mPa s).
    pub blood_viscosity: Option<SpQ<Viscosity>>,
    /// `supine` (default), `seated` or `standing`.
    pub posture: Option<Sp<Posture>>,
    /// The limb axis' angle above the horizontal, instead of `posture`.
    pub limb_angle: Option<SpQ<Angle>>,
    /// Cells (stations) per line (default 100).
    pub stations: Option<Sp<i64>>,
    /// Interval of `veins_flow.csv`'s rows (default 0.1 s).
    pub output_interval: Option<SpQ<Time>>,
    /// A network's longest time step over samples whose tissue pressures hold still (to 1 Pa;
    /// default 0.1 s). Where they change, it steps at every output sample of `[solver]`.
    pub max_step: Option<SpQ<Time>>,
    /// The line whose proximal end the clinical figures' velocities are read at (the
    /// popliteal or femoral vein a Doppler probe sees; default: the first line whose proximal
    /// end is free).
    pub measured_line: Option<Sp<String>>,
    /// `[[veins.lines]]`: the veins.
    #[serde(default)]
    pub lines: Vec<VeinLineInput>,
    /// `[[veins.junctions]]`: points where line ends meet and hold no blood.
    #[serde(default)]
    pub junctions: Vec<VeinJunctionInput>,
    /// `[[veins.sinuses]]`: compliant compartments of blood (the calf muscles' venous sinuses).
    #[serde(default)]
    pub sinuses: Vec<VeinSinusInput>,
}

/// `[[veins.junctions]]`: where line ends meet (mass conserved, static pressure continuous).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VeinJunctionInput {
    /// Name, which lines' `from` and `to` give.
    pub name: Sp<String>,
}

/// `[[veins.sinuses]]`: a compliant compartment whose volume sets its transmural pressure,
/// p - p_ext = K [(V/V0)^n1 - (V/V0)^(-n2)], the external pressure the tissue's at its centre
/// or the contact pressure of the bladder that presses it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VeinSinusInput {
    /// Name, which lines' `from` and `to` give.
    pub name: Sp<String>,
    /// Its centre (x, y, z) in the limb frame, where the tissue's pressure is read (give this,
    /// `bladder` or `outside_tissue`).
    pub point: Option<Sp<Vec<Quantity<Length>>>>,
    /// The bladder, numbered from 1, whose contact pressure is its external pressure, instead
    /// of the tissue's at a `point`: a sinus under a bladder beyond the modelled limb (the
    /// plantar veins under a foot pump's pad).
    pub bladder: Option<Sp<i64>>,
    /// The sinus lies beyond the modelled tissue (the calf's sinuses above a foot model): no
    /// external pressure, and not in the limb's venous volume (default false).
    pub outside_tissue: Option<Sp<bool>>,
    /// V0: its volume at zero transmural pressure.
    pub volume: SpQ<Volume>,
    /// K: the pressure scale of its law.
    pub wall_stiffness: SpQ<Pressure>,
    /// The law's distension exponent n1 (default 10).
    pub distension_exponent: Option<SpQ<Dimensionless>>,
    /// The law's collapse exponent n2 (default 1.5).
    pub collapse_exponent: Option<SpQ<Dimensionless>>,
    /// The resistance between the sinus and each line leaving it: the small veins it empties
    /// through (default 0).
    pub outlet_resistance: Option<SpQ<HydraulicResistance>>,
}

/// `[[veins.lines]]`: one vein as a line through the limb.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VeinLineInput {
    /// Name, used in output rows.
    pub name: Sp<String>,
    /// The junction or sinus its distal end draws blood from (the inlet keys then do not apply).
    pub from: Option<Sp<String>>,
    /// The junction or sinus its proximal end drains into (the outlet keys then do not apply).
    pub to: Option<Sp<String>>,
    /// The line lies beyond the modelled tissue (the thigh veins above a calf model): no
    /// external pressure, its points not checked against the tissue (default false).
    pub outside_tissue: Option<Sp<bool>>,
    /// Points (x, y, z) in the limb frame, from distal to proximal (z increasing).
    pub points: Sp<Vec<Vec<Quantity<Length>>>>,
    /// Rest radius (zero transmural pressure).
    pub radius: SpQ<Length>,
    /// The tube law's K_p, or `wall_modulus` and `wall_thickness` for it.
    pub wall_stiffness: Option<SpQ<Pressure>>,
    /// The wall's Young's modulus (with `wall_thickness`: K_p = E h^3 / (12 (1 - nu^2) R^3), nu
    /// 0.5).
    pub wall_modulus: Option<SpQ<Pressure>>,
    /// The wall's thickness.
    pub wall_thickness: Option<SpQ<Length>>,
    /// The tube law's distension exponent n1 (default 10).
    pub distension_exponent: Option<SpQ<Dimensionless>>,
    /// The tube law's collapse exponent n2 (default 1.5).
    pub collapse_exponent: Option<SpQ<Dimensionless>>,
    /// Valve positions, as arc lengths from the distal end.
    pub valves: Option<Sp<Vec<Quantity<Length>>>>,
    /// An open valve's resistance.
    pub valve_resistance: Option<SpQ<HydraulicResistance>>,
    /// A closed valve's leak.
    pub valve_leak: Option<SpQ<HydraulicConductance>>,
    /// The venules' pressure behind the distal end.
    pub inlet_pressure: Option<SpQ<Pressure>>,
    /// The venules' resistance.
    pub inlet_resistance: Option<SpQ<HydraulicResistance>>,
    /// The pressure beyond the proximal end (the popliteal or femoral vein).
    pub outlet_pressure: Option<SpQ<Pressure>>,
    /// The resistance beyond the proximal end.
    pub outlet_resistance: Option<SpQ<HydraulicResistance>>,
}

/// `[output]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// FE tissue: interval of the `.vtu` frames of the skin displacement (default 1 s; 0 for
    /// none).
    pub frame_interval: Option<SpQ<Time>>,
}

/// What a study does: `[study] kind`, read once for every kind of study file
/// ([`crate::study_kind`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StudyKind {
    /// Simulate the schedule once.
    #[default]
    Simulate,
    /// A batch of cases over a base study (the sweep crate).
    Sweep,
    /// Optimise a design over a base study (the optimize crate).
    Optimize,
    /// Fit parameters of a base study to a rig record (the optimize crate).
    Calibrate,
}

impl StudyKind {
    /// The kind as written in a study file.
    pub fn name(self) -> &'static str {
        match self {
            StudyKind::Simulate => "simulate",
            StudyKind::Sweep => "sweep",
            StudyKind::Optimize => "optimize",
            StudyKind::Calibrate => "calibrate",
        }
    }
}

/// `[study]` of every kind of study file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySection {
    /// Name; the default output folder is `out/<name>/`.
    pub name: Sp<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// What the study does (default `simulate`).
    #[serde(default)]
    pub kind: Option<Sp<StudyKind>>,
}

/// `[air]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirSection {
    /// Absolute ambient pressure (default 101325 Pa).
    pub atmospheric_pressure: Option<SpQ<Pressure>>,
    /// Specific gas constant (default 287.05 J/(kg K)).
    pub gas_constant: Option<SpQ<GasConstant>>,
    /// Supply and gas temperature (default 293.15 K).
    pub temperature: Option<SpQ<Temperature>>,
    /// Polytropic index, 1 to 1.4 (default 1, isothermal).
    pub polytropic_index: Option<SpQ<Dimensionless>>,
    /// ISO 6358 reference density rho0 (default 1.185 kg/m^3, ISO 8778 ANR).
    pub reference_density: Option<SpQ<Density>>,
}

/// `[limb]`: a parametric limb (`radius` or `radius_profile`, `length`, optional `[limb.section]`)
/// or a surface file (`surface`, `surface_unit`, optional `axis` and `axis_point`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimbSection {
    /// Limb radius (a cylinder); or give `radius_profile`.
    pub radius: Option<SpQ<Length>>,
    /// Limb length (parametric limbs; a surface has its own).
    pub length: Option<SpQ<Length>>,
    /// A taper: [z, r] pairs, z increasing from the distal end, linear in between.
    pub radius_profile: Option<Sp<Vec<Vec<Quantity<Length>>>>>,
    /// The cross-section's shape (default a circle of the profile's radius).
    pub section: Option<SectionTable>,
    /// A closed triangle surface (OBJ or STL), relative to the study file's folder.
    pub surface: Option<Sp<String>>,
    /// The length unit of the surface file's coordinates (`"mm"`, `"m"`, ...): required with
    /// `surface`, since OBJ and STL carry none.
    pub surface_unit: Option<Sp<String>>,
    /// The limb axis direction in the surface file's coordinates (default: the principal axis
    /// of the enclosed solid).
    pub axis: Option<Sp<Vec<f64>>>,
    /// A point of the axis in file coordinates (default: the enclosed solid's centroid).
    pub axis_point: Option<Sp<Vec<Quantity<Length>>>>,
}

/// Cross-section shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SectionShape {
    /// Round (the default).
    Circle,
    /// An ellipse: `aspect` = depth (y) / width (x).
    Ellipse,
    /// An ellipse with two muscle lobes (the calf).
    TwoLobe,
}

/// `[limb.section]`: rho(theta) of docs/model.md's limb (the skin radius relative to r(z), which is
/// the half-width along x).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SectionTable {
    /// `circle`, `ellipse` or `two_lobe`.
    pub shape: Sp<SectionShape>,
    /// Depth (y semi-axis) over width (x semi-axis) (ellipse: required; two_lobe: default 1).
    pub aspect: Option<SpQ<Dimensionless>>,
    /// Lobe height as a fraction of r (two_lobe: required).
    pub lobe_height: Option<SpQ<Dimensionless>>,
    /// Direction between the lobes (default -90 deg, the back of the leg).
    pub lobe_direction: Option<SpQ<Angle>>,
    /// Half the angle between the two lobes (default 25 deg).
    pub lobe_spread: Option<SpQ<Angle>>,
    /// Angular width of each lobe (default 25 deg).
    pub lobe_width: Option<SpQ<Angle>>,
}

/// `[bladders]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BladdersSection {
    /// Number of bladders (default 6).
    pub count: Option<Sp<i64>>,
    /// Band width along the limb (default: limb length / count).
    pub width: Option<PerQ<Length>>,
    /// Band centre along the limb axis, from the distal end (default: the bands side by side
    /// from the distal end up, their stack centred on the limb); bands may leave gaps (a
    /// thigh-length sleeve's knee) but must not overlap.
    pub center: Option<PerQ<Length>>,
    /// Footprint area (default: 2 pi radius width).
    pub area: Option<PerQ<Area>>,
    /// Initial (uninflated) thickness h0.
    pub initial_thickness: PerQ<Length>,
    /// Tubing and fitting volume (default 0).
    pub dead_volume: Option<PerQ<Volume>>,
    /// Bladder wall stiffness K_a per area.
    pub wall_stiffness: PerQ<StiffnessPerArea>,
    /// Shell stiffness K_sh per area.
    pub shell_stiffness: PerQ<StiffnessPerArea>,
    /// How the shell enters: `series` (default) or `laminated` (the paper's reading).
    pub shell_reading: Option<Sp<cuffsim_dynamics::ShellReading>>,
    /// Bladder wall damping C_a per area (default 0).
    pub wall_damping: Option<PerQ<DampingPerArea>>,
    /// Centre angle of an angular-sector footprint (FE tissue; default: full circumference).
    pub sector_center: Option<PerQ<Angle>>,
    /// Half-angle of an angular-sector footprint, in (0, 180) degrees.
    pub sector_half_angle: Option<PerQ<Angle>>,
}

/// The value of `tissue.model`: which tissue model the study chose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TissueKind {
    /// A spring (and dashpot) per bladder: docs/model.md section 4.
    Lumped,
    /// 3D finite elements (quadratic tetrahedra): docs/model.md section 5.
    Fe,
    /// Axisymmetric finite elements (quadratic triangles in r, z): circumferential bands only.
    Axisymmetric,
}

/// The value of `tissue.material`: the tissue's material law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum MaterialKind {
    /// Small-strain isotropic elasticity (docs/model.md section 5).
    #[default]
    Linear,
    /// FEBio's compressible neo-Hookean, `mu/2 (I1 - 3) - mu ln J + lambda/2 (ln J)^2`.
    NeoHookean,
    /// Mooney-Rivlin in the isochoric/volumetric split (Abaqus, CalculiX).
    MooneyRivlin,
    /// Ogden (1 to 3 terms) in the isochoric/volumetric split.
    Ogden,
}

/// A named mesh resolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeshPreset {
    /// Quick looks.
    Coarse,
    /// The default.
    Default,
    /// For convergence checks.
    Fine,
}

/// How an end face is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndSupport {
    /// Not held.
    Free,
    /// u_z = 0.
    Sliding,
    /// u = 0.
    Clamped,
}

/// A point where the tissue stress is reported (a vein).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VeinPoint {
    /// Name, used in output columns.
    pub name: Sp<String>,
    /// Position (x, y, z) in the limb frame (z along the axis from the distal end).
    pub position: Sp<Vec<Quantity<Length>>>,
}

/// The material constants a `[tissue]` table and a `[[tissue.regions]]` entry share, as the
/// resolvers read them ([`crate::tissue_material`]).
pub struct MaterialKeys<'a> {
    /// `youngs_modulus`.
    pub youngs_modulus: &'a Option<SpQ<Pressure>>,
    /// `poisson_ratio`.
    pub poisson_ratio: &'a Option<SpQ<Dimensionless>>,
    /// `shear_modulus`.
    pub shear_modulus: &'a Option<SpQ<Pressure>>,
    /// `lame_lambda`.
    pub lame_lambda: &'a Option<SpQ<Pressure>>,
    /// `c10`.
    pub c10: &'a Option<SpQ<Pressure>>,
    /// `c01`.
    pub c01: &'a Option<SpQ<Pressure>>,
    /// `c01_share`.
    pub c01_share: &'a Option<SpQ<Dimensionless>>,
    /// `bulk_modulus`.
    pub bulk_modulus: &'a Option<SpQ<Pressure>>,
    /// `ogden_mu`.
    pub ogden_mu: &'a Option<Sp<Vec<Quantity<Pressure>>>>,
    /// `ogden_alpha`.
    pub ogden_alpha: &'a Option<Sp<Vec<f64>>>,
}

/// A study table that takes the material constants: its own fields, then the constants,
/// declared once here for `[tissue]` and `[[tissue.regions]]`, and its `material_keys()`. (A
/// `#[serde(flatten)]` table would be the plain form, but serde cannot flatten into a struct
/// that denies unknown fields, and a flattened value loses its place in the file.)
macro_rules! material_table {
    ($(#[$meta:meta])* pub struct $name:ident { $($(#[$fmeta:meta])* pub $field:ident: $ty:ty,)* }) => {
        $(#[$meta])*
        pub struct $name {
            $($(#[$fmeta])* pub $field: $ty,)*
            /// Young's modulus E (FE; a region's default: the tissue's).
            pub youngs_modulus: Option<SpQ<Pressure>>,
            /// Poisson's ratio nu, in (-1, 0.5) (FE; a region's default: the tissue's).
            pub poisson_ratio: Option<SpQ<Dimensionless>>,
            /// neo_hookean: shear modulus mu.
            pub shear_modulus: Option<SpQ<Pressure>>,
            /// neo_hookean: Lame's first parameter lambda.
            pub lame_lambda: Option<SpQ<Pressure>>,
            /// mooney_rivlin: c10.
            pub c10: Option<SpQ<Pressure>>,
            /// mooney_rivlin: c01 (default 0: the split neo-Hooke).
            pub c01: Option<SpQ<Pressure>>,
            /// mooney_rivlin from `youngs_modulus`: the share of the shear modulus carried by c01, in
            /// [0, 1) (default 0).
            pub c01_share: Option<SpQ<Dimensionless>>,
            /// mooney_rivlin, ogden: the bulk modulus kappa of the volumetric term kappa/2 (J - 1)^2.
            pub bulk_modulus: Option<SpQ<Pressure>>,
            /// ogden: mu_p of each term (1 to 3).
            pub ogden_mu: Option<Sp<Vec<Quantity<Pressure>>>>,
            /// ogden: alpha_p of each term (default [2]: with `youngs_modulus`, one term).
            pub ogden_alpha: Option<Sp<Vec<f64>>>,
        }

        impl $name {
            /// Its material constants.
            pub fn material_keys(&self) -> MaterialKeys<'_> {
                MaterialKeys {
                    youngs_modulus: &self.youngs_modulus,
                    poisson_ratio: &self.poisson_ratio,
                    shear_modulus: &self.shear_modulus,
                    lame_lambda: &self.lame_lambda,
                    c10: &self.c10,
                    c01: &self.c01,
                    c01_share: &self.c01_share,
                    bulk_modulus: &self.bulk_modulus,
                    ogden_mu: &self.ogden_mu,
                    ogden_alpha: &self.ogden_alpha,
                }
            }
        }
    };
}

material_table! {
/// `[tissue]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TissueSection {
    /// Which model.
    pub model: Sp<TissueKind>,
    /// Large strain: the material law (`linear`, the default; `neo_hookean`, `mooney_rivlin`,
    /// `ogden`), given by its small-strain `youngs_modulus` and `poisson_ratio` or by its own
    /// constants below.
    pub material: Option<Sp<MaterialKind>>,
    /// Large strain, `cuffsim run`: the contact pressures the reduced model is trained and
    /// checked over, each footprint from 0 (default: 1.4 x the peak of a first cycle on the
    /// tangent compliance, widened if the cycle leaves it).
    pub load_range: Option<SpQ<Pressure>>,
    /// Lumped: tissue stiffness K_s per area, per bladder.
    pub stiffness: Option<PerQ<StiffnessPerArea>>,
    /// Lumped: tissue damping C_s per area (default 0).
    pub damping: Option<PerQ<DampingPerArea>>,
    /// FE: Kelvin-Voigt retardation time tau (default 0).
    pub retardation_time: Option<SpQ<Time>>,
    /// FE: mesh resolution (default `default`).
    pub mesh: Option<Sp<MeshPreset>>,
    /// FE: `auto` (default: mixed from nu = 0.4), `displacement` or `mixed`.
    pub formulation: Option<Sp<cuffsim_fem::Formulation>>,
    /// FE: the precision the stiffness matrix (and the large-strain tangent) is factorised in:
    /// `mixed` (default: an f32 factor, half the memory, each solve refined to the f64 answer;
    /// an f64 factor when the refinement stalls; `mesh.json` says which ran) or `double`.
    pub factor_precision: Option<Sp<cuffsim_fem::Precision>>,
    /// FE: element size, overriding the preset.
    pub element_size: Option<SpQ<Length>>,
    /// FE: radius of a rigid, fixed bone (default: no bone).
    pub bone_radius: Option<SpQ<Length>>,
    /// FE: offset (x, y) of the bone axis from the limb axis (default centred).
    pub bone_offset: Option<Sp<Vec<Quantity<Length>>>>,
    /// FE: a bone whose section changes along the limb, instead of `bone_radius` and
    /// `bone_offset`: rows (z, radius, x offset, y offset), z increasing; linear between the
    /// rows, constant beyond the first and the last (a tibia that becomes a femur at the knee).
    pub bone_course: Option<Sp<Vec<Vec<Quantity<Length>>>>>,
    /// FE: support of the end at z = 0 (default `sliding`).
    pub bottom_end: Option<Sp<EndSupport>>,
    /// FE: support of the end at z = L (default `sliding`).
    pub top_end: Option<Sp<EndSupport>>,
    /// FE: points where the stress is reported.
    #[serde(default)]
    pub veins: Vec<VeinPoint>,
    /// FE: a Gmsh mesh (MSH 4.1 ASCII, 10-node tetrahedra) instead of cuffsim's mesher,
    /// relative to the study file's folder.
    pub mesh_file: Option<Sp<String>>,
    /// FE: the length unit of the mesh file's coordinates (required with `mesh_file`).
    pub mesh_unit: Option<Sp<String>>,
    /// FE with `mesh_file`: materials of the mesh's named regions (physical volume groups);
    /// a region not listed takes `youngs_modulus` and `poisson_ratio`.
    #[serde(default)]
    pub regions: Vec<RegionMaterial>,
}
}

material_table! {
/// `[[tissue.regions]]`: one named tissue region's material.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionMaterial {
    /// The region's name: a physical volume group of the mesh file, or on cuffsim's own mesh a
    /// layer under the skin (with `thickness`) or a stiff rod (with `radius`).
    pub name: Sp<String>,
    /// cuffsim's own mesh (3D): the thickness of this layer under the skin, the entries listed
    /// from the skin inward (the skin, the fat); the tissue below the last is `[tissue]`'s.
    pub thickness: Option<SpQ<Length>>,
    /// cuffsim's own mesh (3D): the radius of a stiff rod parallel to the limb's axis through
    /// the soft tissue (a second bone, the fibula). The elements whose centroid lies inside it
    /// take this region's material, so its volume is its elements' (docs/guide/legs.md).
    pub radius: Option<SpQ<Length>>,
    /// A rod's offset (x, y) from the limb's axis (with `radius`; default centred).
    pub offset: Option<Sp<Vec<Quantity<Length>>>>,
    /// A rod whose section changes along the limb, instead of `radius` and `offset`: rows (z,
    /// radius, x offset, y offset), z increasing, as `[tissue] bone_course` (a fibula slanting
    /// from the ankle to below the knee).
    pub course: Option<Sp<Vec<Vec<Quantity<Length>>>>>,
}
}

/// `[orifice]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrificeSection {
    /// Bore diameter (for the geometry estimate of C).
    pub diameter: Option<SpQ<Length>>,
    /// Bore length (for the geometry estimate of C).
    pub length: Option<SpQ<Length>>,
    /// Sonic conductance C; overrides the geometry estimate.
    pub sonic_conductance: Option<SpQ<Conductance>>,
    /// Critical ratio b (default: the geometry estimate).
    pub critical_ratio: Option<SpQ<Dimensionless>>,
    /// Subsonic index m (default 0.5, the fixed exponent of ISO 6358:1989).
    pub subsonic_index: Option<SpQ<Dimensionless>>,
    /// Laminar ratio r_lam (default 0.999).
    pub laminar_ratio: Option<SpQ<Dimensionless>>,
    /// Discharge coefficient of the geometry estimate (default 0.82).
    pub discharge_coefficient: Option<SpQ<Dimensionless>>,
    /// Friction factor of the geometry estimate (default 0.032).
    pub friction_factor: Option<SpQ<Dimensionless>>,
}

/// How bladders are inflated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InflationKind {
    /// Constant mass flow (the paper).
    #[default]
    Pump,
    /// A pressure supply through the orifice.
    Supply,
}

/// `[schedule]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleSection {
    /// Inflation duration (default 20 s, the paper's cycle).
    pub inflate: Option<PerQ<Time>>,
    /// Hold duration (default 10 s).
    pub hold: Option<PerQ<Time>>,
    /// Deflation duration (default 8 s).
    pub deflate: Option<PerQ<Time>>,
    /// Number of cycles (default 1).
    pub cycles: Option<Sp<i64>>,
    /// Start delay per bladder (default 0).
    pub delay: Option<PerQ<Time>>,
    /// Time between successive bladders' onsets, distal (bladder 1) first: bladder k starts
    /// (k - 1) x this later. Instead of `delay`.
    pub onset_interval: Option<SpQ<Time>>,
    /// When the bladders vent: `own` (default; each after its own inflate and hold) or
    /// `together` (every bladder vents when the last one's hold ends: a later bladder's hold
    /// is shortened and its deflation lengthened by its delay, so every period is the same).
    pub release: Option<Sp<Release>>,
    /// Start each compression when the veins have refilled, as a sensor reads it: `velocity`
    /// (the measured vein's velocity back within 10 % of rest), `volume` (the calf veins'
    /// volume) or `pressure` (a sealed bladder's pressure, as a device senses the limb
    /// swelling under its cuff); `deflate` is then the longest rest, the probe cycle's (needs
    /// `[veins]`).
    pub refill_timed: Option<Sp<RefillSensor>>,
    /// The bladder whose pressure senses the refill, numbered from 1 (`refill_timed =
    /// "pressure"`; default: the one whose footprint lies over the most vein volume).
    pub sensing_bladder: Option<Sp<i64>>,
    /// `pump` (default) or `supply`.
    pub inflation: Option<Sp<InflationKind>>,
    /// Pump mass flow Q per bladder (pump mode).
    pub mass_flow: Option<Sp<PerBladder<Flow>>>,
    /// Supply gauge pressure (supply mode).
    pub supply_pressure: Option<PerQ<Pressure>>,
    /// Pressure control: inflation stops at this gauge pressure.
    pub set_pressure: Option<PerQ<Pressure>>,
    /// Relief valve cracking gauge pressure.
    pub relief_pressure: Option<PerQ<Pressure>>,
    /// Relief valve slope (default: 1 % overshoot at the full inflation flow).
    pub relief_conductance: Option<PerQ<FlowPerPressure>>,
    /// Sonic conductance of a leak to atmosphere while valves are closed (default none).
    pub leak_conductance: Option<PerQ<Conductance>>,
}

/// What a refill-timed schedule's sensor reads ([`ScheduleSection::refill_timed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RefillSensor {
    /// The measured vein's velocity back within 10 % of rest (an ideal Doppler sensor;
    /// `venous_clinical.refill_time_s`).
    Velocity,
    /// The calf veins' volume back within 10 % of rest (an ideal plethysmograph;
    /// `venous_clinical.volume_refill_time_s`).
    Volume,
    /// The pressure of a bladder sealed after it vents, its rise within 10 % of its plateau
    /// as the veins under it refill (the device's own sensor; summary.json's
    /// `refill_timed.sensing`).
    Pressure,
}

/// When a sequence's bladders vent ([`ScheduleSection::release`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Release {
    /// Each bladder after its own inflate and hold.
    #[default]
    Own,
    /// All at once, when the last bladder's hold ends (a sequential controller's usual cycle).
    Together,
}

/// `[solver]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSection {
    /// Relative tolerance (default 1e-8).
    pub rtol: Option<SpQ<Dimensionless>>,
    /// Output sample spacing (default 10 ms).
    pub output_interval: Option<SpQ<Time>>,
    /// Largest step (default unlimited).
    pub max_step: Option<SpQ<Time>>,
    /// End time (default: end of the last cycle).
    pub end_time: Option<SpQ<Time>>,
    /// Largest number of integration steps over the run (default 1e7).
    pub max_steps: Option<Sp<i64>>,
    /// `reduced` (default: the compliance matrix and the shared integrator) or `direct` (the
    /// whole FE field stepped with the gas, the cross-check and speed baseline).
    pub stepper: Option<Sp<Stepper>>,
}

/// How an FE study is stepped in time (docs/model.md section 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stepper {
    /// Reduce the tissue to its compliance matrix once, then integrate 2 states per bladder.
    #[default]
    Reduced,
    /// Step the full displacement field and the gas together: implicit SDIRK, Newton, PCG.
    Direct,
}
