"""smarod.pick_and_track gives the CLI's `task pick-and-track --json` object."""

import json
import subprocess

import pytest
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


def test_pick_and_track_with_a_given_robot_shakes_down_a_warm_room():
    """With `robot` given nothing identifies the springs, so the shakedown measures them: at
    35 °C they cool back to about 0.9 N and the pretension is raised above that."""
    robot = smarod.Robot.paper()
    got = smarod.pick_and_track("circle", 10.0, plant_config={"thermal.ambient_c": 35.0},
                                robot=robot, seed=0)
    assert got["identified_here"] is False
    floors = [s["warm_floor_n"] for s in got["shakedown"]["springs"]]
    assert min(floors) > 0.7, floors
    assert got["pretension_n"] > max(floors)
    off = smarod.pick_and_track("circle", 10.0, plant_config={"thermal.ambient_c": 35.0},
                                robot=robot, seed=0, shakedown="off")
    assert off["shakedown"] is None and off["pretension_n"] == 0.5
    assert got["mean_error_pct"] < 0.5 * off["mean_error_pct"]


def test_pick_and_track_takes_the_cli_load_options_and_refuses_as_it_does():
    """A profile on the task is carried besides the object from the drawing's start, so it
    must start at 0 g; the online estimate needs the springs' stiffness (both refused before
    anything moves)."""
    with pytest.raises(ValueError, match="load_profile starts at 5 g"):
        smarod.pick_and_track("circle", 10.0, load_profile="0:5,30:10")
    with pytest.raises(ValueError, match="spring_stiffness_n_per_m is missing"):
        smarod.pick_and_track("circle", 10.0, load_profile="0:0,30:10", online_load=True)
    with pytest.raises(ValueError, match="choose one"):
        smarod.pick_and_track("circle", 10.0, online_load=True, told_load_profile=True)
