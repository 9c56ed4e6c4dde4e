"""``wmrsim validate``, ``derive`` and ``list``: files checked and explained, nothing run."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from ._common import EXIT_BAD_INPUT, EXIT_OK, _err


def validate_file(f: Path) -> str:
    """Validate one robot, sweep or scenario file as ``wmrsim validate`` does; returns its
    line. Raises :class:`InputError` whose message starts with the file's name."""
    from ..scenario.files import is_robot_file, is_sweep_file

    try:
        if is_robot_file(f):
            from ..kinematics.constraints import check_layout
            from ..kinematics.robot import load_robot

            m = check_layout(load_robot(f), str(f))
            return f"{f}: robot ok — class ({m.delta_m}, {m.delta_s}) {m.name}"
        if is_sweep_file(f):
            from ..scenario.sweep import load_sweep
            from ..scenario.sweep_run import check_robots

            s, spec = load_sweep(f)
            check_robots(s, spec)          # every drawn robot through the model's checks
            return (f"{f}: sweep ok — model {s.model.plant.name}, {spec.samples} robots, "
                    f"t = {s.t_span[0]:g}…{s.t_span[1]:g} s")
        from ..scenario.load import load_scenario

        s = load_scenario(f)
        return (f"{f}: scenario ok — model {s.model.plant.name}, {len(s.inputs)} inputs, "
                f"t = {s.t_span[0]:g}…{s.t_span[1]:g} s")
    except InputError as e:
        if str(e).startswith(str(f)):
            raise
        raise e.within(str(f)) from None


def cmd_validate(args) -> int:
    from ..scenario.files import find_scenarios

    bad = 0
    files = find_scenarios(args.paths)
    if not files:
        raise InputError("no scenario files found (robot files are validated when named "
                         "explicitly)", " ".join(args.paths))
    for f in files:
        try:
            print(validate_file(f))
        except InputError as e:
            bad += 1
            _err(str(e))
    return EXIT_BAD_INPUT if bad else EXIT_OK


def cmd_list(args) -> int:
    from ..registry import listing

    data = listing()
    if args.json:
        print(json.dumps(data, indent=2))
        return EXIT_OK
    for cat, items in data.items():
        print(f"{cat}:")
        w = max(len(k) for k in items)
        for k, v in items.items():
            print(f"  {k:<{w}}  {v}")
    return EXIT_OK


def cmd_derive(args) -> int:
    from ..kinematics.derive import EXACT_BUDGET_S, derive_report, format_text

    robot = _load_robot_or_scenario_robot(Path(args.file))
    rep = derive_report(robot, latex=args.latex, numeric=args.numeric, budget_s=EXACT_BUDGET_S)
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        print(format_text(rep, latex=args.latex))
    return EXIT_OK


def _load_robot_or_scenario_robot(p: Path):
    import tomllib

    from ..kinematics.robot import load_robot, robot_from_dict

    if not p.exists():
        raise InputError("file not found", str(p))
    if p.is_dir():
        raise InputError("is a folder; expected a robot or scenario .toml file", str(p))
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"not valid TOML: {e}", str(p)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read: {getattr(e, 'strerror', None) or e}", str(p)) from None
    if "model" in data:  # a scenario: derive its robot
        rd = data.get("robot")
        if rd is None:
            raise InputError("this scenario has no robot table to derive", str(p))
        if isinstance(rd, str):
            return load_robot(p.parent / rd)
        return robot_from_dict(rd, f"{p}: robot")
    return load_robot(p)
