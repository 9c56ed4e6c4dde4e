"""The controller contract: a pure function of time, measured state, reference and its own
parameters, returning the plant model's inputs.

A controller is a small frozen dataclass (its *structure*: options that change the program,
e.g. which states an LQR regulates) plus pure functions over a separate parameter pytree (its
gains, an equinox module), in the argument order used everywhere in wmrsim::

    u = controller.command(plant, t, x, z, ref, p, pp)    x: (n_x,) measured plant state
                                                          z: (n_z,) controller states
                                                          ref: RefSample at t
                                                          p: the controller's parameters
                                                          pp: the plant's parameters
                                                          returns (n_u,), the plant's inputs
    ż = controller.state_rate(plant, t, x, z, ref, p, pp) (n_z,), e.g. an integrator's error

``command`` and ``state_rate`` are plain ``jax.numpy`` with no Python branching on traced
values, so a closed loop (:class:`wmrsim.control.ClosedLoop`) is an ordinary model: the engine
compiles, batches and differentiates it like any other. Controller states become extra states
of the closed loop, named by :meth:`Controller.state_names`.

To add a controller: one file in ``wmrsim/control/controllers/`` with a subclass of
:class:`Controller` (its literature reference and equations in the docstring), one entry in
:data:`wmrsim.control.CONTROLLERS` (docs/control.md).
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

    def check_reference(self, plant, p, reference,  # noqa: B027 - optional hook
                        where: str = "controller.reference") -> None:
        """Host-side check that the controller, with gains ``p``, can follow ``reference``
        (its direction of travel, say); :class:`InputError` naming ``where`` otherwise
        (default: any reference)."""

    @abc.abstractmethod
    def default_params(self, plant):
        """The controller's parameter pytree (gains) for ``plant``: an equinox module."""

    @abc.abstractmethod
    def command(self, plant, t, x, z, ref, p, pp):
        """The plant's inputs (n_u,) (module docstring)."""

    def state_rate(self, plant, t, x, z, ref, p, pp):
        """``ż`` (n_z,) of the controller's states (default: none)."""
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

    def tracked_pose(self, plant, x, pp):
        """The pose ``(x, y, θ)`` the controller steers onto the reference, whose errors the
        closed loop reports (default: the plant's ``pose_names`` states, :func:`plant_pose`;
        a controller of a trailer chain's tractor returns the tractor's)."""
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
