"""``wmrsim derive`` of any table, fast: decimal layouts in floating point against an
independent numpy computation, the Mecanum closed form, Cartesian wheel positions, --numeric."""

from __future__ import annotations

import importlib.util
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from wmrsim import cli
from wmrsim.errors import InputError
from wmrsim.kinematics import constraints as K
from wmrsim.kinematics.derive import derive_report
from wmrsim.kinematics.robot import robot_from_dict

_spec = importlib.util.spec_from_file_location(
    "wmrsim_bench_derive", Path(__file__).resolve().parents[2] / "bench" / "derive.py")
_bench_derive = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_bench_derive)

LX, LY, RW = 0.25, 0.2, 0.05
#: (name, x, y, gamma) of the Mecanum wheels; heading 0 (all roll forward for φ̇ > 0).
MECANUM = [("FL", LX, LY, -math.pi / 4), ("FR", LX, -LY, math.pi / 4),
           ("RL", -LX, LY, math.pi / 4), ("RR", -LX, -LY, -math.pi / 4)]


def _polar(x, y, heading):
    """(alpha, l, beta) of the Siegwart table for a wheel at (x, y) rolling along ``heading``."""
    a = math.atan2(y, x)
    return a, math.hypot(x, y), heading + math.pi / 2 - a


def decimal_mecanum() -> dict:
    """The Mecanum robot written with decimal alpha, beta, l (alpha = 0.6747409422235527...)."""
    wheels = []
    for n, x, y, g in MECANUM:
        a, l, b = _polar(x, y, 0.0)
        wheels.append({"name": n, "type": "swedish", "alpha": a, "beta": b, "l": l, "r": RW,
                       "gamma": g})
    return {"name": "mecanum", "wheels": wheels}


def _cpu(fn):
    t = time.process_time()
    out = fn()
    return out, time.process_time() - t


# -- independent oracle ----------------------------------------------------------------------
def oracle_rows(layout):
    """Rolling rows (and effective radii) of the driven wheels and sliding rows, built from the
    rigid-body velocity of each wheel centre, v = (ẋ − ω y, ẏ + ω x): a wheel rolling along the
    unit vector u(ψ) has u(ψ + γ) · v = r cos γ φ̇ (γ = 0 unless Swedish); a fixed or steered
    wheel has n · v = 0 with n = u(ψ + π/2)."""
    A, reff, C = [], [], []
    for w in layout:
        x, y, psi, g = w["x"], w["y"], w["heading"], w.get("gamma", 0.0)
        c, s = math.cos(psi + g), math.sin(psi + g)
        if w.get("driven", True):
            A.append([c, s, x * s - y * c])
            reff.append(w["r"] * math.cos(g))
        if w["type"] in ("fixed", "steered"):
            nc, ns = -math.sin(psi), math.cos(psi)
            C.append([nc, ns, x * ns - y * nc])
    return np.array(A), np.array(reff), np.array(C).reshape(-1, 3)


def random_layout(rng, n):
    """n ≥ 4 wheels at decimal positions: at most one fixed and one steered, maybe a passive
    castor and a passive spherical wheel, the rest Swedish with roller angles 0, ±π/4 or a
    decimal."""
    kinds = ["swedish"] * n
    if rng.random() < 0.7:
        kinds[0] = "fixed"
    if rng.random() < 0.5:
        kinds[1] = "steered"
    if rng.random() < 0.5:
        kinds[2] = "castor"
    if rng.random() < 0.5:
        kinds[3] = "spherical"
    layout = []
    for i, k in enumerate(kinds):
        w = _bench_derive.decimal_wheel(rng, i, n, k)
        if k in ("castor", "spherical"):
            w["driven"] = False
        if k == "castor":
            w["d"] = round(rng.uniform(0.02, 0.06), 3)
        layout.append(w)
    return layout


def polar_dict(layout):
    out = []
    for w in layout:
        a, l, b = _polar(w["x"], w["y"], w["heading"])
        d = {"name": w["name"], "type": w["type"], "alpha": a, "beta": b, "l": l, "r": w["r"]}
        for k in ("gamma", "d", "driven"):
            if k in w:
                d[k] = w[k]
        out.append(d)
    return {"name": "random", "wheels": out}


def _float_matrix(rows, subs=None):
    return np.array([[float(sp.sympify(e).subs(subs or {})) for e in r] for r in rows])


@pytest.mark.parametrize("seed", range(12))
def test_random_decimal_layout_matches_numpy_and_is_fast(seed):
    rng = np.random.default_rng(1000 + seed)
    layout = random_layout(rng, int(rng.integers(4, 9)))
    robot = robot_from_dict(polar_dict(layout))
    rep, cpu = _cpu(lambda: derive_report(robot))
    assert cpu < 3.0
    assert rep["arithmetic"] == "float"
    A, reff, C = oracle_rows(layout)
    M = np.vstack([A, C])
    B = np.vstack([np.diag(reff), np.zeros((C.shape[0], len(reff)))])
    J_oracle = np.linalg.pinv(M) @ B
    np.testing.assert_allclose(np.array(rep["jacobian"]), J_oracle, atol=1e-12)
    np.testing.assert_allclose(_float_matrix(rep["jacobian_float"]), J_oracle, atol=1e-5)
    # On the admissible motions (null space of the sliding rows) J inverts the rolling rows.
    _, s, vt = np.linalg.svd(C) if C.size else (None, np.zeros(0), np.eye(3))
    N = vt[int(np.sum(s > 1e-9)):].T if C.size else np.eye(3)
    z = rng.normal(size=N.shape[1])
    xi = N @ z
    phi = (A @ xi) / reff
    np.testing.assert_allclose(np.array(rep["jacobian"]) @ phi, xi, atol=1e-12)


def test_decimal_mecanum_is_the_closed_form_and_fast():
    robot = robot_from_dict(decimal_mecanum())
    rep, cpu = _cpu(lambda: derive_report(robot))
    assert cpu < 3.0 and rep["arithmetic"] == "float"
    L = LX + LY
    closed = RW / 4 * np.array([[1, 1, 1, 1], [-1, 1, 1, -1], [-1 / L, 1 / L, -1 / L, 1 / L]])
    np.testing.assert_allclose(np.array(rep["jacobian"]), closed, atol=1e-14)
    np.testing.assert_allclose(_float_matrix(rep["jacobian_float"]), closed, rtol=1e-5)


def mecanum_xy_symbolic() -> dict:
    wheels = [{"name": n, "type": "swedish", "x": ("" if x > 0 else "-") + "lx",
               "y": ("" if y > 0 else "-") + "ly", "heading": 0, "r": "r",
               "gamma": "-pi/4" if g < 0 else "pi/4"} for n, x, y, g in MECANUM]
    return {"name": "mecanum", "parameters": {"lx": LX, "ly": LY, "r": RW}, "wheels": wheels}


def test_exact_mecanum_is_r_over_4_and_lx_plus_ly():
    robot = robot_from_dict(mecanum_xy_symbolic())
    rep = derive_report(robot, budget_s=None)
    assert rep["arithmetic"] == "exact"
    r, lx, ly = sp.symbols("r lx ly", positive=True)
    L = lx + ly
    closed = r / 4 * sp.Matrix([[1, 1, 1, 1], [-1, 1, 1, -1], [-1 / L, 1 / L, -1 / L, 1 / L]])
    J = sp.Matrix([[sp.sympify(e, locals={"r": r, "lx": lx, "ly": ly}) for e in row]
                   for row in rep["jacobian_exact"]])
    assert sp.simplify(J - closed) == sp.zeros(3, 4)
    assert rep["jacobian_exact"][0][0] == "r/4"
    assert "lx + ly" in rep["jacobian_exact"][2][0]


def test_decimal_omni4_is_fast_and_matches_numpy():
    alphas = [0.3, 1.87, 3.44, 5.01]
    robot = robot_from_dict({"wheels": [{"name": str(i), "type": "swedish", "alpha": a,
                                         "beta": 0, "l": 0.2, "r": 0.04}
                                        for i, a in enumerate(alphas)]})
    rep, cpu = _cpu(lambda: derive_report(robot))
    assert cpu < 3.0
    layout = [{"type": "swedish", "x": 0.2 * math.cos(a), "y": 0.2 * math.sin(a),
               "heading": a - math.pi / 2, "r": 0.04} for a in alphas]
    A, reff, _ = oracle_rows(layout)
    np.testing.assert_allclose(np.array(rep["jacobian"]), np.linalg.pinv(A) @ np.diag(reff),
                               atol=1e-14)


def test_exact_tables_stay_exact():
    robot = robot_from_dict({"parameters": {"R": 0.2, "r": 0.04}, "wheels": [
        {"name": str(i), "type": "swedish", "alpha": f"2*pi*{i}/3", "l": "R", "r": "r"}
        for i in range(3)]})
    rep = derive_report(robot, budget_s=None)
    assert rep["arithmetic"] == "exact" and rep["jacobian_exact"][2] == ["-r/(3*R)"] * 3


# -- Cartesian wheel positions ----------------------------------------------------------------
def test_cartesian_form_equals_the_polar_form():
    rng = np.random.default_rng(7)
    for _ in range(5):
        layout = random_layout(rng, 5)
        xy = robot_from_dict({"wheels": [{k: v for k, v in w.items()} for w in layout]})
        polar = robot_from_dict(polar_dict(layout))
        for steer in ([], [0.3]) if not polar.groups else ([0.3],):
            if len(steer) != len(polar.groups):
                continue
            a, b = K.constraint_matrices(xy, steer), K.constraint_matrices(polar, steer)
            np.testing.assert_allclose(a.J1, b.J1, atol=1e-14)
            np.testing.assert_allclose(a.C1, b.C1, atol=1e-14)
            np.testing.assert_allclose(a.J2, b.J2, atol=1e-15)
        np.testing.assert_allclose(xy.positions(), [(w["x"], w["y"]) for w in layout],
                                   atol=1e-15)


def test_cartesian_heading_is_the_rolling_direction():
    # heading 90°: the wheel rolls along +y; derive prints "rolls along 90°".
    robot = robot_from_dict({"wheels": [{"name": "a", "type": "fixed", "x": 0.3, "y": -0.1,
                                         "heading": "deg(90)", "r": 0.05}]})
    rep = derive_report(robot, numeric=True)
    assert rep["wheels"][0]["rolls_along_deg"] == pytest.approx(90.0)
    # a wheel at the reference point
    c = robot_from_dict({"wheels": [{"name": "a", "type": "fixed", "x": 0, "y": 0,
                                     "heading": 0, "r": 0.05}]})
    np.testing.assert_allclose(K.constraint_matrices(c).J1, [[1, 0, 0]], atol=1e-15)


@pytest.mark.parametrize(("wheel", "match"), [
    ({"x": 0.1, "y": 0.2, "heading": 0, "alpha": 0}, r"wheels\[0\]: .*either polar .*not both"),
    ({"x": 0.1, "y": 0.2, "heading": 0, "l": 0.3}, r"wheels\[0\]: .*not both.*found l"),
    ({"x": 0.1, "y": 0.2}, r"wheels\[0\]: missing key 'heading'"),
    ({"x": 0.1, "heading": 0}, r"wheels\[0\]: missing key 'y'"),
    ({"x": "sqrt(-1)", "y": 0, "heading": 0}, r"wheels\[0\]\.x: .*negative"),
])
def test_cartesian_form_is_validated(wheel, match):
    with pytest.raises(InputError, match=match):
        robot_from_dict({"wheels": [{"name": "a", "type": "fixed", "r": 0.05, **wheel}]})


# -- the command line -------------------------------------------------------------------------
def test_cli_numeric_and_the_decimal_mecanum(tmp_path, capsys):
    lines = []
    for w in decimal_mecanum()["wheels"]:
        lines += ["[[wheels]]"] + [f"{k} = {json.dumps(v)}" for k, v in w.items()]
    f = tmp_path / "mec.toml"
    f.write_text("\n".join(lines) + "\n")
    assert cli.main(["derive", "--numeric", "--json", str(f)]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["arithmetic"] == "numeric"
    assert np.array(rep["jacobian"]) == pytest.approx(
        RW / 4 * np.array([[1, 1, 1, 1], [-1, 1, 1, -1], [-2.2222222, 2.2222222, -2.2222222,
                                                          2.2222222]]), abs=1e-7)
    assert cli.main(["derive", str(f)]) == 0
    out = capsys.readouterr().out
    assert "arithmetic: float" in out and "0.25*" not in out.split("J2")[0]


def test_cli_numeric_needs_every_value(tmp_path, capsys):
    f = tmp_path / "sym.toml"
    f.write_text('[[wheels]]\ntype = "swedish"\nalpha = 0\nl = "R"\nr = 0.05\n')
    assert cli.main(["derive", "--numeric", str(f)]) == 2
    err = capsys.readouterr().err
    assert "R" in err and "under [parameters]" in err and "Traceback" not in err


def test_an_exact_table_past_the_budget_falls_back_to_floats():
    # roller angles pi/7, pi/9, ...: exact but slow (non-radical algebraic numbers)
    wheels = [{"name": "F", "type": "steered", "x": 0.3, "y": 0, "heading": 0, "r": 0.05}]
    wheels += [{"name": f"s{i}", "type": "swedish", "x": f"{'-' if i % 2 else ''}0.3/{i + 1}",
                "y": f"{'-' if i % 3 else ''}0.25", "heading": f"pi*{i}/6", "r": 0.05,
                "gamma": f"pi/{i + 3}"} for i in range(7)]
    robot = robot_from_dict({"wheels": wheels})
    rep, cpu = _cpu(lambda: derive_report(robot, budget_s=0.2))
    assert rep["arithmetic"] == "float" and "longer than 0.2 s" in rep["arithmetic_reason"]
    assert cpu < 3.0
    layout = [{"type": w["type"], "x": float(robot.positions()[i][0]),
               "y": float(robot.positions()[i][1]),
               "heading": robot.value(robot.wheels[i].alpha) + robot.value(robot.wheels[i].beta)
               - math.pi / 2, "r": 0.05, "gamma": robot.value(robot.wheels[i].gamma_q)}
              for i, w in enumerate(wheels)]
    A, reff, C = oracle_rows(layout)
    J = np.linalg.pinv(np.vstack([A, C])) @ np.vstack([np.diag(reff), np.zeros((1, 8))])
    np.testing.assert_allclose(np.array(rep["jacobian"]), J, atol=1e-12)
    np.testing.assert_allclose(_float_matrix(rep["jacobian_float"]), J, atol=1e-5)


def test_mecanum_with_the_rollers_flipped_has_lx_minus_ly():
    d = decimal_mecanum()
    for w in d["wheels"]:
        w["gamma"] = -w["gamma"]
    rep = derive_report(robot_from_dict(d))
    L = LX - LY
    closed = RW / 4 * np.array([[1, 1, 1, 1], [1, -1, -1, 1], [1 / L, -1 / L, 1 / L, -1 / L]])
    np.testing.assert_allclose(np.array(rep["jacobian"]), closed, rtol=1e-12, atol=1e-14)


def test_display_of_an_exact_mecanum_has_no_inverse_trig_left():
    rep = derive_report(robot_from_dict(mecanum_xy_symbolic()), budget_s=None)
    lx, ly = sp.symbols("lx ly", positive=True)
    J1 = [[sp.sympify(e, locals={"lx": lx, "ly": ly}) for e in row] for row in rep["J1"]]
    # FL: (cos γ, sin γ, x sin γ − y cos γ) with γ = −π/4: √2/2 · (1, −1, −(lx + ly))
    h = sp.sqrt(2) / 2
    assert sp.simplify(sp.Matrix(J1[0]) - h * sp.Matrix([1, -1, -(lx + ly)])) == sp.zeros(3, 1)
    text = " ".join(" ".join(r) for r in rep["J1"])
    assert "atan" not in text and "sin(" not in text and "lx + ly" in text
    assert rep["J2"] == ["sqrt(2)*r/2"] * 4


def _car(x_rear: float, decimal: bool) -> dict:
    """An Ackermann car, wheelbase 0.9 m, half track 0.3 m, fixed rear axle at x = x_rear."""
    def wheel(name, x, y, kind):
        return {"name": name, "type": kind, "x": x, "y": y, "heading": 0, "r": 0.12,
                **({"driven": False} if name != "RL" else {})}
    xf = x_rear + 0.9
    wheels = [wheel("RL", x_rear, 0.3, "fixed"), wheel("RR", x_rear, -0.3, "fixed"),
              wheel("FL", xf, 0.3, "steered"), wheel("FR", xf, -0.3, "steered")]
    if not decimal:
        for w in wheels:
            w["x"], w["y"] = str(w["x"]), str(w["y"])
    return {"name": "car", "wheels": wheels,
            "steering": [{"name": "front", "type": "ackermann", "wheels": ["FL", "FR"],
                          "wheelbase": 0.9}]}


@pytest.mark.parametrize("x_rear", [0.0, -0.45, -0.2])
def test_ackermann_model_is_the_null_space_of_the_sliding_constraints(x_rear):
    """The car's kinematic model, for any reference point, against an SVD null space of C1
    at several steering angles; closed form v·(1, −x_rear tan δ / L, tan δ / L)."""
    rep = derive_report(robot_from_dict(_car(x_rear, decimal=True)))
    basis = rep["model"]["basis"][0]
    d = sp.Symbol("beta_front", real=True)
    robot = robot_from_dict(_car(x_rear, decimal=True))
    for delta in (-0.5, 0.2, 0.7):
        vec = np.array([float(sp.sympify(b, locals={"beta_front": d}).subs(d, delta))
                        for b in basis])
        C1 = np.asarray(K.constraint_matrices(robot, steer=[delta]).C1, float)
        _, sv, vt = np.linalg.svd(C1)
        null = vt[-1] / vt[-1][0]
        np.testing.assert_allclose(vec, null, atol=1e-12)
        np.testing.assert_allclose(vec, [1, -x_rear * math.tan(delta) / 0.9,
                                         math.tan(delta) / 0.9], atol=1e-12)
