//! `[tissue]`: the lumped springs, or the finite-element limb (3D or axisymmetric, cuffsim's
//! mesh or a Gmsh file), each key checked where it belongs.

use crate::context::{Bound, Ctx};
use crate::error::InputError;
use crate::schema::*;
use crate::sections::{Band, bounds};
use crate::tissue_material::{Resolved, resolve_material};
use cuffsim_fem::{EndCondition, Supports};
use cuffsim_mesh::gmsh::ImportedMesh;
use cuffsim_mesh::{Bone, Footprint, LimbGeometry, Preset, Sector};
use cuffsim_tissue::{
    FeTissue, ImportedTissue, LargeStrainMaterial, LumpedTissue, NamedRegion, ResolvedTissue,
};
use std::sync::Arc;

fn end_support(v: &Option<Sp<EndSupport>>) -> EndCondition {
    match v.as_ref().map(|v| *v.get_ref()) {
        None | Some(EndSupport::Sliding) => EndCondition::Sliding,
        Some(EndSupport::Free) => EndCondition::Free,
        Some(EndSupport::Clamped) => EndCondition::Clamped,
    }
}

/// `[tissue]` on the limb `shape` under the bands `bands`, with the Gmsh mesh of
/// `tissue.mesh_file` if it names one.
pub(crate) fn resolve_tissue(
    cx: &Ctx<'_>,
    t: &TissueSection,
    shape: &LimbGeometry,
    bands: &[Band],
    imported: Option<Arc<ImportedMesh>>,
) -> Result<ResolvedTissue, InputError> {
    let model = *t.model.get_ref();
    refuse_misplaced(cx, t, model)?;
    if model == TissueKind::Lumped {
        return resolve_lumped(cx, t).map(ResolvedTissue::Lumped);
    }
    resolve_fe(cx, t, model, shape, bands, imported).map(ResolvedTissue::finite_element)
}

/// Refuse the keys that belong to another model than `model` (and cuffsim's mesher's keys
/// beside a mesh file).
fn refuse_misplaced(cx: &Ctx<'_>, t: &TissueSection, model: TissueKind) -> Result<(), InputError> {
    if let Some(file) = &t.mesh_file {
        if model != TissueKind::Fe {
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
                ("bone_course", t.bone_course.as_ref().map(|v| v.span())),
            ],
            "belongs to cuffsim's mesher: the mesh file has its own elements and bone",
        )?;
    }
    let lumped_only: [(&str, bool); 2] = [
        ("stiffness", t.stiffness.is_some()),
        ("damping", t.damping.is_some()),
    ];
    let fe_only: [(&str, bool); 23] = [
        ("regions", !t.regions.is_empty()),
        ("material", t.material.is_some()),
        ("shear_modulus", t.shear_modulus.is_some()),
        ("lame_lambda", t.lame_lambda.is_some()),
        ("c10", t.c10.is_some()),
        ("c01", t.c01.is_some()),
        ("c01_share", t.c01_share.is_some()),
        ("bulk_modulus", t.bulk_modulus.is_some()),
        ("ogden_mu", t.ogden_mu.is_some()),
        ("ogden_alpha", t.ogden_alpha.is_some()),
        ("load_range", t.load_range.is_some()),
        ("youngs_modulus", t.youngs_modulus.is_some()),
        ("poisson_ratio", t.poisson_ratio.is_some()),
        ("retardation_time", t.retardation_time.is_some()),
        ("mesh", t.mesh.is_some()),
        ("formulation", t.formulation.is_some()),
        ("factor_precision", t.factor_precision.is_some()),
        ("element_size", t.element_size.is_some()),
        ("bone_radius", t.bone_radius.is_some()),
        ("bone_offset", t.bone_offset.is_some()),
        ("bone_course", t.bone_course.is_some()),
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
    if model == TissueKind::Lumped {
        misplaced(&fe_only, "a finite-element")
    } else {
        misplaced(&lumped_only, "a lumped")
    }
}

/// The lumped tissue: K_s and C_s per bladder.
fn resolve_lumped(cx: &Ctx<'_>, t: &TissueSection) -> Result<LumpedTissue, InputError> {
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
    Ok(LumpedTissue {
        stiffness_pa_m: cx.per_q(stiffness, "tissue.stiffness", bounds::TISSUE_STIFFNESS)?,
        damping_pa_s_m: cx
            .opt_per_q(&t.damping, "tissue.damping", bounds::TISSUE_DAMPING)?
            .unwrap_or_else(|| vec![0.0; cx.n]),
    })
}

/// Lengths from a list of `len`.
fn lengths(
    cx: &Ctx<'_>,
    v: &Sp<Vec<crate::units::Quantity<crate::units::Length>>>,
    key: &str,
    len: usize,
) -> Result<Vec<f64>, InputError> {
    if v.get_ref().len() == len {
        Ok(v.get_ref().iter().map(|q| q.si).collect::<Vec<f64>>())
    } else {
        Err(cx.err(
            v.span(),
            key,
            format!("expected {len} lengths, found {}", v.get_ref().len()),
        ))
    }
}

/// A bone's or a rod's course from its rows (z, radius, x offset, y offset): at least two,
/// each of four lengths, z increasing and every radius positive.
fn course(
    cx: &Ctx<'_>,
    rows: &Sp<Vec<Vec<crate::units::Quantity<crate::units::Length>>>>,
    key: &str,
) -> Result<cuffsim_mesh::Course, InputError> {
    let given = rows.get_ref();
    let bad = |why: String| Err(cx.err(rows.span(), key, why));
    if given.len() < 2 {
        return bad(format!(
            "a course needs at least 2 rows (z, radius, x offset, y offset), found {} (a straight one is a radius and an offset)",
            given.len()
        ));
    }
    let mut knots: cuffsim_mesh::Course = Vec::with_capacity(given.len());
    for (k, row) in given.iter().enumerate() {
        let [z, radius, x, y] = row.as_slice() else {
            return bad(format!(
                "row {} has {} lengths: expected (z, radius, x offset, y offset)",
                k + 1,
                row.len()
            ));
        };
        if !(radius.si > 0.0) {
            return bad(format!("row {}: the radius must be > 0 m", k + 1));
        }
        if let Some(&(prev, _)) = knots.last()
            && !(z.si > prev)
        {
            return bad(format!(
                "the rows run along the limb, so z must increase: row {} at z = {} m after {} m",
                k + 1,
                z.si,
                prev
            ));
        }
        let section = Bone {
            radius_m: radius.si,
            offset_m: [x.si, y.si],
        };
        knots.push((z.si, section));
    }
    Ok(knots)
}

/// Refuse the keys of the other kind of material: a retardation time on a large-strain
/// tissue, a load range on the linear one.
fn refuse_other_materials_keys(
    cx: &Ctx<'_>,
    t: &TissueSection,
    kind: MaterialKind,
) -> Result<(), InputError> {
    if kind != MaterialKind::Linear
        && let Some(r) = &t.retardation_time
    {
        return Err(cx.err(
            r.span(),
            "tissue.retardation_time",
            "belongs to the linear material: the large-strain tissue is elastic",
        ));
    }
    if kind == MaterialKind::Linear
        && let Some(r) = &t.load_range
    {
        return Err(cx.err(
            r.span(),
            "tissue.load_range",
            "belongs to a large-strain material (neo_hookean, mooney_rivlin, ogden): the linear tissue answers any load",
        ));
    }
    Ok(())
}

/// The axisymmetric model needs a round limb, full bands and a centred, straight bone.
fn check_axisymmetric(
    cx: &Ctx<'_>,
    t: &TissueSection,
    shape: &LimbGeometry,
    bands: &[Band],
    bone: Option<cuffsim_mesh::Bone>,
) -> Result<(), InputError> {
    if !shape.is_round() {
        return Err(cx.err(
            t.model.span(),
            "tissue.model",
            "the axisymmetric model needs a round limb (no [limb.section], no surface): use model = \"fe\"",
        ));
    }
    if bands.iter().any(|b| b.sector_rad.is_some())
        || bone.is_some_and(|b| b.offset_m != [0.0, 0.0])
        || t.bone_course.is_some()
    {
        return Err(cx.err(
            t.model.span(),
            "tissue.model",
            "the axisymmetric model needs full bands and a centred, straight bone: use model = \"fe\"",
        ));
    }
    Ok(())
}

/// The named vein points, m.
fn vein_points(cx: &Ctx<'_>, t: &TissueSection) -> Result<Vec<(String, [f64; 3])>, InputError> {
    let mut veins = Vec::new();
    for v in &t.veins {
        let p = lengths(cx, &v.position, "tissue.veins.position", 3)?;
        veins.push((v.name.get_ref().clone(), [p[0], p[1], p[2]]));
    }
    Ok(veins)
}

/// The finite-element tissue.
fn resolve_fe(
    cx: &Ctx<'_>,
    t: &TissueSection,
    model: TissueKind,
    shape: &LimbGeometry,
    bands: &[Band],
    imported: Option<Arc<ImportedMesh>>,
) -> Result<FeTissue, InputError> {
    let kind = t
        .material
        .as_ref()
        .map_or(MaterialKind::Linear, |m| *m.get_ref());
    let base = resolve_material(
        cx,
        kind,
        &t.material_keys(),
        "tissue",
        t.material.as_ref().map_or(t.model.span(), |m| m.span()),
        None,
    )?;
    let material = base.0;
    refuse_other_materials_keys(cx, t, kind)?;
    let load_range_pa = (t.load_range.as_ref())
        .map(|r| cx.check(r, "tissue.load_range", Bound::Positive))
        .transpose()?;
    let retardation_s = cx.opt(
        &t.retardation_time,
        "tissue.retardation_time",
        bounds::RETARDATION_TIME,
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
    let (geometry, supports) = bone_and_supports(cx, t, shape, imported.as_deref())?;
    let bone = geometry.bone;
    let axisymmetric = model == TissueKind::Axisymmetric;
    if axisymmetric {
        check_axisymmetric(cx, t, shape, bands, bone)?;
    }
    let footprints = footprints(cx, bands, imported.as_deref());
    let (geometry, layers) = skin_layers(cx, t, kind, geometry, &base)?;
    let (geometry, rods) = rods(cx, t, kind, geometry, &base)?;
    let layer_laws = (layers.iter().chain(&rods)).map(|l| l.1.1.clone());
    let (imported, laws) = match imported {
        None => (
            None,
            std::iter::once(base.1.clone()).chain(layer_laws).collect(),
        ),
        Some(mesh) => {
            let regions = region_materials(cx, t, kind, &mesh.region_names, &base)?;
            let materials = regions.iter().map(|r| r.0).collect();
            let laws: Vec<_> = regions.into_iter().map(|r| r.1).collect();
            (Some(ImportedTissue { materials, mesh }), laws)
        }
    };
    let large_strain = laws
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .map(|regions| LargeStrainMaterial { regions });
    if let Some(f) = &t.formulation
        && *f.get_ref() == cuffsim_fem::Formulation::Mixed
    {
        let all = imported.as_ref().map_or_else(
            || {
                let layers = layers.iter().chain(&rods).map(|l| l.1.0);
                std::iter::once(material).chain(layers).collect()
            },
            |i| i.materials.clone(),
        );
        cuffsim_fem::small_strain::mixed::check_mixed_materials(&all)
            .map_err(|e| cx.err(f.span(), "tissue.formulation", e.to_string()))?;
    }
    let veins = vein_points(cx, t)?;
    Ok(FeTissue {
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
        factor_precision: (t.factor_precision.as_ref())
            .map_or_else(Default::default, |p| *p.get_ref()),
        preset: if t.element_size.is_some() {
            None
        } else {
            Some(preset)
        },
        supports,
        veins,
        imported,
        skin_layers: (layers.into_iter())
            .map(|(name, (material, _))| NamedRegion { name, material })
            .collect(),
        rods: (rods.into_iter())
            .map(|(name, (material, _))| NamedRegion { name, material })
            .collect(),
        load_range_pa,
        large_strain,
    })
}

/// The layers under the skin of cuffsim's own mesh: `[[tissue.regions]]` entries with a
/// `thickness`, from the skin inward, each a material of its own (resolved as an imported
/// region's, from the tissue's), their thicknesses on the geometry for the mesher. (A mesh
/// file's regions have none: `limb::imported_mesh` refuses a thickness there.)
fn skin_layers(
    cx: &Ctx<'_>,
    t: &TissueSection,
    kind: MaterialKind,
    geometry: LimbGeometry,
    base: &Resolved,
) -> Result<(LimbGeometry, Vec<(String, Resolved)>), InputError> {
    let mut layers: Vec<(String, Resolved)> = Vec::new();
    let mut thicknesses = Vec::new();
    for r in t.regions.iter().filter(|r| r.thickness.is_some()) {
        let name = r.name.get_ref();
        cx.refuse_given(
            "tissue.regions",
            &[
                ("radius", r.radius.as_ref().map(|v| v.span())),
                ("course", r.course.as_ref().map(|v| v.span())),
            ],
            &format!(
                "region `{name}` is a layer (it has a `thickness`): a rod has a `radius` (or a \
                 `course`) instead"
            ),
        )?;
        if layers.iter().any(|l| l.0 == *name) {
            return Err(cx.err(
                r.name.span(),
                "tissue.regions.name",
                format!("region `{name}` is listed twice"),
            ));
        }
        if *t.model.get_ref() != TissueKind::Fe {
            return Err(cx.err(
                r.name.span(),
                "tissue.regions",
                "layers under the skin are meshed in 3D only: use model = \"fe\"",
            ));
        }
        let th = r.thickness.as_ref().expect("filtered");
        thicknesses.push(cx.check(th, "tissue.regions.thickness", Bound::Positive)?);
        let resolved = region_material(cx, kind, r, base)?;
        layers.push((name.clone(), resolved));
    }
    if layers.is_empty() {
        return Ok((geometry, layers));
    }
    let geometry = LimbGeometry {
        skin_layers_m: thicknesses,
        ..geometry
    };
    geometry.validate().map_err(|e| {
        let span = t.regions[0].thickness.as_ref().expect("a layer").span();
        cx.err(span, "tissue.regions.thickness", e.to_string())
    })?;
    Ok((geometry, layers))
}

/// The stiff rods of cuffsim's own mesh: `[[tissue.regions]]` entries with a `radius` (and
/// an `offset`), each a material of its own (resolved as a layer's), on the geometry for the
/// mesher after the layers (so their regions follow the layers'). Each is checked on the limb
/// as it is added, so an error names the rod at fault.
fn rods(
    cx: &Ctx<'_>,
    t: &TissueSection,
    kind: MaterialKind,
    mut geometry: LimbGeometry,
    base: &Resolved,
) -> Result<(LimbGeometry, Vec<(String, Resolved)>), InputError> {
    let mut rods: Vec<(String, Resolved)> = Vec::new();
    for r in &t.regions {
        let name = r.name.get_ref();
        let (key, span) = match (&r.radius, &r.course) {
            (Some(radius), None) => ("tissue.regions.radius", radius.span()),
            (None, Some(c)) => ("tissue.regions.course", c.span()),
            (Some(radius), Some(_)) => {
                return Err(cx.err(
                    radius.span(),
                    "tissue.regions.radius",
                    format!("region `{name}` is a rod of a `radius` or of a `course`, not both"),
                ));
            }
            (None, None) => {
                if let Some(o) = &r.offset {
                    return Err(cx.err(
                        o.span(),
                        "tissue.regions.offset",
                        "given without `radius`",
                    ));
                }
                continue;
            }
        };
        if *t.model.get_ref() != TissueKind::Fe {
            return Err(cx.err(span, key, "a rod is meshed in 3D only: use model = \"fe\""));
        }
        if rods.iter().any(|l| l.0 == *name) {
            return Err(cx.err(
                r.name.span(),
                "tissue.regions.name",
                format!("region `{name}` is listed twice"),
            ));
        }
        let (section, knots) = rod_section(cx, r)?;
        geometry.rods.push(section);
        if !knots.is_empty() {
            let j = geometry.rods.len() - 1;
            geometry.rod_courses.resize(j, Vec::new());
            geometry.rod_courses.push(knots);
        }
        geometry.validate().map_err(|e| {
            let why = format!("region `{name}`: {e}");
            cx.err(span, key, why)
        })?;
        rods.push((name.clone(), region_material(cx, kind, r, base)?));
    }
    Ok((geometry, rods))
}

/// A rod's section (at its first knot, if it has a course) and its course (empty: straight),
/// from its `radius` and `offset` or its `course`.
fn rod_section(
    cx: &Ctx<'_>,
    r: &RegionMaterial,
) -> Result<(Bone, cuffsim_mesh::Course), InputError> {
    if let Some(c) = &r.course {
        if let Some(o) = &r.offset {
            let why = "given with `course`, which sets the rod's offset at every height";
            return Err(cx.err(o.span(), "tissue.regions.offset", why));
        }
        let knots = course(cx, c, "tissue.regions.course")?;
        return Ok((knots[0].1, knots));
    }
    let radius = r.radius.as_ref().expect("a rod has a radius or a course");
    let offset = (r.offset.as_ref())
        .map(|o| lengths(cx, o, "tissue.regions.offset", 2))
        .transpose()?
        .unwrap_or(vec![0.0, 0.0]);
    let section = Bone {
        radius_m: cx.check(radius, "tissue.regions.radius", Bound::Positive)?,
        offset_m: [offset[0], offset[1]],
    };
    Ok((section, Vec::new()))
}

/// The bone of cuffsim's mesh (checked on the limb) and the supports: without a bone an end
/// must be clamped.
fn bone_and_supports(
    cx: &Ctx<'_>,
    t: &TissueSection,
    shape: &LimbGeometry,
    imported: Option<&ImportedMesh>,
) -> Result<(LimbGeometry, Supports), InputError> {
    let bone_course = match &t.bone_course {
        None => Vec::new(),
        Some(c) => {
            cx.refuse_given(
                "tissue",
                &[
                    ("bone_radius", t.bone_radius.as_ref().map(|v| v.span())),
                    ("bone_offset", t.bone_offset.as_ref().map(|v| v.span())),
                ],
                "given with `bone_course`, which sets the bone's radius and offset at every height",
            )?;
            course(cx, c, "tissue.bone_course")?
        }
    };
    let bone = match &t.bone_radius {
        None if !bone_course.is_empty() => Some(bone_course[0].1),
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
                .map(|o| lengths(cx, o, "tissue.bone_offset", 2))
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
        bone_course,
        ..shape.clone()
    };
    geometry.validate().map_err(|e| match &t.bone_course {
        Some(c) => cx.err(c.span(), "tissue.bone_course", e.to_string()),
        None => cx.err(t.model.span(), "tissue.bone_radius", e.to_string()),
    })?;
    let supports = Supports {
        bone_fixed: true,
        bottom: end_support(&t.bottom_end),
        top: end_support(&t.top_end),
    };
    let has_bone = match imported {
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
    Ok((geometry, supports))
}

/// The bladders' footprints on the skin, in bladder order. An imported mesh's footprints:
/// each one's z range on the skin, all round (used to say which bladder is above a vein; the
/// loads come from the mesh's own faces).
fn footprints(cx: &Ctx<'_>, bands: &[Band], imported: Option<&ImportedMesh>) -> Vec<Footprint> {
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
    let footprints: Vec<Footprint> = match imported {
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
    footprints
}

/// A `[[tissue.regions]]` entry's material, its keys over the tissue's.
fn region_material(
    cx: &Ctx<'_>,
    kind: MaterialKind,
    r: &RegionMaterial,
    base: &Resolved,
) -> Result<Resolved, InputError> {
    resolve_material(
        cx,
        kind,
        &r.material_keys(),
        "tissue.regions",
        r.name.span(),
        Some(base),
    )
}

/// One material per region of an imported mesh: `[[tissue.regions]]` entries by name, the
/// tissue's own material for the rest. Every entry must name a region of the mesh, once.
fn region_materials(
    cx: &Ctx<'_>,
    t: &TissueSection,
    kind: MaterialKind,
    names: &[String],
    base: &Resolved,
) -> Result<Vec<Resolved>, InputError> {
    let mut out = vec![base.clone(); names.len()];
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
        out[k] = region_material(cx, kind, r, base)?;
    }
    Ok(out)
}
