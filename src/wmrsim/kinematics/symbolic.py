"""Exact symbolic kinematics in SymPy: the same rows as :mod:`wmrsim.kinematics`, kept exact.

Numbers written in the robot file stay exact (``2*pi/5`` stays ``2*pi/5``); symbols (``R``,
``r``) stay symbolic; steering coordinates are symbols ``beta_<group>``. For Guide 1's
5-wheel omni robot :func:`jacobian` gives ``r*[[0, 2*sin(2*pi/5)/5, ...], ...]`` and
:func:`world_jacobian` Guide 1's eq. 12 exactly.

>>> from wmrsim.kinematics import robot_from_dict
>>> omni = robot_from_dict({"wheels": [
...     {"name": str(i + 1), "type": "swedish", "alpha": f"2*pi*{i}/3", "l": "R", "r": "r"}
...     for i in range(3)]})
>>> jacobian(omni)[2, 0]
-r/(3*R)
"""

from __future__ import annotations

import sympy as sp

from . import constraints as _constraints
from .robot import Robot

__all__ = ["SYMPY", "exact_table", "float_table", "inexact_entry", "steering_symbols",
           "constraints", "jacobian", "float_jacobian", "world_jacobian", "exact_pinv",
           "display_form", "latex", "theta"]

theta = sp.Symbol("theta", real=True)


class _SympyNamespace:
    """The array namespace of :mod:`wmrsim.kinematics.constraints` in SymPy: the functions the
    constraint rows use, and how rows become matrices."""

    sin, cos, tan, arctan = staticmethod(sp.sin), staticmethod(sp.cos), staticmethod(sp.tan), \
        staticmethod(sp.atan)

    @staticmethod
    def matrix_from_rows(rows):
        return sp.Matrix(rows)

    @staticmethod
    def vector_from_items(items):
        return list(items)


#: Pass as ``xp`` (with ``table=exact_table(robot)``) to the builders of
#: :mod:`wmrsim.kinematics.constraints` to get exact SymPy matrices.
SYMPY = _SympyNamespace()


def exact_table(robot: Robot) -> dict:
    """Wheel table as exact SymPy expressions (symbols kept; no parameter values substituted):
    the columns ``alpha, beta, l, r, gamma, d`` (lists, one entry per wheel) and
    ``wheelbases`` (Ackermann steering group name → its exact wheelbase)."""
    cols: dict = {k: [] for k in ("alpha", "beta", "l", "r", "gamma", "d")}
    for w in robot.wheels:
        for k in ("alpha", "beta", "l", "r"):
            cols[k].append(getattr(w, k).exact)
        cols["gamma"].append(w.gamma_q.exact)
        d = getattr(w, "d", None)
        cols["d"].append(d.exact if d is not None else sp.Integer(0))
    cols["wheelbases"] = {g.name: g.wheelbase.exact for g in robot.groups
                          if g.wheelbase is not None}
    return cols


def _trig_args(robot: Robot, tab: dict) -> list[tuple[str, str, sp.Expr]]:
    """(wheel, what, angle) for every angle whose sine/cosine enters the constraint rows."""
    out = []
    for w, al, be, ga in zip(robot.wheels, tab["alpha"], tab["beta"], tab["gamma"]):
        out += [(w.name, "alpha", al), (w.name, "beta", be), (w.name, "gamma", ga),
                (w.name, "alpha + beta + gamma", al + be + ga), (w.name, "beta + gamma", be + ga),
                (w.name, "alpha + beta", al + be)]
    return out


def _algebraic_trig(a: sp.Expr) -> bool:
    """True when sin and cos of the angle ``a`` are algebraic over the symbols: every numeric
    trigonometric argument left after ``expand_trig`` is a rational multiple of π
    (``2*pi/5``, ``atan(4/5) + pi/4`` are; the decimal ``0.6747409422235527`` is not)."""
    for f in (sp.sin(a), sp.cos(a)):
        e = sp.expand_trig(f)
        for t in e.atoms(sp.sin, sp.cos, sp.tan):
            arg = t.args[0]
            num = arg.as_independent(*arg.free_symbols, as_Add=True)[0] if arg.free_symbols \
                else arg
            if num != 0 and not (num / sp.pi).is_Rational:
                return False
    return True


def inexact_entry(robot: Robot) -> str | None:
    """``None`` when exact algebra is cheap for the table — every angle of the rows has
    algebraic sine and cosine (rational multiples of π, ``atan2`` of rationals or symbols, ...)
    — else a phrase naming the first angle that does not (a decimal like ``0.3`` rad, whose
    sine is transcendental: the exact pseudo-inverse then grows without bound)."""
    tab = exact_table(robot)
    for name, what, a in _trig_args(robot, tab):
        if not _algebraic_trig(a):
            w = next(w for w in robot.wheels if w.name == name)
            shown = getattr(w, "gamma_q" if what == "gamma" else what).text if what in (
                "alpha", "beta", "gamma") else (f"{float(a):.6g}" if a.is_number else str(a))
            return (f"wheel {name!r}: {what} = {shown} is not a "
                    "rational multiple of pi (nor an inverse trigonometric function of exact "
                    "numbers)")
    return None


def float_table(robot: Robot) -> dict:
    """:func:`exact_table` with every number as a 15-digit ``sympy.Float`` (``sin(0.3)`` →
    ``0.295520206661340``); symbols are kept."""
    tab = exact_table(robot)
    out = {k: [sp.sympify(e).evalf(15) for e in v] for k, v in tab.items() if k != "wheelbases"}
    out["wheelbases"] = {k: sp.sympify(v).evalf(15) for k, v in tab["wheelbases"].items()}
    return out


def chop(e, tol: float = 1e-12):
    """``e`` (expression or matrix) with every ``Float`` of magnitude < ``tol`` set to 0 — the
    round-off left by floating-point cancellation (``cos(pi/2)`` in floats is 6e-17)."""
    if isinstance(e, sp.MatrixBase):
        return e.applyfunc(lambda x: chop(x, tol))
    e = sp.sympify(e)
    small = {f: sp.Integer(0) for f in e.atoms(sp.Float) if abs(f) < tol}
    return e.xreplace(small) if small else e


def float_jacobian(robot: Robot, steer=None) -> sp.Matrix:
    """Forward Jacobian J (3 × n_driven) in floating point with the symbols kept:
    ``J = (AᵀA)⁻¹ Aᵀ B``, ``A = [J1_d; C1]``, ``B = [diag(r_d); 0]`` from
    :func:`float_table` (LU solve, no simplification), round-off below 1e-12 chopped. For a
    table without free symbols it equals :func:`wmrsim.kinematics.forward_jacobian` to
    round-off. Raises :class:`ValueError` if ``A`` is rank deficient."""
    s = list(steer) if steer is not None else steering_symbols(robot)
    c = _constraints.constraint_matrices(robot, s, xp=SYMPY, table=float_table(robot))
    idx = [i for i, d in enumerate(c.driven) if d]
    A = sp.Matrix.vstack(*[c.J1[i, :] for i in idx], *( [c.C1] if c.C1.rows else []))
    B = sp.diag(*[c.J2[i] for i in idx])
    if c.C1.rows:
        B = sp.Matrix.vstack(B, sp.zeros(c.C1.rows, len(idx)))
    A, B = chop(A), chop(B)
    AtA = chop((A.T * A).applyfunc(sp.expand))
    J = AtA.LUsolve(A.T * B)
    return J.applyfunc(lambda e: chop(sp.expand(sp.cancel(e)) if e.free_symbols else e))


def steering_symbols(robot: Robot) -> list[sp.Symbol]:
    """One real symbol ``beta_<group>`` per steering group (rad)."""
    return [sp.Symbol(f"beta_{g.name}", real=True) for g in robot.groups]


def constraints(robot: Robot, steer=None, numeric: bool = False):
    """Exact ``J1, J2, C1`` (:class:`~wmrsim.kinematics.Constraints` of SymPy matrices).

    ``steer``: SymPy expressions per group (default: the symbols of :func:`steering_symbols`).
    ``numeric``: substitute the robot's parameter values.
    """
    s = list(steer) if steer is not None else steering_symbols(robot)
    c = _constraints.constraint_matrices(robot, s, xp=SYMPY, table=exact_table(robot))
    if numeric:
        rep = _param_subs(robot)
        c = _constraints.Constraints(c.J1.subs(rep), [sp.sympify(x).subs(rep) for x in c.J2],
                                   c.C1.subs(rep), c.C1f.subs(rep), c.C1s.subs(rep), c.driven)
    return c


def _param_subs(robot: Robot) -> dict:
    # Parameter values enter as the exact decimals they print as (0.2 -> 1/5), never as a
    # numerical guess (nsimplify would turn 0.7071067811865476 into sqrt(2)/2).
    return {sp.Symbol(k, positive=True): sp.Rational(repr(float(v)))
            for k, v in robot.parameters.items()}


def exact_pinv(A: sp.Matrix) -> sp.Matrix:
    """Moore–Penrose pseudo-inverse, exact: ``(AᵀA)⁻¹Aᵀ`` at full column rank, else SymPy's.

    Trigonometric functions of symbolic angles in ``A`` are expanded
    (``cos(atan(b/a) + pi/4)`` becomes
    ``(a − b)/(√2 √(a²+b²))``) and numeric coefficients of ``AᵀA`` that are rational numbers in
    disguise (e.g. ``sin(pi/7)**2 + sin(4*pi/21)**2 + sin(10*pi/21)**2 = 3/2``, which
    ``simplify`` does not see) are replaced by that rational after an exact check; the
    inverse is the adjugate over the determinant, normalised with ``cancel`` (rational-function
    arithmetic, no general ``simplify``: a tenth of the time for the same result).
    """
    A = A.applyfunc(_expand_symbolic_trig)
    AtA = (A.T * A).applyfunc(_rational_coefficients).applyfunc(sp.cancel)
    if AtA.shape[0] == A.cols and _nonzero(sp.cancel(AtA.det(method="berkowitz"))):
        return (AtA.inv(method="ADJ").applyfunc(sp.cancel) * A.T).applyfunc(sp.cancel)
    return sp.simplify(A.pinv())


def _expand_symbolic_trig(e: sp.Expr) -> sp.Expr:
    """``expand_trig`` of the sines and cosines whose argument has free symbols (numeric ones,
    ``sin(3/5)``, are left as they are)."""
    return sp.sympify(e).replace(
        lambda t: isinstance(t, (sp.sin, sp.cos, sp.tan)) and bool(t.args[0].free_symbols),
        sp.expand_trig)


def _nonzero(d: sp.Expr) -> bool:
    """True when the expression ``d`` is not identically zero: a clear non-zero value at
    generic positive values of its symbols settles it; otherwise ``simplify`` decides."""
    if d == 0:
        return False
    syms = sorted(d.free_symbols, key=str)
    vals = {x: sp.Rational(37 + 11 * k, 53 + 7 * k) for k, x in enumerate(syms)}
    try:
        v = complex(sp.N(d.subs(vals), 30))
    except (TypeError, ValueError):
        v = 0
    if abs(v) > 1e-12:
        return True
    return sp.simplify(d) != 0


def _rational_coefficients(e: sp.Expr) -> sp.Expr:
    """``e`` with each numeric coefficient (per symbolic monomial) that equals a rational number
    replaced by it; found at 50 digits, then proved with :func:`_is_zero`. Value unchanged."""
    e = sp.expand(e)
    groups: dict[sp.Expr, sp.Expr] = {}
    for t in sp.Add.make_args(e):
        c, rest = t.as_independent(*t.free_symbols, as_Add=False)
        groups[rest] = groups.get(rest, sp.Integer(0)) + c
    out = []
    for rest, c in groups.items():
        if c.is_number and not c.is_Rational and c.is_extended_real:
            from fractions import Fraction

            v = sp.N(c, 50)
            fr = Fraction(float(v)).limit_denominator(10**6)
            q = sp.Rational(fr.numerator, fr.denominator)
            if abs(v - q) < 1e-40 * max(1, abs(q)) and _is_zero(c - q):
                c = q
        out.append(c * rest)
    return sp.Add(*out)


def jacobian(robot: Robot, steer=None, numeric: bool = False) -> sp.Matrix:
    """Exact forward Jacobian J (3 × n_driven): ``ξ̇_R = J φ̇``, ``J = pinv([J1_d; C1])
    [diag(r_d); 0]`` (Guide 1's eq. 7, ``J = A# B``), by :func:`exact_pinv`."""
    c = constraints(robot, steer)
    idx = [i for i, d in enumerate(c.driven) if d]
    rows = [c.J1[i, :] for i in idx]
    A = sp.Matrix.vstack(*rows, c.C1) if c.C1.rows else sp.Matrix.vstack(*rows)
    B = sp.diag(*[c.J2[i] for i in idx])
    if c.C1.rows:
        B = sp.Matrix.vstack(B, sp.zeros(c.C1.rows, len(idx)))
    J = exact_pinv(A) * B
    if numeric:
        J = J.subs(_param_subs(robot))
    # rational=True: only Floats become Rationals. A plain nsimplify guesses a closed form for
    # numeric entries from 15 digits (cos(3/10) -> 2**(20/137)*3**(555/959)*...), i.e. a
    # different number.
    return J.applyfunc(lambda e: sp.factor(sp.nsimplify(
        sp.simplify(e) if _transcendental_trig(e) else sp.cancel(e), rational=True)))


def _transcendental_trig(e: sp.Expr) -> bool:
    """True when ``e`` has a sine/cosine of a number that is not a rational multiple of π
    (``sin(3/10)``): only ``simplify`` combines those (``2 sin(x) cos(x)`` → ``sin(2x)``)."""
    return any(not t.args[0].free_symbols and not (t.args[0] / sp.pi).is_Rational
               for t in sp.sympify(e).atoms(sp.sin, sp.cos, sp.tan))


def world_jacobian(robot: Robot, steer=None, numeric: bool = False) -> sp.Matrix:
    """Exact world-frame Jacobian ``R(θ)ᵀ J`` (3 × n_driven), Guide 1's eq. 12 (transposed
    there)."""
    c, s = sp.cos(theta), sp.sin(theta)
    Rt = sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return (Rt * jacobian(robot, steer, numeric)).applyfunc(sp.simplify)


def latex(expr) -> str:
    """LaTeX of a SymPy expression or matrix (``bmatrix``)."""
    return sp.latex(expr, mat_delim="", mat_str="bmatrix")


# -- display -------------------------------------------------------------------------------------
def display_form(expr, robot: Robot, max_multiple: int = 4):
    """Rewrite numeric irrational coefficients as ``q·sin(a)`` / ``q·cos(a)``, value unchanged.

    SymPy evaluates ``sin(2*pi/5)`` to ``sqrt(2)*sqrt(sqrt(5) + 5)/4``, so the exact Jacobian of
    Guide 1's 5-wheel omni robot prints with nested radicals. ``display_form`` finds, for every
    numeric irrational coefficient ``c`` (grouped per symbolic factor), a rational ``q`` and an
    angle ``a`` of the wheel table with ``c = q·sin(a)`` or ``c = q·cos(a)`` **exactly** (checked
    with a minimal polynomial, or ``simplify`` for transcendental angles), and writes it with the
    trigonometric function kept unevaluated (``sympy.sin(a, evaluate=False)``).

    Candidate angles, in order of preference: ``α_i + β_i + γ_i``, ``α_i + β_i``, ``α_i``,
    ``β_i + γ_i``, ``β_i``, ``γ_i`` of each wheel (table order, numeric entries only), then their
    multiples ``k·a`` for ``k = 2..max_multiple`` (reduced to [0, 2π) when a rational multiple
    of π). A table angle is preferred to a multiple, then a positive ``q``, then table order.
    Coefficients without such a form, rational multiples of π and of √2 (``-sqrt(2)/2`` reads
    better than ``sin(-pi/4)``) are left as they are. Sines and cosines of angles made of
    inverse trigonometric functions of symbols (``alpha = "atan2(b, a)"``) are first expanded
    to algebraic form and factored.

    Parameters
    ----------
    expr: sympy expression or matrix (any shape)
    robot: Robot whose wheel table provides the angles.

    Returns
    -------
    The same type and shape; ``display_form(e, robot).doit()`` equals ``e`` exactly.

    >>> from wmrsim.kinematics import robot_from_dict
    >>> omni5 = robot_from_dict({"wheels": [
    ...     {"name": str(i + 1), "type": "swedish", "alpha": f"2*pi*{i}/5", "l": "R", "r": "r"}
    ...     for i in range(5)]})
    >>> J = jacobian(omni5)
    >>> J[0, 1]
    sqrt(2)*r*sqrt(sqrt(5) + 5)/10
    >>> display_form(J, omni5)[0, 1]
    2*r*sin(2*pi/5)/5
    """
    angles = _display_angles(robot, max_multiple)
    cache: dict = {}
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: _display(_resolve_inverse_trig(e), angles, cache))
    return _display(_resolve_inverse_trig(expr), angles, cache)


def _resolve_inverse_trig(e) -> sp.Expr:
    """Sines and cosines of angles built from inverse trigonometric functions of the table's
    symbols (``cos(atan(b/a) + pi/4)``, from ``alpha = "atan2(b, a)"``) expanded into algebraic
    form and factored (``-sqrt(a**2 + b**2)*cos(atan(b/a) + pi/4)`` → ``sqrt(2)*(b - a)/2``);
    steering angles (``beta_*``) are left alone. Value unchanged."""
    e = sp.sympify(e)

    def target(t):
        if not isinstance(t, (sp.sin, sp.cos)):
            return False
        arg = t.args[0]
        return (arg.has(sp.atan, sp.asin, sp.acos, sp.atan2)
                and not any(str(x).startswith("beta_") for x in arg.free_symbols))

    if not e.has(sp.atan, sp.asin, sp.acos, sp.atan2):
        return e
    out = e.replace(target, sp.expand_trig)
    return sp.factor(sp.cancel(out)) if out != e else e


def _display_angles(robot: Robot, max_multiple: int) -> list[tuple[int, sp.Expr]]:
    """Candidate angles ``(k, k·a)`` from the exact table, without duplicates mod 2π."""
    tab = exact_table(robot)
    base: list[sp.Expr] = []
    for al, be, ga in zip(tab["alpha"], tab["beta"], tab["gamma"]):
        base += [al + be + ga, al + be, al, be + ga, be, ga]
    out: list[tuple[int, sp.Expr]] = []
    seen: set[float] = set()
    two_pi = 2 * sp.pi
    for k in range(1, max_multiple + 1):
        for a in base:
            if a.free_symbols or a == 0:
                continue
            ka = sp.Integer(k) * a
            if k > 1 and (ka / sp.pi).is_Rational:
                ka = ka - two_pi * sp.floor(ka / two_pi)
            key = round(float(ka % two_pi), 12) % round(float(two_pi), 12)
            if key in seen:
                continue
            seen.add(key)
            out.append((k, ka))
    return out


def _display(e: sp.Expr, angles, cache) -> sp.Expr:
    if e.is_number:
        return _as_trig(e, angles, cache)
    if e.is_Add:
        groups: dict[sp.Expr, sp.Expr] = {}
        for t in e.args:
            c, rest = t.as_independent(*t.free_symbols, as_Add=False)
            groups[rest] = groups.get(rest, sp.Integer(0)) + c
        return sp.Add(*[_as_trig(c, angles, cache) * _display(rest, angles, cache)
                        for rest, c in groups.items()])
    if e.is_Mul:
        c, rest = e.as_independent(*e.free_symbols, as_Add=False)
        factors = list(sp.Mul.make_args(rest))
        if c.is_Rational and c != 1:
            # r*(a*sin(θ) + b*cos(θ))/10: move 1/10 into the sum so that a/10, b/10 are matched.
            for i, f in enumerate(factors):
                if f.is_Add and any(not t.as_independent(*t.free_symbols, as_Add=False)[0]
                                    .is_Rational for t in f.args):
                    factors[i], c = c * f, sp.Integer(1)
                    break
        return _as_trig(c, angles, cache) * sp.Mul(
            *[_display(f, angles, cache) for f in factors])
    if e.is_Atom or not e.args:
        return e
    return e.func(*[_display(a, angles, cache) for a in e.args])


def _as_trig(c: sp.Expr, angles, cache) -> sp.Expr:
    """``q·f(a)`` (f unevaluated) equal to the number ``c``, or ``c`` itself."""
    if (c.is_Rational or c == 0 or c.is_extended_real is not True
            or (c / sp.pi).is_Rational or not c.is_number or (c / sp.sqrt(2)).is_Rational):
        return c
    if c in cache:
        return cache[c]
    from fractions import Fraction

    cv = sp.N(c, 40)
    best = None
    for order, (k, a) in enumerate(angles):
        for f in (sp.sin, sp.cos):
            fv = sp.N(f(a), 40)
            if abs(fv) < 1e-30:
                continue
            ratio = cv / fv
            fr = Fraction(float(ratio)).limit_denominator(1000)
            q = sp.Rational(fr.numerator, fr.denominator)
            if q == 0 or abs(ratio - q) > 1e-30 * max(1, abs(ratio)):
                continue
            key = (k > 1, bool(q < 0), order)
            if best is not None and key >= best[0]:
                continue
            if _is_zero(c - q * f(a)):
                best = (key, q * f(a, evaluate=False))
        if best is not None and best[0][:2] == (False, False):
            break
    out = best[1] if best is not None else c
    cache[c] = out
    return out


def _is_zero(d: sp.Expr) -> bool:
    """Exact test that the number ``d`` is zero."""
    from sympy.polys.polyerrors import NotAlgebraic

    d = sp.expand(d)
    if d == 0:
        return True
    x = sp.Dummy("x")
    try:
        return sp.minimal_polynomial(d, x) == x
    except (NotAlgebraic, NotImplementedError, ValueError):
        return sp.simplify(d) == 0
