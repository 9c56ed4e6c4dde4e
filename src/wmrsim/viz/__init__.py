"""Plots and animations of trajectories (matplotlib, headless).

Nothing here runs physics: everything takes a :class:`~wmrsim.trajectory.Trajectory` (or
arrays) and a :class:`RobotDrawing`, and draws on ``matplotlib.figure.Figure`` objects with
an Agg canvas — no pyplot, no display, no ``plt.show()``.

* :mod:`.draw` — :class:`RobotDrawing`, :func:`drawing_from_robot`, :func:`unicycle_drawing`,
  :func:`bicycle_drawing`,
  :func:`wheel_steering_from_trajectory`, :func:`sample_poses`, :func:`frame_polygons`
* :mod:`.plots` — :func:`plot_path`, :func:`plot_poses`, :func:`plot_columns`,
  :func:`plot_wheel_speeds`, :func:`save_figure`
* :mod:`.animate` — :func:`animate` (GIF / MP4) returning an :class:`Animation`
* :mod:`.html` — :func:`view`: the interactive viewer page (plotly, imported when a page is
  built) as a :class:`Viewer` shown inline in Jupyter or saved

The submodules import only numpy at load time; matplotlib and Pillow are imported inside the
functions that use them, so ``import wmrsim.viz`` stays cheap. (The submodules are imported
here eagerly so that ``wmrsim.viz.animate`` is always the function, not the module.)
"""

from __future__ import annotations

from .animate import Animation, animate
from .draw import (
    COLORS,
    FramePolygons,
    RobotDrawing,
    WheelDrawing,
    bicycle_drawing,
    drawing_from_robot,
    frame_polygons,
    sample_poses,
    unicycle_drawing,
    wheel_steering_from_trajectory,
)
from .html import Viewer, view
from .plots import (
    new_figure,
    plot_columns,
    plot_path,
    plot_poses,
    plot_wheel_speeds,
    save_figure,
)

__all__ = [
    "Animation",
    "COLORS",
    "FramePolygons",
    "RobotDrawing",
    "WheelDrawing",
    "animate",
    "bicycle_drawing",
    "drawing_from_robot",
    "frame_polygons",
    "new_figure",
    "plot_columns",
    "plot_path",
    "plot_poses",
    "plot_wheel_speeds",
    "sample_poses",
    "save_figure",
    "unicycle_drawing",
    "view",
    "Viewer",
    "wheel_steering_from_trajectory",
]
