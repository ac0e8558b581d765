"""The Python face of cuffsim: thin classes over the Rust half (``cuffsim._cuffsim``) that turn
what it returns into dicts, numpy arrays, pyarrow tables and pandas DataFrames."""

from __future__ import annotations

import io
import json
import os
import pathlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Union

import numpy as np

from . import _cuffsim

if TYPE_CHECKING:
    import pandas
    import pyarrow

PathLike = Union[str, "os.PathLike[str]"]
#: ``progress(done, total)``, or True (a tqdm bar when tqdm is installed), or False (nothing).
#: None, the default, is True.
ProgressArg = Union[Callable[[int, int], Any], bool, None]


def _pandas() -> Any:
    try:
        import pandas
    except ImportError as e:  # pragma: no cover - the message is the point
        raise ImportError(
            "sweeps and optimisation histories come back as pandas DataFrames: "
            "pip install 'cuffsim[pandas]' (or pandas)"
        ) from e
    return pandas


def _progress(progress: ProgressArg, what: str) -> tuple[Callable[[int, int], Any] | None, Any]:
    """The callback handed to Rust, and a tqdm bar to close afterwards (or None)."""
    if callable(progress):
        return progress, None
    if progress is False:
        return None, None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None, None
    bar = tqdm(desc=what, unit=" " + what.split()[-1], leave=False)

    def update(done: int, total: int) -> None:
        if bar.total != total:
            bar.total = total
        bar.n = done
        bar.refresh()

    return update, bar


def _path(p: PathLike | None) -> str | None:
    return None if p is None else os.fspath(p)


class Study:
    """A study: the document a study file holds, and its resolution to SI, kept together.

    Build one with :meth:`from_file`, :meth:`from_toml` or :meth:`from_dict`; change it with
    :meth:`set`; run it with :meth:`run`. Input errors raise :class:`cuffsim.StudyError` with
    the file, line, column and key, exactly as the command line reports them.
    """

    def __init__(self, inner: _cuffsim.Study) -> None:
        self._inner = inner

    @classmethod
    def from_file(cls, path: PathLike) -> Study:
        """Read and resolve a study file (``kind = "simulate"``)."""
        return cls(_cuffsim.Study.from_file(os.fspath(path)))

    @classmethod
    def from_toml(cls, text: str, path: PathLike | None = None) -> Study:
        """Resolve a study file's text; ``path`` is the file its errors name and its relative
        paths (limb surfaces, meshes, vein networks) are read from."""
        return cls(_cuffsim.Study.from_toml(text, _path(path)))

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], base_dir: PathLike | None = None) -> Study:
        """Resolve a study given as nested dicts in the study file's schema
        (``{"study": {"name": ...}, "bladders": {...}, ...}``). Numbers are SI, strings carry
        their unit. Relative paths are read from ``base_dir`` (default: the working folder).
        Errors name the key; they have no line."""
        return cls(_cuffsim.Study.from_dict(dict(table), _path(base_dir)))

    @property
    def name(self) -> str:
        """``study.name``."""
        return self._inner.name

    @property
    def path(self) -> pathlib.Path:
        """The file errors name and relative paths are read from."""
        return pathlib.Path(self._inner.path)

    @property
    def bladders(self) -> int:
        """The number of bladders."""
        return self._inner.bladders

    def get(self, path: str) -> Any:
        """The value at a study path (``bladders.initial_thickness``, ``schedule.mass_flow[2]``)
        as the document gives it (``"3 mm"``), or None where the default applies. The SI
        value is in :meth:`check`."""
        return self._inner.get(path)

    def set(self, path: str, value: Any) -> Study:
        """Set a study path to a value as a study file would hold it: a string with its unit
        (``"3 mm"``), an SI number, or a list (one per bladder). The same parser, bounds and
        resolution as the file; a bad value raises :class:`StudyError` naming the key, and
        leaves the study unchanged. Returns the study, so calls chain."""
        if isinstance(value, np.generic):
            value = value.item()
        elif isinstance(value, np.ndarray):
            value = value.tolist()
        self._inner.set(path, value)
        return self

    def copy(self) -> Study:
        """An independent copy (to vary one while keeping the other)."""
        return Study(self._inner.copy())

    def check(self) -> dict[str, Any]:
        """The study resolved to SI (``resolved.json`` of ``cuffsim check``)."""
        return json.loads(self._inner.check())

    def to_toml(self) -> str:
        """The study as a study file's text, every :meth:`set` written in."""
        return self._inner.to_toml()

    def run(self) -> Run:
        """Simulate the study (the GIL released; Ctrl-C returns at once with
        KeyboardInterrupt, the run dropped). Nothing is written: see :meth:`Run.write`."""
        return Run(self._inner.run())

    def compliance(self) -> np.ndarray:
        """The FE tissue's compliance matrix C (n x n, m^3/Pa): the volume footprint i takes
        in per pascal on footprint j (``cuffsim compliance``'s ``compliance.csv``)."""
        return self._inner.compliance()

    def load(
        self,
        pressure: float | str,
        bladders: Sequence[int] = (),
        steps: int = 1,
        out: PathLike | None = None,
        progress: ProgressArg = None,
    ) -> LoadResult:
        """The large-strain static solve of ``cuffsim load``: ``pressure`` (Pa, or with its
        unit, ``"30 kPa"``) on the footprints of ``bladders`` (1-based; all when empty),
        in ``steps`` equal load steps to begin with. Its folder is written to ``out`` when
        given (otherwise to a temporary folder, removed)."""
        callback, bar = _progress(progress, "load ‰")
        try:
            text = self._inner.load(pressure, list(bladders), steps, _path(out), callback)
        finally:
            if bar is not None:
                bar.close()
        return LoadResult(json.loads(text), None if out is None else pathlib.Path(out))

    def __repr__(self) -> str:
        return repr(self._inner)


class Run:
    """A finished run, in memory. Its time series are the run's own buffers, lent without a
    copy (read-only numpy arrays whose base is the run); :attr:`timeseries` wraps them in a
    pyarrow table, again without a copy."""

    def __init__(self, inner: _cuffsim.Run) -> None:
        self._inner = inner
        self._summary: dict[str, Any] | None = None

    @property
    def summary(self) -> dict[str, Any]:
        """``summary.json``: per-bladder figures, events, warnings, run facts, and the
        tissue's and the veins' figures where the study has them."""
        if self._summary is None:
            self._summary = json.loads(self._inner.summary_json())
        return self._summary

    @property
    def warnings(self) -> list[str]:
        """The physics warnings (lift-off, strain beyond small-strain range, choked veins)."""
        return list(self.summary["warnings"])

    @property
    def events(self) -> list[dict[str, Any]]:
        """The events (set pressure reached, ...), as ``summary.json`` lists them."""
        return list(self.summary["events"])

    @property
    def resolved(self) -> dict[str, Any]:
        """The study as it ran, in SI (``resolved.json``)."""
        return json.loads(self._inner.resolved_json())

    def arrays(self) -> dict[str, np.ndarray]:
        """``timeseries.csv``'s columns by name (``time_s``, ``p1_pa``, ``pc1_pa``, ``y1_m``,
        ``mass1_kg``, ``flow1_kg_s``, ...): read-only float64 arrays lent from the run."""
        return dict(self._inner.columns())

    @property
    def timeseries(self) -> pyarrow.Table:
        """``timeseries.csv`` as a pyarrow Table over the run's buffers (no copy);
        ``.to_pandas()`` or ``polars.from_arrow`` for a DataFrame."""
        import pyarrow as pa

        names, columns = zip(*self._inner.columns())
        return pa.table([pa.array(c) for c in columns], names=list(names))

    @property
    def compliance(self) -> np.ndarray | None:
        """The FE tissue's compliance matrix C (n x n, m^3/Pa, lent from the run); None for a
        lumped or a large-strain tissue."""
        return self._inner.compliance()

    @property
    def veins(self) -> dict[str, dict[str, np.ndarray]]:
        """Each vein line's series by name (copies: the run holds them row by row): ``s_m``
        (stations from the distal end), ``time_s``, and ``area_m2``, ``flow_m3_s``,
        ``external_pa``, ``transmural_pa`` per sample and station."""
        return self._inner.veins()

    def write(self, folder: PathLike, recording: bool = True) -> pathlib.Path:
        """Write the folder ``cuffsim run`` writes for this study (all files or none, through
        a staging folder); ``recording=False`` leaves out ``recording.rrd``."""
        return pathlib.Path(self._inner.write(os.fspath(folder), recording))

    def __repr__(self) -> str:
        s = self.summary
        return f"Run({s['study']!r}, {len(s['bladders'])} bladders, {s['run']['samples']} samples)"


class LoadResult:
    """What ``Study.load`` gives: ``summary`` (``summary.json`` of ``cuffsim load``: the
    volumes per footprint at large strain and by the linear compliance, the strain, the
    Newton counters) and the folder it was written to (None: a temporary one, gone)."""

    def __init__(self, summary: dict[str, Any], folder: pathlib.Path | None) -> None:
        self.summary = summary
        self.folder = folder

    @property
    def volumes_m3(self) -> np.ndarray:
        """The inward volume under each footprint at the load, m^3 (large strain)."""
        return np.asarray(self.summary["volumes_m3"])

    @property
    def linear_volumes_m3(self) -> np.ndarray:
        """The same volumes by the linear compliance (C p), m^3."""
        return np.asarray(self.summary["linear_volumes_m3"])

    def __repr__(self) -> str:
        return f"LoadResult(volumes_m3={self.volumes_m3.tolist()})"


def _columns(table: Any) -> tuple[list[str], list[list[Any]]]:
    """A parameter table's paths and columns: a pandas or polars DataFrame, a dict of
    columns, or a list of rows (dicts)."""
    if hasattr(table, "to_dict") and hasattr(table, "columns"):
        try:  # polars
            data = table.to_dict(as_series=False)
        except TypeError:  # pandas
            data = table.to_dict(orient="list")
    elif isinstance(table, Mapping):
        data = {k: list(v) for k, v in table.items()}
    elif isinstance(table, Iterable):
        rows = list(table)
        keys = list(rows[0]) if rows else []
        data = {k: [r[k] for r in rows] for k in keys}
    else:
        raise TypeError("a sweep's table is a DataFrame, a dict of columns or a list of rows")
    paths = [str(k) for k in data]
    columns = [[v.item() if isinstance(v, np.generic) else v for v in data[k]] for k in data]
    if not paths or not columns[0]:
        raise ValueError("a sweep needs at least one parameter column and one case")
    return paths, columns


def sweep(
    study: Study,
    table: Any,
    out: PathLike | None = None,
    threads: int | None = None,
    progress: ProgressArg = None,
    recording: bool = False,
) -> pandas.DataFrame:
    """Run ``study`` once per row of ``table`` (columns: study paths such as
    ``bladders.initial_thickness``; cells: values as :meth:`Study.set` takes them), in
    parallel in Rust on ``threads`` threads (None: every core) with the GIL released.

    Returns the DataFrame of ``cases.csv``: ``case``, ``hash``, the parameters in SI, every
    bladder's figures (and the veins' where the study has them), ``error`` (the reason a case
    failed, else empty). The sweep is the CLI's, as a ``mode = "list"`` sweep file; ``out``
    keeps its folder (otherwise a temporary one, removed). Ctrl-C stops after the cases under
    way and raises KeyboardInterrupt."""
    pd = _pandas()
    paths, columns = _columns(table)
    callback, bar = _progress(progress, "sweep cases")
    try:
        text, _ = _cuffsim.sweep(
            study._inner, paths, columns, _path(out), threads, callback, recording
        )
    finally:
        if bar is not None:
            bar.close()
    return pd.read_csv(io.StringIO(text))


class Optimum:
    """What :func:`optimise` gives.

    Attributes:
        summary: ``summary.json`` of the optimisation (variables with their intervals,
            objective, constraints and their prices, status).
        values: each variable's optimum value, SI, by name.
        history: ``history.csv``, one row per iteration (a DataFrame).
        study: the optimised study (``optimized.toml``, or ``calibrated.toml``).
        folder: the output folder, or None when it was a temporary one.
    """

    def __init__(
        self,
        summary: dict[str, Any],
        history: pandas.DataFrame,
        study: Study,
        folder: pathlib.Path | None,
    ) -> None:
        self.summary = summary
        self.values = {v["name"]: v["value"] for v in summary["variables"]}
        self.history = history
        self.study = study
        self.folder = folder

    def __repr__(self) -> str:
        return f"Optimum({self.values!r}, status={self.summary.get('status')!r})"


def optimise(
    path: PathLike,
    out: PathLike | None = None,
    threads: int | None = None,
    progress: ProgressArg = None,
    recording: bool = False,
) -> Optimum:
    """Run an optimisation or calibration study file (``kind = "optimize"`` or
    ``"calibrate"``), in Rust with the GIL released. ``out`` keeps the CLI's folder
    (otherwise a temporary one, removed). Ctrl-C stops at the next evaluation, writes nothing
    and raises KeyboardInterrupt."""
    pd = _pandas()
    callback, bar = _progress(progress, "optimise iterations")
    try:
        summary, history, optimum, optimum_file, kept = _cuffsim.optimise(
            os.fspath(path), _path(out), threads, callback, recording
        )
    finally:
        if bar is not None:
            bar.close()
    return Optimum(
        json.loads(summary),
        pd.read_csv(io.StringIO(history)),
        Study.from_toml(optimum, optimum_file),
        None if kept is None else pathlib.Path(kept),
    )
