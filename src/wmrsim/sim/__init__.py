"""The simulation engine: one robot, a batch of robots, their results.

* :mod:`.integrate` — :func:`simulate` (host API) and :func:`solve` (pure JAX)
* :mod:`.batch` — :func:`simulate_batch` and :class:`BatchTrajectory`
* :mod:`.trajectory` — :class:`Trajectory`, one robot's labelled result
* :mod:`.outcome` — result codes, the status rules and their messages
* :mod:`.solvers` — integrators by name (diffrax)
* :mod:`.stiffness` — ``solver = "auto"`` and per-robot difficulty
* :mod:`.stacked` — a block of robots as one system
* :mod:`.cache` — the opt-in on-disk caches (:func:`enable_cache`)

The engine's private machinery (``_dopri5``, ``_rk4``, ``_blockdiag``, ``_lowering``,
``_sincos``) lives here too and is nobody else's business: models are plain ``jax.numpy``.
"""

from .batch import BatchTrajectory, simulate_batch, stack_params
from .cache import enable_cache
from .integrate import prepare, simulate, solve
from .solvers import SOLVERS, get_solver
from .stiffness import choose_solver
from .trajectory import Trajectory

__all__ = ["simulate", "solve", "prepare", "simulate_batch", "stack_params", "Trajectory",
           "BatchTrajectory", "choose_solver", "enable_cache", "SOLVERS", "get_solver"]
