//! `[veins]`: the veins as lines through the limb, each a collapsible tube for
//! `cuffsim_veins` (docs/model.md section 9), checked key by key.
//!
//! Defaults, where a key is left out (the bundled `studies/venous-return.toml` writes each
//! with its source):
//! - blood: 1050 kg/m^3 and 3.5 mPa s (docs/model.md section 9);
//! - venules behind the distal end at 15 mmHg through 11 mmHg s/mL, and the popliteal vein
//!   beyond the proximal end at 8 mmHg through 3 mmHg s/mL: assumed, a resting flow of about
//!   0.5 mL/s (30 mL/min) through a deep calf vein;
//! - valves: open 0.01 mmHg s/mL, closed leaking 1e-3 mL/(s mmHg): assumed, a valve that
//!   costs nothing open and passes a thousandth of the flow closed.

use crate::context::{Bound, Ctx};
use crate::error::InputError;
use crate::schema::*;
use cuffsim_pneumatics::PA_PER_MMHG;
use cuffsim_tissue::ResolvedTissue;
use cuffsim_tissue::venous::{ResolvedVeins, VeinLine, VeinNode};
use cuffsim_veins::{Blood, Inlet, Outlet, TubeLaw, ValveLaw, Vein};

/// Cells per line when `veins.stations` is not given.
pub const DEFAULT_STATIONS: usize = 100;

/// `[veins]` on `tissue` (None when the file has no `[veins]`).
pub(crate) fn resolve_veins(
    cx: &Ctx<'_>,
    v: &Option<VeinsSection>,
    tissue: &ResolvedTissue,
) -> Result<Option<ResolvedVeins>, InputError> {
    let Some(v) = v else { return Ok(None) };
    if let Some(file) = &v.file {
        return from_file(cx, v, file, tissue).map(Some);
    }
    if v.lines.is_empty() {
        return Err(cx.err(
            0..0,
            "veins.lines",
            "[veins] needs at least one [[veins.lines]]",
        ));
    }
    // The defaults are the flow model's own (`Blood::default`).
    let d = Blood::default();
    let density = cx.opt(
        &v.blood_density,
        "veins.blood_density",
        Bound::Positive,
        d.density_kg_m3,
    )?;
    let viscosity = cx.opt(
        &v.blood_viscosity,
        "veins.blood_viscosity",
        Bound::Positive,
        d.kinematic_viscosity_m2_s * d.density_kg_m3,
    )?;
    let blood = Blood {
        density_kg_m3: density,
        kinematic_viscosity_m2_s: viscosity / density,
    };
    let limb_angle_rad = match (&v.limb_angle, &v.posture) {
        (Some(a), Some(_)) => {
            return Err(cx.err(
                a.span(),
                "veins.limb_angle",
                "give posture or limb_angle, not both",
            ));
        }
        (Some(a), None) => {
            // +-90 deg, with room for "90 deg"'s rounding.
            let right = std::f64::consts::FRAC_PI_2 * (1.0 + 1e-12);
            cx.check(a, "veins.limb_angle", Bound::Closed(-right, right))?
        }
        (None, p) => match p.as_ref().map(|p| *p.get_ref()) {
            None | Some(Posture::Supine) => 0.0,
            Some(Posture::Seated | Posture::Standing) => std::f64::consts::FRAC_PI_2,
        },
    };
    let stations = match &v.stations {
        None => DEFAULT_STATIONS,
        Some(s) => {
            let n = *s.get_ref();
            if !(4..=10_000).contains(&n) {
                return Err(cx.err(
                    s.span(),
                    "veins.stations",
                    format!("must be an integer in [4, 10000], found {n}"),
                ));
            }
            n as usize
        }
    };
    let output_interval_s = cx.opt(
        &v.output_interval,
        "veins.output_interval",
        Bound::Positive,
        0.1,
    )?;
    let max_step_s = cx.opt(&v.max_step, "veins.max_step", Bound::Positive, 0.1)?;
    let mut lines: Vec<VeinLine> = Vec::with_capacity(v.lines.len());
    for line in &v.lines {
        let resolved = resolve_line(cx, line, stations, limb_angle_rad)?;
        if lines.iter().any(|l| l.name == resolved.name) {
            return Err(cx.err(
                line.name.span(),
                "veins.lines.name",
                format!("a second line named `{}`", resolved.name),
            ));
        }
        lines.push(resolved);
    }
    let (nodes, joints, measured_line) = crate::veins_network::resolve_network(cx, v, &lines)?;
    in_the_tissue(cx, v, &lines, &nodes, tissue)?;
    pressed_without_a_field(cx, v, &nodes, tissue)?;
    Ok(Some(ResolvedVeins {
        blood,
        limb_angle_rad,
        output_interval_s,
        max_step_s,
        lines,
        nodes,
        joints,
        measured_line,
    }))
}

/// Every station of a line inside the tissue, and every sinus' centre, in the soft tissue of
/// the limb's exact geometry (a mesh file's limb is checked on its mesh, when the run locates
/// the stations): found here, `cuffsim check` names the point before a mesh is built.
fn in_the_tissue(
    cx: &Ctx<'_>,
    v: &VeinsSection,
    lines: &[VeinLine],
    nodes: &[VeinNode],
    tissue: &ResolvedTissue,
) -> Result<(), InputError> {
    let Some(fe) = tissue.fe().filter(|fe| fe.imported.is_none()) else {
        return Ok(());
    };
    let mm = |p: [f64; 3]| {
        format!(
            "({:.1}, {:.1}, {:.1}) mm",
            p[0] * 1e3,
            p[1] * 1e3,
            p[2] * 1e3
        )
    };
    for (given, line) in v.lines.iter().zip(lines) {
        if line.outside_tissue {
            continue;
        }
        let n = line.stations_m.len();
        if let Some(i) = (0..n).find(|&i| !fe.geometry.contains_m(line.stations_m[i])) {
            let s_m = (i as f64 + 0.5) * line.vein.length_m / n as f64;
            return Err(cx.err(
                given.points.span(),
                "veins.lines.points",
                format!(
                    "line `{}` leaves the tissue {:.1} mm from its distal end, at {}: keep it \
                     inside the skin, off the bone and the rods and between the limb's ends, or \
                     give `outside_tissue = true`",
                    line.name,
                    s_m * 1e3,
                    mm(line.stations_m[i])
                ),
            ));
        }
    }
    for given in &v.sinuses {
        let point = (nodes.iter())
            .find(|n| n.name == *given.name.get_ref())
            .and_then(|n| n.point_m);
        if let Some(p) = point.filter(|&p| !fe.geometry.contains_m(p)) {
            return Err(cx.err(
                given.point.as_ref().map_or(given.name.span(), |p| p.span()),
                "veins.sinuses.point",
                format!(
                    "sinus `{}`'s centre {} lies outside the tissue: keep it inside the skin, \
                     off the bone and the rods and between the limb's ends",
                    given.name.get_ref(),
                    mm(p)
                ),
            ));
        }
    }
    Ok(())
}

/// On a tissue without a field inside the limb (the lumped springs), which gives the lines and
/// the sinus' centres no pressure, every bladder must press a sinus of its own
/// (`veins.sinuses.bladder`): a bladder that squeezed the veins through the tissue would
/// otherwise be left out without a word.
fn pressed_without_a_field(
    cx: &Ctx<'_>,
    v: &VeinsSection,
    nodes: &[VeinNode],
    tissue: &ResolvedTissue,
) -> Result<(), InputError> {
    if tissue.fe().is_some() {
        return Ok(());
    }
    let Some(b) = (0..cx.n).find(|&b| !nodes.iter().any(|n| n.bladder == Some(b))) else {
        return Ok(());
    };
    let span = (v.sinuses.first()).map_or(v.lines[0].name.span(), |s| s.name.span());
    Err(cx.err(
        span,
        "veins.sinuses.bladder",
        format!(
            "the {} tissue has no stress inside the limb for the veins to read, so each bladder \
             must press a sinus directly (`bladder = {}`); bladder {} presses none (use model = \
             \"fe\" or \"axisymmetric\" for a sleeve on the limb)",
            tissue.model().name(),
            b + 1,
            b + 1
        ),
    ))
}

/// The table `[veins]` is in its own file: that file's `[veins]`, read and resolved there (its
/// errors name that file and its lines).
fn from_file(
    cx: &Ctx<'_>,
    here: &VeinsSection,
    file: &Sp<String>,
    tissue: &ResolvedTissue,
) -> Result<ResolvedVeins, InputError> {
    /// A file of one `[veins]` table.
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct VeinsFile {
        veins: VeinsSection,
    }
    let alone = here.blood_density.is_none()
        && here.blood_viscosity.is_none()
        && here.posture.is_none()
        && here.limb_angle.is_none()
        && here.stations.is_none()
        && here.output_interval.is_none()
        && here.max_step.is_none()
        && here.measured_line.is_none()
        && here.lines.is_empty()
        && here.junctions.is_empty()
        && here.sinuses.is_empty();
    if !alone {
        return Err(cx.err(
            file.span(),
            "veins.file",
            "the network comes from this file: give the other [veins] keys there, not here",
        ));
    }
    let path = crate::limb::relative_to_study(&cx.src.file, file.get_ref());
    let text = std::fs::read_to_string(&path).map_err(|e| {
        cx.err(
            file.span(),
            "veins.file",
            format!("cannot read {}: {e}", path.display()),
        )
    })?;
    let src = crate::error::Source::new(&path, text);
    let parsed: VeinsFile = toml::from_str(&src.text).map_err(|e| src.from_toml(&e))?;
    let there = Ctx {
        src: &src,
        n: cx.n,
        assets: cx.assets,
    };
    if let Some(nested) = &parsed.veins.file {
        return Err(there.err(
            nested.span(),
            "veins.file",
            "a network file holds the network itself, not another file's",
        ));
    }
    Ok(resolve_veins(&there, &Some(parsed.veins), tissue)?.expect("a [veins] table"))
}

/// The polyline of `line.points`, checked: at least two points of three lengths each, z
/// increasing (distal to proximal).
fn polyline(cx: &Ctx<'_>, line: &VeinLineInput) -> Result<Vec<[f64; 3]>, InputError> {
    let key = "veins.lines.points";
    let given = line.points.get_ref();
    if given.len() < 2 {
        return Err(cx.err(
            line.points.span(),
            key,
            format!("a line needs at least 2 points, found {}", given.len()),
        ));
    }
    let mut points = Vec::with_capacity(given.len());
    for (k, p) in given.iter().enumerate() {
        if p.len() != 3 {
            return Err(cx.err(
                line.points.span(),
                key,
                format!(
                    "point {} has {} lengths: expected (x, y, z)",
                    k + 1,
                    p.len()
                ),
            ));
        }
        let q = [p[0].si, p[1].si, p[2].si];
        if let Some(prev) = points.last().copied().map(|p: [f64; 3]| p[2])
            && !(q[2] > prev)
        {
            return Err(cx.err(
                line.points.span(),
                key,
                format!(
                    "points run from distal to proximal, so z must increase: point {} is at z = {} m after {} m",
                    k + 1,
                    q[2],
                    prev
                ),
            ));
        }
        points.push(q);
    }
    Ok(points)
}

/// The point at arc length `s` along `points`.
fn along(points: &[[f64; 3]], s: f64) -> [f64; 3] {
    let mut left = s;
    for w in points.windows(2) {
        let d = dist(w[0], w[1]);
        if left <= d || std::ptr::eq(w, points.windows(2).last().expect("two points")) {
            let t = (left / d).clamp(0.0, 1.0);
            return std::array::from_fn(|i| w[0][i] + t * (w[1][i] - w[0][i]));
        }
        left -= d;
    }
    points[points.len() - 1]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// K_p: given, or from the wall's modulus and thickness.
fn stiffness(cx: &Ctx<'_>, line: &VeinLineInput, radius_m: f64) -> Result<f64, InputError> {
    let key = "veins.lines.wall_stiffness";
    match (
        &line.wall_stiffness,
        &line.wall_modulus,
        &line.wall_thickness,
    ) {
        (Some(k), None, None) => cx.check(k, key, Bound::Positive),
        (None, Some(e), Some(h)) => {
            let e = cx.check(e, "veins.lines.wall_modulus", Bound::Positive)?;
            let h = cx.check(h, "veins.lines.wall_thickness", Bound::Open(0.0, radius_m))?;
            Ok(TubeLaw::bending_stiffness_pa(e, h, radius_m, 0.5))
        }
        (Some(k), _, _) => Err(cx.err(
            k.span(),
            key,
            "give wall_stiffness, or wall_modulus and wall_thickness, not both",
        )),
        (None, e, h) => Err(cx.err(
            e.as_ref()
                .map(|q| q.span())
                .or(h.as_ref().map(|q| q.span()))
                .unwrap_or(line.name.span()),
            key,
            "the tube law needs wall_stiffness (K_p), or wall_modulus and wall_thickness together",
        )),
    }
}

/// A line's valves: their law (open resistance and closed leak) and their positions along
/// the line, m of arc length.
fn valves(
    cx: &Ctx<'_>,
    line: &VeinLineInput,
    length_m: f64,
) -> Result<(ValveLaw, Vec<f64>), InputError> {
    let mmhg_s_ml = PA_PER_MMHG * 1e6;
    let valve = ValveLaw {
        open_resistance_pa_s_m3: cx.opt(
            &line.valve_resistance,
            "veins.lines.valve_resistance",
            Bound::Positive,
            0.01 * mmhg_s_ml,
        )?,
        leak_conductance_m3_s_pa: cx.opt(
            &line.valve_leak,
            "veins.lines.valve_leak",
            Bound::Positive,
            1e-3 / mmhg_s_ml,
        )?,
    };
    if valve.leak_conductance_m3_s_pa * valve.open_resistance_pa_s_m3 >= 1.0
        && let Some(l) = &line.valve_leak
    {
        return Err(cx.err(
            l.span(),
            "veins.lines.valve_leak",
            "a closed valve must leak less than an open one conducts (1 / valve_resistance)",
        ));
    }
    let mut valves_m = Vec::new();
    if let Some(vs) = &line.valves {
        for q in vs.get_ref() {
            if !(q.si > 0.0 && q.si < length_m) {
                return Err(cx.err(
                    vs.span(),
                    "veins.lines.valves",
                    format!("a valve at {} m lies outside the line: its arc length runs from 0 to {length_m:.4} m (ends excluded)", q.si),
                ));
            }
            valves_m.push(q.si);
        }
    }
    Ok((valve, valves_m))
}

/// One `[[veins.lines]]`: its polyline, tube law, valves and ends, checked by the flow model
/// itself, and its `stations` stations at the centres of equal lengths.
fn resolve_line(
    cx: &Ctx<'_>,
    line: &VeinLineInput,
    stations: usize,
    limb_angle_rad: f64,
) -> Result<VeinLine, InputError> {
    let name = line.name.get_ref().trim().to_string();
    if name.is_empty() || name.contains([',', '"', '\n', '.']) {
        return Err(cx.err(
            line.name.span(),
            "veins.lines.name",
            "a name of letters, digits, spaces, - or _",
        ));
    }
    if name == crate::veins_network::NETWORK_FIGURES {
        return Err(cx.err(
            line.name.span(),
            "veins.lines.name",
            format!(
                "`{name}` names the network's clinical figures in sweeps and optimisations: call the line something else"
            ),
        ));
    }
    let points_m = polyline(cx, line)?;
    let length_m: f64 = points_m.windows(2).map(|w| dist(w[0], w[1])).sum();
    let radius_m = cx.check(&line.radius, "veins.lines.radius", Bound::Positive)?;
    let mut law = TubeLaw::shapiro(radius_m, stiffness(cx, line, radius_m)?);
    law.n1 = cx.opt(
        &line.distension_exponent,
        "veins.lines.distension_exponent",
        Bound::Positive,
        law.n1,
    )?;
    law.n2 = cx.opt(
        &line.collapse_exponent,
        "veins.lines.collapse_exponent",
        Bound::Positive,
        law.n2,
    )?;
    let mmhg_s_ml = PA_PER_MMHG * 1e6;
    let (valve, valves_m) = valves(cx, line, length_m)?;
    let vein = Vein {
        length_m,
        law,
        valves_m,
        valve,
        incline: limb_angle_rad.sin() * (points_m[points_m.len() - 1][2] - points_m[0][2])
            / length_m,
        inlet: Inlet::Pressure {
            pressure_pa: cx.opt(
                &line.inlet_pressure,
                "veins.lines.inlet_pressure",
                Bound::Open(-1e5, 1e5),
                15.0 * PA_PER_MMHG,
            )?,
            resistance_pa_s_m3: cx.opt(
                &line.inlet_resistance,
                "veins.lines.inlet_resistance",
                Bound::Positive,
                11.0 * mmhg_s_ml,
            )?,
        },
        outlet: Outlet {
            pressure_pa: cx.opt(
                &line.outlet_pressure,
                "veins.lines.outlet_pressure",
                Bound::Open(-1e5, 1e5),
                8.0 * PA_PER_MMHG,
            )?,
            resistance_pa_s_m3: cx.opt(
                &line.outlet_resistance,
                "veins.lines.outlet_resistance",
                Bound::Positive,
                3.0 * mmhg_s_ml,
            )?,
        },
    };
    // The flow model's own checks (two valves on one cell's face, ...), at the line's name.
    cuffsim_veins::VeinFlow::try_new(vein.clone(), Blood::default(), stations, Default::default())
        .map_err(|e| {
            cx.err(
                line.name.span(),
                "veins.lines",
                format!("line `{name}`: {e}"),
            )
        })?;
    let stations_m = (0..stations)
        .map(|i| along(&points_m, (i as f64 + 0.5) * length_m / stations as f64))
        .collect();
    Ok(VeinLine {
        name,
        points_m,
        stations_m,
        vein,
        outside_tissue: line.outside_tissue.as_ref().is_some_and(|o| *o.get_ref()),
    })
}
