#!/usr/bin/env bash
# The Python package's tests, as a user would meet the package: a fresh virtual environment,
# the package installed with the README's one command, and pytest over python/tests against
# the release CLI that `cargo test --workspace --release` has just built (the Python run must
# equal its run bit for bit). The wheel's Rust is the workspace's, built in the same target
# folder and profile, so only the binding crate and PyO3 compile here.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/python-venv
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check "./python[test]"
CUFFSIM_BIN="$PWD/target/release/cuffsim" "$venv/bin/pytest" -q python/tests
