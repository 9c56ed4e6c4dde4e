"""wmrsim.kinematics.robot: wheel tables and robot files — parameters and symbols, steering
groups, and bad tables rejected naming the key."""

from __future__ import annotations

import math

import pytest

from wmrsim import kinematics as K
from wmrsim.errors import InputError
from wmrsim.kinematics.robot import load_robot, robot_from_dict
from wmrsim.kinematics.wheels import FixedWheel, SwedishWheel


def _w(name, kind, alpha, beta, l, r=0.05, **kw):
    return {"name": name, "type": kind, "alpha": alpha, "beta": beta, "l": l, "r": r, **kw}


def test_a_robot_file_reads_parameters_symbols_and_groups(tmp_path):
    a, l = math.atan2(0.25, 0.5), math.hypot(0.5, 0.25)     # front wheels at (0.5, ±0.25)
    f = tmp_path / "car.toml"
    f.write_text(f"""
name = "car"
[parameters]
L = 0.5
t = 0.25
[[wheels]]
name = "RL"
type = "fixed"
alpha = "pi/2"
beta = 0
l = "t"
r = 0.1
[[wheels]]
name = "FL"
type = "steered"
alpha = {a!r}
beta = {math.pi / 2 - a!r}
l = {l!r}
r = 0.1
[[wheels]]
name = "FR"
type = "steered"
alpha = {-a!r}
beta = {math.pi / 2 + a!r}
l = {l!r}
r = 0.1
[[steering]]
name = "front"
type = "ackermann"
wheels = ["FL", "FR"]
wheelbase = "L"
""", encoding="utf-8")
    robot = load_robot(f)
    assert robot.name == "car" and [w.name for w in robot.wheels] == ["RL", "FL", "FR"]
    assert robot.parameters == {"L": 0.5, "t": 0.25}
    assert robot.table()["l"][0] == 0.25                    # the symbol t, by its value
    assert [g.name for g in robot.groups] == ["front"] and robot.steering_names == ("front",)
    assert robot.value(robot.groups[0].wheelbase) == 0.5
    assert robot.positions()[1] == pytest.approx((0.5, 0.25))
    assert robot.positions()[2] == pytest.approx((0.5, -0.25))


def test_missing_robot_file_names_it(tmp_path):
    with pytest.raises(InputError, match="file not found") as e:
        load_robot(tmp_path / "nope.toml")
    assert "nope.toml" in str(e.value)


# -- bad layouts ---------------------------------------------------------------------------
def test_driven_swedish_at_right_angle_is_rejected():
    wheel = _w("s", "swedish", 0, 0, 0.2, gamma="pi/2")
    with pytest.raises(InputError, match=r"wheels\[0\]\.gamma: .*cannot drive"):
        robot_from_dict({"wheels": [wheel]})
    with pytest.raises(InputError, match=r"wheels\[0\]\.gamma: .*cannot drive"):
        robot_from_dict({"parameters": {"g": math.pi / 2}, "wheels": [{**wheel, "gamma": "g"}]})
    with pytest.raises(InputError, match=r"wheel 's'.*cannot drive"):
        SwedishWheel(alpha=0, beta=0, l=0.2, r=0.05, name="s", gamma="-pi/2")
    # declared passive, it is a valid (free-rolling) wheel
    robot_from_dict({"wheels": [{**wheel, "driven": False}]})


@pytest.mark.parametrize("r", [0, -0.05, "-pi/100"])
def test_nonpositive_radius_is_rejected(r):
    with pytest.raises(InputError, match=r"wheels\[1\]\.r: .*> 0"):
        robot_from_dict({"wheels": [_w("a", "fixed", 0, 0, 0.2), _w("b", "fixed", 1, 0, 0.2, r=r)]})
    with pytest.raises(InputError, match=r"wheel 'b'.*radius"):
        FixedWheel(alpha=1, beta=0, l=0.2, r=r, name="b")


def test_nonpositive_radius_from_a_parameter_is_rejected():
    with pytest.raises(InputError, match=r"wheels\[0\]\.r: .*must be > 0"):
        robot_from_dict({"parameters": {"rr": -0.1}, "wheels": [_w("a", "fixed", 0, 0, 0.2,
                                                                     r="rr")]})


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"wheels": [_w("a", "swedsh", 0, 0, 0.2)]},
         r"wheels\[0\]\.type: .*'swedsh'.*did you mean 'swedish'"),
        ({"wheels": [_w("a", "fixd", 0, 0, 0.2)]}, r"did you mean 'fixed'"),
        ({"wheels": [{**_w("a", "swedish", 0, 0, 0.2), "gama": 0.1}]},
         r"wheels\[0\]: unknown key 'gama' \(did you mean 'gamma'\?\)"),
        ({"wheel": []}, r"unknown key 'wheel' \(did you mean 'wheels'\?\)"),
        ({"wheels": [_w("a", "fixed", "2*alpha", 0, 0.2)]},
         r"wheel 'a': alpha: '2\*alpha' uses alpha, which has no value; give it under"),
        ({"wheels": [_w("a", "fixed", "pi/0", 0, 0.2)]}, r"wheels\[0\]\.alpha: .*no finite"),
        ({"wheels": [{**_w("a", "fixed", 0, 0, 0.2), "gamma": 0.1}]},
         r"wheels\[0\]\.gamma: gamma is only for swedish"),
        ({"wheels": [_w("a", "steered", 0, 0, 0.2)],
          "steering": [{"name": "s", "type": "ackerman", "wheels": ["a"], "wheelbase": 1}]},
         r"steering\[0\]\.type: .*did you mean 'ackermann'"),
        ({"wheels": [_w("a", "steered", 0, 0, 0.2)],
          "steering": [{"name": "s", "type": "linked", "wheels": ["aa"]}]},
         r"'aa', which is not a steered wheel.*did you mean 'a'"),
    ],
)
def test_bad_tables_raise_input_error(data, match):
    with pytest.raises(InputError, match=match):
        robot = robot_from_dict(data)
        K.constraint_matrices(robot)  # symbols without values fail here, naming the key


# -- checks after parameter substitution -------------------------------------------------------
@pytest.mark.parametrize(("wheel", "match"), [
    ({"l": "1/(R-0.2)"}, r"robot\.toml: wheels\[0\]\.l: '1/\(R-0\.2\)' with R = 0\.2 has no "
                         "finite value"),
    ({"l": "R*1e-300"}, r"robot\.toml: wheels\[0\]\.l: .*magnitude out of range"),
    ({"alpha": "(-R)**0.5"}, r"robot\.toml: wheels\[0\]\.alpha: .*not a real number"),
    ({"r": "R - 0.2"}, r"robot\.toml: wheels\[0\]\.r: R - 0\.2 with R = 0\.2 = 0; a wheel radius "
                       "must be > 0"),
    ({"r": "-r"}, r"wheels\[0\]\.r: -r with r = 0\.05 = -0\.05; a wheel radius must be > 0"),
])
def test_values_are_checked_after_substitution(tmp_path, wheel, match):
    f = tmp_path / "robot.toml"
    w = {"name": "a", "type": "swedish", "alpha": 0, "l": 0.2, "r": 0.05, **wheel}
    f.write_text("[parameters]\nR = 0.2\nr = 0.05\n[[wheels]]\n" + "\n".join(
        f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in w.items()))
    with pytest.raises(InputError, match=match):
        load_robot(f)


def test_castor_offset_and_wheelbase_written_as_expressions_are_checked():
    base = [_w("RL", "fixed", "pi/2", 0, 0.3), _w("RR", "fixed", "-pi/2", 0, 0.3)]
    with pytest.raises(InputError, match=r"wheels\[2\]\.d: -r with r = 0\.05 = -0\.05; a castor "
                                         "offset d must be > 0"):
        robot_from_dict({"parameters": {"r": 0.05}, "wheels": base + [
            _w("c", "castor", "pi", 0, 0.3, d="-r")]})
    # a symbol without a value: rejected when it is ≤ 0 for every positive value
    with pytest.raises(InputError, match=r"wheels\[2\]\.d: -r is ≤ 0 .*castor offset"):
        robot_from_dict({"wheels": base + [_w("c", "castor", "pi", 0, 0.3, d="-r")]})
    with pytest.raises(InputError, match=r"steering\[0\]\.wheelbase: L - 1 with L = 1 = 0; an "
                                         "Ackermann wheelbase must be > 0"):
        robot_from_dict({"parameters": {"L": 1}, "wheels": base + [
            _w("FL", "steered", 0.4, 1.1, 0.5), _w("FR", "steered", -0.4, 1.1, 0.5)],
            "steering": [{"type": "ackermann", "wheels": ["FL", "FR"],
                          "wheelbase": "L - 1"}]})


@pytest.mark.parametrize("change, key", [
    ({"type": {}}, "wheels[0].type"),
    ({"type": [1]}, "wheels[0].type"),
    ({"name": ""}, "wheels[0].name"),
    ({"name": " "}, "wheels[0].name"),
    ({"name": {}}, "wheels[0].name"),
    ({"steering": 1}, "steering"),
    ({"steering": [{"name": "g", "wheels": [{"a": 1}]}]}, "steering[0].wheels"),
    ({"steering": [{"name": "g", "type": {}, "wheels": ["a"]}]}, "steering[0].type"),
])
def test_a_table_or_number_where_a_name_is_expected_is_an_input_error(change, key):
    wheel = {"name": "a", "type": "fixed", "alpha": 0, "beta": 0, "l": 1, "r": 1}
    data = {"name": "x", "wheels": [wheel]}
    if set(change) <= set(wheel):
        data["wheels"] = [{**wheel, **change}]
    else:
        data.update(change)
    with pytest.raises(InputError) as e:
        robot_from_dict(data, "mine.toml")
    assert str(e.value).startswith(f"mine.toml: {key}")
