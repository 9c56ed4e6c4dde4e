"""The 2D lidar's ray caster against closed forms: a robot in a rectangular room (the exit
distance of a ray from a box), a beam parallel to a wall, a beam through a vertex, max_range;
its batch over poses against the one-pose call; the scanner in a run against the caster."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmrsim._float64 import float64
from wmrsim.errors import InputError
from wmrsim.sensors.lidar import Lidar, beam_angles, ray_cast, segments_of

ROOM = [[(-2.0, -1.0), (3.0, -1.0), (3.0, 4.0), (-2.0, 4.0)]]
BOX = (-2.0, 3.0, -1.0, 4.0)


def _box_exit(ox, oy, a, box=BOX):
    """Distance from (ox, oy) inside the box along the angle a to its boundary (the slab
    method: the least positive crossing of x = x_min|x_max, y = y_min|y_max)."""
    x0, x1, y0, y1 = box
    d = [np.inf]
    c, s = math.cos(a), math.sin(a)
    if c > 0:
        d.append((x1 - ox) / c)
    if c < 0:
        d.append((x0 - ox) / c)
    if s > 0:
        d.append((y1 - oy) / s)
    if s < 0:
        d.append((y0 - oy) / s)
    return min(d)


def _cast(pose, angles, polygons=ROOM, mount=(0.0, 0.0), max_range=100.0):
    with float64():
        return np.asarray(ray_cast(np.asarray(pose, float), np.asarray(mount, float),
                                   np.asarray(angles, float), segments_of(polygons),
                                   max_range))


def test_a_robot_in_a_rectangular_room_sees_the_closed_form_distances():
    rng = np.random.default_rng(0)
    angles = beam_angles(61, 2 * math.pi)
    for _ in range(20):
        pose = (rng.uniform(-1.9, 2.9), rng.uniform(-0.9, 3.9), rng.uniform(-math.pi, math.pi))
        mount = (rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05))
        r = _cast(pose, angles, mount=mount)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        ox, oy = pose[0] + c * mount[0] - s * mount[1], pose[1] + s * mount[0] + c * mount[1]
        expect = [_box_exit(ox, oy, pose[2] + a) for a in angles]
        np.testing.assert_allclose(r, expect, rtol=1e-12, atol=1e-12)


def test_a_beam_parallel_to_a_wall_passes_it_and_an_edge_on_wall_is_no_return():
    # along y = 0, parallel to the walls y = -1 and y = 4: it meets x = 3 at 3 m
    assert _cast((0.0, 0.0, 0.0), [0.0])[0] == pytest.approx(3.0, abs=1e-15)
    # a lone wall seen edge-on (the beam runs along it): no return
    wall = [[(1.0, 0.0), (5.0, 0.0)]]
    assert _cast((0.0, 0.0, 0.0), [0.0], wall, max_range=10.0)[0] == 10.0
    # the same wall a hair off the beam's line is missed; tilted it is met at its crossing
    tilted = [[(1.0, -1.0), (5.0, 1.0)]]                        # crosses y = 0 at x = 3
    assert _cast((0.0, 0.0, 0.0), [0.0], tilted, max_range=10.0)[0] == pytest.approx(3.0)


def test_a_beam_through_a_vertex_is_a_hit():
    """The room's corner (3, 4) seen from the origin at atan2(4, 3) is 5 m away; a triangle's
    apex hit exactly by a beam (the two edges meet there, each crossing at s = 0 or 1)."""
    a = math.atan2(4.0, 3.0)
    assert _cast((0.0, 0.0, 0.0), [a])[0] == pytest.approx(5.0, rel=1e-12)
    tri = [[(2.0, 0.0), (4.0, 1.0), (4.0, -1.0)]]               # apex (2, 0) towards the robot
    for th in (0.0, 1e-3):                                      # the apex, and just beside it
        r = _cast((0.0, 0.0, 0.0), [th], tri, max_range=10.0)[0]
        assert r == pytest.approx(2.0 / math.cos(th) if th == 0 else
                                  2.0 / (math.cos(th) - 2 * math.sin(th)), rel=1e-9)
    # rotated so that the apex is hit at an angle with no exact binary representation
    for k in range(1, 12):
        ang = k * math.pi / 12
        apex = (2.0 * math.cos(ang), 2.0 * math.sin(ang))
        side = (-math.sin(ang), math.cos(ang))
        far = (4.0 * math.cos(ang), 4.0 * math.sin(ang))
        poly = [[apex, (far[0] + side[0], far[1] + side[1]),
                 (far[0] - side[0], far[1] - side[1])]]
        assert _cast((0.0, 0.0, 0.0), [ang], poly, max_range=10.0)[0] == \
            pytest.approx(2.0, rel=1e-12)


def test_max_range_where_nothing_is_met_within_it():
    wall = [[(5.0, -1.0), (5.0, 1.0)]]
    r = _cast((0.0, 0.0, 0.0), [0.0, math.pi, 0.1], wall, max_range=4.0)
    np.testing.assert_array_equal(r, [4.0, 4.0, 4.0])
    r = _cast((0.0, 0.0, 0.0), [0.0, math.pi], wall, max_range=6.0)
    np.testing.assert_allclose(r, [5.0, 6.0])
    # behind the sensor nothing counts (t ≥ 0 only)
    assert _cast((6.0, 0.0, 0.0), [0.0], wall, max_range=6.0)[0] == 6.0


def test_the_caster_vmaps_and_jits_over_poses():
    import jax

    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(-1.5, 2.5, 50), rng.uniform(-0.5, 3.5, 50),
                             rng.uniform(-3, 3, 50)])
    angles = beam_angles(61, math.radians(270))
    segs = segments_of(ROOM + [[(0.0, 1.0), (1.0, 1.0), (0.5, 2.0)]])
    with float64():
        f = jax.jit(jax.vmap(ray_cast, (0, None, None, None, None)))
        batch = np.asarray(f(poses, np.zeros(2), angles, segs, 20.0))
        assert batch.dtype == np.float64 and batch.shape == (50, 61)
        one = np.stack([np.asarray(ray_cast(p, np.zeros(2), angles, segs, 20.0))
                        for p in poses])
    np.testing.assert_array_equal(batch, one)


def test_a_scan_in_a_run_is_the_caster_at_the_true_pose_plus_its_noise():
    """A unicycle circling in the room: the stream's truth is the closed-form box exit at the
    mount's position, its noise has the stated σ (χ², 4σ)."""
    from wmrsim.models import Unicycle
    from wmrsim.sensors import simulate_sensors

    lid = Lidar(rate_hz=10.0, beams=31, fov=math.pi, max_range=30.0, polygons=ROOM,
                sigma=0.02, mount=(0.1, 0.05), seed=5, name="scan")
    _, streams = simulate_sensors(Unicycle(), {"x": 0.5, "y": 1.5}, {"v": 0.5, "omega": 0.5},
                                  (0.0, 10.0), sensors=[lid], rtol=1e-10, atol=1e-12)
    s = streams["scan"]
    assert s.values.shape == (101, 31) and s.columns[0] == "r_0"
    th = 0.5 * s.t
    x = 0.5 + np.sin(th)
    y = 1.5 + 1 - np.cos(th)
    ox = x + np.cos(th) * 0.1 - np.sin(th) * 0.05
    oy = y + np.sin(th) * 0.1 + np.cos(th) * 0.05
    expect = np.array([[_box_exit(ox[k], oy[k], th[k] + a) for a in lid.angles]
                       for k in range(s.t.size)])
    np.testing.assert_allclose(s.truth, expect, rtol=0, atol=1e-8)
    err = (s.values - s.truth).ravel()
    assert abs(float(np.sum(err**2)) / 0.02**2 - err.size) < 4 * math.sqrt(2 * err.size)
    assert s.info["no_return"] == 0


@pytest.mark.parametrize("kw, key", [
    ({"polygons": [[(0, 0)]]}, "lidar.polygons[0]"),
    ({"polygons": []}, "lidar.polygons"),
    ({"polygons": [[(0, 0), (0, 0), (1, 1)]]}, "lidar.polygons[0]"),
    ({"beams": 0}, "lidar.beams"),
    ({"fov": 7.0}, "lidar.fov"),
    ({"max_range": math.inf}, "lidar.max_range"),
    ({"mount": (0.0,)}, "lidar.mount"),
])
def test_bad_lidar_settings_name_the_key(kw, key):
    base = {"rate_hz": 10.0, "beams": 5, "fov": 1.0, "max_range": 5.0, "polygons": ROOM}
    with pytest.raises(InputError) as e:
        Lidar(**{**base, **kw})
    assert key in str(e.value)


def test_the_docs_batch_example_runs_as_written():
    """docs/sensors.md's ray-casting block: 10,000 poses × 61 beams in one call."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "sensors.md").read_text("utf-8")
    (code,) = [c for c in re.findall(r"```python\n(.*?)```", text, re.S) if "ray_cast" in c]
    scope: dict = {}
    exec(compile(code, "docs/sensors.md", "exec"), scope)
    ranges = np.asarray(scope["ranges"])
    assert ranges.shape == (10_000, 61) and ranges.dtype == np.float64
    assert np.all((ranges > 0) & (ranges <= 12.0))
