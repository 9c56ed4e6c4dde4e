"""The on-disk caches, opt-in: compiled single-robot programs, traced programs and JAX's
compilation cache.

Compiling a simulation costs a second or more per process: tracing the solve into a program,
then XLA's compile. Both results can be kept on disk and reused by the next process with the
same model structure:

* wmrsim keeps the **compiled executables** of single-robot solves
  (``<folder>/executables/``, through :mod:`jax.experimental.serialize_executable`): a later
  process loads one and calls it — no tracing, no lowering, no compile;
* for programs that cannot be kept so (ones with custom calls, e.g. a LAPACK routine), it
  keeps the **traced programs** (StableHLO, through :mod:`jax.export`, ``<folder>/exported/``),
  which a later process lowers and compiles (a hit in JAX's cache);
* JAX's **persistent compilation cache** keeps the executables of every other program.

Both of wmrsim's kinds are keyed by the model structure, solver, argument shapes and dtypes,
the versions of jax, jaxlib, diffrax, equinox and wmrsim, and a hash of wmrsim's sources and of
the model's own source file (an edited checkout or model never reuses a stale program); an
executable also by the machine it was compiled for (:func:`host_key`: XLA's platform and
version, the device kind and count, the device it runs on, ``XLA_FLAGS``, the compiler
options and the CPU's model and instruction-set flags), so that a cache folder shared between
machines never runs code built for another CPU. A file that cannot be loaded, or that loads
but fails when run, is compiled anew and replaced — never a failed run. Like
JAX's own cache, a cache folder is trusted: loading an executable runs code, so it must not be
writable by anyone else.

Measured here (``wmrsim run scenarios/guide1/p2_omni5_line.toml --no-animation``, a warm run):
loading the saved executable takes ≈ 0.1 s where lowering the traced program took ≈ 0.3 s
(docs/performance.md).

None is on by default in the library: JAX's cache is a process-wide setting that would also
apply to the user's own JAX code, so wmrsim only turns it on when asked —
:func:`enable_cache` (from Python), or the ``wmrsim`` command (which does it unless
``WMRSIM_CACHE_DIR=off``). Without it, :func:`~wmrsim.sim.simulate` compiles once per process
and model structure and keeps the program in memory (JAX's own ``jit`` cache).

A program with host callbacks (equinox's runtime checks unless ``EQX_ON_ERROR=nan``, which
the command line sets; ``jax.debug.print``) is never saved: it runs compiled in this process
only. Files of older keys are never removed (docs/simulation.md).
"""

from __future__ import annotations

import hashlib
import inspect
import os
import pickle
from collections import OrderedDict
from functools import lru_cache
from pathlib import Path

import numpy as np

from .._files import atomic_write_bytes
from ..errors import InputError

__all__ = ["enable_cache", "cache_folder", "default_cache_folder", "run_saved", "host_key",
           "prefetch", "remember"]

_FOLDER: Path | None = None
#: Loaded programs by key (at most this many stay in memory).
_MAX_LOADED = 32
_LOADED: OrderedDict[str, object] = OrderedDict()
#: Seconds a simulation waits for :func:`prefetch`'s load of its program before loading it
#: itself (a load takes ≈ 0.1 s; this only bounds a load that would never end).
PREFETCH_WAIT_S = 60.0
#: Executables being loaded ahead by :func:`prefetch`: file name → future of
#: ``(call or None, n_in, n_out)``.
_AHEAD: dict = {}
#: The saved executables of this process's programs by key: ``(file name, n_in, n_out)``.
_FILES: dict[str, tuple[str, int, int]] = {}
#: Those run since the last :func:`remember`, in order.
_RAN: list[tuple[str, int, int]] = []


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
    """``fn(*args)`` (a jitted function returning a dict), through a saved program.

    With the caches off, or when ``model_class``'s source cannot be read (a model defined in
    an interactive session), this is ``fn(*args)``. Otherwise the executable compiled for
    these argument shapes on this machine is loaded from
    ``<folder>/executables/<name>-<key>-<host>.bin`` and called with the flattened ``args``;
    when there is none, the program is traced, compiled (with
    :data:`~wmrsim.sim.solvers.COMPILER_OPTIONS`), saved and called. A program that cannot be
    saved as an executable (custom calls) goes through its traced program
    ``<folder>/exported/<name>-<key>.bin`` instead (module docstring). ``key_parts``: what
    besides the argument shapes decides the program (model structure, solver, step budget).
    ``traced``: the same function to trace into the saved program (default ``fn``) — a
    ``jit`` without ``compiler_options``, which JAX allows only on the outermost ``jit``.
    Returns the dict ``fn`` returns (keys ``out_keys``).
    """
    import jax

    from ._lowering import SINCOS_ENV

    folder = _FOLDER
    code = _code_fingerprint(model_class) if folder is not None else None
    if code is None:
        return fn(*args)
    leaves, tdef = jax.tree_util.tree_flatten(args)
    # a Python number is a weakly typed argument, an array of the same dtype is not: the
    # compiled program is only valid for the kind it was compiled with
    shapes = [(tuple(np.shape(v)), str(getattr(v, "dtype", np.asarray(v).dtype)),
               isinstance(v, (bool, int, float, complex))) for v in leaves]
    key_src = repr((model_class.__qualname__, key_parts, str(tdef), shapes, _versions(), code,
                    jax.default_backend(), os.environ.get("EQX_ON_ERROR", ""),
                    os.environ.get(SINCOS_ENV, "")))
    key = hashlib.sha256(key_src.encode()).hexdigest()[:32]
    if key in _LOADED:
        _LOADED.move_to_end(key)
    else:
        _LOADED[key] = _load_or_build(traced or fn, folder, f"{name}-{key}", tdef, leaves,
                                      out_keys)
        while len(_LOADED) > _MAX_LOADED:
            _LOADED.popitem(last=False)
    call = _LOADED[key]
    if call is None:
        return fn(*args)
    if key in _FILES and _FILES[key] not in _RAN:
        _RAN.append(_FILES[key])
    try:
        out = jax.block_until_ready(call(*leaves))
    except jax.errors.JaxRuntimeError:
        # a saved executable this jaxlib cannot run after all: never again, compiled anew
        _LOADED[key] = None
        for f in (folder / "executables").glob(f"{name}-{key}-*.bin"):
            f.unlink(missing_ok=True)
        return fn(*args)
    return dict(zip(out_keys, out))


def _load_or_build(fn, folder: Path, stem: str, tdef, leaves, out_keys):
    """The call of this program's saved executable, else of its saved traced program, else
    of the program compiled now (and saved for the next process); None when it cannot be
    compiled here as one program (then the caller's plain ``jit`` is used)."""
    import jax

    from .solvers import COMPILER_OPTIONS

    exe_path = folder / "executables" / f"{stem}-{host_key()}.bin"
    call = _load_executable(exe_path, len(leaves), len(out_keys))
    if call is not None:
        _FILES[stem.rsplit("-", 1)[-1]] = (exe_path.name, len(leaves), len(out_keys))
        return call
    exported = folder / "exported" / f"{stem}.bin"
    if exported.exists():             # a program with custom calls, traced by an earlier run
        return _load_or_export(fn, exported, tdef, leaves, out_keys)

    def flat(*lv):
        out = fn(*jax.tree_util.tree_unflatten(tdef, lv))
        return tuple(out[k] for k in out_keys)

    def compile_as(name: str):
        flat.__name__ = flat.__qualname__ = name
        hits = _JaxCacheHits()
        lowered = jax.jit(flat, compiler_options=COMPILER_OPTIONS).trace(*leaves).lower()
        with hits:
            compiled = lowered.compile()
        return lowered, compiled, hits.count > 0

    # Named after the key: the name is part of JAX's own cache key, so JAX's cache holds this
    # program under this key only. An executable that JAX loaded from its cache cannot be
    # serialized again (it lacks its kernels' code: "Function ... not found" when run); that
    # happens when this executable file is gone but JAX's entry is not — then the program is
    # compiled once more under a fresh name, to be saved.
    name = "wmrsim_" + stem.replace("-", "_")
    try:
        lowered, compiled, hit = compile_as(name)
        if "custom_call" in lowered.as_text():
            # a host callback (never saved) or e.g. LAPACK (whose handlers a fresh process
            # registers only for an exported program): keep the traced program if possible
            _load_or_export(fn, exported, tdef, leaves, out_keys)
            return compiled
        if hit:
            import secrets

            lowered, compiled, hit = compile_as(f"{name}_{secrets.token_hex(4)}")
    except (ValueError, TypeError, NotImplementedError):
        return None
    if not hit and _save_executable(compiled, exe_path):
        _FILES[stem.rsplit("-", 1)[-1]] = (exe_path.name, len(leaves), len(out_keys))
    return compiled


class _JaxCacheHits:
    """Counts the hits in JAX's persistent compilation cache inside a ``with`` block
    (:mod:`jax.monitoring`'s ``/jax/compilation_cache/cache_hits`` event)."""

    def __init__(self):
        self.count = 0

    def _listen(self, event: str, **kwargs) -> None:
        if event == "/jax/compilation_cache/cache_hits":
            self.count += 1

    def __enter__(self):
        import jax.monitoring

        jax.monitoring.register_event_listener(self._listen)
        return self

    def __exit__(self, *exc) -> None:
        import jax.monitoring

        jax.monitoring.unregister_event_listener(self._listen)


def _save_executable(compiled, path: Path) -> bool:
    """Write ``compiled`` to ``path`` (whole or not at all); False when it cannot be
    serialized or written (it then only costs the compile next time)."""
    from jax.experimental import serialize_executable

    try:
        data, _, _ = serialize_executable.serialize(compiled)
        atomic_write_bytes(path, data)
    except (ValueError, TypeError, NotImplementedError, RuntimeError, OSError,
            pickle.PicklingError):
        return False
    return True


def _load_executable(path: Path, n_in: int, n_out: int):
    """The executable saved at ``path`` (a program of ``n_in`` arrays returning ``n_out``),
    or None when there is none or it cannot be loaded. One that :func:`prefetch` is loading
    is waited for and taken."""
    ahead = _AHEAD.pop(path.name, None)
    if ahead is not None:
        try:
            call, i, o = ahead.result(timeout=PREFETCH_WAIT_S)
        except TimeoutError:  # a load that never ends: never wait for it again
            call, i, o = None, -1, -1
        if call is not None and (i, o) == (n_in, n_out):
            return call
    return _read_executable(path, n_in, n_out)


def _read_executable(path: Path, n_in: int, n_out: int):
    """:func:`_load_executable` without :func:`prefetch`: read and load the file."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    import jax
    from jax.experimental import serialize_executable

    in_tree = jax.tree_util.tree_structure((tuple(range(n_in)), {}))
    out_tree = jax.tree_util.tree_structure(tuple(range(n_out)))
    try:
        # on the one device the program was compiled for (by default all of the backend's:
        # with several host devices, as in a sweep, the program then fails when run)
        return serialize_executable.deserialize_and_load(
            data, in_tree, out_tree, execution_devices=[_device()])
    except Exception:  # noqa: BLE001 - unpickling a stale or corrupt file raises anything
        return None


def _note(folder: Path, source: str) -> Path:
    return folder / "notes" / (hashlib.sha256(source.encode()).hexdigest()[:32] + ".txt")


def remember(source: str) -> None:
    """Note the saved executables that this process has run since the last note (or since
    it started) as those of ``source`` — for the command line, a scenario file's resolved
    path — so that the next process can load them ahead (:func:`prefetch`). One small text
    file per source in ``<folder>/notes/``, written whole, and only when it changes. Nothing
    with the caches off or when no saved executable ran; a note that cannot be written only
    costs that head start."""
    ran, folder = list(_RAN), _FOLDER
    _RAN.clear()
    if folder is None or not ran:
        return
    text = "".join(f"{name} {n_in} {n_out}\n" for name, n_in, n_out in ran)
    p = _note(folder, source)
    try:
        if p.read_text(encoding="utf-8") == text:
            return
    except (OSError, UnicodeDecodeError):
        pass
    try:
        p.parent.mkdir(exist_ok=True)
        atomic_write_bytes(p, text.encode())
    except OSError:
        pass


def prefetch(sources) -> int:
    """Start loading, in a background thread, the saved executables that the last run of
    each of ``sources`` ran (:func:`remember`); returns how many it will load.

    XLA releases the interpreter for much of a load (≈ 0.1 s for the omni robot's program),
    so started right after JAX is imported, the load overlaps with the caller's next imports
    (equinox, the models, the scenario loader); a later :func:`run_saved` of the same
    program takes the loaded one (:func:`_load_executable`) instead of loading it again. A
    note only names files: the program is still chosen by its key, so a stale note (the
    scenario edited since) only costs a load that is not used. Only files of this machine
    (:func:`host_key`) are loaded. Nothing with the caches off or without a note."""
    import threading
    from concurrent.futures import Future

    folder = _FOLDER
    if folder is None:
        return 0
    todo: list[tuple[str, int, int]] = []
    for source in sources:
        try:
            lines = _note(folder, str(source)).read_text(encoding="utf-8").splitlines()
        except (OSError, UnicodeDecodeError):
            continue
        for line in lines:
            parts = line.split()
            if (len(parts) == 3 and parts[0].endswith(".bin") and Path(parts[0]).name ==
                    parts[0] and parts[1].isdigit() and parts[2].isdigit()
                    and parts[0] not in _AHEAD and parts[0] not in {t[0] for t in todo}):
                todo.append((parts[0], int(parts[1]), int(parts[2])))
    # the thread keeps its own references: the caller may take a future out of _AHEAD first
    jobs = [(name, n_in, n_out, Future()) for name, n_in, n_out in todo]
    for name, _, _, fut in jobs:
        _AHEAD[name] = fut

    from .._float64 import float64

    def load() -> None:
        for name, n_in, n_out, fut in jobs:
            call = None
            try:
                if name.endswith(f"-{host_key()}.bin"):
                    with float64():  # as in simulate, which loads it otherwise
                        call = _read_executable(folder / "executables" / name, n_in, n_out)
            except BaseException:  # noqa: BLE001 - then it is loaded (or built) as usual
                call = None
            finally:
                fut.set_result((call, n_in, n_out))

    if todo:
        threading.Thread(target=load, name="wmrsim-prefetch", daemon=True).start()
    return len(todo)


def _device():
    """The device a single-robot program runs on: JAX's default device (``jax_default_device``
    when set, else the first device of the default backend)."""
    import jax

    d = getattr(jax.config, "jax_default_device", None)
    if d is None:
        return jax.devices()[0]
    return jax.devices(d)[0] if isinstance(d, str) else d


@lru_cache(maxsize=1)
def host_key() -> str:
    """What decides whether an executable compiled here can run elsewhere, hashed (16 hex
    digits): XLA's platform and its version, the device kind and count, the device the
    program runs on, ``XLA_FLAGS``, the single-robot compiler options and the CPU
    (``/proc/cpuinfo``'s model name and instruction-set flags, or
    :func:`platform.processor` where there is none)."""
    import platform

    import jax

    from .solvers import COMPILER_OPTIONS

    devices = jax.devices()
    client = devices[0].client
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            lines = [ln for ln in f.read().splitlines()
                     if ln.split(":")[0].strip() in ("model name", "flags", "Features")]
        cpu = "\n".join(sorted(set(lines))) or cpu
    except OSError:
        pass
    parts = (client.platform, client.platform_version, devices[0].device_kind, len(devices),
             str(_device()), os.environ.get("XLA_FLAGS", ""), sorted(COMPILER_OPTIONS.items()),
             cpu)
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:16]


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
