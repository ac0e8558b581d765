//! What the end-to-end tests of the binary share: the repository, running `cuffsim` in a
//! folder, and asserting success with its standard error shown.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Run the binary with `args` in `dir`.
pub fn cuffsim(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cuffsim"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

/// Assert a run succeeded, showing its exit code and standard error if not.
pub fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The bundled study `studies/NAME` on the coarse mesh, each (old line prefix, replacement
/// lines) replacing the first line starting with it.
pub fn bundled_coarse(name: &str, edits: &[(&str, &str)]) -> String {
    let text = std::fs::read_to_string(repo().join("studies").join(name))
        .unwrap()
        .replace("mesh = \"default\"", "mesh = \"coarse\"");
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for (prefix, new) in edits {
        let i = lines
            .iter()
            .position(|l| l.starts_with(prefix))
            .unwrap_or_else(|| panic!("no line starting with {prefix}"));
        lines[i] = new.to_string();
    }
    lines.join("\n") + "\n"
}

/// `cuffsim run FILE` in `dir` refused as bad input: exit code 2, `key` and `message` in its
/// error, and no output folder `never`; `case` names it in a failure. The error's text.
pub fn refused_run(dir: &Path, file: &str, key: &str, message: &str, case: &str) -> String {
    let out = cuffsim(&["run", file, "--no-rerun", "--out", "never"], dir);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{case}: {err}");
    assert!(err.contains(key) && err.contains(message), "{case}: {err}");
    assert!(!dir.join("never").exists(), "{case}");
    err
}

/// Write `text` to `dir/name`; its path as a string.
pub fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

/// A CSV file (cuffsim writes no quoted fields) as (header, rows of text cells).
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// Run `text` as `name` in `dir` (`cuffsim run`, quiet, no recording): its summary.json and
/// resolved.json.
pub fn run(dir: &Path, name: &str, text: &str) -> (serde_json::Value, serde_json::Value) {
    let file = write(dir, name, text);
    let out = dir.join(format!("out-{name}"));
    ok(&cuffsim(
        &[
            "run",
            &file,
            "--no-rerun",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ],
        dir,
    ));
    let read = |f: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join(f)).unwrap()).unwrap()
    };
    (read("summary.json"), read("resolved.json"))
}

/// The `[veins]` table of the bundled network file `studies/networks/NAME`.
pub fn network_table(name: &str) -> toml::Table {
    let text = std::fs::read_to_string(repo().join("studies/networks").join(name)).unwrap();
    let mut t: toml::Table = toml::from_str(&text).unwrap();
    t.remove("veins").unwrap().as_table().unwrap().clone()
}
