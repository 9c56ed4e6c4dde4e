"""``wmrsim view`` and ``wmrsim export``: a run or sweep folder to a page or to a file."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from ._common import EXIT_OK, _check_viewer
from ._process import _sigterm_unwinds


@_sigterm_unwinds
def cmd_view(args) -> int:
    """``wmrsim view OUT_DIR``: write the interactive viewer of a run or sweep folder."""
    _check_viewer("wmrsim view")
    from ..scenario.viewer import view_folder

    p = view_folder(args.folder, args.output, shared_plotly=args.shared_plotly)
    if not args.quiet:
        print(f"{p} ({p.stat().st_size / 1e6:.1f} MB)")
    return EXIT_OK


@_sigterm_unwinds
def cmd_export(args) -> int:
    """``wmrsim export OUT_DIR --to FORMAT``: a run or sweep folder to MCAP, rosbag2, NetCDF
    or Zarr (:func:`wmrsim.export.export_folder`); a missing extra is bad input (exit 2).
    SIGTERM unwinds as Ctrl-C does: the temporary file goes, a previous export stays."""
    from ..export import export_folder

    robot_opts = {"start": args.start_time, "world_frame": args.world_frame,
                  "base_frame": args.base_frame, "frame_prefix": args.frame_prefix,
                  "topic_prefix": args.topic_prefix}
    given = {k: v for k, v in robot_opts.items() if v is not None}
    if args.storage is not None:
        if args.to != "rosbag2":
            raise InputError("only for --to rosbag2", f"--storage {args.storage}")
        given["storage"] = args.storage
    if given and args.to not in ("mcap", "rosbag2"):
        flag = "--" + next(iter(given)).replace("_", "-").replace("start", "start-time")
        raise InputError(f"only for --to mcap or rosbag2, not {args.to}", flag)
    notes = []
    if args.to in ("mcap", "rosbag2"):
        from ..scenario.exporting import scenario_extras

        extras, why = scenario_extras(Path(args.folder))
        if extras is not None:
            given.update(extras)
        elif why:
            notes.append(why)
    try:
        rep = export_folder(args.folder, args.to, args.out, **given)
    except ImportError as e:
        raise InputError(str(e), f"--to {args.to}") from None
    rep["notes"] = list(rep.get("notes", [])) + notes
    if args.json:
        print(json.dumps(rep, indent=2))
        return EXIT_OK
    msgs = rep.get("messages")
    what = (f"{sum(msgs.values())} messages on {len(msgs)} topics, twist from "
            f"{rep['twist']}" if msgs is not None else
            f"{rep['variables']} variables, dims {rep['dims']}")
    skipped = rep.get("skipped") or {}
    if skipped:
        what += "; " + ", ".join(f"{n} samples left out of {t} (pose not finite)"
                                 for t, n in skipped.items())
    if not args.quiet:
        print(f"{args.folder} → {rep['file']}: {rep['format']}, {what}")
        for note in rep.get("notes", []):
            print(f"  note: {note}")
    return EXIT_OK
