//! The study-file reference, drawn from the schema's own source: every key of every table with
//! the kind of value it takes (its dimension, SI unit and accepted units), whether it is
//! required, and its doc comment (which states its default and range). `cuffsim keys` prints it
//! and `docs/guide/keys.md` is its output, so the reference and the schema cannot part: a test
//! also holds the keys read here against the ones the deserialiser accepts.
//!
//! The reader understands the schema's conventions, not Rust at large: `pub struct` tables with
//! `pub field: Type,` lines under their `///` docs, `#[serde(default)]`, snake_case enums, and
//! the fields the `material_table!` macro adds.

use crate::tissue_material::snake;
use crate::units::{self, Dimension};
use std::collections::BTreeMap;
use std::fmt::Write;

/// The schema sources of the study crate (the sweep and optimize crates pass their own too).
pub const STUDY_SCHEMA: &str = include_str!("schema.rs");

/// A line that closes a struct or an enum.
const CLOSE: &str = "}";

/// One key of a table.
#[derive(Debug, Clone, PartialEq)]
pub struct Key {
    /// Its name in the table.
    pub name: String,
    /// The Rust type it is read as.
    pub ty: String,
    /// Whether a file must give it.
    pub required: bool,
    /// Its doc comment, one line.
    pub doc: String,
}

/// A struct of the schema: a table.
#[derive(Debug, Clone, Default)]
struct Table {
    doc: String,
    keys: Vec<Key>,
}

/// The structs and enums of a set of schema sources.
#[derive(Debug, Default)]
pub struct Schema {
    tables: BTreeMap<String, Table>,
    enums: BTreeMap<String, Vec<String>>,
}

/// A table of a study file as the reference lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRef {
    /// `[a.b]` or `[[a.b]]`.
    pub header: String,
    /// Its dotted path (`tissue.regions`).
    pub path: String,
    /// The struct's doc comment.
    pub doc: String,
    /// Its keys that hold values (sub-tables are listed as tables of their own).
    pub keys: Vec<Key>,
}

impl Schema {
    /// Read the structs and enums of `sources`.
    pub fn parse(sources: &[&str]) -> Schema {
        let mut schema = Schema::default();
        for source in sources {
            schema.read(source);
        }
        schema
    }

    fn read(&mut self, source: &str) {
        let mut docs: Vec<String> = Vec::new();
        let (mut has_default, mut deserialized) = (false, false);
        let mut current: Option<(String, Table)> = None;
        let mut in_enum: Option<(String, Vec<String>)> = None;
        let mut macro_fields: Vec<Key> = Vec::new();
        let (mut in_macro, mut in_macro_table) = (false, false);
        for raw in source.lines() {
            let line = raw.trim();
            if line.starts_with("macro_rules! material_table") {
                in_macro = true;
                continue;
            }
            if line.starts_with("material_table!") {
                in_macro_table = true;
                continue;
            }
            if let Some(doc) = line.strip_prefix("///") {
                docs.push(doc.trim().to_string());
                continue;
            }
            if line.starts_with("#[serde(default") {
                has_default = true;
                continue;
            }
            if line.starts_with("#[derive(") && line.contains("Deserialize") {
                deserialized = true;
            }
            if line.starts_with("#[") || line.is_empty() {
                continue;
            }
            if let Some(rest) = line.strip_prefix("pub struct ") {
                let name = rest
                    .split_whitespace()
                    .next()
                    .unwrap_or_default()
                    .to_string();
                // Only what a file is read into is a table (not the resolved types beside it).
                let name = if deserialized {
                    name
                } else {
                    format!("!{name}")
                };
                current = Some((
                    name,
                    Table {
                        doc: docs.join(" "),
                        keys: Vec::new(),
                    },
                ));
            } else if let Some(rest) = line.strip_prefix("pub enum ") {
                let name = rest
                    .split(['<', ' '])
                    .next()
                    .unwrap_or_default()
                    .to_string();
                in_enum = Some((name, Vec::new()));
            } else if line.starts_with(CLOSE) {
                if let Some((name, mut table)) = current.take() {
                    if in_macro_table {
                        table.keys.extend(macro_fields.iter().cloned());
                    }
                    if !in_macro {
                        self.tables.insert(name, table);
                    }
                } else if let Some((name, variants)) = in_enum.take() {
                    self.enums.insert(name, variants);
                } else if in_macro_table {
                    in_macro_table = false;
                }
            } else if let Some(field) = line.strip_prefix("pub ").filter(|_| current.is_some()) {
                if let Some((name, ty)) = field.split_once(": ") {
                    let ty = ty.trim_end_matches(',').to_string();
                    let key = Key {
                        name: name.to_string(),
                        required: !ty.starts_with("Option<") && !has_default,
                        ty,
                        doc: docs.join(" "),
                    };
                    if in_macro {
                        macro_fields.push(key);
                    } else if let Some((_, t)) = current.as_mut() {
                        t.keys.push(key);
                    }
                }
            } else if let Some((_, variants)) = in_enum.as_mut() {
                let variant = (line.split(|c: char| !c.is_alphanumeric() && c != '_'))
                    .next()
                    .unwrap_or_default();
                if variant
                    .chars()
                    .next()
                    .is_some_and(|c| c.is_ascii_uppercase())
                {
                    variants.push(snake(variant));
                }
            } else if in_macro && line.starts_with("impl $name") {
                in_macro = false;
            }
            docs.clear();
            (has_default, deserialized) = (false, false);
        }
    }

    /// The tables of a file whose root struct is `root`, depth first in declaration order.
    pub fn tables(&self, root: &str) -> Vec<TableRef> {
        let mut out = Vec::new();
        self.walk(root, "", false, &mut out);
        out
    }

    fn walk(&self, name: &str, path: &str, array: bool, out: &mut Vec<TableRef>) {
        let Some(table) = self.tables.get(name) else {
            return;
        };
        let mut keys = Vec::new();
        let mut below = Vec::new();
        for key in &table.keys {
            let (inner, is_array) = table_type(&key.ty);
            if !key.ty.contains("toml::") && self.tables.contains_key(inner) {
                let sub = if path.is_empty() {
                    key.name.clone()
                } else {
                    format!("{path}.{}", key.name)
                };
                below.push((inner.to_string(), sub, is_array));
            } else {
                keys.push(key.clone());
            }
        }
        if !path.is_empty() {
            let header = if array {
                format!("[[{path}]]")
            } else {
                format!("[{path}]")
            };
            out.push(TableRef {
                header,
                path: path.to_string(),
                doc: table.doc.clone(),
                keys,
            });
        }
        for (inner, sub, is_array) in below {
            self.walk(&inner, &sub, is_array, out);
        }
    }

    /// What a value of type `ty` is, as a reader of the reference writes it.
    pub fn describe(&self, ty: &str) -> String {
        let ty = strip_path(ty.trim());
        if let Some(inner) = unwrap(ty, "Option") {
            return self.describe(inner);
        }
        if let Some(inner) = unwrap(ty, "Sp") {
            return self.describe(inner);
        }
        if let Some(inner) = unwrap(ty, "SpQ").or_else(|| unwrap(ty, "Quantity")) {
            return quantity(last_segment(inner));
        }
        if let Some(inner) = unwrap(ty, "PerQ") {
            return format!(
                "{}, one for all bladders or a list of one per bladder",
                quantity(last_segment(inner))
            );
        }
        if let Some(inner) = unwrap(ty, "Vec") {
            return format!("list of {}", self.describe(inner));
        }
        let name = last_segment(ty);
        if let Some(variants) = self.enums.get(name) {
            let words: Vec<String> = variants.iter().map(|v| format!("`\"{v}\"`")).collect();
            return format!("one of {}", words.join(", "));
        }
        match name {
            "String" => "text".into(),
            "i64" => "integer".into(),
            "f64" => "number".into(),
            "bool" => "`true` or `false`".into(),
            "Table" => "table of `path = value` (study keys)".into(),
            "Value" => "a value as the key takes it (a number, or a string with a unit)".into(),
            "Flow" => {
                "mass flow (kg/s; mg/s, g/s, ...) or standard volume flow (L/min, ...)".into()
            }
            "ShellReading" => "`\"series\"` or `\"laminated\"`".into(),
            "Formulation" => "`\"auto\"`, `\"displacement\"` or `\"mixed\"`".into(),
            "Precision" => "`\"double\"` or `\"mixed\"`".into(),
            other => format!("`{other}`"),
        }
    }

    /// The reference page: every table of each `(title, root)` file as Markdown.
    pub fn markdown(&self, files: &[(&str, &str)]) -> String {
        let mut s = String::new();
        for (title, root) in files {
            let _ = writeln!(s, "## {title}\n");
            for t in self.tables(root) {
                let _ = writeln!(s, "### `{}`\n\n{}\n", t.header, t.doc);
                if t.keys.is_empty() {
                    continue;
                }
                let _ = writeln!(s, "| key | value | required | meaning |\n|---|---|---|---|");
                for k in &t.keys {
                    let required = if k.required { "yes" } else { "no" };
                    let _ = writeln!(
                        s,
                        "| `{}` | {} | {required} | {} |",
                        k.name,
                        self.describe(&k.ty),
                        k.doc.replace('|', "\\|")
                    );
                }
                s.push('\n');
            }
        }
        s
    }
}

/// `Vec<X>` of a table is an array of tables; `Option<X>` and `Sp<...>` wrap either.
fn table_type(ty: &str) -> (&str, bool) {
    let mut t = ty.trim();
    let mut array = false;
    loop {
        if let Some(inner) = unwrap(strip_path(t), "Option").or_else(|| unwrap(t, "Sp")) {
            t = inner;
        } else if let Some(inner) = unwrap(strip_path(t), "Vec") {
            t = inner;
            array = true;
        } else {
            return (last_segment(strip_path(t)), array);
        }
    }
}

fn unwrap<'a>(ty: &'a str, wrapper: &str) -> Option<&'a str> {
    ty.strip_prefix(wrapper)?
        .strip_prefix('<')?
        .strip_suffix('>')
}

/// `a::b::C<D>` as `C<D>`.
fn strip_path(ty: &str) -> &str {
    let head = ty.find('<').map_or(ty, |i| &ty[..i]);
    head.rfind("::").map_or(ty, |i| &ty[i + 2..])
}

fn last_segment(ty: &str) -> &str {
    ty.rsplit("::").next().unwrap_or(ty)
}

/// A dimension by its type's name: what it is, its SI unit and the units a string may carry.
fn quantity(name: &str) -> String {
    fn of<D: Dimension>() -> String {
        let units: Vec<&str> = D::UNITS.iter().map(|u| u.0).collect();
        match (D::SI_UNIT, units.is_empty()) {
            ("", _) => D::NAME.to_string(),
            (si, true) => format!("{} ({si})", D::NAME),
            (si, false) => format!("{} ({si}; {})", D::NAME, units.join(", ")),
        }
    }
    match name {
        "Pressure" => of::<units::Pressure>(),
        "Length" => of::<units::Length>(),
        "Time" => of::<units::Time>(),
        "Area" => of::<units::Area>(),
        "Volume" => of::<units::Volume>(),
        "StiffnessPerArea" => of::<units::StiffnessPerArea>(),
        "DampingPerArea" => of::<units::DampingPerArea>(),
        "Temperature" => of::<units::Temperature>(),
        "Conductance" => of::<units::Conductance>(),
        "FlowPerPressure" => of::<units::FlowPerPressure>(),
        "Density" => of::<units::Density>(),
        "Viscosity" => of::<units::Viscosity>(),
        "HydraulicResistance" => of::<units::HydraulicResistance>(),
        "HydraulicConductance" => of::<units::HydraulicConductance>(),
        "GasConstant" => of::<units::GasConstant>(),
        "Angle" => of::<units::Angle>(),
        "Dimensionless" => of::<units::Dimensionless>(),
        "MassFlow" => of::<units::MassFlow>(),
        "VolumeFlow" => of::<units::VolumeFlow>(),
        other => format!("`{other}`"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schema_reads_into_tables_with_their_keys() {
        let schema = Schema::parse(&[STUDY_SCHEMA]);
        let tables = schema.tables("StudyFile");
        let air = tables.iter().find(|t| t.path == "air").unwrap();
        let names: Vec<&str> = air.keys.iter().map(|k| k.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "atmospheric_pressure",
                "gas_constant",
                "temperature",
                "polytropic_index",
                "reference_density"
            ]
        );
        let regions = tables.iter().find(|t| t.path == "tissue.regions").unwrap();
        assert_eq!(regions.header, "[[tissue.regions]]");
        assert!(regions.keys.iter().any(|k| k.name == "ogden_alpha"));
        assert!(
            schema
                .describe("PerQ<Length>")
                .starts_with("length (m; m, cm, mm")
        );
        assert!(
            schema
                .describe("Option<Sp<TissueKind>>")
                .contains("`\"axisymmetric\"`")
        );
    }
}
