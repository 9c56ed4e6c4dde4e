"""JAX set-up done once, lazily: float64 and the persistent compilation cache.

The cache folder is ``$WMRSIM_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/wmrsim/jax`` (default
``~/.cache/wmrsim/jax``). ``WMRSIM_CACHE_DIR=off`` disables the cache. With it, the second run
of a scenario loads the compiled executable instead of compiling (≈0.5 s → ≈0.02 s).
"""

from __future__ import annotations

import os
from pathlib import Path

_DONE = False


def cache_dir() -> Path | None:
    """The persistent compilation cache folder, or None when disabled."""
    env = os.environ.get("WMRSIM_CACHE_DIR")
    if env is not None:
        if env.strip().lower() in ("", "0", "off", "none", "false"):
            return None
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "wmrsim" / "jax"


def setup():
    """Import jax with float64 enabled and the compilation cache configured; return ``jax``."""
    global _DONE
    import jax

    if not _DONE:
        jax.config.update("jax_enable_x64", True)
        d = cache_dir()
        if d is not None:
            try:
                d.mkdir(parents=True, exist_ok=True)
                jax.config.update("jax_compilation_cache_dir", str(d))
                jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
                jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
            except OSError:
                pass  # an unwritable cache folder only costs compile time
        _DONE = True
    return jax
