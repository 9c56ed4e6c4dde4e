"""The model contract every wheeled-robot model follows.

A model is a small, frozen, hashable description of *structure* (which states, which inputs,
which wheels) plus pure functions over a separate parameter pytree::

    ẋ = model.rhs(t, x, u, params)          x: (n_x,), u: (n_u,), returns (n_x,)
    d = model.derived(t, x, u, params)      returns (n_d,)

``rhs`` and ``derived`` are written in ``jax.numpy`` with no Python branching on traced values,
so they can be jit-compiled, vmapped over robots and differentiated. Because the model object is
the static part, simulations compile once per model structure; new parameter values reuse the
compiled code. Parameters are frozen pytrees (equinox modules) of floats/arrays.

What a model author writes, and what is optional. Only the first group is required; every
other member has a default here, on :class:`Model`, so a model that does not need it says
nothing about it (the minimal model of docs/extending.md is a dozen lines):

================  =====================================================================
required          ``name``, ``description``; ``state_names``, ``state_units``,
(the physics)     ``input_names``, ``input_units``; ``default_params()``;
                  ``rhs(t, x, u, params)``
optional physics  ``derived_names``, ``derived_units``, ``derived`` (default: none);
                  ``event_names``, ``events`` (default: none); ``has_reset``,
                  ``next_reset``, ``reset`` (default: no resets); ``validate_params``
                  (default: no checks), ``parameter_order`` (default: none);
                  ``wheelbase_param`` (default: None, no wheelbase parameter)
engine hints      ``structure_key`` (default ``repr(self)``), ``stiffness_probes``
                  (default: the initial state), ``batch_rhs`` (default: ``rhs``),
                  ``validates_batches`` (default False)
report hooks      ``pose_names`` (default ``x, y, theta``), ``steer_columns`` (default
                  none), ``event_message`` (default "the run stopped"), ``report``
                  (default ``{}``), ``params_dict`` (default: the pytree's fields)
wrapping          ``plant`` (the robot's own model: the model itself), ``plant_params``
                  (its parameters: ``params``), ``is_closed_loop`` (False);
                  :class:`wmrsim.control.ClosedLoop` answers its wrapped plant and True
================  =====================================================================

The engine (:mod:`wmrsim.sim`) calls the physics and the engine hints; the scenario layer and
the figures call the report hooks; nobody else reads a model. A model knows physics only:
scenario files are read into models and parameters by the scenario layer
(:mod:`wmrsim.registry.readers`), and its figures are drawn by :mod:`wmrsim.viz`. The engine
evaluates ``rhs``/``derived``/``events`` in its own way (e.g. it lowers ``sin`` and ``cos`` to
fused polynomials, :mod:`wmrsim.sim._lowering`): write them in plain ``jax.numpy``.

To add a model: one new file in ``wmrsim/models/`` with a subclass of :class:`Model`, one entry
in :mod:`wmrsim.registry` (see docs/extending.md), plus its tests; the contract test in
``tests/models/test_contract.py`` runs over every registered model.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import numpy as np

__all__ = ["Model"]


class _ItsOwnPlant:
    """:attr:`Model.plant` of a model that wraps nothing: the model itself. Only ``__get__``
    (a non-data descriptor), so that a wrapper's dataclass field ``plant``
    (:class:`wmrsim.control.ClosedLoop`'s) stores the wrapped model in its instance instead."""

    def __get__(self, obj, owner=None):
        return self if obj is None else obj


class Model(abc.ABC):
    """Abstract base of every model (see module docstring for which members are required).

    Subclasses are frozen dataclasses and define the class attributes :attr:`name`,
    :attr:`description`, the four name/unit members of the states and inputs,
    :meth:`default_params` and :meth:`rhs`; everything else is optional.
    """

    # == required: the physics ================================================================
    #: The registry name (``[model] type`` in scenario files).
    name: ClassVar[str] = ""
    #: One line, what ``wmrsim list`` prints.
    description: ClassVar[str] = ""

    @property
    @abc.abstractmethod
    def state_names(self) -> tuple[str, ...]:
        """Names of the states, (n_x,): trajectory columns, scenario keys, plot labels."""

    @property
    @abc.abstractmethod
    def state_units(self) -> tuple[str, ...]:
        """Units of the states, (n_x,) (``"m"``, ``"rad"``, ``"m/s"``, …)."""

    @property
    @abc.abstractmethod
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs, (n_u,)."""

    @property
    @abc.abstractmethod
    def input_units(self) -> tuple[str, ...]:
        """Units of the inputs, (n_u,)."""

    @abc.abstractmethod
    def default_params(self):
        """The parameter pytree with the model's own values (an equinox module)."""

    @abc.abstractmethod
    def rhs(self, t, x, u, params):
        """State derivative ``ẋ = f(t, x, u, params)``: ``t`` [s], ``x`` (n_x,), ``u``
        (n_u,) → (n_x,) jax array, in the units of :attr:`state_units` per second."""

    # == optional physics =====================================================================
    @property
    def derived_names(self) -> tuple[str, ...]:
        """Names of the derived columns, (n_d,) (default: none)."""
        return ()

    @property
    def derived_units(self) -> tuple[str, ...]:
        """Units of the derived columns, (n_d,) (default: none)."""
        return ()

    def derived(self, t, x, u, params):
        """Derived quantities at one sample: (n_d,) jax array (default: none)."""
        import jax.numpy as jnp

        return jnp.zeros((0,), dtype=x.dtype)

    #: Names of the model's terminating events (e.g. ``jackknife_1``); see :meth:`events`.
    event_names: ClassVar[tuple[str, ...]] = ()

    def events(self, t, x, u, params):
        """Event functions, (n_events,) real jax array: the run stops, with status ``"event"``,
        where one crosses from positive to ≤ 0 (located by root finding). Default: none."""
        import jax.numpy as jnp

        return jnp.zeros((0,), dtype=x.dtype)

    #: Whether the model has state resets at its jump times (:meth:`reset`; a sampled
    #: controller's zero-order hold). False: the engine's programs are unchanged.
    has_reset: ClassVar[bool] = False

    def next_reset(self, t, t0):
        """The first reset time after ``t`` (traceable; ``t0`` the start of the run) [s]:
        the engine steps onto it and applies :meth:`reset` there. Used only when
        :attr:`has_reset`."""
        raise NotImplementedError

    def reset(self, t, x, u, params):
        """The state after a reset at time ``t`` (each :meth:`next_reset`, and the start
        ``t0``): (n_x,). Called only when :attr:`has_reset`; default: ``x``."""
        return x

    def validate_params(self, params) -> None:  # noqa: B027 - optional hook, default: no checks
        """Host-side checks of parameter values; raise InputError naming the parameter."""

    def parameter_order(self) -> list[tuple[tuple[str, ...], tuple[str, ...]]]:
        """Ordering rules among the parameters that :meth:`validate_params` enforces, as
        ``(lower path, upper path)`` pairs (``(("friction", "Fc"), ("friction", "Fs"))``): a
        fit with both free keeps them in order. Default: none."""
        return []

    #: The field of the parameter pytree that is the wheelbase [m] of a car-like model
    #: (the bicycle's ``d``): car-like controllers read the plant's geometry from there, so
    #: a sweep over it reaches the controller too. None (default): no such parameter.
    wheelbase_param: ClassVar[str | None] = None

    # == engine hints (the engine's business; the defaults are right for most models) =======
    def structure_key(self):
        """What decides the compiled program: everything about the model that is not a
        parameter value (hashable). Models compare and hash by it, and the engine's caches key
        on it, so two models with the same key share compiled simulations. Default:
        ``repr(self)``."""
        return repr(self)

    def stiffness_probes(self, x0, inputs, t_span, params) -> list:
        """Representative ``(t, x)`` pairs at which :func:`wmrsim.sim.stiffness.choose_solver`
        estimates the stiffness of a run (``x0`` (n_x,), ``inputs`` the model's signals,
        ``t_span`` ``(t0, t1)``). Default: the initial state only; a model whose stiffness
        grows as it moves (the skid-steer's bristles) returns states it will reach."""
        return [(float(t_span[0]), x0)]

    def batch_rhs(self, t, x, u, params):
        """Optional: :meth:`rhs` as the stacked batch evaluates it (``vmap`` over thousands of
        robots). The same values, possibly arranged for vectorisation across robots: under
        ``vmap`` a short per-wheel array becomes a ``(robots, 4)`` array whose minor axis of 4
        defeats vectorisation, where four scalars become four contiguous ``(robots,)``
        vectors, while a single robot runs faster on the arrays (the skid-steer model offers
        both forms; docs/performance.md has the figures). Default: :meth:`rhs`."""
        return self.rhs(t, x, u, params)

    #: :meth:`validate_params`, given a parameter pytree whose per-robot leaves carry a leading
    #: robot axis, raises or warns whenever one robot's own parameters would (every check
    #: elementwise): a batch is then checked in one call, and robot by robot only when that
    #: call raises or warns (for the robot's index and message). Default False: robot by robot.
    validates_batches: ClassVar[bool] = False

    # == report hooks (results, meta.json and figures) ========================================
    #: Names of the pose states drawn by plots and animations.
    pose_names: ClassVar[tuple[str, str, str]] = ("x", "y", "theta")

    #: Trajectory columns holding one steering angle per steering group [rad] (for drawing).
    steer_columns: ClassVar[tuple[str, ...]] = ()

    def event_message(self, name: str, t: float, x) -> str:
        """Words for an event that ended a run (``x``: the state at the event, numpy)."""
        return "the run stopped"

    def report(self, traj, params) -> dict:
        """Model-specific results for ``meta.json`` (e.g. feasibility, energy); default none."""
        return {}

    def params_dict(self, params) -> dict:
        """Parameters as plain floats/lists for ``meta.json``."""
        out = {}
        for k, v in vars(params).items():
            a = np.asarray(v)
            out[k] = a.item() if a.ndim == 0 else a.tolist()
        return out

    # == wrapping =============================================================================
    #: The robot's own model: a plain model is its own plant; a wrapper
    #: (:class:`wmrsim.control.ClosedLoop`) holds the model it wraps here. ``model.plant.name``
    #: is the robot's registry key (its figures, drawing, viewer and exports, a run's
    #: ``model`` field) for every model, where ``model.name`` is the wrapper's own.
    plant = _ItsOwnPlant()

    def plant_params(self, params):
        """The parameters of :attr:`plant` within ``params`` (this model's pytree): ``params``
        itself; a closed loop's ``params.plant``."""
        return params

    #: True for a model that wraps a plant under control (:class:`wmrsim.control.ClosedLoop`):
    #: the scenario layer asks this (its metrics, its control figure), not the members.
    is_closed_loop: ClassVar[bool] = False
