"""What the path followers share: the in-order nearest point, the goal and the stopping speed.

A path follower (pure pursuit, Stanley, rear-wheel feedback, the trailer chain's path LQR)
steers a point ``P`` (its :meth:`~wmrsim.control.base.Controller.tracked_pose`) onto the
reference's curve at the curve's point nearest to ``P``. Searched over the whole curve, that
point jumps on a crossing or self-approaching path (a figure eight, a loop that nearly
closes); searched near where the robot was, it moves in order.

**Progress state.** The controller carries one state ``s_lag`` [m]: the progress point's arc
length ``s_path = s_r(t) + s_lag`` minus the time law's ``s_r(t)`` (``ref.s``). The nearest
point is searched only in the window ``|s − s_path| ≤ W`` (``window`` [m],
``Curve.project(x, y, near=s_path, window=W)``), and the progress point follows it::

    s_near = project(P; near = s_path, window = W)
    ṡ_path = ṡ_r + k_p (s_near − s_path)      i.e.   ṡ_lag = k_p (s_near − s_r − s_lag)

(``k_progress`` = k_p [1/s]; the time law's rate ``ṡ_r`` is the feed-forward, so a robot
keeping pace with the reference has no estimator lag). The state is an estimator: it runs in
continuous time also when the command is sampled (:meth:`PathFollower.estimator_states`).
Its initial value 0 — what a scenario file or ``simulate(..., x0)`` gives a state not named —
starts the search at the reference's own point at ``t0``: a robot placed near the start of a
nearly closed loop takes the start, not the end. A robot started elsewhere along the path
gives ``s_lag`` (its arc length minus ``s_r(t0)``) in its initial state. With the window
``W`` larger than the distance the nearest point moves in ``1/k_p`` seconds (default 2 m and
5 1/s: up to ~10 m/s) the windowed point is the true local nearest point.

**Goal.** The time law's limits decide where the reference goes (jax-traceable, so gains and
references stay parameters)::

    σ = sgn(s_law(+∞) − s_law(−∞))      the direction of travel along s (±1, 0 standing)
    s_goal = clamp(s_law(+∞))           the end it travels to (a finite curve's 0 or L)

(``±∞`` = ±1e15 s). For an unbounded curve (line, circle) ``s_goal`` is ~1e15 m away and
never limits anything.

**Stopping by position.** A path follower does not follow the time law, so it could stop
short of the goal (when the law stops first) or drive past it. Its speed is limited by the
distance left to the goal along the path, ``d = max(0, σ (s_goal − s_near))``::

    |v| ≤ v_stop(d) = min(√(2 a_stop d), k_stop d)
    |v| = v_stop(d)                  once the time law has arrived (s_r = s_goal)
    |v| = min(|v_r(t)|, v_stop(d))   before that,        v = sgn · |v|

with ``sgn`` the sign of ``v_r`` (``gear σ`` when ``v_r = 0``). Braking is at most
``a_stop`` [m/s²] far from the goal and exponential (rate ``k_stop`` [1/s]) in the last
``2 a_stop / k_stop²`` metres: the robot comes to rest AT the goal, never backs onto it
(``d`` is clipped at 0 and the sign is the reference's), and a lagging robot still arrives
after the law has stopped.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..base import Controller

#: "t → ±∞" of a time law [s]
T_FAR = 1e15

#: gains every path follower has (name, default, rule, what is expected)
PATH_GAIN_RULES = (
    ("window", lambda v: v > 0, "a search window > 0 m"),
    ("k_progress", lambda v: v > 0, "k_progress > 0 1/s"),
    ("a_stop", lambda v: v > 0, "a stopping deceleration > 0 m/s²"),
    ("k_stop", lambda v: v > 0, "k_stop > 0 1/s"))


def law_direction(reference):
    """``σ = sgn(s_law(+∞) − s_law(−∞))`` (module docstring): +1, −1 or 0 (jnp scalar)."""
    import jax.numpy as jnp

    s_hi = reference.law(T_FAR)[0]
    s_lo = reference.law(-T_FAR)[0]
    return jnp.sign(s_hi - s_lo)


def goal_arc(reference):
    """``s_goal = clamp(s_law(+∞))`` [m] (module docstring; jnp scalar)."""
    return reference.curve.clamp(reference.law(T_FAR)[0])[0]


def travel_sign(ref):
    """The sign of the body speed ``v``: ``sgn v_r``, or ``gear σ`` while the reference stands
    (``+1`` when that is 0 too) (jnp scalar)."""
    import jax.numpy as jnp

    fall = ref.gear * law_direction(ref.path)
    fall = jnp.where(fall == 0, 1.0, fall)
    return jnp.where(ref.v != 0, jnp.sign(ref.v), fall)


def arc_sign(ref):
    """The direction of travel along ``s``: ``sgn ṡ``, or ``σ`` while the reference stands
    (``+1`` when that is 0 too) (jnp scalar)."""
    import jax.numpy as jnp

    fall = law_direction(ref.path)
    fall = jnp.where(fall == 0, 1.0, fall)
    return jnp.where(ref.ds != 0, jnp.sign(ref.ds), fall)


def extended_at(curve, s):
    """``(x, y)`` [m] of the curve at ``s``, continued beyond a finite curve's ends along the end
    tangent: ``P(ŝ) + (s − ŝ) t(τ(ŝ))`` with ``ŝ`` the clamped ``s`` (a look-ahead point past
    the goal stays a finite distance ahead, so the arc through it stays bounded)."""
    import jax.numpy as jnp

    sc = curve.clamp(s)[0]
    x, y, tau, _k = curve.at(sc)
    return x + (s - sc) * jnp.cos(tau), y + (s - sc) * jnp.sin(tau)


def stop_speed(ref, s_near, p):
    """The signed body speed of a path follower at the nearest arc length ``s_near``: the
    reference's, limited by the distance to the goal (module docstring; gains ``a_stop``,
    ``k_stop``) (jnp scalar, m/s)."""
    import jax.numpy as jnp

    sigma = law_direction(ref.path)
    s_goal = goal_arc(ref.path)
    d = jnp.maximum(sigma * (s_goal - s_near), 0.0)
    cap = jnp.minimum(jnp.sqrt(2.0 * p.a_stop * d), p.k_stop * d)
    arrived = ref.s == s_goal
    speed = jnp.where(arrived, cap, jnp.minimum(jnp.abs(ref.v), cap))
    return travel_sign(ref) * speed


class PathFollower(Controller):
    """Base of the path followers (module docstring): the progress state ``s_lag``, the
    windowed nearest point, the stopping speed. Gains need ``window``, ``k_progress``,
    ``a_stop``, ``k_stop``."""

    path_following: ClassVar[bool] = True

    def state_names(self, plant):
        return ("s_lag",)

    def state_units(self, plant):
        return ("m",)

    def estimator_states(self, plant):
        return ("s_lag",)

    def s_path(self, z, ref):
        """The progress point's arc length ``s_r + s_lag`` [m]."""
        return ref.s + z[0]

    def nearest(self, plant, x, z, ref, gains, plant_params):
        """Arc length [m] of the curve's point nearest to the tracked point, searched in the
        window around the progress point (module docstring)."""
        px, py, _th = self.tracked_pose(plant, x, plant_params)
        return ref.path.curve.project(px, py, near=self.s_path(z, ref), window=gains.window)

    def state_rate(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        s_near = self.nearest(plant, x, z, ref, gains, plant_params)
        return jnp.stack([gains.k_progress * (s_near - self.s_path(z, ref))])


def body_signs(reference) -> set:
    """Host side: the signs (±1.0; 0 left out) of the body speed ``v = gear ṡ`` that
    ``reference`` drives with over its time law (a batch of references: all of them). A table
    law counts every step of its samples (a logged trajectory may go back and forth); other
    laws their :meth:`~wmrsim.control.reference.TimeLaw.direction`, or for a batch the sign
    of their ``v`` / ``sign`` fields. A law none of these reads gives ``{+1, −1}``."""
    from ..reference import ConstantSpeed, TableLaw

    law = reference.law
    g = np.asarray(reference.gear, float)
    if isinstance(law, TableLaw):
        d = np.sign(np.diff(np.asarray(law.s, float), axis=-1))
    else:
        try:
            d = np.asarray(law.direction(), float)
        except (TypeError, ValueError):           # a batch: arrays where numbers were
            if isinstance(law, ConstantSpeed):
                d = np.sign(np.asarray(law.v, float))
            elif hasattr(law, "sign"):
                d = np.sign(np.asarray(law.sign, float))
            else:
                return {1.0, -1.0}
    if d.ndim > g.ndim:                   # a table law's (…, n − 1) steps
        g = g.reshape(g.shape + (1,) * (d.ndim - g.ndim))
    return {float(v) for v in np.unique(np.sign(g * d)) if v != 0}
