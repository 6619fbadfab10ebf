"""smarod.pick_and_place gives the CLI's `task pick-and-place --json` object (the phases' wall
times aside: they are the machine's); smarod.handover gives the numbers the CLI's test holds
`task handover --json` to."""

import json
import subprocess

import pytest

import smarod
from test_cli import ROOT, cli_path


def without_wall_times(v):
    for p in v["phases"]:
        p.pop("wall_s")
    return v


def cli_task(*args):
    """Starts the CLI's task in the background (the test runs the Python call meanwhile: each
    task is a minute of one core); `.result()` waits for its JSON."""
    p = subprocess.Popen([cli_path(), "task", *args, "--json"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)

    class Running:
        @staticmethod
        def result():
            out, err = p.communicate()
            assert p.returncode == 0, err
            return json.loads(out)

    return Running


def test_pick_and_place_matches_the_cli_json():
    scene = ROOT / "docs" / "scenes" / "fig11a.toml"
    cli = cli_task("pick-and-place", "--scene", str(scene), "--seed", "0")
    got = smarod.pick_and_place(scene, seed=0)
    want = cli.result()
    assert without_wall_times(got) == without_wall_times(want)
    assert got["success"] is True


def test_handover_gives_the_documented_seed_0():
    # The binding calls the job the CLI calls and returns its `json()` (the pick-and-place
    # test above holds that path equal to the CLI's output); crates/cli/tests/handover_cli.rs
    # holds the CLI's seed 0 to these same numbers, so the two agree without running the
    # two-robot task twice (a minute of a core each).
    scene = ROOT / "docs" / "scenes" / "fig11b.toml"
    got = smarod.handover(str(scene), seed=0)
    assert got["seeds"] == [0, 1]
    assert abs(got["placed_error_mm"] - 1.35) <= 1.0
    assert abs(got["weighed_g"]["a"]["pick_g"] - 10.43) <= 0.5
    assert abs(got["weighed_g"]["a"]["handover_fall_g"] - 10.54) <= 0.5
    assert abs(got["weighed_g"]["b"]["handover_rise_g"] - 9.93) <= 0.5
    assert got["collisions"] == []
    assert all("wall_s" in p for p in got["phases"])
    assert got["success"] is True and got["confirmed"] is True
    assert abs(got["weighed_g"]["b"]["handover_rise_g"] - 10.0) <= 5.0


def test_a_scene_that_cannot_be_read_is_a_value_error():
    with pytest.raises(ValueError, match="scene"):
        smarod.handover("/nonexistent/scene.toml")
