//! `[limb]` to a [`LimbGeometry`]: a parametric limb (radius or radius profile, and a
//! cross-section shape) or a limb surface file (OBJ/STL) sampled into a radius map.

use crate::assets::MeshEntry;
use crate::context::{Bound, Ctx};
use crate::schema::{LimbSection, SectionShape, SectionTable};
use crate::units::{Length, parse_with_unit};
use cuffsim_mesh::surface::{AxisChoice, SurfaceReport};
use cuffsim_mesh::{CrossSection, LimbGeometry};
use std::path::{Path, PathBuf};

/// The limb surface's axis: its principal axis, or `axis` (and `axis_point`) as given.
fn surface_axis(cx: &Ctx<'_>, l: &LimbSection) -> Result<AxisChoice, crate::error::InputError> {
    match (&l.axis, &l.axis_point) {
        (None, None) => Ok(AxisChoice::Principal),
        (None, Some(p)) => Err(cx.err(
            p.span(),
            "limb.axis_point",
            "given without `axis` (the principal axis runs through the centroid)",
        )),
        (Some(a), p) => {
            let d = a.get_ref();
            if d.len() != 3 || !d.iter().all(|c| c.is_finite()) || d.iter().all(|c| *c == 0.0) {
                return Err(cx.err(
                    a.span(),
                    "limb.axis",
                    "expected a nonzero direction [x, y, z] in the file's coordinates",
                ));
            }
            let point_m = match p {
                None => None,
                Some(p) if p.get_ref().len() == 3 => {
                    let v = p.get_ref();
                    Some([v[0].si, v[1].si, v[2].si])
                }
                Some(p) => {
                    return Err(cx.err(
                        p.span(),
                        "limb.axis_point",
                        "expected three lengths [x, y, z]",
                    ));
                }
            };
            Ok(AxisChoice::Given {
                direction: [d[0], d[1], d[2]],
                point_m,
            })
        }
    }
}

/// The parametric limb's radius profile, [z, r] pairs in m: one radius (a cylinder) or
/// `radius_profile`.
fn radius_profile(
    cx: &Ctx<'_>,
    l: &LimbSection,
) -> Result<Vec<[f64; 2]>, crate::error::InputError> {
    match (&l.radius, &l.radius_profile) {
        (Some(r), None) => Ok(vec![[0.0, cx.check(r, "limb.radius", Bound::Positive)?]]),
        (None, Some(p)) => {
            let pts: Vec<[f64; 2]> = p
                .get_ref()
                .iter()
                .map(|pair| match pair.as_slice() {
                    [z, r] => Ok([z.si, r.si]),
                    _ => Err(cx.err(p.span(), "limb.radius_profile", "expected [z, r] pairs, e.g. [[\"0 mm\", \"40 mm\"], [\"200 mm\", \"55 mm\"]]")),
                })
                .collect::<Result<_, _>>()?;
            let ok = !pts.is_empty()
                && pts.iter().all(|q| q[1] > 0.0 && q[0].is_finite())
                && pts.windows(2).all(|w| w[1][0] > w[0][0]);
            if !ok {
                return Err(cx.err(
                    p.span(),
                    "limb.radius_profile",
                    "needs z increasing and every radius > 0",
                ));
            }
            Ok(pts)
        }
        (Some(_), Some(p)) => Err(cx.err(
            p.span(),
            "limb.radius_profile",
            "give `radius` (a cylinder) or `radius_profile`, not both",
        )),
        (None, None) => Err(cx.src.error(
            "limb.radius",
            "missing: give the limb's `radius`, a `radius_profile`, or a `surface` file",
        )),
    }
}

/// The limb geometry (no bone yet) and, for a surface, what was read.
pub(crate) fn resolve_limb(
    cx: &Ctx<'_>,
    l: &LimbSection,
) -> Result<(LimbGeometry, Option<SurfaceReport>), crate::error::InputError> {
    if let Some(surface) = &l.surface {
        cx.refuse_given(
            "limb",
            &[
                ("radius", l.radius.as_ref().map(|v| v.span())),
                (
                    "radius_profile",
                    l.radius_profile.as_ref().map(|v| v.span()),
                ),
                ("length", l.length.as_ref().map(|v| v.span())),
            ],
            "comes from the surface file: give `surface` or the parametric limb, not both",
        )?;
        if l.section.is_some() {
            return Err(cx.err(
                surface.span(),
                "limb.section",
                "a surface has its own cross-sections: remove [limb.section]",
            ));
        }
        let unit_m = file_unit(
            cx,
            surface.span(),
            &l.surface_unit,
            "limb.surface_unit",
            "OBJ and STL files carry no unit; say what their coordinates are in, e.g. surface_unit = \"mm\"",
        )?;
        let axis = surface_axis(cx, l)?;
        let path = relative_to_study(&cx.src.file, surface.get_ref());
        let (map, report) = (cx.assets.surface(&path, unit_m, axis))
            .map_err(|e| cx.err(surface.span(), "limb.surface", e))?;
        let mut g = LimbGeometry::cylinder(report.radius_range_m[1], report.length_m, None);
        g.surface = Some(map);
        return Ok((g, Some(report)));
    }
    cx.refuse_given(
        "limb",
        &[
            ("surface_unit", l.surface_unit.as_ref().map(|v| v.span())),
            ("axis", l.axis.as_ref().map(|v| v.span())),
            ("axis_point", l.axis_point.as_ref().map(|v| v.span())),
        ],
        "belongs to a limb `surface`",
    )?;
    let Some(length) = &l.length else {
        return Err(cx.src.error(
            "limb.length",
            "missing: give the limb's `length` (or a `surface` file)",
        ));
    };
    let length = cx.check(length, "limb.length", Bound::Positive)?;
    let profile = radius_profile(cx, l)?;
    let mut g = LimbGeometry::tapered(profile, length, None);
    if let Some(t) = &l.section {
        g.section = section(cx, t)?;
    }
    Ok((g, None))
}

/// `[limb.section]` to rho(theta).
fn section(cx: &Ctx<'_>, t: &SectionTable) -> Result<CrossSection, crate::error::InputError> {
    let shape = *t.shape.get_ref();
    let base = CrossSection::circle();
    let need = |v: &Option<_>, key: &str, what: &str| {
        if v.is_none() {
            Err(cx.err(
                t.shape.span(),
                &format!("limb.section.{key}"),
                format!("missing: shape = \"{what}\" needs it"),
            ))
        } else {
            Ok(())
        }
    };
    let lobes_given = [
        ("lobe_height", t.lobe_height.as_ref().map(|v| v.span())),
        (
            "lobe_direction",
            t.lobe_direction.as_ref().map(|v| v.span()),
        ),
        ("lobe_spread", t.lobe_spread.as_ref().map(|v| v.span())),
        ("lobe_width", t.lobe_width.as_ref().map(|v| v.span())),
    ];
    if shape != SectionShape::TwoLobe {
        cx.refuse_given(
            "limb.section",
            &lobes_given,
            "belongs to shape = \"two_lobe\"",
        )?;
    }
    // The aspect: required by the ellipse, 1 unless given for two lobes, refused by the circle.
    let aspect = || {
        cx.opt(
            &t.aspect,
            "limb.section.aspect",
            Bound::OpenClosed(0.0, 4.0),
            1.0,
        )
    };
    match shape {
        SectionShape::Circle => {
            if let Some(a) = &t.aspect {
                return Err(cx.err(
                    a.span(),
                    "limb.section.aspect",
                    "a circle has no aspect: use shape = \"ellipse\"",
                ));
            }
            Ok(base)
        }
        SectionShape::Ellipse => {
            need(&t.aspect, "aspect", "ellipse")?;
            Ok(CrossSection {
                aspect: aspect()?,
                ..base
            })
        }
        SectionShape::TwoLobe => {
            need(&t.lobe_height, "lobe_height", "two_lobe")?;
            Ok(CrossSection {
                aspect: aspect()?,
                lobe_height: cx.opt(
                    &t.lobe_height,
                    "limb.section.lobe_height",
                    Bound::OpenClosed(0.0, 1.0),
                    0.0,
                )?,
                lobe_direction_rad: cx.opt(
                    &t.lobe_direction,
                    "limb.section.lobe_direction",
                    Bound::Closed(-10.0, 10.0),
                    base.lobe_direction_rad,
                )?,
                lobe_spread_rad: cx.opt(
                    &t.lobe_spread,
                    "limb.section.lobe_spread",
                    Bound::Closed(0.0, 3.0),
                    base.lobe_spread_rad,
                )?,
                lobe_width_rad: cx.opt(
                    &t.lobe_width,
                    "limb.section.lobe_width",
                    Bound::Open(0.0, 3.2),
                    base.lobe_width_rad,
                )?,
            })
        }
    }
}

/// The length unit of a geometry file's coordinates, in metres (`"mm"` is 1e-3): required,
/// since neither OBJ, STL nor MSH records one.
fn file_unit(
    cx: &Ctx<'_>,
    file_span: std::ops::Range<usize>,
    unit: &Option<crate::schema::Sp<String>>,
    key: &str,
    why: &str,
) -> Result<f64, crate::error::InputError> {
    let Some(unit) = unit else {
        return Err(cx.err(file_span, key, format!("missing: {why}")));
    };
    parse_with_unit::<Length>(&format!("1 {}", unit.get_ref()))
        .map_err(|e| cx.err(unit.span(), key, e))
}

/// A path in a study file, relative to the study file's folder.
pub(crate) fn relative_to_study(study_file: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        study_file
            .parent()
            .unwrap_or_else(|| Path::new("."))
            .join(p)
    }
}

/// `tissue.mesh_file` and `tissue.mesh_unit`, read (no materials yet).
pub(crate) fn imported_mesh(
    cx: &Ctx<'_>,
    t: &crate::schema::TissueSection,
) -> Result<Option<MeshEntry>, crate::error::InputError> {
    let Some(file) = &t.mesh_file else {
        if let Some(u) = &t.mesh_unit {
            return Err(cx.err(u.span(), "tissue.mesh_unit", "belongs to a `mesh_file`"));
        }
        if let Some(r) = (t.regions.iter())
            .find(|r| r.thickness.is_none() && r.radius.is_none() && r.course.is_none())
        {
            return Err(cx.err(
                r.name.span(),
                "tissue.regions",
                "on cuffsim's own mesh a region is a layer under the skin or a rod: give its \
                 `thickness` or its `radius` (or its `course`; or name a volume group of a \
                 `mesh_file`)",
            ));
        }
        return Ok(None);
    };
    if let Some(th) = t.regions.iter().find_map(|r| r.thickness.as_ref()) {
        return Err(cx.err(
            th.span(),
            "tissue.regions.thickness",
            "a mesh file's regions are its own volume groups: leave out `thickness`",
        ));
    }
    if let Some(r) = t.regions.iter().find_map(|r| r.radius.as_ref()) {
        return Err(cx.err(
            r.span(),
            "tissue.regions.radius",
            "a mesh file's regions are its own volume groups: leave out `radius`",
        ));
    }
    if let Some(c) = t.regions.iter().find_map(|r| r.course.as_ref()) {
        return Err(cx.err(
            c.span(),
            "tissue.regions.course",
            "a mesh file's regions are its own volume groups: leave out `course`",
        ));
    }
    let unit_m = file_unit(
        cx,
        file.span(),
        &t.mesh_unit,
        "tissue.mesh_unit",
        "say what the mesh file's coordinates are in, e.g. mesh_unit = \"m\"",
    )?;
    let path = relative_to_study(&cx.src.file, file.get_ref());
    let m =
        (cx.assets.gmsh(&path, unit_m)).map_err(|e| cx.err(file.span(), "tissue.mesh_file", e))?;
    if m.mesh.footprints != cx.n {
        return Err(cx.err(
            file.span(),
            "tissue.mesh_file",
            format!(
                "the mesh has {} bladder footprints (bladder_1 ...) but the study has {} bladders",
                m.mesh.footprints, cx.n
            ),
        ));
    }
    Ok(Some(m))
}
