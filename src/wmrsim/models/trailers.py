"""Tractor with N trailers: the generalized N-trailer kinematics (physics.md §2; seed problem 3).

Segment 0 is the tractor, a unicycle at its axle midpoint P_0 driven by ``u0 = (ω0, v0)``
(optionally a skid-steer with ICR offset ``x_ICR``). Segment i = 1…N is a one-axle trailer: its
hitch H_i lies ``Lh_i`` **behind** the axle midpoint of segment i−1 (``Lh_i > 0`` behind, ``< 0``
in front, ``= 0`` on-axle) and its axle midpoint P_i lies ``L_i > 0`` behind H_i. With
``t(θ) = (cos θ, sin θ)``, ``n(θ) = (−sin θ, cos θ)`` and the joint angle ``β_i = θ_{i−1} − θ_i``::

    [ω_i; v_i] = J_i(β_i) [ω_{i−1}; v_{i−1}],
    J_i(β) = [[−(Lh_i/L_i) cos β,  sin β / L_i],
              [  Lh_i sin β,       cos β      ]]
    θ̇_i = ω_i,      Ṗ_N = v_N t(θ_N),
    P_{i−1} = P_i + L_i t(θ_i) + Lh_i t(θ_{i−1})              (the holonomic chain)
    H_i = P_{i−1} − Lh_i t(θ_{i−1}) = P_i + L_i t(θ_i)

State, in the seed's order (eq. 14): ``q = (x_N, y_N, θ_N, θ_{N−1}, …, θ_0)``, ``q̇ = S(q) u0``;
inputs ``(omega_0, v_0)`` in that order. Derived columns: the other axle midpoints ``x_i, y_i``
(i < N), joint angles ``beta_i`` (wrapped to (−π, π]), segment speeds ``v_i``, ``omega_i`` and
hitch points ``xh_i, yh_i`` (i ≥ 1), so every ``x_i, y_i, theta_i`` is a trajectory column.

Skid-steer tractor (physics.md §3): with ICR offset ``x_ICR`` its axle midpoint has the lateral
velocity ``v_y = −x_ICR ω0``, so ``Ṗ_0 = v0 t(θ0) − x_ICR ω0 n(θ0)`` and the first hitch moves
with ``Ḣ_1 = Ṗ_0 − Lh_1 ω0 n(θ0) = v0 t(θ0) − (Lh_1 + x_ICR) ω0 n(θ0)``. Projecting on the
trailer's axes (``t(θ_{0})·n(θ_1) = sin β_1``, ``n(θ_0)·n(θ_1) = cos β_1``) gives J_1 with
``Lh_1`` replaced by ``Lh_1 + x_ICR``: the point ``Q = P_0 + x_ICR t(θ0)`` moves like a unicycle
and the hitch sits ``Lh_1 + x_ICR`` behind it. Every trailer after the first is unchanged.

The joint recurrence runs as one ``jax.lax.scan`` over the segments: cost linear in N per
right-hand-side evaluation, compile time independent of N. Positions come from the chain
formula with a reversed cumulative sum (no loop). ``N`` and the jackknife settings are
structure (the hash key); ``L``, ``Lh`` and ``x_ICR`` are parameters, so new values reuse the
compiled simulation.

Jackknife: one combined event function ``limit − max_i |β_i|`` named ``"jackknife"`` stops the
run where any joint reaches the limit (default π/2); the message and :meth:`Trailers.report`
name the joint (the one with the largest |β_i| at the event), the time and every segment's
pose. One event for all joints keeps compile time independent of N (one event function per
joint would trace the event N times).

Feasibility of a constant turn: :func:`steady_turn`; :func:`min_turn_radius`.

Example (the seed's Table III on the seed's circle, R = 2 m)::

    >>> st = steady_turn([0.66, 0.66], [0.2, 0.2], omega0=0.25, v0=0.5)
    >>> [round(r, 4) for r in st.R], st.exists, st.stable
    ([2.0, 1.8985, 1.7913], True, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import equinox as eqx
import numpy as np

from ..errors import InputError, suggest
from ..sim._sincos import sincos
from .base import Model

__all__ = ["Trailers", "TrailerParams", "TrailerSizes", "SteadyTurn", "steady_turn",
           "min_turn_radius", "chain_positions", "chain_speeds", "state_from_tractor",
           "offtracking", "wrap_angle"]

#: The seed's Table III (trailers 1 and 2), used when a scenario gives N without lengths.
SEED_L, SEED_LH = 0.66, 0.2
#: Drawn sizes (length, width) [m] from the seed's code: Clearpath Jackal tractor, half a
#: Gorilla cart per trailer.
TRACTOR_SIZE, TRAILER_SIZE = (0.508, 0.430), (0.66, 0.60)


def wrap_angle(a):
    """Angle(s) wrapped to (−π, π] (numpy)."""
    a = np.asarray(a, dtype=float)
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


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
    x_ICR: ICR offset of a skid-steer tractor [m] (its lateral velocity is ``−x_ICR ω0``);
        0 for a differential-drive tractor.
    """

    L: object
    Lh: object
    x_ICR: object = 0.0


@dataclass(frozen=True)
class TrailerSizes:
    """Drawn sizes (not physics): ``tractor`` (length, width) [m] and one (length, width) per
    trailer. Rectangles are centred on the axle midpoints."""

    tractor: tuple[float, float] = TRACTOR_SIZE
    trailers: tuple[tuple[float, float], ...] = ()

    def trailer(self, i: int) -> tuple[float, float]:
        """Size of trailer ``i`` (1-based); the seed's 0.66 × 0.60 m when not given."""
        return self.trailers[i - 1] if i - 1 < len(self.trailers) else TRAILER_SIZE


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
    params: the parameter values :meth:`default_params` returns (default: the seed's Table III
        lengths L_i = 0.66 m, Lh_i = 0.2 m for every trailer). Not structure.
    sizes: drawn sizes for plots and animations. Not structure.
    """

    n: int = 2
    jackknife: bool = True
    jackknife_limit: float = math.pi / 2
    params: TrailerParams | None = field(default=None, repr=False)
    sizes: TrailerSizes = field(default_factory=TrailerSizes, repr=False)

    name: ClassVar[str] = "trailers"
    description: ClassVar[str] = ("tractor (unicycle or skid-steer) with N on/off-axle trailers, "
                                  "inputs omega_0 and v_0")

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
    def _key(self):
        return ("trailers", self.n, self.jackknife and self.n > 0,
                self.jackknife_limit if self.jackknife else None)

    def __hash__(self):
        return hash(self._key())

    def __eq__(self, other):
        return isinstance(other, Trailers) and self._key() == other._key()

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

    @property
    def default_plots(self):
        return ("states", "inputs") if self.n <= 3 else ("inputs",)

    # -- parameters -----------------------------------------------------------------------
    def default_params(self):
        if self.params is not None:
            return self.params
        return TrailerParams(np.full(self.n, SEED_L), np.full(self.n, SEED_LH), 0.0)

    def validate_params(self, p) -> None:
        """``L`` (N,) finite and > 0, ``Lh`` (N,) finite, ``x_ICR`` finite; InputError naming
        ``params.L`` / ``params.Lh`` / ``params.x_ICR``."""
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
        xi = np.asarray(p.x_ICR, dtype=float)
        if xi.shape != () or not np.isfinite(xi):
            raise InputError(f"x_ICR = {p.x_ICR!r}; expected one finite offset [m]",
                             "params.x_ICR")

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
        s, c = sincos(beta) if sc is None else sc
        L = jnp.asarray(p.L, dtype=th.dtype)
        lh = jnp.asarray(p.Lh, dtype=th.dtype).at[0].add(p.x_ICR)   # skid-steer: Lh_1 + x_ICR
        a, b, cc = -lh / L * c, s / L, lh * s             # J_i = [[a, b], [cc, c]]

        def step(carry, m):
            w, v = carry
            ai, bi, ci, di = m
            nxt = (ai * w + bi * v, ci * w + di * v)
            return nxt, nxt

        _, (ws, vs) = jax.lax.scan(step, (w0, v0), (a, b, cc, c))
        return th, beta, jnp.concatenate([w0[None], ws]), jnp.concatenate([v0[None], vs])

    def rhs(self, t, x, u, p):
        """``q̇ = S(q) u0`` (the seed's eq. 14 for any N): (N+3,) in the state order."""
        import jax.numpy as jnp

        th, _, ws, vs = self._chain(x, u, p)
        vN, thN = vs[-1], th[-1]
        sN, cN = sincos(thN)
        xd, yd = vN * cN, vN * sN
        if self.n == 0:  # the tractor's own lateral slip (skid-steer)
            xd = xd + p.x_ICR * u[0] * sN
            yd = yd - p.x_ICR * u[0] * cN
        return jnp.concatenate([jnp.stack([xd, yd]), ws[::-1]])

    def derived(self, t, x, u, p):
        """``(x_0…x_{N−1}, y_0…y_{N−1}, β_1…β_N, v_1…v_N, ω_1…ω_N, xh_1…xh_N, yh_1…yh_N)``:
        (7N,) [m, rad, m/s, rad/s, m]; positions by the chain formula
        ``P_j = P_N + Σ_{i>j} (L_i t(θ_i) + Lh_i t(θ_{i−1}))``, ``H_i = P_i + L_i t(θ_i)``."""
        import jax.numpy as jnp

        if self.n == 0:
            return jnp.zeros((0,), dtype=x.dtype)
        th = x[2:][::-1]
        sth, cth = sincos(th)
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

    # -- scenario files -------------------------------------------------------------------
    @classmethod
    def from_scenario(cls, robot, params, options, robot_where: str = "robot"):
        """Build the model from a scenario's ``[params]`` and ``[options]``.

        ``[params]``: ``L``, ``Lh`` — a list with one length per trailer [m], or one number
        for every trailer (then ``options.N`` gives N); ``x_ICR`` [m] (default 0).
        Without ``L``/``Lh`` the seed's Table III values (0.66 m, 0.2 m) are used.
        ``[options]``: ``N`` (number of trailers; default: the length of the lists, else 2),
        ``jackknife`` (bool, default true), ``jackknife_limit`` [rad] (default ``"pi/2"``),
        ``tractor_size = [length, width]`` [m] (default [0.508, 0.430]), ``trailer_size`` =
        ``[length, width]`` for every trailer or a list of N such pairs (default
        [0.66, 0.60]). No robot table.
        """
        from ..expr import parse_quantity

        if robot is not None:
            raise InputError("the trailers model takes no robot table; give the chain under "
                             "[params] (L, Lh, x_ICR)", robot_where)
        pk, ok = ("L", "Lh", "x_ICR"), ("N", "jackknife", "jackknife_limit", "tractor_size",
                                          "trailer_size")
        for k in params:
            if k not in pk:
                raise InputError(f"unknown key {k!r}{suggest(k, pk)}; the trailers model's "
                                 "parameters are L, Lh (m, one per trailer), x_ICR (m)", "params")
        for k in options:
            if k not in ok:
                raise InputError(f"unknown key {k!r}{suggest(k, ok)}; the trailers model's "
                                 f"options are {', '.join(ok)}", "options")

        def num(v, where):
            return parse_quantity(v, where).value

        def vec(k):
            if k not in params:
                return None
            v = params[k]
            if isinstance(v, list):
                return [num(e, f"params.{k}[{i}]") for i, e in enumerate(v)]
            return num(v, f"params.{k}")

        L, Lh = vec("L"), vec("Lh")
        n = options.get("N")
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 0):
            raise InputError(f"N = {n!r}; expected a whole number of trailers ≥ 0", "options.N")
        for k, v in (("L", L), ("Lh", Lh)):
            if isinstance(v, list):
                if n is not None and len(v) != n:
                    raise InputError(f"{k} has {len(v)} values but N = {n}; give one per "
                                     "trailer", f"params.{k}")
                n = len(v)
        if n is None:
            if L is not None or Lh is not None:
                raise InputError("L and Lh are single numbers: give the number of trailers "
                                 "as options.N, or list one value per trailer", "params")
            n = 2
        vals = {}
        for k, v, d in (("L", L, SEED_L), ("Lh", Lh, SEED_LH)):
            vals[k] = np.full(n, d if v is None else v) if not isinstance(v, list) else \
                np.asarray(v, dtype=float)
        x_icr = num(params["x_ICR"], "params.x_ICR") if "x_ICR" in params else 0.0

        jk = options.get("jackknife", True)
        if not isinstance(jk, bool):
            raise InputError(f"jackknife = {jk!r}; expected true or false", "options.jackknife")
        lim = num(options.get("jackknife_limit", "pi/2"), "options.jackknife_limit")
        if not (0 < lim < math.pi):
            raise InputError(f"jackknife_limit = {lim:g} rad; expected an angle in (0, π) "
                             "(e.g. \"pi/2\")", "options.jackknife_limit")

        def size(v, where):
            if (not isinstance(v, list) or len(v) != 2):
                raise InputError(f"got {v!r}; expected [length, width] in m", where)
            a = tuple(parse_quantity(e, f"{where}[{j}]", positive=True).value
                      for j, e in enumerate(v))
            return a

        tractor = size(options["tractor_size"], "options.tractor_size") \
            if "tractor_size" in options else TRACTOR_SIZE
        ts = options.get("trailer_size", list(TRAILER_SIZE))
        if isinstance(ts, list) and ts and all(isinstance(e, list) for e in ts):
            if len(ts) != n:
                raise InputError(f"{len(ts)} sizes for N = {n} trailers; give one [length, "
                                 "width] for all or one per trailer", "options.trailer_size")
            trailers = tuple(size(e, f"options.trailer_size[{i}]") for i, e in enumerate(ts))
        else:
            trailers = (size(ts, "options.trailer_size"),) * n
        p = TrailerParams(vals["L"], vals["Lh"], float(x_icr))
        model = cls(n, jackknife=jk, jackknife_limit=lim, params=p,
                    sizes=TrailerSizes(tractor, trailers))
        model.validate_params(p)
        return model, p

    # -- results --------------------------------------------------------------------------
    def report(self, traj, params) -> dict:
        """For ``meta.json``: the chain, the steady turn for the (final) inputs with its
        feasibility and stability, the measured radii and joint angles at the end of the run
        when the input is a constant turn, and the jackknife (joint, time, poses)."""
        L = np.asarray(params.L, dtype=float)
        Lh = np.asarray(params.Lh, dtype=float)
        xi = float(params.x_ICR)
        rep: dict = {"N": self.n, "L": L.tolist(), "Lh": Lh.tolist(), "x_ICR": xi,
                     "min_turn_radius": min_turn_radius(L, Lh, xi),
                     "jackknife_limit": self.jackknife_limit if self.event_names else None}
        if traj.t.size == 0:
            return rep
        w = np.asarray(traj["omega_0"], dtype=float)
        v = np.asarray(traj["v_0"], dtype=float)
        constant = bool(np.ptp(w) == 0 and np.ptp(v) == 0)
        st = steady_turn(L, Lh, float(w[-1]), float(v[-1]), xi)
        rep["steady_turn"] = {"inputs": "constant" if constant else "final values",
                              **st.as_dict()}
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


# -- the steady turn ------------------------------------------------------------------------

@dataclass(frozen=True)
class SteadyTurn:
    """The steady state of a chain under constant ``(ω0, v0)`` (physics.md §2.2).

    Attributes
    ----------
    kind: ``"turn"`` (ω0 ≠ 0, v0 ≠ 0), ``"straight"`` (ω0 = 0), ``"spin"`` (v0 = 0, ω0 ≠ 0)
        or ``"rest"`` (both 0: every configuration stays put).
    R: (N+1,) signed radii [m] of the axle midpoints about the common ICR (positive: the ICR
        on the segment's left); ``R[0] = v0/ω0`` is the radius of the tractor's unicycle point
        Q (P_0 itself for x_ICR = 0). ``inf`` on a straight line; ``nan`` from the first trailer
        with no equilibrium on.
    beta: (N,) steady joint angles [rad] (``nan`` where none exists).
    v: (N+1,) steady speeds v_i = ω0 R_i [m/s]; every ω_i = ω0.
    eigenvalues: (N,) of the linearised joint dynamics, ``λ_i = −v_i / L_i`` [1/s] (the
        Jacobian of β̇ in β is triangular: downstream joints do not act upstream).
    exists: whether every trailer has an equilibrium, i.e. R_{i−1}² + Lh_i² > L_i² for all i.
    first_infeasible: the first trailer (1…N) without one, or None.
    stable: every λ_i < 0 (forward motion); reversing gives λ_i > 0: jackknife. None where
        no equilibrium exists or at rest.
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
            "first_infeasible", "stable", "R0_min", "message")}


def min_turn_radius(L, Lh, x_ICR: float = 0.0) -> float:
    """Smallest tractor turn radius |R_0| [m] for which every trailer has a steady turn.

    From ``R_i² = R_0² + Σ_{k≤i} (Lh_k² − L_k²)`` (with ``Lh_1 + x_ICR`` for the first
    trailer): ``R_0,min = sqrt(max(0, max_i Σ_{k≤i} (L_k² − Lh_k²)))``. An equilibrium needs
    ``|R_0| > R_0,min`` strictly. ``L``, ``Lh``: (N,) [m].

    >>> round(min_turn_radius([0.66, 0.66], [0.2, 0.2]), 4)
    0.8895
    """
    L, lh = _chain_arrays(L, Lh, x_ICR)
    if L.size == 0:
        return 0.0
    need = np.cumsum(L**2 - lh**2)
    return float(math.sqrt(max(0.0, float(need.max()))))


def _chain_arrays(L, Lh, x_ICR):
    L = np.atleast_1d(np.asarray(L, dtype=float))
    lh = np.atleast_1d(np.asarray(Lh, dtype=float)).copy()
    if L.shape != lh.shape or L.ndim != 1:
        raise InputError(f"L and Lh have shapes {L.shape}, {lh.shape}; expected two (N,) "
                         "arrays", "argument L, Lh")
    if not (np.all(np.isfinite(L)) and np.all(L > 0)):
        raise InputError(f"L = {L.tolist()}; every trailer length must be finite and > 0 m",
                         "argument L")
    if not (np.all(np.isfinite(lh)) and math.isfinite(float(x_ICR))):
        raise InputError(f"Lh = {lh.tolist()}, x_ICR = {x_ICR!r}; expected finite offsets [m]",
                         "argument Lh")
    if lh.size:
        lh[0] += float(x_ICR)
    return L, lh


def steady_turn(L, Lh, omega0: float, v0: float, x_ICR: float = 0.0) -> SteadyTurn:
    """Analytic steady state of a chain under constant inputs (physics.md §2.2).

    ``L``, ``Lh``: (N,) [m]; ``omega0`` [rad/s], ``v0`` [m/s]; ``x_ICR`` [m] (skid-steer: the
    first hitch is then ``Lh_1 + x_ICR`` behind the tractor's unicycle point Q).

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
    """
    L, lh = _chain_arrays(L, Lh, x_ICR)
    w0, v0 = float(omega0), float(v0)
    if not (math.isfinite(w0) and math.isfinite(v0)):
        raise InputError(f"(omega0, v0) = ({w0}, {v0}); expected finite inputs",
                         "argument omega0, v0")
    n = L.size
    r0min = min_turn_radius(L, lh, 0.0)
    if w0 == 0 and v0 == 0:
        return SteadyTurn("rest", w0, v0, (0.0,) * (n + 1), (math.nan,) * n, (0.0,) * (n + 1),
                          (0.0,) * n, True, None, None, r0min,
                          "no motion: every configuration stays where it is")
    if w0 == 0:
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
        sq = r_prev**2 + lh[i] ** 2 - L[i] ** 2
        if not (math.isfinite(r_prev) and sq > 0):
            if first is None and math.isfinite(r_prev):
                first = i + 1
                why = (f"trailer {first} has no steady turn: R_{i}² + Lh_{i + 1}² − L_{i + 1}² "
                       f"= {sq:.4g} m² ≤ 0")
            R.append(math.nan)
            beta.append(math.nan)
            continue
        sgn = math.copysign(1.0, r_prev) if r_prev != 0 else math.copysign(1.0, w0)
        ri = sgn * math.sqrt(sq)
        den = r_prev**2 + lh[i] ** 2
        beta.append(math.atan2((r_prev * L[i] + lh[i] * ri) / den,
                               (r_prev * ri - lh[i] * L[i]) / den))
        R.append(ri)
    v = tuple(w0 * r for r in R)
    lam = tuple(float(-v[i + 1] / L[i]) for i in range(n))
    exists = first is None
    kind = "spin" if v0 == 0 else "turn"
    if not exists and kind == "spin":
        still = ("; with the hitch on the tractor's axle (Lh_1 + x_ICR = 0) the trailers stand "
                 "still while beta_1 = beta_1(0) + omega0 t" if lh[0] == 0 else
                 "; the trailers are dragged round and the joint angles keep changing")
        msg = (f"spin in place: {why} (a steady spin needs |Lh_1 + x_ICR| > L_1 and "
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


# -- numpy helpers on states and trajectories -----------------------------------------------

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


def chain_speeds(x, omega0: float, v0: float, L, Lh, x_ICR: float = 0.0):
    """Segment speeds ``(ω, v)``, each (N+1,), from one state by the recurrence
    ``[ω_i; v_i] = J_i(β_i)[ω_{i−1}; v_{i−1}]`` (numpy reference of the model's scan)."""
    x = np.asarray(x, dtype=float)
    L, lh = _chain_arrays(L, Lh, x_ICR)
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
    out = {f"x_{n}": px, f"y_{n}": py}
    out.update({f"theta_{i}": th[i] for i in range(n, -1, -1)})
    return out


def offtracking(path_x, path_y, px, py, upto=None) -> np.ndarray:
    """Signed distance [m] of points ``(px, py)`` (m,) from the polyline ``(path_x, path_y)``
    (k,), positive to the left of the path's direction of travel.

    ``upto`` (m,) integers, optional: point j is measured against the first ``upto[j]``
    vertices of the path only — for the off-tracking of a trailer sampled at the same times
    as the tractor, ``upto = arange(1, k + 1)`` measures each trailer position against the path
    the tractor has driven so far. On a steady left turn (x_ICR = 0) the off-tracking is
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

