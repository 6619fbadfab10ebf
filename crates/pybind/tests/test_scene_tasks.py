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
    out = subprocess.run([cli_path(), "task", *args, "--json"], capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout)


def test_pick_and_place_matches_the_cli_json():
    scene = ROOT / "docs" / "scenes" / "fig11a.toml"
    want = cli_task("pick-and-place", "--scene", str(scene), "--seed", "0")
    got = smarod.pick_and_place(scene, seed=0)
    assert without_wall_times(got) == without_wall_times(want)
    assert got["success"] is True


def test_handover_matches_the_cli_json():
    scene = ROOT / "docs" / "scenes" / "fig11b.toml"
    want = cli_task("handover", "--scene", str(scene), "--seed", "0")
    got = smarod.handover(str(scene), seed=0)
    assert without_wall_times(got) == without_wall_times(want)
    assert got["success"] is True and got["confirmed"] is True
    assert abs(got["weighed_g"]["b"]["handover_rise_g"] - 10.0) <= 5.0


def test_a_scene_that_cannot_be_read_is_a_value_error():
    with pytest.raises(ValueError, match="scene"):
        smarod.handover("/nonexistent/scene.toml")
