"""Studies: many `smarod.track` runs over plant variants, loads, trajectories and seeds.

A study is a spec (:class:`Study`, or a TOML file, format in docs/studies.md) expanded into
runs; :func:`run` executes them on a local process pool (default), or on Dask distributed
when given a ``distributed.Client`` (or ``engine="dask"``: a ``LocalCluster``), and returns
one pandas DataFrame, one row per run (inputs, seed, status, error, metrics, wall_s), sorted
by ``run_id``. Failures are rows with their error. With ``out=...parquet`` a study resumes
from the file without redoing finished runs.

Needs the optional extra: ``pip install ./crates/pybind[study]`` (dask[distributed], pandas,
pyarrow). The core package stays numpy-only.

    >>> from smarod import study
    >>> spec = study.Study(trajectory="circle", seeds=[0, 1], samples=4,
    ...                    vary={"thermal.ambient_c": {"normal": [22, 3]}},
    ...                    options={"max_speed_mm_s": 4.0, "calibrate": False})
    >>> df = study.run(spec, workers=2)
"""

from smarod.study.spec import METRICS, Study, load_spec
from smarod.study.runner import run, run_one
from smarod.study import ready

__all__ = ["METRICS", "Study", "load_spec", "ready", "run", "run_one"]
