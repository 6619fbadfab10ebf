"""Running a study: a local process pool, or Dask distributed; one table, resumable."""

from __future__ import annotations

import os
import sys
import time
from typing import Any

from smarod.study.spec import METRICS, Study


def run_one(spec: Study, run: dict[str, Any]) -> dict[str, Any]:
    """One run as a table row; a failure is a row with ``status = "error"`` and its message."""
    import smarod

    row: dict[str, Any] = {"run_id": run["run_id"], "seed": run["seed"], **run["inputs"]}
    metrics = METRICS + [m for m in spec.metrics if m not in METRICS]
    t0 = time.perf_counter()
    try:
        report = smarod.track(**spec.call(run)).to_dict()
        row["status"] = report["status"]
        row["error"] = None
        for m in metrics:
            row[m] = report.get(m)
    except Exception as e:  # every failure is kept as a row, never lost
        row["status"] = "error"
        row["error"] = f"{type(e).__name__}: {e}"
        for m in metrics:
            row[m] = None
    row["wall_s"] = time.perf_counter() - t0
    return row


def _columns(spec: Study) -> list[str]:
    metrics = METRICS + [m for m in spec.metrics if m not in METRICS]
    return ["run_id", "seed", *spec.varied, "status", "error", *metrics, "wall_s"]


class _Progress:
    def __init__(self, total: int, done: int, enabled: bool) -> None:
        self.total, self.done, self.enabled = total, done, enabled
        self.t0 = time.perf_counter()
        self._draw()

    def step(self) -> None:
        self.done += 1
        self._draw()

    def _draw(self) -> None:
        if not self.enabled or self.total == 0:
            return
        width = 30
        filled = width * self.done // self.total
        rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
        sys.stderr.write(
            f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs ({rate:.2f}/s)"
        )
        if self.done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _frame(spec: Study, rows: list[dict[str, Any]]):
    import pandas as pd

    df = pd.DataFrame(rows, columns=_columns(spec))
    return df.sort_values("run_id", kind="stable").reset_index(drop=True)


def _done_rows(spec: Study, out: str | None, runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows already in ``out`` (resume); their inputs must be the spec's."""
    if not out or not os.path.exists(out):
        return []
    import pandas as pd

    old = pd.read_parquet(out)
    if list(old.columns) != _columns(spec):
        raise ValueError(f"{out}: its columns are not this study's; use another --out")
    by_id = {r["run_id"]: r for r in runs}
    rows = []
    for rec in old.to_dict("records"):
        run = by_id.get(int(rec["run_id"]))
        same = run is not None and int(rec["seed"]) == run["seed"] and all(
            rec[k] == v for k, v in run["inputs"].items()
        )
        if not same:
            raise ValueError(f"{out}: run {rec['run_id']} has other inputs than this study's")
        rows.append(rec)
    return rows


def _save(spec: Study, rows: list[dict[str, Any]], out: str | None) -> None:
    if out:
        tmp = out + ".partial"
        _frame(spec, rows).to_parquet(tmp, index=False)
        os.replace(tmp, out)


def run(
    spec: Study,
    client: Any = None,
    workers: int | None = None,
    *,
    engine: str = "local",
    scheduler: str | None = None,
    out: str | None = None,
    progress: bool = True,
    checkpoint_every: int = 50,
):
    """Runs every run of ``spec`` not yet in ``out``; returns the whole table (DataFrame).

    client: a ``distributed.Client`` (runs on its cluster). Else ``scheduler`` (an address)
    or ``engine="dask"`` (a ``LocalCluster`` of ``workers`` processes, one thread each), else
    a local process pool of ``workers`` processes (default: all cores; 1 runs in this process).
    """
    runs = spec.runs()
    rows = _done_rows(spec, out, runs)
    done = {int(r["run_id"]) for r in rows}
    todo = [r for r in runs if r["run_id"] not in done]
    bar = _Progress(len(runs), len(done), progress)
    since_save = 0

    def collect(row: dict[str, Any]) -> None:
        nonlocal since_save
        rows.append(row)
        bar.step()
        since_save += 1
        if since_save >= checkpoint_every:
            _save(spec, rows, out)
            since_save = 0

    if todo:
        if client is not None or scheduler is not None or engine == "dask":
            _run_dask(spec, todo, client, scheduler, workers, collect)
        elif engine == "local":
            _run_local(spec, todo, workers, collect)
        else:
            raise ValueError(f"engine '{engine}': expected 'local' or 'dask'")
    _save(spec, rows, out)
    return _frame(spec, rows)


def _run_local(spec: Study, todo, workers, collect) -> None:
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise ValueError(f"workers {n}: must be >= 1")
    if n == 1:
        for r in todo:
            collect(run_one(spec, r))
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: no fork of a process that may hold threads (Dask, the extension's pool).
    with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(run_one, spec, r) for r in todo]
        for f in as_completed(futures):
            collect(f.result())


def _run_dask(spec: Study, todo, client, scheduler, workers, collect) -> None:
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    own = client is None
    if own:
        if scheduler is not None:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            client = Client(cluster)
    try:
        futures = [client.submit(run_one, spec, r, pure=False) for r in todo]
        for f in as_completed(futures):
            collect(f.result())
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
