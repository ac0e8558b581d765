"""The Python package against the command line: the same study gives the same bits, a dict
gives the study its file gives, bad input raises StudyError with its key, a sweep's DataFrame
is the CLI's cases.csv, the arrays are the run's own buffers, and the GIL is released.

The CLI is the release binary beside the package (``target/release/cuffsim``, or
``$CUFFSIM_BIN``); ``.ci/run`` builds both. Studies are the lumped phantom and the
axisymmetric phantom on its coarse mesh, so the file runs in seconds."""

from __future__ import annotations

import _thread
import json
import os
import pathlib
import signal
import subprocess
import threading
import time
import tomllib

import numpy as np
import pandas as pd
import pytest

import cuffsim

REPO = pathlib.Path(__file__).resolve().parents[2]
STUDIES = REPO / "studies"
CLI = pathlib.Path(os.environ.get("CUFFSIM_BIN", REPO / "target" / "release" / "cuffsim"))
LUMPED = STUDIES / "paper-phantom-lumped.toml"



def _digest_module():
    """scripts/output-digest.py, whose VOLATILE keys (timings, memory, the version) are what
    differs between two runs of one study whatever the code."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("output_digest", REPO / "scripts" / "output-digest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: A JSON value without its VOLATILE keys, at any depth.
without_volatile = _digest_module().scrub


def exact_csv(path: pathlib.Path) -> pd.DataFrame:
    """A CSV of numbers read with Python's own float(), which reads the shortest round-trip
    form back to the very bits written."""
    return pd.read_csv(path, dtype=str).map(float)


def cli(*args: str, cwd: pathlib.Path) -> subprocess.CompletedProcess:
    out = subprocess.run([str(CLI), *args], cwd=cwd, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out


def axisymmetric(tmp: pathlib.Path) -> pathlib.Path:
    """The phantom with the axisymmetric tissue on the coarse mesh, as a file in ``tmp``."""
    s = cuffsim.Study.from_file(STUDIES / "paper-phantom.toml")
    s.set("tissue.model", "axisymmetric").set("tissue.mesh", "coarse")
    path = tmp / "axisymmetric.toml"
    path.write_text(s.to_toml())
    return path


@pytest.mark.parametrize("which", ["lumped", "axisymmetric", "veins"])
def test_a_python_run_is_the_cli_run_bit_for_bit(tmp_path, which):
    study_file = {
        "lumped": LUMPED,
        "axisymmetric": axisymmetric(tmp_path),
        "veins": STUDIES / "venous-return.toml",
    }[which]
    cli("run", str(study_file), "--out", str(tmp_path / "cli"), "--no-rerun", "--quiet", cwd=tmp_path)
    run = cuffsim.Study.from_file(study_file).run()
    folder = run.write(tmp_path / "py", recording=False)
    cli_dir = tmp_path / "cli"
    for name in sorted(p.name for p in cli_dir.iterdir()):
        a, b = (cli_dir / name).read_bytes(), (folder / name).read_bytes()
        if name.endswith(".json"):
            assert without_volatile(json.loads(a)) == without_volatile(json.loads(b)), name
        else:
            assert a == b, name
    assert sorted(p.name for p in cli_dir.iterdir()) == sorted(p.name for p in folder.iterdir())
    # The arrays are the file's numbers, every bit (the file is written in round-trip form).
    csv = exact_csv(cli_dir / "timeseries.csv")
    table = run.timeseries
    assert table.column_names == list(csv.columns)
    for name in csv.columns:
        assert np.array_equal(table.column(name).to_numpy(), csv[name].to_numpy()), name
    assert without_volatile(run.summary) == without_volatile(
        json.loads((cli_dir / "summary.json").read_text())
    )


def test_a_study_from_a_dict_is_the_study_from_its_file():
    table = tomllib.loads(LUMPED.read_text())
    from_dict = cuffsim.Study.from_dict(table, base_dir=STUDIES)
    from_file = cuffsim.Study.from_file(LUMPED)
    a, b = from_dict.check(), from_file.check()
    assert a.pop("source_file") != b.pop("source_file")
    assert a == b
    ra, rb = from_dict.run().arrays(), from_file.run().arrays()
    assert ra.keys() == rb.keys()
    for k in ra:
        assert np.array_equal(ra[k], rb[k]), k


def test_bad_input_raises_study_error_with_the_key_and_changes_nothing():
    with pytest.raises(cuffsim.StudyError) as e:
        cuffsim.Study.from_dict({"study": {"name": "x"}, "bladders": {"thicknes": "3 mm"}})
    assert e.value.key == "bladders.thicknes" and e.value.line is None
    assert "unknown field" in e.value.message
    s = cuffsim.Study.from_file(LUMPED)
    before = s.check()
    with pytest.raises(cuffsim.StudyError) as e:
        s.set("bladders.initial_thickness", "-3 mm")
    assert e.value.key == "bladders.initial_thickness"
    assert s.check() == before and s.get("bladders.initial_thickness") == "3 mm"
    with pytest.raises(cuffsim.StudyError) as e:
        s.set("schedule.inflate", "20 kg")
    assert e.value.key == "schedule.inflate" and s.check() == before
    # A file's error has its line and column, as the CLI prints them.
    text = LUMPED.read_text().replace('length = "10 mm"', 'length = "ten mm"')
    with pytest.raises(cuffsim.StudyError) as e:
        cuffsim.Study.from_toml(text, STUDIES / "bad.toml")
    line = next(i for i, l in enumerate(text.splitlines(), 1) if "ten mm" in l)
    assert (e.value.key, e.value.line) == ("orifice.length", line)
    assert str(e.value).startswith(f"{STUDIES / 'bad.toml'}:{line}:")


def test_set_in_place_equals_the_edited_file():
    s = cuffsim.Study.from_file(LUMPED)
    s.set("bladders.initial_thickness", "4 mm").set("schedule.mass_flow[2]", "6 mg/s")
    again = cuffsim.Study.from_toml(s.to_toml(), LUMPED)
    assert s.check() == again.check()
    assert s.check()["bladders"][1] != cuffsim.Study.from_file(LUMPED).check()["bladders"][1]


def test_a_sweep_dataframe_is_the_cli_cases_csv(tmp_path):
    thickness = ["2 mm", "3 mm", "4 mm"]
    flow = ["5 mg/s", "7 mg/s", "9 mg/s"]
    sweep_file = tmp_path / "sweep.toml"
    sweep_file.write_text(
        f"""[study]
name = "paper-phantom-lumped-sweep"
kind = "sweep"
[sweep]
base = "{LUMPED}"
mode = "list"
[[sweep.parameters]]
path = "bladders.initial_thickness"
values = {json.dumps(thickness)}
[[sweep.parameters]]
path = "schedule.mass_flow"
values = {json.dumps(flow)}
"""
    )
    cli("run", str(sweep_file), "--out", str(tmp_path / "cli"), "--no-rerun", "--quiet", cwd=tmp_path)
    expected = pd.read_csv(tmp_path / "cli" / "cases.csv")
    seen = []
    df = cuffsim.sweep(
        cuffsim.Study.from_file(LUMPED),
        pd.DataFrame({"bladders.initial_thickness": thickness, "schedule.mass_flow": flow}),
        progress=lambda done, total: seen.append((done, total)),
    )
    pd.testing.assert_frame_equal(df, expected)
    assert seen[-1] == (3, 3)
    assert df["bladders.initial_thickness"].tolist() == [0.002, 0.003, 0.004]


def test_the_arrays_are_the_run_buffers():
    run = cuffsim.Study.from_file(LUMPED).run()
    arrays = run.arrays()
    p = arrays["p1_pa"]
    # Lent, not copied: the run owns the buffer and the array cannot write to it.
    assert isinstance(p.base, cuffsim._cuffsim.Run) and not p.flags.owndata
    assert not p.flags.writeable
    with pytest.raises(ValueError):
        p[0] = 1.0
    # Two reads are one buffer, and the pyarrow table sits on it too.
    assert np.shares_memory(p, run.arrays()["p1_pa"])
    column = run.timeseries.column("p1_pa").chunks[0]
    assert column.buffers()[1].address == p.ctypes.data


def test_the_gil_is_released_during_a_run():
    study = cuffsim.Study.from_file(LUMPED)
    study.set("schedule.cycles", 40)
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    started = time.perf_counter()
    study.run()
    elapsed = time.perf_counter() - started
    done.set()
    t.join()
    during = [x for x in ticks if started < x < started + elapsed]
    # With the GIL held for the run the other thread could not tick at all; released, it
    # ticks about once a millisecond (sleep's resolution), so at least a fifth of that.
    assert elapsed > 0.05, f"the run took {elapsed:.3f} s: too short to tell"
    assert len(during) > 0.2 * elapsed / 0.001, (len(during), elapsed)


def test_ctrl_c_stops_a_sweep_and_writes_nothing(tmp_path):
    # Python raises KeyboardInterrupt on SIGINT only where SIGINT was not ignored when it
    # started (a job started in the background with `&` has it ignored): install the handler
    # an interactive session has, so `interrupt_main` is Ctrl-C whatever started the tests.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    study = cuffsim.Study.from_file(LUMPED)
    values = [f"{x:.3f} mm" for x in np.linspace(2, 4, 400)]
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            cuffsim.sweep(
                study, {"bladders.initial_thickness": values}, out=tmp_path / "s", threads=1
            )
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    # The finished cases are kept in the working folder (for --resume), the folder is not made.
    assert not (tmp_path / "s").exists()
    assert (tmp_path / "s.partial").exists()


def test_compliance_is_symmetric_and_is_the_runs(tmp_path):
    study = cuffsim.Study.from_file(axisymmetric(tmp_path))
    c = study.compliance()
    n = study.bladders
    assert c.shape == (n, n)
    # Maxwell-Betti: the volume at i per pascal at j is the volume at j per pascal at i.
    assert np.max(np.abs(c - c.T)) < 1e-9 * np.max(np.abs(c))
    assert np.all(np.diag(c) > 0)
    run = study.run()
    assert np.array_equal(run.compliance, c)
    cli("compliance", str(tmp_path / "axisymmetric.toml"), "--out", str(tmp_path / "c"), cwd=tmp_path)
    csv = exact_csv(tmp_path / "c" / "compliance.csv")
    assert np.array_equal(csv.iloc[:, 1:].to_numpy(), c)


SMALL_OPTIMISATION = f"""[study]
name = "small-optimisation"
kind = "optimize"
[optimize]
base = "{LUMPED}"
max_iterations = 4
[[optimize.variables]]
path = "schedule.mass_flow"
from = "2 mg/s"
to = "20 mg/s"
[[optimize.targets]]
bladder = 1
plateau = "150 mmHg"
rise = "20 s"
window = ["0 s", "30 s"]
"""


def test_an_optimisation_is_the_cli_optimisation(tmp_path):
    problem = tmp_path / "opt.toml"
    problem.write_text(SMALL_OPTIMISATION)
    cli("run", str(problem), "--out", str(tmp_path / "cli"), "--no-rerun", "--quiet", cwd=tmp_path)
    seen = []
    optimum = cuffsim.optimise(problem, out=tmp_path / "py", progress=lambda d, t: seen.append(d))
    for name in ["history.csv", "fit.csv", "optimized.toml"]:
        assert (tmp_path / "cli" / name).read_bytes() == (tmp_path / "py" / name).read_bytes(), name
    assert without_volatile(optimum.summary) == without_volatile(
        json.loads((tmp_path / "cli" / "summary.json").read_text())
    )
    pd.testing.assert_frame_equal(optimum.history, pd.read_csv(tmp_path / "cli" / "history.csv"))
    assert seen and seen[-1] == optimum.summary["iterations"]
    # The optimised study runs, at the optimum's mass flow.
    flow = optimum.study.check()["bladders"][0]["valving"]["inflation"]["mass_flow_kg_s"]
    assert flow == optimum.values["schedule.mass_flow"]
    assert optimum.study.run().summary["bladders"][0]["peak_pc_mmhg"] > 0


def test_a_callback_that_raises_keyboard_interrupt_stops_an_optimisation(tmp_path):
    problem = tmp_path / "opt.toml"
    # Long enough that it is still running when the first iteration is reported: 60
    # iterations of 60 cycles each (an evaluation about 0.4 s, the whole run some seconds).
    problem.write_text(
        SMALL_OPTIMISATION.replace(
            "max_iterations = 4", 'max_iterations = 60\nset = { "schedule.cycles" = 60 }'
        )
    )
    raised = []

    def stop(done, total):
        if done >= 1:
            raised.append(time.perf_counter())
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cuffsim.optimise(problem, out=tmp_path / "py", progress=stop)
    # Stopped at the next evaluation (well under 1.5 s), not at the end of 60 iterations, and
    # nothing written.
    assert time.perf_counter() - raised[0] < 1.5
    assert not (tmp_path / "py").exists()


def test_a_large_strain_load_is_the_cli_load(tmp_path):
    s = cuffsim.Study.from_file(STUDIES / "paper-phantom-neo-hookean.toml")
    s.set("tissue.model", "axisymmetric").set("tissue.mesh", "coarse")
    study_file = tmp_path / "nh.toml"
    study_file.write_text(s.to_toml())
    cli("load", str(study_file), "--pressure", "20 kPa", "--bladders", "4", "--steps", "2",
        "--out", str(tmp_path / "cli"), "--quiet", cwd=tmp_path)
    result = s.load("20 kPa", bladders=[4], steps=2, out=tmp_path / "py", progress=False)
    assert (tmp_path / "cli" / "load_curve.csv").read_bytes() == (
        tmp_path / "py" / "load_curve.csv"
    ).read_bytes()
    assert without_volatile(result.summary) == without_volatile(
        json.loads((tmp_path / "cli" / "summary.json").read_text())
    )
    # The loaded footprint takes the volume in; the others bulge out a little.
    v = result.volumes_m3
    assert v[3] > 0 and np.argmax(np.abs(v)) == 3
    with pytest.raises(cuffsim.StudyError) as e:
        s.load("20 kg", bladders=[4])
    assert e.value.key == "pressure"


def test_polars_takes_the_table_and_gives_the_cases():
    pl = pytest.importorskip("polars")
    study = cuffsim.Study.from_file(LUMPED)
    run = study.run()
    frame = pl.from_arrow(run.timeseries)
    assert frame.shape == (run.timeseries.num_rows, run.timeseries.num_columns)
    cases = pl.DataFrame({"bladders.initial_thickness": ["2 mm", "4 mm"]})
    df = cuffsim.sweep(study, cases, progress=False)
    assert df["bladders.initial_thickness"].tolist() == [0.002, 0.004]


def test_write_with_the_recording_adds_recording_rrd(tmp_path):
    folder = cuffsim.Study.from_file(LUMPED).run().write(tmp_path / "out")
    assert (folder / "recording.rrd").stat().st_size > 1000
    assert not (tmp_path / "out.partial").exists()


def test_the_vein_series_are_veins_flow_csv(tmp_path):
    run = cuffsim.Study.from_file(STUDIES / "venous-return.toml").run()
    assert set(run.veins) == {"deep", "superficial"}
    folder = run.write(tmp_path / "out", recording=False)
    rows = pd.read_csv(folder / "veins_flow.csv", dtype=str)
    for name, series in run.veins.items():
        mine = rows[rows["vein"] == name]
        t, n = series["area_m2"].shape
        assert (t, n) == (len(series["time_s"]), len(series["s_m"]))
        assert len(mine) == t * n
        for column in ["area_m2", "flow_m3_s", "external_pa", "transmural_pa"]:
            assert np.array_equal(series[column].ravel(), mine[column].map(float).to_numpy()), column
        assert np.array_equal(series["s_m"], mine["s_m"].map(float).to_numpy()[:n])
    # The summary's clinical figures and per-vein cycles are there for a notebook to read.
    assert run.summary["venous_clinical"]["cycles"][0]["expelled_volume_ml"] > 0
