"""Finding and reading scenario files — without importing the models (or JAX).

The command line finds its files, tells sweeps from plain scenarios and robot files apart,
and forks its plot workers before anything imports JAX; these helpers read only TOML.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from ..errors import InputError

__all__ = ["read_toml", "is_sweep_file", "is_robot_file", "find_scenarios"]


def read_toml(path: str | Path) -> dict:
    """Parse a scenario TOML file; :class:`InputError` naming the file when it is missing, a
    folder, not UTF-8 or not valid TOML."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("file not found", str(p)) from None
    except IsADirectoryError:
        raise InputError("is a folder; expected a scenario .toml file", str(p)) from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"not valid TOML: {e}", str(p)) from None
    except UnicodeDecodeError:
        raise InputError("not a UTF-8 text file", str(p)) from None


def is_sweep_file(path) -> bool:
    """True when the TOML file at ``path`` has a top-level ``[sweep]`` table (run it with
    :func:`wmrsim.scenario.sweep_run.run_sweep`). Unreadable files are False: the loader reports
    them."""
    try:
        return "sweep" in tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return False


def find_scenarios(targets) -> list[Path]:
    """Scenario files from files and folders (folders: every ``*.toml`` below them that has a
    top-level ``model`` key — robot files are skipped), sorted, without duplicates."""
    out: list[Path] = []
    for t in targets:
        p = Path(t)
        if p.is_dir():
            for f in sorted(p.rglob("*.toml")):
                try:
                    if "model" in tomllib.loads(f.read_text(encoding="utf-8")):
                        out.append(f)
                except (tomllib.TOMLDecodeError, UnicodeDecodeError):
                    out.append(f)  # reported as bad input when loaded
        elif p.exists():
            out.append(p)
        else:
            raise InputError("no such file or folder", str(p))
    seen, uniq = set(), []
    for f in out:
        if f.resolve() not in seen:
            seen.add(f.resolve())
            uniq.append(f)
    return uniq


def is_robot_file(path: Path) -> bool:
    """True for a readable TOML file with a ``wheels`` table and no ``model`` key."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return False
    return "wheels" in data and "model" not in data
