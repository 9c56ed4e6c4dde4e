"""A run with its sensors: the robot simulated at every sensor's instants, then measured."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .encoders import Encoders, WithWheelAngles
from .motion import motion_at
from .stream import Stream

__all__ = ["simulate_sensors"]


def simulate_sensors(model, x0, inputs, t_span, params=None, *, sensors, **simulate_kw):
    """Simulate ``model`` (:func:`wmrsim.simulate`'s arguments) and measure it with
    ``sensors`` (a sequence of :mod:`wmrsim.sensors.devices` sensors,
    :class:`~wmrsim.sensors.encoders.Encoders` or :class:`~wmrsim.sensors.lidar.Lidar`, with
    distinct names, or a mapping name → sensor).

    The trajectory is sampled at the union of the sensors' instants (the method's dense
    output: no interpolation of coarser samples), and each sensor measures the exact
    :func:`~wmrsim.sensors.motion.motion_at` of its mount there. With encoders, the model is
    integrated with its wheel angles as extra states
    (:class:`~wmrsim.sensors.encoders.WithWheelAngles`: the trajectory then has the columns
    ``angle_<w>`` after the model's states). Returns ``(trajectory,
    streams)``: the :class:`~wmrsim.sim.trajectory.Trajectory` on that grid and a dict name →
    :class:`~wmrsim.sensors.stream.Stream`. A run that ended early (an event, a failure)
    gives the sensors' messages up to where it ended, and each stream's ``info["until"]``
    says where that was [s].
    """
    from ..sim.integrate import prepare, simulate

    if isinstance(sensors, dict):
        named = dict(sensors)
    else:
        named = {}
        for s in sensors:
            key = s.name or s.__class__.__name__.lower()
            if key in named:
                raise InputError(f"two sensors named {key!r}; give each a distinct name",
                                 "sensors")
            named[key] = s
    if not named:
        raise InputError("expected at least one sensor", "sensors")
    t0, t1 = (float(v) for v in t_span)
    times = {k: np.asarray(s.sample_times(t0, t1), float) for k, s in named.items()}
    grid = np.unique(np.concatenate([[t0], *times.values()]))
    grid = grid[(grid >= t0) & (grid <= t1)]
    x_start, u, p = prepare(model, x0, inputs, params)
    # encoders: the wheel angles integrated with the robot (sensors/encoders.py)
    wheels: dict[str, tuple] = {}
    for s in named.values():
        if isinstance(s, Encoders):
            wheels.update(s.sources(model))
    run_model, run_x0 = model, x_start
    if wheels:
        run_model = WithWheelAngles(model, tuple(wheels.items()))
        run_x0 = np.concatenate([x_start, np.zeros(len(wheels))])
    tr = simulate(run_model, run_x0, inputs, (t0, t1), params, ts=grid, **simulate_kw)
    reached = tr.t.size
    until = float(tr.t[-1]) if reached else t0
    motions = {}
    streams: dict[str, Stream] = {}
    for k, s in named.items():
        idx = np.searchsorted(grid[:reached], times[k][times[k] <= until])
        if isinstance(s, Encoders):
            ws = [w for w, _ in s.sources(model)]
            cols = [run_model.state_names.index(f"angle_{w}") for w in ws]
            out = s.measure_angles(tr.t[idx], tr.x[idx][:, cols], ws)
        else:
            mount = tuple(getattr(s, "mount", (0.0, 0.0)))
            if mount not in motions:
                motions[mount] = motion_at(run_model, p, u, tr.t, tr.x, mount)
            m = motions[mount]
            sub = type(m)(**{f: getattr(m, f)[idx] for f in m.__dataclass_fields__})
            out = s.measure(sub)
        streams[k] = Stream(k, out.kind, out.t, out.values, out.columns, out.units,
                            out.truth, {**out.info, "until": until})
    return tr, streams
