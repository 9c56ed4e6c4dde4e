"""``wmrsim.cli._forkpool.WarmForkPool``: the plot workers of ``wmrsim run``, the second forked from
the first once warm. Each test runs the pool in a fresh Python process (the test process has
JAX's threads, which a fork must not copy) and checks what it reports: who ran which job, what
the futures hold, that nothing hangs and no worker is left behind."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

PRELUDE = textwrap.dedent("""
    import json, os, signal, sys, time
    from concurrent.futures import wait
    from concurrent.futures.process import BrokenProcessPool
    from wmrsim.cli._forkpool import WarmForkPool

    WARM = []

    def init(tag, delay=0.0):
        time.sleep(delay)
        WARM.append(tag)          # seen by the forked workers: they are copies of this one

    def after_fork(parent):
        WARM.append(("forked from", parent))

    def who(i):
        time.sleep(0.05)
        return {"i": i, "pid": os.getpid(), "ppid": os.getppid(), "warm": list(map(str, WARM))}

    def fail(msg):
        raise ValueError(msg)

    def die():
        os.kill(os.getpid(), signal.SIGKILL)

    def alive(pid):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        with open(f"/proc/{pid}/stat") as f:   # a zombie is not running
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
""")


def run(body: str, timeout: float = 60) -> dict:
    """Run PRELUDE + ``body`` (which prints one JSON line) in a fresh process."""
    env = dict(os.environ, PYTHONPATH=str(SRC))
    p = subprocess.run([sys.executable, "-c", PRELUDE + textwrap.dedent(body)], env=env,
                       capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not hasattr(os, "fork") or not Path("/proc").exists(),
                                 reason="fork and /proc (Linux)")]


def test_two_workers_share_the_jobs_and_the_second_is_forked_warm_from_the_first():
    """Every job runs once, in order of submission, its result in its future; both workers
    take jobs; the second is a child of the first and has the first's initializer's state
    (it ran once, in the first) plus its own ``after_fork`` with the first's pid."""
    out = run("""
        pool = WarmForkPool(2, init, ("warm",), after_fork=after_fork)
        futs = [pool.submit(who, i) for i in range(8)]
        res = [f.result(timeout=30) for f in futs]
        first = pool._pid
        pool.shutdown(wait=True)
        print(json.dumps({"res": res, "first": first, "me": os.getpid(),
                          "left": [p for p in {r["pid"] for r in res} if alive(p)]}))
    """)
    res = out["res"]
    assert [r["i"] for r in res] == list(range(8))
    pids = {r["pid"] for r in res}
    assert pids - {out["first"]}, "the second worker ran no job"
    assert len(pids) == 2 and out["first"] in pids
    for r in res:
        if r["pid"] == out["first"]:
            assert r["ppid"] == out["me"] and r["warm"] == ["warm"]
        else:
            assert r["ppid"] == out["first"]
            assert r["warm"] == ["warm", str(("forked from", out["first"]))]
    assert out["left"] == []


def test_an_error_in_a_job_reaches_its_future_and_the_pool_goes_on():
    out = run("""
        pool = WarmForkPool(2, init, ("warm",))
        bad = pool.submit(fail, "no such column")
        good = pool.submit(who, 1)
        try:
            bad.result(timeout=30)
            err = None
        except ValueError as e:
            err = [str(e), "".join(getattr(e, "__notes__", []))]
        ok = good.result(timeout=30)["i"]
        pool.shutdown()
        print(json.dumps({"err": err, "ok": ok}))
    """)
    assert out["err"][0] == "no such column"
    assert "in the plot worker" in out["err"][1] and "fail" in out["err"][1]
    assert out["ok"] == 1


def test_a_killed_worker_breaks_the_pool_instead_of_hanging():
    """A worker killed in a job: that job and the queued ones fail with BrokenProcessPool
    within seconds, a later submit raises it, and shutdown returns with no worker left."""
    out = run("""
        pool = WarmForkPool(2, init, ("warm",))
        first = pool.submit(who, 0).result(timeout=30)
        t = time.monotonic()
        futs = [pool.submit(die)]
        for i in range(1, 6):         # the worker may die before these are all queued
            try:
                futs.append(pool.submit(who, i))
            except BrokenProcessPool:
                break
        done, not_done = wait(futs, timeout=20)
        kinds = sorted({type(f.exception()).__name__ for f in done if f.exception()})
        try:
            pool.submit(who, 9)
            later = None
        except BrokenProcessPool:
            later = "BrokenProcessPool"
        pool.shutdown(wait=True)
        time.sleep(0.3)
        print(json.dumps({"not_done": len(not_done), "kinds": kinds, "later": later,
                          "s": time.monotonic() - t, "first_alive": alive(pool._pid)}))
    """)
    assert out["not_done"] == 0
    assert "BrokenProcessPool" in out["kinds"]
    assert out["later"] == "BrokenProcessPool"
    assert out["s"] < 20 and not out["first_alive"]


def test_queued_jobs_can_be_cancelled_and_shutdown_does_not_wait_for_a_slow_start():
    """Jobs queued while the first worker is still in its initializer can be cancelled;
    shutdown then ends the starting workers at once (they hold no job) rather than waiting
    for the initializer, and nothing is left running; submit after shutdown raises."""
    out = run("""
        t = time.monotonic()
        pool = WarmForkPool(2, init, ("slow", 30.0))
        futs = [pool.submit(who, i) for i in range(3)]
        cancelled = [f.cancel() for f in futs]
        pool.shutdown(wait=True, cancel_futures=True)
        s = time.monotonic() - t
        try:
            pool.submit(who, 1)
            after = None
        except RuntimeError as e:
            after = str(e)
        time.sleep(0.3)
        print(json.dumps({"cancelled": cancelled, "s": s, "after": after,
                          "first_alive": alive(pool._pid)}))
    """)
    assert out["cancelled"] == [True, True, True]
    assert out["s"] < 10
    assert "after shutdown" in out["after"]
    assert not out["first_alive"]


def test_shutdown_waits_for_running_jobs():
    out = run("""
        pool = WarmForkPool(2, init, ("warm",))
        futs = [pool.submit(who, i) for i in range(4)]
        pool.shutdown(wait=True)
        print(json.dumps({"done": [f.done() and f.exception() is None for f in futs]}))
    """)
    assert out["done"] == [True] * 4
