"""The motion a sensor sees: a body point's velocity and acceleration from the robot's model.

A sensor rides on the body whose pose is the model's :attr:`~wmrsim.models.base.Model.
pose_names` ``(x, y, θ)`` (a trailer chain: its last trailer), at the point ``r = (r_x, r_y)``
of that body's frame [m] (the *mount*). With the pose's rates ``ṗ = (ẋ, ẏ, ω)`` taken from
the model's right-hand side and its accelerations ``p̈ = (ẍ, ÿ, α)`` from the right-hand
side's derivative along the trajectory (``d/dt f(t, x(t)) = ∂f/∂t + ∂f/∂x · f``, one
``jax.jvp``; an input's slope enters through ``∂f/∂t``), the point moves with the rigid-body
formulas (planar, ``R(θ)`` the body-to-world rotation, ``ω × r = ω (−r_y, r_x)``):

    v_s = (ẋ, ẏ) + R(θ) ω (−r_y, r_x)
    a_s = (ẍ, ÿ) + R(θ) (α (−r_y, r_x) − ω² (r_x, r_y))

and in the body frame ``v_b = R(θ)ᵀ v_s``, ``a_b = R(θ)ᵀ a_s``. These are exact for the model
(no finite differences); at a jump of an input the acceleration is the one just after it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._float64 import with_float64

__all__ = ["Motion", "motion_at"]


@dataclass(frozen=True)
class Motion:
    """A body point's motion at the times ``t`` (k,) [s], each field (k,): ``x``, ``y`` [m],
    ``theta`` [rad] the pose of the point (the body's heading); ``vx``, ``vy`` [m/s] and
    ``ax``, ``ay`` [m/s²] its velocity and acceleration in the world frame; ``v_fwd``,
    ``v_lat``, ``a_fwd``, ``a_lat`` the same in the body frame; ``omega`` [rad/s], ``alpha``
    [rad/s²] the body's turn rate and its derivative."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    v_fwd: np.ndarray
    v_lat: np.ndarray
    a_fwd: np.ndarray
    a_lat: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray


@with_float64
def motion_at(model, params, inputs, t, x, mount=(0.0, 0.0)) -> Motion:
    """The :class:`Motion` of the point ``mount`` (r_x, r_y) [m] of the model's pose body
    (module docstring) at the samples ``t`` (k,) [s] with states ``x`` (k, n_x) — e.g. a
    :class:`~wmrsim.sim.trajectory.Trajectory`'s ``t`` and ``x``. ``inputs``: the model's
    signals in its input order (:func:`wmrsim.sim.prepare`)."""
    import jax
    import jax.numpy as jnp

    from ..inputs.signals import evaluate

    names = model.state_names
    idx = [names.index(n) for n in model.pose_names]
    t = np.asarray(t, float)
    x = np.asarray(x, float)

    def rates(ti, xi):
        f = lambda tt, xx: model.rhs(tt, xx, evaluate(inputs, tt), params)  # noqa: E731
        fx = f(ti, xi)
        _, dfx = jax.jvp(f, (ti, xi), (jnp.ones_like(ti), fx))
        return fx, dfx

    fx, dfx = jax.jit(jax.vmap(rates))(jnp.asarray(t), jnp.asarray(x))
    fx, dfx = np.asarray(fx), np.asarray(dfx)
    px, py, th = (x[:, i] for i in idx)
    vx0, vy0, om = (fx[:, i] for i in idx)
    ax0, ay0, al = (dfx[:, i] for i in idx)
    rx, ry = (float(v) for v in mount)
    c, s = np.cos(th), np.sin(th)
    # the mount's offset, its velocity and acceleration relative to the pose point, body frame
    wrx, wry = -om * ry, om * rx
    arx, ary = -al * ry - om**2 * rx, al * rx - om**2 * ry
    vx = vx0 + c * wrx - s * wry
    vy = vy0 + s * wrx + c * wry
    ax = ax0 + c * arx - s * ary
    ay = ay0 + s * arx + c * ary
    return Motion(t=t, x=px + c * rx - s * ry, y=py + s * rx + c * ry, theta=th,
                  vx=vx, vy=vy, ax=ax, ay=ay, v_fwd=c * vx + s * vy, v_lat=-s * vx + c * vy,
                  a_fwd=c * ax + s * ay, a_lat=-s * ax + c * ay, omega=om, alpha=al)
