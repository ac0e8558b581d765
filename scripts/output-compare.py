#!/usr/bin/env python3
"""Compare two trees of study outputs number by number: how far apart are the figures of two
builds that are not meant to be bit-identical (a change of factor precision, of solver
tolerance), where scripts/output-digest.py can only say that they differ.

    python3 scripts/output-digest.py --keep /tmp/before > /dev/null   # on the old code
    python3 scripts/output-digest.py --keep /tmp/after > /dev/null    # on the new code
    python3 scripts/output-compare.py /tmp/before /tmp/after --tolerance 1e-9

Every number of every file both trees hold is compared, as its series is: a column of a CSV
file, a list of numbers in a JSON file or a data array of a `.vtu` file is one series, and a
difference is measured against that series' peak |value|; a JSON number on its own is measured
against its own size. The timings and the version (output-digest.py's VOLATILE keys) are left
out; so are the `.rrd` recordings. Text must be equal. Prints, per file, the largest
difference and where it is; exits 1 when one is above the tolerance, or when a file is in one
tree only.
"""

import argparse
import csv
import importlib.util
import json
import pathlib
import re
import sys

HERE = pathlib.Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("output_digest", HERE / "output-digest.py")
_digest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_digest)
VOLATILE = _digest.VOLATILE


class Worst:
    """The largest relative difference seen in one file, and where."""

    def __init__(self):
        self.value = 0.0
        self.where = ""
        self.text = []

    def number(self, a, b, scale, where):
        if a == b:
            return
        d = abs(a - b) / scale if scale > 0 else float("inf")
        if d > self.value:
            self.value, self.where = d, where

    def series(self, a, b, where):
        scale = max((abs(x) for x in a), default=0.0)
        for i, (x, y) in enumerate(zip(a, b)):
            self.number(x, y, scale, f"{where}[{i}]")
        if len(a) != len(b):
            self.text.append(f"{where}: {len(a)} against {len(b)} values")


def number(cell):
    try:
        return float(cell)
    except ValueError:
        return None


def compare_csv(a, b, worst):
    ra = list(csv.reader(a.open()))
    rb = list(csv.reader(b.open()))
    if not ra or ra[0] != rb[0] or len(ra) != len(rb):
        worst.text.append(f"header or row count differs ({len(ra)} against {len(rb)} rows)")
        return
    for c, name in enumerate(ra[0]):
        xa = [number(r[c]) for r in ra[1:]]
        xb = [number(r[c]) for r in rb[1:]]
        if any(x is None for x in xa + xb):
            if [r[c] for r in ra[1:]] != [r[c] for r in rb[1:]]:
                worst.text.append(f"column {name}: text differs")
            continue
        worst.series(xa, xb, name)


def compare_json(a, b, worst, where=""):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k in VOLATILE:
                continue
            if k not in a or k not in b:
                worst.text.append(f"{where}.{k}: in one file only")
                continue
            compare_json(a[k], b[k], worst, f"{where}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in a + b) and a:
            worst.series([float(x) for x in a], [float(x) for x in b], where)
        elif len(a) != len(b):
            worst.text.append(f"{where}: {len(a)} against {len(b)} entries")
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                compare_json(x, y, worst, f"{where}[{i}]")
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        worst.number(float(a), float(b), max(abs(a), abs(b)), where)
    elif a != b:
        worst.text.append(f"{where}: {a!r} against {b!r}")


ARRAY = re.compile(r'<DataArray[^>]*?(?:Name="([^"]*)")?[^>]*format="ascii"[^>]*>(.*?)</DataArray>', re.S)


def compare_vtu(a, b, worst):
    xa = ARRAY.findall(a.read_text())
    xb = ARRAY.findall(b.read_text())
    if [n for n, _ in xa] != [n for n, _ in xb]:
        worst.text.append("data arrays differ")
        return
    for i, ((name, va), (_, vb)) in enumerate(zip(xa, xb)):
        worst.series([float(x) for x in va.split()], [float(x) for x in vb.split()],
                     name or f"array {i}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--tolerance", type=float, default=1e-9)
    args = ap.parse_args()
    before, after = pathlib.Path(args.before), pathlib.Path(args.after)
    files_a = {p.relative_to(before) for p in before.rglob("*") if p.is_file() and p.suffix != ".rrd"}
    files_b = {p.relative_to(after) for p in after.rglob("*") if p.is_file() and p.suffix != ".rrd"}
    failed = False
    for f in sorted(files_a ^ files_b):
        print(f"{f}: in one tree only")
        failed = True
    overall = 0.0
    for f in sorted(files_a & files_b):
        worst = Worst()
        a, b = before / f, after / f
        if f.suffix == ".csv":
            compare_csv(a, b, worst)
        elif f.suffix == ".json":
            compare_json(json.loads(a.read_text()), json.loads(b.read_text()), worst)
        elif f.suffix == ".vtu":
            compare_vtu(a, b, worst)
        elif a.read_bytes() != b.read_bytes():
            worst.text.append("bytes differ")
        overall = max(overall, worst.value)
        bad = worst.value > args.tolerance or worst.text
        failed |= bool(bad)
        mark = "ABOVE" if bad else "ok"
        where = f" at {worst.where}" if worst.value > 0 else ""
        print(f"{mark:5} {f}: {worst.value:.1e}{where}")
        for t in worst.text[:5]:
            print(f"      {t}")
    print(f"largest difference {overall:.1e} of its series' peak (tolerance {args.tolerance:.0e})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
