"""Noise tuning: the process and measurement noise that make the logs most likely.

A Gaussian filter's innovations ``ν_k`` with covariances ``S_k`` give the log-likelihood of
the measurements under the model and its noise (the prediction-error decomposition),

    ℓ(θ) = Σ_runs Σ_k Σ_blocks log 𝒩(ν_k; 0, S_k(θ)),

which the square-root EKF computes (:func:`~wmrsim.estimation.gaussian.ekf_arrays`) and JAX
differentiates. :func:`tune_noise` maximises it over the free noise quantities — white-noise
densities on states, input perturbations, sensor standard deviations — in logarithms
``θ = log value`` (positive by construction), with optimistix's BFGS from the values the
StateSpace and Measurements carry (on ``−ℓ`` divided by the number of measured components,
so that its gradient is of order one). Several logs of one robot are fitted together.

The intervals come from the curvature at the optimum (the observed information): with ``H`` the
Hessian of ``−ℓ`` in ``θ`` (central differences of the exact gradient), ``se(θ_i) = √(H⁻¹)_ii``
and the ``level`` interval is ``exp(θ_i ± z se_i)``, ``z = Φ⁻¹((1 + level)/2)``: asymptotic,
like the fit's. A quantity is reported *not determined* where ``H`` is not positive definite
along it (a direction of eigenvalue ≤ ``1e-9 · λ_max`` with a component above 0.1 on it), or
where its interval spans more than a factor of 10 either side (``z se > ln 10``): the logs
cannot tell its value. ``converged`` rests on the solver's own status and on the gradient at the
end (``max |∂ℓ/∂θ| ≤ 1e-3``, i.e. a tenth of a percent change of any value moves ℓ by less than
1e-6).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from .._float64 import with_float64
from ..errors import InputError
from .epochs import Epochs
from .measurements import Measurement
from .model import StateSpace

__all__ = ["NoiseFit", "tune_noise", "noise_names"]

#: Largest |∂ℓ/∂θ| at the optimum for ``converged`` (module docstring).
GRAD_TOL = 1e-3
#: An interval wider than this factor either side: the quantity is not determined.
WIDE = 10.0


def noise_names(ss: StateSpace, measurements: Sequence[Measurement]) -> tuple[str, ...]:
    """Every noise quantity :func:`tune_noise` can free: ``state_density.<state>``,
    ``input_sigma.<input>``, ``sigma.<measurement>.<column>`` and ``sigma.<measurement>``
    (all its components as one value)."""
    out = [f"state_density.{s}" for s in ss.names]
    out += [f"input_sigma.{u}" for u in ss.input_names]
    for m in measurements:
        out.append(f"sigma.{m.name}")
        out += [f"sigma.{m.name}.{c}" for c in m.columns]
    return tuple(out)


@dataclass(frozen=True)
class NoiseFit:
    """The result of :func:`tune_noise`: for each free quantity (``names``) its start and
    tuned ``values`` [its unit: unit²/s for a density, the input's or sensor's unit for a
    standard deviation], the ``level`` interval ``low``–``high``, ``determined`` (bool, module
    docstring); ``loglik`` and ``loglik_start`` the summed log-likelihoods; ``converged``
    with its ``message``; ``iterations`` the solver's steps."""

    names: tuple[str, ...]
    start: np.ndarray
    values: np.ndarray
    low: np.ndarray
    high: np.ndarray
    determined: np.ndarray
    loglik: float
    loglik_start: float
    converged: bool
    message: str
    iterations: int
    level: float

    def apply(self, ss: StateSpace, measurements: Sequence[Measurement]):
        """``(ss, measurements)`` with the tuned values in place of the free ones."""
        q, s, sig = _unpack(ss, measurements, self.names, np.log(self.values))
        return (replace(ss, state_density=np.asarray(q), input_sigma=np.asarray(s)),
                [replace(m, sigma=np.asarray(v)) for m, v in zip(measurements, sig,
                                                                  strict=True)])

    def as_dict(self) -> dict:
        """Plain numbers for ``meta.json``."""
        return {"level": self.level, "converged": self.converged, "message": self.message,
                "iterations": self.iterations, "loglik": self.loglik,
                "loglik_start": self.loglik_start,
                "values": {n: {"start": float(a), "value": float(v), "low": float(lo),
                               "high": float(hi), "determined": bool(d)}
                           for n, a, v, lo, hi, d in zip(self.names, self.start, self.values,
                                                         self.low, self.high,
                                                         self.determined, strict=True)}}


def _start(ss, measurements, free):
    """The start values of the free quantities and the check of their names."""
    known = noise_names(ss, measurements)
    if not free:
        raise InputError("expected at least one noise quantity to tune; the quantities: "
                         f"{', '.join(known)}", "free")
    if len(set(free)) != len(free):
        raise InputError(f"a quantity is named twice in {list(free)}", "free")
    meas = {m.name: m for m in measurements}
    out = []
    for name in free:
        if name not in known:
            from ..errors import suggest

            raise InputError(f"unknown noise quantity {name!r}{suggest(name, known)}; "
                             f"expected one of {', '.join(known)}", "free")
        kind, _, rest = name.partition(".")
        if kind == "state_density":
            v = float(ss.state_density[ss.names.index(rest)])
        elif kind == "input_sigma":
            v = float(ss.input_sigma[ss.input_names.index(rest)])
        else:
            mname, _, col = rest.partition(".")
            m = meas[mname]
            if col:
                v = float(m.sigma[m.columns.index(col)])
            else:
                if not np.allclose(m.sigma, m.sigma[0], rtol=0, atol=0):
                    raise InputError(f"{name}: its components start at different values "
                                     f"{m.sigma.tolist()}; free them one by one "
                                     f"(sigma.{mname}.<column>)", "free")
                v = float(m.sigma[0])
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} starts at {v!r}; a tuned quantity needs a start value "
                             "> 0 (it is tuned in logarithms)", "free")
        out.append(v)
    return np.asarray(out)


def _hessian(value_grad, theta, h: float = 1e-4) -> np.ndarray:
    """The Hessian of ℓ at ``theta`` by central differences of its exact gradient (step
    ``h`` in log-value: relative error ≈ h² of ℓ's third derivative), symmetrised. (Forward
    mode through the square-root filter's QR steps gives NaN where reverse mode does not.)"""
    p = theta.size
    H = np.empty((p, p))
    for j in range(p):
        e = np.zeros(p)
        e[j] = h
        H[:, j] = (np.asarray(value_grad(theta + e)[1])
                   - np.asarray(value_grad(theta - e)[1])) / (2 * h)
    return 0.5 * (H + H.T)


def _unpack(ss, measurements, free, theta):
    """``(state_density, input_sigma, sigmas)`` with ``exp(theta)`` at the free places
    (traceable in ``theta``)."""
    import jax.numpy as jnp

    q = jnp.asarray(ss.state_density, dtype=float)
    s = jnp.asarray(ss.input_sigma, dtype=float)
    sig = [jnp.asarray(m.sigma, dtype=float) for m in measurements]
    index = {m.name: i for i, m in enumerate(measurements)}
    for j, name in enumerate(free):
        v = jnp.exp(theta[j])
        kind, _, rest = name.partition(".")
        if kind == "state_density":
            q = q.at[ss.names.index(rest)].set(v)
        elif kind == "input_sigma":
            s = s.at[ss.input_names.index(rest)].set(v)
        else:
            mname, _, col = rest.partition(".")
            i = index[mname]
            m = measurements[i]
            sig[i] = sig[i].at[m.columns.index(col)].set(v) if col else jnp.full_like(sig[i], v)
    return q, s, tuple(sig)


@with_float64
def tune_noise(ss: StateSpace, measurements: Sequence[Measurement],
               runs: Sequence[tuple[Epochs, np.ndarray, np.ndarray]], free: Sequence[str], *,
               level: float = 0.95, max_steps: int = 200, rtol: float = 1e-8,
               atol: float = 1e-8) -> NoiseFit:
    """Maximise the EKF's log-likelihood of ``runs`` — a sequence of ``(epochs, x0, P0)``,
    one per log — over the noise quantities ``free`` (:func:`noise_names`), from the values
    in ``ss`` and ``measurements`` (module docstring). ``level``: the intervals' confidence
    level in (0, 1); ``max_steps``, ``rtol``, ``atol``: optimistix BFGS's. Returns a
    :class:`NoiseFit`; a run that does not converge says so (``converged`` False, with the
    reason), never raises."""
    import jax
    import jax.numpy as jnp
    import optimistix as optx
    from scipy.stats import norm

    from .gaussian import _check, ekf_arrays

    measurements = tuple(measurements)
    free = tuple(free)
    if not (isinstance(level, float) and 0 < level < 1):
        raise InputError(f"expected a confidence level in (0, 1), got {level!r}", "level")
    if not runs:
        raise InputError("expected at least one run (epochs, x0, P0)", "runs")
    checked = []
    for i, run in enumerate(runs):
        if len(run) != 3:
            raise InputError("expected (epochs, x0, P0)", f"runs[{i}]")
        ep, x0, P0 = run
        x0, P0 = _check(ss, measurements, ep, x0, P0)
        checked.append((jnp.asarray(ep.t), tuple(jnp.asarray(ep.y[m.name])
                                                 for m in measurements),
                        jnp.asarray(x0), jnp.asarray(P0)))
    start = _start(ss, measurements, free)

    def loglik(theta):
        q, s, sig = _unpack(ss, measurements, free, theta)
        noise = {"state_density": q, "input_sigma": s, "sigma": sig}
        return sum(ekf_arrays(ss, measurements, t, ys, x0, P0, noise)["loglik"]
                   for t, ys, x0, P0 in checked)

    value_grad = jax.jit(jax.value_and_grad(loglik))
    theta0 = jnp.log(jnp.asarray(start))
    ll0 = float(value_grad(theta0)[0])
    if not math.isfinite(ll0):
        raise InputError("the log-likelihood at the start values is not finite; check the "
                         "start values and the logs", "free")
    # the solver sees −ℓ per measured component (its gradient of order one: the first
    # step of a BFGS from the identity stays within a few e-folds of the start)
    count = sum(int(np.isfinite(np.asarray(y)).sum()) for _t, ys, _x, _P in checked
                for y in ys)
    if count == 0:
        raise InputError("the runs have no measurement to tune on", "runs")
    sol = optx.minimise(lambda th, _: -loglik(th) / count,
                        optx.BFGS(rtol=rtol, atol=atol), theta0, max_steps=max_steps,
                        throw=False)
    theta = sol.value
    ll1, grad = value_grad(theta)
    ll1, grad = float(ll1), np.asarray(grad)
    H = -_hessian(value_grad, np.asarray(theta))
    ok_solver = sol.result == optx.RESULTS.successful
    gmax = float(np.max(np.abs(grad)))
    converged = bool(ok_solver and math.isfinite(ll1) and gmax <= GRAD_TOL)
    if converged:
        message = f"converged in {int(sol.stats['num_steps'])} steps"
    elif not ok_solver:
        why = str(optx.RESULTS[sol.result]).strip().split(". ")[0].rstrip(".")
        message = f"the solver stopped after {int(sol.stats['num_steps'])} steps: {why}"
    else:
        message = f"the gradient at the end is {gmax:.2g} (> {GRAD_TOL:g})"
    z = float(norm.ppf(0.5 + level / 2))
    th = np.asarray(theta)
    if not np.all(np.isfinite(H)):
        # the curvature is not defined there (a noise driven to zero degenerates the
        # square roots): nothing is determined
        nan = np.full(len(free), np.nan)
        return NoiseFit(free, start, np.exp(th), nan, nan, np.zeros(len(free), bool), ll1,
                        ll0, False, message + "; the curvature at the end is not finite",
                        int(sol.stats["num_steps"]), level)
    lam, V = np.linalg.eigh(0.5 * (H + H.T))
    flat = lam <= 1e-9 * max(float(lam.max()), 1e-300)
    se = np.sqrt(np.maximum(np.einsum("ij,j,ij->i", V[:, ~flat], 1.0 / lam[~flat],
                                      V[:, ~flat]), 0.0))
    null = np.any(np.abs(V[:, flat]) > 0.1, axis=1) if flat.any() else np.zeros(len(free), bool)
    se = np.where(null, np.inf, se)
    determined = np.isfinite(se) & (z * se <= math.log(WIDE))
    with np.errstate(over="ignore"):
        low, high = np.exp(th - z * se), np.exp(th + z * se)
    return NoiseFit(free, start, np.exp(th), low, high, determined, ll1, ll0, converged,
                    message, int(sol.stats["num_steps"]), level)
