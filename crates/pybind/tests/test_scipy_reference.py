"""smarod against bench/scipy_reference.py, an independent SciPy implementation of the same
rod model (fsolve + solve_ivp, tight tolerances): tips to 0.01 mm, tensions to 0.01 N."""

import numpy as np
import pytest
import scipy_reference as ref

TIP_MM = 0.01
TENSION_N = 0.01
TIGHT = {"rtol": 1e-10, "atol": 1e-12}


@pytest.fixture(scope="module")
def rod(robot):
    p = robot.params()
    return ref.Rod(
        length_m=p["length_m"],
        radius_m=p["radius_m"],
        youngs_modulus_pa=p["youngs_modulus_pa"],
        poisson_ratio=p["poisson_ratio"],
        density_kg_per_m3=p["density_kg_per_m3"],
        tendon_offset_m=p["tendon_offset_m"],
        tendon_angles_rad=tuple(np.radians(p["tendon_angles_deg"])),
        tip_mass_offset_kg=p["tip_mass_offset_kg"],
    )


FK_CASES = [
    # tensions N, load g, gravity, mu
    ((0.5, 0.0, 0.0), 0.0, (0.0, 0.0, 1.0), 0.0),
    ((3.0, 1.0, 0.0), 0.0, (0.0, 0.0, 1.0), 0.0),
    ((1.0, 4.0, 0.5), 20.0, (0.0, 0.0, 1.0), 0.0),
    ((0.0, 1.5, 0.0), 20.0, (-1.0, 0.0, 0.0), 0.0),  # gravity out of the bending plane
    ((2.5, 0.0, 1.0), 0.0, (0.0, 0.0, 1.0), 0.15),  # capstan friction
]


@pytest.mark.parametrize("tensions,load_g,gravity,mu", FK_CASES)
def test_forward_matches_the_scipy_reference(robot, rod, tensions, load_g, gravity, mu):
    ours = robot.forward(tensions, load_g=load_g, gravity=gravity, mu=mu)
    theirs = ref.forward(rod, tensions, load_kg=load_g / 1e3, gravity=gravity, mu=mu, **TIGHT)
    np.testing.assert_allclose(ours.tip_mm, theirs.tip_m * 1e3, atol=TIP_MM, rtol=0)
    np.testing.assert_allclose(ours.rotation, theirs.rotation, atol=1e-4, rtol=0)
    assert ours.bend_angle_rad == pytest.approx(theirs.bend_angle_rad, abs=1e-4)


IK_CASES = [
    # target mm, load g, gravity, mu
    ((20.0, 0.0), 0.0, (0.0, 0.0, 1.0), 0.0),
    ((-30.0, 25.0), 0.0, (0.0, 0.0, 1.0), 0.0),
    ((10.0, -45.0), 20.0, (0.0, 0.0, 1.0), 0.0),
    ((35.0, 15.0), 0.0, (0.0, 0.0, 1.0), 0.15),
]


@pytest.mark.parametrize("target_mm,load_g,gravity,mu", IK_CASES)
def test_inverse_matches_the_scipy_reference(robot, rod, target_mm, load_g, gravity, mu):
    ours = robot.inverse(target_mm, load_g=load_g, gravity=gravity, mu=mu)
    theirs = ref.inverse(rod, np.asarray(target_mm) * 1e-3, load_kg=load_g / 1e3, gravity=gravity, mu=mu, **TIGHT)
    assert ours.reachable
    np.testing.assert_allclose(ours.tensions_n, theirs.tensions_n, atol=TENSION_N, rtol=0)
    np.testing.assert_allclose(ours.tip_mm, theirs.shape.tip_m * 1e3, atol=TIP_MM, rtol=0)
