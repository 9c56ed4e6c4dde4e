"""Where a step of one trajectory goes: the 20 s one-wheel skid-steer run
(``scenarios/guide1/p4_one_wheel_20s.toml``, rtol 1e-6, atol 1e-8) three ways, per step:

* ``simulate``: the whole call (argument checks, the compiled solve, the copy back, the
  Trajectory), over its steps;
* ``compiled_solve``: the compiled single-robot program alone (wmrsim's Dormand–Prince loop
  with step-size control, break points, events, output);
* ``stages_only``: a compiled loop that only evaluates the seven stages of each step (the
  model's right-hand side six times and the stage sums; no step-size control, no output) —
  the floor of any Dormand–Prince loop written in JAX for this model on XLA's CPU backend,
  since every stage is a separate kernel of the right-hand side.

Run: ``python bench/step_floor.py [--json]``. Times are wall-clock, best of 30–50 calls.
"""
import os
import sys
from pathlib import Path

os.environ.setdefault("EQX_ON_ERROR", "nan")
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _peer import best, main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "guide1" / "p4_one_wheel_20s.toml"
INPUTS = {"tau_left": 0.0, "tau_right": 10.0}
RTOL, ATOL, T1 = 1e-6, 1e-8, 20.0


def run() -> dict:
    """The three figures (module docstring) as a dict, per step in µs."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from wmrsim import simulate
    from wmrsim._float64 import float64
    from wmrsim.inputs.signals import evaluate
    from wmrsim.scenario import load_scenario
    from wmrsim.sim import integrate as sim
    from wmrsim.sim._dopri5 import A_LOWER, C
    from wmrsim.sim._lowering import lowered

    scn = load_scenario(SCENARIO)
    model = scn.model
    with float64():
        tr = simulate(model, {}, INPUTS, (0.0, T1), scn.params, rtol=RTOL, atol=ATOL,
                      ts=[0.0, T1])
        steps = int(tr.stats["num_steps"])
        t_sim, _ = best(lambda: simulate(model, {}, INPUTS, (0.0, T1), scn.params, rtol=RTOL,
                                       atol=ATOL, ts=[0.0, T1]), 30)

        x, u, p = sim.prepare(model, {}, INPUTS, scn.params)
        jumps, kinks = sim.break_times(u, 0.0, T1, sim.get_solver("dopri5"))
        args = (jnp.asarray(x), u, p, 0.0, T1, np.array([0.0, T1]), 0.0, RTOL, ATOL,
                np.asarray(jumps), np.asarray(kinks))
        static = dict(model=model, solver="dopri5", max_steps=100_000, has_jumps=True,
                      has_kinks=True)
        solve = sim._RUN.lower(*args, **static).compile()
        t_solve, _ = best(lambda: jax.block_until_ready(solve(*args)), 50)

        rhs = lowered(model.rhs, sim.SCALAR_MIN_SIZE)
        h = T1 / steps

        def stages(x0):
            def body(c):
                i, t, y = c
                k = [rhs(t, y, evaluate(u, t), p)]
                for row, ci in zip(A_LOWER, C):
                    k.append(rhs(t + ci * h, y + h * sum(a * kj for a, kj in zip(row, k)
                                                         if a != 0.0), evaluate(u, t), p))
                return i + 1, t + h, y + h * sum(a * kj for a, kj in zip(A_LOWER[-1], k)
                                                 if a != 0.0)
            return jax.lax.while_loop(lambda c: c[0] < steps, body,
                                      (0, jnp.asarray(0.0), x0))[2]

        floor = jax.jit(stages, compiler_options=sim.COMPILER_OPTIONS).lower(
            jnp.asarray(x)).compile()
        t_floor, _ = best(lambda: jax.block_until_ready(floor(jnp.asarray(x))), 50)
    us = {k: 1e6 * v / steps for k, v in (("simulate", t_sim), ("compiled_solve", t_solve),
                                          ("stages_only", t_floor))}
    return {"scenario": "p4_one_wheel_20s", "steps": steps, "us_per_step": us,
            "ms": {k: 1e3 * v for k, v in (("simulate", t_sim), ("compiled_solve", t_solve),
                                           ("stages_only", t_floor))}}


def summary(r) -> str:
    us, ms = r["us_per_step"], r["ms"]
    return (f"{r['scenario']}, {r['steps']} steps: simulate {ms['simulate']:.3f} ms "
            f"({us['simulate']:.2f} µs/step), compiled solve {ms['compiled_solve']:.3f} ms "
            f"({us['compiled_solve']:.2f}), stages only {ms['stages_only']:.3f} ms "
            f"({us['stages_only']:.2f})")


if __name__ == "__main__":
    sys.exit(main(run, summary))
