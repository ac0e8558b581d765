//! From a study file as written to a validated, fully resolved study in SI.

use crate::error::{InputError, Source};
use crate::schema::*;
use crate::units::{Dimension, Quantity};
use cuffsim_dynamics::{Bladder, Network, ShellReading, Solver, Tissue};
use cuffsim_fem::{EndCondition, Material, Supports};
use cuffsim_mesh::{Bone, Footprint, LimbGeometry, Preset, Sector};
use cuffsim_pneumatics::orifice::{GeometryEstimate, GeometryModel};
use cuffsim_pneumatics::{Air, IsoReference, Orifice, sonic_conductance_from_geometry};
use serde::Serialize;
use std::ops::Range;
use std::path::Path;

/// The inputs of one bladder as given (SI), before they are combined into the network.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BladderInput {
    /// Bladder number, 1-based (distal first).
    pub bladder: usize,
    /// Band width, m.
    pub width_m: f64,
    /// Band centre along the limb axis, m (bands are laid side by side, centred on the limb).
    pub z_center_m: f64,
    /// Footprint area, m^2.
    pub area_m2: f64,
    /// Initial thickness h0, m.
    pub initial_thickness_m: f64,
    /// Dead volume, m^3.
    pub dead_volume_m3: f64,
    /// Bladder wall stiffness K_a, Pa/m.
    pub wall_stiffness_pa_m: f64,
    /// Shell stiffness K_sh, Pa/m.
    pub shell_stiffness_pa_m: f64,
    /// Wall damping C_a, Pa s/m.
    pub wall_damping_pa_s_m: f64,
    /// Tissue stiffness K_s, Pa/m (lumped tissue).
    pub tissue_stiffness_pa_m: Option<f64>,
    /// Tissue damping C_s, Pa s/m (lumped tissue).
    pub tissue_damping_pa_s_m: Option<f64>,
    /// Angular sector of the footprint: centre and half-angle, rad (None: all round).
    pub sector_rad: Option<[f64; 2]>,
}

/// The finite-element tissue as resolved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeTissue {
    /// True for the axisymmetric (r, z) model, false for 3D.
    pub axisymmetric: bool,
    /// The limb.
    pub geometry: LimbGeometry,
    /// The bladders' footprints, in bladder order.
    pub footprints: Vec<Footprint>,
    /// The tissue material.
    pub material: Material,
    /// Kelvin-Voigt retardation time tau, s.
    pub retardation_s: f64,
    /// Element size, m.
    pub element_size_m: f64,
    /// The finite-element formulation (3D).
    pub formulation: cuffsim_fem::Formulation,
    /// The preset it came from, if any.
    pub preset: Option<Preset>,
    /// Supports.
    pub supports: Supports,
    /// Named sample points (veins), m.
    pub veins: Vec<(String, [f64; 3])>,
    /// A mesh from a Gmsh file (then `geometry` and `element_size_m` only describe the limb).
    pub imported: Option<crate::limb::ImportedTissue>,
}

impl FeTissue {
    /// The 3D mesh: the imported one, or cuffsim's mesher on the geometry.
    pub fn tet_mesh(&self) -> Result<cuffsim_mesh::TetMesh, cuffsim_mesh::MeshError> {
        match &self.imported {
            Some(i) => Ok(i.mesh.mesh.clone()),
            None => cuffsim_mesh::mesh_limb(&self.geometry, &self.footprints, self.element_size_m),
        }
    }

    /// One material per region of [`FeTissue::tet_mesh`].
    pub fn materials(&self) -> Vec<Material> {
        match &self.imported {
            Some(i) => i.materials.clone(),
            None => vec![self.material],
        }
    }
}

/// The tissue model of a study.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "model")]
pub enum ResolvedTissue {
    /// A spring and dashpot per bladder.
    Lumped {
        /// K_s per bladder, Pa/m.
        stiffness_pa_m: Vec<f64>,
        /// C_s per bladder, Pa s/m.
        damping_pa_s_m: Vec<f64>,
    },
    /// Finite elements (boxed: the FE tissue carries its geometry and meshes' summaries).
    Fe(Box<FeTissue>),
}

/// How the orifice was obtained.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OrificeInput {
    /// Bore diameter, m, if given.
    pub diameter_m: Option<f64>,
    /// Bore length, m, if given.
    pub length_m: Option<f64>,
    /// The geometry estimate, if one was made.
    pub geometry_estimate: Option<GeometryEstimate>,
    /// Where C came from: "given" or "geometry estimate".
    pub sonic_conductance_source: &'static str,
    /// Where b came from.
    pub critical_ratio_source: &'static str,
    /// The orifice as used.
    pub orifice: Orifice,
}

/// A study ready to run: every value in SI, every range checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResolvedStudy {
    /// Study name.
    pub name: String,
    /// Description.
    pub description: String,
    /// The study file it came from.
    pub source_file: String,
    /// Largest limb radius, m.
    pub limb_radius_m: f64,
    /// Radius profile as (z, r) pairs, m (one pair: a cylinder).
    pub radius_profile_m: Vec<[f64; 2]>,
    /// The limb surface file as read, if the limb came from one.
    pub surface: Option<cuffsim_mesh::surface::SurfaceReport>,
    /// Limb length, m.
    pub limb_length_m: f64,
    /// The shell reading.
    pub shell_reading: ShellReading,
    /// Per-bladder inputs.
    pub bladder_inputs: Vec<BladderInput>,
    /// The orifice.
    pub orifice: OrificeInput,
    /// Air and ambient.
    pub air: Air,
    /// ISO 6358 reference conditions.
    pub reference: IsoReference,
    /// The bladders as the reduced system sees them.
    pub bladders: Vec<Bladder>,
    /// The tissue model.
    pub tissue: ResolvedTissue,
    /// Integration and output settings.
    pub solver: Solver,
    /// How the FE tissue is stepped in time.
    pub stepper: Stepper,
    /// FE tissue: interval of the skin `.vtu` frames, s (None: no frames).
    pub frame_interval_s: Option<f64>,
    /// cuffsim version that resolved it.
    pub cuffsim_version: &'static str,
}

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

/// Parse and resolve a study file's text.
pub fn resolve_str(file: &Path, text: &str) -> Result<ResolvedStudy, InputError> {
    let src = Source::new(file, text.to_string());
    // A sweep or an optimisation is not a simulate study: say so rather than report its own
    // tables as unknown keys (the kind is read again only when the file does not parse).
    let not_simulate = |kind: &Sp<StudyKind>| {
        src.error_at(
            kind.span(),
            "study.kind",
            format!(
                "expected a simulate study here, found a `{}` study (a sweep, optimisation or \
                 calibration names a simulate study as its base)",
                kind.get_ref().name()
            ),
        )
    };
    let raw: StudyFile = match toml::from_str(text) {
        Ok(raw) => raw,
        Err(e) => {
            return Err(match crate::declared_kind(&src, text) {
                Ok(Some(kind)) if *kind.get_ref() != StudyKind::Simulate => not_simulate(&kind),
                _ => src.from_toml(&e),
            });
        }
    };
    if let Some(kind) = &raw.study.kind
        && *kind.get_ref() != StudyKind::Simulate
    {
        return Err(not_simulate(kind));
    }
    resolve(&src, &raw)
}

/// Read, parse and resolve a study file.
pub fn resolve_file(file: &Path) -> Result<ResolvedStudy, InputError> {
    let text = crate::error::read_study_text(file)?;
    resolve_str(file, &text)
}

fn resolve(src: &Source, raw: &StudyFile) -> Result<ResolvedStudy, InputError> {
    let count = raw.bladders.count.as_ref().map_or(6, |c| *c.get_ref());
    if !(1..=64).contains(&count) {
        return Err(src.error_at(
            raw.bladders.count.as_ref().map_or(0..0, |c| c.span()),
            "bladders.count",
            format!("must be an integer in [1, 64], found {count}"),
        ));
    }
    let n = count as usize;
    let cx = Ctx { src, n };
    let name = raw.study.name.get_ref().trim().to_string();
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return Err(cx.err(
            raw.study.name.span(),
            "study.name",
            "must be a non-empty name usable as a folder name (no '/', '\\', no leading '.')",
        ));
    }

    // Air and ISO reference.
    let (air, reference) = crate::sections::resolve_air(&cx, &raw.air)?;
    // Limb and bands.
    let (shape, surface_report) = crate::limb::resolve_limb(&cx, &raw.limb)?;
    let length = shape.length_m;
    let profile = shape.radius_profile_m.clone();
    let radius = shape.max_radius();
    let (bands, imported) =
        crate::sections::resolve_bands(&cx, &raw.bladders, &shape, &raw.tissue)?;
    let (reading, walls) = crate::sections::resolve_walls(&cx, &raw.bladders)?;

    // Tissue.
    let tissue = resolve_tissue(&cx, &raw.tissue, &shape, &bands, imported)?;
    let (ks, cs) = match &tissue {
        ResolvedTissue::Lumped {
            stiffness_pa_m,
            damping_pa_s_m,
        } => (Some(stiffness_pa_m.clone()), Some(damping_pa_s_m.clone())),
        ResolvedTissue::Fe(_) => (None, None),
    };

    // Orifice.
    let orifice_input = resolve_orifice(&cx, &raw.orifice, &air, &reference)?;
    let orifice = orifice_input.orifice;

    // Schedule and valves.
    let schedules =
        crate::sections::resolve_schedule(&cx, &raw.schedule, &air, &reference, orifice)?;

    // Solver.
    let sv = &raw.solver;
    let solver = crate::sections::resolve_solver(&cx, sv)?;

    let mut bladders = Vec::with_capacity(n);
    let mut inputs = Vec::with_capacity(n);
    for k in 0..n {
        let (band, wall) = (&bands[k], &walls[k]);
        let ws = reading.wall_and_shell(
            wall.wall_stiffness_pa_m,
            wall.shell_stiffness_pa_m,
            band.area_m2,
        );
        let (schedule, valving) = schedules[k];
        bladders.push(Bladder {
            area_m2: band.area_m2,
            initial_volume_m3: band.area_m2 * wall.initial_thickness_m + wall.dead_volume_m3,
            wall_stiffness_pa_m: ws.wall_stiffness_pa_m,
            wall_damping_pa_s_m: wall.wall_damping_pa_s_m,
            shell_compliance_m3_pa: ws.shell_compliance_m3_pa,
            schedule,
            valving,
        });
        inputs.push(BladderInput {
            bladder: k + 1,
            width_m: band.width_m,
            z_center_m: band.z_center_m,
            area_m2: band.area_m2,
            initial_thickness_m: wall.initial_thickness_m,
            dead_volume_m3: wall.dead_volume_m3,
            wall_stiffness_pa_m: wall.wall_stiffness_pa_m,
            shell_stiffness_pa_m: wall.shell_stiffness_pa_m,
            wall_damping_pa_s_m: wall.wall_damping_pa_s_m,
            tissue_stiffness_pa_m: ks.as_ref().map(|v| v[k]),
            tissue_damping_pa_s_m: cs.as_ref().map(|v| v[k]),
            sector_rad: band.sector_rad,
        });
    }
    let frame_interval_s = match (&raw.output.frame_interval, &tissue) {
        (Some(v), ResolvedTissue::Lumped { .. }) => {
            return Err(cx.err(
                v.span(),
                "output.frame_interval",
                "frames show a finite-element tissue: this tissue is lumped",
            ));
        }
        (Some(v), ResolvedTissue::Fe(_)) => {
            let f = cx.check(v, "output.frame_interval", Bound::NonNegative)?;
            (f > 0.0).then_some(f)
        }
        (None, ResolvedTissue::Fe(_)) => Some(1.0),
        (None, ResolvedTissue::Lumped { .. }) => None,
    };
    if let ResolvedTissue::Lumped {
        stiffness_pa_m,
        damping_pa_s_m,
    } = &tissue
    {
        let network = Network {
            air,
            reference,
            tissue: Tissue::lumped(
                &bands.iter().map(|b| b.area_m2).collect::<Vec<_>>(),
                stiffness_pa_m,
                damping_pa_s_m,
            ),
            bladders: bladders.clone(),
        };
        network
            .validate()
            .map_err(|e| src.error("tissue", e.to_string()))?;
    }
    let end = solver
        .end_time_s
        .unwrap_or_else(|| cuffsim_dynamics::simulate::schedule_end_s(&bladders));
    if end / solver.output_interval_s > 2e7 {
        let span = sv.output_interval.as_ref().map_or(0..0, |v| v.span());
        return Err(cx.err(
            span,
            "solver.output_interval",
            format!(
                "{} s of simulation at {} s spacing is more than 2e7 samples: use a coarser interval",
                end, solver.output_interval_s
            ),
        ));
    }

    let stepper = sv
        .stepper
        .as_ref()
        .map_or(Stepper::Reduced, |v| *v.get_ref());
    if stepper == Stepper::Direct {
        let span = sv.stepper.as_ref().map_or(0..0, |v| v.span());
        let refuse = |why: String| Err(cx.err(span.clone(), "solver.stepper", why));
        match &tissue {
            ResolvedTissue::Lumped { .. } => {
                return refuse(
                    "`direct` steps a finite-element tissue: set tissue.model = \"fe\"".into(),
                );
            }
            ResolvedTissue::Fe(fe) if fe.axisymmetric => {
                return refuse(
                    "`direct` steps the 3D tissue: set tissue.model = \"fe\" (not axisymmetric)"
                        .into(),
                );
            }
            // Every region's nu: one of them at 0.4 or more selects the mixed form on the
            // reduced path, and the cross-check must compare one discretisation.
            ResolvedTissue::Fe(fe) if fe.formulation.is_mixed(&fe.materials()) => {
                let nu = fe
                    .materials()
                    .iter()
                    .map(|m| m.poisson_ratio)
                    .fold(f64::NEG_INFINITY, f64::max);
                return refuse(format!(
                    "`direct` solves the displacement form with preconditioned CG (it needs a positive definite \
                     operator), but nu = {nu} selects the mixed form: set tissue.formulation = \"displacement\" \
                     (the reduced path then uses the same form, so the two compare)"
                ));
            }
            ResolvedTissue::Fe(_) => {}
        }
        if air.polytropic_index != 1.0 {
            return refuse(
                "`direct` integrates the isothermal gas: set air.polytropic_index = 1".into(),
            );
        }
        if bladders.iter().any(|b| b.valving.set_pressure_pa.is_some()) {
            return refuse(
                "`direct` does not locate events: remove schedule.set_pressure or use the reduced stepper".into(),
            );
        }
    }

    Ok(ResolvedStudy {
        name,
        stepper,
        description: raw.study.description.clone().unwrap_or_default(),
        source_file: src.file.display().to_string(),
        limb_radius_m: radius,
        radius_profile_m: profile,
        surface: surface_report,
        limb_length_m: length,
        shell_reading: reading,
        bladder_inputs: inputs,
        orifice: orifice_input,
        air,
        reference,
        bladders,
        frame_interval_s,
        tissue,
        solver,
        cuffsim_version: env!("CARGO_PKG_VERSION"),
    })
}

impl ResolvedStudy {
    /// The reduced system on a given tissue.
    pub fn network(&self, tissue: Tissue) -> Network {
        Network {
            air: self.air,
            reference: self.reference,
            bladders: self.bladders.clone(),
            tissue,
        }
    }

    /// The lumped tissue's reduced form, if the study has a lumped tissue.
    pub fn lumped_tissue(&self) -> Option<Tissue> {
        match &self.tissue {
            ResolvedTissue::Lumped {
                stiffness_pa_m,
                damping_pa_s_m,
            } => {
                let areas: Vec<f64> = self.bladders.iter().map(|b| b.area_m2).collect();
                Some(Tissue::lumped(&areas, stiffness_pa_m, damping_pa_s_m))
            }
            ResolvedTissue::Fe(_) => None,
        }
    }
}

/// Lateral skin area between heights z0 and z1 of a limb (exact for its piecewise-linear radius).
pub(crate) fn band_area(g: &LimbGeometry, z0: f64, z1: f64) -> f64 {
    let mut knots: Vec<f64> = vec![z0, z1];
    knots.extend(
        g.radius_profile_m
            .iter()
            .map(|p| p[0])
            .filter(|&z| z > z0 && z < z1),
    );
    knots.sort_by(f64::total_cmp);
    knots
        .windows(2)
        .map(|w| {
            let (ra, rb) = (g.radius_at(w[0]), g.radius_at(w[1]));
            std::f64::consts::PI * (ra + rb) * ((w[1] - w[0]).powi(2) + (rb - ra).powi(2)).sqrt()
        })
        .sum()
}

fn end_support(v: &Option<Sp<EndSupport>>) -> EndCondition {
    match v.as_ref().map(|v| *v.get_ref()) {
        None | Some(EndSupport::Sliding) => EndCondition::Sliding,
        Some(EndSupport::Free) => EndCondition::Free,
        Some(EndSupport::Clamped) => EndCondition::Clamped,
    }
}

#[allow(clippy::too_many_arguments)]
fn resolve_tissue(
    cx: &Ctx<'_>,
    t: &TissueSection,
    shape: &LimbGeometry,
    bands: &[crate::sections::Band],
    imported: Option<std::sync::Arc<cuffsim_mesh::gmsh::ImportedMesh>>,
) -> Result<ResolvedTissue, InputError> {
    let model = *t.model.get_ref();
    if let Some(file) = &t.mesh_file {
        if model != TissueModel::Fe {
            return Err(cx.err(
                file.span(),
                "tissue.mesh_file",
                "a Gmsh mesh is a 3D tissue: needs model = \"fe\"",
            ));
        }
        cx.refuse_given(
            "tissue",
            &[
                ("mesh", t.mesh.as_ref().map(|v| v.span())),
                ("element_size", t.element_size.as_ref().map(|v| v.span())),
                ("bone_radius", t.bone_radius.as_ref().map(|v| v.span())),
                ("bone_offset", t.bone_offset.as_ref().map(|v| v.span())),
            ],
            "belongs to cuffsim's mesher: the mesh file has its own elements and bone",
        )?;
    }
    let lumped_only: [(&str, bool); 2] = [
        ("stiffness", t.stiffness.is_some()),
        ("damping", t.damping.is_some()),
    ];
    let fe_only: [(&str, bool); 10] = [
        ("youngs_modulus", t.youngs_modulus.is_some()),
        ("poisson_ratio", t.poisson_ratio.is_some()),
        ("retardation_time", t.retardation_time.is_some()),
        ("mesh", t.mesh.is_some()),
        ("formulation", t.formulation.is_some()),
        ("element_size", t.element_size.is_some()),
        ("bone_radius", t.bone_radius.is_some()),
        ("bone_offset", t.bone_offset.is_some()),
        ("bottom_end", t.bottom_end.is_some()),
        ("top_end", t.top_end.is_some()),
    ];
    let misplaced = |keys: &[(&str, bool)], what: &str| -> Result<(), InputError> {
        if let Some((k, _)) = keys.iter().find(|(_, given)| *given) {
            return Err(cx.err(
                t.model.span(),
                &format!("tissue.{k}"),
                format!("belongs to {what} tissue, not to model = \"{model:?}\"").to_lowercase(),
            ));
        }
        Ok(())
    };
    if model == TissueModel::Lumped {
        misplaced(&fe_only, "a finite-element")?;
        if !t.veins.is_empty() {
            return Err(cx.err(
                t.model.span(),
                "tissue.veins",
                "vein sample points need a finite-element tissue",
            ));
        }
        let Some(stiffness) = &t.stiffness else {
            return Err(cx.err(
                t.model.span(),
                "tissue.stiffness",
                "missing: the lumped tissue needs its stiffness K_s",
            ));
        };
        return Ok(ResolvedTissue::Lumped {
            stiffness_pa_m: cx.per_q(stiffness, "tissue.stiffness", Bound::Positive)?,
            damping_pa_s_m: cx
                .opt_per_q(&t.damping, "tissue.damping", Bound::NonNegative)?
                .unwrap_or_else(|| vec![0.0; cx.n]),
        });
    }
    misplaced(&lumped_only, "a lumped")?;
    let Some(e) = &t.youngs_modulus else {
        return Err(cx.err(
            t.model.span(),
            "tissue.youngs_modulus",
            "missing: the finite-element tissue needs E",
        ));
    };
    let Some(nu) = &t.poisson_ratio else {
        return Err(cx.err(
            t.model.span(),
            "tissue.poisson_ratio",
            "missing: the finite-element tissue needs nu",
        ));
    };
    let material = Material {
        youngs_modulus_pa: cx.check(e, "tissue.youngs_modulus", Bound::Positive)?,
        poisson_ratio: cx.check(nu, "tissue.poisson_ratio", Bound::Open(-1.0, 0.5))?,
    };
    let retardation_s = cx.opt(
        &t.retardation_time,
        "tissue.retardation_time",
        Bound::NonNegative,
        0.0,
    )?;
    let preset = match t.mesh.as_ref().map(|m| *m.get_ref()) {
        Some(MeshPreset::Coarse) => Preset::Coarse,
        Some(MeshPreset::Fine) => Preset::Fine,
        None | Some(MeshPreset::Default) => Preset::Default,
    };
    let element_size_m = cx.opt(
        &t.element_size,
        "tissue.element_size",
        Bound::Positive,
        preset.element_size_m(shape.max_radius()),
    )?;
    let pair =
        |v: &Sp<Vec<crate::units::Quantity<crate::units::Length>>>, key: &str, len: usize| {
            if v.get_ref().len() == len {
                Ok(v.get_ref().iter().map(|q| q.si).collect::<Vec<f64>>())
            } else {
                Err(cx.err(
                    v.span(),
                    key,
                    format!("expected {len} lengths, found {}", v.get_ref().len()),
                ))
            }
        };
    let bone = match &t.bone_radius {
        None => {
            if let Some(o) = &t.bone_offset {
                return Err(cx.err(
                    o.span(),
                    "tissue.bone_offset",
                    "given without `bone_radius`",
                ));
            }
            None
        }
        Some(r) => {
            let offset = t
                .bone_offset
                .as_ref()
                .map(|o| pair(o, "tissue.bone_offset", 2))
                .transpose()?
                .unwrap_or(vec![0.0, 0.0]);
            Some(Bone {
                radius_m: cx.check(r, "tissue.bone_radius", Bound::Positive)?,
                offset_m: [offset[0], offset[1]],
            })
        }
    };
    let geometry = LimbGeometry {
        bone,
        ..shape.clone()
    };
    geometry
        .validate()
        .map_err(|e| cx.err(t.model.span(), "tissue.bone_radius", e.to_string()))?;
    let supports = Supports {
        bone_fixed: true,
        bottom: end_support(&t.bottom_end),
        top: end_support(&t.top_end),
    };
    let has_bone = match &imported {
        Some(m) => m
            .mesh
            .faces
            .iter()
            .any(|f| f.kind == cuffsim_mesh::FaceKind::Bone),
        None => bone.is_some(),
    };
    if !has_bone
        && supports.bottom != EndCondition::Clamped
        && supports.top != EndCondition::Clamped
    {
        let span = t.bottom_end.as_ref().map_or(t.model.span(), |v| v.span());
        return Err(cx.err(
            span,
            "tissue.bottom_end",
            "without a bone, free or sliding ends leave the limb free to move as a rigid body: \
             add `bone_radius`, or clamp an end (`bottom_end = \"clamped\"`)",
        ));
    }
    let axisymmetric = model == TissueModel::Axisymmetric;
    if axisymmetric && !shape.is_round() {
        return Err(cx.err(
            t.model.span(),
            "tissue.model",
            "the axisymmetric model needs a round limb (no [limb.section], no surface): use model = \"fe\"",
        ));
    }
    if axisymmetric
        && (bands.iter().any(|b| b.sector_rad.is_some())
            || bone.is_some_and(|b| b.offset_m != [0.0, 0.0]))
    {
        return Err(cx.err(
            t.model.span(),
            "tissue.model",
            "the axisymmetric model needs full bands and a centred bone: use model = \"fe\"",
        ));
    }
    let footprints = (0..cx.n)
        .map(|k| Footprint {
            z_center_m: bands[k].z_center_m,
            width_m: bands[k].width_m,
            sector: bands[k].sector_rad.map(|s| Sector {
                center_rad: s[0],
                half_angle_rad: s[1],
            }),
        })
        .collect();
    // An imported mesh's footprints: each one's z range on the skin, all round (used to say
    // which bladder is above a vein; the loads come from the mesh's own faces).
    let footprints: Vec<Footprint> = match &imported {
        None => footprints,
        Some(m) => (0..cx.n)
            .map(|k| {
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for f in &m.mesh.faces {
                    if f.kind == (cuffsim_mesh::FaceKind::Skin { footprint: Some(k) }) {
                        for &node in &f.nodes {
                            lo = lo.min(m.mesh.nodes[node][2]);
                            hi = hi.max(m.mesh.nodes[node][2]);
                        }
                    }
                }
                Footprint {
                    z_center_m: 0.5 * (lo + hi),
                    width_m: hi - lo,
                    sector: None,
                }
            })
            .collect(),
    };
    let imported = match imported {
        None => None,
        Some(mesh) => Some(crate::limb::ImportedTissue {
            materials: region_materials(cx, t, &mesh.region_names, material)?,
            mesh,
        }),
    };
    if let Some(f) = &t.formulation
        && *f.get_ref() == cuffsim_fem::Formulation::Mixed
    {
        let all = imported
            .as_ref()
            .map_or_else(|| vec![material], |i| i.materials.clone());
        cuffsim_fem::mixed::check_mixed_materials(&all)
            .map_err(|e| cx.err(f.span(), "tissue.formulation", e.to_string()))?;
    }
    let mut veins = Vec::new();
    for v in &t.veins {
        let p = pair(&v.position, "tissue.veins.position", 3)?;
        veins.push((v.name.get_ref().clone(), [p[0], p[1], p[2]]));
    }
    Ok(ResolvedTissue::Fe(Box::new(FeTissue {
        axisymmetric,
        geometry,
        footprints,
        material,
        retardation_s,
        element_size_m,
        formulation: t
            .formulation
            .as_ref()
            .map_or(cuffsim_fem::Formulation::Auto, |f| *f.get_ref()),
        preset: if t.element_size.is_some() {
            None
        } else {
            Some(preset)
        },
        supports,
        veins,
        imported,
    })))
}

fn resolve_orifice(
    cx: &Ctx<'_>,
    o: &OrificeSection,
    air: &Air,
    reference: &IsoReference,
) -> Result<OrificeInput, InputError> {
    let d = o
        .diameter
        .as_ref()
        .map(|v| cx.check(v, "orifice.diameter", Bound::Positive))
        .transpose()?;
    let l = o
        .length
        .as_ref()
        .map(|v| cx.check(v, "orifice.length", Bound::Positive))
        .transpose()?;
    let model = GeometryModel {
        discharge_coefficient: cx.opt(
            &o.discharge_coefficient,
            "orifice.discharge_coefficient",
            Bound::OpenClosed(0.0, 1.0),
            GeometryModel::default().discharge_coefficient,
        )?,
        friction_factor: cx.opt(
            &o.friction_factor,
            "orifice.friction_factor",
            Bound::Positive,
            GeometryModel::default().friction_factor,
        )?,
        ..GeometryModel::default()
    };
    let estimate = match (d, l) {
        (Some(d), Some(l)) => Some(sonic_conductance_from_geometry(
            d,
            l,
            air.gas_constant_j_kg_k,
            reference,
            &model,
        )),
        _ => None,
    };
    let (c, c_src) = match (&o.sonic_conductance, estimate) {
        (Some(c), _) => (
            cx.check(c, "orifice.sonic_conductance", Bound::Positive)?,
            "given",
        ),
        (None, Some(e)) => (e.sonic_conductance_m3_s_pa, "geometry estimate"),
        (None, None) => {
            return Err(cx.src.error(
                "orifice.sonic_conductance",
                "missing: give `sonic_conductance`, or both `diameter` and `length` for the geometry estimate",
            ));
        }
    };
    let (b, b_src) = match (&o.critical_ratio, estimate) {
        (Some(b), _) => (
            cx.check(b, "orifice.critical_ratio", Bound::Open(0.0, 1.0))?,
            "given",
        ),
        (None, Some(e)) => (e.critical_ratio, "geometry estimate"),
        (None, None) => {
            return Err(cx.src.error(
                "orifice.critical_ratio",
                "missing: give `critical_ratio` (b in (0, 1)) when C is not estimated from geometry",
            ));
        }
    };
    let m = cx.opt(
        &o.subsonic_index,
        "orifice.subsonic_index",
        Bound::OpenClosed(0.0, 1.0),
        0.5,
    )?;
    let r_lam = cx.opt(
        &o.laminar_ratio,
        "orifice.laminar_ratio",
        Bound::Open(b, 1.0),
        0.999,
    )?;
    Ok(OrificeInput {
        diameter_m: d,
        length_m: l,
        geometry_estimate: estimate,
        sonic_conductance_source: c_src,
        critical_ratio_source: b_src,
        orifice: Orifice {
            sonic_conductance_m3_s_pa: c,
            critical_ratio: b,
            subsonic_index: m,
            laminar_ratio: r_lam,
        },
    })
}

/// One material per region of an imported mesh: `[[tissue.regions]]` entries by name, the
/// tissue's own material for the rest. Every entry must name a region of the mesh, once.
fn region_materials(
    cx: &Ctx<'_>,
    t: &TissueSection,
    names: &[String],
    base: Material,
) -> Result<Vec<Material>, InputError> {
    let mut out = vec![base; names.len()];
    let mut seen = vec![false; names.len()];
    for r in &t.regions {
        let name = r.name.get_ref();
        let Some(k) = names.iter().position(|n| n == name) else {
            return Err(cx.err(
                r.name.span(),
                "tissue.regions.name",
                format!(
                    "the mesh has no region `{name}`; its regions are {}",
                    names.join(", ")
                ),
            ));
        };
        if std::mem::replace(&mut seen[k], true) {
            return Err(cx.err(
                r.name.span(),
                "tissue.regions.name",
                format!("region `{name}` is listed twice"),
            ));
        }
        out[k] = Material {
            youngs_modulus_pa: cx.opt(
                &r.youngs_modulus,
                "tissue.regions.youngs_modulus",
                Bound::Positive,
                base.youngs_modulus_pa,
            )?,
            poisson_ratio: cx.opt(
                &r.poisson_ratio,
                "tissue.regions.poisson_ratio",
                Bound::Open(-1.0, 0.5),
                base.poisson_ratio,
            )?,
        };
    }
    Ok(out)
}
