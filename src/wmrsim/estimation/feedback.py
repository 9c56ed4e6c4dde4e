"""Output feedback: a sampled closed loop whose controller acts on an EKF's estimate.

:class:`EstimatedLoop` is a :class:`~wmrsim.control.closed_loop.ClosedLoop` with period ``T``
whose controller no longer sees the plant's state. At every sample ``t_k = t0 + k T`` the
loop runs, in order (plant → sensors → estimator → controller):

1. **predict** the estimate over ``[t_{k−1}, t_k]`` (k > 0) with the command that was applied
   there, ``u_{k−1}`` (held, known exactly): ``step`` = ``substeps`` RK4 steps of the plant's
   own ``rhs`` (:func:`wmrsim.estimation.model.rk4`), linearised by ``jax.jacfwd``, with the
   process noise ``Q = diag(q) T + G diag(σ_u²) Gᵀ`` (:func:`~wmrsim.estimation.model.
   noise_sqrt`) — the square-root EKF's predict (:mod:`wmrsim.estimation.gaussian`);
2. **measure** the plant's true state with each sensor that is due at this sample (a sensor
   of rate ``f`` is due every ``1 / (f T)`` samples, a whole number): ``y = h(t_k, x) + v``,
   ``v ~ 𝒩(0, diag σ²)``, drawn from ``fold_in(fold_in(key(seed), noise_seed), k)`` — the
   same seeds, the same noise, in a run, a batch or a sweep;
3. **update** the estimate with each block of each due sensor (the filters' per-block
   update: χ² gate, wrapped angle innovations);
4. **command**: the controller acts on the updated mean, as the
   :class:`~wmrsim.control.closed_loop.ClosedLoop` acts on ``x + n``.

The estimate is part of the loop's state, so runs, batches (both methods) and sweeps need
nothing new: after the closed loop's states come ``est_<state>`` (the mean, n),
``chol_<i>_<j>`` (its Cholesky factor ``L``, row-major, n²), constant between samples, and
``noise_seed``, the sensors' noise stream (constant: a batch of robots with different
``noise_seed`` s is a Monte-Carlo batch). The
derived columns add ``std_<state>`` (√ diag L Lᵀ), the estimate's standard deviations.

The supported sensors are those with a measurement model on the plant alone: GNSS (or any
position fix) and range–bearing (:mod:`wmrsim.estimation.measurements`) and a gyro (its
rate from the plant's ``rhs`` at the held command). A sensor's latency and dropouts are not
modelled in the loop (the fix is applied at the instant measured, each due fix is kept).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ..control.closed_loop import ClosedLoop
from ..errors import InputError

__all__ = ["EstimatedLoop", "estimated_loop"]


@dataclass(frozen=True, eq=False)
class EstimatedLoop(ClosedLoop):
    """A sampled :class:`~wmrsim.control.closed_loop.ClosedLoop` on an EKF's estimate
    (module docstring). ``sensors``: :mod:`wmrsim.sensors` devices (Gnss, Gyro,
    RangeBearing) with distinct names, each at a rate that divides the loop's ``1/T``;
    ``state_density`` (n_x,) [unit²/s], ``input_sigma`` (n_u,) [input unit]: the filter's
    process noise (:class:`~wmrsim.estimation.model.StateSpace`); ``gate``: the χ² gates'
    confidence level (None: no gate); ``seed``: the sensors' noise; ``substeps``: RK4 steps
    per sample period of the filter's motion model."""

    #: The loop measures and filters inside itself (a run writes no separate sensor streams).
    estimates_in_loop: ClassVar[bool] = True

    sensors: tuple = field(default=())
    state_density: tuple = ()
    input_sigma: tuple = ()
    gate: float | None = None
    seed: int = 0
    substeps: int = 1

    def __post_init__(self):
        super().__post_init__()
        if self.period is None:
            raise InputError("an estimator in the loop needs a sampled controller: give its "
                             "rate [Hz]", "controller.rate")
        if self.noise_states:
            raise InputError("the controller acts on the estimate: drop the measurement "
                             "noise on states (the sensors carry the noise)",
                             "controller.noise")
        if not self.sensors:
            raise InputError("expected at least one sensor for the estimator", "sensors")
        names = [self._sensor_name(s) for s in self.sensors]
        if len(set(names)) != len(names):
            raise InputError(f"sensor names {names} are not distinct", "sensors")
        for s, nm in zip(self.sensors, names, strict=True):
            every = float(s.rate_hz) * self.period
            if not (every > 0 and abs(1 / every - round(1 / every)) < 1e-9):
                raise InputError(f"rate_hz = {s.rate_hz!r}: in the loop a sensor samples at "
                                 f"the controller's instants, so its period must be a whole "
                                 f"number of the controller's {self.period:g} s",
                                 f"sensors.{nm}.rate_hz")
        n, nu = self._n, self._nu
        q = np.asarray(self.state_density, float).reshape(-1)
        s = np.asarray(self.input_sigma, float).reshape(-1)
        q = np.zeros(n) if q.size == 0 else q
        s = np.zeros(nu) if s.size == 0 else s
        if q.shape != (n,) or not np.all(np.isfinite(q)) or np.any(q < 0):
            raise InputError(f"expected {n} finite densities ≥ 0, got {q.tolist()}",
                             "estimator.state_density")
        if s.shape != (nu,) or not np.all(np.isfinite(s)) or np.any(s < 0):
            raise InputError(f"expected {nu} finite standard deviations ≥ 0, got "
                             f"{s.tolist()}", "estimator.input_sigma")
        object.__setattr__(self, "state_density", tuple(q.tolist()))
        object.__setattr__(self, "input_sigma", tuple(s.tolist()))
        object.__setattr__(self, "sensors", tuple(self.sensors))
        self._measurements(None)          # an unsupported sensor fails here, not in a run

    # -- names ----------------------------------------------------------------------------
    @staticmethod
    def _sensor_name(s) -> str:
        return s.name or type(s).__name__.lower()

    @property
    def name(self):
        """``<plant>+<controller>+ekf``: the closed loop's name and its estimator (what its
        compiled programs are called; no registry key, as the closed loop's)."""
        return f"{super().name}+ekf"

    @property
    def _off_est(self) -> int:
        return len(super().state_names)

    @property
    def state_names(self):
        ps = self.plant.state_names
        return (tuple(super().state_names) + tuple(f"est_{s}" for s in ps)
                + tuple(f"chol_{i}_{j}" for i in range(len(ps)) for j in range(len(ps)))
                + ("noise_seed",))

    @property
    def state_units(self):
        pu = tuple(self.plant.state_units)
        n = len(pu)
        return tuple(super().state_units) + pu + tuple(pu[i] for i in range(n)
                                                        for _j in range(n)) + ("1",)

    @property
    def derived_names(self):
        return tuple(super().derived_names) + tuple(f"std_{s}" for s in self.plant.state_names)

    @property
    def derived_units(self):
        return tuple(super().derived_units) + tuple(self.plant.state_units)

    def structure_key(self):
        return (super().structure_key(), "ekf",
                tuple((type(s).__name__, repr(s)) for s in self.sensors), self.state_density,
                self.input_sigma, self.gate, self.seed, self.substeps)

    def __hash__(self):
        return hash(self.structure_key())

    def __eq__(self, other):
        return isinstance(other, EstimatedLoop) and self.structure_key() == other.structure_key()

    # -- the estimate in the state ---------------------------------------------------------
    def initial_state(self, x0, P0, mean=None, noise_seed: int = 0) -> np.ndarray:
        """The loop's full initial state: the closed loop's ``x0`` (a mapping or a sequence of
        the plant's states; the held inputs and counters 0), the estimate's ``mean`` (n,)
        (default: the true ``x0``) and the Cholesky factor of ``P0`` (n, n) [unit²] or of
        ``diag(P0²)`` when ``P0`` is (n,) standard deviations; ``noise_seed`` (a whole number
        ≥ 0) the sensors' noise stream."""
        from ..sim.integrate import prepare

        xp, _, _ = prepare(self.plant, x0, {k: 0.0 for k in self.plant.input_names})
        n = self._n
        m = xp if mean is None else np.asarray(mean, float).reshape(-1)
        P = np.asarray(P0, float)
        P = np.diag(P.reshape(-1) ** 2) if P.ndim <= 1 else P
        if m.shape != (n,) or P.shape != (n, n):
            raise InputError(f"expected a mean of {n} and P0 of {n} standard deviations or "
                             f"{n}×{n}", "estimator.P0")
        try:
            L = np.linalg.cholesky(P)
        except np.linalg.LinAlgError:
            raise InputError("P0 is not positive definite", "estimator.P0") from None
        head = np.zeros(self._off_est)
        head[:n] = xp
        if not (isinstance(noise_seed, int) and 0 <= noise_seed < 2**31):
            raise InputError(f"expected a whole number in [0, 2³¹), got {noise_seed!r}",
                             "estimator.noise_seed")
        return np.concatenate([head, m, L.reshape(-1), [float(noise_seed)]])

    def _est(self, xa):
        n, o = self._n, self._off_est
        return xa[o:o + n], xa[o + n:o + n + n * n].reshape(n, n)

    def _split(self, xa, u):
        x, z, _x_meas, u_ext = super()._split(xa, u)
        m, _L = self._est(xa)
        return x, z, m, u_ext

    def _rates(self, plant_rhs, t, xa, u, p):
        import jax.numpy as jnp

        base = super()._rates(plant_rhs, t, xa, u, p)
        return jnp.concatenate([base, jnp.zeros((self._n + self._n ** 2 + 1,), xa.dtype)])

    # -- the filter -------------------------------------------------------------------------
    def _measurements(self, rates):
        """The sensors' :class:`~wmrsim.estimation.measurements.Measurement` s on the plant
        (``rates(t, x)``: the plant's rates at the held command, for a gyro)."""
        from ..sensors import Gnss, Gyro, RangeBearing
        from .measurements import gnss_measurement, gyro_measurement, range_bearing_measurement

        out = []
        for s in self.sensors:
            nm = self._sensor_name(s)
            if isinstance(s, Gnss):
                out.append(gnss_measurement(s, self.plant, gate=self.gate, name=nm))
            elif isinstance(s, RangeBearing):
                out.append(range_bearing_measurement(s, self.plant, gate=self.gate, name=nm))
            elif isinstance(s, Gyro):
                if s.bias_walk or s.bias:
                    raise InputError("a gyro in the loop has no bias here (its bias is not "
                                     "estimated): set bias and bias_walk to 0",
                                     f"sensors.{nm}")
                f = rates or (lambda t, x: x)
                out.append(gyro_measurement(s, self.plant, None, (), gate=self.gate, name=nm,
                                            rates=f))
            else:
                raise InputError(f"a {type(s).__name__} has no measurement model in the loop; "
                                 "expected a Gnss, Gyro or RangeBearing", f"sensors.{nm}")
        return out

    def _filter(self, t, xa, p):
        """The estimate after the sample at ``t`` and each sensor's NIS, summed over its used
        blocks (NaN when not due) (steps 1–3)."""
        import jax
        import jax.numpy as jnp

        from ..sensors import RangeBearing
        from .gaussian import _block_updates, _ekf_linearise, _ekf_predict
        from .model import StateSpace, rk4

        n, nu = self._n, self._nu
        x = xa[:n]
        off = n + self._nz
        held = xa[off:off + nu]
        k = xa[off + 2 * nu]                       # samples so far
        m, L = self._est(xa)
        pp = p.plant
        plant = self.plant

        def step(tt, xx, dt, w):
            return rk4(lambda s, y: plant.rhs(s, y, held + w, pp), tt, xx, dt, self.substeps)

        ss = StateSpace(tuple(plant.state_names), tuple(plant.state_units), (), step,
                        np.asarray(self.state_density), np.asarray(self.input_sigma))
        q, s = jnp.asarray(self.state_density), jnp.asarray(self.input_sigma)
        mp, Lp = _ekf_predict(ss, q, s)(t - self.period, self.period, m, L)
        m = jnp.where(k > 0, mp, m)
        L = jnp.where(k > 0, Lp, L)
        rates = lambda tt, xx: plant.rhs(tt, xx[:n], held, pp)  # noqa: E731
        key = jax.random.fold_in(jax.random.PRNGKey(self.seed), xa[-1].astype(jnp.int32))
        key = jax.random.fold_in(key, k.astype(jnp.int32))
        nis = []
        for i, (dev, meas) in enumerate(zip(self.sensors, self._measurements(rates),
                                            strict=True)):
            every = int(round(1.0 / (float(dev.rate_hz) * self.period)))
            due = jnp.mod(k, every) == 0
            truth = meas.h(t, x)                                   # (B, d)
            v = jax.random.normal(jax.random.fold_in(key, i), truth.shape, truth.dtype)
            y = truth + v * jnp.asarray(meas.sigma)
            if meas.angles:
                ia = np.asarray(meas.angles)
                y = y.at[:, ia].set(jnp.pi - jnp.mod(jnp.pi - y[:, ia], 2 * jnp.pi))
            y = jnp.where(due, y, jnp.nan)
            if isinstance(dev, RangeBearing):
                y = jnp.where(_seen(dev, meas, t, x)[:, None], y, jnp.nan)
            m, L, out = _block_updates(meas, meas.threshold, _ekf_linearise, t, m, L, y,
                                       jnp.asarray(meas.sigma))
            nis.append(jnp.where(due, jnp.nansum(jnp.where(out[2], out[1], 0.0)), jnp.nan))
        return m, L, jnp.stack(nis)

    def reset(self, t, xa, u, p):
        """The state after a sample at ``t``: the estimate predicted and updated (steps 1–3
        of the module docstring), then the closed loop's sample on it (step 4)."""
        import jax.numpy as jnp

        m, L, _nis = self._filter(t, xa, p)
        o, n = self._off_est, self._n
        xa = jnp.concatenate([xa[:o], m, L.reshape(-1), xa[o + n + n * n:]])
        return super().reset(t, xa, u, p)

    def report(self, traj, params, **checks) -> dict:
        """The closed loop's report plus ``"estimator"``: at the output samples that are
        sample instants (``t0 + kT < t1``), each plant state's RMS estimation error and mean
        reported standard deviation, and the mean NEES over them (n degrees of freedom per
        instant; the instants of one run are correlated, so this is a figure, not a test).
        The summary line's note gives the position error and its σ."""
        out = super().report(traj, params, **checks)
        t = np.asarray(traj.t, float)
        X = np.asarray(traj.x, float)
        if t.size == 0:
            return out
        k = (t - t[0]) / self.period
        at = (np.abs(k - np.round(k)) < 1e-6) & (t < t[-1] - 1e-9 if t.size > 1 else True)
        if not np.any(at):
            return out
        ps = list(self.plant.state_names)
        units = list(self.plant.state_units)
        n = len(ps)
        o = self._off_est
        err = X[at][:, o:o + n] - X[at][:, :n]
        ang = [i for i, un in enumerate(units) if un == "rad"]
        err[:, ang] = np.angle(np.exp(1j * err[:, ang]))
        L = X[at][:, o + n:o + n + n * n].reshape(-1, n, n)
        P = L @ np.swapaxes(L, 1, 2)
        try:
            nees = np.einsum("ki,ki->k", err, np.linalg.solve(P, err[..., None])[..., 0])
            mean_nees = float(np.mean(nees))
        except np.linalg.LinAlgError:
            mean_nees = float("nan")
        std = np.sqrt(np.einsum("kii->ki", P))
        est = {"filter": "square-root EKF", "sensors": [self._sensor_name(s)
                                                         for s in self.sensors],
               "instants": int(at.sum()), "mean_nees": mean_nees, "dof": n,
               "rms_error": dict(zip(ps, np.sqrt(np.mean(err**2, axis=0)).tolist())),
               "mean_std": dict(zip(ps, np.mean(std, axis=0).tolist()))}
        out["estimator"] = est
        px, py = self.plant.pose_names[:2]
        if px in ps and py in ps and "control" in out:
            i, j = ps.index(px), ps.index(py)
            pos = float(np.sqrt(np.mean(err[:, i] ** 2 + err[:, j] ** 2)))
            sig = float(np.sqrt(np.mean(std[:, i] ** 2 + std[:, j] ** 2)))
            note = (f"on an EKF's estimate ({', '.join(est['sensors'])}): position error RMS "
                    f"{pos:.3g} m, its σ {sig:.3g} m, mean NEES {mean_nees:.3g} ({n} states)")
            c = out["control"]
            c["note"] = f"{c['note']}; {note}" if c.get("note") else note
        return out

    def derived(self, t, xa, u, p):
        """The closed loop's derived columns, then ``std_<state>`` (module docstring)."""
        import jax.numpy as jnp

        base = super().derived(t, xa, u, p)
        _m, L = self._est(xa)
        std = jnp.sqrt(jnp.sum(L * L, axis=1))
        return jnp.concatenate([base, std])


def _seen(dev, meas, t, x):
    """(B,) bool: the landmarks a range–bearing sensor sees from the true state ``x`` (within
    its range and field of view)."""
    import jax.numpy as jnp

    yb = meas.h(t, x)
    r, b = yb[:, 0], jnp.pi - jnp.mod(jnp.pi - yb[:, 1], 2 * jnp.pi)
    return (r <= dev.max_range) & (jnp.abs(b) <= dev.fov / 2 + 1e-15)


def estimated_loop(loop: ClosedLoop, sensors, *, state_density=None, input_sigma=None,
                   gate=None, seed: int = 0, substeps: int = 1) -> EstimatedLoop:
    """``loop`` (a sampled :class:`~wmrsim.control.closed_loop.ClosedLoop`) with its
    controller on an EKF's estimate from ``sensors`` (:class:`EstimatedLoop`)."""
    if not math.isfinite(float(loop.period or math.nan)):
        raise InputError("an estimator in the loop needs a sampled controller: give its "
                         "rate [Hz]", "controller.rate")
    return EstimatedLoop(loop.plant, loop.controller, loop.period, (), loop.defaults,
                         sensors=tuple(sensors), state_density=state_density or (),
                         input_sigma=input_sigma or (), gate=gate, seed=seed,
                         substeps=substeps)
