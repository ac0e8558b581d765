"""cuffsim as a library: studies, runs, sweeps and optimisations of pneumatic compression
garments, with results as numpy arrays, pyarrow tables and pandas DataFrames.

The numbers are the command line's: every call runs the same Rust code as ``cuffsim run``,
``cuffsim compliance``, ``cuffsim load`` and the sweep and optimisation studies, and
``Run.write`` writes the very folder ``cuffsim run`` writes. Units: SI inside (Pa, m, m^3,
kg, s); a value set with a string carries its unit (``"3 mm"``, ``"45 mmHg"``).

    import cuffsim
    study = cuffsim.Study.from_file("studies/three-chamber.toml")
    study.set("bladders.initial_thickness", "3 mm")
    run = study.run()
    run.timeseries.to_pandas()            # timeseries.csv as a DataFrame
    run.summary["bladders"][0]["peak_pc_mmhg"]

The guide: docs/guide/python.md.
"""

from ._errors import RunError, StudyError
from ._api import LoadResult, Optimum, Run, Study, optimise, sweep
from ._cuffsim import __version__

__all__ = [
    "LoadResult",
    "Optimum",
    "Run",
    "RunError",
    "Study",
    "StudyError",
    "__version__",
    "optimise",
    "sweep",
]
