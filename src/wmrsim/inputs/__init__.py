"""Inputs: what drives a model — signals in time, and wheel speeds along a path.

* :mod:`.signals` — the :class:`~.signals.Signal` contract: constants, tables, ramps, sines
* :mod:`.paths` — pose paths: generators (line, circle, polyline), CSV files
* :mod:`.wheel_speeds` — wheel speeds that follow a path (inverse kinematics, Guide 1's
  eq. 13 and variants) and the exact reconstruction check
"""

from .signals import (
    INTERPS,
    KINDS,
    Signal,
    Sine,
    Table,
    constant,
    evaluate,
    jump_times,
    kink_times,
    parse_signal,
    ramp,
    table,
)

__all__ = ["Signal", "Table", "Sine", "constant", "table", "ramp", "parse_signal", "evaluate",
           "jump_times", "kink_times", "INTERPS", "KINDS"]
