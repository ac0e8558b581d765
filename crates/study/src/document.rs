//! A study document (the TOML table of a study file) addressed by parameter paths: writing a
//! value at `table.key`, `table.key[k]` or `table[k].key` (bladder k), the bladder a path names,
//! and the text of a value. Sweeps and the optimiser write their trial values with it.

/// One segment of a path: a key, and a bladder number for `key[k]`.
fn segments(path: &str) -> Result<Vec<(String, Option<usize>)>, String> {
    path.split('.')
        .map(|seg| {
            let seg = seg.trim();
            if let Some((name, rest)) = seg.split_once('[') {
                let k = rest
                    .strip_suffix(']')
                    .and_then(|i| i.trim().parse::<usize>().ok())
                    .ok_or_else(|| {
                        format!("`{seg}`: an index is written `key[k]` with k = 1, 2, ...")
                    })?;
                if k == 0 {
                    return Err(format!("`{seg}`: bladders are numbered from 1"));
                }
                Ok((name.trim().to_string(), Some(k)))
            } else if seg.is_empty() {
                Err("an empty segment".into())
            } else {
                Ok((seg.to_string(), None))
            }
        })
        .collect()
}

/// The bladder number a path names (`bladders[2].key` or `table.key[2]`), if any.
pub fn bladder_index(path: &str) -> Result<Option<usize>, String> {
    let indices: Vec<usize> = segments(path)?.iter().filter_map(|(_, k)| *k).collect();
    match indices.as_slice() {
        [] => Ok(None),
        [k] => Ok(Some(*k)),
        _ => Err(format!("`{path}`: at most one bladder index")),
    }
}

/// The path without its bladder index, segments trimmed: `bladders[2].h0` and
/// `bladders.h0[2]` are both `bladders.h0`.
pub fn without_index(path: &str) -> String {
    path.split('.')
        .map(|seg| seg.split('[').next().unwrap_or("").trim())
        .collect::<Vec<_>>()
        .join(".")
}

/// Set `path` to `value` in the study table. `table.key` replaces the key (for every bladder if
/// it is a per-bladder key); `table.key[k]` or `table[k].key` sets bladder k's entry of a
/// per-bladder list, expanding a single value to one per bladder first. Tables are created
/// when missing; whether the key exists in the schema is for the study resolution to say.
pub fn set_path(
    doc: &mut toml::Table,
    path: &str,
    value: toml::Value,
    bladders: usize,
) -> Result<(), String> {
    let segs = segments(path)?;
    if segs.len() < 2 {
        return Err(format!("`{path}`: a path is `table.key`"));
    }
    // The one index of the path, wherever it is written.
    let indices: Vec<usize> = segs.iter().filter_map(|(_, k)| *k).collect();
    if indices.len() > 1 {
        return Err(format!("`{path}`: at most one bladder index"));
    }
    let index = indices.first().copied();
    let mut table = doc;
    for (name, _) in &segs[..segs.len() - 1] {
        let entry = table
            .entry(name.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{path}`: `{name}` is not a table"))?;
    }
    let key = &segs[segs.len() - 1].0;
    match index {
        None => {
            table.insert(key.clone(), value);
        }
        Some(k) => {
            if k > bladders {
                return Err(format!("`{path}`: the study has {bladders} bladders"));
            }
            let current = table.get(key).cloned().ok_or_else(|| {
                format!("`{path}`: the base study has no `{key}` for the other bladders")
            })?;
            let mut list = match current {
                toml::Value::Array(a) => a,
                single => vec![single; bladders],
            };
            if list.len() != bladders {
                return Err(format!(
                    "`{path}`: the base study's `{key}` has {} entries for {bladders} bladders",
                    list.len()
                ));
            }
            list[k - 1] = value;
            table.insert(key.clone(), toml::Value::Array(list));
        }
    }
    Ok(())
}

/// The value at `path` in the study table, as [`set_path`] addresses it: `table.key`, or
/// bladder k's entry (`table.key[k]`, `table[k].key`) of a per-bladder list or the single value
/// every bladder shares. None: the document does not give the key (its default applies).
pub fn get_path<'a>(doc: &'a toml::Table, path: &str) -> Result<Option<&'a toml::Value>, String> {
    let segs = segments(path)?;
    if segs.len() < 2 {
        return Err(format!("`{path}`: a path is `table.key`"));
    }
    let index = bladder_index(path)?;
    let mut table = doc;
    for (name, _) in &segs[..segs.len() - 1] {
        match table.get(name) {
            None => return Ok(None),
            Some(toml::Value::Table(t)) => table = t,
            Some(_) => return Err(format!("`{path}`: `{name}` is not a table")),
        }
    }
    let value = table.get(&segs[segs.len() - 1].0);
    Ok(match (value, index) {
        (Some(toml::Value::Array(list)), Some(k)) => list.get(k - 1),
        (value, _) => value,
    })
}

/// The text of a number or a string value (as the units parser reads it); None for other
/// kinds.
pub fn value_text(v: &toml::Value) -> Option<String> {
    match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(f) => Some(f.to_string()),
        _ => None,
    }
}

/// A base study with a file's `set = { path = value, ... }` written in (a sweep's or an
/// optimiser's fixed overrides), resolved next to `base_file`: the edited document and its
/// study. An error names `key` (`sweep.set`) at `set` in `src`, with the study's own message.
pub fn apply_set(
    src: &crate::error::Source,
    set: &crate::schema::Sp<toml::Table>,
    key: &str,
    base_file: &std::path::Path,
    base_doc: &mut toml::Table,
    bladders: usize,
    assets: &crate::assets::Assets,
) -> Result<crate::resolve::ResolvedStudy, crate::error::InputError> {
    for (p, v) in set.get_ref() {
        set_path(base_doc, p, v.clone(), bladders).map_err(|e| src.error_at(set.span(), key, e))?;
    }
    let text = toml::to_string(base_doc).expect("a TOML table serialises");
    crate::resolve_str_with(base_file, &text, assets)
        .map_err(|e| src.error_at(set.span(), key, format!("{} (at {})", e.message, e.key)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc() -> toml::Table {
        "[bladders]\ncount = 3\nwall_stiffness = \"1e6 Pa/m\"\n[tissue]\nstiffness = [1.0, 2.0, 3.0]\n"
            .parse()
            .unwrap()
    }

    #[test]
    fn whole_keys_single_bladders_and_new_tables() {
        let mut d = doc();
        set_path(&mut d, "bladders.wall_stiffness", "2e6 Pa/m".into(), 3).unwrap();
        assert_eq!(d["bladders"]["wall_stiffness"].as_str(), Some("2e6 Pa/m"));
        set_path(&mut d, "bladders[2].wall_stiffness", "5e6 Pa/m".into(), 3).unwrap();
        let list = d["bladders"]["wall_stiffness"].as_array().unwrap();
        assert_eq!(list.len(), 3);
        assert_eq!(list[1].as_str(), Some("5e6 Pa/m"));
        assert_eq!(list[0].as_str(), Some("2e6 Pa/m"));
        set_path(&mut d, "tissue.stiffness[3]", 9.0.into(), 3).unwrap();
        assert_eq!(d["tissue"]["stiffness"][2].as_float(), Some(9.0));
        set_path(&mut d, "orifice.diameter", "1 mm".into(), 3).unwrap();
        assert_eq!(d["orifice"]["diameter"].as_str(), Some("1 mm"));
    }

    #[test]
    fn index_stripping() {
        assert_eq!(
            without_index("bladders[2].wall_stiffness"),
            "bladders.wall_stiffness"
        );
        assert_eq!(without_index("schedule.mass_flow[3]"), "schedule.mass_flow");
    }

    #[test]
    fn bad_paths_say_why() {
        let mut d = doc();
        for (path, words) in [
            ("bladders", "table.key"),
            ("bladders[0].wall_stiffness", "from 1"),
            ("bladders[4].wall_stiffness", "3 bladders"),
            ("bladders.count.x", "not a table"),
            ("bladders[1].initial_thickness", "no `initial_thickness`"),
            ("bladders[x].h0", "key[k]"),
        ] {
            let e = set_path(&mut d, path, 1.0.into(), 3).unwrap_err();
            assert!(e.contains(words), "{path}: {e}");
        }
    }
}
