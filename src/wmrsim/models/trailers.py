"""Tractor with N trailers: the generalized N-trailer kinematics (docs/physics.md §2; Guide 1's
problem 3).

Segment 0 is the tractor, a unicycle at its axle midpoint P_0 driven by ``u0 = (ω0, v0)``
(optionally a skid-steer with ICR offset ``x_icr``). Segment i = 1…N is a one-axle trailer: its
hitch H_i lies ``Lh_i`` **behind** the axle midpoint of segment i−1 (``Lh_i > 0`` behind, ``< 0``
in front, ``= 0`` on-axle) and its axle midpoint P_i lies ``L_i > 0`` behind H_i. With
``t(θ) = (cos θ, sin θ)``, ``n(θ) = (−sin θ, cos θ)`` and the joint angle ``β_i = θ_{i−1} − θ_i``::

    [ω_i; v_i] = J_i(β_i) [ω_{i−1}; v_{i−1}],
    J_i(β) = [[−(Lh_i/L_i) cos β,  sin β / L_i],
              [  Lh_i sin β,       cos β      ]]
    θ̇_i = ω_i,      Ṗ_N = v_N t(θ_N),
    P_{i−1} = P_i + L_i t(θ_i) + Lh_i t(θ_{i−1})              (the holonomic chain)
    H_i = P_{i−1} − Lh_i t(θ_{i−1}) = P_i + L_i t(θ_i)

State, in Guide 1's order (eq. 14): ``q = (x_N, y_N, θ_N, θ_{N−1}, …, θ_0)``, ``q̇ = S(q) u0``;
inputs ``(omega_0, v_0)`` in that order. Derived columns: the other axle midpoints ``x_i, y_i``
(i < N), joint angles ``beta_i`` (wrapped to (−π, π]), segment speeds ``v_i``, ``omega_i`` and
hitch points ``xh_i, yh_i`` (i ≥ 1), so every ``x_i, y_i, theta_i`` is a trajectory column.

Skid-steer tractor (docs/physics.md §3): with ICR offset ``x_icr`` its axle midpoint has the lateral
velocity ``v_y = −x_icr ω0``, so ``Ṗ_0 = v0 t(θ0) − x_icr ω0 n(θ0)`` and the first hitch moves
with ``Ḣ_1 = Ṗ_0 − Lh_1 ω0 n(θ0) = v0 t(θ0) − (Lh_1 + x_icr) ω0 n(θ0)``. Projecting on the
trailer's axes (``t(θ_{0})·n(θ_1) = sin β_1``, ``n(θ_0)·n(θ_1) = cos β_1``) gives J_1 with
``Lh_1`` replaced by ``Lh_1 + x_icr``: the point ``Q = P_0 + x_icr t(θ0)`` moves like a unicycle
and the hitch sits ``Lh_1 + x_icr`` behind it. Every trailer after the first is unchanged.

The joint recurrence runs as one ``jax.lax.scan`` over the segments: cost linear in N per
right-hand-side evaluation, compile time independent of N. Positions come from the chain
formula with a reversed cumulative sum (no loop). ``N`` and the jackknife settings are
structure (the hash key); ``L``, ``Lh`` and ``x_icr`` are parameters, so new values reuse the
compiled simulation.

Jackknife: one combined event function ``limit − max_i |β_i|`` named ``"jackknife"`` stops the
run where any joint reaches the limit (default π/2); the message and :meth:`Trailers.report`
name the joint (the one with the largest |β_i| at the event), the time and every segment's
pose. One event for all joints keeps compile time independent of N (one event function per
joint would trace the event N times).

Feasibility of a constant turn: :func:`steady_turn` (in the report checked against the jackknife
limit: a steady state beyond it is not reachable); :func:`min_turn_radius`.

Example (Guide 1's Table III on Guide 1's circle, R = 2 m)::

    >>> st = steady_turn([0.66, 0.66], [0.2, 0.2], omega0=0.25, v0=0.5)
    >>> [round(r, 4) for r in st.R], st.exists, st.stable
    ([2.0, 1.8985, 1.7913], True, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx
import numpy as np
from jax.typing import ArrayLike

from ..angles import wrap_angle
from ..errors import InputError
from .base import Model
from .trailer_turns import SteadyTurn, chain_positions, min_turn_radius, steady_turn

__all__ = ["Trailers", "TrailerParams", "GUIDE_L", "GUIDE_LH"]

#: Guide 1's Table III (trailers 1 and 2): the default lengths of every trailer [m].
GUIDE_L, GUIDE_LH = 0.66, 0.2
#: Chains up to this many trailers have their velocity recursion written out (see _chain).
_UNROLL_MAX = 16


def _wrap(a):
    """:func:`wrap_angle` in jax (arithmetic only: no transcendental per element)."""
    import jax.numpy as jnp

    return jnp.pi - jnp.mod(jnp.pi - a, 2 * jnp.pi)


class TrailerParams(eqx.Module):
    """Numbers of a tractor–trailer chain (a pytree: new values do not recompile).

    Attributes
    ----------
    L: (N,) trailer lengths hitch → axle midpoint [m], each > 0.
    Lh: (N,) hitch offsets [m]: H_i lies ``Lh_i`` behind the axle midpoint of segment i−1
        (``> 0`` behind, ``< 0`` in front, ``0`` on-axle).
    x_icr: ICR offset of a skid-steer tractor [m] (its lateral velocity is ``−x_icr ω0``);
        0 for a differential-drive tractor.
    """

    L: ArrayLike
    Lh: ArrayLike
    x_icr: ArrayLike = 0.0


def _seg_noun(i: int) -> str:
    return "the tractor" if i == 0 else f"trailer {i}"


@dataclass(frozen=True, eq=False)
class Trailers(Model):
    """Tractor with ``n`` trailers (see module docstring).

    Parameters
    ----------
    n: number of trailers N ≥ 0 (structure).
    jackknife: stop the run when a joint reaches ``jackknife_limit`` (structure).
    jackknife_limit: the limit on |β_i| [rad], in (0, π) (structure; default π/2).

    :meth:`default_params`: Guide 1's Table III lengths for every trailer (L_i = 0.66 m,
    Lh_i = 0.2 m) and x_icr = 0.
    """

    n: int = 2
    jackknife: bool = True
    jackknife_limit: float = math.pi / 2

    name: ClassVar[str] = "trailers"
    description: ClassVar[str] = ("tractor with N on/off-axle trailers (N-trailer kinematics); "
                                  "inputs omega_0 [rad/s], v_0 [m/s]")

    def __post_init__(self):
        if isinstance(self.n, bool) or not isinstance(self.n, int | np.integer) or self.n < 0:
            raise InputError(f"n = {self.n!r}; expected a number of trailers ≥ 0", "n")
        object.__setattr__(self, "n", int(self.n))
        lim = float(self.jackknife_limit)
        if not (0 < lim < math.pi):
            raise InputError(f"jackknife_limit = {lim!r}; expected an angle in (0, π) rad",
                             "jackknife_limit")
        object.__setattr__(self, "jackknife_limit", lim)
        object.__setattr__(self, "jackknife", bool(self.jackknife))

    # -- structure ------------------------------------------------------------------------
    def structure_key(self):
        return ("trailers", self.n, self.jackknife and self.n > 0,
                self.jackknife_limit if self.jackknife else None)

    def __hash__(self):
        return hash(self.structure_key())

    def __eq__(self, other):
        return isinstance(other, Trailers) and self.structure_key() == other.structure_key()

    @property
    def pose_names(self):
        n = self.n
        return (f"x_{n}", f"y_{n}", f"theta_{n}")

    @property
    def state_names(self):
        n = self.n
        return (f"x_{n}", f"y_{n}") + tuple(f"theta_{i}" for i in range(n, -1, -1))

    @property
    def state_units(self):
        return ("m", "m") + ("rad",) * (self.n + 1)

    input_names = ("omega_0", "v_0")
    input_units = ("rad/s", "m/s")

    @property
    def derived_names(self):
        n = self.n
        r, s = range(n), range(1, n + 1)
        return (tuple(f"x_{i}" for i in r) + tuple(f"y_{i}" for i in r)
                + tuple(f"beta_{i}" for i in s) + tuple(f"v_{i}" for i in s)
                + tuple(f"omega_{i}" for i in s) + tuple(f"xh_{i}" for i in s)
                + tuple(f"yh_{i}" for i in s))

    @property
    def derived_units(self):
        n = self.n
        return ("m",) * (2 * n) + ("rad",) * n + ("m/s",) * n + ("rad/s",) * n + ("m",) * (2 * n)

    @property
    def event_names(self):
        return ("jackknife",) if (self.jackknife and self.n > 0) else ()

    # -- parameters -----------------------------------------------------------------------
    def default_params(self):
        return TrailerParams(np.full(self.n, GUIDE_L), np.full(self.n, GUIDE_LH), 0.0)

    def validate_params(self, p) -> None:
        """``L`` (N,) finite and > 0, ``Lh`` (N,) finite, ``x_icr`` finite; InputError naming
        ``params.L`` / ``params.Lh`` / ``params.x_icr``."""
        n = self.n
        for k in ("L", "Lh"):
            a = np.asarray(getattr(p, k), dtype=float)
            if a.shape != (n,):
                raise InputError(f"{k} has shape {a.shape}; the model has N = {n} trailers, "
                                 f"so expected ({n},) (one value per trailer)", f"params.{k}")
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise InputError(f"{k}[{bad[0]}] = {a[bad[0]]}; expected a finite length [m]",
                                 f"params.{k}")
            if k == "L" and np.any(a <= 0):
                i = int(np.flatnonzero(a <= 0)[0])
                raise InputError(f"L[{i}] = {a[i]:g} (trailer {i + 1}); every trailer length "
                                 "hitch → axle must be > 0 m", "params.L")
        xi = np.asarray(p.x_icr, dtype=float)
        if xi.shape != () or not np.isfinite(xi):
            raise InputError(f"x_icr = {p.x_icr!r}; expected one finite offset [m]",
                             "params.x_icr")

    def params_dict(self, params) -> dict:
        d = super().params_dict(params)
        d["N"] = self.n
        return d

    # -- kinematics (jax) -----------------------------------------------------------------
    def _chain(self, x, u, p, sc=None):
        """Headings θ_0…θ_N, joint angles β_1…β_N (unwrapped) and speeds ω, v (N+1,).

        ``sc``: ``(sin β, cos β)`` if the caller has them (saves 2N transcendentals)."""
        import jax
        import jax.numpy as jnp

        w0, v0 = u[0], u[1]
        th = x[2:][::-1]                                  # θ_0 … θ_N
        if self.n == 0:
            return th, th[:0], w0[None], v0[None]
        beta = th[:-1] - th[1:]
        s, c = (jnp.sin(beta), jnp.cos(beta)) if sc is None else sc
        L = jnp.asarray(p.L, dtype=th.dtype)
        lh = jnp.asarray(p.Lh, dtype=th.dtype).at[0].add(p.x_icr)   # skid-steer: Lh_1 + x_icr
        a, b, cc = -lh / L * c, s / L, lh * s             # J_i = [[a, b], [cc, c]]

        def step(carry, m):
            w, v = carry
            ai, bi, ci, di = m
            nxt = (ai * w + bi * v, ci * w + di * v)
            return nxt, nxt

        # written out for short chains (a loop inside the right-hand side costs each of the
        # solver's stages a nested loop: ≈ 1.8× the time per step at N = 2), rolled for long
        # ones (the compile time then does not grow with N)
        _, (ws, vs) = jax.lax.scan(step, (w0, v0), (a, b, cc, c),
                                   unroll=self.n if self.n <= _UNROLL_MAX else 1)
        return th, beta, jnp.concatenate([w0[None], ws]), jnp.concatenate([v0[None], vs])

    def rhs(self, t, x, u, p):
        """``q̇ = S(q) u0`` (Guide 1's eq. 14 for any N): (N+3,) in the state order."""
        import jax.numpy as jnp

        th, _, ws, vs = self._chain(x, u, p)
        vN, thN = vs[-1], th[-1]
        sN, cN = jnp.sin(thN), jnp.cos(thN)
        xd, yd = vN * cN, vN * sN
        if self.n == 0:  # the tractor's own lateral slip (skid-steer)
            xd = xd + p.x_icr * u[0] * sN
            yd = yd - p.x_icr * u[0] * cN
        return jnp.concatenate([jnp.stack([xd, yd]), ws[::-1]])

    def derived(self, t, x, u, p):
        """``(x_0…x_{N−1}, y_0…y_{N−1}, β_1…β_N, v_1…v_N, ω_1…ω_N, xh_1…xh_N, yh_1…yh_N)``:
        (7N,) [m, rad, m/s, rad/s, m]; positions by the chain formula
        ``P_j = P_N + Σ_{i>j} (L_i t(θ_i) + Lh_i t(θ_{i−1}))``, ``H_i = P_i + L_i t(θ_i)``."""
        import jax.numpy as jnp

        if self.n == 0:
            return jnp.zeros((0,), dtype=x.dtype)
        th = x[2:][::-1]
        sth, cth = jnp.sin(th), jnp.cos(th)
        # sin, cos of β_i = θ_{i−1} − θ_i from those of the headings (no more sin/cos calls)
        sb = sth[:-1] * cth[1:] - cth[:-1] * sth[1:]
        cb = cth[:-1] * cth[1:] + sth[:-1] * sth[1:]
        th, beta, ws, vs = self._chain(x, u, p, (sb, cb))
        L, Lh = jnp.asarray(p.L, dtype=x.dtype), jnp.asarray(p.Lh, dtype=x.dtype)
        # P_{i-1} − P_i = L_i t(θ_i) + Lh_i t(θ_{i-1});  P_j = P_N + Σ_{i>j} (…)
        dx = L * cth[1:] + Lh * cth[:-1]
        dy = L * sth[1:] + Lh * sth[:-1]
        px = x[0] + jnp.cumsum(dx[::-1])[::-1]            # P_0 … P_{N−1}
        py = x[1] + jnp.cumsum(dy[::-1])[::-1]
        px_all = jnp.concatenate([px, x[:1]])
        py_all = jnp.concatenate([py, x[1:2]])
        hx = px_all[1:] + L * cth[1:]                     # H_i = P_i + L_i t(θ_i)
        hy = py_all[1:] + L * sth[1:]
        return jnp.concatenate([px, py, _wrap(beta), vs[1:], ws[1:], hx, hy])

    def events(self, t, x, u, p):
        """``limit − max_i |β_i|`` (β wrapped to (−π, π]): one value, > 0 while no joint has
        reached the jackknife limit."""
        import jax.numpy as jnp

        if not self.event_names:
            return jnp.zeros((0,), dtype=x.dtype)
        th = x[2:][::-1]
        return (self.jackknife_limit - jnp.max(jnp.abs(_wrap(th[:-1] - th[1:]))))[None]

    def jackknife_joint(self, x) -> int:
        """The joint (1…N) with the largest |β_i| in state ``x`` (numpy, the model's order)."""
        th = np.asarray(x, dtype=float)[2:][::-1]
        return int(np.argmax(np.abs(wrap_angle(th[:-1] - th[1:])))) + 1

    def event_message(self, name: str, t: float, x) -> str:
        x = np.asarray(x, dtype=float)
        th = x[2:][::-1]
        k = self.jackknife_joint(x)
        b = float(wrap_angle(th[k - 1] - th[k]))
        n = self.n
        return (f"jackknife at joint {k} (between {_seg_noun(k - 1)} and trailer {k}): "
                f"|beta_{k}| = {abs(b):.4f} rad ({math.degrees(abs(b)):.1f}°) reached the limit "
                f"{self.jackknife_limit:.4f} rad; last trailer at (x_{n}, y_{n}) = "
                f"({x[0]:.4g}, {x[1]:.4g}) m, theta_{n} = {th[n]:.4g} rad; tractor heading "
                f"theta_0 = {th[0]:.4g} rad (every segment's pose: meta.json report.jackknife)")

    # -- results --------------------------------------------------------------------------
    def report(self, traj, params) -> dict:
        """For ``meta.json``: the chain, the steady turn for the (final) inputs with its
        feasibility and stability, the measured radii and joint angles at the end of the run
        when the input is a constant turn, and the jackknife (joint, time, poses)."""
        L = np.asarray(params.L, dtype=float)
        Lh = np.asarray(params.Lh, dtype=float)
        xi = float(params.x_icr)
        rep: dict = {"N": self.n, "L": L.tolist(), "Lh": Lh.tolist(), "x_icr": xi,
                     "min_turn_radius": min_turn_radius(L, Lh, xi),
                     "jackknife_limit": self.jackknife_limit if self.event_names else None}
        if traj.t.size == 0:
            return rep
        w = np.asarray(traj["omega_0"], dtype=float)
        v = np.asarray(traj["v_0"], dtype=float)
        constant = bool(np.ptp(w) == 0 and np.ptp(v) == 0)
        lim = self.jackknife_limit if self.event_names else None
        st = steady_turn(L, Lh, float(w[-1]), float(v[-1]), xi, limit=lim)
        rep["steady_turn"] = {"inputs": "constant" if constant else "final values",
                              **st.as_dict()}
        jack = any(e.get("name") == "jackknife" for e in traj.events)
        if constant and st.beyond_limit and not jack:
            rep["note"] = (f"{st.message}; this run ended at t = {float(traj.t[-1]):.4g} s "
                           "before reaching the limit")
        elif constant and jack and st.reachable:
            rep["steady_turn"]["message"] = st.message + (
                "; but this run's transient reached the jackknife limit before settling")
            rep["note"] = rep["steady_turn"]["message"]
        if constant and traj.status != "failed" and self.n > 0:
            rep["measured_at_end"] = _measured(traj, st, self.n)
        if traj.events:
            ev = traj.events[-1]
            x = np.array([ev["state"][k] for k in self.state_names])
            k = self.jackknife_joint(x)
            P, _ = chain_positions(x, L, Lh)
            th = x[2:][::-1]
            rep["jackknife"] = {
                "joint": k, "t": ev["t"],
                "beta": float(wrap_angle(th[k - 1] - th[k])),
                "limit": self.jackknife_limit,
                "poses": [{"segment": i, "x": float(P[i, 0]), "y": float(P[i, 1]),
                           "theta": float(th[i])} for i in range(self.n + 1)],
            }
        return rep


def _measured(traj, st: SteadyTurn, n: int) -> dict:
    """Radii v_i/ω_i, distances from the tractor's turn centre and joint angles at the end."""
    i = traj.t.size - 1
    v = np.array([traj[f"v_{k}"][i] for k in range(n + 1)])
    w = np.array([traj[f"omega_{k}"][i] for k in range(n + 1)])
    beta = np.array([traj[f"beta_{k}"][i] for k in range(1, n + 1)])
    out: dict = {"t": float(traj.t[i]),
                 "beta": beta.tolist(),
                 "radius_v_over_omega": [float(a / b) if b != 0 else None
                                         for a, b in zip(v, w)]}
    if st.kind == "turn" and st.exists:
        beta_ss = np.asarray(st.beta)
        out["beta_error"] = float(np.max(np.abs(wrap_angle(beta - beta_ss))))
        r = np.asarray(st.R[1:])
        meas = np.asarray([x for x in out["radius_v_over_omega"][1:]], dtype=float)
        out["radius_error"] = float(np.max(np.abs(meas - r)))
        out["settled"] = bool(out["beta_error"] < 1e-3)
    return out



