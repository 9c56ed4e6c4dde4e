"""``wmrsim derive``: everything the wheel table says, exact and numeric.

:func:`derive_report` returns a JSON-ready dict: the wheel table, the exact constraint
matrices ``J1(β_s)``, ``J2``, ``C1(β_s)``, the exact and numeric forward Jacobian (robot frame,
at zero steering for the numbers), the world-frame Jacobian ``R(θ)ᵀ J``, the mobility class and,
for a layout with steering, the kinematic model read off the null space of ``C1`` (for a
tricycle: ``θ̇ = v tan β_s / d``, the unicycle form of Guide 1's eq. 4 with that ω).
A degenerate layout is reported, with the diagnosis, not rejected.

Arithmetic (docs/kinematics.md, "Exact and floating-point arithmetic"): ``exact`` when every
angle of the rows has algebraic sine and cosine (:func:`symbolic.inexact_entry` is None);
``float`` otherwise (decimal angles such as ``0.3`` rad: the symbols are kept, the numbers are
15-digit floats, and the Jacobian is an LU solve instead of an exact inverse); ``numeric``
with ``numeric=True`` (numpy only, at zero steering). An exact derivation that runs past
:data:`EXACT_BUDGET_S` falls back to ``float`` and says so.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ..errors import InputError
from . import constraints as kinematics
from . import symbolic
from .robot import Robot

__all__ = ["derive_report", "format_text", "EXACT_BUDGET_S"]

#: CPU seconds the exact derivation may take before ``derive`` falls back to floating point
#: (enforced with ``SIGPROF`` when called from the main thread, e.g. by the CLI). CPU time, not
#: wall-clock, so that the choice does not depend on how loaded the machine is.
EXACT_BUDGET_S = 1.2
#: CPU seconds for the floating-point Jacobian with the symbols kept; past it the Jacobian is
#: given as numbers (parameter values substituted).
FLOAT_BUDGET_S = 0.4


class _OverBudget(BaseException):
    """The budget ran out (a BaseException: SymPy code that catches Exception must not
    swallow it)."""


def _within_budget(fn, seconds: float):
    """``fn()``, or :class:`_OverBudget` once the process has used ``seconds`` of CPU time
    (main thread only; SymPy is pure Python, so the signal interrupts it between bytecodes)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread() or not hasattr(
            signal, "setitimer"):
        return fn()

    def on_alarm(signum, frame):
        raise _OverBudget

    old = signal.signal(signal.SIGPROF, on_alarm)
    signal.setitimer(signal.ITIMER_PROF, seconds)
    try:
        return fn()
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)


def _show(e, robot, arithmetic="exact"):
    if arithmetic == "float":
        return _short_floats(e)
    return symbolic.display_form(e, robot)


def _short_floats(e, digits: int = 6):
    """Floats printed with ``digits`` significant digits, whole numbers as integers (``1.0*r``
    → ``r``); display only."""
    if isinstance(e, sp.MatrixBase):
        return e.applyfunc(lambda x: _short_floats(x, digits))
    e = sp.sympify(e)
    return e.xreplace({f: (sp.Integer(round(f)) if abs(f - round(f)) < 1e-12 * max(1, abs(f))
                           else sp.Float(f, digits)) for f in e.atoms(sp.Float)})


def _world(J: sp.Matrix) -> sp.Matrix:
    """``R(θ)ᵀ J`` from a J already computed (and already in display form), multiplied out
    without simplification: :func:`symbolic.world_jacobian` would derive J a second time, and
    ``simplify`` of the products costs seconds."""
    th = symbolic.theta
    c, s = sp.cos(th), sp.sin(th)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]]) * J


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


def _wheel_rows(robot: Robot) -> list[dict]:
    return [{"name": w.name, "type": w.kind, "driven": w.driven, "alpha": w.alpha.text,
             "beta": w.beta.text, "l": w.l.text, "r": w.r.text,
             **({"gamma": w.gamma.text} if w.kind == "swedish" else {}),
             **_rolling_direction(robot, i)}
            for i, w in enumerate(robot.wheels)]


def _num_str(m: np.ndarray) -> list[list[str]]:
    m = np.where(np.abs(m) < 1e-12, 0.0, m)
    return [[f"{v:.6g}" for v in row] for row in m]


def _numeric_model(robot: Robot) -> dict | None:
    """Admissible twists at zero steering from the SVD null space of C1 (numbers)."""
    c = kinematics.constraint_matrices(robot)
    if c.C1.shape[0] == 0:
        return None
    ns = kinematics._null_space(np.asarray(c.C1, dtype=float))
    if ns.shape[1] == 0:
        return {"basis": [], "text": ["no admissible motion"]}
    basis = []
    for k in range(ns.shape[1]):
        v = ns[:, k]
        j = int(np.argmax(np.abs(v) > 1e-9))
        v = v / v[j]
        basis.append([f"{x:.6g}" for x in np.where(np.abs(v) < 1e-12, 0.0, v)])
    at = " at zero steering" if robot.groups else ""
    return {"basis": basis, "text": [f"admissible twists (robot frame){at}, numerically, span: "
                                     + "; ".join("(" + ", ".join(b) + ")" for b in basis)]}


def _numeric_report(robot: Robot, rep: dict) -> dict:
    """``--numeric``: every matrix as numbers (numpy), at zero steering."""
    if not robot.is_numeric:
        missing = sorted({n for w in robot.wheels for q in (w.alpha, w.beta, w.l, w.r, w.gamma_q)
                          for n in q.subs(robot.parameters).names})
        raise InputError(f"--numeric needs a number for every symbol; give {', '.join(missing)} "
                         "under [parameters]", f"robot {robot.name!r}")
    c = kinematics.constraint_matrices(robot)
    rep["J1"] = _num_str(np.asarray(c.J1, dtype=float))
    rep["J2"] = [f"{v:.6g}" for v in np.asarray(c.J2, dtype=float)]
    rep["C1"] = _num_str(np.asarray(c.C1, dtype=float)) if c.C1.shape[0] else []
    rep["constraints_at"] = "zero steering" if robot.groups else "any configuration"
    if any(robot.driven):
        J = np.asarray(kinematics.forward_jacobian(robot), dtype=float)
        rep["jacobian_at"] = "zero steering" if robot.groups else "any configuration"
        rep["jacobian"] = np.where(np.abs(J) < 1e-15, 0.0, J).tolist()
        rep["jacobian_columns"] = [f"phi_dot_{n}" for n in robot.driven_names]
    km = _numeric_model(robot)
    if km is not None:
        rep["model"] = km
    return rep


def _symbolic_part(robot: Robot, rep: dict, arithmetic: str, latex: bool,
                   float_budget_s: float | None = None) -> None:
    """Constraint matrices, Jacobians and model in SymPy, exact or with float numbers."""
    steer_syms = symbolic.steering_symbols(robot)
    if arithmetic == "exact":
        c = symbolic.constraints(robot)
    else:
        c = kinematics.constraint_matrices(robot, steer_syms, xp=symbolic.SYMPY,
                                           table=symbolic.float_table(robot))
        c = kinematics.Constraints(symbolic.chop(c.J1), [symbolic.chop(x) for x in c.J2],
                                   symbolic.chop(c.C1), c.C1f, c.C1s, c.driven)
    J1s, C1s = _show(c.J1, robot, arithmetic), _show(c.C1, robot, arithmetic)
    rep["J1"] = _mat_str(J1s)
    rep["J2"] = [str(_show(x, robot, arithmetic)) for x in c.J2]
    rep["C1"] = _mat_str(C1s) if c.C1.rows else []
    if any(robot.driven):
        # With steering, the least-squares Jacobian as a function of the steering angles is a
        # large rational function of sin/cos that takes SymPy tens of seconds and says little;
        # it is given at zero steering, and the steering dependence is carried by the
        # kinematic model (null space of C1) below, which is exact in the angles.
        zero = [sp.Integer(0)] * len(robot.groups)
        if arithmetic == "exact":
            Jx = symbolic.jacobian(robot, steer=zero)
        else:
            try:
                if float_budget_s is None:
                    Jx = symbolic.float_jacobian(robot, steer=zero)
                else:
                    Jx = _within_budget(lambda: symbolic.float_jacobian(robot, steer=zero),
                                        float_budget_s)
            except _OverBudget:
                if not robot.is_numeric:
                    rep["jacobian_note"] = (
                        f"the floating-point Jacobian with symbols took longer than "
                        f"{FLOAT_BUDGET_S:g} s of CPU time; give every symbol a value under "
                        "[parameters] to get it as numbers")
                    Jx = None
                else:
                    rep["jacobian_note"] = (
                        f"the floating-point Jacobian with symbols took longer than "
                        f"{FLOAT_BUDGET_S:g} s of CPU time; given with the parameter values")
                    J = np.asarray(kinematics.forward_jacobian(robot), dtype=float)
                    Jx = sp.Matrix(np.where(np.abs(J) < 1e-12, 0.0, J))
        if Jx is None:
            _model_part(robot, rep, arithmetic, c, steer_syms, latex)
            return
        rep["jacobian_at"] = "zero steering" if robot.groups else "any configuration"
        Js = _show(Jx, robot, arithmetic)
        key = "jacobian_exact" if arithmetic == "exact" else "jacobian_float"
        rep[key] = _mat_str(Js)
        Jw = _world(Js)
        rep["world_" + key] = _mat_str(Jw)
        rep["jacobian_columns"] = [f"phi_dot_{n}" for n in robot.driven_names]
        if latex:
            rep["latex"] = {"J1": symbolic.latex(J1s),
                            "C1": symbolic.latex(C1s) if c.C1.rows else "",
                            "jacobian": symbolic.latex(Js), "world_jacobian": symbolic.latex(Jw)}
    _model_part(robot, rep, arithmetic, c, steer_syms, latex)


def _ackermann_model(robot: Robot, arithmetic: str) -> dict | None:
    """Kinematic model of a car-like table with one Ackermann group, from its ICR.

    The ICR lies on the rear-axle line (:func:`~wmrsim.kinematics.constraints.rear_axle`:
    a point ``p``, forward normal ``n``, left tangent ``t = (−n_y, n_x)``) at ``ρ = L / tan δ``
    left of the foot of P, so with ``v`` the speed of P along ``n`` and ``ω = v tan δ / L``,
    P at ``x'_P = −p·n`` ahead of the line moves with ``v n + ω x'_P t``:
    ``ξ̇_R = v · (n_x + x'_P t_x tan δ / L, n_y + x'_P t_y tan δ / L, tan δ / L)``.
    Returned in :func:`_kinematic_model`'s form; None unless the table is of that kind and the
    twist is admissible (checked against the numeric null space of C1 at a generic steering,
    when the table has numbers).
    """
    if len(robot.groups) != 1 or robot.groups[0].kind != "ackermann":
        return None
    tab = symbolic.exact_table(robot)
    (px, py), (nx, ny) = kinematics.rear_axle(robot, xp=symbolic.SYMPY, table=tab)
    L = tab["wheelbases"][robot.groups[0].name]
    d = symbolic.steering_symbols(robot)[0]
    xp_ = -(px * nx + py * ny)
    k = sp.tan(d) / L
    n = [sp.simplify(e) for e in (nx - xp_ * ny * k, ny + xp_ * nx * k, k)]
    if arithmetic != "exact":
        n = [_short_floats(sp.nsimplify(e) if e.is_number else e.evalf(15)) for e in n]
    if robot.is_numeric:  # the twist must satisfy every sliding constraint
        subs = {**symbolic._param_subs(robot), d: 0.3}
        vec = np.array([complex(sp.N(e.subs(subs))).real for e in n])
        C1 = kinematics.constraint_matrices(robot, steer=[0.3]).C1
        if not np.allclose(np.asarray(C1, float) @ vec, 0.0, atol=1e-9 * max(1.0, abs(vec).max())):
            return None
    th = symbolic.theta
    c, s = sp.cos(th), sp.sin(th)
    v = sp.Symbol("v", real=True)
    xi = [sp.simplify(e) for e in (v * (c * n[0] - s * n[1]), v * (s * n[0] + c * n[1]),
                                    v * n[2])]
    lines = [f"robot frame: (ẋ_R, ẏ_R, θ̇) = v · ({', '.join(str(x) for x in n)})",
             f"world frame: ẋ = {xi[0]},  ẏ = {xi[1]},  θ̇ = {xi[2]}",
             "(v: speed of P along the wheel planes of the fixed axle; the ICR on the "
             f"rear-axle line at L/tan({d}) from P's foot)"]
    out = {"basis": [[str(x) for x in n]], "text": lines}
    if sp.simplify(n[1]) == 0 and sp.simplify(n[0] - 1) == 0:
        w = sp.simplify(n[2] * v)
        lines.append(f"with ω = {w}: the unicycle form [ẋ; ẏ; θ̇] = "
                     "[[cos θ, 0], [sin θ, 0], [0, 1]] [v; ω]")
        out.update(omega=str(w), latex={"omega": sp.latex(w)})
    return out


def _model_part(robot: Robot, rep: dict, arithmetic: str, c, steer_syms, latex: bool) -> None:
    km = _ackermann_model(robot, arithmetic)
    if km is None and arithmetic == "exact":
        km = _kinematic_model(robot, c.C1, steer_syms)
    elif km is None:
        km = _numeric_model(robot) if robot.is_numeric else None
    if km is not None:
        rep["model"] = km
        if latex and "latex" in km:
            rep.setdefault("latex", {})["omega"] = km["latex"]["omega"]


def derive_report(robot: Robot, latex: bool = False, numeric: bool = False,
                  budget_s: float | None = None) -> dict:
    """The full derivation for a robot (see module docstring); shapes: ``jacobian`` (3, n_d).

    ``rep["arithmetic"]`` says which arithmetic was used (``exact``, ``float``, ``numeric``)
    and ``rep["arithmetic_reason"]`` why, when not exact. ``budget_s``: seconds allowed for
    the exact derivation before falling back to floats, and :data:`FLOAT_BUDGET_S` then for
    the floating-point Jacobian with symbols (None, the default: no limit, so the result does
    not depend on the machine's speed). A budget is enforced with a ``SIGPROF`` timer for the
    duration of the call, from the main thread only; the command line passes
    :data:`EXACT_BUDGET_S`.
    """
    mob = kinematics.mobility(robot)
    problems = kinematics.diagnose(robot)
    rep: dict = {
        "robot": robot.name,
        "description": robot.description,
        "parameters": robot.parameters,
        "wheels": _wheel_rows(robot),
        "steering": [{"name": g.name, "type": g.kind, "wheels": list(g.wheels),
                      "symbol": f"beta_{g.name}"} for g in robot.groups],
        "mobility": mob.as_dict(),
        "diagnosis": " ".join(problems) if problems else None,
    }
    if numeric:
        rep["arithmetic"] = "numeric"
        rep["arithmetic_reason"] = "--numeric"
        return _numeric_report(robot, rep)
    if robot.is_numeric and any(robot.driven):
        J = np.asarray(kinematics.forward_jacobian(robot), dtype=float)
        rep["jacobian"] = np.where(np.abs(J) < 1e-15, 0.0, J).tolist()
    reason = symbolic.inexact_entry(robot)
    if reason is None:
        part: dict = {}
        try:
            if budget_s is None:
                _symbolic_part(robot, part, "exact", latex)
            else:
                _within_budget(lambda: _symbolic_part(robot, part, "exact", latex), budget_s)
            rep["arithmetic"] = "exact"
            rep["arithmetic_reason"] = None
            rep.update(part)
            return rep
        except _OverBudget:
            reason = (f"the exact derivation took longer than {budget_s:g} s of CPU time; the "
                      "numbers were switched to floating point")
    rep["arithmetic"] = "float"
    rep["arithmetic_reason"] = reason
    _symbolic_part(robot, rep, "float", latex,
                   float_budget_s=None if budget_s is None else FLOAT_BUDGET_S)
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
    ar = rep.get("arithmetic", "exact")
    if ar != "exact":
        out.append(f"arithmetic: {ar} ({rep['arithmetic_reason']})")
    at = " at zero steering" if rep.get("constraints_at") == "zero steering" else ""
    guide = " — Guide 1's A ξ̇_R = B φ̇ (eq. 6): A = J1, B = J2" if not rep["C1"] else ""
    out.append(f"rolling constraints J1{at} (rows: wheels; J1 · ξ̇_R = J2 φ̇){guide}:")
    out.append(_fmt_matrix(rep["J1"]))
    out.append("J2 = diag(" + ", ".join(rep["J2"]) + ")")
    out.append(f"sliding constraints C1{at} (C1 · ξ̇_R = 0):")
    out.append(_fmt_matrix(rep["C1"]))
    m = rep["mobility"]
    out.append(f"mobility: δm = {m['delta_m']}, δs = {m['delta_s']}, δM = {m['delta_M']} → "
               f"class ({m['class'][0]}, {m['class'][1]}) {m['name']}")
    for mo in m["motions"]:
        out.append(f"  admissible: {mo}")
    if rep["diagnosis"]:
        out.append(f"DIAGNOSIS: {rep['diagnosis']}")
    key = next((k for k in ("jacobian_exact", "jacobian_float") if k in rep), None)
    zs = " at zero steering" if rep.get("jacobian_at") == "zero steering" else ""
    if key is not None:
        kind = "" if key == "jacobian_exact" else " (floating point)"
        out.append(f"forward Jacobian J{zs}{kind} (ξ̇_R = J φ̇; columns " +
                   ", ".join(rep["jacobian_columns"]) + "):")
        out.append(_fmt_matrix(rep[key]))
        if "jacobian" in rep and key == "jacobian_exact":
            out.append("  numerically (zero steering):")
            out.append(_fmt_matrix([[f"{v:.6g}" for v in r] for r in rep["jacobian"]]))
        out.append("world-frame Jacobian R(θ)ᵀ J (ξ̇_I = R(θ)ᵀ J φ̇):")
        out.append(_fmt_matrix(rep["world_" + key]))
    elif "jacobian" in rep:
        out.append(f"forward Jacobian J{zs} (ξ̇_R = J φ̇; columns " +
                   ", ".join(rep["jacobian_columns"]) + "):")
        out.append(_fmt_matrix([[f"{v:.6g}" for v in r] for r in rep["jacobian"]]))
    if "jacobian_note" in rep:
        out.append(f"  note: {rep['jacobian_note']}")
    if "model" in rep:
        out.append("kinematic model:")
        out.extend("  " + t for t in rep["model"]["text"])
    if latex and "latex" in rep:
        out.append("LaTeX:")
        for k, v in rep["latex"].items():
            out.append(f"  {k}: {v}")
    return "\n".join(out)
