"""wmrsim.registry.readers: a scenario's robot, [params] and [options] → the model, its
parameters and its look; every error names the key."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from wmrsim.errors import DeprecatedKeyWarning, InputError
from wmrsim.models.skid_steer import SkidSteer, SkidSteerSlip
from wmrsim.models.trailers import Trailers
from wmrsim.models.unicycle import Unicycle
from wmrsim.registry import MODELS
from wmrsim.registry.readers import ModelSetup, read_generic, read_skid_steer
from wmrsim.scenario.load import scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
GUIDE = ROOT / "scenarios" / "guide1"


# -- every registered model is read by its reader ----------------------------------------------
def test_every_model_reads_its_defaults(tricycle):
    for name, entry in MODELS.items():
        robot = tricycle if entry.needs_robot else None
        setup = entry.read(entry.model, robot, {}, {}, "robot")
        assert isinstance(setup, ModelSetup) and setup.model.name == name
        assert type(setup.params) is type(setup.model.default_params())


# -- the generic reader (any model without its own) --------------------------------------------
def test_generic_reader_takes_no_params_or_robot_for_the_unicycle(tricycle):
    setup = read_generic(Unicycle, None, {}, {})
    assert setup.model == Unicycle() and setup.look is None
    with pytest.raises(InputError) as e:
        read_generic(Unicycle, None, {"d": 1.0}, {})
    assert e.value.where == "params.d" and "takes no params" in str(e.value)
    with pytest.raises(InputError) as e:
        read_generic(Unicycle, None, {}, {"fast": True})
    assert e.value.where == "options.fast" and "takes no options" in str(e.value)
    with pytest.raises(InputError) as e:
        read_generic(Unicycle, tricycle, {}, {}, "robot")
    assert e.value.where == "robot" and "no robot" in str(e.value)


def test_generic_reader_sets_fields_of_a_users_model():
    """A model with options and parameters of its own needs no reader: its dataclass fields
    are the options, its parameter pytree's fields the parameters (numbers or lists)."""
    setup = read_generic(Trailers, None, {"L": [1.0, 0.5, 0.7], "Lh": [0.1, 0.0, -0.1],
                                          "x_icr": "0.1/2"}, {"n": 3, "jackknife": False})
    assert setup.model == Trailers(3, jackknife=False)
    np.testing.assert_array_equal(setup.params.L, [1.0, 0.5, 0.7])
    assert float(setup.params.x_icr) == pytest.approx(0.05)
    for params, options, where, words in (
            ({}, {"n": "3"}, "options.n", "whole number"),
            ({}, {"jackknife": 1}, "options.jackknife", "true or false"),
            ({}, {"jackknife_limt": 1.0}, "options.jackknife_limt", "did you mean"),
            ({"Lhh": [0.1, 0.1]}, {}, "params.Lhh", "did you mean 'Lh'"),
            ({"L": [1.0, -1.0]}, {}, "params.L", "> 0")):
        with pytest.raises(InputError) as e:
            read_generic(Trailers, None, params, options)
        assert e.value.where == where and words in str(e.value), str(e.value)


# -- renamed keys ------------------------------------------------------------------------------
def test_old_trailer_key_x_ICR_is_read_with_a_deprecation_message():
    d = {"model": "trailers", "params": {"L": [0.66], "Lh": [0.2], "x_ICR": 0.1},
         "inputs": {"omega_0": 0.1, "v_0": 0.5}, "simulation": {"t_end": 1}}
    with pytest.warns(DeprecatedKeyWarning, match="params.x_ICR is deprecated: write "
                      "params.x_icr"):
        s = scenario_from_dict(d)
    assert float(s.params.x_icr) == 0.1
    d["params"] = {"L": [0.66], "Lh": [0.2], "x_icr": 0.1}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scenario_from_dict(d)


# -- the skid-steer models ---------------------------------------------------------------------
@pytest.mark.parametrize(("params", "options", "where", "fragment"), [
    ({"m": 0}, {}, "params.m", "mass must be > 0"),
    ({"I": -2}, {}, "params.I", "inertia must be > 0"),
    ({"r": 0}, {}, "params.r", "radius must be > 0"),
    ({"c": -0.1}, {}, "params.c", "half track must be > 0"),
    ({"a": -0.1}, {}, "params.a", "≥ 0"),
    ({"friction": {"Fs": 0.1}}, {}, "params.friction.Fs", "Coulomb level Fc"),
    ({"friction": {"sigma0": -1}}, {}, "params.friction.sigma0", "> 0"),
    ({"friction": {"sigma1": -1}}, {}, "params.friction.sigma1", "≥ 0"),
    ({"friction": {"sigma2": -1}}, {}, "params.friction.sigma2", "≥ 0"),
    ({"xicr": 3}, {}, "params.xicr", "did you mean 'x_icr'"),
    ({"lateral": {"Fc": 3}}, {}, "params.lateral", "options.lateral"),
    ({}, {"friction": "lugree"}, "options.friction", "did you mean 'lugre'"),
    ({}, {"friction": "tire_lugre"}, "options.friction", "skid_steer_slip"),
    ({}, {"lateral": "tire_lugre"}, "options.lateral", "wheel spin"),
    ({}, {"work": "yes"}, "options.work", "true or false"),
    ({}, {"solver": "x"}, "options.solver", "unknown option"),
    ({"lateral": {"Fc": -1}}, {"lateral": "coulomb"}, "params.lateral.Fc", "≥ 0"),
])
def test_skid_steer_bad_input_names_the_key(params, options, where, fragment):
    with pytest.raises(InputError) as e:
        read_skid_steer(SkidSteer, None, params, options)
    assert e.value.where == where, str(e.value)
    assert fragment in str(e.value)


def test_skid_steer_slip_bad_input_and_no_robot():
    with pytest.raises(InputError) as e:
        read_skid_steer(SkidSteerSlip, None, {"J_w": 0}, {})
    assert e.value.where == "params.J_w"
    with pytest.raises(InputError) as e:
        read_skid_steer(SkidSteerSlip, None, {"b_w": -1}, {})
    assert e.value.where == "params.b_w"
    with pytest.raises(InputError, match="robot table"):
        read_skid_steer(SkidSteer, object(), {}, {})


# -- the trailers model ------------------------------------------------------------------------
def scn(**over):
    d = {"model": "trailers", "params": {"L": [0.66, 0.66], "Lh": [0.2, 0.2]},
         "inputs": {"omega_0": 0.1, "v_0": 0.5}, "simulation": {"t_end": 1}}
    for k, v in over.items():
        d[k] = {**d.get(k, {}), **v} if isinstance(v, dict) else v
    return d


@pytest.mark.parametrize(("over", "where", "words"), [
    ({"params": {"L": [0.66, 0.0]}}, "params.L", "> 0"),
    ({"params": {"L": [0.66, -1]}}, "params.L", "trailer 2"),
    ({"params": {"L": [0.66, math.nan]}}, "params.L[1]", "finite"),
    ({"params": {"Lh": [0.2, math.inf]}}, "params.Lh[1]", "finite"),
    ({"params": {"x_icr": math.nan}}, "params.x_icr", "finite"),
    ({"params": {"x_icr": 0.1, "x_ICR": 0.1}}, "params.x_ICR", "x_icr only"),
    ({"params": {"Lh": [0.2, 0.2, 0.2]}}, "params.Lh", "N = 2"),
    ({"params": {"Lh": [0.2, "a"]}}, "params.Lh[1]", "expected"),
    ({"params": {"L": 0.66, "Lh": 0.2}}, "params", "options.N"),
    ({"params": {"Ll": [1.0]}}, "params", "did you mean 'L'"),
    ({"options": {"N": 3}}, "params.L", "N = 3"),
    ({"options": {"N": -1}}, "options.N", "from 0 to 1000"),
    ({"options": {"N": 1001}}, "options.N", "from 0 to 1000"),
    ({"params": {"L": [0.66] * 1001}}, "params.L", "1001 values; at most 1000 trailers"),
    ({"options": {"jackknife_limit": "pi"}}, "options.jackknife_limit", "(0, π)"),
    ({"options": {"jackknife": "yes"}}, "options.jackknife", "true or false"),
    ({"options": {"trailer_size": [1.0, -1.0]}}, "options.trailer_size[1]", "> 0"),
    ({"options": {"jacknife": True}}, "options", "did you mean 'jackknife'"),
    ({"robot": "../robots/tricycle.toml"}, "robot = '../robots/tricycle.toml'", "no robot"),
])
def test_trailers_bad_values_name_the_key(over, where, words):
    with pytest.raises(InputError) as e:
        scenario_from_dict(scn(**over), base=GUIDE)
    assert e.value.where == where, str(e.value)
    assert words in str(e.value)


def test_trailers_scalar_lengths_with_n_and_sizes():
    s = scenario_from_dict(scn(params={"L": 1.0, "Lh": 0.3}, options={
        "N": 4, "trailer_size": [1.0, 0.5], "tractor_size": [0.6, 0.4]}))
    assert s.model.n == 4 and s.model.state_names[0] == "x_4"
    np.testing.assert_array_equal(s.params.L, [1.0] * 4)
    assert s.look.tractor == (0.6, 0.4) and s.look.trailer(4) == (1.0, 0.5)


def test_a_sweep_of_the_old_trailer_key_is_read_as_the_new_one(tmp_path):
    from wmrsim.scenario.sweep import load_sweep

    f = tmp_path / "s.toml"
    f.write_text('model = "trailers"\n[params]\nL = [0.66]\nLh = [0.2]\n'
                 '[inputs]\nomega_0 = 0.1\nv_0 = 0.5\n[simulation]\nt_end = 1\n'
                 '[sweep]\nsamples = 4\n[sweep.params]\nx_ICR = { dist = "normal", std = 0.01 }\n',
                 encoding="utf-8")
    with pytest.warns(DeprecatedKeyWarning, match="sweep.params.x_ICR is deprecated"):
        _, spec = load_sweep(f)
    assert [p for p, _ in spec.params] == [("x_icr",)]
