"""examples/analysis.py runs the simulated heart through `smarod track`, reads the MCAP log
with smarod.read_log and plots it; the errors it computes from the log are the loop's own."""

import os
import pathlib
import subprocess
import sys

import numpy as np

import smarod
from test_cli import cli_path

ROOT = pathlib.Path(__file__).resolve().parents[3]


def test_analysis_example_plots_the_heart_from_its_log(tmp_path):
    png, log = tmp_path / "heart.png", tmp_path / "heart.mcap"
    env = dict(os.environ, SMAROD_CLI=cli_path())
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "analysis.py"), "--out", str(png), "--log", str(log)],
        capture_output=True, text=True, check=True, env=env,
    )
    assert png.stat().st_size > 20_000 and png.read_bytes()[:4] == b"\x89PNG"

    data = smarod.read_log(log)
    result = smarod.read_log_metadata(log)["outcome"]["result"]
    cycles = result["cycles"]
    assert all(len(data[t]["time_s"]) == cycles for t in ("/tip/reference", "/tip/true", "/tensions/measured"))
    assert data["/tensions/measured"]["tension_n"].shape == (cycles, 3)
    # The loop's metric, recomputed from the log: 3D tip error in % of the 120 mm rod, lead-in left out.
    keep = ~data["/tip/reference"]["lead_in"]
    err = np.linalg.norm(data["/tip/true"]["position_m"] - data["/tip/reference"]["position_m"], axis=1)
    assert keep.dtype == bool and 0 < np.count_nonzero(~keep) < cycles
    assert abs(np.max(err[keep]) * 1e3 / 120.0 * 100 - result["tracked"]["max_pct"]) < 1e-9
    assert f"max true error {result['tracked']['max_pct']:.2f} %" in out.stdout
