#!/usr/bin/env python3
"""Run cuffsim's benchmarks and write docs/benchmarks.md from their output.

    scripts/bench-report.py                 # run every benchmark below, then write the page
    scripts/bench-report.py lumped_cycle    # run only these, keep the others' last results
    scripts/bench-report.py --page-only     # write the page from the saved results

Each run's printed figures are saved in benches/results/<name>.txt under a header with the
machine (CPU model, cores, memory), the commit, the date and the command, and the page is made
from those files and from benches/results/recorded.md (figures measured by hand, each with its
own machine, commit, date and command). The page is generated: edit this script or the results,
not the page.
"""

import datetime
import os
import pathlib
import platform
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parent.parent
RESULTS = REPO / "benches" / "results"
PAGE = REPO / "docs" / "benchmarks.md"

# name -> (what it measures, command run from the repository root)
BENCHES = {
    "python_overhead": (
        "the Python package against the CLI, interleaved pairs: a lumped run (15), a 3D FE run (7), a 1,500-case lumped sweep (3), the wheel's size",
        "target/python-venv/bin/python python/benches/overhead.py",
    ),
    "lumped_cycle": (
        "one six-bladder 38 s cycle of the paper study: lumped tissue, and the FE phantom's 6 x 6 compliance after its factorisation",
        "cargo bench --bench lumped_cycle",
    ),
    "vein_cycle": (
        "the vein model's cost per 38 s cycle: a 0.4 m vein on 100 cells squeezed to 6 kPa, at 50 ms steps",
        "cargo bench -p cuffsim-veins --bench vein_cycle -- --dt-ms 50",
    ),
    "mixed_precision": (
        "the default phantom's K (displacement form, AMD ordering) factorised in f64 and in f32, and its six solves refined to double precision on the f32 factor",
        "cargo bench --bench mixed_precision",
    ),
    "network_cycle": (
        "a calf-like vein network (12 veins x 100 cells, 5 nodes) through one 60 s sleeve cycle, at 50 ms steps",
        "cargo bench -p cuffsim-veins --bench network_cycle",
    ),
    "calf_device": (
        "the 18-vein calf network over ten 60 s cycles of the sequential and the rapid-inflation device study, after the tissue's reduction (best of 3)",
        "cargo bench --bench calf_device",
    ),
    "fe_compliance_coarse": (
        "the 3D phantom's compliance at the coarse preset, mixed form: unknowns, factor size, GFLOP/s, time of each stage, peak memory",
        "cargo bench --bench fe_compliance -- coarse --mixed",
    ),
    "sweep": (
        "1000 lumped cases of the paper study on 1 and 2 threads, and 1000 FE-phantom cases sharing one factorisation",
        "cargo bench --bench sweep",
    ),
    "large_strain_cycle_online": (
        "the bladders' cycle on the large-strain response surface, coarse section (best of 30)",
        "cargo bench --bench large_strain_cycle -- --mesh coarse --online 30",
    ),
}


def sh(cmd):
    return subprocess.run(cmd, shell=True, cwd=REPO, capture_output=True, text=True)


def machine():
    cpu = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemTotal"):
                mem = f", {int(line.split()[1]) / 2**20:.0f} GiB"
                break
    except OSError:
        pass
    rustc = sh("rustc --version").stdout.strip()
    return f"{cpu}, {os.cpu_count()} cores{mem}, {platform.system()} {platform.machine()}, {rustc}"


def run(name):
    what, cmd = BENCHES[name]
    print(f"bench-report: {name}: {cmd}", file=sys.stderr)
    out = sh(cmd)
    if out.returncode != 0:
        sys.exit(f"bench-report: {cmd} failed:\n{out.stderr[-2000:]}")
    commit = sh("git rev-parse --short HEAD").stdout.strip()
    # The results and the page are this script's own output, not changes to what was measured.
    changed = [
        line
        for line in sh("git status --porcelain").stdout.splitlines()
        if not line[3:].startswith(("benches/results/", "docs/benchmarks.md"))
    ]
    dirty = " (with local changes)" if changed else ""
    header = {
        "what": what,
        "command": cmd,
        "machine": machine(),
        "commit": commit + dirty,
        "date": datetime.date.today().isoformat(),
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    text = "".join(f"{k}: {v}\n" for k, v in header.items()) + "---\n" + out.stdout
    (RESULTS / f"{name}.txt").write_text(text)


def read(path):
    head, _, body = path.read_text().partition("---\n")
    fields = dict(line.split(": ", 1) for line in head.strip().splitlines())
    return fields, body.rstrip()


def page():
    lines = [
        "# Benchmarks",
        "",
        "Generated by `scripts/bench-report.py` from the benchmarks' own output (`benches/`): every",
        "figure names the machine, the commit, the date and the command. Timings on a shared",
        "machine vary by up to about 30 % from hour to hour; compare figures measured together.",
        "",
        "| benchmark | what | machine | commit | date | command |",
        "|---|---|---|---|---|---|",
    ]
    runs = [(p.stem, *read(p)) for p in sorted(RESULTS.glob("*.txt"))]
    for name, f, _ in runs:
        lines.append(
            f"| [{name}](#{name.replace('_', '-')}) | {f['what']} | {f['machine']} | {f['commit']} | {f['date']} | `{f['command']}` |"
        )
    for name, f, body in runs:
        lines += ["", f"## {name.replace('_', '-')}", "", f"{f['what']}. `{f['command']}`, {f['commit']}, {f['date']}:", "", "```text", body, "```"]
    recorded = RESULTS / "recorded.md"
    if recorded.exists():
        lines += ["", recorded.read_text().rstrip()]
    PAGE.write_text("\n".join(lines) + "\n")
    print(f"bench-report: wrote {PAGE.relative_to(REPO)}", file=sys.stderr)


def main(args):
    if "--page-only" not in args:
        names = [a for a in args if not a.startswith("--")] or list(BENCHES)
        unknown = [n for n in names if n not in BENCHES]
        if unknown:
            sys.exit(f"bench-report: unknown benchmark(s) {unknown}; known: {list(BENCHES)}")
        for name in names:
            run(name)
    page()


if __name__ == "__main__":
    main(sys.argv[1:])
