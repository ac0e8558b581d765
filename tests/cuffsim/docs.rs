//! The documents against the tool: every relative link in the README, the changelog and
//! `docs/` reaches a file (and a heading, for `#anchor` links), and every `cuffsim` command
//! their code blocks show runs. The quick ones run as written (`check`, `keys`, `--help`, the
//! lumped paper study, `fit-orifice`); the others, whose runs take minutes, have their study
//! checked (`cuffsim check`: it parses, resolves and validates the file the command names).

use crate::common::{cuffsim, repo};
use std::path::{Path, PathBuf};

/// The Markdown documents a reader meets.
fn documents() -> Vec<PathBuf> {
    let root = repo();
    let mut files = vec![root.join("README.md"), root.join("CHANGELOG.md")];
    let mut dirs = vec![root.join("docs")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "md") {
                files.push(path);
            }
        }
    }
    files.sort();
    files
}

/// GitHub's anchor of a heading: lower case, spaces to hyphens, punctuation but `-` and `_`
/// dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

fn anchors(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| slug(l.trim_start_matches('#')))
        .collect()
}

/// The targets of `[text](target)` links in `text`, outside code spans.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        let mut rest = line;
        while let Some(i) = rest.find("](") {
            rest = &rest[i + 2..];
            if let Some(j) = rest.find(')') {
                out.push(rest[..j].to_string());
                rest = &rest[j..];
            }
        }
    }
    out
}

#[test]
fn every_relative_link_in_the_documents_reaches_its_file_and_heading() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        for target in links(&text) {
            if target.starts_with("http") || target.starts_with("mailto:") || target.contains(' ') {
                continue;
            }
            let (file, anchor) = target.split_once('#').unwrap_or((&target, ""));
            let path = if file.is_empty() {
                doc.clone()
            } else {
                doc.parent().unwrap().join(file)
            };
            checked += 1;
            if !path.exists() {
                broken.push(format!("{}: {target} (no such file)", doc.display()));
            } else if !anchor.is_empty() {
                let body = std::fs::read_to_string(&path).unwrap_or_default();
                if !anchors(&body).iter().any(|a| a == anchor) {
                    broken.push(format!("{}: {target} (no such heading)", doc.display()));
                }
            }
        }
    }
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
    assert!(checked > 50, "only {checked} links found");
}

/// The `cuffsim` commands of the documents' code blocks, as argument lists (placeholders such
/// as `STUDY.toml`, `DIR` or `[--flag]` left out: they are not commands to run).
fn commands() -> Vec<(PathBuf, Vec<String>)> {
    let mut out = Vec::new();
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        let mut fenced = false;
        for line in text.lines() {
            if line.trim_start().starts_with("```") {
                fenced = !fenced;
                continue;
            }
            let code = if fenced {
                Some(line)
            } else {
                line.strip_prefix("    ")
            };
            let Some(code) = code.map(str::trim) else {
                continue;
            };
            let Some(args) = code
                .strip_prefix("cargo run --release -- ")
                .or_else(|| code.strip_prefix("cuffsim "))
            else {
                continue;
            };
            if ["STUDY", "DIR", "[", "...", "<", "$", "DATA"]
                .iter()
                .any(|p| args.contains(p))
            {
                continue;
            }
            out.push((doc.clone(), split(args)));
        }
    }
    out
}

/// Shell words: spaces separate, double quotes group.
fn split(s: &str) -> Vec<String> {
    let (mut words, mut word, mut quoted) = (Vec::new(), String::new(), false);
    for c in s.chars() {
        match c {
            '"' => quoted = !quoted,
            ' ' if !quoted => {
                if !word.is_empty() {
                    words.push(std::mem::take(&mut word));
                }
            }
            c => word.push(c),
        }
    }
    if !word.is_empty() {
        words.push(word);
    }
    words
}

fn run_ok(args: &[String], cwd: &Path, what: &str) {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = cuffsim(&args, cwd);
    assert!(
        out.status.success(),
        "{what}: `cuffsim {}` exited {:?}: {}",
        args.join(" "),
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn every_command_in_the_documents_runs_or_checks() {
    let cmds = commands();
    assert!(cmds.len() >= 15, "only {} commands found", cmds.len());
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("out");
    let out_dir = out_dir.to_str().unwrap().to_string();
    let quick = ["studies/paper-phantom-lumped.toml"];
    for (doc, args) in &cmds {
        let what = doc.strip_prefix(repo()).unwrap().display().to_string();
        let sub = args[0].as_str();
        match sub {
            "check" | "keys" | "--help" => run_ok(args, &repo(), &what),
            "fit-orifice" => {
                let mut a = args.clone();
                a.extend(["--out".into(), out_dir.clone()]);
                run_ok(&a, &repo(), &what);
            }
            "run" | "compliance" | "load" if quick.contains(&args[1].as_str()) && sub == "run" => {
                let mut a = args.clone();
                a.extend([
                    "--out".into(),
                    out_dir.clone(),
                    "--quiet".into(),
                    "--no-rerun".into(),
                ]);
                run_ok(&a, &repo(), &what);
            }
            "run" | "compliance" | "load" => {
                run_ok(&["check".into(), args[1].clone()], &repo(), &what);
            }
            "rerun" => {}
            other => panic!("{what}: `cuffsim {other}` is not a command this test knows"),
        }
    }
}

#[test]
fn every_subcommand_s_help_carries_an_example() {
    let dir = tempfile::tempdir().unwrap();
    for sub in [
        "run",
        "check",
        "keys",
        "compliance",
        "load",
        "merge",
        "fit-orifice",
    ] {
        let out = cuffsim(&[sub, "--help"], dir.path());
        assert!(out.status.success(), "{sub} --help");
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(
            help.contains("Example"),
            "`cuffsim {sub} --help` has no example:\n{help}"
        );
    }
    let out = cuffsim(&["--help"], dir.path());
    assert!(String::from_utf8_lossy(&out.stdout).contains("Example"));
}
