import math

import numpy as np
import pytest

import smarod


def test_paper_robot_has_table_2_parameters(robot):
    p = robot.params()
    assert p["length_m"] == pytest.approx(0.120)
    assert p["radius_m"] == pytest.approx(0.4e-3)
    assert p["youngs_modulus_pa"] == pytest.approx(77.59e9)
    assert p["poisson_ratio"] == pytest.approx(0.33)
    assert p["tendon_offset_m"] == pytest.approx(8e-3)
    assert p["tendon_angles_deg"] == pytest.approx([0.0, 120.0, 240.0])
    assert p["mu"] == 0.0
    assert p["tendon_model"] == "section"


def test_forward_returns_numpy_shapes_in_mm(robot):
    s = robot.forward(np.array([1.5, 0.0, 0.0]))
    assert s.tip_mm.shape == (3,) and s.tip_mm.dtype == np.float64
    assert s.rotation.shape == (3, 3)
    assert s.backbone_mm.ndim == 2 and s.backbone_mm.shape[1] == 3 and s.backbone_mm.shape[0] >= 2
    np.testing.assert_allclose(s.backbone_mm[0], [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.backbone_mm[-1], s.tip_mm, atol=1e-9)
    # The backbone is inextensible: its polyline is no longer than L = 120 mm, and close to it.
    seg = np.linalg.norm(np.diff(s.backbone_mm, axis=0), axis=1).sum()
    assert 119.0 < seg <= 120.0 + 1e-9
    np.testing.assert_allclose(s.rotation @ s.rotation.T, np.eye(3), atol=1e-9)
    assert s.iterations >= 1 and s.residual < 1e-6


def test_pulling_tendon_one_bends_the_tip_toward_plus_x(robot):
    s = robot.forward([2.0, 0.0, 0.0])
    assert s.tip_mm[0] > 20.0
    assert abs(s.tip_mm[1]) < 1e-9
    assert s.tip_mm[2] < 120.0
    # Tendons 2 and 3 pulled equally bend toward -X, the mirror image.
    m = robot.forward([0.0, 2.0, 2.0])
    np.testing.assert_allclose(m.tip_mm, s.tip_mm * [-1.0, 1.0, 1.0], atol=1e-6)


def test_slack_tendons_leave_the_hanging_rod_straight(robot):
    s = robot.forward([0.0, 0.0, 0.0])
    np.testing.assert_allclose(s.tip_mm, [0.0, 0.0, 120.0], atol=1e-9)


def test_inputs_may_be_lists_tuples_or_integer_arrays(robot):
    a = robot.forward([1, 0, 0]).tip_mm
    b = robot.forward((1.0, 0.0, 0.0)).tip_mm
    c = robot.forward(np.array([1, 0, 0], dtype=np.int64)).tip_mm
    assert np.array_equal(a, b) and np.array_equal(a, c)


def test_inverse_finds_the_tensions_forward_came_from(robot):
    fk = robot.forward([2.0, 0.0, 0.0])
    ik = robot.inverse(fk.tip_mm[:2])
    assert ik.reachable
    assert ik.distance_mm < 1e-3
    np.testing.assert_allclose(ik.tip_mm[:2], fk.tip_mm[:2], atol=1e-3)
    np.testing.assert_allclose(ik.tensions_n, [2.0, 0.0, 0.0], atol=1e-4)


def test_inverse_tensions_bring_forward_back_to_the_target(robot):
    target = np.array([-25.0, 30.0])
    ik = robot.inverse(target)
    assert ik.reachable
    assert (ik.tensions_n >= 0).all() and np.count_nonzero(ik.tensions_n > 1e-12) <= 2
    fk = robot.forward(ik.tensions_n)
    np.testing.assert_allclose(fk.tip_mm[:2], target, atol=1e-3)


def test_stiffer_rod_bends_less(robot):
    soft = robot.forward([2.0, 0.0, 0.0]).tip_mm[0]
    stiff = smarod.Robot(youngs_modulus_pa=2 * 77.59e9).forward([2.0, 0.0, 0.0]).tip_mm[0]
    assert 0.0 < stiff < soft


def test_friction_takes_part_of_the_tension(robot):
    free = robot.forward([2.0, 0.0, 0.0])
    rubbed = robot.forward([2.0, 0.0, 0.0], mu=0.2)
    assert rubbed.tip_mm[0] < free.tip_mm[0]
    # Capstan law: what reaches the tip is F·exp(-mu·phi), phi the bend angle.
    expected = 2.0 * math.exp(-0.2 * rubbed.bend_angle_rad)
    assert rubbed.effective_tensions_n[0] == pytest.approx(expected, rel=1e-6)
    # A robot built with the friction gives the same as passing it per call.
    own = smarod.Robot(mu=0.2).forward([2.0, 0.0, 0.0])
    assert np.array_equal(own.tip_mm, rubbed.tip_mm)


def test_a_carried_load_changes_the_shape(robot):
    free = robot.forward([2.0, 0.0, 0.0])
    sideways = robot.forward([2.0, 0.0, 0.0], load_g=10.0, gravity=(-1.0, 0.0, 0.0))
    assert sideways.tip_mm[0] < free.tip_mm[0] - 1.0


def test_a_robot_pickles_exactly_for_multiprocessing():
    import pickle

    robot = smarod.Robot(youngs_modulus_pa=70e9, tendon_angles_deg=(10, 130, 250), mu=0.12, tendon_model="tip")
    copy = pickle.loads(pickle.dumps(robot))
    assert copy == robot and copy != smarod.Robot.paper()
    assert np.array_equal(copy.forward([1.0, 2.0, 0.0]).tip_mm, robot.forward([1.0, 2.0, 0.0]).tip_mm)
