"""The solver of ``wmrsim fit`` against optimistix (``python bench/fit_solver.py [names]``).

For each bundled fit (``scenarios/fit/*.toml``, segments as the fit chooses them) both solvers
minimise the same residuals of the same compiled model from the same start ``z0`` (free
parameters in their bound transformations, segment states):

* ``own``: :func:`wmrsim.fit.estimator._marquardt` (Marquardt's scaling recomputed at every
  accepted point, SVD of the per-segment compressed system);
* ``optimistix``: ``optimistix.least_squares`` with ``LevenbergMarquardt(rtol=1e-8,
  atol=1e-8)`` on the problem rescaled by the start Jacobian's column norms, ``z = u / D₀``
  (Marquardt's scaling fixed at the start), 300 steps at most.

Reported per fit: iterations (residual-and-Jacobian evaluations for the own loop; optimistix's
steps), the final cost ½|r|² (continuity rows included), whether each says it converged, and
the warm wall time of each (a second call of the compiled program).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def compare(scenario: Path) -> dict:
    import jax
    import jax.numpy as jnp
    import optimistix as optx

    from wmrsim.fit import estimator as E
    from wmrsim.fit.run import _auto, _physical_bounds, prepare_fit
    from wmrsim.scenario.fit_params import from_phi, to_phi

    scn, spec, free, exps, _ = prepare_fit(scenario)
    where = "bench"
    settings = E.Settings(rtol=spec.rtol, atol=spec.atol, max_steps=spec.max_steps,
                          max_iter=spec.max_iter)
    free, _ = _physical_bounds(scn, free, where)
    if spec.segments is None:
        exps = [_auto(scn, e, settings, where, []) for e in exps]
    model = scn.model
    free = tuple(free)
    lay, arrays, cuts, _ = E._pack(model, exps, where)
    sigma_c = E.CONTINUITY * float(min(np.min(e.sigma) for e in exps))
    ja = jax.tree_util.tree_map(jnp.asarray, arrays)
    nuis0 = E._initial_nuisance(model, settings, lay, ja, scn.params, exps, cuts)
    theta0 = np.array([fp.start for fp in free])
    z0 = jnp.asarray(np.concatenate([to_phi(free, theta0), nuis0]))
    p = len(free)
    data = (scn.params, ja, sigma_c, jnp.asarray(theta0))

    def resid(z, data):
        base, a, sc, starts = data
        theta = from_phi(free, z[:p], starts)
        r, *_ = E._all_rj(model, free, settings, lay, base, theta, z[p:], a, sc)
        return r

    own = E._programs(model, free, settings, lay)
    exe = own.lower(z0, data).compile()
    out = exe(z0, data)
    tic = time.perf_counter()
    z, conv, it, r, J, info = exe(z0, data)
    jax.block_until_ready(z)
    t_own = time.perf_counter() - tic
    J0 = np.asarray(jax.jit(jax.jacfwd(resid))(z0, data))
    D0 = np.sqrt(np.sum(J0 ** 2, axis=0))
    D0 = jnp.asarray(np.where(D0 > 0, D0, 1.0))
    solver = optx.LevenbergMarquardt(rtol=1e-8, atol=1e-8)

    @jax.jit
    def ox(u0, data):
        sol = optx.least_squares(lambda u, d: resid(u / D0, d), solver, u0, data,
                                 max_steps=300, throw=False)
        return sol.value, sol.result == optx.RESULTS.successful, sol.stats["num_steps"]

    u0 = z0 * D0
    jax.block_until_ready(ox(u0, data))
    tic = time.perf_counter()
    u, ok, steps = ox(u0, data)
    jax.block_until_ready(u)
    t_ox = time.perf_counter() - tic
    r_ox = np.asarray(jax.jit(resid)(u / D0, data))
    del out
    return {"fit": scenario.stem, "segments": [e.segments for e in exps],
            "own": {"iterations": int(it), "converged": bool(conv),
                    "cost": 0.5 * float(np.sum(np.asarray(r) ** 2)), "warm_s": t_own},
            "optimistix": {"steps": int(steps), "converged": bool(ok),
                           "cost": 0.5 * float(np.sum(r_ox ** 2)), "warm_s": t_ox}}


def run(names=None) -> list:
    from wmrsim._float64 import float64

    files = sorted((ROOT / "scenarios" / "fit").glob("*.toml"))
    if names:
        files = [f for f in files if f.stem in names]
    out = []
    with float64():
        for f in files:
            out.append(compare(f))
            print(json.dumps(out[-1]), file=sys.stderr, flush=True)
    return out


if __name__ == "__main__":
    print(json.dumps(run(sys.argv[1:] or None), indent=2))
