"""The study spec: what varies (grids and distributions), over which seeds, with which options."""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import numpy as np

#: The metrics every row carries (keys of `smarod track --json`).
METRICS = ["max_error_pct", "mean_error_pct", "max_error_est_pct", "mean_error_est_pct"]

#: Keys of `smarod.track` that a study may vary or fix; any other key is a plant-config key.
TRACK_OPTIONS = {
    "trajectory",
    "load_g",
    "assume_load_g",
    "adapt",
    "controller",
    "max_speed_mm_s",
    "ease_in_mm",
    "corner_dwell_s",
    "pretension_n",
    "correction",
    "correction_gain_per_s",
    "calibrate",
    "shakedown",
    "mu",
}


@dataclasses.dataclass
class Study:
    """A study.

    trajectory: the drawing every run tracks (unless ``vary`` has ``trajectory``).
    seeds: the plant noise seeds; every variant runs once per seed.
    samples: how many random plants the distributions in ``vary`` are drawn for.
    vary: key -> list (a grid) or ``{"normal": [mean, sd]}`` / ``{"uniform": [lo, hi]}``.
      Keys are dotted plant-config keys (``thermal.ambient_c``) or `smarod.track` options
      (``load_g``, ``pretension_n``, ``max_speed_mm_s``, ``trajectory``, ``mu``, ...).
    options: fixed `smarod.track` options for every run.
    metrics: report keys kept as columns besides :data:`METRICS`.
    sample_seed: seed of the draws of the distributions.
    """

    trajectory: str = "heart"
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    samples: int = 1
    vary: dict[str, Any] = dataclasses.field(default_factory=dict)
    options: dict[str, Any] = dataclasses.field(default_factory=dict)
    metrics: list[str] = dataclasses.field(default_factory=list)
    sample_seed: int = 0

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ValueError("study: seeds must list at least one seed")
        if int(self.samples) < 1:
            raise ValueError(f"study: samples {self.samples} must be >= 1")
        for key, v in self.vary.items():
            if isinstance(v, dict):
                if len(v) != 1 or next(iter(v)) not in ("normal", "uniform"):
                    raise ValueError(
                        f"vary.{key}: a distribution is {{normal = [mean, sd]}} or {{uniform = [lo, hi]}}, got {v}"
                    )
                (a, b) = next(iter(v.values()))
                float(a), float(b)
            elif not isinstance(v, (list, tuple)) or len(v) == 0:
                raise ValueError(f"vary.{key}: a non-empty list (grid) or a distribution, got {v!r}")
        for key in self.options:
            if key not in TRACK_OPTIONS:
                raise ValueError(f"options.{key}: not an option of smarod.track ({sorted(TRACK_OPTIONS)})")

    @property
    def varied(self) -> list[str]:
        """The varied keys, in spec order (each is a column)."""
        return list(self.vary)

    def runs(self) -> list[dict[str, Any]]:
        """Every run: ``{"run_id", "seed", "inputs": {key: value}}``, in a fixed order."""
        grid_keys = [k for k, v in self.vary.items() if not isinstance(v, dict)]
        dist_keys = [k for k, v in self.vary.items() if isinstance(v, dict)]
        rng = np.random.default_rng(self.sample_seed)
        n = int(self.samples) if dist_keys else 1
        draws: list[dict[str, float]] = [{} for _ in range(n)]
        for key in dist_keys:
            ((kind, (a, b)),) = self.vary[key].items()
            values = rng.normal(a, b, n) if kind == "normal" else rng.uniform(a, b, n)
            for i in range(n):
                draws[i][key] = float(values[i])
        out = []
        for combo in itertools.product(*(self.vary[k] for k in grid_keys)):
            for sample in draws:
                for seed in self.seeds:
                    inputs = dict(zip(grid_keys, combo))
                    inputs.update(sample)
                    inputs = {k: _plain(inputs[k]) for k in self.varied}
                    out.append({"run_id": len(out), "seed": int(seed), "inputs": inputs})
        return out

    def call(self, run: dict[str, Any]) -> dict[str, Any]:
        """The keyword arguments of `smarod.track` for one run."""
        kwargs: dict[str, Any] = {"trajectory": self.trajectory, **self.options}
        plant: dict[str, Any] = {}
        for key, value in run["inputs"].items():
            if key in TRACK_OPTIONS:
                kwargs[key] = value
            else:
                plant[key] = value
        kwargs["plant_config"] = plant or None
        kwargs["seed"] = run["seed"]
        return kwargs


def _plain(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def load_spec(path: str) -> Study:
    """A :class:`Study` from a TOML spec file (docs/studies.md)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python < 3.11
        import tomli as tomllib  # type: ignore[no-redef]
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    unknown = set(doc) - {"study", "vary", "options"}
    if unknown:
        raise ValueError(f"{path}: unknown table(s) {sorted(unknown)}: expected [study], [vary], [options]")
    s = dict(doc.get("study", {}))
    allowed = {"trajectory", "seeds", "samples", "metrics", "sample_seed"}
    bad = set(s) - allowed
    if bad:
        raise ValueError(f"{path}: [study] has unknown key(s) {sorted(bad)}: expected {sorted(allowed)}")
    return Study(vary=_flatten(doc.get("vary", {})), options=dict(doc.get("options", {})), **s)


def _flatten(vary: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """`thermal.ambient_c = ...` unquoted in TOML is a nested table: back to dotted keys."""
    out: dict[str, Any] = {}
    for key, v in vary.items():
        name = f"{prefix}{key}"
        if isinstance(v, dict) and not (set(v) & {"normal", "uniform"}):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out
