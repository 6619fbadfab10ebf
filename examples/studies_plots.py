"""Makes the three plots of docs/studies.md (small sizes: seconds to a minute on 2 cores).

    python examples/studies_plots.py docs/
"""

import sys

from smarod.study import ready


def main(folder: str) -> None:
    fast = {"calibrate": False}
    df = ready.robustness(n_plants=8, options=fast, workers=2)
    print(df.nlargest(3, "max_error_pct")[["run_id", "seed", "max_error_pct"]].to_string())
    ready.plot_robustness(df, f"{folder}/studies-robustness.png")
    df = ready.workspace_map(xs_mm=(-20.0, 0.0, 20.0), ys_mm=(-20.0, 0.0, 20.0),
                             loads_g=(0.0, 20.0), workers=2)
    ready.plot_workspace(df, f"{folder}/studies-workspace.png")
    df = ready.pretension_speed(pretensions_n=(0.3, 0.5, 0.8), speeds_mm_s=(0.8, 1.6, 3.2),
                                options=fast, workers=2)
    ready.plot_pretension_speed(df, f"{folder}/studies-pretension-speed.png")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs")
