"""``python -m smarod.study SPEC.toml --out results.parquet [--engine local|dask] [--workers N]
[--scheduler ADDRESS]``: runs a study spec (docs/studies.md) and saves its table."""

from __future__ import annotations

import argparse
import sys

from smarod.study.runner import run
from smarod.study.spec import load_spec


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m smarod.study", description=__doc__)
    p.add_argument("spec", help="study spec (TOML)")
    p.add_argument("--out", required=True, help="results table (Parquet); resumed when it exists")
    p.add_argument("--engine", choices=["local", "dask"], default="local")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--scheduler", default=None, help="address of a Dask scheduler (tcp://host:8786)")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    try:
        spec = load_spec(a.spec)
    except (OSError, ValueError, TypeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    df = run(
        spec,
        workers=a.workers,
        engine=a.engine,
        scheduler=a.scheduler,
        out=a.out,
        progress=not a.no_progress,
    )
    failed = int((df["status"] == "error").sum())
    print(f"{len(df)} runs, {failed} failed -> {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
