#!/usr/bin/env python3
"""faer's numeric factorisation against CHOLMOD's on the same matrix, in interleaved pairs, and
the median ratio (this machine's speed drifts, so the two alternate); and the factorisation with
the six footprints' solves, in the precision `cuffsim compliance` took (`tissue.factor_precision`:
the f32 factor and its refinement by default), against CHOLMOD's f64 factorisation and six
solves.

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
    solves = float(re.search(r"six solves ([0-9.]+) s", text).group(1))
    stored = int(re.search(r"stored values \(xsize\) ([0-9]+)", text).group(1))
    return numeric, solves, stored, text.strip()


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
        ratios, with_solves = [], []
        for k in range(args.pairs):
            f = faer(args.study, tmp / f"faer{k}", matrix if k == 0 else None)
            c_num, c_solve, c_stored, line = cholmod(args.cholmod, matrix, args.ordering)
            ratio = f["numeric_s"] / c_num
            total = (f["numeric_s"] + f["solve_s"]) / (c_num + c_solve)
            ratios.append(ratio)
            with_solves.append(total)
            precision = "f32" if f.get("mixed_precision", {}).get("fell_back_to_double") is False else "f64"
            print(f"pair {k + 1}: faer {precision} numeric {f['numeric_s']:.2f} s + solve {f['solve_s']:.2f} s "
                  f"({f['factor_values']} values, {f['factor_flops'] / 1e9:.0f} GFLOP, "
                  f"{f['factor_flops'] / 1e9 / f['numeric_s']:.0f} GFLOP/s); CHOLMOD {line}; "
                  f"ratio {ratio:.3f}, with the solves {total:.3f}")
        print(f"median faer / CHOLMOD numeric: {statistics.median(ratios):.3f}, with the six solves "
              f"{statistics.median(with_solves):.3f}, over {len(ratios)} pairs; "
              f"stored values faer / CHOLMOD {f['factor_values'] / c_stored:.4f}")


if __name__ == "__main__":
    sys.exit(main())
