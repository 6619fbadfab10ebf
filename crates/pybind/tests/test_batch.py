import numpy as np

import smarod


def random_tensions(n, seed=1, high=3.0):
    return np.random.default_rng(seed).uniform(0.0, high, size=(n, 3))


def test_forward_batch_equals_a_loop_of_single_calls(robot):
    tensions = random_tensions(300)
    loads = np.linspace(0.0, 40.0, 300)
    batch = robot.forward_batch(tensions, loads)
    assert batch.tip_mm.shape == (300, 3) and len(batch) == 300
    assert batch.ok.all() and (batch.status == smarod.Status.OK).all()
    for i in range(300):
        single = robot.forward(tensions[i], load_g=loads[i])
        assert np.array_equal(batch.tip_mm[i], single.tip_mm), i
        assert batch.iterations[i] == single.iterations
        assert batch.residual[i] == single.residual
        assert batch.bend_angle_rad[i] == single.bend_angle_rad
    np.testing.assert_array_equal(batch.tensions_n, tensions)


def test_one_load_applies_to_every_row(robot):
    tensions = random_tensions(20, seed=2)
    a = robot.forward_batch(tensions, 25.0, gravity=(-1.0, 0.0, 0.0))
    b = robot.forward_batch(tensions, np.full(20, 25.0), gravity=(-1.0, 0.0, 0.0))
    assert np.array_equal(a.tip_mm, b.tip_mm)


def test_failed_rows_are_reported_and_the_rest_is_solved(robot):
    tensions = random_tensions(10, seed=3)
    tensions[2] = [np.nan, 0.0, 0.0]
    tensions[5] = [8.0, 0.0, 0.0]
    loads = np.zeros(10)
    loads[7] = 900.0
    batch = robot.forward_batch(tensions, loads)
    assert list(np.flatnonzero(~batch.ok)) == [2, 5, 7]
    assert batch.status[2] == smarod.Status.NON_FINITE
    assert batch.status[5] == smarod.Status.TENSION_OUT_OF_RANGE
    assert batch.status[7] == smarod.Status.LOAD_OUT_OF_RANGE
    assert sorted(batch.errors) == [2, 5, 7] and "8" in batch.errors[5]
    assert np.isnan(batch.tip_mm[[2, 5, 7]]).all()
    for i in [0, 1, 3, 4, 6, 8, 9]:
        assert np.array_equal(batch.tip_mm[i], robot.forward(tensions[i]).tip_mm)


def test_inverse_batch_equals_a_loop_of_single_calls(robot):
    rng = np.random.default_rng(4)
    xy = rng.uniform(-40.0, 40.0, size=(60, 2))
    batch = robot.inverse_batch(xy, 10.0)
    assert batch.tensions_n.shape == (60, 3) and batch.ok.all()
    for i in range(60):
        single = robot.inverse(xy[i], load_g=10.0)
        assert np.array_equal(batch.tensions_n[i], single.tensions_n), i
        assert np.array_equal(batch.tip_mm[i], single.tip_mm)
        assert batch.reachable[i] == single.reachable
        assert batch.distance_mm[i] == single.distance_mm


def test_inverse_batch_takes_xyz_targets(robot):
    tips = robot.forward_batch(random_tensions(8, seed=5, high=2.0)).tip_mm
    batch = robot.inverse_batch(tips)
    for i in range(8):
        assert np.array_equal(batch.tensions_n[i], robot.inverse(tips[i]).tensions_n)
    np.testing.assert_allclose(batch.tip_mm, tips, atol=1e-3)


def test_workspace_has_three_sectors_turned_by_120_degrees(robot):
    grid = 6
    ws = robot.workspace(grid, max_tension_n=3.0)
    assert len(ws) == 3 * grid * grid and ws.ok.all()
    tips = ws.tip_mm.reshape(3, grid, grid, 3)
    c, s = np.cos(2 * np.pi / 3), np.sin(2 * np.pi / 3)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(tips[1], tips[0] @ turn.T, atol=1e-6)
    np.testing.assert_allclose(tips[2], tips[1] @ turn.T, atol=1e-6)
    assert ws.tensions_n.max() == 3.0


def tension_path(n, loops=1):
    """Smooth tensions along a closed path, as a trajectory gives them."""
    a = np.linspace(0.0, 2 * np.pi * loops, n, endpoint=False)
    return np.stack([1.5 + np.sin(a), 1.0 + 0.8 * np.cos(a), 0.3 + 0.3 * np.sin(2 * a)], axis=1)


def test_warm_started_batches_agree_with_cold_ones_to_the_tolerance(robot):
    rows = tension_path(1000)
    cold = robot.forward_batch(rows)
    warm = robot.forward_batch(rows, warm_start=True)
    assert warm.ok.all()
    np.testing.assert_allclose(warm.tip_mm, cold.tip_mm, atol=1e-6, rtol=0)
    assert warm.iterations.sum() < cold.iterations.sum()
    targets = cold.tip_mm[::10, :2]
    ik_cold = robot.inverse_batch(targets)
    ik_warm = robot.inverse_batch(targets, warm_start=True)
    np.testing.assert_allclose(ik_warm.tensions_n, ik_cold.tensions_n, atol=1e-6, rtol=0)
    # IK pulls two tendons at most: the FK rows less their common part (which bends nothing).
    two = rows[::10] - rows[::10].min(axis=1, keepdims=True)
    np.testing.assert_allclose(ik_warm.tensions_n, two, atol=1e-6, rtol=0)


def test_python_status_names_match_the_native_codes():
    assert [(s.name, s.value) for s in smarod.Status] == smarod._native.status_codes()
