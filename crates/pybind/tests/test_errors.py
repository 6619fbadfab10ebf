import numpy as np
import pytest

import smarod


def test_tension_above_the_spring_limit_names_value_and_limit(robot):
    with pytest.raises(ValueError) as e:
        robot.forward([9.5, 0.0, 0.0])
    assert "9.5" in str(e.value) and "7" in str(e.value)


def test_negative_tension_is_refused(robot):
    with pytest.raises(ValueError, match="-0.5"):
        robot.forward([0.0, -0.5, 0.0])


def test_nan_tension_is_refused(robot):
    with pytest.raises(ValueError):
        robot.forward([float("nan"), 0.0, 0.0])


def test_load_outside_the_load_cells_names_grams_and_limit(robot):
    with pytest.raises(ValueError) as e:
        robot.forward([1.0, 0.0, 0.0], load_g=600.0)
    assert "600" in str(e.value) and "500" in str(e.value)


def test_gravity_must_be_a_unit_vector(robot):
    with pytest.raises(ValueError, match="2"):
        robot.forward([1.0, 0.0, 0.0], gravity=(0.0, 0.0, 2.0))


def test_wrong_shapes_are_value_errors(robot):
    with pytest.raises(ValueError, match="3 numbers, got 2"):
        robot.forward([1.0, 0.0])
    with pytest.raises(ValueError, match="2 .* or 3"):
        robot.inverse([1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError, match=r"shape \(N, 3\), got \[5, 4\]"):
        robot.forward_batch(np.zeros((5, 4)))
    with pytest.raises(ValueError, match=r"shape \(N, 3\), got \[3\]"):
        robot.forward_batch([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"shape \(N, 2 or 3\), got \[2, 2, 2\]"):
        robot.inverse_batch(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="one load per row"):
        robot.forward_batch(np.zeros((5, 3)), loads_g=np.zeros(4))


def test_bad_robot_parameters_are_value_errors():
    with pytest.raises(ValueError, match="length_m = -1"):
        smarod.Robot(length_m=-1.0)
    with pytest.raises(ValueError, match="poisson_ratio = 0.7"):
        smarod.Robot(poisson_ratio=0.7)
    with pytest.raises(ValueError, match='"spiral"'):
        smarod.Robot(tendon_model="spiral")
    with pytest.raises(ValueError, match="mu = -0.1"):
        smarod.Robot.paper().forward([1.0, 0.0, 0.0], mu=-0.1)
    with pytest.raises(TypeError):
        smarod.Robot(lenght_m=0.1)  # a misspelt keyword is not silently ignored


def test_non_convergence_raises_solve_error_with_the_residual():
    assert issubclass(smarod.SolveError, Exception)
    assert not issubclass(smarod.SolveError, ValueError)
    starved = smarod.Robot(max_iterations=1)
    with pytest.raises(smarod.SolveError, match="did not converge: residual .* after 1 iteration"):
        starved.forward([3.0, 3.0, 0.0])
    # In a batch the same failure is the row's status, not an exception.
    batch = starved.forward_batch([[3.0, 3.0, 0.0], [0.0, 0.0, 0.0]])
    assert batch.status.tolist() == [smarod.Status.NOT_CONVERGED, smarod.Status.OK]
    assert "did not converge" in batch.errors[0]


def test_weigh_takes_fixed_duties_or_a_bend_tension_not_both():
    with pytest.raises(ValueError, match="duties and bend_n"):
        smarod.weigh(10.0, duties=[0.5, 0.1, 0.1], bend_n=3.3)
    with pytest.raises(ValueError, match="bend_n 0.1 is out of range"):
        smarod.weigh(10.0, bend_n=0.1)
