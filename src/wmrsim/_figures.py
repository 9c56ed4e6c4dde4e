"""Draw a list of figures, each on its own: in the command line's plot workers or here, a
figure that fails costing only itself."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

__all__ = ["draw_figures"]


def draw_figures(jobs: Sequence[tuple[str, str, dict]], folder: Path, render: Callable, *,
                 failed: list | None = None, executor=None) -> list[str]:
    """Draw each job ``(file name, kind, data)`` with ``render(kind, folder / name, data)``
    (a picklable function that writes its file whole or not at all); returns the names of
    the files written, in the jobs' order. With an ``executor`` (the command line's plot
    workers, forked before JAX is imported) the figures are drawn there in parallel and this
    waits for them. With a list ``failed``, a figure that cannot be drawn is skipped and
    ``"<file>: <error>"`` appended to it, the others still drawn; without it, the first error
    is raised."""
    folder = Path(folder)
    files: list[str] = []

    def failure(fname: str, e: BaseException) -> None:
        if failed is None:
            raise e
        text = (str(e).strip().splitlines() or [""])[0][:200]
        failed.append(f"{fname}: {type(e).__name__}" + (f": {text}" if text else ""))

    if executor is not None:
        futures = [(fname, executor.submit(render, kind, folder / fname, data))
                   for fname, kind, data in jobs]
        for fname, fu in futures:
            try:
                fu.result()
            except Exception as e:          # matplotlib's own errors, a broken worker …
                failure(fname, e)
            else:
                files.append(fname)
        return files
    for fname, kind, data in jobs:
        try:
            render(kind, folder / fname, data)
        except Exception as e:              # matplotlib's own errors, an overflow …
            failure(fname, e)
        else:
            files.append(fname)
    return files
