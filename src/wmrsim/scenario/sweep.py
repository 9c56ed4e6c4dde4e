"""Sweeps: a scenario's ``[sweep]`` table → many robots → statistics, figures, ``.npz``.

A ``[sweep]`` table in a scenario file draws per-robot values for parameters, initial states
and inputs, and adds input noise::

    [sweep]
    samples = 1000          # robots (the command line's --samples overrides)
    seed = 0
    chunk = 4096            # robots per chunk (memory bound), a multiple of block × sort_blocks
    block = 256             # robots per stacked solve
    sort_blocks = 4         # robots are grouped by difficulty within 4 blocks (1: by index)
    method = "auto"         # "stacked" | "vmap": how blocks are integrated (simulate_batch)
    quantities = ["vx"]     # derived/state columns summarised at the final time
    keep = 500              # robots whose decimated trajectories go to trajectories.npz
    decimate = 5            # keep every 5th output sample
    [sweep.params]
    m = { dist = "normal", std = 5 }                # mean: the scenario's value
    friction = { Fc = { dist = "uniform", low = 0.2, high = 0.3 } }
    L = { dist = "uniform", low = 0.5, high = 0.8 }  # an array: every element, independently
    "Lh[1]" = { dist = "normal", std = 0.02 }        # one element (or Lh = [{}, {...}])
    [sweep.initial]
    theta = { dist = "truncnormal", mean = 0, std = 0.1, low = -0.2, high = 0.2 }
    [sweep.inputs]
    tau_right = { dist = "choice", values = [5, 10, 15] }
    v = { noise = { std = 0.1, per = "sample", dt = 0.1 } }

Distributions: ``normal`` (mean, std ≥ 0), ``uniform`` (low < high), ``truncnormal`` (mean,
std > 0, low < high, with non-negligible mass), ``choice`` (values, picked at random), ``grid``
(values, robot i takes ``values[i % len]``). ``mean`` defaults to the scenario's value. Input
noise is additive Gaussian, ``per = "robot"`` (one offset per robot) or ``per = "sample"`` (a
new draw every ``dt`` seconds, held: a sampled motion model; the base input must be a constant
or a ``"previous"`` table).

Array parameters (1-D, e.g. the trailers' ``L``): one table for every element (each drawn
independently), a list of one table per element (``{}`` keeps one fixed), or a quoted
``"L[i]"`` key; each element is its own variable ``L[i]`` (:func:`_param_entries`). The drawn
values of every robot: :func:`sample_names`, :func:`sample_values`.

Reproducibility: robot i's numbers come from ``fold_in(fold_in(PRNGKey(seed), i), id)`` with
``id`` a stable hash (CRC-32) of the variable's key (``params.m``, ``params.L[1]``,
``initial.theta``, ``inputs.v``, ``inputs.v.noise``), so they do not depend on the chunking,
the number of robots, the other variables or how an array element was given. Statistics
are accumulated per block in robot order, so the same seed gives the same numbers, bit for
bit, for any chunk size: chunks are whole groups of ``block × sort_blocks`` robots (rounded
so), and a robot's result depends only on its group (see :func:`wmrsim.simulate_batch`).
Running a sweep: :mod:`wmrsim.scenario.sweep_run`.
"""

from __future__ import annotations

import math
import re
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .._float64 import with_float64
from ..errors import InputError, shown, suggest

__all__ = ["Dist", "Noise", "SweepSpec", "load_sweep", "parse_sweep", "sample_batch", "DISTS",
           "sample_names", "sample_values",
           "check_limits", "with_overrides", "MAX_SAMPLES", "MAX_SEED", "MAX_CHUNK_VALUES",
           "MAX_NOISE_SAMPLES", "MAX_DRAW",
           "PERCENTILES", "DIST_KEYS", "NOISE_KEYS"]

DISTS = ("normal", "uniform", "truncnormal", "choice", "grid")
_SWEEP_KEYS = {"samples", "seed", "chunk", "block", "sort_blocks", "method", "quantities", "keep",
               "decimate", "params", "initial", "inputs", "percentiles"}
PERCENTILES = (5.0, 25.0, 50.0, 75.0, 95.0)
#: The keys of each distribution's table (besides ``dist``).
DIST_KEYS = {"normal": {"mean", "std"}, "uniform": {"low", "high"},
             "truncnormal": {"mean", "std", "low", "high"}, "choice": {"values"},
             "grid": {"values"}}
#: The keys of an input's ``noise`` table.
NOISE_KEYS = ("std", "per", "dt")


@dataclass(frozen=True)
class Dist:
    """A per-robot distribution: ``kind`` in :data:`DISTS` and its numbers."""

    kind: str
    mean: float = 0.0
    std: float = 0.0
    low: float = -math.inf
    high: float = math.inf
    values: tuple[float, ...] = ()


@dataclass(frozen=True)
class Noise:
    """Additive Gaussian input noise: ``std`` [input unit], ``per`` robot | sample, ``dt`` [s]."""

    std: float
    per: str = "robot"
    dt: float = 0.0


@dataclass(frozen=True)
class SweepSpec:
    """A parsed ``[sweep]`` table (see module docstring)."""

    samples: int = 100
    seed: int = 0
    chunk: int = 4096
    block: int = 256
    sort_blocks: int = 4
    method: str = "auto"
    quantities: tuple[str, ...] = ()
    keep: int = 500
    decimate: int = 1
    params: tuple = ()       # ((path tuple, Dist), ...)
    initial: tuple = ()      # ((state name, Dist), ...)
    inputs: tuple = ()       # ((input name, Dist | None, Noise | None), ...)
    percentiles: tuple[float, ...] = PERCENTILES


#: Most robots of a sweep (``samples``, or ``--samples``).
MAX_SAMPLES = 1_000_000
#: Largest ``seed`` (seeds are 32-bit: 0 … 2³² − 1).
MAX_SEED = 2**32 - 1
#: Most numbers held at once for one chunk (chunk robots × output samples × columns), and for
#: the kept trajectories (keep × samples / decimate × columns): 10⁸ float64, 800 MB.
MAX_CHUNK_VALUES = 100_000_000
#: Most draws of a ``per = "sample"`` noise per robot (span / dt).
MAX_NOISE_SAMPLES = 10_000
#: Largest magnitude of a distribution's numbers (mean, std, low, high, values) and of a
#: noise's std: the engine stops a robot whose state passes 10¹², and the statistics of
#: draws past that (a uniform's width, a variance) would overflow.
MAX_DRAW = 1e12


def check_limits(scn, spec: SweepSpec, where: str = "sweep") -> None:
    """:class:`InputError` when a sweep would need more than the limits above (before any
    robot is drawn): the number of robots, the seed, the numbers of a chunk or of the kept
    trajectories. ``where``: ``"sweep"`` (the file's keys are named) or a command-line
    option."""
    def key(k):
        return f"{where}.{k}" if where == "sweep" else where

    if not 1 <= spec.samples <= MAX_SAMPLES:
        raise InputError(f"samples = {spec.samples}; expected 1 to {MAX_SAMPLES} robots",
                         key("samples"))
    if not 0 <= spec.seed <= MAX_SEED:
        raise InputError(f"seed = {spec.seed}; expected an integer from 0 to {MAX_SEED}",
                         key("seed"))
    t0, t1 = scn.t_span
    step = scn.dt_out or scn.dt or (t1 - t0) / 200
    n_out = (t1 - t0) / step + 2
    m = scn.model
    cols = len(m.state_names) + len(m.input_names) + len(m.derived_names)
    group = min(spec.block, spec.samples) * max(spec.sort_blocks, 1)
    chunk = min(spec.samples, max(group, spec.chunk))
    if chunk * n_out * cols > MAX_CHUNK_VALUES:
        raise InputError(f"a chunk of {chunk} robots × {n_out:.0f} samples × {cols} columns "
                         f"exceeds {MAX_CHUNK_VALUES} numbers ({MAX_CHUNK_VALUES * 8 // 10**6}"
                         " MB); give a smaller chunk and block, or a larger dt_out",
                         key("chunk"))
    keep = min(spec.keep, spec.samples)
    if keep * (n_out / spec.decimate + 1) * cols > MAX_CHUNK_VALUES:
        raise InputError(f"keeping {keep} trajectories of {n_out / spec.decimate:.0f} samples "
                         f"× {cols} columns exceeds {MAX_CHUNK_VALUES} numbers; keep fewer or "
                         "decimate more", key("keep"))


def with_overrides(scn, spec: SweepSpec, samples=None, seed=None, chunk=None) -> SweepSpec:
    """``spec`` with the command line's ``--samples``, ``--seed``, ``--chunk`` (None: the
    file's), checked against the limits (:func:`check_limits`; errors name the option)."""
    import dataclasses

    changes = {}
    for k, v in (("samples", samples), ("seed", seed), ("chunk", chunk)):
        if v is None:
            continue
        _int(v, f"--{k}", 0 if k == "seed" else 1)
        changes[k] = v
    out = dataclasses.replace(spec, **changes)
    for k in changes:
        check_limits(scn, out, f"--{k}")
    return out


def _num(v, where):
    from ..expr import parse_quantity

    return parse_quantity(v, where).value


def _int(v, where, lo=1, hi=None):
    if isinstance(v, bool) or not isinstance(v, int) or v < lo or (hi is not None and v > hi):
        raise InputError(f"{shown(v)}; expected an integer ≥ {lo}"
                         + (f" and ≤ {hi}" if hi is not None else ""), where)
    return v


def _draw_num(v, where) -> float:
    """A distribution's number, ``|v| ≤`` :data:`MAX_DRAW`."""
    x = _num(v, where)
    if abs(x) > MAX_DRAW:
        raise InputError(f"{shown(v)}; expected a magnitude of at most {MAX_DRAW:g}", where)
    return x


def _dist(d, where, base: float | None) -> Dist:
    if not isinstance(d, Mapping):
        raise InputError(f"expected a table {{ dist = ... }}, got {shown(d)}", where)
    kind = d.get("dist")
    if not isinstance(kind, str) or kind not in DISTS:
        raise InputError(f"dist = {shown(kind)}{suggest(str(kind), DISTS)}; expected one of "
                         f"{', '.join(DISTS)}", f"{where}.dist")
    allowed = DIST_KEYS[kind] | {"dist"}
    for k in d:
        if k not in allowed:
            raise InputError(f"unknown key {shown(k)} for dist = {shown(kind)}; allowed: "
                             f"{', '.join(sorted(allowed))}", f"{where}.{k}")
    if kind in ("choice", "grid"):
        vals = d.get("values")
        if not isinstance(vals, list) or not vals:
            raise InputError("expected a non-empty list of values", f"{where}.values")
        return Dist(kind, values=tuple(_draw_num(v, f"{where}.values[{i}]")
                                       for i, v in enumerate(vals)))
    out = {}
    for k in allowed - {"dist"}:
        if k in d:
            out[k] = _draw_num(d[k], f"{where}.{k}")
        elif k == "mean":
            if base is None:
                raise InputError("missing key 'mean' (this value has no scenario default)",
                                 f"{where}.mean")
            out[k] = float(base)
            if not abs(out[k]) <= MAX_DRAW:
                raise InputError(f"mean = the scenario's value {out[k]:g}; a distribution's "
                                 f"numbers must be at most {MAX_DRAW:g} in magnitude",
                                 f"{where}.mean")
        else:
            raise InputError(f"missing key {shown(k)}", f"{where}.{k}")
    if "std" in out and not (out["std"] >= 0 and math.isfinite(out["std"])):
        raise InputError(f"std = {shown(out['std'])}; expected a finite number ≥ 0", f"{where}.std")
    if "low" in out and not out["low"] < out["high"]:
        raise InputError(f"low = {out['low']:g} ≥ high = {out['high']:g}; expected low < high",
                         f"{where}.low")
    if kind == "truncnormal":
        if out["std"] <= 0:
            raise InputError("std = 0; a truncated normal needs std > 0", f"{where}.std")
        a, b = ((out[k] - out["mean"]) / out["std"] for k in ("low", "high"))
        mass = 0.5 * (math.erf(b / math.sqrt(2)) - math.erf(a / math.sqrt(2)))
        if not mass > 1e-9:
            raise InputError(f"the interval [{out['low']:g}, {out['high']:g}] holds a "
                             f"probability of {mass:.3g} of N({out['mean']:g}, "
                             f"{out['std']:g}²): an impossible truncation", where)
    return Dist(kind, **out)


def _param_leaves(params) -> dict[tuple, float]:
    """Parameter paths (tuple of names) → current value (scalars only)."""
    import jax

    flat, _ = jax.tree_util.tree_flatten_with_path(params)
    out = {}
    for path, v in flat:
        names = tuple(str(getattr(k, "name", getattr(k, "key", k))) for k in path)
        out[names] = v
    return out


def _walk(d, prefix, where):
    """Yield (path, spec mapping) for the distribution tables of a nested [sweep.params]."""
    if not isinstance(d, Mapping):
        raise InputError(f"expected a table, got {shown(d)}", where)
    for k, v in d.items():
        w = f"{where}.{k}"
        # a quoted dotted key ("plant.L", "controller.kx") is the path it spells
        parts = tuple(str(k).split(".")) if isinstance(k, str) and "." in k else (k,)
        if isinstance(v, Mapping) and "dist" not in v and "noise" not in v:
            yield from _walk(v, prefix + parts, w)
        else:
            yield prefix + parts, v, w


_ELEMENT = re.compile(r"^(.+)\[(\d+)\]$")


def _split_index(path: tuple) -> tuple[tuple, int | None]:
    """``("L[1]",)`` → ``(("L",), 1)``; a path without an index → ``(path, None)``."""
    m = _ELEMENT.match(str(path[-1]))
    if m is None:
        return path, None
    return path[:-1] + (m.group(1),), int(m.group(2))


def _param_entries(path: tuple, spec, where: str, value) -> list[tuple[tuple, Dist]]:
    """The ``(path, Dist)`` entries of one ``[sweep.params]`` key. A scalar parameter takes one
    distribution table; a 1-D array parameter of length n takes one of

    * ``L = { dist = ... }`` — every element drawn independently from it (``mean`` defaults
      to each element's own value);
    * ``L = [{ dist = ... }, {}, ...]`` — a table per element, n of them; ``{}`` keeps that
      element at the scenario's value;
    * ``"L[1]" = { dist = ... }`` — one element (0-based index < n).

    Element entries have the path ``(..., "L[i]")``: their samples are named ``params.L[i]``
    and their random numbers keyed by that name."""
    name = ".".join(path)
    arr = np.asarray(value, dtype=float)
    index = None
    if isinstance(spec, tuple):                 # from a quoted "L[i]" key
        index, spec = spec
    if arr.ndim == 0:
        if index is not None:
            raise InputError(f"{name} is a scalar parameter; it has no elements to index",
                             where)
        if isinstance(spec, list):
            raise InputError(f"{name} is a scalar parameter: expected one {{ dist = ... }} "
                             f"table, got a list of {len(spec)}", where)
        return [(path, _dist(spec, where, float(arr)))]
    if arr.ndim > 1:
        raise InputError(f"{name} has shape {arr.shape}; only scalar and 1-D array "
                         "parameters can be swept", where)
    n = arr.size

    def elem(i):
        return path[:-1] + (f"{path[-1]}[{i}]",)

    if index is not None:
        if index >= n:
            raise InputError(f"index {index} is out of range: {name} has {n} element"
                             f"{'s' if n != 1 else ''} (indices 0 … {n - 1})", where)
        return [(elem(index), _dist(spec, where, float(arr[index])))]
    if isinstance(spec, list):
        if len(spec) != n:
            at = f"{where}[{n}]" if len(spec) > n else where
            raise InputError(f"{len(spec)} tables for {name}, which has {n} elements; give "
                             f"one per element ({{}} keeps an element fixed)", at)
        out = []
        for i, d in enumerate(spec):
            if isinstance(d, Mapping) and not d:
                continue
            out.append((elem(i), _dist(d, f"{where}[{i}]", float(arr[i]))))
        return out
    return [(elem(i), _dist(spec, where, float(arr[i]))) for i in range(n)]


def parse_sweep(data, scn, where: str = "sweep") -> SweepSpec:
    """Validate a ``[sweep]`` table against a loaded :class:`~wmrsim.scenario.Scenario`.

    Errors are :class:`~wmrsim.errors.InputError` naming ``sweep.<key>`` (unknown parameter,
    negative std, impossible truncation, ...).
    """
    if not isinstance(data, Mapping):
        raise InputError("expected a table", where)
    for k in data:
        if k not in _SWEEP_KEYS:
            raise InputError(f"unknown key {shown(k)}{suggest(k, _SWEEP_KEYS)}; allowed: "
                             f"{', '.join(sorted(_SWEEP_KEYS))}", f"{where}.{k}")
    model = scn.model
    kw: dict = {}
    for k in ("samples", "chunk", "block", "sort_blocks", "keep", "decimate"):
        if k in data:
            kw[k] = _int(data[k], f"{where}.{k}", 0 if k in ("keep", "sort_blocks") else 1,
                         MAX_SAMPLES)
    if "seed" in data:
        kw["seed"] = _int(data["seed"], f"{where}.seed", 0, MAX_SEED)
    if "method" in data:
        from ..sim.batch import METHODS

        if not isinstance(data["method"], str) or data["method"] not in METHODS:
            raise InputError(f"method = {shown(data['method'])}; expected one of "
                             f"{', '.join(METHODS)}", f"{where}.method")
        kw["method"] = data["method"]
    cols = tuple(model.state_names) + tuple(model.input_names) + tuple(model.derived_names)
    q = data.get("quantities", [])
    if not isinstance(q, list):
        raise InputError(f"{shown(q)}; expected a list of column names", f"{where}.quantities")
    for c in q:
        if not isinstance(c, str) or c not in cols:
            raise InputError(f"unknown column {shown(c)}{suggest(str(c), cols)}; columns: "
                             f"{', '.join(cols)}", f"{where}.quantities")
    kw["quantities"] = tuple(q)
    if "percentiles" in data:
        pc = data["percentiles"]
        if not isinstance(pc, list) or not all(isinstance(v, (int, float)) and 0 <= v <= 100
                                               for v in pc):
            raise InputError(f"{shown(pc)}; expected a list of numbers in [0, 100]",
                             f"{where}.percentiles")
        kw["percentiles"] = tuple(float(v) for v in pc)
    leaves = _param_leaves(scn.params)
    params = []
    from ..registry.readers import renamed

    ptable = data.get("params", {})
    if isinstance(ptable, Mapping):
        ptable = renamed(model.plant.name, ptable, f"{where}.params")
    seen: set[str] = set()
    for path, spec, w in _walk(ptable, (), f"{where}.params"):
        base_path, index = _split_index(path)
        if base_path in leaves and index is not None:
            spec = (index, spec)
            path = base_path
        if path not in leaves:
            known = [".".join(p) for p in leaves]
            hint = suggest('.'.join(path), known)
            loop = model.is_closed_loop
            if loop and not hint:      # a closed loop's plant parameter without its prefix
                near = [k for k in known if k.split(".", 1)[-1] == ".".join(path)]
                hint = f" (did you mean {near[0]!r}?)" if near else ""
            what = ("the closed loop's parameters (plant.<name>, controller.<gain>, "
                    "reference.…, u_min, u_max, rate_max)" if loop
                    else f"the {model.name} model's parameters")
            raise InputError(f"unknown parameter {shown('.'.join(path))}{hint}; {what}: "
                             f"{', '.join(known)}", w)
        for entry in _param_entries(path, spec, w, leaves[path]):
            name = ".".join(entry[0])
            if name in seen:
                raise InputError(f"params.{name} is swept twice (as an element and as the whole "
                                 "array?); give each element once", w)
            seen.add(name)
            params.append(entry)
    init = []
    idata = data.get("initial", {})
    for k, spec, w in _walk(idata, (), f"{where}.initial"):
        k = k[0] if len(k) == 1 else ".".join(k)
        if k not in model.state_names:
            raise InputError(f"unknown state {shown(k)}{suggest(k, model.state_names)}; states: "
                             f"{', '.join(model.state_names)}", w)
        init.append((k, _dist(spec, w, float(scn.x0.get(k, 0.0)))))
    inputs = []
    for k, spec, w in _walk(data.get("inputs", {}), (), f"{where}.inputs"):
        k = ".".join(k)
        if k not in model.input_names:
            raise InputError(f"unknown input {shown(k)}{suggest(k, model.input_names)}; inputs: "
                             f"{', '.join(model.input_names)}", w)
        if not isinstance(spec, Mapping):
            raise InputError(f"expected {{ dist = ... }} or {{ noise = ... }}, got "
                             f"{shown(spec)}", w)
        base = scn.inputs[k]
        if not hasattr(base, "ts"):
            raise InputError("only constant or table inputs can be swept", w)
        const = np.size(base.ts) == 1
        dist = noise = None
        rest = {kk: v for kk, v in spec.items() if kk != "noise"}
        if rest:
            if not const:
                raise InputError("a distribution needs a constant input in the scenario", w)
            dist = _dist(rest, w, float(np.asarray(base.values).reshape(-1)[0]))
        if "noise" in spec:
            noise = _noise(spec["noise"], f"{w}.noise", base, scn.t_span)
        inputs.append((k, dist, noise))
    spec = SweepSpec(params=tuple(params), initial=tuple(init), inputs=tuple(inputs), **kw)
    check_limits(scn, spec, where)
    return spec


def _noise(d, where, base, span=(0.0, 1.0)) -> Noise:
    if not isinstance(d, Mapping):
        raise InputError(f"expected {{ std = ..., per = \"robot\" | \"sample\" }}, got {shown(d)}",
                         where)
    for k in d:
        if k not in NOISE_KEYS:
            raise InputError(f"unknown key {shown(k)}; allowed: dt, per, std", f"{where}.{k}")
    if "std" not in d:
        raise InputError("missing key 'std'", f"{where}.std")
    std = _draw_num(d["std"], f"{where}.std")
    if not (std >= 0 and math.isfinite(std)):
        raise InputError(f"std = {shown(std)}; expected a finite number ≥ 0", f"{where}.std")
    per = d.get("per", "robot")
    if per not in ("robot", "sample"):
        raise InputError(f"per = {shown(per)}; expected 'robot' or 'sample'", f"{where}.per")
    dt = 0.0
    if per == "sample":
        if "dt" not in d:
            raise InputError("missing key 'dt' (s): how often a new sample is drawn",
                             f"{where}.dt")
        dt = _num(d["dt"], f"{where}.dt")
        if not dt > 0:
            raise InputError(f"dt = {shown(dt)}; expected > 0 s", f"{where}.dt")
        t0, t1 = span
        if (t1 - t0) / dt > MAX_NOISE_SAMPLES:
            raise InputError(f"dt = {dt:g} s over t = {t0:g}…{t1:g} s is {(t1 - t0) / dt:.4g} "
                             f"draws per robot; at most {MAX_NOISE_SAMPLES}", f"{where}.dt")
        if getattr(base, "interp", None) != "previous":
            raise InputError("sample noise needs a constant or a \"previous\" table input",
                             where)
    return Noise(std, per, dt)


def load_sweep(path: str | Path):
    """Read a scenario file with a ``[sweep]`` table: ``(Scenario, SweepSpec)``.

    The ``sweep`` table is taken out before the strict scenario loader sees the rest, so plain
    ``wmrsim run`` keeps rejecting it. Errors name the file and the key.
    """
    from .files import read_toml
    from .load import scenario_from_dict

    p = Path(path)
    data = read_toml(p)
    sweep = data.pop("sweep", {})
    try:
        scn = scenario_from_dict(data, base=p.parent, default_name=p.stem, source=str(p))
        spec = parse_sweep(sweep, scn)
    except InputError as e:
        if e.where and e.where.startswith(str(p)):
            raise
        raise e.within(str(p)) from None
    return scn, spec


# ------------------------------------------------------------------------------------------
# Sampling


def _var_id(key: str) -> int:
    return zlib.crc32(key.encode()) & 0x7FFFFFFF


def _request(dist: Dist) -> tuple | None:
    """The standard random numbers a distribution is drawn from (:func:`_standard_draws`),
    or None for a ``grid`` (no random numbers)."""
    if dist.kind == "grid":
        return None
    if dist.kind == "choice":
        return ("randint", len(dist.values))
    if dist.kind in ("normal", "uniform"):
        return (dist.kind, ())
    return ("truncated_normal", (dist.low - dist.mean) / dist.std,
            (dist.high - dist.mean) / dist.std)


def _from_standard(dist: Dist, z, idx):
    """A distribution's values from its standard draws ``z`` (:func:`_request`)."""
    if dist.kind == "grid":
        return np.asarray(dist.values)[np.asarray(idx) % len(dist.values)]
    if dist.kind == "choice":
        return np.asarray(dist.values)[z]
    if dist.kind == "normal":
        return np.asarray(dist.mean + dist.std * z)
    if dist.kind == "uniform":
        return np.asarray(dist.low + (dist.high - dist.low) * z)
    return np.clip(np.asarray(dist.mean + dist.std * z), dist.low, dist.high)


def _standard_draws_fn(seed, idx, requests: tuple):
    """Every standard random number of a chunk in one program: for each ``(name, kind,
    *args)`` of ``requests`` the draws of robots ``idx`` (k,) with robot i's key
    ``fold_in(fold_in(PRNGKey(seed), i), crc32(name))`` — ``normal``/``uniform`` of shape
    ``args[0]`` per robot, ``randint`` from 0 to ``args[0]``, ``truncated_normal`` between
    ``args[0]`` and ``args[1]`` standard deviations. Returns a tuple of arrays (k, ...)."""
    import jax

    root = jax.random.PRNGKey(seed)
    base = jax.vmap(lambda i: jax.random.fold_in(root, i))(idx)
    def draw(q, kind, args):
        if kind == "normal":
            return jax.random.normal(q, args[0])
        if kind == "uniform":
            return jax.random.uniform(q, args[0])
        if kind == "randint":
            return jax.random.randint(q, (), 0, args[0])
        return jax.random.truncated_normal(q, args[0], args[1], ())

    out = []
    for name, kind, *args in requests:
        v = _var_id(name)
        keys = jax.vmap(lambda k, v=v: jax.random.fold_in(k, v))(base)
        out.append(jax.vmap(lambda q, kind=kind, args=args: draw(q, kind, args))(keys))
    return tuple(out)


@lru_cache(maxsize=1)
def _standard_draws():
    """:func:`_standard_draws_fn` jitted (``requests`` static): one compile for a sweep's
    draws instead of one small program per random operation."""
    import jax

    return jax.jit(_standard_draws_fn, static_argnums=2)


def sample_names(spec: SweepSpec) -> tuple[str, ...]:
    """The names of the per-robot values a sweep draws, in the column order of
    :func:`sample_values`: ``params.<path>`` (``params.L[1]`` for an array element),
    ``initial.<state>``, ``inputs.<input>`` (a distribution), ``inputs.<input>.noise`` (a
    ``per = "robot"`` offset) and ``inputs.<input>.noise_mean`` (the mean of a robot's
    ``per = "sample"`` draws; the draws themselves are not saved — :func:`sample_batch`
    regenerates them from the seed and the robot's index)."""
    out = [f"params.{'.'.join(p)}" for p, _ in spec.params]
    out += [f"initial.{k}" for k, _ in spec.initial]
    for k, d, noise in spec.inputs:
        if d is not None:
            out.append(f"inputs.{k}")
        if noise is not None and noise.std > 0:
            out.append(f"inputs.{k}.noise" if noise.per == "robot" else f"inputs.{k}.noise_mean")
    return tuple(out)


@with_float64
def sample_batch(scn, spec: SweepSpec, lo: int, hi: int):
    """Robots ``lo … hi−1`` of a sweep: ``(x0 (k, n_x), inputs mapping, params pytree)``
    ready for :func:`~wmrsim.batch.simulate_batch`; deterministic per robot index."""
    return _sample(scn, spec, lo, hi)[:3]


@with_float64
def sample_values(scn, spec: SweepSpec, lo: int, hi: int) -> np.ndarray:
    """The drawn values of robots ``lo … hi−1``: (k, len(sample_names(spec))) in the
    variables' units (the same numbers :func:`sample_batch` puts into the robots)."""
    return _sample(scn, spec, lo, hi)[3]


@with_float64
def _sample(scn, spec: SweepSpec, lo: int, hi: int):
    """``(x0, inputs, params, samples (k, m))`` for robots lo … hi−1 (see
    :func:`sample_batch`, :func:`sample_names`)."""
    import equinox as eqx

    from ..inputs.signals import Table

    idx = np.arange(lo, hi)
    t0, t1 = scn.t_span
    # every random number of the chunk in one jitted program, keyed by the variable's name
    requests = []
    for path, d in spec.params:
        requests.append(("params." + ".".join(path), _request(d)))
    for name, d in spec.initial:
        requests.append((f"initial.{name}", _request(d)))
    for name, d, noise in spec.inputs:
        if d is not None:
            requests.append((f"inputs.{name}", _request(d)))
        if noise is not None and noise.std > 0:
            m = () if noise.per == "robot" else (int(math.ceil((t1 - t0) / noise.dt - 1e-9)),)
            requests.append((f"inputs.{name}.noise", ("normal", m)))
    todo = tuple((name,) + r for name, r in requests if r is not None)
    z_of = dict(zip((r[0] for r in todo),
                    (np.asarray(z) for z in _standard_draws()(spec.seed, idx, todo)))) \
        if todo else {}

    k = hi - lo
    cols: list[np.ndarray] = []
    model = scn.model
    x0 = np.tile(np.array([float(scn.x0.get(s, 0.0)) for s in model.state_names]), (k, 1))
    p = scn.params

    def get(q, path):
        for nm in path:
            q = getattr(q, nm)
        return q

    leaves: dict[tuple, np.ndarray] = {}      # parameter path → per-robot values (k, ...)
    for path, d in spec.params:
        name = "params." + ".".join(path)
        vals = np.asarray(_from_standard(d, z_of.get(name), idx), float)
        cols.append(vals)
        leaf, index = _split_index(path)
        if index is None:
            leaves[leaf] = vals
            continue
        if leaf not in leaves:
            v0 = np.asarray(get(scn.params, leaf), float)
            leaves[leaf] = np.broadcast_to(v0, (k,) + v0.shape).copy()
        leaves[leaf][:, index] = vals
    for leaf, vals in leaves.items():
        p = eqx.tree_at(lambda q, leaf=leaf: get(q, leaf), p, vals)
    for name, d in spec.initial:
        x0[:, model.state_names.index(name)] = _from_standard(d, z_of.get(f"initial.{name}"),
                                                              idx)
        cols.append(np.asarray(x0[:, model.state_names.index(name)], float))
    inputs: dict = dict(scn.inputs)
    for name, d, noise in spec.inputs:
        sig = scn.inputs[name]
        ts = np.atleast_1d(np.asarray(sig.ts, float))
        vals = np.broadcast_to(np.asarray(sig.values, float).reshape(1, -1), (k, ts.size))
        if d is not None:
            drawn = np.asarray(_from_standard(d, z_of.get(f"inputs.{name}"), idx), float)
            cols.append(drawn)
            vals = np.broadcast_to(drawn[:, None], (k, ts.size))
        if noise is not None and noise.std > 0:
            z = z_of[f"inputs.{name}.noise"]
            if noise.per == "robot":
                cols.append(noise.std * z)
                vals = vals + noise.std * z[:, None]
            else:
                m = z.shape[1]                       # the noise samples drawn above
                grid = t0 + noise.dt * np.arange(m)
                allt = np.union1d(grid, ts[ts < t1])
                allt = allt[allt >= min(t0, ts[0])]
                j = np.clip(np.searchsorted(ts, allt, side="right") - 1, 0, ts.size - 1)
                base_v = np.asarray(vals)[:, j]
                cols.append(noise.std * z.mean(axis=1))
                kz = np.clip(np.searchsorted(grid, allt, side="right") - 1, 0, m - 1)
                vals = base_v + noise.std * z[:, kz]
                ts = allt
        inputs[name] = Table(ts, np.ascontiguousarray(vals, float), sig.interp) \
            if ts.size > 1 else np.ascontiguousarray(np.asarray(vals)[:, 0])
    samples = np.stack(cols, axis=1) if cols else np.zeros((k, 0))
    return x0, inputs, p, samples
