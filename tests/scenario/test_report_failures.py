"""Reports never cost the result: once a run's simulation is done, a failure while computing
its report or drawing a figure keeps the simulation's files (``trajectory.csv`` whole, the
other figures), says what failed in ``meta.json`` (status ``failed``, ``report_failures``) and
makes the command exit 1 — never a traceback, never a lost folder. Also the report that used
to fail so: a trailer chain's steady turn at |R_0| = v/ω far past 10¹⁵⁰ m (it overflowed)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wmrsim import cli
from wmrsim.models.trailer_turns import steady_turn
from wmrsim.scenario.load import load_scenario
from wmrsim.scenario.run import run_scenario

UNICYCLE = """\
name = "u_report"
model = "unicycle"
[inputs]
v = 0.5
omega = 0.3
[simulation]
t_end = 1
dt_out = 0.1
[output]
plots = ["states", "inputs"]
animation = false
"""


@pytest.fixture
def scenario(tmp_path):
    f = tmp_path / "u.toml"
    f.write_text(UNICYCLE)
    return f


def _boom(*a, **k):
    raise OverflowError("(34, 'Numerical result out of range')")


def test_a_failing_report_keeps_the_trajectory_and_says_why(scenario, tmp_path, monkeypatch):
    scn = load_scenario(scenario)
    monkeypatch.setattr(type(scn.model), "report", _boom)
    res = run_scenario(scn, tmp_path / "out")
    folder = tmp_path / "out" / "u_report"
    assert res.folder == folder and not res.ok
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["status"] == "failed"
    assert meta["report_failures"] == [{"stage": "the model's report", "error":
                                        "OverflowError: (34, 'Numerical result out of range')"}]
    assert "the model's report failed" in meta["message"]
    # the simulation itself is whole: v = 0.5, ω = 0.3 from the origin → x(1) = sin(0.3)/0.6
    rows = np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1)
    header = (folder / "trajectory.csv").read_text().splitlines()[0].split(",")
    x, y = rows[-1, header.index("x")], rows[-1, header.index("y")]
    assert x == pytest.approx(math.sin(0.3) / 0.6, rel=1e-6)
    assert y == pytest.approx((1 - math.cos(0.3)) / 0.6, rel=1e-6)
    assert {"states.png", "inputs.png", "trajectory.csv", "meta.json", "scenario"} == \
        {p.name for p in folder.iterdir()}    # scenario/: the copies of the scenario as run
    assert meta["files"] == sorted(meta["files"], key=meta["files"].index)  # listed as written
    assert set(meta["files"]) == {p.name for p in folder.iterdir()}


def test_a_failing_figure_is_left_out_and_the_others_written(scenario, tmp_path, monkeypatch):
    import wmrsim.scenario.run as R

    real = R.render_generic

    def render(kind, path, *a, **k):
        if kind == "states":
            raise ValueError("cannot draw 1e308")
        return real(kind, path, *a, **k)

    monkeypatch.setattr(R, "render_generic", render)
    res = run_scenario(load_scenario(scenario), tmp_path / "out")
    folder = res.folder
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["status"] == "failed" and not res.ok
    assert meta["report_failures"] == [{"stage": "the plot states.png",
                                        "error": "ValueError: cannot draw 1e308",
                                        "file": "states.png"}]
    assert {p.name for p in folder.iterdir()} == {"inputs.png", "trajectory.csv", "meta.json",
                                                  "scenario"}
    assert set(meta["files"]) == {"inputs.png", "trajectory.csv", "meta.json", "scenario"}


def test_the_command_exits_1_without_a_traceback(scenario, tmp_path, monkeypatch, capsys):
    scn = load_scenario(scenario)
    monkeypatch.setattr(type(scn.model), "report", _boom)
    code = cli.main(["run", str(scenario), "--out", str(tmp_path / "out"), "-q"])
    err = capsys.readouterr().err
    assert code == 1
    assert "Traceback" not in err
    assert f"{scenario}: the run's report or figures failed: the model's report: " \
           "OverflowError" in err
    assert (tmp_path / "out" / "u_report" / "trajectory.csv").is_file()


@pytest.mark.parametrize("omega0", [1e-300, 5e-324, -1e-200])
def test_a_steady_turn_of_an_astronomic_radius_is_the_straight_line_limit(omega0):
    """|R_0| = |v0/ω0| past 10¹⁵⁰ m used to overflow (R²); in units of the largest length the
    recurrence stays finite: every R_i → R_0 (R_i² = R_0² + Σ(Lh² − L²) and R_0² dwarfs the
    sum), β_i → (L_i + Lh_i)/R_0 → 0, and reversing stays unstable (λ_i = −v_i/L_i > 0)."""
    L, Lh, v0 = [0.66, 0.66], [0.2, 0.2], -0.3
    st = steady_turn(L, Lh, omega0, v0, limit=math.pi / 2)
    r0 = v0 / omega0
    assert st.exists and st.stable is False and st.reachable is False
    if math.isfinite(r0):
        assert st.kind == "turn"
        assert all(r == pytest.approx(r0, rel=1e-12) for r in st.R)
        assert all(abs(b) <= 2 * (li + lh) / abs(r0) for b, li, lh in zip(st.beta, L, Lh))
    else:  # v0/ω0 beyond a float: the straight line itself
        assert st.kind == "straight" and st.beta == (0.0, 0.0)
    assert all(lam == pytest.approx(-v0 / li) for lam, li in zip(st.eigenvalues, L))


def test_the_scaled_recurrence_matches_the_textbook_one_at_ordinary_radii():
    """The rescaled recurrence against R_i² = R_{i−1}² + Lh_i² − L_i² and
    sin β_i = (R_{i−1} L_i + Lh_i R_i)/(R_{i−1}² + Lh_i²) in plain Python, radii ≥ 2 m."""
    L, Lh = np.array([0.66, 0.66, 0.5]), np.array([0.2, 0.2, -0.1])
    for w0, v0 in [(0.25, 0.5), (-0.2, 0.6), (0.1, -1.0)]:
        st = steady_turn(L, Lh, w0, v0)
        R = [v0 / w0]
        for li, lh in zip(L, Lh):
            R.append(math.copysign(math.sqrt(R[-1] ** 2 + lh**2 - li**2), R[-1]))
        beta = [math.atan2(R[i] * L[i] + Lh[i] * R[i + 1], R[i] * R[i + 1] - Lh[i] * L[i])
                for i in range(3)]
        np.testing.assert_allclose(st.R, R, rtol=1e-13)
        np.testing.assert_allclose(st.beta, beta, rtol=1e-12, atol=1e-15)


def test_report_failures_only_catch_errors_not_signals(scenario, tmp_path, monkeypatch):
    """A signal's exception inside a report unwinds the run (no folder), as before."""
    scn = load_scenario(scenario)

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(type(scn.model), "report", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_scenario(scn, tmp_path / "out")
    assert list(Path(tmp_path / "out").iterdir()) == []
