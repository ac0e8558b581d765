"""The guide's Python (docs/guide/python.md) runs as written: every block in order, as one
script, from a folder that has the repository's studies; the last, the notebook example,
writes its three plots."""

from __future__ import annotations

import os
import pathlib
import re
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[2]
GUIDE = REPO / "docs" / "guide" / "python.md"


def test_the_guide_s_python_runs_and_the_example_writes_its_plots(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", GUIDE.read_text(), re.S)
    assert len(blocks) >= 4
    example = tmp_path / "example.py"
    example.write_text("\n".join(blocks))
    (tmp_path / "studies").symlink_to(REPO / "studies")
    env = dict(os.environ, MPLBACKEND="Agg")
    out = subprocess.run(
        [sys.executable, str(example)], cwd=tmp_path, capture_output=True, text=True, env=env
    )
    assert out.returncode == 0, out.stderr
    for name in ["python-sweep.png", "python-compliance.png", "python-venous.png"]:
        assert (tmp_path / name).stat().st_size > 10_000, name
    # The printed tables: the sweep's 15 cases and the venous sweep's 6.
    assert "14 " in out.stdout and "deep.expelled_volume_ml" in out.stdout


def test_every_guide_snippet_names_what_the_package_has():
    import cuffsim

    text = GUIDE.read_text()
    for name in re.findall(r"cuffsim\.([A-Za-z_]+)", text):
        assert hasattr(cuffsim, name), name
