"""smarod.pick_and_place and smarod.handover give the CLI's `task pick-and-place --json` and
`task handover --json` objects (the phases' wall times aside: they are the machine's)."""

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


def test_handover_matches_the_cli_json():
    scene = ROOT / "docs" / "scenes" / "fig11b.toml"
    cli = cli_task("handover", "--scene", str(scene), "--seed", "0")
    got = smarod.handover(str(scene), seed=0)
    want = cli.result()
    assert without_wall_times(got) == without_wall_times(want)
    assert got["success"] is True and got["confirmed"] is True
    assert abs(got["weighed_g"]["b"]["handover_rise_g"] - 10.0) <= 5.0


def test_a_scene_that_cannot_be_read_is_a_value_error():
    with pytest.raises(ValueError, match="scene"):
        smarod.handover("/nonexistent/scene.toml")
