"""Shared parts of the benchmarks against hand-written peers (bench/numba_peer.py,
bench/numba_trailers.py, bench/step_floor.py): scipy RK45's Dormand–Prince loop compiled
with numba for any right-hand side, a best-of-k timer, and the scripts' command line."""
import json
import sys
import time

import numpy as np
from numba import njit

#: Dormand–Prince 5(4) as scipy's RK45 writes it
A = np.array([[0, 0, 0, 0, 0], [1 / 5, 0, 0, 0, 0], [3 / 40, 9 / 40, 0, 0, 0],
              [44 / 45, -56 / 15, 32 / 9, 0, 0],
              [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0],
              [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]])
BW = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])


def make_dp5(rhs, n):
    """``dp5(y0, t1, rtol, atol, prm) -> (y(t1), accepted, rejected)``: scipy RK45's
    algorithm (RMS norm, safety 0.9, factors in [0.2, 10]) compiled with numba for the
    right-hand side ``rhs(q, out, prm)`` of ``n`` states."""

    @njit
    def dp5(y0, t1, rtol, atol, prm):
        y = y0.copy()
        K = np.empty((7, n))
        ynew = np.empty(n)
        tmp = np.empty(n)
        t = 0.0
        rhs(y, K[0], prm)
        h = 1e-3
        nacc = 0
        nrej = 0
        while t < t1:
            rejected = False
            while True:
                if t + h > t1:
                    h = t1 - t
                for s in range(1, 6):
                    for j in range(n):
                        acc = y[j]
                        for k in range(s):
                            acc += h * A[s, k] * K[k, j]
                        tmp[j] = acc
                    rhs(tmp, K[s], prm)
                for j in range(n):
                    acc = y[j]
                    for k in range(6):
                        acc += h * BW[k] * K[k, j]
                    ynew[j] = acc
                rhs(ynew, K[6], prm)
                en = 0.0
                for j in range(n):
                    e = 0.0
                    for k in range(7):
                        e += E[k] * K[k, j]
                    x = h * e / (atol + max(abs(y[j]), abs(ynew[j])) * rtol)
                    en += x * x
                en = np.sqrt(en / n)
                if en < 1.0:
                    fac = 10.0 if en == 0.0 else min(10.0, 0.9 * en ** (-0.2))
                    if rejected:
                        fac = min(1.0, fac)
                    t += h
                    h *= fac
                    y[:] = ynew
                    K[0, :] = K[6, :]
                    nacc += 1
                    break
                h *= max(0.2, 0.9 * en ** (-0.2))
                rejected = True
                nrej += 1
        return y, nacc, nrej

    return dp5


def best(fn, k):
    """``(best wall seconds of k calls, last result)`` after one warm-up call."""
    fn()
    b = 1e9
    r = None
    for _ in range(k):
        t = time.perf_counter()
        r = fn()
        b = min(b, time.perf_counter() - t)
    return b, r


def main(run, summary, argv=None) -> int:
    """``run()``'s dict as JSON with ``--json``, else the line ``summary(result)``."""
    argv = sys.argv[1:] if argv is None else argv
    r = run()
    print(json.dumps(r) if "--json" in argv else summary(r))
    return 0
