//! The study-file reference (`docs/guide/keys.md`) against the schema: the page is what
//! `cuffsim keys` prints, and every table's keys on it are exactly those the study file's reader
//! accepts. The second half asks the reader itself: a study with an unknown key in a table is
//! refused with the list of that table's keys (serde's "expected one of"), and that list must
//! equal the page's keys and sub-tables of the table.

use crate::common::{cuffsim, repo, write};
use std::collections::{BTreeMap, BTreeSet};

const PAGE: &str = "docs/guide/keys.md";

/// A table on the page: its header (`[a.b]` or `[[a.b]]`) and its keys.
type PageTable = (String, BTreeSet<String>);

/// The page's tables by section (a section per kind of study file).
fn page_tables(page: &str) -> Vec<(String, Vec<PageTable>)> {
    let mut sections: Vec<(String, Vec<PageTable>)> = Vec::new();
    for line in page.lines() {
        if let Some(title) = line.strip_prefix("## ") {
            sections.push((title.to_string(), Vec::new()));
        } else if let Some(h) = line.strip_prefix("### `") {
            let tables = &mut sections.last_mut().expect("a section").1;
            tables.push((h.trim_end_matches('`').to_string(), BTreeSet::new()));
        } else if let Some(row) = line.strip_prefix("| `") {
            let key = row.split('`').next().unwrap().to_string();
            let tables = &mut sections.last_mut().expect("a section").1;
            tables.last_mut().expect("a table").1.insert(key);
        }
    }
    sections
}

/// A table's path from its header.
fn path_of(header: &str) -> &str {
    header.trim_matches(|c| c == '[' || c == ']')
}

/// What the page says the reader accepts in table `path`: its keys and the names of the
/// tables directly below it ("" is the file's top level).
fn accepted_on_page(tables: &[PageTable], path: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for (header, keys) in tables {
        let p = path_of(header);
        if p == path {
            names.extend(keys.iter().cloned());
        }
        let parent = p.rsplit_once('.').map_or("", |(a, _)| a);
        if parent == path && p != path {
            names.insert(p.rsplit('.').next().unwrap().to_string());
        }
    }
    names
}

/// The keys serde lists after "expected" in an unknown-field error.
fn expected_keys(stderr: &str) -> BTreeSet<String> {
    let after = stderr
        .split("unknown field `zzz_unknown`")
        .nth(1)
        .unwrap_or_else(|| panic!("not an unknown-field error: {stderr}"));
    let line = after.lines().next().unwrap();
    line.split('`')
        .skip(1)
        .step_by(2)
        .map(String::from)
        .collect()
}

/// `base` with the key `zzz_unknown` in table `header` (appended as a new table when the file
/// has none of that name).
fn with_unknown_key(base: &str, header: &str) -> String {
    if header.is_empty() {
        return format!("{base}\n[zzz_unknown]\nx = 1\n");
    }
    let mut lines: Vec<String> = base.lines().map(String::from).collect();
    match lines.iter().position(|l| l.trim() == header) {
        Some(i) => lines.insert(i + 1, "zzz_unknown = 1".into()),
        None => lines.extend([String::new(), header.to_string(), "zzz_unknown = 1".into()]),
    }
    lines.join("\n") + "\n"
}

#[test]
fn the_keys_page_is_what_cuffsim_keys_prints() {
    let dir = tempfile::tempdir().unwrap();
    let out = cuffsim(&["keys"], dir.path());
    assert!(out.status.success());
    let printed = String::from_utf8(out.stdout).unwrap();
    let path = repo().join(PAGE);
    if std::env::var_os("CUFFSIM_BLESS").is_some() {
        std::fs::write(&path, &printed).unwrap();
    }
    let page = std::fs::read_to_string(&path).unwrap();
    assert!(
        page == printed,
        "{PAGE} is not what `cuffsim keys` prints: regenerate it with \
         `cargo run --release -- keys > {PAGE}` (or CUFFSIM_BLESS=1 on this test)"
    );
}

#[test]
fn every_table_on_the_keys_page_lists_exactly_the_keys_the_reader_accepts() {
    let page = std::fs::read_to_string(repo().join(PAGE)).unwrap();
    let sections = page_tables(&page);
    assert_eq!(sections.len(), 3, "simulate, sweep, optimize");
    // Each kind's tables are asked of a bundled study of that kind.
    let bases = [
        "paper-phantom-lumped.toml",
        "paper-fig10-a.toml",
        "optimise-gradient.toml",
    ];
    let dir = tempfile::tempdir().unwrap();
    let mut checked = BTreeMap::new();
    for ((title, tables), base) in sections.iter().zip(bases) {
        let text = std::fs::read_to_string(repo().join("studies").join(base)).unwrap();
        let headers = std::iter::once(String::new()).chain(tables.iter().map(|t| t.0.clone()));
        for header in headers {
            let file = write(dir.path(), base, &with_unknown_key(&text, &header));
            let out = cuffsim(&["check", &file], dir.path());
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{title} {header}: {stderr}");
            let accepted = expected_keys(&stderr);
            let on_page = accepted_on_page(tables, path_of(&header));
            assert_eq!(
                on_page, accepted,
                "{title}, table `{header}`: the page against the reader"
            );
            checked.insert(format!("{title} {header}"), accepted.len());
        }
    }
    // The three files' top levels and every table of each.
    assert_eq!(
        checked.len(),
        3 + sections.iter().map(|s| s.1.len()).sum::<usize>()
    );
}
