"""smarod.pick_and_track gives the CLI's `task pick-and-track --json` object."""

import json
import subprocess

import smarod
from test_cli import cli_path


def test_pick_and_track_matches_the_cli_json():
    args = ["task", "pick-and-track", "--trajectory", "circle", "--object-g", "10", "--seed", "1",
            "--no-log", "--json"]
    want = json.loads(subprocess.run([cli_path(), *args], capture_output=True, check=True, text=True).stdout)
    got = smarod.pick_and_track("circle", 10.0, seed=1)
    assert got == want
    assert got["status"] == "completed"
    assert abs(got["weighed_g"] - 10.0) <= 5.0
