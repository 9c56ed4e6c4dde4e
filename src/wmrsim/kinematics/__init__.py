"""Kinematics from a wheel table (numpy; exact forms in :mod:`wmrsim.kinematics.symbolic`).

* :mod:`.wheels` — wheel types and their constraint rows
* :mod:`.robot` — the wheel table, steering groups, robot files
* :mod:`.constraints` — stacked constraints, Jacobians, forward/inverse kinematics, mobility
* :mod:`.symbolic` — the same rows exactly in SymPy (imported on demand: SymPy is slow to load)
* :mod:`.derive` — the ``wmrsim derive`` report
"""

from .constraints import *  # noqa: F403 - the kinematics API, re-exported
from .constraints import __all__ as _constraints_all
from .robot import Robot, SteeringGroup, load_robot, robot_from_dict

__all__ = [*_constraints_all, "Robot", "SteeringGroup", "load_robot", "robot_from_dict"]
