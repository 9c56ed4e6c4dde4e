"""The estimator: weighted nonlinear least squares over one or several logs.

For experiments ``e`` (logs) with sample times ``t_ei``, measured channels ``y_eic`` (states
or derived quantities of the model) and noise levels ``σ_ec``, the free parameters ``θ``
(shared by every experiment) minimise::

    S(θ) = ½ Σ_e Σ_i Σ_c ((ŷ_c(t_ei; θ, s) − y_eic) / σ_ec)²

where ``ŷ`` comes from the compiled simulation (:func:`wmrsim.sim.integrate.solve_dopri5`,
``dopri5`` with tight tolerances) driven by the log's inputs. Angle channels (unit ``rad``)
use the wrapped difference ``atan2(sin Δ, cos Δ)``.

**Multiple shooting** (Bock 1981): an experiment's time span is cut into ``S`` segments at
sample times ``τ_1 < … < τ_{S−1}``; segment ``k`` starts from its own state ``s_k`` (``s_0 =
x0``, the others are nuisance parameters, fitted with ``θ``) and the continuity conditions
``x(τ_{k+1}; θ, s_k) = s_{k+1}`` enter as residuals weighted ``1/σ_cont`` with ``σ_cont`` a
tenth of the smallest noise level (:data:`CONTINUITY`): a penalty under which the defects stay
a fraction of the noise at the optimum (zero for a noise-free log, whose exact solution has no
defect). Heavier penalties make the valley of the cost narrow and curved: on a noise-free
reversing-trailer log with 8 segments, σ_cont = σ/10 converged in 11 iterations, σ/100 in
143 and σ/1000 not in 200. An unstable model (a reversing trailer chain, a long pose log)
then never integrates far from the data, where single shooting (``S = 1``) can run away from
it. The segment states start from
the measured channels at ``τ_k`` and, for states the log does not measure, from a simulation
with the start values run segment by segment from those measured states.

**Solver**: Levenberg–Marquardt with Marquardt's scaling (:func:`_marquardt`) on ``z = (φ,
s_1, …)`` with ``θ = θ(φ)`` the bound transformations of :mod:`.params`. The Jacobian is
computed in forward mode, ``jax.jacfwd`` of each segment's samples with respect to ``(θ,
s_k)`` (few parameters, many samples), segment after segment on the CPU (vectorised over the
segments on an accelerator: :func:`_vmap_segments`), so each iteration costs one forward-mode
solve per segment. Everything runs inside
one compiled program per (model structure, free parameters, array shapes); new data and new
start values reuse it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .._float64 import float64, with_float64
from ..errors import InputError
from ..scenario.fit_data import Experiment
from ..scenario.fit_params import FreeParam, dtheta_dphi, from_phi, jacobian_phi, set_values, to_phi

__all__ = ["Experiment", "Settings", "Estimate", "estimate", "auto_segments", "BIG_RESIDUAL"]

#: The continuity tolerance σ_cont of multiple shooting, as a fraction of the smallest noise
#: level (module docstring).
CONTINUITY = 0.1

#: The residual of a sample the simulation did not reach (it stopped: event, blow-up); its
#: derivative is 0. A fit that ends with such samples has status "failed".
BIG_RESIDUAL = 1e4


@dataclass(frozen=True)
class Settings:
    """Integration tolerances (``rtol``, ``atol``, RMS norm), the step budget per segment
    ``max_steps``, the Levenberg–Marquardt stopping tolerances on the step (``lm_rtol``,
    ``lm_atol``: ``|Δz| ≤ atol + rtol |z|``, max norm) and its iteration budget ``max_iter``."""

    rtol: float = 1e-10
    atol: float = 1e-12
    #: None: :func:`step_budget` (64 steps per sample of a segment, at least 4096)
    max_steps: int | None = None
    lm_rtol: float = 1e-8
    lm_atol: float = 1e-12
    max_iter: int = 200


@dataclass(frozen=True)
class Estimate:
    """What :func:`estimate` found (host numpy arrays).

    ``theta`` (p,) the estimates; ``nuisance`` (q,) the segment states ``s_1…`` of every
    experiment, concatenated; ``residuals`` (R,) weighted residuals at the optimum (measurement
    rows first per experiment, then continuity rows); ``meas`` (R,) bool, which rows are
    measurements; ``jac`` (R, p + q) ``∂r/∂(θ, s)`` at the optimum; ``cost`` ``½ Σ r²`` over
    the measurement rows; ``iterations``; ``status`` ``"converged"`` | ``"failed"``;
    ``message``; ``predictions`` one (n, k) array per experiment (the model's channels at the
    samples); ``reached`` whether every sample was simulated; ``wall_s``, ``compile_s``;
    ``solver`` the Levenberg–Marquardt loop's last state: ``rejected`` (trial points not
    accepted), ``predicted_decrease`` (the Gauss–Newton step's, at the end), ``damping`` (λ)
    and ``cost_with_continuity`` (with the shooting-continuity rows).
    """

    theta: np.ndarray
    nuisance: np.ndarray
    residuals: np.ndarray
    meas: np.ndarray
    jac: np.ndarray
    cost: float
    iterations: int
    status: str
    message: str
    predictions: list
    reached: bool
    wall_s: float = 0.0
    compile_s: float = 0.0
    n_params: int = 0
    at_bound: tuple[bool, ...] = ()
    solver: dict = field(default_factory=dict)


# -- static description of the problem's layout ---------------------------------------------------
@dataclass(frozen=True)
class _Layout:
    """Static facts (hashable): the segments of every log as one flat batch of ``B``
    segments of ``m`` samples, the measured channels (state or derived indices), which are
    angles, the nuisance layout, the rows of the continuity conditions."""

    B: int
    m: int
    kinds: tuple[tuple[str, int], ...]
    angle: tuple[bool, ...]
    n_x: int
    #: nuisance entries: (segment, state) of each nuisance parameter, in order
    nuis: tuple[tuple[int, int], ...]
    #: segments b whose end must meet the start of segment b + 1 (same log)
    joins: tuple[int, ...]


def _channels(model, names: Sequence[str], where: str):
    kinds, angle = [], []
    sn, dn = list(model.state_names), list(model.derived_names)
    su, du = list(model.state_units), list(model.derived_units)
    for c in names:
        if c in sn:
            kinds.append(("x", sn.index(c)))
            angle.append(su[sn.index(c)] == "rad")
        elif c in dn:
            kinds.append(("d", dn.index(c)))
            angle.append(du[dn.index(c)] == "rad")
        else:
            from ..errors import suggest

            raise InputError(f"{c!r} is neither a state nor a derived quantity of the "
                             f"{model.plant.name} model{suggest(c, sn + dn)}; states: "
                             f"{', '.join(sn)}", where)
    return tuple(kinds), tuple(angle)


def _segments(n: int, S: int, where: str):
    """Sample indices where the segments start, ``(S + 1,)`` with the last = n − 1."""
    if isinstance(S, bool) or not isinstance(S, int) or S < 1:
        raise InputError(f"segments = {S!r}; expected an integer ≥ 1", where)
    if (n - 1) < 2 * S:
        raise InputError(f"{S} segments over {n} samples; each segment needs at least 2 "
                         "samples", where)
    return np.round(np.linspace(0, n - 1, S + 1)).astype(int)


def _pad_table(sig, n: int, t_after: float):
    """A :class:`~wmrsim.inputs.signals.Table` padded to ``n`` rows with times after the log
    (never reached), so that the tables of several logs stack into one batch."""
    from ..inputs.signals import Table

    ts = np.atleast_1d(np.asarray(sig.ts, float))
    vs = np.atleast_1d(np.asarray(sig.values, float))
    k = n - ts.size
    if k:
        ts = np.concatenate([ts, t_after + 1.0 + np.arange(k)])
        vs = np.concatenate([vs, np.full(k, vs[-1])])
    return Table(ts, vs, sig.interp)


def _stack_breaks(groups, t_last: float) -> np.ndarray:
    """Break times of each segment, (B, n), padded beyond every log (never reached)."""
    from ..sim.integrate import pad_times

    padded = [pad_times(g, t_last) for g in groups]
    n = max(x.size for x in padded)
    return np.stack([np.concatenate([x, t_last + 100.0 + np.arange(n - x.size)])
                     for x in padded])


def _pack(model, experiments: Sequence[Experiment], where: str):
    """Every log's segments as one batch: ``(layout, arrays, cuts)``; ``cuts[e]`` the sample
    indices where log e's segments start."""
    from ..inputs.signals import Signal, Table
    chans = experiments[0].channels
    for e in experiments:
        t = np.asarray(e.t)
        if t.ndim != 1 or t.size < 3 or not np.all(np.diff(t) > 0):
            raise InputError(f"log {e.name!r}: expected at least 3 strictly increasing sample "
                             "times", where)
        if np.shape(e.y) != (t.size, len(e.channels)) or np.shape(e.sigma) != (
                len(e.channels),):
            raise InputError(f"log {e.name!r}: y is {np.shape(e.y)} and sigma "
                             f"{np.shape(e.sigma)}; expected ({t.size}, {len(e.channels)}) and "
                             f"({len(e.channels)},) for {t.size} times and the channels "
                             f"{', '.join(e.channels)}", where)
        if not (np.all(np.isfinite(e.y)) and np.all(np.asarray(e.sigma) > 0)):
            raise InputError(f"log {e.name!r}: measurements must be finite and noise levels "
                             "> 0", where)
        if e.channels != chans:
            raise InputError(f"log {e.name!r} measures {', '.join(e.channels)}, the first "
                             f"{', '.join(chans)}; every log must measure the same channels",
                             where)
        for sig in e.inputs:
            if not isinstance(sig, Table) and isinstance(sig, Signal):
                raise InputError("an input that is not a table (a sine?) cannot be batched "
                                 "over several logs; give it as a log column or a table",
                                 where)
    kinds, angle = _channels(model, chans, f"{where}: channels")
    n_x = len(model.state_names)
    k = len(chans)
    cuts = [_segments(e.t.size, e.segments, f"{where}: {e.name}: segments") for e in
            experiments]
    counts = []
    for idx in cuts:
        c = np.diff(idx)
        c[-1] += 1                            # the last segment includes its end sample
        counts.append(c)
    m = int(max(c.max() for c in counts))
    B = sum(e.segments for e in experiments)
    ts, y = np.empty((B, m)), np.zeros((B, m, k))
    mask, w = np.zeros((B, m)), np.empty((B, k))
    t0, t1, x0 = np.empty(B), np.empty(B), np.empty((B, n_x))
    rows = max(max(np.atleast_1d(np.asarray(s.ts)).size for s in e.inputs) if e.inputs else 1
               for e in experiments)
    t_last = max(float(e.t[-1]) for e in experiments)
    jumps, kinks, tables = [], [], []
    nuis, joins = [], []
    b = 0
    from ..inputs.signals import jump_times, kink_times

    for e, idx, cnt in zip(experiments, cuts, counts):
        tabs = tuple(_pad_table(s, rows, t_last) for s in e.inputs)
        jt = jump_times(e.inputs, float(e.t[0]), float(e.t[-1]))
        kt = kink_times(e.inputs, float(e.t[0]), float(e.t[-1]))
        free0 = tuple(getattr(e, "x0_free", ()))
        for s in range(e.segments):
            a, c = idx[s], cnt[s]
            ts[b, :c] = e.t[a:a + c]
            ts[b, c:] = e.t[a + c - 1]        # padding: repeats of the last time, weight 0
            y[b, :c] = e.y[a:a + c]
            mask[b, :c] = 1.0
            w[b] = 1.0 / np.asarray(e.sigma, float)
            t0[b], t1[b] = e.t[idx[s]], e.t[idx[s + 1]]
            x0[b] = e.x0
            tables.append(tabs)
            jumps.append(jt), kinks.append(kt)
            if s == 0:
                nuis += [(b, i) for i in free0]
            else:
                nuis += [(b, i) for i in range(n_x)]
            if s < e.segments - 1:
                joins.append(b)
            b += 1
    J, K = _stack_breaks(jumps, t_last), _stack_breaks(kinks, t_last)
    import jax

    inputs = jax.tree_util.tree_map(lambda *xs: np.stack(xs), *tables)
    lay = _Layout(B, m, kinds, angle, n_x, tuple(nuis), tuple(joins))
    arrays = dict(ts=ts, y=y, mask=mask, t0=t0, t1=t1, jumps=J, kinks=K, w=w, x0=x0,
                  inputs=inputs)
    return lay, arrays, cuts, counts


def step_budget(settings: Settings, lay: _Layout) -> int:
    """Integration steps allowed per segment: ``settings.max_steps``, or by default 64 per
    sample of the segment (at least 4096). A model that needs more — a stiff region the fit
    wandered into, such as a LuGre law whose Coulomb level went to 0 — does not reach its
    samples: the trial is rejected at a bounded cost instead of integrating for minutes."""
    if settings.max_steps is not None:
        return int(settings.max_steps)
    return max(4096, 64 * int(lay.m))


# -- the compiled residuals and Jacobian -----------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Observed:
    """The model as the estimator simulates it: the same right-hand side, events and resets (a
    sampled controller's hold), and as derived quantities only the measured ones (a model's
    derived columns — energies, forces — would otherwise be evaluated, and differentiated, at
    every sample)."""

    inner: object
    derived_idx: tuple[int, ...]

    @property
    def state_names(self):
        return self.inner.state_names

    @property
    def event_names(self):
        return self.inner.event_names

    def structure_key(self):
        return ("observed", self.inner.structure_key(), self.derived_idx)

    def __hash__(self):
        return hash(self.structure_key())

    def __eq__(self, other):
        return isinstance(other, _Observed) and self.structure_key() == other.structure_key()

    @property
    def has_reset(self):
        return self.inner.has_reset

    def next_reset(self, t, t0):
        return self.inner.next_reset(t, t0)

    def reset(self, t, x, u, p):
        return self.inner.reset(t, x, u, p)

    def rhs(self, t, x, u, p):
        return self.inner.rhs(t, x, u, p)

    def events(self, t, x, u, p):
        return self.inner.events(t, x, u, p)

    def derived(self, t, x, u, p):
        import jax.numpy as jnp

        if not self.derived_idx:
            return jnp.zeros((0,), dtype=x.dtype)
        return self.inner.derived(t, x, u, p)[jnp.array(self.derived_idx)]


def _observed(model, lay: _Layout) -> _Observed:
    return _Observed(model, tuple(sorted({i for kind, i in lay.kinds if kind == "d"})))


def _select(lay: _Layout, out):
    import jax.numpy as jnp

    didx = sorted({i for kind, i in lay.kinds if kind == "d"})
    cols = [out["x"][:, i] if kind == "x" else out["derived"][:, didx.index(i)]
            for kind, i in lay.kinds]
    return jnp.stack(cols, axis=-1)


def _all_rj(model, free, settings, lay: _Layout, base, theta, nuis, a, sigma_c):
    """Residuals (R,) and Jacobian ``∂r/∂(θ, nuisance)`` (R, p + q) of every log: the
    measurement rows of all segments, then the continuity rows; the same least-squares system
    compressed, ``(Rc, cc)`` (:func:`_compress`); the predictions (B, m, k) and whether every
    sample was reached."""
    import jax
    import jax.numpy as jnp

    from ..sim.integrate import solve_dopri5

    B, m, n_x = lay.B, lay.m, lay.n_x
    k = len(lay.kinds)
    p = len(free)
    q = len(lay.nuis)
    obs = _observed(model, lay)
    vmapped = B > 1 and _vmap_segments()
    seg_of = np.array([b for b, _ in lay.nuis], dtype=int)
    st_of = np.array([i for _, i in lay.nuis], dtype=int)
    M = np.zeros((B, n_x, q))                  # M[b, i, c] = 1: state i of segment b is c
    if q:
        M[seg_of, st_of, np.arange(q)] = 1.0
    starts = a["x0"]
    if q:
        starts = starts.at[seg_of, st_of].set(nuis)

    def seg(th, s, t0, t1, ts, inputs, jumps, kinks):
        params = set_values(base, free, th)
        out = solve_dopri5(obs, s, inputs, (t0, t1), params, ts=ts, rtol=settings.rtol,
                           atol=settings.atol, jump_ts=jumps, step_ts=kinks,
                           max_steps=step_budget(settings, lay), batched=vmapped)
        pred = _select(lay, out)
        vec = jnp.concatenate([pred.reshape(-1), out["x_end"]])
        return vec, (pred, out["x_end"])

    jac = jax.jacfwd(seg, argnums=(0, 1), has_aux=True)
    args = (starts, a["t0"], a["t1"], a["ts"], a["inputs"], a["jumps"], a["kinks"])
    if B > 1 and vmapped:
        (j_th, j_s), (pred, x_end) = jax.vmap(jac, in_axes=(None, 0, 0, 0, 0, 0, 0, 0))(
            theta, *args)
    elif B > 1:
        (j_th, j_s), (pred, x_end) = jax.lax.map(lambda one: jac(theta, *one), args)
    else:
        one = jax.tree_util.tree_map(lambda v: v[0], args)
        (j_th, j_s), (pred, x_end) = jac(theta, *one)
        j_th, j_s, pred, x_end = j_th[None], j_s[None], pred[None], x_end[None]
    diff = pred - a["y"]                                   # (B, m, k)
    ang = jnp.asarray(lay.angle)
    diff = jnp.where(ang, jnp.arctan2(jnp.sin(diff), jnp.cos(diff)), diff)
    w = a["mask"][..., None] * a["w"][:, None, :]          # (B, m, k)
    ok = jnp.isfinite(pred)
    r_meas = jnp.where(ok, diff * w, BIG_RESIDUAL * a["mask"][..., None])
    wj = jnp.where(ok, w, 0.0)[..., None]
    jm_th = j_th[:, :m * k].reshape(B, m, k, p) * wj
    jm_th = jnp.where(jnp.isfinite(jm_th), jm_th, 0.0).reshape(B, m * k, p)
    jm_s = (j_s[:, :m * k].reshape(B, m, k, n_x) * wj)
    jm_s = jnp.where(jnp.isfinite(jm_s), jm_s, 0.0).reshape(B, m * k, n_x)
    r_b = r_meas.reshape(B, m * k)
    # the measurement rows, full (for the statistics) and compressed per segment (the steps)
    r, J_th = [r_meas.reshape(-1)], [jm_th.reshape(B * m * k, p)]
    J_nu = [jnp.einsum("bln,bnc->blc", jm_s, M).reshape(B * m * k, q)]
    Rb, cb = _compress(jnp.concatenate([jm_th, jm_s], axis=2), r_b)   # (B, p+n_x, p+n_x)
    nc = Rb.shape[0] * Rb.shape[1]
    rc, Jc_th = [cb.reshape(-1)], [Rb[:, :, :p].reshape(nc, p)]
    Jc_nu = [jnp.einsum("bln,bnc->blc", Rb[:, :, p:], M).reshape(nc, q)]
    if lay.joins:
        jb = np.array(lay.joins)
        nxt = starts[jb + 1]
        cont = (x_end[jb] - nxt) / sigma_c                 # (nj, n_x)
        okc = jnp.isfinite(cont)
        cont = jnp.where(okc, cont, BIG_RESIDUAL)
        ce_th = j_th[jb, m * k:] / sigma_c                 # (nj, n_x, p)
        ce_s = j_s[jb, m * k:] / sigma_c                   # (nj, n_x, n_x)
        ce_nu = jnp.einsum("jab,jbc->jac", ce_s, M[jb]) - M[jb + 1] / sigma_c
        ce_th = jnp.where(okc[..., None] & jnp.isfinite(ce_th), ce_th, 0.0)
        ce_nu = jnp.where(okc[..., None] & jnp.isfinite(ce_nu), ce_nu, 0.0)
        for lst, v in ((r, cont.reshape(-1)), (rc, cont.reshape(-1))):
            lst.append(v)
        nr = jb.size * n_x
        for lst, v in ((J_th, ce_th.reshape(nr, p)), (Jc_th, ce_th.reshape(nr, p))):
            lst.append(v)
        for lst, v in ((J_nu, ce_nu.reshape(nr, q)), (Jc_nu, ce_nu.reshape(nr, q))):
            lst.append(v)
    J = jnp.concatenate([jnp.concatenate(J_th), jnp.concatenate(J_nu)], axis=1)
    Jc = jnp.concatenate([jnp.concatenate(Jc_th), jnp.concatenate(Jc_nu)], axis=1)
    reached = jnp.all(ok | (a["mask"][..., None] == 0)) & jnp.all(jnp.isfinite(x_end))
    return jnp.concatenate(r), J, (Jc, jnp.concatenate(rc)), pred, reached


def _vmap_segments() -> bool:
    """Whether the segments are integrated as one vectorised batch (``jax.vmap``: every
    lane steps until the slowest segment is done) or one after another (``lax.map``: each
    segment takes only its own steps). On the CPU one after another is faster and compiles
    to a smaller program — on the 60 s, 100 Hz skid-steer log with 8 segments (``python
    bench/fit.py rough``), measured back to back, the 6 iterations took 2.8 s of CPU instead
    of 7.8 s and the compile 5.3 s instead of 6.6 s; a vectorised batch is kept for
    accelerators, where the lanes run in parallel."""
    import jax

    return jax.default_backend() != "cpu"


def _compress(Jb, rb):
    """Each segment's measurement rows as a square system with the same least-squares
    geometry: ``J_b = Q_b R_b`` (thin QR), ``(R_b, Q_bᵀ r_b)``. A segment's rows depend only
    on θ and its own start state, so ``|J δ + r|² = Σ_b |R_b δ_b + Q_bᵀ r_b|² + const`` for
    every step δ: the steps, predicted decreases and Gram matrix ``JᵀJ`` are those of the full
    system, at the cost of a (p + n_x)-row block per segment instead of m·k rows. ``Jb`` (B,
    m·k, c), ``rb`` (B, m·k) → ``(B, c', c)``, ``(B, c')`` with c' = min(m·k, c)."""
    import jax.numpy as jnp

    Q, R = jnp.linalg.qr(Jb)                  # reduced: Q (B, m·k, c'), R (B, c', c)
    return R, jnp.einsum("blc,bl->bc", Q, rb)


@lru_cache(maxsize=16)
def _programs(model, free: tuple, settings: Settings, lay: _Layout):
    """The compiled fit for one static set-up (a jitted function)."""
    import jax
    import jax.numpy as jnp

    p = len(free)

    def rj_z(z, data):
        base, arrays, sigma_c, starts = data
        phi, nuis = z[:p], z[p:]
        theta = from_phi(free, phi, starts)
        dth = jax.jacfwd(lambda f: from_phi(free, f, starts))(phi) if p else \
            jnp.zeros((0, 0))
        r, J, (Jc, rc), _, _ = _all_rj(model, free, settings, lay, base, theta, nuis, arrays,
                                       sigma_c)
        Jz = jnp.concatenate([J[:, :p] @ dth, J[:, p:]], axis=1)
        Jcz = jnp.concatenate([Jc[:, :p] @ dth, Jc[:, p:]], axis=1)
        return r, Jz, Jcz, rc

    def run(z0, data):
        return _marquardt(lambda z: rj_z(z, data), z0, settings, _sizes(lay, p))

    return jax.jit(run)


#: Convergence: the Gauss–Newton step from the current point predicts a cost decrease below
#: this fraction of the cost. With noisy data the cost is about N/2 and one standard error of
#: any parameter is worth a decrease of ½: 10⁻⁹ of it (1.5·10⁻⁵ for N = 30 000) leaves every
#: parameter within 0.01 standard errors of the minimum and the cost within 10⁻⁹ of it. The
#: prediction is the undamped one, so a step shortened by a large damping after rejected
#: trials cannot end the fit (the flaw of a rule on the last accepted decrease).
FTOL = 1e-9
#: ... unless no step decreases the cost any more (λ > 10¹⁶): the simulation's own error
#: (``rtol``) then makes the cost a little rough at the scale of the remaining decrease, and a
#: predicted decrease below 10⁻⁶ of the cost (parameters within 0.001 standard errors of a
#: noisy log's minimum; rounding level for a noise-free one) is a minimum to the precision of
#: the simulation. More than that, with no step accepted, is a failure.
STUCK_FTOL = 1e-6


def _sizes(lay: _Layout, p: int) -> tuple[int, int]:
    """The rows of :func:`_all_rj`'s full system and of its compressed one, for ``p`` free
    parameters: ``(R, Rc)``."""
    k = len(lay.kinds)
    cont = len(lay.joins) * lay.n_x
    return lay.B * lay.m * k + cont, lay.B * min(lay.m * k, p + lay.n_x) + cont


def _marquardt(rj, z0, settings: Settings, rows: tuple[int, int] | None = None):
    """Levenberg–Marquardt with Marquardt's scaling, one residual-and-Jacobian evaluation per
    iteration (``rj(z) -> (r, J, Jc, rc)``: the full system and the compressed one of
    :func:`_compress`), in one ``lax.while_loop``.

    At the current point the compressed, column-scaled system ``Jc D⁻¹ = U S Vᵀ`` (SVD, ``D =
    diag(‖Jc_:j‖)``: scale-free in each variable; ``g = Uᵀ rc``) gives every step without a
    new factorisation: the damped step ``D δ = −V S/(S² + λ) g`` of ``min |J δ + r|² + λ |D
    δ|²`` with its predicted decrease ``pred = ½ Σ g² (1 − (λ/(S² + λ))²)``, and the
    Gauss–Newton step (λ = 0, directions with ``S ≤ 10⁻¹² n S_max`` left out) with its
    predicted decrease ``pred_GN = ½ Σ g²``. The trial point is evaluated in the next
    iteration; a lower cost is accepted, and λ is updated from the gain ratio ``ρ =
    (actual decrease) / pred`` by Nielsen's rule (``λ ← λ max(⅓, 1 − (2ρ − 1)³)``; a
    rejection multiplies λ by ν = 2, 4, 8, …).

    It has **converged** when, at the current point, ``pred_GN ≤`` :data:`FTOL` · cost (no
    first-order decrease left) or the Gauss–Newton step is small, ``max_j |D_j δ_j| ≤ rtol
    (max_j |D_j z_j| + rtol)`` (MINPACK's ``xtol``): both are properties of the point, not of
    the damping, so no sequence of rejected steps can end the fit early. It stops without
    converging when λ exceeds 10¹⁶ (no step decreases the cost) with ``pred_GN`` above
    :data:`STUCK_FTOL` · cost (a minimum to the simulation's precision when below), or after
    ``max_iter`` evaluations. Returns ``(z, converged, evaluations, r, J,
    info)`` at the best point, ``info`` the final ``pred_GN``, cost (with the continuity
    rows), λ and the number of rejected trials. ``rows`` ``(R, Rc)``: the lengths of ``r`` and
    ``rc`` where the caller knows them (otherwise ``rj`` is traced once more to find them).

    Kept against optimistix's ``LevenbergMarquardt`` on the problem rescaled by the start
    Jacobian's column norms (Marquardt's scaling fixed at the start), same residuals, same
    start (``python bench/fit_solver.py``): the odometry fit 6 iterations in 0.31 s against
    13 steps in 3.2 s (equal costs); the 8-segment reversing-trailer fit 36 iterations in
    2.2 s against no result within the bench's 400 s cap; before that, with ``λ I``
    damping, the 20-segment skid-steer pose log had not converged in 300 s against 15
    iterations. A scaling fixed at the start does not follow the Jacobian's columns as they
    change, and its steps solve the full system rather than the compressed one.
    """
    import jax
    import jax.numpy as jnp

    rtol = settings.lm_rtol
    n = z0.shape[0]

    def factor(Jc, rc):
        d = jnp.sqrt(jnp.sum(Jc ** 2, axis=0))
        d = jnp.where(d > 0, d, 1.0)
        U, S, Vt = jnp.linalg.svd(Jc / d, full_matrices=False)
        if S.shape[0] < n:                     # fewer rows than unknowns: pad the spectrum
            pad = n - S.shape[0]
            S = jnp.concatenate([S, jnp.zeros(pad)])
            Ufill = jnp.zeros((U.shape[0], pad))
            U = jnp.concatenate([U, Ufill], axis=1)
            Vt = jnp.concatenate([Vt, jnp.zeros((pad, n))], axis=0)
        return d, U.T @ rc, S, Vt

    def gauss_newton(z, d, g, S, Vt):
        keep = S > 1e-12 * n * jnp.max(S)
        pred = 0.5 * jnp.sum(jnp.where(keep, g ** 2, 0.0))
        dz = -Vt.T @ jnp.where(keep, g / jnp.where(keep, S, 1.0), 0.0)
        small = jnp.max(jnp.abs(dz)) <= rtol * (jnp.max(jnp.abs(d * z)) + rtol)
        return pred, small

    def damped(z, d, g, S, Vt, lam):
        f = S / (S ** 2 + lam)
        dz = -Vt.T @ (f * g) / d
        rest = lam / (S ** 2 + lam)
        pred = 0.5 * jnp.sum(g ** 2 * (1.0 - rest ** 2))
        return z + dz, pred

    def body(s):
        r_t, J_t, Jc_t, rc_t = rj(s["z_t"])
        ok = jnp.all(jnp.isfinite(r_t)) & jnp.all(jnp.isfinite(J_t))
        c_t = jnp.where(ok, 0.5 * jnp.sum(r_t ** 2), jnp.inf)
        acc = c_t < s["cost"]
        first = ~jnp.isfinite(s["cost"])
        rho = jnp.where(first, 1.0, (s["cost"] - c_t) / jnp.maximum(s["pred_t"], 1e-300))
        fac = jax.lax.cond(acc, lambda: factor(Jc_t, rc_t),
                           lambda: (s["d"], s["g"], s["S"], s["Vt"]))
        d, g, S, Vt = fac
        z = jnp.where(acc, s["z_t"], s["z"])
        r = jnp.where(acc, r_t, s["r"])
        J = jnp.where(acc, J_t, s["J"])
        cost = jnp.where(acc, c_t, s["cost"])
        shrink = jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * jnp.clip(rho, 0.0, 1.0) - 1.0) ** 3)
        lam = jnp.where(acc, jnp.where(first, s["lam"], jnp.maximum(s["lam"] * shrink, 1e-12)),
                        s["lam"] * s["nu"])
        nu = jnp.where(acc, 2.0, s["nu"] * 2.0)
        pred_gn, small = gauss_newton(z, d, g, S, Vt)
        z_t, pred_t = damped(z, d, g, S, Vt, lam)
        stuck = lam > 1e16
        conv = jnp.isfinite(cost) & ((pred_gn <= FTOL * cost) | small
                                     | (stuck & (pred_gn <= STUCK_FTOL * cost)))
        return {"z": z, "r": r, "J": J, "cost": cost, "lam": lam, "nu": nu, "z_t": z_t,
                "pred_t": pred_t, "pred_gn": pred_gn, "d": d, "g": g, "S": S, "Vt": Vt,
                "it": s["it"] + 1, "rejected": s["rejected"] + jnp.where(acc, 0, 1),
                "done": conv | stuck, "conv": conv}

    if rows is None:                    # (tracing ``rj`` once more only for its shapes)
        rows = jax.eval_shape(rj, z0)[0].shape[0], jax.eval_shape(rj, z0)[3].shape[0]
    s0 = {"z": z0, "r": jnp.zeros(rows[0]), "J": jnp.zeros((rows[0], n)),
          "cost": jnp.asarray(jnp.inf), "lam": jnp.asarray(1e-3), "nu": jnp.asarray(2.0),
          "z_t": z0, "pred_t": jnp.asarray(jnp.inf), "pred_gn": jnp.asarray(jnp.inf),
          "d": jnp.ones(n), "g": jnp.zeros(n), "S": jnp.zeros(n), "Vt": jnp.zeros((n, n)),
          "it": jnp.int32(0), "rejected": jnp.int32(0), "done": jnp.asarray(False),
          "conv": jnp.asarray(False)}
    s = jax.lax.while_loop(lambda s: ~s["done"] & (s["it"] < settings.max_iter), body, s0)
    info = {"pred_gn": s["pred_gn"], "cost_total": s["cost"], "lam": s["lam"],
            "rejected": s["rejected"]}
    return s["z"], s["conv"], s["it"], s["r"], s["J"], info


#: Compiled fits by (static set-up, argument shapes): new data of the same shapes reuse them.
_EXECUTABLES: dict = {}


def _compiler_options() -> dict:
    """XLA options of the compiled fit. On the CPU, LLVM's optimisation level 1 instead of
    the default 3: measured back to back on the 60 s, 100 Hz skid-steer log with 8 segments
    (three runs each), the fit compiled in 2.3–2.7 s instead of 3.3–3.5 s and its 6
    iterations ran in the same time (1.5–1.7 s against 1.8 s), to the same cost; level 0
    compiles in 2.0–2.8 s but runs 3× slower (5.3–6.0 s). The primal simulation of
    :func:`_chunk_program` gains nothing (0.8 s either way) and keeps the default."""
    import jax

    return {"xla_backend_optimization_level": 1} if jax.default_backend() == "cpu" else {}


def _arg_key(args) -> tuple:
    """The structure, shapes and dtypes of a call's arguments: what an executable is for."""
    import jax

    leaves, tree = jax.tree_util.tree_flatten(args)
    return tree, tuple((getattr(x, "shape", ()), str(getattr(x, "dtype", type(x))))
                       for x in leaves)


class _Pending:
    """An executable being compiled in a background thread (XLA compiles without holding
    Python's lock, so the caller's own work goes on meanwhile): :meth:`result` waits for it
    and gives ``(executable, seconds of tracing, lowering and compiling)``; a compile that
    failed raises there."""

    def __init__(self, key, lowered=None, exe=None, lower_s: float = 0.0):
        import threading

        self._key, self._exe, self._error = key, exe, None
        self._seconds = lower_s
        self._thread = None
        if exe is None:
            def work(low=lowered):
                tic = time.perf_counter()
                try:
                    self._exe = low.compile(_compiler_options())
                except BaseException as e:   # noqa: BLE001 - raised again in result()
                    self._error = e
                self._seconds += time.perf_counter() - tic

            self._thread = threading.Thread(target=work, name="wmrsim-fit-compile",
                                            daemon=True)
            self._thread.start()

    def result(self):
        if self._thread is not None:
            self._thread.join()
            self._thread = None
            if self._error is not None:
                raise self._error
            if len(_EXECUTABLES) > 32:
                _EXECUTABLES.clear()
            _EXECUTABLES[self._key] = self._exe
        return self._exe, self._seconds


def _compiled(run, key, z0, data) -> _Pending:
    """The executable of the fit for this set-up and these argument shapes (``z0`` may be a
    ``jax.ShapeDtypeStruct``: only its shape is needed), as a :class:`_Pending`: traced and
    lowered here, compiled in a background thread; at once (0 s) when compiled before in
    this process."""
    k = (key, *_arg_key((z0, data)))
    if k in _EXECUTABLES:
        return _Pending(k, exe=_EXECUTABLES[k])
    tic = time.perf_counter()
    low = run.lower(z0, data)
    return _Pending(k, low, lower_s=time.perf_counter() - tic)


#: Automatic segments: the drift a start-value simulation may accumulate over one segment —
#: an angle channel (unit rad) 0.5 rad, a length channel (unit m) half the distance the
#: measured point has moved (a heading off by 0.5 rad) plus 3σ — and the safety factor on
#: the segment length.
DRIFT_ANGLE = 0.5
DRIFT_LENGTH = 0.5
AUTO_SAFETY = 2.0
#: Automatic segments: at least this many samples per segment, at most this many segments.
MIN_SEGMENT_SAMPLES = 10
MAX_AUTO_SEGMENTS = 64


class _Program:
    """A jitted function's executables by argument shapes, each compiled once — also ahead
    of use from another thread (:func:`precompile_simulations`): a call that needs one being
    compiled waits for it."""

    def __init__(self, fn):
        import threading

        import jax

        self._jit, self._exes, self._lock = jax.jit(fn), {}, threading.Lock()

    def executable(self, *args):
        k = _arg_key(args)
        with self._lock:
            exe = self._exes.get(k)
            if exe is None:
                exe = self._exes[k] = self._jit.lower(*args).compile()
        return exe


@lru_cache(maxsize=16)
def _chunk_program(model, settings: Settings, lay: _Layout) -> _Program:
    """One piece of a log simulated from a given state (nothing differentiated), compiled:
    ``(params, s, t0, t1, ts, inputs, jumps, kinks) -> (channels at ts (m, k), x(t1))``."""
    from ..sim.integrate import solve_dopri5

    def one(params, s, t0, t1, ts, inputs, jumps, kinks):
        out = solve_dopri5(_observed(model, lay), s, inputs, (t0, t1), params, ts=ts,
                           rtol=settings.rtol, atol=settings.atol, jump_ts=jumps,
                           step_ts=kinks, max_steps=step_budget(settings, lay))
        return _select(lay, out), out["x_end"]

    return _Program(one)


def _chunks(n: int) -> int:
    """The pieces a log of ``n`` samples is simulated in before the fit: the largest power
    of two within the automatic segments' caps (:data:`MAX_AUTO_SEGMENTS`,
    :data:`MIN_SEGMENT_SAMPLES`), so that every automatic segment count divides it."""
    cap = max(1, min(MAX_AUTO_SEGMENTS, (n - 1) // MIN_SEGMENT_SAMPLES))
    return 1 << (cap.bit_length() - 1)


def _chained(model, params, e: Experiment, settings: Settings, where: str,
             segments: int = 1):
    """``e`` simulated over its whole log with ``params``, piece after piece with one
    compiled program (:func:`_chunk_program`; the pieces of :func:`_chunks`, or the segments
    themselves where their count does not divide it), from ``e.x0`` and, where ``segments``
    > 1, from the segment starts: the end state of the previous segment (its start, where
    the simulation did not reach the end) with the measured states replaced by the log's.
    Returns the channels ``(n, k)`` (NaN where not reached) and the segment start states
    ``(segments, n_x)``. The start-value simulation of :func:`auto_segments` (one segment)
    and the segment states of :func:`estimate` share the program: a fit compiles one
    primal simulation per log shape."""
    C, lay, a, cuts, counts, run = _pieces(model, e, settings, where, segments)
    meas = {i: c for c, (kind, i) in enumerate(lay.kinds) if kind == "x"}
    per = C // segments
    s = np.asarray(e.x0, float).copy()
    start, starts, preds = s.copy(), [s.copy()], []
    exe = run.executable(params, s, *_piece(a, 0))
    for c in range(C):
        if c and c % per == 0:
            nxt = np.where(np.isfinite(s), s, start)
            for i, col in meas.items():
                nxt[i] = e.y[cuts[0][c], col]
            start = s = nxt
            starts.append(nxt.copy())
        pred, end = exe(params, s, *_piece(a, c))
        preds.append(np.asarray(pred)[:counts[0][c]])
        s = np.array(end)
    return np.concatenate(preds), np.array(starts)


def _pieces(model, e: Experiment, settings: Settings, where: str, segments: int):
    """The pieces :func:`_chained` simulates ``e`` in: ``(C, layout, arrays, cuts, counts,
    program)``."""
    C = _chunks(e.t.size)
    if segments > C or C % segments:
        C = segments
    one = Experiment(e.x0, e.inputs, e.t, e.channels, e.y, e.sigma, C, e.name, e.x0_free)
    lay, arrays, cuts, counts = _pack(model, [one], where)
    return C, lay, arrays, cuts, counts, _chunk_program(model, settings, lay)


def _piece(a: dict, c: int) -> tuple:
    """Piece ``c`` of the packed arrays ``a`` (numpy: slicing it compiles nothing, where a
    jax array's would)."""
    import jax

    return jax.tree_util.tree_map(lambda v: np.asarray(v[c]), (
        a["t0"], a["t1"], a["ts"], a["inputs"], a["jumps"], a["kinks"]))


def precompile_simulations(model, params, experiments: Sequence[Experiment],
                           settings: Settings = Settings(), where: str = "fit"):
    """Start compiling the start-value simulation of each log (:func:`_chained`, one
    segment: what :func:`auto_segments` runs) in a background thread, and return the thread
    (a daemon): XLA compiles without holding Python's lock, so the caller's own work — the
    bounds probed, the held-out logs read — goes on meanwhile, and the simulation finds its
    program compiled (or waits for it). Any error is left to the call that needs the
    program."""
    import threading

    def work():
        try:
            with float64():
                for e in experiments:
                    _, _, a, _, _, run = _pieces(model, e, settings, where, 1)
                    run.executable(params, np.asarray(e.x0, float), *_piece(a, 0))
        except Exception:          # noqa: BLE001 - the simulation itself reports it
            pass

    t = threading.Thread(target=work, name="wmrsim-fit-precompile", daemon=True)
    t.start()
    return t


@with_float64
def simulate_channels(model, params, experiment: Experiment, settings: Settings = Settings(),
                      where: str = "fit") -> np.ndarray:
    """The measured channels of ``experiment`` (n, k) simulated over its whole log from its
    initial state ``x0`` with ``params`` (nothing fitted, no segment restarts: a prediction of
    the whole log); NaN where the simulation did not reach a sample."""
    return _chained(model, params, experiment, settings, where)[0]


@with_float64
def auto_segments(model, params, experiment: Experiment, settings: Settings = Settings(),
                  where: str = "fit") -> tuple[int, dict]:
    """The number of shooting segments for a log, from the model's own divergence at the
    start values: ``(S, info)``.

    One simulation of the whole log from its first state with the start parameters gives the
    drift ``e(t) = ŷ(t) − y(t)``; the **drift time** ``T_d`` is the first time an angle channel
    drifts by more than :data:`DRIFT_ANGLE` or a length channel by more than
    :data:`DRIFT_LENGTH` times the distance the measured point (all length channels
    together) has moved from its start, plus 3σ
    (where a simulation that stops or blows up counts as drifted). Within ``T_d`` the
    predictions stay close to the data and depend on the parameters almost linearly — the
    least-squares problem of such a segment has no spurious minimum (a heading off by more
    than a quarter turn makes the position residuals fold back); beyond it a wrong start can
    lock onto one. The segments are at most ``T_d /`` :data:`AUTO_SAFETY` long: ``S = ⌈AUTO_SAFETY
    · T / T_d⌉`` rounded up to a power of two (so that the start values of one log, and logs
    of one length, mostly share a compiled program), between 1 and
    :data:`MAX_AUTO_SEGMENTS`, with at least
    :data:`MIN_SEGMENT_SAMPLES` samples each. A log that never drifts gets ``S = 1`` (single
    shooting). ``info`` holds ``drift_time_s``, the channel that drifted first and ``S``.
    """
    e = experiment
    pred = simulate_channels(model, params, e, settings, where)
    model_units = dict(zip(list(model.state_names) + list(model.derived_names),
                           list(model.state_units) + list(model.derived_units)))
    t = np.asarray(e.t, float)
    lengths = [c for c, name in enumerate(e.channels) if model_units.get(name) == "m"]
    # how far the measured point has moved from its start (all length channels together)
    moved = np.maximum.accumulate(np.sqrt(np.sum((e.y[:, lengths] - e.y[0, lengths]) ** 2,
                                                 axis=1))) if lengths else np.zeros(t.size)
    drift_at, first = np.full(len(e.channels), np.inf), None
    for c, name in enumerate(e.channels):
        unit = model_units.get(name, "")
        d = pred[:, c] - e.y[:, c]
        if unit == "rad":
            d = np.arctan2(np.sin(d), np.cos(d))
            tol = np.full(t.size, DRIFT_ANGLE)
        elif unit == "m":
            tol = DRIFT_LENGTH * moved + 3.0 * e.sigma[c]
        else:
            continue
        bad = ~np.isfinite(d) | (np.abs(d) > tol)
        if bad.any():
            drift_at[c] = t[int(np.argmax(bad))] - t[0]
    T = float(t[-1] - t[0])
    T_d = float(np.min(drift_at))
    if np.isfinite(T_d):
        first = e.channels[int(np.argmin(drift_at))]
    S = 1 if not np.isfinite(T_d) else int(math.ceil(AUTO_SAFETY * T / max(T_d, 1e-12)))
    S = 1 << max(S - 1, 0).bit_length()         # a power of two: one compiled program serves
    cap = max(1, min(MAX_AUTO_SEGMENTS, (e.t.size - 1) // MIN_SEGMENT_SAMPLES))
    S = min(S, 1 << (cap.bit_length() - 1))     # the largest power of two within the caps
    return S, {"segments": S, "drift_time_s": T_d if np.isfinite(T_d) else None,
               "drifted_first": first, "log_duration_s": T}


def _initial_nuisance(model, settings, lay: _Layout, params, experiments, where):
    """Start values of the nuisance parameters: the free initial states from the log's first
    row (they start there), the segment states from the measured channels at the segment
    starts and, for states the log does not measure, from a start-value simulation run
    segment by segment from those measured states (module docstring; :func:`_chained`)."""
    start = {}
    b = 0
    for e in experiments:
        _, starts = _chained(model, params, e, settings, where, e.segments)
        for k in range(e.segments):
            start[b + k] = starts[k]
        b += e.segments
    return np.array([start[bb][i] for bb, i in lay.nuis])


@with_float64
def estimate(model, params, free: Sequence[FreeParam], experiments: Sequence[Experiment],
             settings: Settings = Settings(), where: str = "fit") -> Estimate:
    """Fit the free parameters to the experiments (module docstring).

    ``model`` and ``params`` (its parameter pytree, holding the start values and every fixed
    value); ``free`` the free parameters (:class:`~wmrsim.scenario.fit_params.FreeParam`,
    starts inside their bounds); ``experiments`` one or more :class:`Experiment`. Returns an
    :class:`Estimate` (failures are a status, not an exception; bad set-ups raise
    :class:`~wmrsim.errors.InputError`).
    """
    import jax

    free = tuple(free)
    if not experiments:
        raise InputError("no log to fit", where)
    for fp in free:
        if not (fp.lower < fp.start < fp.upper):
            raise InputError(f"the start value {fp.start:g} of {fp.name!r} is not strictly "
                             f"inside its bounds [{fp.lower:g}, {fp.upper:g}]", where)
    lay, arrays, cuts, counts = _pack(model, experiments, where)
    sigma_c = CONTINUITY * float(min(np.min(e.sigma) for e in experiments))
    model.validate_params(params)
    key = (model, free, settings, lay)
    run = _programs(*key)
    # device_put, not jnp.asarray: the latter compiles a small program per array shape
    jarrays = jax.device_put(arrays)
    theta0 = np.array([fp.start for fp in free])
    data = (params, jarrays, sigma_c, jax.device_put(theta0))
    tic = time.perf_counter()
    # the fit compiles (in a thread) while the segments' start states are simulated
    pending = _compiled(run, key, jax.ShapeDtypeStruct((len(free) + len(lay.nuis),),
                                                       np.float64), data)
    nuis0 = _initial_nuisance(model, settings, lay, params, experiments, where)
    z0 = jax.device_put(np.concatenate([to_phi(free, theta0), nuis0]))
    exe, compile_s = pending.result()
    z, ok, steps, r, Jz, info = exe(z0, data)
    solver = {"rejected": int(info["rejected"]),
              "predicted_decrease": float(info["pred_gn"]), "damping": float(info["lam"]),
              "cost_with_continuity": float(info["cost_total"])}
    p = len(free)
    z, r, Jz = np.asarray(z), np.asarray(r), np.array(Jz)
    theta = from_phi(free, z[:p])                       # numpy: no program compiled
    nuis = z[p:]
    dth = dtheta_dphi(free, theta)
    at_bound = np.array([bool(abs(d) <= 1e-9 * max(abs(t), 1.0)) for d, t in zip(dth, theta)],
                        bool)
    J = Jz.copy()
    # ∂r/∂θ = ∂r/∂φ (dθ/dφ)⁻¹: diagonal, but for a parameter kept above another (triangular)
    T = np.diag(np.where(at_bound, 1.0, dth))
    if any(fp.above is not None for fp in free):
        T = jacobian_phi(free, z[:p])
    ok_ = ~at_bound
    J[:, :p] = 0.0
    if ok_.any():
        J[:, np.flatnonzero(ok_)] = Jz[:, :p][:, ok_] @ np.linalg.inv(T[np.ix_(ok_, ok_)])
    wall = time.perf_counter() - tic
    k = len(lay.kinds)
    n_meas_rows = lay.B * lay.m * k
    meas = np.zeros(r.size, bool)
    meas[:n_meas_rows] = np.repeat(arrays["mask"].reshape(-1), k) > 0
    reached = bool(np.all(np.isfinite(r)) and not np.any(np.abs(r) >= BIG_RESIDUAL))
    status = "converged" if bool(ok) and reached else "failed"
    if not reached:
        msg = ("the simulation did not reach every sample at the final values (it stopped: "
               "an event, a blow-up, or more integration steps than [fit] max_steps = "
               f"{step_budget(settings, lay)} per segment); the fit is not valid")
    elif not bool(ok):
        msg = f"Levenberg–Marquardt did not converge in {int(steps)} iterations"
    else:
        msg = f"converged in {int(steps)} iterations"
    rm = r[:n_meas_rows].reshape(lay.B, lay.m, k)
    pr = np.where(np.abs(rm) >= BIG_RESIDUAL, np.nan, arrays["y"] + rm / arrays["w"][:, None])
    predictions, b = [], 0
    for e, cnt in zip(experiments, counts):
        predictions.append(np.concatenate([pr[b + s, :cnt[s]] for s in range(e.segments)]))
        b += e.segments
    cost = 0.5 * float(np.sum(r[meas] ** 2))
    return Estimate(theta=theta, nuisance=nuis, residuals=r, meas=meas, jac=J, cost=cost,
                    iterations=int(steps), status=status, message=msg,
                    predictions=predictions, reached=reached, wall_s=wall,
                    compile_s=compile_s, n_params=p,
                    at_bound=tuple(bool(x) for x in at_bound), solver=solver)
