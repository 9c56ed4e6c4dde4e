"""Generic wheeled robot from a wheel table, driven by wheel spin rates or by body inputs.

Two ways to drive a table (``drive``):

``drive = "wheels"`` (default) — the forward kinematics (docs/physics.md §1.3), evaluated from the
same constraint rows as :mod:`wmrsim.kinematics` (with ``jax.numpy``)::

    ξ̇_R = pinv([J1_d(β_s); C1(β_s)]) [J2_d φ̇_d; 0],      ξ̇_I = R(θ)ᵀ ξ̇_R

Inputs: one spin rate ``phi_dot_<wheel>`` [rad/s] per driven wheel, then per steering group
either the angle ``beta_<group>`` [rad] (``steering = "angle"``, default) or its rate
``beta_dot_<group>`` [rad/s] (``steering = "rate"``, the angles become states). Commanded
speeds that no rigid motion satisfies give a least-squares twist in which the wheels slip:
:meth:`WheeledRobot.report` says where, when and by how much (``constraints``).

``drive = "body"`` — a car-like (class (1, 1)) table with one steering group, driven like the
bicycle model: ``v`` [m/s], the forward speed ``ẋ_R`` of the reference point P (the component
of P's velocity along the body x axis), and the group's steering coordinate ``beta_s`` [rad]
(the angle of the virtual bicycle wheel of an Ackermann group, the steering angle of a single
steered wheel), or its rate ``beta_dot_s`` [rad/s] with ``steering = "rate"`` (``beta_s`` is
then a state). The twist is the admissible one with that forward speed::

    ξ̇_R = v n(β_s) / n_x(β_s),    n = first column of adj(C1ᵀC1)   (C1 n = 0, rank C1 = 2)

and every wheel's spin rate ``φ̇_i = J1_i ξ̇_R / J2_i`` and steering angle are derived, so all
constraints hold to round-off. With P on the fixed axle and the axle along the body y axis
(the usual car table) this is the bicycle model ``ω = v tan β_s / L``.

State: ``(x, y, theta)`` (+ the steering angles with rate steering).
Derived: the robot-frame twist ``vx_R, vy_R, omega`` and ``residual`` [m/s], the norm of the
constraint misfit (the least-squares residual; with body inputs ``‖C1 ξ̇_R‖``): zero when the
wheels roll without slipping. With body inputs also ``phi_dot_<wheel>`` [rad/s] of every
fixed, steered and Swedish wheel and ``steer_<wheel>`` [rad] (β − β0) of every steered wheel.

The wheel table numbers live in :class:`WheeledParams`, so robots of the same structure (wheel
types, driven flags, steering groups, drive and steering modes) share one compiled simulation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx
import numpy as np
from jax.typing import ArrayLike

from ..errors import InputError
from ..kinematics.robot import Robot
from .base import Model

__all__ = ["WheeledRobot", "WheeledParams", "STEERING_MODES", "DRIVE_MODES",
           "constraint_check"]

STEERING_MODES = ("angle", "rate")
#: ``wheels``: spin rates of the driven wheels; ``body``: ``v`` and ``beta_s`` (car-like).
DRIVE_MODES = ("wheels", "body")
#: Wheel kinds whose spin rate the body-input mode derives (the others' β is free).
_ROLLING_KINDS = ("fixed", "steered", "swedish")
#: A steering angle away from special values, where the body-input layout is checked [rad].
_GENERIC = 0.3719


def _cofactors(M):
    """Cofactor matrix ``C`` of a 3×3 matrix (``adj(M) = Cᵀ``, ``M adj(M) = det(M) I``)."""
    import jax.numpy as jnp

    c00 = M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1]
    c01 = M[1, 2] * M[2, 0] - M[1, 0] * M[2, 2]
    c02 = M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]
    c10 = M[0, 2] * M[2, 1] - M[0, 1] * M[2, 2]
    c11 = M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0]
    c12 = M[0, 1] * M[2, 0] - M[0, 0] * M[2, 1]
    c20 = M[0, 1] * M[1, 2] - M[0, 2] * M[1, 1]
    c21 = M[0, 2] * M[1, 0] - M[0, 0] * M[1, 2]
    c22 = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    return jnp.stack([jnp.stack([c00, c01, c02]), jnp.stack([c10, c11, c12]),
                      jnp.stack([c20, c21, c22])])


def _solve3(M, v):
    """Solve ``M x = v`` for one 3×3 matrix by cofactors (M well conditioned, e.g. AᵀA)."""
    C = _cofactors(M)
    det = M[0, 0] * C[0, 0] + M[0, 1] * C[0, 1] + M[0, 2] * C[0, 2]
    return C.T @ v / det


class WheeledParams(eqx.Module):
    """Wheel table columns, each (n_wheels,): ``alpha, beta, l, r, gamma`` (rad, rad, m, m, rad)."""

    alpha: ArrayLike
    beta: ArrayLike
    l: ArrayLike
    r: ArrayLike
    gamma: ArrayLike


def _body_layout_problem(robot: Robot) -> str | None:
    """Why ``robot`` cannot be driven by body inputs (``None``: it can)."""
    from ..kinematics import constraints as kinematics

    m = kinematics.mobility(robot)
    if m.class_ != (1, 1) or not m.admissible:
        return (f"robot {robot.name!r} is class {m.class_} ({m.name}); body inputs (v, beta_s) "
                "need a car-like (1, 1) table")
    if len(robot.groups) != 1:
        return (f"robot {robot.name!r} has {len(robot.groups)} steering groups "
                f"({', '.join(robot.steering_names)}); body inputs need exactly one (declare "
                "coupled wheels as one [[steering]] group, e.g. type = \"ackermann\")")
    for steer in (0.0, _GENERIC):
        n = kinematics.mobility(robot, steer=[steer]).null_space[:, 0]
        if abs(n[0]) <= 1e-9 * float(np.abs(n).max()):
            return (f"at steering beta_s = {steer:g} rad the admissible motion of robot "
                    f"{robot.name!r} is a {kinematics.describe_motion(n)}, along which P has no "
                    "forward speed ẋ_R; body inputs give v = ẋ_R, so the table needs its "
                    "wheels rolling along the body x axis")
    return None


@dataclass(frozen=True, eq=False)
class WheeledRobot(Model):
    """Kinematic model of a :class:`~wmrsim.robot.Robot` (see module docstring).

    ``steering``: ``"angle"`` | ``"rate"``; ``drive``: ``"wheels"`` | ``"body"``;
    ``strict``: a run whose constraint residual exceeds the tolerance fails (the scenario runner
    reads it from :meth:`report`; it is not structure and does not change the compiled program).
    """

    robot: Robot
    steering: str = "angle"
    drive: str = "wheels"
    strict: bool = False

    name: ClassVar[str] = "wheeled"
    description: ClassVar[str] = ("any wheel table; inputs phi_dot_<wheel> [rad/s] and "
                                  "steering beta_<group>, or (drive = \"body\", car-like) "
                                  "v [m/s] and beta_s [rad]")

    def __post_init__(self):
        if self.steering not in STEERING_MODES:
            raise InputError(f"steering = {self.steering!r}; expected one of "
                             f"{', '.join(STEERING_MODES)}", "steering")
        if self.drive not in DRIVE_MODES:
            raise InputError(f"drive = {self.drive!r}; expected one of "
                             f"{', '.join(DRIVE_MODES)}", "drive")
        if not isinstance(self.strict, bool):
            raise InputError(f"strict = {self.strict!r}; expected true or false", "strict")
        if self.drive == "body":
            problem = _body_layout_problem(self.robot)
            if problem:
                raise InputError(problem, "drive")

    @property
    def body(self) -> bool:
        """True when driven by body inputs (``v``, ``beta_s``)."""
        return self.drive == "body"

    @property
    def steer_columns(self):
        return ("beta_s",) if self.body else tuple(f"beta_{g}" for g in self._groups)

    # Structure only: robots differing in numbers compile once.
    def structure_key(self):
        r = self.robot
        groups = tuple((g.kind, g.wheels, r.value(g.wheelbase) if g.wheelbase else None)
                       for g in r.groups)
        return (tuple((w.kind, w.name, w.driven) for w in r.wheels), groups, self.steering,
                self.drive)

    def __hash__(self):
        return hash(self.structure_key())

    def __eq__(self, other):
        return isinstance(other, WheeledRobot) and self.structure_key() == other.structure_key()

    @property
    def _groups(self):
        return self.robot.steering_names

    @property
    def _steer_states(self) -> tuple[str, ...]:
        return self.steer_columns if self.steering == "rate" else ()

    @property
    def state_names(self):
        return ("x", "y", "theta") + self._steer_states

    @property
    def state_units(self):
        return ("m", "m", "rad") + ("rad",) * (len(self.state_names) - 3)

    @property
    def input_names(self):
        if self.body:
            return ("v", "beta_s" if self.steering == "angle" else "beta_dot_s")
        steer = tuple(("beta_" if self.steering == "angle" else "beta_dot_") + g
                      for g in self._groups)
        return tuple(f"phi_dot_{n}" for n in self.robot.driven_names) + steer

    @property
    def input_units(self):
        steer = "rad" if self.steering == "angle" else "rad/s"
        if self.body:
            return ("m/s", steer)
        return ("rad/s",) * len(self.robot.driven_names) + (steer,) * len(self._groups)

    @property
    def _rolling(self) -> tuple[int, ...]:
        """Wheels whose spin rate the body-input mode derives (fixed, steered, Swedish)."""
        return tuple(i for i, w in enumerate(self.robot.wheels) if w.kind in _ROLLING_KINDS)

    @property
    def _steered(self) -> tuple[int, ...]:
        return tuple(i for i, w in enumerate(self.robot.wheels) if w.steerable)

    @property
    def derived_names(self):
        base = ("vx_R", "vy_R", "omega", "residual")
        if not self.body:
            return base
        w = self.robot.wheels
        return (base + tuple(f"phi_dot_{w[i].name}" for i in self._rolling)
                + tuple(f"steer_{w[i].name}" for i in self._steered))

    @property
    def derived_units(self):
        base = ("m/s", "m/s", "rad/s", "m/s")
        if not self.body:
            return base
        return base + ("rad/s",) * len(self._rolling) + ("rad",) * len(self._steered)

    def default_params(self):
        t = self.robot.table()
        return WheeledParams(*(np.array(t[k], dtype=float) for k in
                               ("alpha", "beta", "l", "r", "gamma")))

    def validate_params(self, p) -> None:
        """The wheel table's columns (n_wheels,) finite, every wheel radius ``r > 0`` (the rule
        the robot table's loader applies); InputError naming ``params.<column>``."""
        n = len(self.robot.wheels)
        for k in ("alpha", "beta", "l", "r", "gamma"):
            a = np.asarray(getattr(p, k), dtype=float)
            if a.shape != (n,):
                raise InputError(f"{k} has shape {a.shape}; expected ({n},), one value per "
                                 "wheel", f"params.{k}")
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise InputError(f"{k}[{bad[0]}] = {a[bad[0]]}; expected a finite number",
                                 f"params.{k}")
        r = np.asarray(p.r, dtype=float)
        if np.any(r <= 0):
            i = int(np.flatnonzero(r <= 0)[0])
            raise InputError(f"r[{i}] = {r[i]:g} m (wheel {self.robot.wheels[i].name!r}); a "
                             "wheel radius must be > 0", "params.r")

    @staticmethod
    def _table(p) -> dict:
        return {"alpha": p.alpha, "beta": p.beta, "l": p.l, "r": p.r, "gamma": p.gamma}

    def _steer(self, x, u):
        """The steering coordinates, one per group (inputs or states)."""
        if self.steering == "rate":
            return [x[3 + i] for i in range(len(self._groups))]
        first = 1 if self.body else len(self.robot.driven_names)
        return [u[first + i] for i in range(len(self._groups))]

    def _twist(self, x, u, p):
        """``(ξ̇_R (3,), residual norm, constraints)`` at one sample (jax)."""
        import jax.numpy as jnp

        from ..kinematics import constraints as kinematics

        c = kinematics.constraint_matrices(self.robot, self._steer(x, u), xp=jnp,
                                           table=self._table(p))
        if self.body:
            # The admissible direction n spans the null space of C1 (rank 2): the first column
            # of adj(C1ᵀC1) = Σ_{i<j} (c_i × c_j)(c_i × c_j)_x (Cauchy–Binet), whose x entry is
            # cofactor C00 ≥ 0. Scaled so that ẋ_R = v: ξ̇ = v (C00, C01, C02) / C00.
            C = _cofactors(c.C1.T @ c.C1)
            xi = u[0] * C[0] / C[0, 0]
            return xi, jnp.linalg.norm(c.C1 @ xi), c
        nd = len(self.robot.driven_names)
        phi = u[:nd]
        idx = np.array([i for i, d in enumerate(c.driven) if d], dtype=int)
        A = jnp.concatenate([c.J1[idx], c.C1], axis=0)
        b = jnp.concatenate([c.J2[idx] * phi, jnp.zeros(c.C1.shape[0])])
        # Least squares via the normal equations: [J1_d; C1] has full column rank for every
        # layout that passes kinematics.check_layout (and it is cheaper and smoothly
        # differentiable, unlike an SVD-based pinv). The 3×3 solve is written out (Cramer's
        # rule on the symmetric positive definite AᵀA): a LAPACK call per right-hand-side
        # evaluation costs more than the arithmetic, and loading LAPACK adds ~0.3 s to start-up.
        xi = _solve3(A.T @ A, A.T @ b)
        return xi, jnp.linalg.norm(A @ xi - b), c

    def rhs(self, t, x, u, p):
        import jax.numpy as jnp

        xi, _, _ = self._twist(x, u, p)
        c, s = jnp.cos(x[2]), jnp.sin(x[2])
        pose = jnp.stack([c * xi[0] - s * xi[1], s * xi[0] + c * xi[1], xi[2]])
        if self.steering == "rate":
            first = 1 if self.body else len(self.robot.driven_names)
            return jnp.concatenate([pose, u[first:]])
        return pose

    def derived(self, t, x, u, p):
        import jax.numpy as jnp

        from ..kinematics import constraints as kinematics

        xi, res, c = self._twist(x, u, p)
        out = jnp.concatenate([xi, res[None]])
        if not self.body:
            return out
        roll = np.array(self._rolling, dtype=int)
        steered = np.array(self._steered, dtype=int)
        phi = (c.J1[roll] @ xi) / c.J2[roll]
        betas = kinematics.wheel_betas(self.robot, self._steer(x, u), xp=jnp,
                                       table=self._table(p))
        steer = jnp.stack([betas[i] - p.beta[i] for i in steered])
        return jnp.concatenate([out, phi, steer])

    # -- results --------------------------------------------------------------------------
    def report(self, traj, params) -> dict:
        """For ``meta.json``: the drive mode and the constraint check of the run
        (:func:`constraint_check`, key ``constraints``); when the residual exceeded the
        tolerance, also ``violation = {"message", "strict"}``, which the scenario runner puts
        into the run's message (and, with ``strict``, makes a failure:
        :func:`wmrsim.sim.outcome.with_violation`)."""
        check = constraint_check(self, traj, params)
        rep: dict = {"drive": self.drive, "steering": self.steering, "constraints": check}
        if check["violated"]:
            rep["violation"] = {"message": check["message"], "strict": self.strict}
        return rep

    def params_dict(self, params) -> dict:
        d = super().params_dict(params)
        d["wheels"] = [w.name for w in self.robot.wheels]
        return d


#: Tolerances of the constraint check when the run's solver has none (fixed-step solvers):
#: the scenario defaults of adaptive solvers.
DEFAULT_RTOL, DEFAULT_ATOL = 1e-6, 1e-9


def constraint_check(model: WheeledRobot, traj, params) -> dict:
    """Which wheel constraint a run of ``model`` violated, when, and by how much.

    At every output sample k the constraint rows are evaluated again on the host (numpy) at
    the recorded twist ``ξ̇_k = (vx_R, vy_R, omega)``, steering and inputs::

        e_k = [J1_d ξ̇_k − J2_d φ̇_d,k ; C1 ξ̇_k]  [m/s]   (wheels: rolling rows of the driven
                                                        wheels, then sliding rows)
        e_k = C1 ξ̇_k                                   (body inputs: sliding rows only; the
                                                        rolling rows hold by construction)

    A rolling entry is the rim-speed mismatch of a driven wheel (it skids along its plane), a
    sliding entry the sideways speed of a fixed or steered wheel (it slides across its plane).
    The run violates its constraints where ``‖e_k‖ > atol + rtol · s_k``, with ``rtol, atol``
    the solver's tolerances (:data:`DEFAULT_RTOL`, :data:`DEFAULT_ATOL` for a fixed-step
    solver) and ``s_k`` [m/s] the largest rim speed ``|J1_i ξ̇_k|`` of a fixed, steered or
    Swedish wheel (or commanded ``r_i φ̇_i``) at that sample. Only the output samples are
    checked (``simulation.dt_out``).

    Returns a JSON-ready dict: ``violated``, ``max_residual`` [m/s] and ``t_max_residual`` [s],
    ``worst`` (``wheel``, ``constraint`` "rolling"/"sliding", signed ``value`` [m/s], ``t``),
    ``rows`` (the same per constraint row), ``samples``, ``samples_violated``,
    ``first_violation_t``, ``tolerance`` and ``message`` (words for a violation: the residual
    and the worst sliding and rolling rows, else None).
    """
    from ..kinematics import constraints as kinematics

    robot = model.robot
    rtol = traj.stats.get("rtol") or DEFAULT_RTOL
    atol = traj.stats.get("atol") or DEFAULT_ATOL
    tol = {"rtol": float(rtol), "atol": float(atol),
           "rule": "residual > atol + rtol · (largest wheel rim speed) [m/s]"}
    sliding = ([w.name for w in robot.wheels if w.constrains_sliding and not w.steerable]
               + [w.name for w in robot.wheels if w.constrains_sliding and w.steerable])
    driven = [] if model.body else list(robot.driven_names)
    labels = [(n, "rolling") for n in driven] + [(n, "sliding") for n in sliding]
    n = int(traj.t.size)
    out: dict = {"violated": False, "samples": n, "samples_violated": 0,
                 "first_violation_t": None, "max_residual": 0.0, "t_max_residual": None,
                 "worst": None, "rows": [], "tolerance": tol, "message": None}
    if n == 0 or not labels:
        return out
    tab = {k: np.asarray(v, dtype=float) for k, v in model._table(params).items()}
    xi = np.column_stack([np.asarray(traj[k], dtype=float) for k in ("vx_R", "vy_R", "omega")])
    steer = np.column_stack([np.asarray(traj[k], dtype=float) for k in model.steer_columns]) \
        if model.steer_columns else np.zeros((n, 0))
    phi = np.column_stack([np.asarray(traj[f"phi_dot_{w}"], dtype=float) for w in driven]) \
        if driven else np.zeros((n, 0))
    idx = np.array([i for i, w in enumerate(robot.wheels) if w.driven], dtype=int)
    roll = np.array(model._rolling, dtype=int)
    e = np.empty((n, len(labels)))
    scale = np.empty(n)
    for k in range(n):
        c = kinematics.constraint_matrices(robot, list(steer[k]), table=tab)
        rim = np.abs(c.J1[roll] @ xi[k]).max(initial=0.0)  # rim speeds of the motion [m/s]
        if model.body:
            e[k] = c.C1 @ xi[k]
            scale[k] = rim
        else:
            b = c.J2[idx] * phi[k]
            e[k] = np.concatenate([c.J1[idx] @ xi[k] - b, c.C1 @ xi[k]])
            scale[k] = max(rim, np.abs(b).max(initial=0.0))
    norm = np.linalg.norm(e, axis=1)
    bad = norm > atol + rtol * scale
    k_max = int(np.argmax(norm))
    rows = []
    for j, (wheel, kind) in enumerate(labels):
        kj = int(np.argmax(np.abs(e[:, j])))
        rows.append({"wheel": wheel, "constraint": kind, "value": float(e[kj, j]),
                     "t": float(traj.t[kj]), "max_abs": float(abs(e[kj, j]))})
    worst = max(rows, key=lambda r: r["max_abs"])
    out.update(max_residual=float(norm[k_max]), t_max_residual=float(traj.t[k_max]),
               worst=worst, rows=rows, samples_violated=int(bad.sum()))
    if bad.any():
        k0 = int(np.argmax(bad))
        words = []
        for kind, how in (("sliding", "slides sideways"), ("rolling", "skids along its plane")):
            of_kind = [r for r in rows if r["constraint"] == kind]
            if of_kind:
                w = max(of_kind, key=lambda r: r["max_abs"])
                words.append(f"wheel {w['wheel']!r} {how} at {w['value']:+.3g} m/s ({kind} "
                             f"constraint) at t = {w['t']:.4g} s")
        out.update(violated=True, first_violation_t=float(traj.t[k0]), message=(
            f"CONSTRAINTS VIOLATED: the wheels slip — residual up to {norm[k_max]:.3g} m/s at "
            f"t = {traj.t[k_max]:.4g} s (tolerance {atol:.3g} + {rtol:.3g} × rim speed); "
            f"{'; '.join(words)}; {int(bad.sum())} of {n} samples from t = {traj.t[k0]:.4g} s "
            "(meta.json report.constraints)"))
    return out
