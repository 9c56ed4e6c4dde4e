"""One compiled program for all devices (stacked.spmd): each block's result is the one-device
program's, bit for bit, whatever the number of devices; frozen robots are still re-run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from wmrsim._float64 import with_float64
from wmrsim.models.unicycle import Unicycle
from wmrsim.sim import stacked as S
from wmrsim.sim.batch import _batch_inputs, _batch_params, simulate_batch
from wmrsim.sim.integrate import break_times
from wmrsim.sim.solvers import COMPILER_OPTIONS, get_solver

ROOT = Path(__file__).resolve().parents[2]


def _unicycle_blocks(n=10):
    m = Unicycle()
    v = np.linspace(0.5, 2.0, n)
    u, uax, n = _batch_inputs(m, {"v": v, "omega": 0.7}, None)
    p, pax, n = _batch_params(m, None, n)
    x0 = np.zeros((n, 3))
    x0[:, 2] = np.linspace(-1.0, 1.0, n)
    return m, x0, u, uax, p, pax


@pytest.mark.parametrize("kind", ["stacked", "vmap"])
def test_each_block_is_the_one_block_program_bit_for_bit(kind):
    m, x0, u, uax, p, pax = _unicycle_blocks()
    grid = np.linspace(0.0, 3.0, 7)
    jumps, kinks = break_times(u, 0.0, 3.0, get_solver("dopri5"))
    B = 4                                     # 3 blocks, the last one padded
    out = S.run_blocks(kind, m, "dopri5", 10_000, x0, u, uax, p, pax, 0.0, 3.0, grid, None,
                       1e-8, 1e-10, jumps, kinks, B, jax.devices())
    # the same block solve, jitted alone on one block (no shard_map)
    axes = S.Axes.of(uax, pax)
    one = with_float64(jax.jit(S.block_solve(kind, m, "dopri5", 10_000, axes, jumps is not None,
                                             kinks is not None),
                               compiler_options=COMPILER_OPTIONS))
    for lo in range(0, x0.shape[0], B):
        idx = np.minimum(np.arange(lo, lo + B), x0.shape[0] - 1)
        ref = one(x0[idx], S.index_tree(u, uax, idx), S.index_tree(p, pax, idx), 0.0, 3.0,
                  grid, 0.0, 1e-8, 1e-10, jumps, kinks)
        hi = min(lo + B, x0.shape[0])
        for k, v in ref.items():
            np.testing.assert_array_equal(out[k][lo:hi], np.asarray(v)[: hi - lo], err_msg=k)


def test_pilot_program_is_the_power_iteration_bit_for_bit():
    from wmrsim.sim.stiffness import power_iteration

    m, x0, u, uax, p, pax = _unicycle_blocks(8)
    axes = S.Axes.of(uax, pax)
    xs = np.stack([x0, x0 + 0.1])
    ts = np.array([0.0, 0.5])
    got = with_float64(S._pilot_program(m, axes, tuple(jax.devices())))(xs, ts, u, p)
    ref = with_float64(power_iteration(m, axes))(xs, ts, u, p)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(ref))


_TWO_DEVICES = r"""
import json, sys
import jax, numpy as np
from wmrsim.models.unicycle import Unicycle
from wmrsim.sim.batch import simulate_batch
sys.path.insert(0, {tests!r})
from test_batch import Growth, GrowthParams
d = jax.devices()
assert len(d) == 2, d
res = {{}}
n = 37
v = np.linspace(0.5, 2.0, n)
x0 = np.zeros((n, 3))
x0[:, 2] = np.linspace(-1.0, 1.0, n)
runs = {{}}
for label, devs in (("one", d[:1]), ("two", d)):
    # blocks of 4 by index, grouped by difficulty within 2 blocks: pilot, program, re-runs
    b = simulate_batch(Unicycle(), x0, {{"v": v, "omega": 0.7}}, (0.0, 3.0), rtol=1e-8,
                       atol=1e-10, block=4, sort_blocks=2, devices=devs, method="stacked")
    g = simulate_batch(Growth(), np.ones((9, 1)), {{}}, (0.0, 2.0),
                       GrowthParams(a=np.array([0, .2, 1, .3, 0, .1, 2, .4, .45])),
                       method="stacked", rtol=1e-8, atol=1e-10, block=2, devices=devs)
    runs[label] = (b, g)
b1, g1 = runs["one"]
b2, g2 = runs["two"]
res["x_equal"] = bool(np.array_equal(b1.x, b2.x) and np.array_equal(b1.derived, b2.derived))
res["steps_equal"] = bool(np.array_equal(b1.num_steps, b2.num_steps))
res["devices"] = [b1.stats["devices"], b2.stats["devices"]]
res["growth_equal"] = bool(np.array_equal(g1.x, g2.x, equal_nan=True))
res["growth_status"] = [list(g1.status), list(g2.status)]
res["n_rerun"] = [g1.stats["n_rerun"], g2.stats["n_rerun"]]
print(json.dumps(res))
"""


@pytest.mark.slow
def test_two_host_devices_give_the_one_device_results():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2",
               PYTHONPATH=str(ROOT / "src"))
    code = _TWO_DEVICES.format(tests=str(ROOT / "tests" / "sim"))
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res["devices"] == [1, 2]
    assert res["x_equal"] and res["steps_equal"], res
    assert res["growth_equal"], res
    s1, s2 = res["growth_status"]
    assert s1 == s2 and s1.count("failed") == 2          # a = 1 and 2 blow up before t = 2
    assert res["n_rerun"] == [2, 2]


def test_a_block_whose_robots_all_froze_re_runs_each_of_them():
    import sys

    sys.path.insert(0, str(ROOT / "tests" / "sim"))
    from test_batch import Growth, GrowthParams

    from wmrsim import simulate

    a = np.array([1.0, 2.0])                  # x = 1 / (1 − a t): both blow up before t = 2
    b = simulate_batch(Growth(), np.ones((2, 1)), {}, (0.0, 2.0), GrowthParams(a=a),
                       method="stacked", rtol=1e-8, atol=1e-10, block=2)
    assert b.stats["n_rerun"] == 2
    for i in range(2):
        tr = simulate(Growth(), [1.0], {}, (0.0, 2.0), GrowthParams(a=float(a[i])),
                      rtol=1e-8, atol=1e-10)
        assert b.robot(i).message == tr.message
        assert b.t_end[i] == pytest.approx(1 / a[i], rel=1e-3)


def test_devices_are_taken_once_and_none_is_an_input_error():
    from wmrsim.errors import InputError

    m, x0, *_ = _unicycle_blocks(3)
    d = jax.devices()[0]
    b = simulate_batch(m, x0, {"v": 1.0, "omega": 0.7}, (0.0, 1.0), devices=[d, d],
                       method="stacked")
    assert b.stats["devices"] == 1 and list(b.status) == ["success"] * 3
    with pytest.raises(InputError, match="devices"):
        simulate_batch(m, x0, {"v": 1.0, "omega": 0.7}, (0.0, 1.0), devices=[])
