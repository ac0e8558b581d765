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
