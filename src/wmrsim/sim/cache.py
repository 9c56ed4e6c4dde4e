"""The on-disk caches, opt-in: JAX's compilation cache and wmrsim's traced programs.

Compiling a simulation costs seconds per process: about 1 s to trace diffrax's solve into a
program and as much again for XLA to compile it. Both results can be kept on disk and reused
by the next process with the same model structure:

* JAX's **persistent compilation cache** keeps the compiled executables;
* wmrsim keeps the **traced programs** (StableHLO, through :mod:`jax.export`) of single-robot
  solves, keyed by the model structure, solver, argument shapes and dtypes, the versions of
  jax, jaxlib, diffrax, equinox and wmrsim, and a hash of wmrsim's sources and of the model's
  own source file (an edited checkout or model never reuses a stale program).

Measured here (``wmrsim run scenarios/guide1/p2_omni5_line.toml --no-animation``, second and
later runs): 1.6 s with both caches, 2.7 s with the compilation cache alone.

Neither is on by default in the library: JAX's cache is a process-wide setting that would also
apply to the user's own JAX code, so wmrsim only turns it on when asked —
:func:`enable_cache` (from Python), or the ``wmrsim`` command (which does it unless
``WMRSIM_CACHE_DIR=off``). Without it, :func:`~wmrsim.sim.simulate` compiles once per process
and model structure and keeps the program in memory (JAX's own ``jit`` cache).

A saved program is only loaded when equinox's runtime checks are off the host
(``EQX_ON_ERROR=nan``, which the command line sets): a program with host callbacks cannot be
saved, and then this layer falls back to a plain ``jax.jit`` call.
"""

from __future__ import annotations

import hashlib
import inspect
import os
from collections import OrderedDict
from functools import lru_cache
from pathlib import Path

import numpy as np

from .._files import atomic_write_bytes
from ..errors import InputError

__all__ = ["enable_cache", "cache_folder", "default_cache_folder", "run_saved"]

_FOLDER: Path | None = None
#: Loaded programs by key (at most this many stay in memory).
_MAX_LOADED = 32
_LOADED: OrderedDict[str, object] = OrderedDict()


def default_cache_folder() -> Path:
    """``$XDG_CACHE_HOME/wmrsim/jax`` (default ``~/.cache/wmrsim/jax``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "wmrsim" / "jax"


def enable_cache(folder: str | Path | None = None) -> Path:
    """Turn on both on-disk caches in ``folder`` (default :func:`default_cache_folder`).

    **Process-wide**: sets JAX's ``jax_compilation_cache_dir`` with no minimum compile time or
    entry size, so every program compiled afterwards in this process — the user's own
    included — is cached there. Call it before the first simulation (JAX reads the setting
    when it first compiles). Returns the folder; :class:`~wmrsim.errors.InputError` when it
    cannot be created.
    """
    import jax

    global _FOLDER
    d = Path(folder).expanduser() if folder is not None else default_cache_folder()
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create the cache folder {str(d)!r}: "
                         f"{e.strerror or e}", "cache folder") from None
    jax.config.update("jax_compilation_cache_dir", str(d))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    _FOLDER = d
    return d


def cache_folder() -> Path | None:
    """The folder given to :func:`enable_cache`, or None when the caches are off."""
    return _FOLDER


def run_saved(fn, name: str, key_parts: tuple, args: tuple, out_keys: tuple[str, ...],
              model_class: type, traced=None) -> dict:
    """``fn(*args)`` (a jitted function returning a dict), through a saved traced program.

    With the caches off, or when ``model_class``'s source cannot be read (a model defined in
    an interactive session), this is ``fn(*args)``. Otherwise the program traced for these
    argument shapes is loaded from ``<folder>/exported/<name>-<key>.bin`` — or traced, saved
    and then used — and called with the flattened ``args``. ``key_parts``: what besides the
    argument shapes decides the program (model structure, solver, step budget). ``traced``:
    the same function to trace into the saved program (default ``fn``) — a ``jit`` without
    ``compiler_options``, which JAX allows only on the outermost ``jit``; the saved program
    is compiled with :data:`~wmrsim.sim.solvers.COMPILER_OPTIONS`.
    """
    import jax

    folder = _FOLDER
    code = _code_fingerprint(model_class) if folder is not None else None
    if code is None:
        return fn(*args)
    leaves, tdef = jax.tree_util.tree_flatten(args)
    shapes = [(tuple(np.shape(v)), str(getattr(v, "dtype", np.asarray(v).dtype)))
              for v in leaves]
    key_src = repr((model_class.__qualname__, key_parts, str(tdef), shapes, _versions(), code,
                    jax.default_backend(), os.environ.get("EQX_ON_ERROR", "")))
    key = hashlib.sha256(key_src.encode()).hexdigest()[:32]
    if key in _LOADED:
        _LOADED.move_to_end(key)
    else:
        _LOADED[key] = _load_or_export(traced or fn, folder / "exported" / f"{name}-{key}.bin",
                                       tdef, leaves, out_keys)
        while len(_LOADED) > _MAX_LOADED:
            _LOADED.popitem(last=False)
    call = _LOADED[key]
    if call is None:
        return fn(*args)
    return dict(zip(out_keys, call(*leaves)))


def _load_or_export(fn, path: Path, tdef, leaves, out_keys):
    """The jitted call of the saved program at ``path`` (exported first if missing or
    unreadable); None when this program cannot be exported (then plain ``jit`` is used)."""
    import jax
    from jax import export

    exp = None
    if path.exists():
        try:
            exp = export.deserialize(bytearray(path.read_bytes()))
        except (OSError, ValueError, TypeError, RuntimeError):  # stale or corrupt: rebuilt
            exp = None
    if exp is None:
        def flat(*lv):
            out = fn(*jax.tree_util.tree_unflatten(tdef, lv))
            return tuple(out[k] for k in out_keys)

        try:
            exp = export.export(jax.jit(flat))(*leaves)
        except (ValueError, TypeError, NotImplementedError):  # e.g. a host callback inside
            return None
        try:
            atomic_write_bytes(path, bytes(exp.serialize()))
        except OSError:
            pass                  # an unwritable folder only costs the tracing next time
    # jit once around the imported program: calling ``exp.call`` directly re-dispatches
    # (milliseconds) on every call.
    from .solvers import COMPILER_OPTIONS

    return jax.jit(exp.call, compiler_options=COMPILER_OPTIONS)


_ROOT = Path(__file__).resolve().parents[1]


@lru_cache(maxsize=1)
def _package_fingerprint() -> str:
    """Hash of wmrsim's own source files: an edited checkout never reuses a stale program."""
    h = hashlib.sha256()
    for f in sorted(_ROOT.rglob("*.py")):
        h.update(str(f.relative_to(_ROOT)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


@lru_cache(maxsize=64)
def _code_fingerprint(cls: type) -> str | None:
    """Hash of the code a traced program of model class ``cls`` depends on, or None.

    The package's files plus the source files of every class in ``cls``'s MRO defined outside
    the package (a user's or a test's model). None when such a class has no readable source
    file (defined in an interactive session): its programs are not saved.
    """
    h = hashlib.sha256(_package_fingerprint().encode())
    for c in cls.__mro__:
        if c is object or c.__module__ in ("abc", "builtins"):
            continue
        try:
            f = Path(inspect.getsourcefile(c) or "").resolve()
            if _ROOT in f.parents:
                continue
            h.update(f.read_bytes())
        except (TypeError, OSError):
            return None
    return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def _versions() -> tuple:
    from importlib.metadata import version

    return tuple(version(p) for p in ("jax", "jaxlib", "diffrax", "equinox", "wmrsim"))
