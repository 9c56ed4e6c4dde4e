"""What the commands share: exit codes, the error line, the notes of a run's summary."""

from __future__ import annotations

import sys

from ..errors import InputError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
#: Environment variable holding a Dask scheduler address (``tcp://HOST:PORT``) for sweeps.
CLUSTER_ENV = "WMRSIM_CLUSTER"


def _notes(meta: dict) -> list[str]:
    """Warnings a run's ``meta.json`` carries (``path.note``, ``report.note``, the figures left
    out, ``plots_skipped``), for the summary."""
    out = []
    for part in ("path", "report"):
        sec = meta.get(part)
        if isinstance(sec, dict) and isinstance(sec.get("note"), str):
            out.append(sec["note"])
    for kind, why in (meta.get("plots_skipped") or {}).items():
        out.append(f"{kind}.png not written: {why}")
    return out


def _err(msg: str) -> None:
    print(f"wmrsim: error: {msg}", file=sys.stderr)


def _check_viewer(where: str) -> None:
    """The viewer needs plotly: bad input (exit 2) naming the extra, before any work."""
    try:
        from ..viz.html import _need_plotly

        _need_plotly()
    except ImportError as e:
        raise InputError(str(e), where) from None
