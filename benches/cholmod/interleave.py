#!/usr/bin/env python3
"""faer's numeric factorisation against CHOLMOD's on the same matrix, in interleaved pairs, and
the median ratio (this machine's speed drifts, so the two alternate).

    cc -O2 -I/usr/include/suitesparse benches/cholmod/compare.c -lcholmod -lsuitesparseconfig \
       -o /tmp/cholmod-compare                       # Debian: libsuitesparse-dev, and
                                                     # libopenblas0-pthread for CHOLMOD's BLAS
    cargo build --release
    python3 benches/cholmod/interleave.py STUDY.toml [--pairs 3] [--ordering metis]

STUDY.toml is a simulate study with an FE tissue (for the displacement-form matrix, one with
`formulation = "displacement"`). Each pair runs `cuffsim compliance` (faer: `numeric_s` and
`factor_values` of mesh.json) and then CHOLMOD on the matrix the first run exported. Prints each
pair and the median of faer / CHOLMOD.
"""

import argparse
import json
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parents[2]
CUFFSIM = REPO / "target" / "release" / "cuffsim"


def faer(study, out, matrix=None):
    cmd = [str(CUFFSIM), "compliance", str(study), "--out", str(out)]
    if matrix:
        cmd += ["--export-matrix", str(matrix)]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return json.loads((out / "mesh.json").read_text())["solve"]


def cholmod(binary, matrix, ordering):
    text = subprocess.run([binary, str(matrix), ordering], check=True, capture_output=True,
                          text=True).stdout
    numeric = float(re.search(r"numeric ([0-9.]+) s", text).group(1))
    stored = int(re.search(r"stored values \(xsize\) ([0-9]+)", text).group(1))
    return numeric, stored, text.strip()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("study")
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--ordering", default="metis")
    ap.add_argument("--cholmod", default="/tmp/cholmod-compare")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        matrix = tmp / "K.mtx"
        ratios = []
        for k in range(args.pairs):
            f = faer(args.study, tmp / f"faer{k}", matrix if k == 0 else None)
            c_num, c_stored, line = cholmod(args.cholmod, matrix, args.ordering)
            ratio = f["numeric_s"] / c_num
            ratios.append(ratio)
            print(f"pair {k + 1}: faer numeric {f['numeric_s']:.2f} s ({f['factor_values']} values, "
                  f"{f['factor_flops'] / 1e9:.0f} GFLOP); CHOLMOD {line}; ratio {ratio:.3f}")
        print(f"median faer / CHOLMOD numeric: {statistics.median(ratios):.3f} over {len(ratios)} pairs; "
              f"stored values faer / CHOLMOD {f['factor_values'] / c_stored:.4f}")


if __name__ == "__main__":
    sys.exit(main())
