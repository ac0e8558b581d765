//! `tissue.material` and its constants: the linear material, or a hyperelastic law given by its
//! small-strain `youngs_modulus` and `poisson_ratio` or by its own constants. The
//! same keys in `[tissue]` and in each `[[tissue.regions]]` entry, resolved by one function.
//!
//! Every law also yields its small-strain material (the same initial shear and bulk moduli,
//! `MaterialLaw::small_strain`): the linear compliance (`cuffsim compliance`, the tangent at the
//! undeformed state) and the choice of the mixed form use it, so a neo-Hookean study has the
//! linear study's compliance.

use crate::context::{Bound, Ctx};
use crate::error::InputError;
use crate::schema::{MaterialKeys, MaterialKind};
use crate::sections::bounds;
use cuffsim_fem::Material;
use cuffsim_fem::finite_strain::hyperelastic::{
    HyperelasticMaterial, MooneyRivlin, NeoHookean, Ogden,
};
use std::ops::Range;
use std::sync::Arc;

/// A resolved material: the small-strain one, and the hyperelastic law (None: linear).
pub(crate) type Resolved = (Material, Option<Arc<dyn HyperelasticMaterial>>);

/// A hyperelastic law as a study file gives it: its keys, and how it is built from them. A
/// new law is its `HyperelasticMaterial` (`fem::finite_strain::hyperelastic`), its
/// `MaterialKind` and its constants' keys (`schema.rs`), and one entry of [`LAWS`].
struct Law {
    /// Its `tissue.material` value.
    kind: MaterialKind,
    /// The keys that shape the law when it is given by its small-strain `youngs_modulus` and
    /// `poisson_ratio`.
    shape_keys: &'static [&'static str],
    /// Its own constants (a shape key may be one too).
    own_keys: &'static [&'static str],
    /// The law that linearises to the small-strain material, with its shape keys.
    from_small_strain: fn(&Given<'_>, &Material) -> LawResult,
    /// The law from its own constants.
    from_own: fn(&Given<'_>) -> LawResult,
}

type LawResult = Result<Arc<dyn HyperelasticMaterial>, InputError>;

/// The hyperelastic laws a study can name, each with its keys and builders.
const LAWS: [Law; 3] = [
    Law {
        kind: MaterialKind::NeoHookean,
        shape_keys: &[],
        own_keys: &["shear_modulus", "lame_lambda"],
        from_small_strain: |_, m| Ok(Arc::new(NeoHookean::from_linear(m))),
        from_own: neo_hookean_own,
    },
    Law {
        kind: MaterialKind::MooneyRivlin,
        shape_keys: &["c01_share"],
        own_keys: &["c10", "c01", "bulk_modulus"],
        from_small_strain: mooney_rivlin_from_small_strain,
        from_own: mooney_rivlin_own,
    },
    Law {
        kind: MaterialKind::Ogden,
        shape_keys: &["ogden_alpha"],
        own_keys: &["ogden_mu", "ogden_alpha", "bulk_modulus"],
        from_small_strain: ogden_from_small_strain,
        from_own: ogden_own,
    },
];

/// The entry of `kind` (None: the linear material, which has no law).
fn law_of(kind: MaterialKind) -> Option<&'static Law> {
    LAWS.iter().find(|l| l.kind == kind)
}

/// The keys each law may be given by: (its small-strain shape keys, its own constants).
fn law_keys(kind: MaterialKind) -> (&'static [&'static str], &'static [&'static str]) {
    law_of(kind).map_or((&[], &[]), |l| (l.shape_keys, l.own_keys))
}

/// Which law a constant belongs to, for the error that names it (every law that takes it:
/// `mooney_rivlin" or "ogden`).
fn owner(key: &str) -> String {
    let owners: Vec<String> = (LAWS.iter())
        .filter(|l| l.shape_keys.contains(&key) || l.own_keys.contains(&key))
        .map(|l| snake(&format!("{:?}", l.kind)))
        .collect();
    owners.join("\" or \"")
}

/// A material table's constants as one law reads them, with where its errors point.
struct Given<'a> {
    cx: &'a Ctx<'a>,
    keys: &'a MaterialKeys<'a>,
    /// `tissue` or `tissue.regions`.
    table: &'a str,
    /// Where an error about the whole material points.
    at: Range<usize>,
    /// The law's `tissue.material` value.
    name: String,
}

impl Given<'_> {
    fn key(&self, k: &str) -> String {
        format!("{}.{k}", self.table)
    }

    /// A constant the law needs: missing is an error naming `what`.
    fn required(&self, v: Option<f64>, k: &str, what: &str) -> Result<f64, InputError> {
        v.ok_or_else(|| {
            self.cx.err(
                self.at.clone(),
                &self.key(k),
                format!("missing: material = \"{}\" needs {what}", self.name),
            )
        })
    }

    /// A pressure constant, if given, held to `bound`.
    fn pressure(
        &self,
        v: &Option<crate::schema::SpQ<crate::units::Pressure>>,
        k: &str,
        bound: Bound,
    ) -> Result<Option<f64>, InputError> {
        v.as_ref()
            .map(|v| self.cx.check(v, &self.key(k), bound))
            .transpose()
    }

    /// `bulk_modulus`, required.
    fn kappa(&self) -> Result<f64, InputError> {
        self.required(
            self.pressure(self.keys.bulk_modulus, "bulk_modulus", Bound::Positive)?,
            "bulk_modulus",
            "the bulk modulus kappa",
        )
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
    let Some(entry) = law_of(kind) else {
        return Ok((linear(cx)?, None));
    };
    let given = Given {
        cx,
        keys,
        table,
        at: at.clone(),
        name: snake(&law_name),
    };
    // The small-strain material as given (so the compliance is the linear study's to the
    // bit), or the linearisation of the law's own constants.
    let (law, given_small): (Arc<dyn HyperelasticMaterial>, Option<Material>) = if own_given {
        ((entry.from_own)(&given)?, None)
    } else {
        let m = linear(cx)?;
        let law = match base.and_then(|b| b.1.clone()) {
            // A region of the tissue's law without shape keys: the tissue's shape.
            Some(b) if constants.is_empty() => b.with_small_strain(&m),
            _ => (entry.from_small_strain)(&given, &m)?,
        };
        (law, Some(m))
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
pub(crate) fn snake(camel: &str) -> String {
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

/// Mooney-Rivlin linearising to `m`, c01 carrying `c01_share` of the shear modulus.
fn mooney_rivlin_from_small_strain(g: &Given<'_>, m: &Material) -> LawResult {
    let share = g.cx.opt(
        g.keys.c01_share,
        &g.key("c01_share"),
        Bound::Closed(0.0, 0.999),
        0.0,
    )?;
    Ok(Arc::new(MooneyRivlin::from_linear(m, share)))
}

/// A one-term Ogden law linearising to `m`, with exponent `ogden_alpha` (default 2).
fn ogden_from_small_strain(g: &Given<'_>, m: &Material) -> LawResult {
    let alpha = match g.keys.ogden_alpha {
        None => 2.0,
        Some(a) if a.get_ref().len() == 1 => a.get_ref()[0],
        Some(a) => {
            return Err(g.cx.err(
                a.span(),
                &g.key("ogden_alpha"),
                format!(
                    "with youngs_modulus, give one exponent (found {}): the split of the \
                     shear modulus between terms needs `ogden_mu` and `bulk_modulus`",
                    a.get_ref().len()
                ),
            ));
        }
    };
    Ok(Arc::new(Ogden {
        terms: vec![(m.mu(), alpha)],
        kappa_pa: cuffsim_fem::finite_strain::hyperelastic::bulk_modulus(m),
    }))
}

/// Neo-Hooke from `shear_modulus` and `lame_lambda`.
fn neo_hookean_own(g: &Given<'_>) -> LawResult {
    let any = Bound::Open(f64::MIN, f64::MAX);
    Ok(Arc::new(NeoHookean {
        mu_pa: g.required(
            g.pressure(g.keys.shear_modulus, "shear_modulus", Bound::Positive)?,
            "shear_modulus",
            "the shear modulus mu",
        )?,
        lambda_pa: g.required(
            g.pressure(g.keys.lame_lambda, "lame_lambda", any)?,
            "lame_lambda",
            "Lame's lambda",
        )?,
    }))
}

/// Mooney-Rivlin from `c10`, `c01` (default 0) and `bulk_modulus`.
fn mooney_rivlin_own(g: &Given<'_>) -> LawResult {
    let any = Bound::Open(f64::MIN, f64::MAX);
    Ok(Arc::new(MooneyRivlin {
        c10_pa: g.required(g.pressure(g.keys.c10, "c10", any)?, "c10", "c10")?,
        c01_pa: g.pressure(g.keys.c01, "c01", any)?.unwrap_or(0.0),
        kappa_pa: g.kappa()?,
    }))
}

/// Ogden from `ogden_mu`, `ogden_alpha` (one per term) and `bulk_modulus`.
fn ogden_own(g: &Given<'_>) -> LawResult {
    let mu = g.keys.ogden_mu.as_ref().ok_or_else(|| {
        g.cx.err(
            g.at.clone(),
            &g.key("ogden_mu"),
            "missing: material = \"ogden\" with its own constants needs ogden_mu",
        )
    })?;
    let alpha = g.keys.ogden_alpha.as_ref().ok_or_else(|| {
        g.cx.err(
            mu.span(),
            &g.key("ogden_alpha"),
            "missing: one exponent per ogden_mu term",
        )
    })?;
    if mu.get_ref().len() != alpha.get_ref().len() {
        return Err(g.cx.err(
            alpha.span(),
            &g.key("ogden_alpha"),
            format!(
                "{} exponents for {} ogden_mu terms",
                alpha.get_ref().len(),
                mu.get_ref().len()
            ),
        ));
    }
    Ok(Arc::new(Ogden {
        terms: (mu.get_ref().iter())
            .zip(alpha.get_ref())
            .map(|(m, a)| (m.si, *a))
            .collect(),
        kappa_pa: g.kappa()?,
    }))
}
