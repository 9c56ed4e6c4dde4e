"""Fuzzing the loaders with mutated bundled files (hypothesis, derandomized): every mutant is
either refused with an InputError that names the file and the mutated key, or accepted — and
then (a small sample, marked slow) runs with ``wmrsim run`` to exit 0 or 1 without a
traceback. The mutations are those of ``bench/fuzz.py`` (which runs thousands of them)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wmrsim.cli import validate_file
from wmrsim.errors import InputError, LayoutError

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("wmrsim_bench_fuzz", ROOT / "bench" / "fuzz.py")
fuzz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fuzz)

BASES = [(p, tomllib.loads(p.read_text(encoding="utf-8"))) for p in fuzz.bundled()]


def _refused(p: Path) -> bool:
    try:
        validate_file(p)
    except InputError:
        return True
    return False


#: Bundled files refused as they are (Guide 1's inconsistent tricycle table, diagnosed).
REFUSED = {p for p, _ in BASES if _refused(p)}


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """A copy of scenarios/ to write the mutants into, and the special files."""
    import shutil

    d = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(fuzz.SCENARIOS, d / "scenarios")
    return d, fuzz.specials(d / "special")


@st.composite
def mutants(draw):
    """(base file, mutated table, mutated key path, description)."""
    src, data = draw(st.sampled_from(BASES))
    path = draw(st.sampled_from(fuzz.locations(data)))
    kind = draw(st.sampled_from(sorted(set(fuzz.KINDS))))
    value = {"replace": st.sampled_from(fuzz.VALUES),
             "scale": st.sampled_from((-1, -1e6, 1e6, 1e-6, 1e300, 0)),
             "special": st.sampled_from(fuzz.SPECIAL_NAMES),
             "add_key": st.sampled_from(("unknwn_key", "inptus", "x" * 300))}.get(
        kind, st.none())
    return src, data, path, kind, draw(value)


def _write(work, src, mdata, n=[0]):  # noqa: B006 - a counter for unique names
    tree, _ = work
    n[0] += 1
    rel = src.relative_to(fuzz.SCENARIOS)
    f = tree / "scenarios" / rel.parent / f"h{n[0]:05d}_{rel.stem}.toml"
    f.write_text(fuzz.to_toml(mdata), encoding="utf-8")
    return f


def _names_the_key(e: InputError, f: Path, path: tuple, kind: str, src: Path) -> bool:
    """The message names a key of the mutated path — or, where the error is about something
    else by design, some key: a deleted key is reported where it is missed (a missing input,
    a missing table), a layout error is about the whole wheel table, and a file that is refused
    as bundled keeps being refused for its own reason."""
    msg = str(e)[len(str(f)) + 2:]
    if src in REFUSED or isinstance(e, LayoutError):
        return True
    if kind == "delete":
        return bool(e.where) and e.where != str(f)
    return any(str(k) in msg for k in path if not isinstance(k, int))


@settings(max_examples=1000, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(m=mutants())
def test_a_mutant_is_refused_naming_file_and_key_or_accepted(work, m):
    src, data, path, kind, value = m
    mdata, change = fuzz.mutate(data, path, kind, value, work[1])
    f = _write(work, src, mdata)
    try:
        validate_file(f)
    except InputError as e:
        msg = str(e)
        assert msg.startswith(f"{f}: "), (change, msg)
        assert len(msg) < fuzz.MAX_MESSAGE, change
        assert _names_the_key(e, f, path, kind, src), (change, msg)


RUN_SAMPLE = [
    # accepted mutants run end to end: (base, key path, replacement)
    ("examples/unicycle_slalom.toml", ("simulation", "t_end"), 1e-9),
    ("examples/unicycle_slalom.toml", ("output", ), {"fps": 0.1, "max_frames": 2000}),
    ("guide1/p3_line.toml", ("simulation", "rtol"), 0.999),
    ("guide1/p2_omni5_line.toml", ("path", "ts"), 1e-6),
]


@pytest.mark.slow
@pytest.mark.parametrize(("base", "path", "value"), RUN_SAMPLE)
def test_an_accepted_mutant_runs_to_exit_0_or_1(work, tmp_path, base, path, value):
    src = fuzz.SCENARIOS / base
    data = tomllib.loads(src.read_text())
    if path[-1] not in fuzz._get(data, path[:-1]):
        fuzz._get(data, path[:-1])[path[-1]] = {}
    mdata, _ = fuzz.mutate(data, path, "replace", value)
    f = _write(work, src, mdata)
    validate_file(f)  # accepted
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), WMRSIM_CACHE_DIR="off")
    p = subprocess.run([sys.executable, "-m", "wmrsim.cli", "run", str(f), "--out",
                        str(tmp_path), "-q"], capture_output=True, text=True, timeout=300,
                       env=env)
    assert p.returncode in (0, 1), p.stderr[-2000:]
    assert "Traceback" not in p.stderr
