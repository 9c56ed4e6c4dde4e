"""Exact symbolic kinematics (wmrsim.kinematics.symbolic): world Jacobian, bicycle model,
display, LaTeX."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from wmrsim.kinematics import constraints as K
from wmrsim.kinematics import symbolic as S
from wmrsim.kinematics.robot import robot_from_dict

r, R, b, d = sp.symbols("r R b d", positive=True)
theta = S.theta


def omni(n: int, offset: str = "0", params: dict | None = None, **wheel):
    return robot_from_dict({
        "parameters": params or {},
        "wheels": [{"name": f"w{i + 1}", "type": "swedish", "alpha": f"2*pi*{i}/{n} + {offset}",
                    "l": "R", "r": "r", **wheel} for i in range(n)],
    })


def tricycle(front_driven: bool = True, rear_driven: bool = True):
    """Consistent tricycle table (docs/physics.md §1.4), symbols b, d, r."""
    return robot_from_dict({"wheels": [
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": "b", "r": "r",
         "driven": rear_driven},
        {"name": "R", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": "-b", "r": "r",
         "driven": rear_driven},
        {"name": "F", "type": "steered", "alpha": 0, "beta": "pi/2", "l": "d", "r": "r",
         "driven": front_driven}]})


def _zero(m) -> bool:
    return sp.simplify(m) == sp.zeros(*m.shape)


# -- world Jacobian (Guide 1 eqs. 10-12) ------------------------------------------------------
@pytest.mark.parametrize("n", [3, 5])
def test_world_jacobian_is_rotated_jacobian(n):
    rb = omni(n)
    J, JI = S.jacobian(rb), S.world_jacobian(rb)
    Rt = sp.Matrix([[sp.cos(theta), -sp.sin(theta), 0], [sp.sin(theta), sp.cos(theta), 0],
                    [0, 0, 1]])
    assert _zero(JI - Rt * J)
    # closed form: J_I = (2r/n) [sin(α_i + θ); −cos(α_i + θ); −1/(2R)]
    al = [2 * sp.pi * i / n for i in range(n)]
    closed = sp.Matrix([[2 * r / n * sp.sin(a + theta) for a in al],
                        [-2 * r / n * sp.cos(a + theta) for a in al],
                        [-r / (n * R)] * n])
    assert _zero(sp.expand_trig(JI - closed))
    # and numerically against kinematics.world_jacobian
    vals = {r: 0.04, R: 0.2, theta: 0.61}
    num = K.world_jacobian(omni(n, params={"r": 0.04, "R": 0.2}), 0.61)
    np.testing.assert_allclose(np.array(JI.subs(vals).evalf(), dtype=float), num, atol=1e-14)


def test_latex_of_world_jacobian():
    rb = omni(5)
    tex = S.latex(S.world_jacobian(rb))
    assert r"\sin" in tex and r"\theta" in tex and r"\begin{bmatrix}" in tex
    shown = S.latex(S.display_form(S.jacobian(rb), rb))
    assert r"\sin{\left(\frac{2 \pi}{5} \right)}" in shown
    assert r"\sqrt" not in shown


# -- tricycle / bicycle model (docs/physics.md §1.4) ---------------------------------------------
def test_tricycle_bicycle_model_from_null_space():
    rb = tricycle()
    (bs,) = S.steering_symbols(rb)
    (v,) = S.constraints(rb).C1.nullspace()
    v = (v / v[0]).applyfunc(sp.simplify)
    assert v[1] == 0
    assert sp.simplify(v[2] - sp.tan(bs) / d) == 0  # θ̇ = v tan β_s / d


def test_tricycle_bicycle_model_from_front_drive_jacobian():
    rb = tricycle(front_driven=True, rear_driven=False)
    (bs,) = S.steering_symbols(rb)
    J = S.jacobian(rb)  # 3 × 1: twist per unit front-wheel spin
    assert J.shape == (3, 1)
    assert sp.simplify(J[1]) == 0
    assert sp.simplify(J[0] - r * sp.cos(bs)) == 0  # v = r φ̇_F cos β_s
    assert sp.simplify(J[2] / J[0] - sp.tan(bs) / d) == 0
    # the rear wheel speeds for that twist: r φ̇_{L,R} = v ∓ b ω
    c = S.constraints(rb)
    v, w = J[0], J[2]
    assert sp.simplify(c.J1[0, :] * J - sp.Matrix([v - b * w])) == sp.zeros(1, 1)
    assert sp.simplify(c.J1[1, :] * J - sp.Matrix([v + b * w])) == sp.zeros(1, 1)


# -- exactness ---------------------------------------------------------------------------------
def test_numeric_table_stays_exact():
    # A table of plain numbers (γ = 0.3 rad): every entry must be the exact value, not a
    # 15-digit guess (plain nsimplify turned sin(3/5)/60 into 49*2**(31/51)*3**(16/153)*...).
    rb = robot_from_dict({"wheels": [
        {"name": f"w{i}", "type": "swedish", "alpha": f"2*pi*{i}/3", "l": 0.2, "r": 0.05,
         "gamma": 0.3} for i in range(3)]})
    J = S.jacobian(rb)
    g = sp.Rational(3, 10)
    al = [2 * sp.pi * i / 3 for i in range(3)]
    closed = sp.Matrix([[sp.Rational(2, 3) / 20 * sp.cos(g) * sp.sin(a + g) for a in al],
                        [-sp.Rational(2, 3) / 20 * sp.cos(g) * sp.cos(a + g) for a in al],
                        [-sp.Rational(1, 12)] * 3])
    assert J[0, 0] == sp.sin(2 * g) / 60
    assert max(abs(sp.N(e, 60)) for e in (J - closed)) < 1e-55


def test_parameters_enter_as_decimals():
    rb = omni(3, params={"R": 0.7071067811865476, "r": 0.05})
    J = S.jacobian(rb, numeric=True)
    assert J[2, 0] == -sp.Rational(1, 20) / (3 * sp.Rational("0.7071067811865476"))
    assert not J.has(sp.sqrt(2))


def test_seven_omni_wheels_exact():
    # sin(2π/7) has no real radical form; AᵀA = diag(7/2, 7/2, 7R²) must still be found
    al = [2 * sp.pi * i / 7 for i in range(7)]
    J = S.jacobian(omni(7))
    closed = sp.Matrix([[2 * r / 7 * sp.sin(a) for a in al], [-2 * r / 7 * sp.cos(a) for a in al],
                        [-r / (7 * R)] * 7])
    assert _zero(J - closed)


# -- display_form ------------------------------------------------------------------------------
def test_display_form_omni5():
    rb = omni(5)
    J = S.jacobian(rb)
    assert J[0, 1].has(sp.sqrt(5))  # what SymPy makes of sin(2π/5) on its own
    D = S.display_form(J, rb)
    assert isinstance(D, sp.MatrixBase) and D.shape == J.shape
    assert str(D[0, 1]) == "2*r*sin(2*pi/5)/5"
    assert D[0, 1] - sp.Rational(2, 5) * r * sp.sin(2 * sp.pi / 5, evaluate=False) == 0
    # every entry is q·r·sin/cos(table angle): no radicals left, value unchanged
    assert not any(p.base.is_number for p in D.atoms(sp.Pow))
    table_angles = {2 * sp.pi * i / 5 for i in range(5)}
    assert {f.args[0] for f in D.atoms(sp.sin, sp.cos)} <= table_angles
    assert _zero(D.doit() - J)
    assert D[2, 0] == -r / (5 * R)
    # Guide 1's eq. 8 rows, exactly: (2/5) r sin α_i and −(2/5) r cos α_i
    for i in range(1, 5):
        a = 2 * sp.pi * i / 5
        assert sp.simplify(D[0, i].doit() - sp.Rational(2, 5) * r * sp.sin(a)) == 0
        assert sp.simplify(D[1, i].doit() + sp.Rational(2, 5) * r * sp.cos(a)) == 0


def test_display_form_world_jacobian_and_scalars():
    rb = omni(5)
    JI = S.world_jacobian(rb)
    D = S.display_form(JI, rb)
    assert _zero(D.doit() - JI)
    assert not any(p.base.is_number for p in D.atoms(sp.Pow))
    assert D.has(sp.sin(2 * sp.pi / 5, evaluate=False))
    # scalars: radicals from the table angles are rewritten, others kept
    e = sp.sqrt(2) * sp.sqrt(sp.sqrt(5) + 5) / 4  # = sin(2π/5)
    assert S.display_form(e, rb) == sp.sin(2 * sp.pi / 5, evaluate=False)
    assert S.display_form(sp.sqrt(7) * r, rb) == sp.sqrt(7) * r
    assert S.display_form(sp.pi / 5, rb) == sp.pi / 5
    assert S.display_form(sp.Rational(3, 4) * r, rb) == sp.Rational(3, 4) * r


def test_display_form_uses_the_table_angles():
    # 3 omni wheels offset by π/6: sqrt(3)/3 is shown as sin/cos of α_i = π/6 + 2π(i−1)/3
    rb = omni(3, "pi/6")
    J = S.jacobian(rb)
    D = S.display_form(J, rb)
    assert _zero(D.doit() - J)
    angles = {f.args[0] for f in D.atoms(sp.sin, sp.cos)}
    assert angles and angles <= {sp.pi / 6, sp.pi / 6 + 2 * sp.pi / 3, sp.pi / 6 + 4 * sp.pi / 3}
    # a rational matrix is left alone
    tri = tricycle()
    Jt = S.jacobian(tri)
    assert S.display_form(Jt, tri) == Jt
