"""The contract every wheel–ground friction law follows (one plug-in per file).

A friction law maps the velocity ``v`` [m/s] of a contact point relative to the ground (one
direction: longitudinal or lateral) and the law's own internal states ``z`` to the
**resistive** force ``F`` [N] — the force the ground exerts on the robot is ``−F``::

    F = law.force(v, z, p)            v: (k,)   z: (k, n_z)   → (k,)
    ż = law.state_rate(v, z, p)       → (k, n_z)              (static laws: n_z = 0)

"Resistive" fixes the sign for every law: at constant ``v`` the force has the sign of ``v``
(``F_ss(v) v ≥ 0``), so friction opposes the contact velocity (docs/physics.md §3). ``k`` is the
number of contacts (4 for a skid-steer robot); the functions are pure ``jax.numpy`` and are
vectorised over contacts, so they are traced into the model's compiled right-hand side.

A *normalised* law (``normalised = True``, e.g. the tire LuGre model) returns a friction
coefficient [–] instead of a force; the model multiplies it (and :meth:`FrictionLaw.storage`)
by the contact's normal load ``F_n`` [N].

Parameters are a separate frozen pytree (an :class:`equinox.Module`, subclass of
:class:`FrictionParams`), so new values reuse the compiled program; values are checked at
construction (:class:`~wmrsim.errors.InputError` naming the key) and :meth:`FrictionLaw.caveats`
lists legal-but-questionable choices (the model turns them into :class:`FrictionWarning`).
The law object itself is a frozen, hashable dataclass holding only *structure* (flags that
change the equations, e.g. LuGre's velocity-dependent damping).

Adding a law: one file in ``wmrsim/friction/`` with a :class:`FrictionParams` subclass and a
:class:`FrictionLaw` subclass, one entry in :data:`wmrsim.registry.FRICTION_LAWS`, and tests
(see docs/friction.md).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import ClassVar

import equinox as eqx
import numpy as np

from ..errors import InputError, suggest

__all__ = ["FrictionLaw", "FrictionParams", "FrictionWarning", "check_nonneg", "read_delta",
           "safe_pow", "stribeck_curve"]


class FrictionWarning(UserWarning):
    """A friction parameter set that is legal but physically questionable (e.g. LuGre
    parameters that violate the passivity condition)."""


def _concrete(v) -> bool:
    """True for a host value (float, numpy array, concrete jax array), False for a tracer."""
    try:
        np.asarray(v, dtype=float)
    except Exception:  # jax tracers refuse conversion
        return False
    return True


class FrictionParams(eqx.Module):
    """Base of every friction law's parameter pytree (floats, or arrays for batches).

    Subclasses declare their fields with defaults and units in the class docstring, and
    implement :meth:`problems`. Construction with concrete values runs the checks (tracers,
    as inside ``jax.jit``, are not checked).
    """

    #: One line per field: name → unit (for docs, plots and error messages).
    units: ClassVar[dict[str, str]] = {}

    @classmethod
    def problems(cls, values: Mapping[str, np.ndarray]) -> list[tuple[str, str]]:
        """``(key, message)`` for every value that cannot be used (default: non-finite)."""
        return [(k, f"{k} = {v}; expected a finite number") for k, v in values.items()
                if not np.all(np.isfinite(v))]

    def values(self) -> dict[str, np.ndarray]:
        """The parameters as numpy arrays by field name."""
        return {f.name: np.asarray(getattr(self, f.name), dtype=float) for f in fields(self)}

    def __check_init__(self):
        if all(_concrete(getattr(self, f.name)) for f in fields(self)):
            bad = self.problems(self.values())
            if bad:
                k, msg = bad[0]
                raise InputError(msg, f"{type(self).__name__}.{k}")


def check_nonneg(values, keys, strict=False) -> list[tuple[str, str]]:
    """Problems for ``keys`` that are negative (``strict``: not > 0)."""
    out = []
    for k in keys:
        v = values[k]
        bad = np.any(v <= 0) if strict else np.any(v < 0)
        if bad:
            out.append((k, f"{k} = {_fmt(v)}; expected {'> 0' if strict else '≥ 0'}"))
    return out


def _fmt(v) -> str:
    a = np.asarray(v)
    return f"{float(a):g}" if a.ndim == 0 else np.array2string(a, precision=4)


def safe_pow(a, p):
    """``a**p`` for ``a ≥ 0`` with a finite derivative at ``a = 0`` (0 there; jnp).

    ``|v/vs|^δ`` with δ < 1 has an infinite slope at 0, and ``0**δ`` differentiated naively
    gives ``0·∞ = nan`` in a Jacobian (implicit solvers need one); the double ``where`` keeps
    the value exact and the derivative 0 at ``a = 0``.
    """
    import jax.numpy as jnp

    pos = a > 0
    safe = jnp.where(pos, a, 1.0)
    return jnp.where(pos, safe**p, 0.0)


def stribeck_curve(v, low, high, vs, delta: float):
    """``g(v) = low + (high − low) exp(−|v / vs|^δ)`` (jnp; the LuGre/Stribeck curve).

    ``v`` (k,) [m/s]; ``low`` = Fc, ``high`` = Fs [N] (or μc, μs [–]); ``vs`` [m/s]; δ [–], a
    Python float (structure: δ = 2 is a product, δ = 1 an abs, others a safe power).
    """
    import jax.numpy as jnp

    a = v / vs
    if delta == 2.0:
        e = a * a
    elif delta == 1.0:
        e = jnp.abs(a)
    else:
        e = safe_pow(jnp.abs(a), delta)
    return low + (high - low) * jnp.exp(-e)


def read_delta(values, where: str, default: float) -> float:
    """The exponent δ from a scenario table (key ``delta``, > 0), or ``default``."""
    from ..expr import parse_quantity

    if not isinstance(values, Mapping) or "delta" not in values:
        return default
    d = parse_quantity(values["delta"], f"{where}.delta").value
    if not (math.isfinite(d) and d > 0):
        raise InputError(f"delta = {d:g}; expected a finite exponent > 0", f"{where}.delta")
    return float(d)


@dataclass(frozen=True)
class FrictionLaw(abc.ABC):
    """Abstract friction law (see module docstring). Subclasses are frozen dataclasses whose
    fields are structural flags, and set the class attributes below."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    #: The parameter pytree class.
    params_class: ClassVar[type[FrictionParams]] = FrictionParams
    #: Names and units of the internal states of one contact (e.g. ``("z",)``, ``("m",)``).
    state_names: ClassVar[tuple[str, ...]] = ()
    state_units: ClassVar[tuple[str, ...]] = ()
    #: ``force`` is a coefficient [–] to multiply by the normal load (tire models).
    normalised: ClassVar[bool] = False
    #: The law is written on the slip velocity of a spinning wheel (needs wheel-spin states).
    needs_wheel_spin: ClassVar[bool] = False
    #: ``params_class.problems`` and :meth:`caveats`, given parameters whose values carry a
    #: leading robot axis, report a problem (a caveat) whenever one robot's own values would:
    #: every check elementwise. A batch of robots is then checked in one call
    #: (``wmrsim.sim.batch``); default False (robot by robot).
    checks_batches: ClassVar[bool] = False

    @property
    def n_states(self) -> int:
        """Internal states per contact."""
        return len(self.state_names)

    def default_params(self) -> FrictionParams:
        """The law's parameters with their default values."""
        return self.params_class()

    @abc.abstractmethod
    def force(self, v, z, p):
        """Resistive force ``F(v, z)``: ``v`` (k,) [m/s], ``z`` (k, n_z) → (k,) [N] (or [–]
        for a normalised law)."""

    def state_rate(self, v, z, p):
        """``ż = f(v, z)``: (k, n_z) (default: no states)."""
        import jax.numpy as jnp

        return jnp.zeros(jnp.shape(v) + (0,))

    @abc.abstractmethod
    def steady_force(self, v, p):
        """Steady-state force ``F_ss(v)`` at constant ``v`` (internal states settled):
        ``v`` (k,) [m/s] → (k,) [N] (jnp). For static laws this is :meth:`force`."""

    def steady_states(self, v, p):
        """Settled internal states at constant ``v``: (k, n_z) (default: no states)."""
        import jax.numpy as jnp

        return jnp.zeros(jnp.shape(v) + (0,))

    def storage(self, z, p):
        """Energy stored in the law's states [J] (per unit normal load for normalised laws),
        (k,) (default 0; LuGre: ``½ σ0 z²``)."""
        import jax.numpy as jnp

        return jnp.zeros(jnp.shape(z)[:-1])

    def storage_rate(self, v, z, p):
        """``d/dt storage = ∂S/∂z · ż``, (k,) [W] (default 0)."""
        import jax.numpy as jnp

        return jnp.zeros(jnp.shape(z)[:-1])

    def caveats(self, p) -> list[str]:
        """Warnings for legal but questionable values (default none)."""
        return []

    def flags(self) -> dict:
        """The structural flags (dataclass fields) as a dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_mapping(cls, values: Mapping, where: str) -> tuple[FrictionLaw, FrictionParams]:
        """Build ``(law, params)`` from a scenario table of numbers (expressions allowed).

        Unknown keys, non-numbers and bad values raise :class:`InputError` naming
        ``<where>.<key>``. The default builds ``cls()`` and reads every params field; laws
        with structural flags set by keys override it.
        """
        return cls(), cls.params_from_mapping(values, where)

    @classmethod
    def params_from_mapping(cls, values: Mapping, where: str,
                            extra: tuple[str, ...] = ()) -> FrictionParams:
        """Parameters from a mapping (see :meth:`from_mapping`); ``extra``: keys accepted but
        handled by the caller."""
        from ..expr import parse_quantity

        if not isinstance(values, Mapping):
            raise InputError(f"expected a table of the {cls.name} law's parameters", where)
        pc = cls.params_class
        names = [f.name for f in fields(pc)]
        vals: dict[str, float] = {}
        for k, v in values.items():
            if k in extra:
                continue
            if k not in names:
                raise InputError(f"unknown key {k!r}{suggest(k, names)}; the {cls.name} law's "
                                 f"parameters are {_listing(pc)}", where)
            q = parse_quantity(v, f"{where}.{k}").value
            if not math.isfinite(q):
                raise InputError(f"got {q}; expected a finite number", f"{where}.{k}")
            vals[k] = q
        full = {f.name: np.asarray(vals.get(f.name, getattr(pc(), f.name)), dtype=float)
                for f in fields(pc)}
        bad = pc.problems(full)
        if bad:
            k, msg = bad[0]
            raise InputError(msg, f"{where}.{k}")
        return pc(**{k: float(v) for k, v in full.items()})


def _listing(pc: type[FrictionParams]) -> str:
    return ", ".join(f"{f.name} [{pc.units.get(f.name, '–')}]" for f in fields(pc))
