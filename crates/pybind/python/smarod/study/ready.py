"""Ready-made studies, each a function returning its table and a plot function.

The sizes are small by default so they run in seconds; raise ``n_plants`` / the grids for a
real study (and pass ``client=`` to run on a cluster).
"""

from __future__ import annotations

import os
import tempfile
from typing import Any

from smarod.study.runner import run
from smarod.study.spec import Study

#: A plausible spread of the plant around its default (used by :func:`robustness`).
SPREAD = {
    "sma.stiffness_austenite_n_per_m": {"normal": [108.0, 6.0]},
    "thermal.ambient_c": {"uniform": [18.0, 30.0]},
    "robot.capstan_mu": {"uniform": [0.08, 0.16]},
    "robot.tip_mass_offset_kg": {"normal": [0.002, 0.0005]},
    "load_cell.noise_counts_rms": {"uniform": [1000.0, 3000.0]},
}


def robustness(n_plants: int = 8, trajectory: str = "heart", seeds=(0,), spread=None,
               options=None, **run_kw: Any):
    """The tracking error over ``n_plants`` random plants (``spread``: key -> distribution).

    Every row holds the drawn plant keys and the seed: replay a worst case with
    ``smarod track --trajectory T --seed S --plant-config FILE`` where FILE is
    :func:`plant_toml` of the row.
    """
    spec = Study(trajectory=trajectory, seeds=list(seeds), samples=n_plants,
                 vary=dict(spread or SPREAD), options=dict(options or {}))
    return run(spec, **run_kw)


def plant_toml(row, path: str) -> str:
    """Writes the plant of a study row (its dotted plant keys on the default) as TOML."""
    import smarod

    try:
        import tomllib
    except ModuleNotFoundError:  # Python < 3.11
        import tomli as tomllib  # type: ignore[no-redef]
    config = tomllib.loads(smarod.SimPlant.default_config())
    for key, value in dict(row).items():
        if "." not in key:
            continue
        *tables, name = key.split(".")
        here = config
        for t in tables:
            here = here[t]
        here[name] = value.item() if hasattr(value, "item") else value
    text = smarod.SimPlant(config).config()
    with open(path, "w") as f:
        f.write(text)
    return path


def workspace_map(xs_mm=(-20.0, 0.0, 20.0), ys_mm=(-20.0, 0.0, 20.0), loads_g=(0.0, 20.0),
                  seeds=(0,), options=None, folder: str | None = None, **run_kw: Any):
    """Shape sensing over the workspace: the robot holds each target (a two-point drawing
    at the target) for each load; the row's ``mean_error_est_pct`` is the estimated tip's
    error and ``mean_error_pct`` the true tip's, both against the target, % of the length.
    Adds ``target_x_mm`` / ``target_y_mm``."""
    folder = folder or tempfile.mkdtemp(prefix="smarod-workspace-")
    paths = {}
    for x in xs_mm:
        for y in ys_mm:
            p = os.path.join(folder, f"hold_{x:+.1f}_{y:+.1f}.csv")
            with open(p, "w") as f:
                f.write(f"x_mm,y_mm\n{x},{y}\n{x + 0.5},{y}\n")
            paths[p] = (x, y)
    opts = {"calibrate": False, "max_speed_mm_s": 1.0, **(options or {})}
    spec = Study(seeds=list(seeds), vary={"trajectory": list(paths), "load_g": list(loads_g)},
                 options=opts)
    df = run(spec, **run_kw)
    df["target_x_mm"] = [paths[t][0] for t in df["trajectory"]]
    df["target_y_mm"] = [paths[t][1] for t in df["trajectory"]]
    return df


def pretension_speed(pretensions_n=(0.3, 0.5, 0.8), speeds_mm_s=(0.8, 1.6, 3.2),
                     trajectory: str = "heart", seeds=(0,), options=None, **run_kw: Any):
    """A grid of pretension × maximum speed; which pair minimises the error."""
    spec = Study(trajectory=trajectory, seeds=list(seeds),
                 vary={"pretension_n": list(pretensions_n), "max_speed_mm_s": list(speeds_mm_s)},
                 options=dict(options or {}))
    return run(spec, **run_kw)


def plot_robustness(df, path: str) -> None:
    """Histogram of the max error over the plants, the worst three marked with their seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = df[df["status"] != "error"]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.hist(ok["max_error_pct"].dropna(), bins=max(5, len(ok) // 3), color="#4477aa")
    for _, r in ok.nlargest(3, "max_error_pct").iterrows():
        ax.axvline(r["max_error_pct"], color="#cc3311", lw=0.8)
        ax.text(r["max_error_pct"], ax.get_ylim()[1] * 0.9, f" run {r['run_id']}", fontsize=7)
    ax.set_xlabel("max tip error (% L), true tip")
    ax.set_ylabel("plants")
    ax.set_title(f"robustness: {len(ok)} plants, {len(df) - len(ok)} failed", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_workspace(df, path: str) -> None:
    """Estimated-tip error at each target, one panel per load."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loads = sorted(df["load_g"].unique())
    fig, axes = plt.subplots(1, len(loads), figsize=(3.2 * len(loads), 3), squeeze=False)
    vmax = float(df["mean_error_est_pct"].max())
    for ax, load in zip(axes[0], loads):
        d = df[df["load_g"] == load]
        sc = ax.scatter(d["target_x_mm"], d["target_y_mm"], c=d["mean_error_est_pct"],
                        s=220, cmap="viridis", vmin=0, vmax=vmax)
        ax.set_title(f"{load:g} g", fontsize=9)
        ax.set_xlabel("x (mm)")
        ax.set_aspect("equal")
    axes[0][0].set_ylabel("y (mm)")
    fig.colorbar(sc, ax=axes[0].tolist(), label="mean error, estimated tip (% L)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_pretension_speed(df, path: str) -> None:
    """Max error of the true tip over pretension × speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = df.pivot_table(index="pretension_n", columns="max_speed_mm_s", values="max_error_pct")
    fig, ax = plt.subplots(figsize=(4.2, 3.2))
    im = ax.imshow(table.values, origin="lower", cmap="magma_r")
    ax.set_xticks(range(len(table.columns)), [f"{v:g}" for v in table.columns])
    ax.set_yticks(range(len(table.index)), [f"{v:g}" for v in table.index])
    for i in range(table.shape[0]):
        for j in range(table.shape[1]):
            ax.text(j, i, f"{table.values[i, j]:.2f}", ha="center", va="center", fontsize=7, color="w")
    ax.set_xlabel("max speed (mm/s)")
    ax.set_ylabel("pretension (N)")
    fig.colorbar(im, label="max error, true tip (% L)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
