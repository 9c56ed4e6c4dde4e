"""Coverage of the reported 95 % intervals on logs of an independent oracle (tests/fit/_oracle.py)
with multiple shooting: a differential drive with unequal wheel radii, its pose tracked, three
shooting segments (the segment states are fitted too and must be charged to the degrees of
freedom). tests/fit/test_estimator.py covers the bicycle with single shooting, through the
estimator; this one goes through ``wmrsim.fit`` and its report (``fit.json``'s ``ci95``).
"""

from __future__ import annotations

import _oracle as orc
import numpy as np
import pytest

import wmrsim

N_LOGS = 100


@pytest.mark.slow
def test_95_percent_intervals_cover_the_truth_with_three_segments(tmp_path):
    """100 noise seeds of one manoeuvre (the commands fixed, the noise redrawn), fitted from
    30 % off with 3 shooting segments: each parameter's 95 % interval holds the truth in 90–99
    of 100 logs. If the intervals are right the count is Binomial(100, 0.95): P(< 90) = 2.8 %,
    P(= 100) = 0.6 %; the seeds are fixed, so the test is deterministic, and intervals that are
    too narrow (degrees of freedom not counting the segment states, a missing √s², the wrong
    block of the inverse) or too wide move the count outside."""
    names = ("r[0]", "r[1]", "l[0,1]")
    truth = {"r_R": 0.0805, "r_L": 0.0795, "l": 0.262}
    want = np.array([truth["r_R"], truth["r_L"], truth["l"]])
    hits = np.zeros(3, int)
    for s in range(N_LOGS):
        log = orc.diffdrive_log(tmp_path / f"s{s}", truth=truth, seed=1000 + s, T=12.0,
                                hz=10.0, segments=3, cmd_seed=7)
        res = wmrsim.fit(log.scenario, plots=False)
        assert res.status == "converged", res.report["message"]
        ci = np.array([res.report["parameters"][n]["ci95"] for n in names])
        hits += (ci[:, 0] <= want) & (want <= ci[:, 1])
    assert np.all((hits >= 90) & (hits <= 99)), dict(zip(names, hits.tolist()))
