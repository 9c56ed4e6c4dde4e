"""What a filter returns: the estimate, its covariance and the innovations of every update."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Innovations", "Estimate"]


@dataclass(frozen=True)
class Innovations:
    """One measurement's innovations over the epochs: ``nu`` (K, B, d) the innovation ``ν =
    y − h(x̂⁻)`` (angle components wrapped), NaN where there was no sample; ``nis`` (K, B)
    ``νᵀ S⁻¹ ν`` with ``S = H P⁻ Hᵀ + R`` (the prediction's covariance at the update), NaN where
    no sample; ``used`` (K, B): the block updated the estimate; ``gated`` (K, B): rejected by
    the gate (a sample, not used); ``dof``: d; ``threshold``: the gate's χ²_d threshold, None
    without a gate; ``S`` (K, B, d, d): the innovation covariance (NaN where no sample)."""

    nu: np.ndarray
    nis: np.ndarray
    used: np.ndarray
    gated: np.ndarray
    dof: int
    threshold: float | None
    S: np.ndarray | None = None

    @property
    def updates(self) -> int:
        """The number of blocks used."""
        return int(np.sum(self.used))


@dataclass(frozen=True)
class Estimate:
    """A filter's (or smoother's) output: ``method`` (``"ekf"``, ``"ukf"``, ``"pf"``,
    ``"ekf+rts"``, …); ``names`` (n,) the states; ``t`` (K,) [s] the epochs; ``mean`` (K, n)
    and ``cov`` (K, n, n): the estimate after the updates at ``t_k`` (smoothed for a
    smoother); ``innovations``: measurement name → :class:`Innovations` (a smoother keeps its
    filter's); ``loglik``: ``Σ log 𝒩(ν; 0, S)`` over the used blocks (the innovations'
    log-likelihood of the data); ``info``: what else the method reports (``"angles"``: the
    angle states' indices; a particle filter's ``ess`` (K,), its resampling count, …)."""

    method: str
    names: tuple[str, ...]
    t: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    innovations: dict[str, Innovations]
    loglik: float
    info: dict = field(default_factory=dict)

    def std(self) -> np.ndarray:
        """(K, n) the standard deviation of each state, ``√diag(P_k)``."""
        return np.sqrt(np.maximum(np.diagonal(self.cov, axis1=1, axis2=2), 0.0))

    def nees(self, truth: np.ndarray) -> np.ndarray:
        """(K,) the normalised estimation error squared ``eᵀ P⁻¹ e`` with ``e = x_true −
        x̂`` at each epoch, angle states (``info["angles"]``) wrapped to (−π, π]. ``truth``
        (K, n) (or (K, m) with m < n: the first m states only, their block of P)."""
        truth = np.asarray(truth, dtype=float)
        m = truth.shape[1]
        if truth.shape[0] != self.t.size or m > self.mean.shape[1]:
            from ..errors import InputError

            raise InputError(f"expected the true states at the {self.t.size} epochs, at most "
                             f"{self.mean.shape[1]} columns, got shape {truth.shape}", "truth")
        e = truth - self.mean[:, :m]
        for i in self.info.get("angles", ()):
            if i < m:
                e[:, i] = np.pi - np.mod(np.pi - e[:, i], 2 * np.pi)
        P = self.cov[:, :m, :m]
        return np.einsum("ki,ki->k", e, np.linalg.solve(P, e[..., None])[..., 0])
