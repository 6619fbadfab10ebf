"""smarod (Python) gives bit for bit what the `smarod` CLI prints with --json.

scripts/test-python builds the CLI and passes its path in SMAROD_CLI; without it the test
looks for target/debug/smarod and target/release/smarod of the workspace.
"""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


def cli_path():
    env = os.environ.get("SMAROD_CLI")
    if env:
        return env
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / "smarod"
        if p.exists():
            return str(p)
    raise FileNotFoundError("no smarod binary: run `cargo build -p smarod-cli` or set SMAROD_CLI")


def cli(*args):
    out = subprocess.run([cli_path(), *args, "--json"], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def csv(v):
    return ",".join(repr(float(x)) for x in v)


FK_CASES = [
    # tensions N, load g, gravity, mu, tendon model
    ((2.0, 0.0, 0.0), 0.0, (0.0, 0.0, 1.0), 0.0, "section"),
    ((0.3, 1.7, 0.0), 12.5, (0.0, 0.0, 1.0), 0.0, "section"),
    ((1.1, 0.0, 2.9), 20.0, (-1.0, 0.0, 0.0), 0.0, "section"),
    ((2.5, 0.4, 0.0), 7.0, (0.0, 0.0, 1.0), 0.17, "section"),
    ((0.0, 2.2, 1.0), 15.0, (-1.0, 0.0, 0.0), 0.0, "tip"),
]


@pytest.mark.parametrize("tensions,load_g,gravity,mu,model", FK_CASES)
def test_forward_equals_the_cli_to_the_last_digit(tensions, load_g, gravity, mu, model):
    import smarod

    robot = smarod.Robot(tendon_model=model)
    ours = robot.forward(tensions, load_g=load_g, gravity=gravity, mu=mu)
    theirs = cli(
        "fk", "--tensions", csv(tensions), "--load-g", repr(load_g), "--gravity", csv(gravity),
        "--mu", repr(mu), "--tendon-model", model,
    )
    assert ours.tip_mm.tolist() == theirs["tip_mm"]
    assert ours.rotation.ravel().tolist() == theirs["tip_rotation"]
    assert ours.backbone_mm.tolist() == theirs["backbone_mm"]
    assert ours.tendon_lengths_mm.tolist() == theirs["tendon_lengths_mm"]
    assert ours.effective_tensions_n.tolist() == theirs["effective_tensions_n"]
    assert np.degrees(ours.bend_angle_rad) == theirs["bend_angle_deg"]
    assert ours.iterations == theirs["iterations"]
    assert ours.residual == theirs["residual"]


IK_CASES = [
    # target mm, load g, gravity, mu, pretension N
    ((-37.5, 4.0), 0.0, (0.0, 0.0, 1.0), 0.0, 0.0),
    ((21.3, -18.9), 10.0, (0.0, 0.0, 1.0), 0.2, 0.25),
    ((5.0, 30.0), 20.0, (-1.0, 0.0, 0.0), 0.0, 0.0),
    ((30.0, 10.0, 110.0), 0.0, (0.0, 0.0, 1.0), 0.0, 0.0),
]


@pytest.mark.parametrize("target,load_g,gravity,mu,pretension", IK_CASES)
def test_inverse_equals_the_cli_to_the_last_digit(robot, target, load_g, gravity, mu, pretension):
    ours = robot.inverse(target, load_g=load_g, gravity=gravity, mu=mu, pretension_n=pretension)
    args = ["ik", "--target-mm", csv(target), "--load-g", repr(load_g), "--gravity", csv(gravity)]
    args += ["--mu", repr(mu), "--pretension-n", repr(pretension)]
    out = subprocess.run([cli_path(), *args, "--json"], capture_output=True, text=True)
    theirs = json.loads(out.stdout)  # printed even when the CLI then exits 2 (unreachable)
    assert ours.tensions_n.tolist() == theirs["tensions_n"]
    assert ours.moment_nm.tolist() == theirs["moment_nm"]
    assert ours.tip_mm.tolist() == theirs["tip_mm"]
    assert ours.reachable == theirs["reachable"]
    assert ours.tension_limited == theirs["tension_limited"]
    assert ours.distance_mm == theirs["distance_mm"]
    assert np.degrees(ours.bend_angle_rad) == theirs["bend_angle_deg"]
    assert ours.iterations == theirs["iterations"]
    assert ours.residual == theirs["residual"]
    assert out.returncode == (0 if ours.reachable else 2)
