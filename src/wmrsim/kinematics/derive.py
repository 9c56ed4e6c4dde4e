"""``wmrsim derive``: everything the wheel table says, exact and numeric.

:func:`derive_report` returns a JSON-ready dict: the wheel table, the exact constraint
matrices ``J1(β_s)``, ``J2``, ``C1(β_s)``, the exact and numeric forward Jacobian (robot frame,
at zero steering for the numbers), the world-frame Jacobian ``R(θ)ᵀ J``, the mobility class and,
for a layout with steering, the kinematic model read off the null space of ``C1`` (for a
tricycle: ``θ̇ = v tan β_s / d``, the unicycle form of Guide 1's eq. 4 with that ω).
A degenerate layout is reported, with the diagnosis, not rejected.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from . import constraints as kinematics
from . import symbolic
from .robot import Robot

__all__ = ["derive_report", "format_text"]


def _show(e, robot):
    return symbolic.display_form(e, robot)


def _world(J: sp.Matrix) -> sp.Matrix:
    """``R(θ)ᵀ J`` from an exact J already computed: :func:`symbolic.world_jacobian` would
    derive J a second time (tens of seconds for a robot with steering)."""
    th = symbolic.theta
    c, s = sp.cos(th), sp.sin(th)
    return (sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]]) * J).applyfunc(sp.simplify)


def _rolling_direction(robot: Robot, i: int) -> dict:
    """Rolling direction ``u = (sin(α+β), −cos(α+β))`` of wheel i at zero steering, as an angle
    from the body x axis [deg] — the quickest check of a wheel table (x is forward)."""
    w = robot.wheels[i]
    if w.kind not in ("fixed", "steered") or not robot.is_numeric:
        return {}
    a = robot.value(w.alpha) + robot.value(w.beta)
    ang = float(np.degrees(np.arctan2(-np.cos(a), np.sin(a))))
    return {"rolls_along_deg": 0.0 if abs(ang) < 1e-9 else round(ang, 6)}


def _mat_str(m) -> list[list[str]]:
    return [[str(m[i, j]) for j in range(m.cols)] for i in range(m.rows)]


def _kinematic_model(robot: Robot, C1: sp.Matrix, steer_syms) -> dict | None:
    """Admissible twists from the exact null space of C1, normalised; None if unconstrained."""
    if C1.rows == 0:
        return None
    ns = C1.nullspace(simplify=True)
    if not ns:
        return {"basis": [], "text": ["no admissible motion"]}
    th = symbolic.theta
    c, s = sp.cos(th), sp.sin(th)
    Rt = sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    basis, lines = [], []
    if len(ns) == 1:
        n = ns[0]
        k = 0 if sp.simplify(n[0]) != 0 else (1 if sp.simplify(n[1]) != 0 else 2)
        name = {0: "v", 1: "v_y", 2: "omega"}[k]
        n = (n / n[k]).applyfunc(lambda e: sp.simplify(sp.trigsimp(e)))
        eta = sp.Symbol(name, real=True)
        basis.append([str(x) for x in n])
        xi = (Rt * n * eta).applyfunc(sp.simplify)
        lines.append(f"robot frame: (ẋ_R, ẏ_R, θ̇) = {name} · ({', '.join(str(x) for x in n)})")
        lines.append(f"world frame: ẋ = {xi[0]},  ẏ = {xi[1]},  θ̇ = {xi[2]}")
        if k == 0 and sp.simplify(n[1]) == 0:
            w = sp.simplify(n[2] * eta)
            lines.append(f"with ω = {w}: the unicycle form [ẋ; ẏ; θ̇] = "
                         "[[cos θ, 0], [sin θ, 0], [0, 1]] [v; ω]")
            return {"basis": basis, "omega": str(w), "text": lines,
                    "latex": {"omega": sp.latex(w)}}
        return {"basis": basis, "text": lines}
    for v in ns:
        basis.append([str(sp.simplify(x)) for x in v])
    lines.append("admissible twists (robot frame) span: " + "; ".join(
        "(" + ", ".join(b) + ")" for b in basis))
    return {"basis": basis, "text": lines}


def derive_report(robot: Robot, latex: bool = False) -> dict:
    """The full derivation for a robot (see module docstring); shapes: ``jacobian`` (3, n_d)."""
    steer_syms = symbolic.steering_symbols(robot)
    c = symbolic.constraints(robot)
    mob = kinematics.mobility(robot)
    problems = kinematics.diagnose(robot)
    rep: dict = {
        "robot": robot.name,
        "description": robot.description,
        "parameters": robot.parameters,
        "wheels": [{"name": w.name, "type": w.kind, "driven": w.driven, "alpha": w.alpha.text,
                    "beta": w.beta.text, "l": w.l.text, "r": w.r.text,
                    **({"gamma": w.gamma.text} if w.kind == "swedish" else {}),
                    **_rolling_direction(robot, i)}
                   for i, w in enumerate(robot.wheels)],
        "steering": [{"name": g.name, "type": g.kind, "wheels": list(g.wheels),
                      "symbol": str(s)} for g, s in zip(robot.groups, steer_syms)],
        "mobility": mob.as_dict(),
        "diagnosis": " ".join(problems) if problems else None,
        "J1": _mat_str(_show(c.J1, robot)),
        "J2": [str(x) for x in c.J2],
        "C1": _mat_str(_show(c.C1, robot)) if c.C1.rows else [],
    }
    numeric_ok = robot.is_numeric
    if any(robot.driven):
        # With steering, the least-squares Jacobian as a function of the steering angles is a
        # large rational function of sin/cos that takes SymPy tens of seconds and says little;
        # it is given exactly at zero steering, and the steering dependence is carried by the
        # kinematic model (null space of C1) below, which is exact in the angles.
        zero = [sp.Integer(0)] * len(robot.groups) if robot.groups else None
        Jx = symbolic.jacobian(robot, steer=zero)
        rep["jacobian_at"] = "zero steering" if robot.groups else "any configuration"
        rep["jacobian_exact"] = _mat_str(_show(Jx, robot))
        Jw = _world(Jx)
        rep["world_jacobian_exact"] = _mat_str(_show(Jw, robot))
        rep["jacobian_columns"] = [f"phi_dot_{n}" for n in robot.driven_names]
        if numeric_ok:
            J = np.asarray(kinematics.forward_jacobian(robot), dtype=float)
            rep["jacobian"] = np.where(np.abs(J) < 1e-15, 0.0, J).tolist()
        if latex:
            rep["latex"] = {"J1": symbolic.latex(_show(c.J1, robot)),
                            "C1": symbolic.latex(_show(c.C1, robot)) if c.C1.rows else "",
                            "jacobian": symbolic.latex(_show(Jx, robot)),
                            "world_jacobian": symbolic.latex(_show(Jw, robot))}
    km = _kinematic_model(robot, c.C1, steer_syms)
    if km is not None:
        rep["model"] = km
        if latex and "latex" in km:
            rep.setdefault("latex", {})["omega"] = km["latex"]["omega"]
    return rep


def _fmt_matrix(rows: list[list[str]], indent: str = "    ") -> str:
    if not rows:
        return indent + "(none)"
    w = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
    return "\n".join(indent + "[ " + "  ".join(x.rjust(w[j]) for j, x in enumerate(r)) + " ]"
                     for r in rows)


def format_text(rep: dict, latex: bool = False) -> str:
    """Human-readable version of :func:`derive_report`."""
    out = [f"robot {rep['robot']}" + (f" — {rep['description']}" if rep["description"] else "")]
    if rep["parameters"]:
        out.append("parameters: " + ", ".join(f"{k} = {v:g}" for k, v in
                                              rep["parameters"].items()))
    out.append("wheels:")
    for w in rep["wheels"]:
        extra = f", γ = {w['gamma']}" if "gamma" in w else ""
        rolls = ""
        if "rolls_along_deg" in w:
            d = w["rolls_along_deg"]
            word = ("forward" if abs(d) < 1e-6 else "backward" if abs(abs(d) - 180) < 1e-6
                    else "sideways" if abs(abs(d) - 90) < 1e-6 else "")
            rolls = f"; rolls along {d:g}° from x" + (f" ({word})" if word else "")
        out.append(f"  {w['name']:>4}  {w['type']:<9} α = {w['alpha']}, β = {w['beta']}, "
                   f"l = {w['l']}, r = {w['r']}{extra}{'' if w['driven'] else '  (passive)'}"
                   f"{rolls}")
    for g in rep["steering"]:
        out.append(f"steering group {g['name']} ({g['type']}): {', '.join(g['wheels'])}; "
                   f"angle {g['symbol']}")
    guide = " — Guide 1's A ξ̇_R = B φ̇ (eq. 6): A = J1, B = J2" if not rep["C1"] else ""
    out.append(f"rolling constraints J1 (rows: wheels; J1 · ξ̇_R = J2 φ̇){guide}:")
    out.append(_fmt_matrix(rep["J1"]))
    out.append("J2 = diag(" + ", ".join(rep["J2"]) + ")")
    out.append("sliding constraints C1 (C1 · ξ̇_R = 0):")
    out.append(_fmt_matrix(rep["C1"]))
    m = rep["mobility"]
    out.append(f"mobility: δm = {m['delta_m']}, δs = {m['delta_s']}, δM = {m['delta_M']} → "
               f"class ({m['class'][0]}, {m['class'][1]}) {m['name']}")
    for mo in m["motions"]:
        out.append(f"  admissible: {mo}")
    if rep["diagnosis"]:
        out.append(f"DIAGNOSIS: {rep['diagnosis']}")
    if "jacobian_exact" in rep:
        at = " at zero steering" if rep.get("jacobian_at") == "zero steering" else ""
        out.append(f"forward Jacobian J{at} (ξ̇_R = J φ̇; columns " +
                   ", ".join(rep["jacobian_columns"]) + "):")
        out.append(_fmt_matrix(rep["jacobian_exact"]))
        if "jacobian" in rep:
            out.append("  numerically (zero steering):")
            out.append(_fmt_matrix([[f"{v:.6g}" for v in r] for r in rep["jacobian"]]))
        out.append("world-frame Jacobian R(θ)ᵀ J (ξ̇_I = R(θ)ᵀ J φ̇):")
        out.append(_fmt_matrix(rep["world_jacobian_exact"]))
    if "model" in rep:
        out.append("kinematic model:")
        out.extend("  " + t for t in rep["model"]["text"])
    if latex and "latex" in rep:
        out.append("LaTeX:")
        for k, v in rep["latex"].items():
            out.append(f"  {k}: {v}")
    return "\n".join(out)
