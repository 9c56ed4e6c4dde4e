"""The package as a library: the curated top-level API, and nothing process-wide — importing
wmrsim sets no environment variable and no JAX option, and wmrsim's own computations run in
float64 inside their calls, leaving a float32 process float32."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import wmrsim


def run_fresh(code: str) -> dict:
    """Run ``code`` in a fresh interpreter (no test settings: float32 JAX, no cache) and
    return the JSON it prints last."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("JAX_", "EQX_", "WMRSIM_", "XLA_"))}
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                       text=True, timeout=300, env=env)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_the_curated_api_resolves():
    for name in wmrsim.__all__:
        assert getattr(wmrsim, name) is not None, name
    assert set(dir(wmrsim)) == set(wmrsim.__all__)
    with pytest.raises(AttributeError):
        wmrsim.no_such_name  # noqa: B018


def test_import_changes_nothing_in_the_process():
    out = run_fresh("""
        import json, os, sys
        before = dict(os.environ)
        import wmrsim
        heavy = sorted(m for m in ("jax", "numpy", "equinox", "diffrax", "sympy", "matplotlib")
                       if m in sys.modules)
        print(json.dumps({"env_changed": dict(os.environ) != before, "heavy": heavy}))
    """)
    assert out == {"env_changed": False, "heavy": []}


@pytest.mark.slow
def test_simulations_are_float64_and_leave_a_float32_process_alone():
    """simulate, simulate_batch, solver = "auto" and a steady-state solve in a process that
    never asked for float64: results in float64 (equal to the same run in a float64
    process), and afterwards the process is still float32 with no persistent cache set."""
    code = """
        import json, os, sys
        import jax, jax.numpy as jnp
        if sys.argv[1] == "x64":
            jax.config.update("jax_enable_x64", True)
        import numpy as np
        from wmrsim import simulate, simulate_batch
        from wmrsim.models import Unicycle
        from wmrsim.models.skid_steer import SkidSteer
        from wmrsim.models.skid_steer_analysis import steady_side_speeds

        tr = simulate(Unicycle(), {"theta": 0.1}, {"v": 1.0, "omega": 0.3}, (0.0, 2.0))
        b = simulate_batch(Unicycle(), np.zeros((3, 3)), {"v": np.array([1.0, 2.0, 3.0]),
                           "omega": 0.1}, (0.0, 1.0))
        ss = simulate(SkidSteer(), {}, {"tau_left": 10.0, "tau_right": 10.0}, (0.0, 1.0),
                      solver="auto")
        v = steady_side_speeds(SkidSteer(), SkidSteer().default_params(), 10.0, 10.0)
        print(json.dumps({
            "dtypes": [str(tr.x.dtype), str(b.x.dtype), str(ss.x.dtype)],
            "x": tr.x[-1].tolist(), "batch": b.final("x").tolist(), "vx": float(ss["vx"][-1]),
            "steady": list(v), "solver": ss.stats["solver"],
            "x64_after": bool(jax.config.jax_enable_x64),
            "float_after": str(jnp.ones(1).dtype),
            "cache_dir": jax.config.jax_compilation_cache_dir}))
    """
    f32 = run_fresh(code.replace("sys.argv[1]", "'f32'"))
    f64 = run_fresh(code.replace("sys.argv[1]", "'x64'"))
    assert f32["dtypes"] == ["float64"] * 3 and f32["solver"] == "dopri5"
    assert f32["x64_after"] is False and f32["float_after"] == "float32"
    assert f32["cache_dir"] is None
    for k in ("x", "batch", "vx", "steady"):
        assert f32[k] == f64[k], k


def test_a_closed_loops_report_is_float64_in_a_float32_process(tmp_path):
    """The report of a closed loop on a logged reference whose robot stood still at the end
    (consecutive points 1e-8 m apart): in a float32 process its goal and distances are the
    float64 process's. In float32 the tiny last segments divided 0 by 0: the goal was NaN
    and the run was flagged as 'nan m from the goal'."""
    t = np.arange(0.0, 12.5, 0.5)
    x = np.minimum(t, 8.0) * 0.5
    y = 0.2 * np.sin(x) + np.where(t > 8.0, 1e-8 * (t - 8.0), 0.0)
    (tmp_path / "log.csv").write_text("t [s],x [m],y [m]\n" + "".join(
        f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(t.tolist(), x.tolist(), y.tolist())))
    code = f"""
        import json, sys
        import jax
        if sys.argv[1] == "x64":
            jax.config.update("jax_enable_x64", True)
        import wmrsim
        from wmrsim.scenario.load import scenario_from_dict
        scn = scenario_from_dict({{"model": "unicycle", "initial": {{"y": 0.1}},
            "controller": {{"type": "kanayama",
                            "reference": {{"type": "csv", "file": "log.csv"}}}},
            "simulation": {{"t_end": 14, "dt_out": 0.1}}}}, base={str(tmp_path)!r})
        tr = scn.simulate()
        m = scn.model.report(tr, scn.params)["control"]
        print(json.dumps({{"goal": m["goal"]["distance"], "x": m["goal"]["x"],
                           "verdict": m["verdict"], "flags": m["flags"]}}))
    """
    f32 = run_fresh(code.replace("sys.argv[1]", "'f32'"))
    f64 = run_fresh(code.replace("sys.argv[1]", "'x64'"))
    assert f32 == f64
    assert math.isfinite(f32["goal"]) and f32["goal"] < 0.05 and f32["verdict"] == "ok", f32
