"""What the Python layer costs against the command line, on the same studies:

1. a lumped run (the paper's phantom) and an FE run (the 3D phantom on the coarse mesh, its
   reduction and cycle): the CLI's whole process (`cuffsim run --no-rerun --quiet`, the folder
   written) against the same work from Python in a running interpreter (`Study.from_file`,
   `run()`, `Run.write(recording=False)`); the overhead is the difference over the CLI's time
   (negative: Python is quicker, having no process to start);
2. a 1,500-case lumped sweep: `cuffsim run SWEEP.toml` against `cuffsim.sweep` over the same
   cases as a DataFrame, both on every core;
3. the wheel's size (`pip wheel --no-deps ./python`).

Run from the repository's root after `python/test.sh` (which makes the virtual environment and
builds the release CLI):

    target/python-venv/bin/python python/benches/overhead.py

Each pair of the CLI and Python runs back to back (interleaved, so a slow minute on a shared
machine slows both): 15 pairs for the lumped run, 7 for the FE run, 3 for the sweep; the
figures are medians, and the overhead the median of the pairs' ratios.
"""

from __future__ import annotations

import pathlib
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import pandas as pd

import cuffsim

REPO = pathlib.Path(__file__).resolve().parents[2]
CLI = REPO / "target" / "release" / "cuffsim"
LUMPED = REPO / "studies" / "paper-phantom-lumped.toml"


def pairs(a, b, n: int) -> tuple[float, float, float]:
    """`a` and `b` run back to back `n` times: their median times, s, and the median of b / a."""
    ta, tb = [], []
    for _ in range(n):
        for f, times in ((a, ta), (b, tb)):
            t = time.perf_counter()
            f()
            times.append(time.perf_counter() - t)
    ratio = statistics.median(y / x for x, y in zip(ta, tb))
    return statistics.median(ta), statistics.median(tb), ratio


def run_pair(study_file: pathlib.Path, tmp: pathlib.Path, n: int) -> tuple[float, float, float]:
    """The CLI process and the Python call on `study_file`, interleaved `n` times."""

    def cli() -> None:
        subprocess.run(
            [str(CLI), "run", str(study_file), "--out", str(tmp / "cli"), "--no-rerun", "--quiet"],
            check=True,
            stderr=subprocess.DEVNULL,
        )

    def py() -> None:
        cuffsim.Study.from_file(study_file).run().write(tmp / "py", recording=False)

    cli(), py()  # warm the file cache
    return pairs(cli, py, n)


def main() -> None:
    tmp = pathlib.Path(tempfile.mkdtemp())
    try:
        fe = cuffsim.Study.from_file(REPO / "studies" / "paper-phantom.toml")
        fe.set("tissue.mesh", "coarse")
        fe_file = tmp / "paper-phantom-coarse.toml"
        fe_file.write_text(fe.to_toml())
        for label, study_file, target, n in [
            ("lumped run", LUMPED, 5.0, 7),
            ("FE run (3D phantom, coarse mesh)", fe_file, 1.0, 7),
        ]:
            c, p, ratio = run_pair(study_file, tmp, n)
            overhead = 100.0 * (ratio - 1.0)
            verdict = "meets" if overhead <= target else "misses"
            print(
                f"{label}: CLI process {1e3 * c:.1f} ms, from Python {1e3 * p:.1f} ms (medians): "
                f"overhead {overhead:+.1f} % (target <= {target:.0f} %: {verdict})"
            )

        thickness = [f"{h:.6f} mm" for h in np.linspace(2.0, 4.0, 1500)]
        sweep_file = tmp / "sweep.toml"
        sweep_file.write_text(
            "[study]\nname = \"overhead-sweep\"\nkind = \"sweep\"\n[sweep]\n"
            f"base = \"{LUMPED}\"\nmode = \"list\"\n[[sweep.parameters]]\n"
            f"path = \"bladders.initial_thickness\"\nvalues = {thickness!r}\n".replace("'", '"')
        )
        study = cuffsim.Study.from_file(LUMPED)
        table = pd.DataFrame({"bladders.initial_thickness": thickness})

        def cli_sweep() -> None:
            shutil.rmtree(tmp / "cli-sweep", ignore_errors=True)
            subprocess.run(
                [str(CLI), "run", str(sweep_file), "--out", str(tmp / "cli-sweep"),
                 "--no-rerun", "--quiet"],
                check=True,
                stderr=subprocess.DEVNULL,
            )

        def py_sweep() -> None:
            cuffsim.sweep(study, table, progress=False)

        c, p, ratio = pairs(cli_sweep, py_sweep, 3)
        ratio = 100.0 * (ratio - 1.0)
        verdict = "meets" if ratio <= 10.0 else "misses"
        print(
            f"1500-case lumped sweep: CLI {c:.2f} s, from Python {p:.2f} s: "
            f"{ratio:+.1f} % (target within 10 %: {verdict})"
        )

        wheel_dir = tmp / "wheel"
        subprocess.run(
            [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheel_dir),
             str(REPO / "python")],
            check=True,
        )
        for w in wheel_dir.glob("*.whl"):
            print(f"wheel {w.name}: {w.stat().st_size / 1e6:.1f} MB")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
