#!/usr/bin/env python3
"""Run every bundled study and print a digest of every output file, so that a refactor can be
checked to leave the results bit-identical (docs/ARCHITECTURE.md, "Changing the code").

    cargo build --release
    python3 scripts/output-digest.py > before.txt      # on the old code
    python3 scripts/output-digest.py > after.txt       # on the new code
    diff before.txt after.txt                          # nothing: bit-identical

What it leaves out, because it changes from run to run whatever the code: the timings and the
version in the JSON files (keys listed in VOLATILE), the Rerun recordings (--no-rerun), and
the `.rrd` files. Every other byte of every file is hashed (SHA-256); a JSON file is hashed
after the volatile keys are removed and its numbers written back in Python's shortest
round-trip form, so the digest still sees every bit of every figure.

Options: `--only NAME` (a study file name, repeatable) runs a subset; `--keep DIR` keeps the
outputs there (default: a temporary folder removed afterwards).
"""

import argparse
import hashlib
import json
import pathlib
import shutil
import subprocess
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parent.parent
BINARY = REPO / "target" / "release" / "cuffsim"

# Keys whose values are timings, memory or the version: not results.
VOLATILE = {
    "wall_time_s", "version", "cuffsim_version", "assemble_s", "ordering_s", "symbolic_s",
    "numeric_s", "solve_s", "mesh_s", "peak_memory_mb", "factorisation_s", "cases_s", "wall_s",
    "stepping_s", "optimisation_s", "setup_s", "evaluation_s", "recording_s",
    # the large-strain model's offline stages (sweep.json and summary.json `large_strain`)
    "build_s", "offline_s", "basis_s", "first_fit_s", "final_fit_s", "projection_s",
    "training_s", "cycle_s",
    # mesh.json `mixed_precision`: the f32 factorisation's time
    "f32_numeric_s",
}


def scrub(value):
    if isinstance(value, dict):
        return {k: scrub(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [scrub(v) for v in value]
    return value


def digest(path: pathlib.Path) -> str:
    data = path.read_bytes()
    if path.suffix == ".json":
        data = json.dumps(scrub(json.loads(data)), sort_keys=True).encode()
    return hashlib.sha256(data).hexdigest()[:16]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", action="append", default=[])
    ap.add_argument("--keep")
    args = ap.parse_args()
    if not BINARY.exists():
        print(f"build first: cargo build --release ({BINARY} is missing)", file=sys.stderr)
        return 2
    out_root = pathlib.Path(args.keep) if args.keep else pathlib.Path(tempfile.mkdtemp())
    studies = sorted((REPO / "studies").glob("*.toml"))
    if args.only:
        studies = [s for s in studies if s.name in args.only]
    try:
        for study in studies:
            out = out_root / study.stem
            run = subprocess.run(
                [str(BINARY), "run", str(study), "--out", str(out), "--no-rerun", "--quiet"],
                capture_output=True, text=True, cwd=REPO,
            )
            print(f"# {study.name}: exit {run.returncode}")
            if run.returncode != 0:
                print(f"#   {run.stderr.strip().splitlines()[-1] if run.stderr else ''}")
                continue
            for f in sorted(p for p in out.rglob("*") if p.is_file() and p.suffix != ".rrd"):
                print(f"{study.stem}/{f.relative_to(out)} {digest(f)}")
    finally:
        if not args.keep:
            shutil.rmtree(out_root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
