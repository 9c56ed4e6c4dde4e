"""What an export of an *earlier wmrsim's* run folder takes from the run's scenario file: the
robot drawing and steering columns of a wheel-table robot (its wheel frames) and a path
scenario's requested path.

A run folder written now describes itself: ``meta.json`` holds the drawing, the steering
columns and the planned path as data, and :func:`wmrsim.export.export_folder` reads them from
the folder alone (:func:`wmrsim.export.folder.read_run_folder`). Folders written before that
lack them; for those, they are taken from the scenario file only while it still describes the
run: its table read now must equal the one the run recorded (``meta.json`` →
``scenario.file``).
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError

__all__ = ["scenario_extras"]


def scenario_extras(folder) -> tuple[dict | None, str | None]:
    """The keywords an export of the run in ``folder`` takes from its scenario:
    ``({"drawing", "steer_columns"[, "reference"]}, None)`` for a ``wheeled`` model —
    ``drawing`` the :class:`~wmrsim.viz.draw.RobotDrawing` of :func:`wmrsim.scenario.run.drawing`,
    ``steer_columns`` the model's, ``reference`` ``(t, pose)`` of a path scenario; ``(None,
    why)`` when the scenario file is gone, no longer reads, or changed since the run;
    ``(None, None)`` for other models (the bicycle's and skid-steer's wheels come from their
    parameters), for folders without a readable ``meta.json``, and for folders that describe
    themselves (``drawing`` in ``meta.json``: the export reads it from the folder). The file
    is found at the ``scenario.source`` the run recorded (relative to the current folder when
    relative)."""
    from ..export.folder import read_json

    folder = Path(folder)
    try:
        meta = read_json(folder / "meta.json")
        src, raw = meta["scenario"]["source"], meta["scenario"]["file"]
    except (InputError, KeyError, TypeError):   # the export itself says what is wrong
        return None, None
    if meta.get("model") != "wheeled" or "drawing" in meta:
        return None, None
    no = "no wheel frames or reference path: "
    if not isinstance(src, str) or not Path(src).is_file():
        return None, f"{no}the scenario file {src} is not there to read the wheels from"
    from .load import load_scenario
    from .run import drawing

    try:
        scn = load_scenario(src)
    except InputError:
        return None, (f"{no}the scenario {src} no longer reads (`wmrsim validate {src}` says "
                      "why)")
    if json.loads(json.dumps(scn.raw, default=str)) != raw:
        return None, f"{no}{src} changed since the run"
    out = {"drawing": drawing(scn), "steer_columns": tuple(scn.model.steer_columns) or None}
    if scn.path is not None:
        out["reference"] = (scn.path.t, scn.path.pose)
    return out, None
