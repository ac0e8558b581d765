//! From a study file as written to a validated, fully resolved study in SI.

use crate::assets::Assets;
use crate::context::Ctx;
use crate::error::{InputError, Source};
use crate::schema::*;
use crate::sections::OrificeInput;
use cuffsim_dynamics::{Bladder, IntegrationSettings, Network, ShellReading, Tissue};

use cuffsim_mesh::LimbGeometry;
use cuffsim_pneumatics::{Air, IsoReference};
use cuffsim_tissue::{DirectStepper, ResolvedTissue, TissueCase, TissueModel};
use serde::Serialize;
use std::path::Path;

/// The inputs of one bladder as given (SI), before they are combined into the network.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BladderInput {
    /// Bladder number, 1-based (distal first).
    pub bladder: usize,
    /// Band width, m.
    pub width_m: f64,
    /// Band centre along the limb axis, m (`bladders.center`, or the bands side by side,
    /// centred on the limb).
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
    /// The limb's shape (profile, cross-section or surface map; no bone), for what draws the
    /// limb whatever the tissue model (the recording's lumped limb). Not in `resolved.json`:
    /// `radius_profile_m` and `surface` say the same there.
    #[serde(skip)]
    pub limb_shape: std::sync::Arc<LimbGeometry>,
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
    pub solver: IntegrationSettings,
    /// How the FE tissue is stepped in time.
    pub stepper: Stepper,
    /// FE tissue: interval of the skin `.vtu` frames, s (None: no frames).
    pub frame_interval_s: Option<f64>,
    /// `[veins]`: the vein lines and their blood (None: no vein flow).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub veins: Option<cuffsim_tissue::venous::ResolvedVeins>,
    /// `schedule.refill_timed`: the sensor that starts each compression (None: the fixed
    /// cycle of the schedule).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refill_timed: Option<crate::schema::RefillSensor>,
    /// `schedule.sensing_bladder`, 0-based (`sensing_bladder_index`; None: the default).
    #[serde(
        rename = "sensing_bladder_index",
        skip_serializing_if = "Option::is_none"
    )]
    pub sensing_bladder: Option<usize>,
    /// cuffsim version that resolved it.
    pub cuffsim_version: &'static str,
}

/// Parse and resolve a study file's text (its geometry files read afresh).
pub fn resolve_str(file: &Path, text: &str) -> Result<ResolvedStudy, InputError> {
    resolve_str_with(file, text, &Assets::default())
}

/// [`resolve_str`] with the geometry files taken from `assets` (read into it on first use):
/// a sweep's cases and an optimiser's evaluations share one copy of each surface and mesh,
/// which is also what lets their FE tissues share one factorisation
/// ([`cuffsim_tissue::linear::ReductionKey`] knows an imported mesh by its shared copy).
pub fn resolve_str_with(
    file: &Path,
    text: &str,
    assets: &Assets,
) -> Result<ResolvedStudy, InputError> {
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
            return Err(match crate::kind::declared_kind(&src, text) {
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
    resolve(&src, &raw, assets)
}

/// Read, parse and resolve a study file.
pub fn resolve_file(file: &Path) -> Result<ResolvedStudy, InputError> {
    let text = crate::error::read_study_text(file)?;
    resolve_str(file, &text)
}

fn resolve(src: &Source, raw: &StudyFile, assets: &Assets) -> Result<ResolvedStudy, InputError> {
    let count = raw.bladders.count.as_ref().map_or(6, |c| *c.get_ref());
    if !(1..=64).contains(&count) {
        return Err(src.error_at(
            raw.bladders.count.as_ref().map_or(0..0, |c| c.span()),
            "bladders.count",
            format!("must be an integer in [1, 64], found {count}"),
        ));
    }
    let n = count as usize;
    let cx = Ctx { src, n, assets };
    let name = study_name(raw.study.name.get_ref())
        .map_err(|why| cx.err(raw.study.name.span(), "study.name", why))?;

    // 1. Air and ISO reference.
    let (air, reference) = crate::sections::resolve_air(&cx, &raw.air)?;
    // 2. The limb, the bands of the bladders on it and their walls.
    let (shape, surface_report) = crate::limb::resolve_limb(&cx, &raw.limb)?;
    let length = shape.length_m;
    let profile = shape.radius_profile_m.clone();
    let radius = shape.max_radius();
    let (bands, imported) =
        crate::sections::resolve_bands(&cx, &raw.bladders, &shape, &raw.tissue)?;
    let (reading, walls) = crate::sections::resolve_walls(&cx, &raw.bladders)?;

    // 3. The tissue.
    let tissue = crate::tissue_section::resolve_tissue(&cx, &raw.tissue, &shape, &bands, imported)?;
    let lumped = match &tissue {
        ResolvedTissue::Lumped(l) => Some(l),
        _ => None,
    };

    // 4. The orifice.
    let orifice_input = crate::sections::resolve_orifice(&cx, &raw.orifice, &air, &reference)?;
    let orifice = orifice_input.orifice;

    // 5. The schedule and the valves.
    let schedules =
        crate::sections::resolve_schedule(&cx, &raw.schedule, &air, &reference, orifice)?;

    // 6. The integration settings.
    let sv = &raw.solver;
    let solver = crate::sections::resolve_solver(&cx, sv)?;

    // 7. The bladders as given and as the reduced system sees them, one row each.
    let mut bladders = Vec::with_capacity(n);
    let mut inputs = Vec::with_capacity(n);
    for k in 0..n {
        let (band, wall) = (&bands[k], &walls[k]);
        let input = BladderInput {
            bladder: k + 1,
            width_m: band.width_m,
            z_center_m: band.z_center_m,
            area_m2: band.area_m2,
            initial_thickness_m: wall.initial_thickness_m,
            dead_volume_m3: wall.dead_volume_m3,
            wall_stiffness_pa_m: wall.wall_stiffness_pa_m,
            shell_stiffness_pa_m: wall.shell_stiffness_pa_m,
            wall_damping_pa_s_m: wall.wall_damping_pa_s_m,
            tissue_stiffness_pa_m: lumped.map(|l| l.stiffness_pa_m[k]),
            tissue_damping_pa_s_m: lumped.map(|l| l.damping_pa_s_m[k]),
            sector_rad: band.sector_rad,
        };
        let (schedule, valving) = schedules[k];
        bladders.push(bladder_from_input(&input, reading, schedule, valving));
        inputs.push(input);
    }
    check_wall_stiffness(&cx, &raw.bladders, &tissue, &bladders)?;
    // 8. The output, and the checks across tables.
    let frame_interval_s = crate::sections::resolve_output(&cx, &raw.output, tissue.model())?;
    let veins = crate::veins_section::resolve_veins(&cx, &raw.veins, &tissue)?;
    check_output_samples(&cx, sv, &solver, &bladders)?;
    if veins.is_some()
        && sv
            .stepper
            .as_ref()
            .is_some_and(|v| *v.get_ref() == Stepper::Direct)
    {
        return Err(cx.err(
            sv.stepper.as_ref().map_or(0..0, |v| v.span()),
            "solver.stepper",
            "[veins] runs on the reduced stepper's tissue (its stations' stress per unit load): remove stepper = \"direct\" or the [veins] table",
        ));
    }
    let stepper = resolve_stepper(&cx, sv, tissue.model(), &air, &bladders)?;
    let refill_timed = refill_sensor(&cx, &raw.schedule, veins.is_some())?;
    let sensing_bladder = sensing_bladder(&cx, &raw.schedule, refill_timed, bladders.len())?;
    let study = ResolvedStudy {
        name,
        stepper,
        description: raw.study.description.clone().unwrap_or_default(),
        source_file: src.file.display().to_string(),
        limb_radius_m: radius,
        radius_profile_m: profile,
        surface: surface_report,
        limb_shape: std::sync::Arc::new(shape),
        limb_length_m: length,
        shell_reading: reading,
        bladder_inputs: inputs,
        orifice: orifice_input,
        air,
        reference,
        bladders,
        frame_interval_s,
        veins,
        refill_timed,
        sensing_bladder,
        tissue,
        solver,
        cuffsim_version: env!("CARGO_PKG_VERSION"),
    };
    study
        .validate_lumped_network()
        .map_err(|e| src.error("tissue", e))?;
    Ok(study)
}

/// `schedule.refill_timed`, which reads the veins' refill: refused without `[veins]`.
fn refill_sensor(
    cx: &Ctx<'_>,
    schedule: &ScheduleSection,
    has_veins: bool,
) -> Result<Option<crate::schema::RefillSensor>, InputError> {
    match &schedule.refill_timed {
        Some(r) if !has_veins => Err(cx.err(
            r.span(),
            "schedule.refill_timed",
            "a refill-timed schedule reads the veins' refill: the study needs a [veins] table",
        )),
        r => Ok(r.as_ref().map(|r| *r.get_ref())),
    }
}

/// `schedule.sensing_bladder`: a bladder of the study, read only by the pressure sensor.
fn sensing_bladder(
    cx: &Ctx<'_>,
    schedule: &ScheduleSection,
    sensor: Option<crate::schema::RefillSensor>,
    bladders: usize,
) -> Result<Option<usize>, InputError> {
    let Some(n) = &schedule.sensing_bladder else {
        return Ok(None);
    };
    if sensor != Some(crate::schema::RefillSensor::Pressure) {
        return Err(cx.err(
            n.span(),
            "schedule.sensing_bladder",
            "only the pressure sensor reads a bladder: set refill_timed = \"pressure\" or remove sensing_bladder",
        ));
    }
    match usize::try_from(*n.get_ref()) {
        Ok(k) if (1..=bladders).contains(&k) => Ok(Some(k - 1)),
        _ => Err(cx.err(
            n.span(),
            "schedule.sensing_bladder",
            format!("expected a bladder of the study, 1 to {bladders}"),
        )),
    }
}

/// On a finite-element tissue every footprint's load reaches its neighbours, and the skin
/// lifts off a bladder its neighbours' loads pull away from: unilateral contact, whose gap is
/// read from the wall's spring (-w / K_w, docs/model.md section 5). A bladder without a rate term
/// needs K_w > 0 there; the network refuses it too ([`Network::validate`]), this names the key.
fn check_wall_stiffness(
    cx: &Ctx<'_>,
    b: &crate::schema::BladdersSection,
    tissue: &ResolvedTissue,
    bladders: &[Bladder],
) -> Result<(), InputError> {
    let Some(fe) = tissue.fe() else {
        return Ok(());
    };
    if bladders.len() < 2 || fe.retardation_s > 0.0 {
        return Ok(());
    }
    let Some(k) = (0..bladders.len()).find(|&k| {
        bladders[k].wall_damping_pa_s_m == 0.0 && !(bladders[k].wall_stiffness_pa_m > 0.0)
    }) else {
        return Ok(());
    };
    Err(cx.err(
        b.wall_stiffness.span(),
        "bladders.wall_stiffness",
        format!(
            "bladder {} has no wall stiffness on a finite-element tissue (K_w = 0 Pa/m, with \
             shell_stiffness in the laminated reading): the skin lifts off a bladder where its \
             neighbours pull it away, and that contact needs the wall's spring to give the gap; \
             give a positive value (the paper's range is 1e5 to 1e7 Pa/m)",
            k + 1
        ),
    ))
}

/// The output grid must stay below 2e7 samples over the run.
fn check_output_samples(
    cx: &Ctx<'_>,
    sv: &SolverSection,
    solver: &IntegrationSettings,
    bladders: &[Bladder],
) -> Result<(), InputError> {
    let end = solver
        .end_time_s
        .unwrap_or_else(|| cuffsim_dynamics::simulate::schedule_end_s(bladders));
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
    Ok(())
}

/// `solver.stepper`, refused where the direct stepper cannot step the study.
fn resolve_stepper(
    cx: &Ctx<'_>,
    sv: &SolverSection,
    tissue: &dyn TissueModel,
    air: &Air,
    bladders: &[Bladder],
) -> Result<Stepper, InputError> {
    let stepper = sv
        .stepper
        .as_ref()
        .map_or(Stepper::Reduced, |v| *v.get_ref());
    if stepper == Stepper::Direct {
        let span = sv.stepper.as_ref().map_or(0..0, |v| v.span());
        let refuse = |why: String| Err(cx.err(span.clone(), "solver.stepper", why));
        match tissue.direct_stepper() {
            DirectStepper::Refused(why) => return refuse(why),
            // Solved in full inside the reduced path's integrator, which has none of the
            // monolithic stepper's limits below.
            DirectStepper::FullOrder => return Ok(stepper),
            DirectStepper::Monolithic => {}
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
    Ok(stepper)
}

/// `study.name` as resolved: trimmed, and usable as a folder name.
pub(crate) fn study_name(name: &str) -> Result<String, &'static str> {
    let name = name.trim();
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return Err(
            "must be a non-empty name usable as a folder name (no '/', '\\', no leading '.')",
        );
    }
    Ok(name.to_string())
}

/// Bladder k as the reduced system sees it, from its inputs as given: V0 = A h0 + V_dead, and
/// the wall and shell as `reading` combines them (docs/model.md section 4). Resolution and
/// [`ResolvedStudy::set_in_place`] both build the bladders with it.
pub(crate) fn bladder_from_input(
    input: &BladderInput,
    reading: ShellReading,
    schedule: cuffsim_pneumatics::Schedule,
    valving: cuffsim_pneumatics::Valving,
) -> Bladder {
    let ws = reading.wall_and_shell(
        input.wall_stiffness_pa_m,
        input.shell_stiffness_pa_m,
        input.area_m2,
    );
    Bladder {
        area_m2: input.area_m2,
        initial_volume_m3: input.area_m2 * input.initial_thickness_m + input.dead_volume_m3,
        wall_stiffness_pa_m: ws.wall_stiffness_pa_m,
        wall_damping_pa_s_m: input.wall_damping_pa_s_m,
        shell_compliance_m3_pa: ws.shell_compliance_m3_pa,
        schedule,
        valving,
    }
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

    /// A tissue known without a reduction (the lumped springs) checked with the bladders as
    /// one network (an FE tissue's C is checked when it is reduced): the message says why not.
    pub(crate) fn validate_lumped_network(&self) -> Result<(), String> {
        let model = self.tissue.model();
        if model.reduction_key().is_some() {
            return Ok(());
        }
        self.network(model.bladder_tissue(&self.areas_m2(), None))
            .validate()
            .map_err(|e| e.to_string())
    }

    /// The footprint areas, m^2, in bladder order.
    pub fn areas_m2(&self) -> Vec<f64> {
        self.bladders.iter().map(|b| b.area_m2).collect()
    }
}

/// A study as the tissue layer sees it.
impl TissueCase for ResolvedStudy {
    fn tissue(&self) -> &ResolvedTissue {
        &self.tissue
    }
    fn areas_m2(&self) -> Vec<f64> {
        ResolvedStudy::areas_m2(self)
    }
    fn network(&self, tissue: Tissue) -> Network {
        ResolvedStudy::network(self, tissue)
    }
    fn solver(&self) -> &IntegrationSettings {
        &self.solver
    }
}
