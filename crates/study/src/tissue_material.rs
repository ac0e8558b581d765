//! `tissue.material` and its constants: the linear material, or a hyperelastic law given by its
//! small-strain `youngs_modulus` and `poisson_ratio` or by its own constants (issue 17). The
//! same keys in `[tissue]` and in each `[[tissue.regions]]` entry, resolved by one function.
//!
//! Every law also yields its small-strain material (the same initial shear and bulk moduli,
//! `MaterialLaw::small_strain`): the linear compliance (`cuffsim compliance`, the tangent at the
//! undeformed state) and the choice of the mixed form use it, so a neo-Hookean study has the
//! linear study's compliance.

use crate::error::InputError;
use crate::resolve::{Bound, Ctx};
use crate::schema::{MaterialKeys, MaterialKind};
use crate::sections::bounds;
use cuffsim_fem::Material;
use cuffsim_fem::finite_strain::hyperelastic::{
    HyperelasticMaterial, MooneyRivlin, NeoHookean, Ogden,
};
use serde::ser::SerializeSeq;
use std::ops::Range;
use std::sync::Arc;

/// The large-strain material of an FE tissue: one law per region (one for cuffsim's own mesh,
/// in the imported mesh's region order otherwise).
#[derive(Debug, Clone)]
pub struct LargeStrainMaterial {
    /// The law of each region.
    pub regions: Vec<Arc<dyn HyperelasticMaterial>>,
}

impl LargeStrainMaterial {
    /// Each region's law name and constants, as resolved.json writes them.
    fn described(&self) -> Vec<(&'static str, Vec<(String, f64)>)> {
        self.regions
            .iter()
            .map(|m| (m.name(), m.constants()))
            .collect()
    }
}

impl PartialEq for LargeStrainMaterial {
    fn eq(&self, other: &Self) -> bool {
        self.described() == other.described()
    }
}

impl serde::Serialize for LargeStrainMaterial {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.regions.len()))?;
        for (name, constants) in self.described() {
            let mut map = serde_json::Map::new();
            map.insert("material".into(), name.into());
            for (k, v) in constants {
                map.insert(k, v.into());
            }
            seq.serialize_element(&map)?;
        }
        seq.end()
    }
}

/// A resolved material: the small-strain one, and the hyperelastic law (None: linear).
pub(crate) type Resolved = (Material, Option<Arc<dyn HyperelasticMaterial>>);

/// The keys each law may be given by: (its small-strain shape keys, its own constants).
fn law_keys(kind: MaterialKind) -> (&'static [&'static str], &'static [&'static str]) {
    match kind {
        MaterialKind::Linear => (&[], &[]),
        MaterialKind::NeoHookean => (&[], &["shear_modulus", "lame_lambda"]),
        MaterialKind::MooneyRivlin => (&["c01_share"], &["c10", "c01", "bulk_modulus"]),
        MaterialKind::Ogden => (
            &["ogden_alpha"],
            &["ogden_mu", "ogden_alpha", "bulk_modulus"],
        ),
    }
}

/// Which law a constant belongs to, for the error that names it.
fn owner(key: &str) -> &'static str {
    match key {
        "shear_modulus" | "lame_lambda" => "neo_hookean",
        "c10" | "c01" | "c01_share" => "mooney_rivlin",
        "ogden_mu" | "ogden_alpha" => "ogden",
        _ => "mooney_rivlin\" or \"ogden",
    }
}

/// The spans of the hyperelastic constants given, by key.
fn given(k: &MaterialKeys<'_>) -> Vec<(&'static str, Range<usize>)> {
    let spans = [
        ("shear_modulus", k.shear_modulus.as_ref().map(|v| v.span())),
        ("lame_lambda", k.lame_lambda.as_ref().map(|v| v.span())),
        ("c10", k.c10.as_ref().map(|v| v.span())),
        ("c01", k.c01.as_ref().map(|v| v.span())),
        ("c01_share", k.c01_share.as_ref().map(|v| v.span())),
        ("bulk_modulus", k.bulk_modulus.as_ref().map(|v| v.span())),
        ("ogden_mu", k.ogden_mu.as_ref().map(|v| v.span())),
        ("ogden_alpha", k.ogden_alpha.as_ref().map(|v| v.span())),
    ];
    spans
        .into_iter()
        .filter_map(|(key, span)| span.map(|s| (key, s)))
        .collect()
}

/// Resolve the material of `[tissue]` (`table` = "tissue", `base` None) or of a region entry
/// (`table` = "tissue.regions", `base` the tissue's, whose law the region takes and whose
/// small-strain constants it defaults to). `at` is where an error about the whole material
/// points (the `model` or `name` key).
pub(crate) fn resolve_material(
    cx: &Ctx<'_>,
    kind: MaterialKind,
    keys: &MaterialKeys<'_>,
    table: &str,
    at: Range<usize>,
    base: Option<&Resolved>,
) -> Result<Resolved, InputError> {
    let key = |k: &str| format!("{table}.{k}");
    let constants = given(keys);
    let (shape_keys, own_keys) = law_keys(kind);
    let law_name = format!("{kind:?}");
    if let Some((k, span)) = constants
        .iter()
        .find(|(k, _)| !shape_keys.contains(k) && !own_keys.contains(k))
    {
        return Err(cx.err(
            span.clone(),
            &key(k),
            format!(
                "belongs to material = \"{}\", not to material = \"{}\"",
                owner(k),
                snake(&law_name)
            ),
        ));
    }
    let small_given = keys.youngs_modulus.is_some() || keys.poisson_ratio.is_some();
    let own_given = constants
        .iter()
        .any(|(k, _)| own_keys.contains(k) && !shape_keys.contains(k));
    if small_given && own_given {
        let (k, span) = constants
            .iter()
            .find(|(k, _)| !shape_keys.contains(k))
            .expect("an own constant is given");
        return Err(cx.err(
            span.clone(),
            &key(k),
            "give the small-strain youngs_modulus and poisson_ratio, or the material's own \
             constants, not both",
        ));
    }
    if own_given
        && let Some((k, span)) = constants
            .iter()
            .find(|(k, _)| shape_keys.contains(k) && !own_keys.contains(k))
    {
        return Err(cx.err(
            span.clone(),
            &key(k),
            "shapes a material given by youngs_modulus and poisson_ratio: with the material's \
             own constants, leave it out",
        ));
    }
    let linear = |cx: &Ctx<'_>| small_strain(cx, keys, table, at.clone(), base.map(|b| b.0));
    // The small-strain material as given (so the compliance is the linear study's to the
    // bit), or the linearisation of the law's own constants.
    let (law, given_small): (Arc<dyn HyperelasticMaterial>, Option<Material>) = match kind {
        MaterialKind::Linear => return Ok((linear(cx)?, None)),
        _ if own_given => (own_constants(cx, kind, keys, table, at.clone())?, None),
        _ => {
            let m = linear(cx)?;
            let law = match base.and_then(|b| b.1.clone()) {
                // A region of the tissue's law without shape keys: the tissue's shape.
                Some(b) if constants.is_empty() => b.with_small_strain(&m),
                _ => from_small_strain(cx, kind, keys, table, &m)?,
            };
            (law, Some(m))
        }
    };
    law.check()
        .map_err(|e| cx.err(at.clone(), &key("material"), e.to_string()))?;
    let m = given_small.unwrap_or_else(|| law.small_strain());
    if !(m.youngs_modulus_pa > 0.0 && m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
        return Err(cx.err(
            at,
            &key("material"),
            format!(
                "its small-strain material (E = {} Pa, nu = {}) is not a physical one",
                m.youngs_modulus_pa, m.poisson_ratio
            ),
        ));
    }
    Ok((m, Some(law)))
}

/// `NeoHookean` as `neo_hookean`.
fn snake(camel: &str) -> String {
    let mut out = String::new();
    for (i, c) in camel.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

/// `youngs_modulus` and `poisson_ratio`, each required unless the region's base has it.
fn small_strain(
    cx: &Ctx<'_>,
    keys: &MaterialKeys<'_>,
    table: &str,
    at: Range<usize>,
    base: Option<Material>,
) -> Result<Material, InputError> {
    let key = |k: &str| format!("{table}.{k}");
    let e = match (keys.youngs_modulus, base) {
        (Some(e), _) => cx.check(e, &key("youngs_modulus"), bounds::YOUNGS_MODULUS)?,
        (None, Some(b)) => b.youngs_modulus_pa,
        (None, None) => {
            return Err(cx.err(
                at,
                &key("youngs_modulus"),
                "missing: the finite-element tissue needs E (or a hyperelastic material's own \
                 constants)",
            ));
        }
    };
    let nu = match (keys.poisson_ratio, base) {
        (Some(nu), _) => cx.check(nu, &key("poisson_ratio"), Bound::Open(-1.0, 0.5))?,
        (None, Some(b)) => b.poisson_ratio,
        (None, None) => {
            return Err(cx.err(
                at,
                &key("poisson_ratio"),
                "missing: the finite-element tissue needs nu (or a hyperelastic material's own \
                 constants)",
            ));
        }
    };
    Ok(Material {
        youngs_modulus_pa: e,
        poisson_ratio: nu,
    })
}

/// The law that linearises to `m`, with its shape keys (`c01_share`, one `ogden_alpha`).
fn from_small_strain(
    cx: &Ctx<'_>,
    kind: MaterialKind,
    keys: &MaterialKeys<'_>,
    table: &str,
    m: &Material,
) -> Result<Arc<dyn HyperelasticMaterial>, InputError> {
    let key = |k: &str| format!("{table}.{k}");
    Ok(match kind {
        MaterialKind::NeoHookean => Arc::new(NeoHookean::from_linear(m)),
        MaterialKind::MooneyRivlin => {
            let share = cx.opt(
                keys.c01_share,
                &key("c01_share"),
                Bound::Closed(0.0, 0.999),
                0.0,
            )?;
            Arc::new(MooneyRivlin::from_linear(m, share))
        }
        MaterialKind::Ogden => {
            let alpha = match keys.ogden_alpha {
                None => 2.0,
                Some(a) if a.get_ref().len() == 1 => a.get_ref()[0],
                Some(a) => {
                    return Err(cx.err(
                        a.span(),
                        &key("ogden_alpha"),
                        format!(
                            "with youngs_modulus, give one exponent (found {}): the split of the \
                             shear modulus between terms needs `ogden_mu` and `bulk_modulus`",
                            a.get_ref().len()
                        ),
                    ));
                }
            };
            Arc::new(Ogden {
                terms: vec![(m.mu(), alpha)],
                kappa_pa: cuffsim_fem::finite_strain::hyperelastic::bulk_modulus(m),
            })
        }
        MaterialKind::Linear => unreachable!("the linear material has no law"),
    })
}

/// The law from its own constants.
fn own_constants(
    cx: &Ctx<'_>,
    kind: MaterialKind,
    keys: &MaterialKeys<'_>,
    table: &str,
    at: Range<usize>,
) -> Result<Arc<dyn HyperelasticMaterial>, InputError> {
    let key = |k: &str| format!("{table}.{k}");
    let required = |v: Option<f64>, k: &str, what: &str| {
        v.ok_or_else(|| {
            cx.err(
                at.clone(),
                &key(k),
                format!(
                    "missing: material = \"{}\" needs {what}",
                    snake(&format!("{kind:?}"))
                ),
            )
        })
    };
    let value = |v: &Option<crate::schema::SpQ<crate::units::Pressure>>, k: &str, b: Bound| {
        v.as_ref().map(|v| cx.check(v, &key(k), b)).transpose()
    };
    let kappa = || {
        required(
            value(keys.bulk_modulus, "bulk_modulus", Bound::Positive)?,
            "bulk_modulus",
            "the bulk modulus kappa",
        )
    };
    Ok(match kind {
        MaterialKind::NeoHookean => Arc::new(NeoHookean {
            mu_pa: required(
                value(keys.shear_modulus, "shear_modulus", Bound::Positive)?,
                "shear_modulus",
                "the shear modulus mu",
            )?,
            lambda_pa: required(
                value(
                    keys.lame_lambda,
                    "lame_lambda",
                    Bound::Open(f64::MIN, f64::MAX),
                )?,
                "lame_lambda",
                "Lame's lambda",
            )?,
        }),
        MaterialKind::MooneyRivlin => Arc::new(MooneyRivlin {
            c10_pa: required(
                value(keys.c10, "c10", Bound::Open(f64::MIN, f64::MAX))?,
                "c10",
                "c10",
            )?,
            c01_pa: value(keys.c01, "c01", Bound::Open(f64::MIN, f64::MAX))?.unwrap_or(0.0),
            kappa_pa: kappa()?,
        }),
        MaterialKind::Ogden => {
            let mu = keys.ogden_mu.as_ref().ok_or_else(|| {
                cx.err(
                    at.clone(),
                    &key("ogden_mu"),
                    "missing: material = \"ogden\" with its own constants needs ogden_mu",
                )
            })?;
            let alpha = keys.ogden_alpha.as_ref().ok_or_else(|| {
                cx.err(
                    mu.span(),
                    &key("ogden_alpha"),
                    "missing: one exponent per ogden_mu term",
                )
            })?;
            if mu.get_ref().len() != alpha.get_ref().len() {
                return Err(cx.err(
                    alpha.span(),
                    &key("ogden_alpha"),
                    format!(
                        "{} exponents for {} ogden_mu terms",
                        alpha.get_ref().len(),
                        mu.get_ref().len()
                    ),
                ));
            }
            Arc::new(Ogden {
                terms: mu
                    .get_ref()
                    .iter()
                    .zip(alpha.get_ref())
                    .map(|(m, a)| (m.si, *a))
                    .collect(),
                kappa_pa: kappa()?,
            })
        }
        MaterialKind::Linear => unreachable!("the linear material has no constants of its own"),
    })
}
