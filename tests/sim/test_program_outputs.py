"""The compiled single-robot program's outputs (wmrsim.sim.integrate._RUN): the inputs and
derived quantities at the samples and at the end point come back as one array each, and
``split_end`` gives back the dict of ``solve_dopri5`` — compared with that function compiled
on its own, and with the closed form of the inputs."""

from __future__ import annotations

import jax
import numpy as np

from wmrsim.models import Bicycle
from wmrsim.sim import integrate as sim


def test_program_rows_split_into_the_solve_dict():
    model = Bicycle()
    inputs = {"v": {"table": [[0, 0.2], [1, 0.6], [3, 0.6]], "interp": "linear"},
              "beta_s": {"table": [[0, 0.0], [1.5, 0.3], [2.5, -0.2]], "interp": "previous"}}
    with jax.enable_x64(True):
        x, u, p = sim.prepare(model, {"theta": 0.1}, inputs)
        grid = sim.output_grid(0.0, 3.0, 0.1)
        jumps, kinks = sim.break_times(u, 0.0, 3.0, sim.get_solver("dopri5"))
        args = (x, u, p, 0.0, 3.0, grid, 0.0, 1e-8, 1e-10, jumps, kinks)
        static = dict(model=model, solver="dopri5", max_steps=10_000, has_jumps=True,
                      has_kinks=True)
        raw = jax.device_get(sim._RUN(*args, **static))
        # compiled with the program's own options: the same computation, the same bits
        alone = jax.device_get(jax.jit(lambda x: sim.solve_dopri5(
            model, x, u, (0.0, 3.0), p, ts=grid, rtol=1e-8, atol=1e-10, jump_ts=jumps,
            step_ts=kinks, max_steps=10_000), compiler_options=sim.COMPILER_OPTIONS)(x))
    assert set(raw) == set(sim.OUT_KEYS)
    n = grid.size
    assert raw["u"].shape == (n + 1, 2) and raw["derived"].shape[0] == n + 1
    out = sim.split_end(raw)
    assert set(out) == set(alone)
    for key in ("x", "x_end", "t_end", "num_steps", "result", "event"):
        np.testing.assert_array_equal(out[key], alone[key], err_msg=key)
    for key in ("u", "u_end", "derived", "d_end"):
        assert out[key].shape == alone[key].shape, key
        np.testing.assert_allclose(out[key], alone[key], rtol=1e-15, atol=1e-15, err_msg=key)
    # the inputs at the samples and at the end: the tables themselves
    v = np.interp(grid, [0, 1, 3], [0.2, 0.6, 0.6])
    beta = np.where(grid < 1.5, 0.0, np.where(grid < 2.5, 0.3, -0.2))
    np.testing.assert_allclose(out["u"], np.column_stack([v, beta]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(out["u_end"], [0.6, -0.2], rtol=0, atol=1e-15)
    assert float(out["t_end"]) == 3.0
