import textwrap

import numpy as np
import pytest

from sim.scenario import ScenarioError, builtin_scenario, load_scenario

GOOD = """
[scenario]
name = "head-on"
duration_s = 90.0
seed = 7
origin = { lat = 30.2849, lon = -97.7341, alt_m = 250.0 }

[ownship]
position_ned_m = [0.0, 0.0, -120.0]
velocity_ned_mps = [25.0, 0.0, 0.0]

[[intruder]]
id = "vtol-1"
position_ned_m = [2000.0, 80.0, -130.0]
velocity_ned_mps = [-35.0, 0.0, 0.0]
acceleration_ned_mps2 = [0.0, 0.0, 0.0]
rcs_m2 = 10.0
span_m = 10.7
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_contract_example_loads(tmp_path):
    sc = load_scenario(write(tmp_path, GOOD))
    assert sc.name == "head-on" and sc.duration_s == 90.0 and sc.seed == 7
    assert sc.origin.alt_m == 250.0
    v = sc.intruder("vtol-1")
    assert v.rcs_m2 == 10.0 and v.span_m == 10.7
    np.testing.assert_allclose(v.position(2.0), [2000 - 70, 80, -130])


def test_truth_kinematics_constant_acceleration(tmp_path):
    text = GOOD.replace("acceleration_ned_mps2 = [0.0, 0.0, 0.0]",
                        "acceleration_ned_mps2 = [1.0, -2.0, 0.5]")
    v = load_scenario(write(tmp_path, text)).intruder("vtol-1")
    t = np.array([0.0, 1.0, 3.0])
    p = v.position(t)
    expect = (np.array([2000, 80, -130]) + np.outer(t, [-35, 0, 0])
              + 0.5 * np.outer(t**2, [1, -2, 0.5]))
    np.testing.assert_allclose(p, expect)
    np.testing.assert_allclose(v.velocity(3.0), [-32, -6, 1.5])
    # velocity is the derivative of position (central difference)
    h = 1e-4
    np.testing.assert_allclose((v.position(2 + h) - v.position(2 - h)) / (2 * h),
                               v.velocity(2.0), atol=1e-6)


def test_ownship_attitude_heading(tmp_path):
    sc = load_scenario(write(tmp_path, GOOD))
    R = sc.ownship.attitude(0.0)
    np.testing.assert_allclose(R @ [1, 0, 0], [1, 0, 0], atol=1e-12)  # flying north
    east = GOOD.replace("velocity_ned_mps = [25.0, 0.0, 0.0]",
                        "velocity_ned_mps = [0.0, 25.0, 0.0]")
    R = load_scenario(write(tmp_path, east)).ownship.attitude(0.0)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    hover = GOOD.replace("velocity_ned_mps = [25.0, 0.0, 0.0]",
                         "velocity_ned_mps = [0.0, 0.0, -1.0]")
    assert float(load_scenario(write(tmp_path, hover)).ownship.heading(0.0)) == 0.0
    fixed = GOOD.replace("velocity_ned_mps = [25.0, 0.0, 0.0]",
                         "velocity_ned_mps = [25.0, 0.0, 0.0]\nheading_deg = 90.0")
    assert float(load_scenario(write(tmp_path, fixed)).ownship.heading(5.0)) == pytest.approx(
        np.pi / 2)


@pytest.mark.parametrize("old,new,match", [
    ("duration_s = 90.0", "duration_ms = 90000.0",
     r"\[scenario\]: key 'duration_ms' has the wrong unit; expected 'duration_s'"),
    ("span_m = 10.7", "span_ft = 35.0", r"key 'span_ft' has the wrong unit; expected 'span_m'"),
    ("alt_m = 250.0", "alt_ft = 820.0", r"origin: key 'alt_ft' has the wrong unit"),
    ("rcs_m2 = 10.0", "rcs_m2 = 10.0\ncolour = 'red'", r"unknown key 'colour'"),
    ("duration_s = 90.0", "duration_s = -1.0", r"\[scenario\]\.duration_s must be positive"),
    ("duration_s = 90.0", "duration_s = '90 s'", r"duration_s must be a number"),
    ("position_ned_m = [2000.0, 80.0, -130.0]", "position_ned_m = [2000.0, 80.0]",
     r"\[\[intruder\]\] #1\.position_ned_m must be a list of 3 numbers"),
    ('id = "vtol-1"\n', "", r"#1: missing required key 'id'"),
    ("seed = 7", "seed = 7.5", r"seed must be an integer"),
    ("lat = 30.2849", "lat = 95.0", r"origin: origin lat_deg must be in"),
    ("[ownship]", "[ownshp]", r"unknown table '\[ownshp\]'"),
])
def test_errors_name_file_and_key(tmp_path, old, new, match):
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ScenarioError, match=match) as err:
        load_scenario(path)
    assert str(path) in str(err.value)
    assert isinstance(err.value, ValueError)


def test_duplicate_ids_bad_toml_missing_file(tmp_path):
    dup = GOOD + GOOD[GOOD.index("[[intruder]]"):]
    with pytest.raises(ScenarioError, match="duplicate id 'vtol-1'"):
        load_scenario(write(tmp_path, dup))
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(write(tmp_path, "[scenario\nname=1"))
    with pytest.raises(ScenarioError, match="cannot read scenario file"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match=r"\[radar\]\.profile 'x77' is not a preset"):
        load_scenario(write(tmp_path, GOOD + '\n[radar]\nprofile = "x77"\n'))


def test_builtin_demo_has_a_conflict():
    sc = builtin_scenario("demo")
    assert len(sc.intruders) >= 3
    t = np.linspace(0, sc.duration_s, 6001)
    own = sc.ownship.position(t)
    miss = min(np.min(np.linalg.norm(i.position(t) - own, axis=-1)) for i in sc.intruders)
    assert miss < 150.0  # one of them is a conflict
