"""The minimal model and the minimal controller of docs/extending.md run as written and match
their closed forms; the model needs no more than the members `Model` declares required."""

from __future__ import annotations

import re
from pathlib import Path

import equinox as eqx
import numpy as np

from wmrsim import simulate
from wmrsim.control import ClosedLoop
from wmrsim.models import Unicycle
from wmrsim.models.base import Model

DOC = Path(__file__).resolve().parents[2] / "docs" / "extending.md"


def doc_snippet(marker: str) -> str:
    """The ```python block that follows ``<!-- marker -->`` in docs/extending.md."""
    m = re.search(rf"<!-- {marker} -->\n```python\n(.*?)\n```", DOC.read_text(encoding="utf-8"),
                  re.S)
    assert m, f"docs/extending.md has no python block after <!-- {marker} -->"
    return m.group(1)


def test_the_required_members_are_the_physics_only():
    """What a model must define (abstract on Model) is the names/units and the physics; every
    engine hint and report hook has a default."""
    assert Model.__abstractmethods__ == {"state_names", "state_units", "input_names",
                                         "input_units", "default_params", "rhs"}


def test_minimal_model_runs_as_written_and_matches_the_closed_form():
    code = doc_snippet("minimal-model")
    body = [ln for ln in code.splitlines()
            if ln.strip() and not ln.startswith(("import ", "from "))]
    assert len(body) <= 15, f"the minimal model is {len(body)} lines, not about a dozen"
    ns: dict = {}
    exec(compile(code, str(DOC), "exec"), ns)
    model = ns["LaggedUnicycle"]()
    assert isinstance(model, Model) and not model.is_closed_loop

    # as the docs call it: default tolerances
    tr = simulate(model, {}, {"v_cmd": 1.0, "omega": 0.0}, (0.0, 3.0))
    assert tr.ok, tr.message
    assert tr.state_names == ("x", "y", "theta", "v") and tr.model == "lagged_unicycle"

    # v̇ = (1 − v)/τ from rest: v = 1 − e^(−t/τ), x = t − τ (1 − e^(−t/τ)), y = θ = 0
    tau = 0.5
    tr = simulate(model, {}, {"v_cmd": 1.0, "omega": 0.0}, (0.0, 3.0), rtol=1e-11, atol=1e-12)
    t = tr.t
    np.testing.assert_allclose(tr["v"], 1.0 - np.exp(-t / tau), rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr["x"], t - tau * (1.0 - np.exp(-t / tau)), rtol=0, atol=1e-9)
    assert np.abs(tr["y"]).max() == 0.0 and np.abs(tr["theta"]).max() == 0.0

    # a new parameter value, the same model: a slower lag
    p = ns["LagParams"](tau=2.0)
    tr = simulate(model, {}, {"v_cmd": 1.0, "omega": 0.3}, (0.0, 3.0), p, rtol=1e-11,
                  atol=1e-12)
    np.testing.assert_allclose(tr["v"], 1.0 - np.exp(-tr.t / 2.0), rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr["theta"], 0.3 * tr.t, rtol=0, atol=1e-9)


def test_minimal_controller_runs_as_written_and_matches_the_closed_form():
    """On the default reference (the line y = 0 at 0.5 m/s) the unicycle's heading under
    ω = ω_r + k (θ_r − θ) is θ0 e^(−k t), k = 2 /s; the speed is the reference's."""
    ns: dict = {}
    exec(compile(doc_snippet("minimal-controller"), str(DOC), "exec"), ns)
    loop = ClosedLoop(Unicycle(), ns["HeadingHold"]())
    tr = simulate(loop, {"theta": 0.3}, {"v": 0.0, "omega": 0.0}, (0.0, 5.0))
    assert tr.ok, tr.message
    tr = simulate(loop, {"theta": 0.3}, {"v": 0.0, "omega": 0.0}, (0.0, 5.0), rtol=1e-11,
                  atol=1e-12)
    decay = 0.3 * np.exp(-2.0 * tr.t)
    np.testing.assert_allclose(tr["theta"], decay, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr["e_heading"], decay, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr["v_applied"], 0.5, rtol=0, atol=1e-12)
    # other gains, the same compiled structure: k = 0.5
    p = eqx.tree_at(lambda q: q.controller, loop.default_params(), ns["HeadingGains"](k=0.5))
    tr = simulate(loop, {"theta": 0.3}, {"v": 0.0, "omega": 0.0}, (0.0, 5.0), p, rtol=1e-11,
                  atol=1e-12)
    np.testing.assert_allclose(tr["theta"], 0.3 * np.exp(-0.5 * tr.t), rtol=0, atol=1e-9)
