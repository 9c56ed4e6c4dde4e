"""Parameters named the way the robot was written, their units, and a fitted robot that runs.

Oracles: the logs are made here by the closed-form motion of a differential drive (constant
wheel speeds over each sample interval: the axle midpoint moves on an arc), not by wmrsim; a
robot symbol's map is checked against the robot loader's own exact evaluation of the
expressions and against the closed-form derivative; ``fitted.toml`` is loaded, validated and
simulated by wmrsim's ordinary scenario path and compared with the fitted pytree.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from wmrsim.errors import InputError

ROBOTS = Path(__file__).resolve().parents[2] / "scenarios" / "robots"
SIG = 0.005
TRUE = {"r_L": 0.0810, "r_R": 0.0790, "b": 0.262, "a": 0.15}


# -- a differential-drive log, by the closed form -------------------------------------------
def _commands(n):
    """Wheel speeds (rad/s) per interval: straight, left turn, straight, right turn, spin."""
    k = np.arange(n)
    phl = np.where(k % 40 < 10, 5.0, np.where(k % 40 < 20, 2.0, np.where(k % 40 < 30, 5.0, 6.0)))
    phr = np.where(k % 40 < 10, 5.0, np.where(k % 40 < 20, 6.0, np.where(k % 40 < 30, 4.5, 2.5)))
    return phl, phr


def make_log(path: Path, *, names=("L", "R"), a=0.0, n=121, dt=0.1, seed=0, units=True,
             ms=False, deg=False, noise=True):
    """A pose log of the reference point P, ``a`` ahead of the axle, with wheel speeds held
    between samples (zero-order hold); noise σ = 0.005 on x, y, θ. Returns (t, X) noise-free."""
    rl, rr, b = TRUE["r_L"], TRUE["r_R"], TRUE["b"]
    t = np.arange(n) * dt
    phl, phr = _commands(n)
    X = np.zeros((n, 3))                       # axle midpoint x, y and heading
    for i in range(n - 1):
        v = 0.5 * (rr * phr[i] + rl * phl[i])
        w = (rr * phr[i] - rl * phl[i]) / (2 * b)
        x, y, th = X[i]
        if abs(w) < 1e-12:
            X[i + 1] = (x + v * dt * math.cos(th), y + v * dt * math.sin(th), th)
        else:
            th1 = th + w * dt
            X[i + 1] = (x + v / w * (math.sin(th1) - math.sin(th)),
                        y - v / w * (math.cos(th1) - math.cos(th)), th1)
    P = np.column_stack([X[:, 0] + a * np.cos(X[:, 2]), X[:, 1] + a * np.sin(X[:, 2]),
                         X[:, 2]])
    meas = P + (np.random.default_rng(seed).normal(0, SIG, P.shape) if noise else 0)
    tt = t * 1000 if ms else t
    head = meas[:, 2] * 180 / math.pi if deg else meas[:, 2]
    u = (lambda s: f" [{s}]") if units else (lambda s: "")
    lines = [f"t{u('ms' if ms else 's')}, phi_dot_{names[0]}{u('rad/s')}, "
             f"phi_dot_{names[1]}{u('rad/s')}, x{u('m')}, y{u('m')}, "
             f"theta{u('deg' if deg else 'rad')}"]
    lines += [f"{float(tt[i])!r}, {float(phl[i])!r}, {float(phr[i])!r}, "
              f"{float(meas[i, 0])!r}, {float(meas[i, 1])!r}, {float(head[i])!r}"
              for i in range(n)]
    path.write_text("\n".join(lines) + "\n")
    return t, P


POLAR = """
[[robot.wheels]]
name = "L"
type = "fixed"
alpha = "pi/2"
beta = 0
l = 0.25
r = 0.08

[[robot.wheels]]
name = "R"
type = "fixed"
alpha = "-pi/2"
beta = "pi"
l = 0.25
r = 0.08
"""

CARTESIAN = """
[[robot.wheels]]
name = "L"
type = "fixed"
x = 0
y = 0.25
heading = 0
r = 0.08

[[robot.wheels]]
name = "R"
type = "fixed"
x = 0
y = -0.25
heading = 0
r = 0.08
"""

SYMBOLIC = """
[robot.parameters]
b = 0.25
r0 = 0.08

[[robot.wheels]]
name = "L"
type = "fixed"
x = 0
y = "b"
heading = 0
r = "r0"

[[robot.wheels]]
name = "R"
type = "fixed"
x = 0
y = "-b"
heading = 0
r = "r0"
"""


CASTOR = """
[[robot.wheels]]
name = "C"
type = "castor"
x = "-b"
y = 0
heading = 0
r = 0.03
d = 0.03
"""


def scenario(tmp_path: Path, robot: str, log: str = "run.csv", params=None, name="dd",
             inputs=("L", "R"), extra="") -> Path:
    f = tmp_path / f"{name}.toml"
    robot_key = f'robot = "{robot}"\n' if not robot.lstrip().startswith("[") else ""
    body = robot if not robot_key else ""
    par = f"params = {params!r}\n".replace("'", '"') if params else ""
    f.write_text(f'name = "{name}"\nmodel = "wheeled"\n{robot_key}{extra}\n[simulation]\n'
                 f't_end = 12.0\ndt_out = 0.1\n\n[inputs]\n'
                 + "".join(f'phi_dot_{w} = {{ log = "{log}" }}\n' for w in inputs)
                 + f'\n[fit]\ndata = ["{log}"]\n{par}\n[fit.sigma]\nx = {SIG}\ny = {SIG}\n'
                 f'theta = {SIG}\n'
                 + (f"\n{body}" if body else ""))
    return f


# -- names -----------------------------------------------------------------------------------
def test_split_names_at_commas_outside_brackets():
    from wmrsim.scenario.fit_names import split_names

    assert split_names("r[0],r[1],l[0,1]", "w") == ["r[0]", "r[1]", "l[0,1]"]
    assert split_names(" m , friction.sigma2,", "w") == ["m", "friction.sigma2"]
    assert split_names('r["a, b"],l[L, R]', "w") == ['r["a, b"]', "l[L, R]"]
    for bad in ("r[0,l[1]", "r]0[", 'r["x]'):
        with pytest.raises(InputError):
            split_names(bad, "--params")


def test_params_string_and_fit_table_string(tmp_path):
    from wmrsim.fit.run import prepare_fit

    make_log(tmp_path / "run.csv")
    f = scenario(tmp_path, POLAR, params="r[0],r[1],l[0,1]")
    _, spec, free, _, _ = prepare_fit(f)
    assert spec.params == ("r[0]", "r[1]", "l[0,1]")
    assert [(fp.path, fp.index, fp.unit) for fp in free] == [
        (("r",), (0,), "m"), (("r",), (1,), "m"), (("l",), (0, 1), "m")]
    _, _, free, _, _ = prepare_fit(f, params="r[L], r[R], l[L,R], beta[R]")
    assert [(fp.path, fp.index, fp.unit) for fp in free] == [
        (("r",), (0,), "m"), (("r",), (1,), "m"), (("l",), (0, 1), "m"), (("beta",), (1,),
                                                                           "rad")]
    assert free[3].start == pytest.approx(math.pi)


def test_cli_params_bracket_syntax(tmp_path, capsys):
    """``--params "r[Q],l[0,1]"``: split outside brackets, so the message names 'r[Q]' (the
    check runs before anything is compiled)."""
    from wmrsim.cli import main

    make_log(tmp_path / "run.csv")
    f = scenario(tmp_path, POLAR)
    assert main(["fit", str(f), "--params", "r[Q],l[0,1]", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "'r[Q]'" in err and "no wheel named 'Q'" in err and "'l[0'" not in err, err


@pytest.mark.parametrize("params, what", [
    ("r[Q]", "no wheel named 'Q'"),
    ("r[2]", "index 2 is out of range"),
    ("r[L],r[0]", "both set r of wheel 'L'"),
    ("r[L,L]", "names a wheel twice"),
    ("r", "is a column of the wheel table"),
    ("gamma[L]", "Swedish"),
    ("q", "unknown parameter 'q'"),
    ("r[0,,1]", "expected wheel indices or names"),
])
def test_bad_names_name_the_problem(tmp_path, params, what):
    from wmrsim.fit.run import prepare_fit

    make_log(tmp_path / "run.csv")
    f = scenario(tmp_path, POLAR)
    with pytest.raises(InputError) as e:
        prepare_fit(f, params=params)
    assert what in str(e.value), str(e.value)


def test_symbol_names_units_and_clashes(tmp_path):
    from wmrsim.fit.run import prepare_fit

    make_log(tmp_path / "run.csv")
    f = scenario(tmp_path, SYMBOLIC)
    _, _, free, _, _ = prepare_fit(f, params="b,r0")
    assert [(fp.name, fp.path, fp.index, fp.unit, fp.start) for fp in free] == [
        ("b", ("b",), None, "m", 0.25), ("r0", ("r0",), None, "m", 0.08)]
    assert free[0].link is free[1].link or free[0].link == free[1].link
    assert free[0].link.symbols == ("b", "r0")
    with pytest.raises(InputError, match="both set r of wheel 'L'"):
        prepare_fit(f, params="r0,r[L]")
    # a symbol also used in a castor offset, and one in a nonlinear angle
    f2 = scenario(tmp_path, SYMBOLIC.replace('r = "r0"\n', 'r = "r0"\n', 1) + """
[[robot.wheels]]
name = "C"
type = "castor"
x = "-b"
y = 0
heading = 0
r = 0.03
d = "b/10"
""", name="dd2")
    with pytest.raises(InputError, match="castor offset d of wheel 'C'"):
        prepare_fit(f2, params="b")
    from wmrsim.scenario.fit_names import symbol_unit

    raw = {"wheels": [{"x": "c*c", "heading": "k"}, {"alpha": "2*k + pi"}]}
    assert symbol_unit(raw, "c") == "as written" and symbol_unit(raw, "k") == "rad"


def test_numeric_wheel_names_are_not_guessed(tmp_path):
    from wmrsim.fit.run import prepare_fit

    make_log(tmp_path / "run.csv", names=("1", "2"))
    rob = POLAR.replace('name = "L"', 'name = "1"').replace('name = "R"', 'name = "2"')
    f = scenario(tmp_path, rob, inputs=("1", "2"))
    with pytest.raises(InputError, match="ambiguous"):
        prepare_fit(f, params="r[1]")
    _, _, free, _, _ = prepare_fit(f, params='r["2"], r[\'1\']')
    assert [fp.index for fp in free] == [(1,), (0,)]


def test_symbol_map_equals_the_loader_and_differentiates(tmp_path):
    """set_values through a SymbolMap = the robot loader's exact evaluation at the new symbol
    values (an independent path: rational arithmetic in wmrsim.expr), and its derivative is
    the closed form d l / d b = b / hypot(a, b) for a wheel at (−a, ±b)."""
    import jax
    import jax.numpy as jnp

    from wmrsim._float64 import float64
    from wmrsim.fit.run import prepare_fit
    from wmrsim.scenario.fit_params import set_values

    make_log(tmp_path / "run.csv", names=("left", "right"))
    f = scenario(tmp_path, str(ROBOTS / "agv_diffdrive.toml"), inputs=("left", "right"))
    scn, _, free, _, _ = prepare_fit(f, params="b, r_L")
    with float64():
        p = set_values(scn.params, free, jnp.array([0.3, 0.07]))
        want = scn.robot.with_parameters(b=0.3, r_L=0.07).table()
        for c in ("alpha", "beta", "l", "r", "gamma"):
            np.testing.assert_allclose(np.asarray(getattr(p, c)), want[c], rtol=1e-13,
                                       atol=1e-15)
        dl = jax.jacfwd(lambda th: set_values(scn.params, free, th).l)(jnp.array([0.3, 0.07]))
    a = 0.15
    np.testing.assert_allclose(np.asarray(dl)[:2, 0], [0.3 / math.hypot(a, 0.3)] * 2,
                               rtol=1e-12)
    assert np.all(np.asarray(dl)[2:] == 0) and np.all(np.asarray(dl)[:, 1] == 0)


def test_held_symbol_becomes_a_constant_of_the_map(tmp_path):
    """A symbol taken out of a fit (held: the refit of the undetermined) keeps setting its
    entries at the held value; a map whose symbol is missing is refused, not guessed."""
    import jax.numpy as jnp

    from wmrsim._float64 import float64
    from wmrsim.fit.run import prepare_fit
    from wmrsim.scenario.fit_params import hold_symbols, set_values

    make_log(tmp_path / "run.csv")
    f = scenario(tmp_path, SYMBOLIC.replace("r0 = 0.08\n", "r0 = 0.08\nc = 0.2\n")
                 + CASTOR.replace('x = "-b"', 'x = "-c"'))
    scn, _, free, _, _ = prepare_fit(f, params="b, c, r0")
    kept = hold_symbols(free, {"c": 0.35})
    assert [fp.name for fp in kept] == ["b", "r0"] and kept[0].link.symbols == ("b", "r0")
    assert ("c", 0.35) in kept[0].link.constants and hash(kept[0]) != hash(free[0])
    with float64():
        a = set_values(scn.params, kept, jnp.array([0.3, 0.07]))
        b = set_values(scn.params, free, jnp.array([0.3, 0.35, 0.07]))
        _same_params(a, b)
        with pytest.raises(ValueError, match="hold_symbols"):
            set_values(scn.params, [free[0], free[2]], jnp.array([0.3, 0.07]))


# -- units of the log ---------------------------------------------------------------------
def test_ms_time_and_degree_heading_without_units_are_warned(tmp_path):
    from wmrsim.fit.run import prepare_fit

    make_log(tmp_path / "run.csv", units=False, ms=True, deg=True, n=1201, dt=0.01)
    f = scenario(tmp_path, POLAR)
    warns: list = []
    _, _, _, _, assumed = prepare_fit(f, params="r[L]", warnings=warns)
    assert any("time column 't' has no unit; taken as 's'" in a for a in assumed), assumed
    assert any("column 'theta'" in a and "'rad'" in a for a in assumed), assumed
    assert any("column 't'" in w and "milliseconds" in w for w in warns), warns
    assert any("column 'theta'" in w and "degrees" in w for w in warns), warns
    assert not any("column 'x'" in w for w in warns), warns
    # with units: nothing assumed, nothing warned; a position in mm without a unit is warned
    make_log(tmp_path / "run.csv")
    warns = []
    assert prepare_fit(f, params="r[L]", warnings=warns)[4] == [] and warns == []
    text = (tmp_path / "run.csv").read_text().splitlines()
    rows = [r.split(", ") for r in text[1:]]
    (tmp_path / "run.csv").write_text(text[0].replace("x [m]", "x") + "\n" + "\n".join(
        ", ".join(r[:3] + [repr(float(r[3]) * 1000)] + r[4:]) for r in rows) + "\n")
    prepare_fit(f, params="r[L]", warnings=warns)
    assert len(warns) == 1 and "column 'x'" in warns[0] and "millimetres" in warns[0], warns


def test_time_unit_from_the_fit_columns(tmp_path):
    from wmrsim.fit.run import prepare_fit

    t, _ = make_log(tmp_path / "run.csv", units=False, ms=True)
    f = scenario(tmp_path, POLAR, extra="")
    f.write_text(f.read_text() + '\n[fit.columns]\nt = { unit = "ms" }\n')
    warns: list = []
    _, _, _, exps, assumed = prepare_fit(f, params="r[L]", warnings=warns)
    np.testing.assert_allclose(exps[0].t, t, rtol=1e-12)
    assert not any("time column" in a for a in assumed) and not any("millis" in w
                                                                     for w in warns)


# -- fitted values written back where the user wrote them -----------------------------------
def _simulate(scn, params, x0, ts):
    from wmrsim.sim.integrate import simulate

    tr = simulate(scn.model, x0, scn.inputs, (ts[0], ts[-1]), params, rtol=1e-11, atol=1e-12,
                  ts=ts)
    assert tr.status == "success"
    return np.column_stack([np.asarray(tr[c]) for c in ("x", "y", "theta")])


def _check_fitted(res, tmp_path, t, P, capsys):
    """fitted.toml validates, its parameters equal the fitted pytree, its simulation equals
    the pytree's to 1e-9 and reproduces the log to its noise."""
    from wmrsim.cli import main
    from wmrsim.scenario.load import load_scenario

    fitted = res.folder / "fitted.toml"
    assert main(["validate", str(fitted)]) == 0, capsys.readouterr()
    capsys.readouterr()
    scn = load_scenario(fitted)
    for c in ("alpha", "beta", "l", "r", "gamma"):
        a, b = np.asarray(getattr(scn.params, c)), np.asarray(getattr(res.params, c))
        d = np.angle(np.exp(1j * (a - b))) if c in ("alpha", "beta", "gamma") else a - b
        assert np.max(np.abs(d)) < 1e-12, (c, a, b)
    x0 = dict(zip(("x", "y", "theta"), res.estimate.nuisance[:3]))
    y_file = _simulate(scn, scn.params, x0, t)
    y_tree = _simulate(res.scenario, res.params, x0, t)
    assert np.max(np.abs(y_file - y_tree)) < 1e-9
    rms = np.sqrt(np.mean((y_file - P) ** 2, axis=0))
    assert np.all(rms < 0.5 * SIG), rms          # the truth, well inside the noise
    y = res.experiments[0].y
    rn = np.sqrt(np.mean((y_file - y) ** 2)) / SIG
    assert 0.85 < rn < 1.15, rn                   # the log, to its noise
    return scn


@pytest.fixture(scope="module")
def two_forms(tmp_path_factory):
    """The same robot and log, fitted as a polar and as a Cartesian inline table (one compiled
    program: same structure, names and shapes)."""
    from wmrsim.fit.run import fit

    out = {}
    for form, rob in (("polar", POLAR), ("cartesian", CARTESIAN)):
        d = tmp_path_factory.mktemp(form)
        t, P = make_log(d / "run.csv")
        f = scenario(d, rob, params=["r[L]", "r[R]", "l[L,R]"], name=form)
        out[form] = (fit(f, out=d / "out"), d, t, P)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("form", ["polar", "cartesian"])
def test_polar_and_cartesian_fitted_toml_validates_runs_reproduces(two_forms, form, capsys):
    import json

    res, d, t, P = two_forms[form]
    assert res.status == "converged", res.report["message"]
    assert res.values["r[L]"] == pytest.approx(TRUE["r_L"], rel=2e-3)
    assert res.values["r[R]"] == pytest.approx(TRUE["r_R"], rel=2e-3)
    assert res.values["l[L,R]"] == pytest.approx(TRUE["b"], rel=5e-3)
    rep = json.loads((res.folder / "fit.json").read_text())
    assert {k: v["unit"] for k, v in rep["parameters"].items()} == {
        "r[L]": "m", "r[R]": "m", "l[L,R]": "m"}
    _check_fitted(res, d, t, P, capsys)
    wheels = tomllib.loads((res.folder / "fitted.toml").read_text())["robot"]["wheels"]
    if form == "cartesian":
        for w, sgn in zip(wheels, (1, -1)):
            assert set(w) == {"name", "type", "x", "y", "heading", "r"}, w
            assert w["y"] == pytest.approx(sgn * res.values["l[L,R]"], rel=1e-12)
            assert abs(w["x"]) < 1e-12 and w["heading"] == 0
    else:
        assert [set(w) for w in wheels] == [{"name", "type", "alpha", "beta", "l", "r"}] * 2
    assert "run_path.png" in res.files and (res.folder / "run_path.png").is_file()


@pytest.mark.slow
def test_the_two_forms_fit_the_same_values(two_forms):
    a, b = two_forms["polar"][0], two_forms["cartesian"][0]
    for k in a.values:
        assert a.values[k] == pytest.approx(b.values[k], rel=1e-7)


@pytest.mark.slow
def test_robot_file_symbols_fitted_into_a_fitted_robot_file(tmp_path, capsys):
    """agv_diffdrive.toml (Cartesian wheels written with b, a, r_L, r_R; frame origin 0.15 m
    ahead of the axle) fitted for b, r_L, r_R: the values land in [parameters] of a fitted
    robot file next to fitted.toml, which names it; it validates, runs, reproduces."""
    import json

    from wmrsim.fit.run import fit

    t, P = make_log(tmp_path / "run.csv", names=("left", "right"), a=TRUE["a"])
    f = scenario(tmp_path, str(ROBOTS / "agv_diffdrive.toml"), inputs=("left", "right"),
                 params=["b", "r_L", "r_R"])
    res = fit(f, out=tmp_path / "out")
    assert res.status == "converged", res.report["message"]
    for k in ("b", "r_L", "r_R"):
        assert res.values[k] == pytest.approx(TRUE[k], rel=5e-3), (k, res.values)
    rep = json.loads((res.folder / "fit.json").read_text())
    assert {k: v["unit"] for k, v in rep["parameters"].items()} == {"b": "m", "r_L": "m",
                                                                   "r_R": "m"}
    assert "warnings" in rep and rep["warnings"] == []
    raw = tomllib.loads((res.folder / "fitted.toml").read_text())
    assert raw["robot"] == "agv_diffdrive_fitted.toml"
    assert "agv_diffdrive_fitted.toml" in res.files
    rob = tomllib.loads((res.folder / "agv_diffdrive_fitted.toml").read_text())
    orig = tomllib.loads((ROBOTS / "agv_diffdrive.toml").read_text())
    assert rob["wheels"] == orig["wheels"]                 # the expressions untouched
    assert rob["parameters"] == {"a": 0.15, **{k: res.values[k] for k in ("b", "r_L", "r_R")}}
    _check_fitted(res, tmp_path, t, P, capsys)


# -- other write-backs (no fit needed: the fitted pytree is made here) -----------------------
class _Res:
    def __init__(self, scn, free, theta):
        from wmrsim._float64 import float64
        from wmrsim.scenario.fit_params import set_values

        self.scenario = scn
        with float64():
            self.params = set_values(scn.params, free, np.asarray(theta, float))
        self.values = {fp.name: float(v) for fp, v in zip(free, theta)}


def _write_back(f, params, theta, folder):
    from wmrsim.fit.run import _fitted_scenario, prepare_fit
    from wmrsim.fit.toml_out import dumps

    scn, _, free, _, _ = prepare_fit(f, params=params)
    res = _Res(scn, free, theta)
    folder.mkdir(exist_ok=True)
    extra: dict = {}
    raw = _fitted_scenario(res, free, folder, extra)
    for name, tab in extra.items():
        (folder / name).write_text(dumps(tab))
    (folder / "fitted.toml").write_text(dumps(raw))
    return res, raw, extra


def _same_params(a, b):
    import jax

    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_allclose(np.asarray(x, float), np.asarray(y, float), rtol=1e-12,
                                   atol=1e-14)


def test_cartesian_wheel_moved_along_its_ray_and_turned(tmp_path):
    """Fitted l, alpha and beta of a Cartesian wheel become its x, y, heading; unused
    [parameters] are dropped; the loaded robot has the fitted table."""
    from wmrsim.scenario.load import load_scenario

    make_log(tmp_path / "run.csv")
    f = scenario(tmp_path, SYMBOLIC + CASTOR)
    res, raw, _ = _write_back(f, "l[C], alpha[C], beta[C], r[R]", [0.3, 2.9, 0.2, 0.077],
                              tmp_path / "o")
    w = raw["robot"]["wheels"]
    assert set(w[2]) == {"name", "type", "x", "y", "heading", "r", "d"}
    assert w[2]["x"] == pytest.approx(0.3 * math.cos(2.9)) and w[2]["heading"] == \
        pytest.approx(0.2 - math.pi / 2 + 2.9)
    assert w[0]["r"] == "r0" and w[1]["r"] == 0.077 and w[1]["y"] == "-b"
    assert raw["robot"]["parameters"] == {"b": 0.25, "r0": 0.08}
    scn = load_scenario(tmp_path / "o" / "fitted.toml")
    _same_params(scn.params, res.params)
    # every use of r0 replaced by a number: r0 leaves [parameters]
    res, raw, _ = _write_back(f, "r[L], r[R]", [0.081, 0.079], tmp_path / "o")
    assert raw["robot"]["parameters"] == {"b": 0.25}
    _same_params(load_scenario(tmp_path / "o" / "fitted.toml").params, res.params)


def test_non_wheeled_params_nested_and_renamed(tmp_path):
    """[params] of another model: a nested table (params.friction) and a renamed key (the
    old x_ICR of the trailers model is replaced by x_icr, not kept beside it)."""
    import warnings

    from wmrsim.scenario.load import load_scenario

    FIT = Path(__file__).resolve().parents[2] / "scenarios" / "fit"
    for name in ("trailers_reverse", "skid_steer"):
        for ext in (".toml", ".csv"):
            (tmp_path / (name + ext)).write_text((FIT / (name + ext)).read_text())
    tr = tmp_path / "trailers_reverse.toml"
    txt = tr.read_text()
    assert "[params]" in txt
    tr.write_text(txt.replace("[params]\n", "[params]\nx_ICR = 0.05\n", 1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res, raw, _ = _write_back(tr, "L[0], x_icr", [0.7, 0.08], tmp_path / "o1")
        assert "x_ICR" not in raw["params"] and raw["params"]["x_icr"] == 0.08
        _same_params(load_scenario(tmp_path / "o1" / "fitted.toml").params, res.params)
    sk = tmp_path / "skid_steer.toml"
    res, raw, _ = _write_back(sk, "m, friction.Fc, x_icr", [41.0, 3.7, 0.01], tmp_path / "o2")
    assert raw["params"]["friction"]["Fc"] == 3.7 and raw["params"]["m"] == 41.0
    _same_params(load_scenario(tmp_path / "o2" / "fitted.toml").params, res.params)
