"""The controller contract: a pure function of time, measured state, reference and its own
parameters, returning the plant model's inputs.

A controller is a small frozen dataclass (its *structure*: options that change the program,
e.g. which states an LQR regulates) plus pure functions over a separate parameter pytree (its
gains, an equinox module). The closed loop (:class:`wmrsim.control.ClosedLoop`) calls, with
these argument names (so an override keeps them)::

    u = controller.command(plant, t=t, x=x, z=z, ref=ref, gains=gains,
                           plant_params=plant_params)                   returns (n_u,)
    ż = controller.state_rate(plant, t=t, x=x, z=z, ref=ref, gains=gains,
                              plant_params=plant_params)                returns (n_z,)

============  =========================================================================
argument      meaning
============  =========================================================================
plant         the plant :class:`~wmrsim.models.base.Model`: structure only (static under
              ``jit``), for its state and input names and declared parameters
              (:func:`plant_pose`, a car's ``wheelbase_param``), never for its name
t             time [s], a jax scalar
x             the measured plant state (n_x,), in ``plant.state_names`` order (with the
              measurement noise added, when the loop has some)
z             the controller's own states (n_z,), :meth:`Controller.state_names` (an
              integrator, a path follower's progress point); (0,) when it has none
ref           the reference at ``t``, a :class:`~wmrsim.control.reference.RefSample`
              (pose, speed, curvature, arc length, the curve itself)
gains         the controller's parameter pytree, as :meth:`Controller.default_params`
              returns it (its gains; a sweep or ``jax.grad`` varies these)
plant_params  the plant's parameter pytree, ``plant.default_params()``'s structure: the
              plant's geometry (a bicycle's wheelbase, a trailer chain's lengths)
returns       the plant's inputs (n_u,) in ``plant.input_names`` order, before the limits
              (:meth:`Controller.limit`)
============  =========================================================================

``command`` and ``state_rate`` are plain ``jax.numpy`` with no Python branching on traced
values, so a closed loop is an ordinary model: the engine compiles, batches and
differentiates it like any other. Controller states become extra states of the closed loop,
named by :meth:`Controller.state_names`. A law reads what it needs of the plant from
``plant_params`` (through a declared parameter such as the bicycle's ``wheelbase_param``) and
from the plant's names, not by testing which model it is.

To add a controller: one file in ``wmrsim/control/controllers/`` with a subclass of
:class:`Controller` (its literature reference and equations in the docstring), one entry in
:data:`wmrsim.control.controllers.CONTROLLERS` (docs/control.md; the minimal one is in
docs/extending.md). Required: :attr:`~Controller.name`, :attr:`~Controller.description`,
:meth:`~Controller.default_params` and :meth:`~Controller.command`; everything else has a
default.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import InputError, shown, suggest

__all__ = ["Controller", "plant_pose", "gains_from"]


def plant_pose(plant, x):
    """The plant's pose ``(x, y, θ)`` from its state ``x`` (the states named by
    ``plant.pose_names``, e.g. the last trailer's axle for a trailer chain)."""
    names = plant.state_names
    i, j, k = (names.index(n) for n in plant.pose_names)
    return x[i], x[j], x[k]


def gains_from(default, gains: Mapping, where: str):
    """``default`` (an equinox module of numbers) with the fields named in ``gains``
    replaced; an unknown name is an :class:`InputError` with a suggestion."""
    import equinox as eqx

    from ..expr import parse_quantity

    fields = [f.name for f in dataclasses.fields(default)]
    out = default
    for k, v in gains.items():
        if k not in fields:
            raise InputError(f"unknown gain {shown(k)}{suggest(str(k), fields)}; this "
                             f"controller's gains are: {', '.join(fields)}", f"{where}.{k}")
        old = np.asarray(getattr(default, k), float)
        if old.ndim == 0:
            new = parse_quantity(v, f"{where}.{k}").value
        else:
            try:
                new = np.asarray(v, float)
            except (TypeError, ValueError, OverflowError):
                raise InputError(f"{k} = {shown(v)}; expected an array of shape {old.shape}",
                                 f"{where}.{k}") from None
            if new.shape != old.shape or not np.isfinite(new).all():
                raise InputError(f"{k} = {shown(v)}; expected finite numbers of shape "
                                 f"{old.shape}", f"{where}.{k}")
        out = eqx.tree_at(lambda m, k=k: getattr(m, k), out, new)
    return out


@dataclass(frozen=True)
class Controller(abc.ABC):
    """Abstract base of every controller (module docstring).

    Class attributes: ``name`` (the registry name), ``description`` (one line),
    ``models``: the plant model names it works with (empty: any model whose inputs it
    names in :meth:`check`).
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    models: ClassVar[tuple[str, ...]] = ()
    #: A path follower (pure pursuit, Stanley, …) does not correct the timing along the path:
    #: its errors are reported at the path's point nearest to the tracked pose (``e_along``:
    #: that point's arc length minus the time law's), not at the time law's point.
    path_following: ClassVar[bool] = False

    def check(self, plant, where: str = "controller") -> None:
        """:class:`InputError` when the controller cannot drive ``plant`` (default: the
        plant's model name must be in :attr:`models`)."""
        if self.models and plant.name not in self.models:
            raise InputError(f"the {self.name!r} controller drives the "
                             f"{' / '.join(self.models)} model(s), not {plant.name!r}",
                             f"{where}.type")

    def state_names(self, plant) -> tuple[str, ...]:
        """Names of the controller's own states (default: none)."""
        return ()

    def state_units(self, plant) -> tuple[str, ...]:
        return ()

    def estimator_states(self, plant) -> tuple[str, ...]:
        """The names among :meth:`state_names` of estimators that run in continuous time
        even when the command is sampled (a path follower's progress point); the others
        (integrators) make the controller continuous-only (default: none)."""
        return ()

    def check_reference(self, plant, gains, reference,  # noqa: B027 - optional hook
                        where: str = "controller.reference") -> None:
        """Host-side check that the controller, with ``gains``, can follow ``reference``
        (its direction of travel, say); :class:`InputError` naming ``where`` otherwise
        (default: any reference)."""

    @abc.abstractmethod
    def default_params(self, plant):
        """The controller's parameter pytree (gains) for ``plant``: an equinox module."""

    @abc.abstractmethod
    def command(self, plant, t, x, z, ref, gains, plant_params):
        """The plant's inputs (n_u,) at time ``t`` [s] from the measured plant state ``x``
        (n_x,), the controller's states ``z`` (n_z,), the reference sample ``ref``, the
        controller's ``gains`` and the plant's ``plant_params`` (module docstring's table)."""

    def state_rate(self, plant, t, x, z, ref, gains, plant_params):
        """``ż`` (n_z,) of the controller's states, same arguments as :meth:`command`
        (default: none)."""
        import jax.numpy as jnp

        return jnp.zeros((0,), dtype=x.dtype)

    #: ``(gain, test, what is expected)`` rules checked by :meth:`validate_params`: ``test``
    #: takes the gain as a float numpy array and returns where it is acceptable.
    gain_rules: ClassVar[tuple] = ()

    def validate_params(self, p) -> None:
        """Host-side checks of the gains ``p`` against :attr:`gain_rules`; raise
        :class:`InputError` naming ``controller.gains.<name>`` (a gain that would divide by
        zero, say)."""
        import numpy as np

        for k, ok, want in self.gain_rules:
            v = np.asarray(getattr(p, k), float)
            if not np.all(ok(v)):
                raise InputError(f"{k} = {v.tolist()}; expected {want}", f"controller.gains.{k}")

    def tracked_pose(self, plant, x, plant_params):
        """The pose ``(x, y, θ)`` ([m], [m], [rad] jax scalars) of the plant state ``x``
        (n_x,) that the controller steers onto the reference, whose errors the closed loop
        reports (default: the plant's ``pose_names`` states, :func:`plant_pose`; a controller
        of a trailer chain's tractor returns the tractor's, from ``plant_params``)."""
        return plant_pose(plant, x)

    def structure_key(self):
        """What decides the compiled program (hashable); default ``repr(self)``."""
        return repr(self)

    def limit(self, plant, cmd, u_min, u_max):
        """The inputs (n_u,) applied for the command ``cmd`` (n_u,) within the limits
        ``u_min``, ``u_max`` (n_u,): default each input clipped, ``clip(c, u_min, u_max)``;
        a wheel-speed controller scales the whole command (:mod:`wmrsim.control.drive`)."""
        import jax.numpy as jnp

        return jnp.clip(cmd, u_min, u_max)

    def rate_step(self, plant, held, target, step):
        """A sampled loop's new held inputs (n_u,) moving from ``held`` towards ``target`` by
        at most ``step`` = ρ T per input (inf: no limit): default each input separately,
        ``held + clip(target − held, −step, step)``."""
        import jax.numpy as jnp

        new = held + jnp.clip(target - held, -step, step)
        return jnp.where(jnp.isfinite(step), new, target)

    @classmethod
    def build(cls, plant, plant_params, options: Mapping, gains: Mapping, where: str):
        """``(controller, params)`` from a scenario's ``[controller]`` table: ``options``
        (the controller's dataclass fields) and ``gains`` (fields of its parameter pytree).
        A controller whose gains are designed from the plant (LQR) overrides this."""
        fields = [f.name for f in dataclasses.fields(cls)]
        for k in options:
            if k not in fields:
                raise InputError(f"unknown option {shown(k)}{suggest(str(k), fields)} of the "
                                 f"{cls.name!r} controller; its options are: "
                                 f"{', '.join(fields) or '(none)'}", f"{where}.{k}")
        try:
            ctrl = cls(**options)
        except TypeError as e:
            raise InputError(f"bad options for the {cls.name!r} controller: {e}", where) from None
        ctrl.check(plant, where)
        return ctrl, gains_from(ctrl.default_params(plant), gains, f"{where}.gains")
