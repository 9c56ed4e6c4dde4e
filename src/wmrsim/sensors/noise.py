"""Inertial sensor noise in the continuous-time convention of Allan-variance datasheets.

An inertial channel measures ``y_k = truth_k + b_k + n_k`` at a fixed period ``Δt`` [s]:

* **white noise** of density ``N`` (``noise_density``: rad/s/√Hz for a gyro, m/s²/√Hz for an
  accelerometer): ``n_k ~ 𝒩(0, N² / Δt)``, independent;
* **bias random walk** of density ``K`` (``bias_walk``: rad/s²/√Hz, m/s³/√Hz):
  ``b_{k+1} = b_k + K √Δt w_k``, ``w_k ~ 𝒩(0, 1)``, from the initial bias ``b_0``.

This is the discretisation Kalibr and most IMU datasheets use; its Allan deviation is
``σ(τ) = N / √τ`` where white noise dominates (the value at τ = 1 s reads ``N``) and
``σ(τ) = K √(τ / 3)`` where the random walk does (the value at τ = 3 s reads ``K``), which
:func:`allan_deviation` measures (``tests/sensors/test_noise.py`` checks both slopes).
"""

from __future__ import annotations

import numpy as np

__all__ = ["imu_noise", "allan_deviation", "fit_allan"]


def imu_noise(rng: np.random.Generator, k: int, dt: float, noise_density: float,
              bias_walk: float, bias: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(noise, bias)``, each (k,): the white noise ``n_k`` and the bias ``b_k`` of ``k``
    samples at the period ``dt`` [s] (module docstring), drawn from ``rng``."""
    white = rng.standard_normal(k) * (noise_density / np.sqrt(dt))
    steps = rng.standard_normal(k) * (bias_walk * np.sqrt(dt))
    b = bias + np.concatenate([[0.0], np.cumsum(steps[:-1])]) if k else np.zeros(0)
    return white, b


def allan_deviation(y, dt: float, taus=None) -> tuple[np.ndarray, np.ndarray]:
    """The overlapping Allan deviation of the rate samples ``y`` (k,) at the period ``dt``
    [s]: ``(tau (j,) [s], adev (j,))`` with ``AVAR(τ) = ½ ⟨(ȳ_{i+m} − ȳ_i)²⟩`` over the
    overlapping averages ``ȳ_i`` of ``m = τ/Δt`` samples, computed from the cumulative sum
    (IEEE Std 952). ``taus``: the averaging times (rounded to whole samples; default: about
    ten per decade from ``dt`` to a ninth of the record)."""
    y = np.asarray(y, float)
    n = y.size
    if taus is None:
        ms = np.unique(np.round(np.logspace(0, np.log10(max(n // 9, 1)), 60)).astype(int))
    else:
        ms = np.unique(np.maximum(np.round(np.asarray(taus, float) / dt), 1).astype(int))
    ms = ms[2 * ms < n]
    theta = np.concatenate([[0.0], np.cumsum(y)]) * dt        # the integral of y
    adev = np.empty(ms.size)
    for j, m in enumerate(ms):
        tau = m * dt
        d = theta[2 * m:] - 2 * theta[m:-m] + theta[: -2 * m]
        adev[j] = np.sqrt(np.mean(d * d) / (2 * tau * tau))
    return ms * dt, adev


def fit_allan(tau, adev) -> tuple[float, float]:
    """``(noise_density, bias_walk)``: the white noise density ``N`` and bias random walk
    ``K`` of the Allan curve ``(tau, adev)`` (:func:`allan_deviation`), by least squares of
    ``AVAR(τ) = N²/τ + K² τ/3`` on relative residuals weighted by ``1/√τ`` (an Allan
    variance's relative spread grows like ``√(τ/T)`` over a record of length ``T``, so each
    τ counts by what it knows). A term the curve does not show comes out 0."""
    tau = np.asarray(tau, float)
    av = np.asarray(adev, float) ** 2
    w = 1.0 / np.sqrt(tau)
    a = np.column_stack([1.0 / tau, tau / 3.0]) / av[:, None] * w[:, None]
    sol, *_ = np.linalg.lstsq(a, w, rcond=None)
    n2, k2 = (max(float(v), 0.0) for v in sol)
    return float(np.sqrt(n2)), float(np.sqrt(k2))
