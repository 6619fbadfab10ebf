import numpy as np
import pytest

import smarod


def run(plant, duties, seconds, dt_s=0.02):
    m = None
    for _ in range(int(round(seconds / dt_s))):
        m = plant.step(duties, dt_s)
    return m


def test_heating_one_spring_pulls_its_tendon():
    plant = smarod.SimPlant(seed=3)
    start = plant.read()
    m = run(plant, [0.5, 0.0, 0.0], 10.0)
    assert m.time_s == pytest.approx(10.0)
    assert plant.time_s == pytest.approx(10.0)
    assert m.tensions_n.shape == (3,)
    assert m.tensions_n[0] > start.tensions_n[0] + 0.3
    assert m.tensions_n[0] > m.tensions_n[1] + 0.3
    s = plant.state()
    assert s["temperatures_c"][0] > s["temperatures_c"][1] + 10.0
    # The true robot bends toward tendon 1 (+X).
    assert s["tip_mm"][0] > 5.0 and abs(s["tip_mm"][1]) < 1.0


def test_same_seed_gives_the_same_run_bit_for_bit():
    a, b, c = smarod.SimPlant(seed=11), smarod.SimPlant(seed=11), smarod.SimPlant(seed=12)
    duties = [0.3, 0.6, 0.0]
    ra = [run(a, duties, 0.2).tensions_n.tolist() for _ in range(20)]
    rb = [run(b, duties, 0.2).tensions_n.tolist() for _ in range(20)]
    rc = [run(c, duties, 0.2).tensions_n.tolist() for _ in range(20)]
    assert ra == rb
    assert ra != rc  # another seed, other load-cell noise


def test_config_as_toml_text_or_dict():
    weak_toml = smarod.SimPlant("[electrical]\nsupply_v = 3.0\n", seed=1)
    weak_dict = smarod.SimPlant({"electrical": {"supply_v": 3.0}}, seed=1)
    strong = smarod.SimPlant(seed=1)
    t_toml = run(weak_toml, [0.6, 0.0, 0.0], 8.0).tensions_n
    t_dict = run(weak_dict, [0.6, 0.0, 0.0], 8.0).tensions_n
    t_strong = run(strong, [0.6, 0.0, 0.0], 8.0).tensions_n
    assert t_toml.tolist() == t_dict.tolist()
    assert t_toml[0] < t_strong[0] - 0.1
    assert "supply_v = 3.0" in weak_toml.config()
    assert "[electrical]" in smarod.SimPlant.default_config()


def test_bad_plant_input_names_the_value_and_the_limit():
    plant = smarod.SimPlant()
    with pytest.raises(ValueError, match=r"duty 1.5 for spring 2 is outside \[0, 1\]"):
        plant.step([0.0, 1.5, 0.0])
    with pytest.raises(ValueError, match="dt_s = -0.1"):
        plant.step([0.0, 0.0, 0.0], -0.1)
    with pytest.raises(ValueError, match=r"load_g = 900 g is out of range: \[0, 500\] g"):
        plant.set_load_g(900.0)
    with pytest.raises(ValueError, match="supply_v"):
        smarod.SimPlant({"electrical": {"supply_v": -5.0}})
    with pytest.raises(ValueError, match="unknown field"):
        smarod.SimPlant({"electrical": {"supply_volts": 5.0}})
    with pytest.raises(ValueError, match="config must be"):
        smarod.SimPlant(42)


def test_a_load_bends_the_true_robot_and_the_tracker_sees_the_tip():
    free, loaded = smarod.SimPlant(seed=5), smarod.SimPlant(seed=5)
    loaded.set_load_g(50.0)
    assert loaded.state()["load_g"] == pytest.approx(50.0)
    run(free, [0.5, 0.0, 0.0], 6.0)
    m = run(loaded, [0.5, 0.0, 0.0], 6.0)
    assert loaded.state()["tip_mm"][0] != free.state()["tip_mm"][0]
    if m.tracked_tip_mm is not None:
        np.testing.assert_allclose(m.tracked_tip_mm, loaded.state()["tip_mm"], atol=2.0)


def test_a_python_controller_can_close_the_tension_loop():
    """A plain PI loop on spring 1 written in Python holds 1.5 N within 0.2 N."""
    plant = smarod.SimPlant(seed=2)
    integral, errors = 0.0, []
    for k in range(int(40.0 / 0.02)):
        t = plant.read().tensions_n[0]
        e = 1.5 - t
        integral = min(max(integral + e * 0.02, -5.0), 5.0)
        duty = min(max(0.3 * e + 0.1 * integral, 0.0), 1.0)
        plant.step([duty, 0.0, 0.0])
        if k * 0.02 > 30.0:
            errors.append(abs(e))
    assert max(errors) < 0.2, max(errors)


def test_horizontal_plant_without_tension_lies_on_the_papers_table_3_tips():
    # The paper's Table 3 "Real" tips, mm; within 1.0 mm for 0-20 g, 2.5 mm for 30 g.
    for load_g, real, bound in [(0, (-12, 0, 119), 1.0), (10, (-42, 0, 111), 1.0),
                                (20, (-62, 0, 100), 1.0), (30, (-74, 0, 91), 2.5)]:
        plant = smarod.SimPlant(config={"robot": {"gravity": [-1, 0, 0], "tendons_slack": True}})
        plant.set_load_g(load_g)
        run(plant, [0.0, 0.0, 0.0], 0.1)
        tip = plant.state()["tip_mm"]
        assert np.linalg.norm(tip - np.array(real)) <= bound, (load_g, tip)
