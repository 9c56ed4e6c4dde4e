"""The tractor–trailer chain in closed form: steady turns, turn radii, chain geometry.

Everything here is numpy, for a chain of ``N`` trailers with lengths ``L`` (N,) [m] and hitch
offsets ``Lh`` (N,) [m] (conventions of :mod:`wmrsim.models.trailers`; docs/physics.md §2.2):
:func:`steady_turn` (the analytic steady state under constant inputs, its
feasibility and stability), :func:`min_turn_radius`, :func:`chain_positions` and
:func:`chain_speeds` (from a state), :func:`state_from_tractor` (an initial state from the
tractor pose and the joint angles), and :func:`offtracking` (distance of a trailer from the
tractor's path). The model uses them for its report; plots and tests use them as references.

Example (Guide 1's Table III on Guide 1's circle, R = 2 m)::

    >>> st = steady_turn([0.66, 0.66], [0.2, 0.2], omega0=0.25, v0=0.5)
    >>> [round(r, 4) for r in st.R], st.exists, st.stable
    ([2.0, 1.8985, 1.7913], True, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["SteadyTurn", "steady_turn", "min_turn_radius", "chain_positions", "chain_speeds",
           "state_from_tractor", "offtracking"]


@dataclass(frozen=True)
class SteadyTurn:
    """The steady state of a chain under constant ``(ω0, v0)`` (docs/physics.md §2.2).

    Attributes
    ----------
    kind: ``"turn"`` (ω0 ≠ 0, v0 ≠ 0), ``"straight"`` (ω0 = 0), ``"spin"`` (v0 = 0, ω0 ≠ 0)
        or ``"rest"`` (both 0: every configuration stays put).
    R: (N+1,) signed radii [m] of the axle midpoints about the common ICR (positive: the ICR
        on the segment's left); ``R[0] = v0/ω0`` is the radius of the tractor's unicycle point
        Q (P_0 itself for x_icr = 0). ``inf`` on a straight line; ``nan`` from the first trailer
        with no equilibrium on.
    beta: (N,) steady joint angles [rad] (``nan`` where none exists).
    v: (N+1,) steady speeds v_i = ω0 R_i [m/s]; every ω_i = ω0.
    eigenvalues: (N,) of the linearised joint dynamics, ``λ_i = −v_i / L_i`` [1/s] (the
        Jacobian of β̇ in β is triangular: downstream joints do not act upstream).
    exists: whether every trailer has an equilibrium, i.e. R_{i−1}² + Lh_i² > L_i² for all i.
    first_infeasible: the first trailer (1…N) without one, or None.
    stable: every λ_i < 0 (forward motion); reversing gives λ_i > 0: jackknife. None where
        no equilibrium exists or at rest. This is the linear stability of the equilibrium
        only; whether the chain can get there is :attr:`reachable`.
    limit: the jackknife limit on |β_i| [rad] the steady state was checked against, or None.
    beyond_limit: joints (1…N) whose steady |β_i| ≥ ``limit``: the chain reaches the limit on
        its way there (|β_i| approaches the steady value monotonically from a straight start),
        so a run with the jackknife event stops — the steady state is not admissible.
    reachable: the chain settles into the steady state: it exists, is stable and within the
        limit (None at rest).
    R0_limit: for a turn with ``limit``: the smallest tractor radius |R_0| [m] whose steady
        joint angles are all within the limit (≥ ``R0_min``); None otherwise.
    message: the outcome in words.
    """

    kind: str
    omega0: float
    v0: float
    R: tuple[float, ...]
    beta: tuple[float, ...]
    v: tuple[float, ...]
    eigenvalues: tuple[float, ...]
    exists: bool
    first_infeasible: int | None
    stable: bool | None
    R0_min: float
    message: str
    limit: float | None = None
    beyond_limit: tuple[int, ...] = ()
    reachable: bool | None = None
    R0_limit: float | None = None

    def as_dict(self) -> dict:
        """JSON-ready (``inf``/``nan`` written as None)."""

        def clean(v):
            if isinstance(v, tuple):
                return [clean(e) for e in v]
            if isinstance(v, float) and not math.isfinite(v):
                return None
            return v

        return {k: clean(getattr(self, k)) for k in (
            "kind", "omega0", "v0", "R", "beta", "v", "eigenvalues", "exists",
            "first_infeasible", "stable", "reachable", "limit", "beyond_limit", "R0_limit",
            "R0_min", "message")}


def min_turn_radius(L, Lh, x_icr: float = 0.0) -> float:
    """Smallest tractor turn radius |R_0| [m] for which every trailer has a steady turn.

    From ``R_i² = R_0² + Σ_{k≤i} (Lh_k² − L_k²)`` (with ``Lh_1 + x_icr`` for the first
    trailer): ``R_0,min = sqrt(max(0, max_i Σ_{k≤i} (L_k² − Lh_k²)))``. An equilibrium needs
    ``|R_0| > R_0,min`` strictly. ``L``, ``Lh``: (N,) [m].

    >>> round(min_turn_radius([0.66, 0.66], [0.2, 0.2]), 4)
    0.8895
    """
    L, lh = _chain_arrays(L, Lh, x_icr)
    if L.size == 0:
        return 0.0
    need = np.cumsum(L**2 - lh**2)
    return float(math.sqrt(max(0.0, float(need.max()))))


def _chain_arrays(L, Lh, x_icr):
    L = np.atleast_1d(np.asarray(L, dtype=float))
    lh = np.atleast_1d(np.asarray(Lh, dtype=float)).copy()
    if L.shape != lh.shape or L.ndim != 1:
        raise InputError(f"L and Lh have shapes {L.shape}, {lh.shape}; expected two (N,) "
                         "arrays", "argument L, Lh")
    if not (np.all(np.isfinite(L)) and np.all(L > 0)):
        raise InputError(f"L = {L.tolist()}; every trailer length must be finite and > 0 m",
                         "argument L")
    if not (np.all(np.isfinite(lh)) and math.isfinite(float(x_icr))):
        raise InputError(f"Lh = {lh.tolist()}, x_icr = {x_icr!r}; expected finite offsets [m]",
                         "argument Lh")
    if lh.size:
        lh[0] += float(x_icr)
    return L, lh


def steady_turn(L, Lh, omega0: float, v0: float, x_icr: float = 0.0,
                limit: float | None = None) -> SteadyTurn:
    """Analytic steady state of a chain under constant inputs (docs/physics.md §2.2).

    ``L``, ``Lh``: (N,) [m]; ``omega0`` [rad/s], ``v0`` [m/s]; ``x_icr`` [m] (skid-steer: the
    first hitch is then ``Lh_1 + x_icr`` behind the tractor's unicycle point Q). ``limit``
    [rad]: the jackknife limit on |β_i| (the model's ``jackknife_limit``); a steady state with
    some |β_i| ≥ limit is reported as not reachable (``beyond_limit``, ``reachable``), with
    the radius ``R0_limit`` the tractor must exceed.

    With ``R_0 = v0/ω0`` every axle midpoint circles the common ICR with ω_i = ω0 and::

        R_i² = R_{i−1}² + Lh_i² − L_i²         (exists iff R_{i−1}² + Lh_i² > L_i²)
        sin β_i = (R_{i−1} L_i + Lh_i R_i) / (R_{i−1}² + Lh_i²)
        cos β_i = (R_{i−1} R_i − Lh_i L_i) / (R_{i−1}² + Lh_i²)

    from ``ω0 L_i = v_{i−1} sin β − Lh ω0 cos β`` and ``v_i = v_{i−1} cos β + Lh ω0 sin β``.
    Of the two roots ±R_i the physical one has v_i with the sign of v_{i−1} (when v_{i−1} = 0,
    spin in place, the trailer pulled forward: v_i > 0). Eigenvalues ``λ_i = −v_i/L_i``:
    stable when moving forward, unstable reversing. On a straight line (ω0 = 0) β_i = 0 and
    λ_i = −v0/L_i. Returns a :class:`SteadyTurn`; never raises for a turn that has no
    equilibrium (``exists`` is False and ``message`` says which trailer and why).

    >>> st = steady_turn([0.66], [0.2], omega0=-0.25, v0=-0.5)   # reversing on R = 2 m
    >>> round(st.R[1], 4), st.stable
    (1.8985, False)
    >>> st = steady_turn([0.66, 0.66], [0.2, 0.2], 0.5 / 0.9, 0.5, limit=math.pi / 2)
    >>> st.stable, st.reachable, st.beyond_limit, round(st.beta[1], 3), round(st.R0_limit, 4)
    (True, False, (2,), 1.667, 0.9117)
    """
    L, lh = _chain_arrays(L, Lh, x_icr)
    w0, v0 = float(omega0), float(v0)
    if not (math.isfinite(w0) and math.isfinite(v0)):
        raise InputError(f"(omega0, v0) = ({w0}, {v0}); expected finite inputs",
                         "argument omega0, v0")
    if limit is not None:
        limit = float(limit)
        if not 0 < limit < math.pi:
            raise InputError(f"limit = {limit!r}; expected an angle in (0, π) rad",
                             "argument limit")
    st = _steady_turn(L, lh, w0, v0)
    reachable = None if st.kind == "rest" else bool(st.exists and st.stable is not False)
    if limit is None or not st.exists or st.kind == "rest":
        return _replace(st, limit=limit, reachable=reachable)
    beyond = tuple(i + 1 for i, b in enumerate(st.beta) if abs(b) >= limit)
    r_lim = _limit_radius(L, lh, limit, st.R0_min) if st.kind == "turn" else None
    msg = st.message
    if beyond:
        worst = max(beyond, key=lambda i: abs(st.beta[i - 1]))
        msg = (f"steady {st.kind}: radii " + ", ".join(f"{r:.4g}" for r in st.R) + " m; not "
               f"reachable: the steady joint angle |beta_{worst}| = {abs(st.beta[worst - 1]):.4g}"
               f" rad is beyond the jackknife limit {limit:.4g} rad (joint(s) "
               f"{list(beyond)}), so the chain reaches the limit on its way there and the run "
               "stops with a jackknife"
               + (f"; the tractor's turn radius |R_0| must exceed {r_lim:.4g} m"
                  if r_lim is not None else "")
               + (" (the equilibrium itself is linearly stable)" if st.stable else ""))
        reachable = False
    return _replace(st, limit=limit, beyond_limit=beyond, reachable=reachable, R0_limit=r_lim,
                    message=msg)


def _replace(st: SteadyTurn, **kw) -> SteadyTurn:
    from dataclasses import replace

    return replace(st, **kw)


def _limit_radius(L, lh, limit: float, r0min: float) -> float:
    """Smallest |R_0| [m] above which every steady |β_i| < ``limit`` (``lh`` with x_icr).

    The steady angles depend on |R_0| only (a mirrored turn mirrors them) and fall to 0 as
    |R_0| → ∞; the last crossing is bracketed on a geometric grid from R0_min to 10⁴ times the
    chain length and refined by bisection to round-off.
    """
    def beyond(r0):
        st = _steady_turn(L, lh, 1.0, r0)
        return not st.exists or any(abs(b) >= limit for b in st.beta)

    lo = r0min * (1 + 1e-12) if r0min > 0 else 1e-9 * float(np.sum(L))
    grid = np.geomspace(lo, max(lo, 1e4 * float(np.sum(L + np.abs(lh)))), 400)
    bad = [beyond(r) for r in grid]
    if not any(bad):
        return float(r0min)
    k = max(i for i, b in enumerate(bad) if b)
    if k == len(grid) - 1:
        return math.inf
    a, b = float(grid[k]), float(grid[k + 1])
    for _ in range(200):
        m = 0.5 * (a + b)
        if m in (a, b):
            break
        a, b = (m, b) if beyond(m) else (a, m)
    return b


def _steady_turn(L, lh, w0: float, v0: float) -> SteadyTurn:
    """:func:`steady_turn` without the jackknife limit (``lh`` already includes x_icr)."""
    n = L.size
    r0min = min_turn_radius(L, lh, 0.0)
    if w0 == 0 and v0 == 0:
        return SteadyTurn("rest", w0, v0, (0.0,) * (n + 1), (math.nan,) * n, (0.0,) * (n + 1),
                          (0.0,) * n, True, None, None, r0min,
                          "no motion: every configuration stays where it is")
    if w0 == 0 or not math.isfinite(v0 / w0):  # |R_0| beyond a float: a straight line
        lam = tuple(float(-v0 / li) for li in L)
        stable = bool(v0 > 0) if n else None
        msg = ("straight line: steady joint angles 0, every segment at v0; "
               + ("stable (forward)" if v0 > 0 else "unstable (reversing: a jackknife)")
               if n else "straight line, no trailers")
        return SteadyTurn("straight", w0, v0, (math.inf,) * (n + 1), (0.0,) * n,
                          (v0,) * (n + 1), lam, True, None, stable, r0min, msg)
    R = [v0 / w0]
    beta, first, why = [], None, ""
    for i in range(n):
        r_prev = R[-1]
        # in units of the largest length, so that a huge radius (a tiny ω0) cannot overflow:
        # R_i²/s² = (R_{i−1}/s)² + (Lh_i/s)² − (L_i/s)²
        s = max(abs(r_prev), abs(float(lh[i])), float(L[i])) if math.isfinite(r_prev) else 1.0
        r_s, lh_s, l_s = r_prev / s, lh[i] / s, L[i] / s
        sq_s = (r_s - l_s) * (r_s + l_s) + lh_s * lh_s
        if not (math.isfinite(r_prev) and sq_s > 0):
            if first is None and math.isfinite(r_prev):
                first = i + 1
                why = (f"trailer {first} has no steady turn: R_{i}² + Lh_{i + 1}² − L_{i + 1}² "
                       f"= {sq_s * s * s:.4g} m² ≤ 0")
            R.append(math.nan)
            beta.append(math.nan)
            continue
        sgn = math.copysign(1.0, r_prev) if r_prev != 0 else math.copysign(1.0, w0)
        ri_s = sgn * math.sqrt(sq_s)
        den = r_s * r_s + lh_s * lh_s
        beta.append(math.atan2((r_s * l_s + lh_s * ri_s) / den,
                               (r_s * ri_s - lh_s * l_s) / den))
        R.append(ri_s * s)
    v = tuple(w0 * r for r in R)
    lam = tuple(float(-v[i + 1] / L[i]) for i in range(n))
    exists = first is None
    kind = "spin" if v0 == 0 else "turn"
    if not exists and kind == "spin":
        still = ("; with the hitch on the tractor's axle (Lh_1 + x_icr = 0) the trailers stand "
                 "still while beta_1 = beta_1(0) + omega0 t" if lh[0] == 0 else
                 "; the trailers are dragged round and the joint angles keep changing")
        msg = (f"spin in place: {why} (a steady spin needs |Lh_1 + x_icr| > L_1 and "
               f"R_(i-1)² + Lh_i² > L_i² down the chain){still}")
        stable = None
    elif not exists:
        msg = (f"{why}; the tractor's turn radius |R_0| = {abs(R[0]):.4g} m must exceed "
               f"{r0min:.4g} m for every trailer to settle (the chain will fold: expect a "
               "jackknife)")
        stable = None
    else:
        stable = bool(all(x < 0 for x in lam)) if n else None
        bad = [i + 1 for i, x in enumerate(lam) if x >= 0]
        msg = (f"steady {kind}: radii " + ", ".join(f"{r:.4g}" for r in R) + " m; "
               + ("stable" if stable or n == 0 else
                  f"unstable at joint(s) {bad} (reversing: the joint angles run away)"))
    return SteadyTurn(kind, w0, v0, tuple(float(r) for r in R), tuple(float(b) for b in beta),
                      v, lam, exists, first, stable, r0min, msg)


def chain_positions(x, L, Lh) -> tuple[np.ndarray, np.ndarray]:
    """Axle midpoints P_0…P_N and hitch points H_1…H_N from state(s) ``x`` (numpy).

    ``x``: (N+3,) or (n, N+3) in the model's order ``(x_N, y_N, θ_N, …, θ_0)``; ``L``, ``Lh``
    (N,) [m]. Returns ``(P, H)`` of shapes (…, N+1, 2) and (…, N, 2) [m], from
    ``P_{i−1} = P_i + L_i t(θ_i) + Lh_i t(θ_{i−1})`` and ``H_i = P_i + L_i t(θ_i)``.
    """
    x = np.asarray(x, dtype=float)
    L = np.asarray(L, dtype=float)
    Lh = np.asarray(Lh, dtype=float)
    th = x[..., 2:][..., ::-1]
    c, s = np.cos(th), np.sin(th)
    d = np.stack([L * c[..., 1:] + Lh * c[..., :-1], L * s[..., 1:] + Lh * s[..., :-1]], -1)
    tail = np.cumsum(d[..., ::-1, :], axis=-2)[..., ::-1, :]          # Σ_{i>j}
    pN = x[..., None, 0:2]
    P = np.concatenate([pN + tail, pN], axis=-2)
    H = P[..., 1:, :] + L[:, None] * np.stack([c[..., 1:], s[..., 1:]], -1)
    return P, H


def chain_speeds(x, omega0: float, v0: float, L, Lh, x_icr: float = 0.0):
    """Segment speeds ``(ω, v)``, each (N+1,), from one state by the recurrence
    ``[ω_i; v_i] = J_i(β_i)[ω_{i−1}; v_{i−1}]`` (numpy reference of the model's scan)."""
    x = np.asarray(x, dtype=float)
    L, lh = _chain_arrays(L, Lh, x_icr)
    th = x[2:][::-1]
    w, v = [float(omega0)], [float(v0)]
    for i in range(L.size):
        b = th[i] - th[i + 1]
        w.append(-lh[i] / L[i] * math.cos(b) * w[-1] + math.sin(b) / L[i] * v[-1])
        v.append(lh[i] * math.sin(b) * w[-2] + math.cos(b) * v[-1])
    return np.array(w), np.array(v)


def state_from_tractor(x0: float, y0: float, theta0: float, beta: Sequence[float], L, Lh
                       ) -> dict[str, float]:
    """Initial state (a mapping by state name) from the tractor pose and the joint angles.

    ``θ_i = θ_{i−1} − β_i`` and ``P_i = P_{i−1} − Lh_i t(θ_{i−1}) − L_i t(θ_i)``; ``beta`` (N,)
    [rad], ``L``, ``Lh`` (N,) [m]. Pass the result as ``x0`` to :func:`wmrsim.simulate`.

    >>> s = state_from_tractor(0.0, 0.0, 0.0, [0.0], [0.66], [0.2])
    >>> round(s["x_1"], 2), s["theta_1"]
    (-0.86, 0.0)
    """
    L = np.asarray(L, dtype=float)
    Lh = np.asarray(Lh, dtype=float)
    b = np.asarray(beta, dtype=float).reshape(-1)
    if not (L.shape == Lh.shape == b.shape):
        raise InputError(f"beta, L, Lh have shapes {b.shape}, {L.shape}, {Lh.shape}; expected "
                         "one value per trailer each", "argument beta")
    th = [float(theta0)]
    px, py = float(x0), float(y0)
    for i in range(b.size):
        px -= Lh[i] * math.cos(th[-1])
        py -= Lh[i] * math.sin(th[-1])
        th.append(th[-1] - float(b[i]))
        px -= L[i] * math.cos(th[-1])
        py -= L[i] * math.sin(th[-1])
    n = b.size
    out = {f"x_{n}": float(px), f"y_{n}": float(py)}
    out.update({f"theta_{i}": float(th[i]) for i in range(n, -1, -1)})
    return out


def offtracking(path_x, path_y, px, py, upto=None) -> np.ndarray:
    """Signed distance [m] of points ``(px, py)`` (m,) from the polyline ``(path_x, path_y)``
    (k,), positive to the left of the path's direction of travel.

    ``upto`` (m,) integers, optional: point j is measured against the first ``upto[j]``
    vertices of the path only — for the off-tracking of a trailer sampled at the same times
    as the tractor, ``upto = arange(1, k + 1)`` measures each trailer position against the path
    the tractor has driven so far. On a steady left turn (x_icr = 0) the off-tracking is
    ``R_0 − R_i > 0``: the trailer runs inside. Points whose nearest point of the (allowed)
    path is one of its ends, beyond it (a trailer that has not reached the tractor's path yet,
    or is ahead of it when reversing), are ``nan``.
    """
    ax, ay = np.asarray(path_x, float), np.asarray(path_y, float)
    qx, qy = np.asarray(px, float), np.asarray(py, float)
    out = np.full(qx.shape, np.nan)
    ok = np.isfinite(ax) & np.isfinite(ay)
    if upto is None:
        nv = np.full(qx.shape, int(ok.sum()))
    else:
        up = np.clip(np.asarray(upto, dtype=int), 0, ax.size)
        nv = np.where(up > 0, np.cumsum(ok)[np.maximum(up, 1) - 1], 0)
    ax, ay = ax[ok], ay[ok]
    if ax.size < 2:
        return out
    sx, sy = np.diff(ax), np.diff(ay)
    keep = (sx != 0) | (sy != 0)
    seg = np.flatnonzero(keep)                       # segment s joins vertices s, s + 1
    x0, y0, sx, sy = ax[:-1][keep], ay[:-1][keep], sx[keep], sy[keep]
    if x0.size == 0:
        return out
    l2 = sx**2 + sy**2
    chunk = max(1, 2_000_000 // x0.size)
    for a in range(0, qx.size, chunk):
        bx, by = qx[a:a + chunk, None], qy[a:a + chunk, None]
        allowed = seg[None, :] + 1 < nv[a:a + chunk, None]
        u = ((bx - x0) * sx + (by - y0) * sy) / l2
        uc = np.clip(u, 0.0, 1.0)
        dx, dy = bx - (x0 + uc * sx), by - (y0 + uc * sy)
        d2 = np.where(allowed & np.isfinite(dx) & np.isfinite(dy), dx**2 + dy**2, np.inf)
        j = np.argmin(d2, axis=1)
        r = np.arange(j.size)
        dist = np.sqrt(d2[r, j])
        side = np.sign(sx[j] * dy[r, j] - sy[j] * dx[r, j])
        val = np.where(side == 0, 1.0, side) * dist
        last = np.maximum(allowed.sum(axis=1) - 1, 0)   # the last allowed segment
        beyond = ((j == 0) & (u[r, 0] < 0)) | ((j == last) & (u[r, j] > 1))
        val[beyond | ~np.isfinite(dist)] = np.nan
        out[a:a + chunk] = val
    return out
