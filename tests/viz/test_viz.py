"""wmrsim.viz: drawings, plots, animations and their writers (headless, synthetic
trajectories; nothing here runs physics)."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from wmrsim.errors import InputError
from wmrsim.kinematics.constraints import wheel_betas
from wmrsim.kinematics.robot import robot_from_dict
from wmrsim.sim.trajectory import Trajectory
from wmrsim.viz import (
    COLORS,
    animate,
    drawing_from_robot,
    frame_polygons,
    new_figure,
    plot_columns,
    plot_path,
    plot_poses,
    plot_wheel_speeds,
    sample_poses,
    save_figure,
    unicycle_drawing,
    wheel_steering_from_trajectory,
)

R_OMNI = 0.2


def rgb255(name: str) -> np.ndarray:
    return np.round(np.array(to_rgb(COLORS[name])) * 255).astype(int)


def make_traj(t, x, y, theta, extra: dict | None = None, units: dict | None = None,
              model: str = "test") -> Trajectory:
    extra = extra or {}
    units = units or {}
    names = ("x", "y", "theta") + tuple(extra)
    cols = [x, y, theta] + [extra[k] for k in extra]
    n = len(t)
    return Trajectory(
        t=np.asarray(t, dtype=float),
        x=np.column_stack([np.broadcast_to(np.asarray(c, dtype=float), (n,)) for c in cols]),
        u=np.zeros((n, 0)), derived=np.zeros((n, 0)),
        state_names=names,
        state_units=("m", "m", "rad") + tuple(units.get(k, "rad") for k in extra),
        input_names=(), input_units=(), model=model,
    )


@pytest.fixture(scope="module")
def omni3():
    return robot_from_dict({"name": "omni3", "parameters": {"R": R_OMNI, "r": 0.04}, "wheels": [
        {"name": str(i + 1), "type": "swedish", "alpha": f"2*pi*{i}/3", "beta": 0, "l": "R",
         "r": "r"} for i in range(3)]})


@pytest.fixture(scope="module")
def tricycle():
    # docs/physics.md §1.4 consistent table: rear axle at P, front steered wheel at d = 0.5
    return robot_from_dict({"name": "tricycle", "wheels": [
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": 0.2, "r": 0.08},
        {"name": "R", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": -0.2, "r": 0.08},
        {"name": "F", "type": "steered", "alpha": 0, "beta": "pi/2", "l": 0.5, "r": 0.1},
    ]})


@pytest.fixture(scope="module")
def circle():
    """Radius-1 circle in 4 s, heading tangent, 401 samples."""
    t = np.linspace(0.0, 4.0, 401)
    w = 2 * np.pi / 4.0
    return make_traj(t, np.cos(w * t), np.sin(w * t), w * t + np.pi / 2, model="circle")


def gif_frames(path) -> list[np.ndarray]:
    im = Image.open(path)
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(np.asarray(im.convert("RGB")).astype(int))
    return out


def pixel(frame: np.ndarray, anim, x: float, y: float) -> np.ndarray:
    col, row = anim.to_pixel(x, y)
    return frame[int(row), int(col)]


def world(pose, q):
    """Robot-frame point q -> world, for pose (x, y, theta)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return pose[0] + c * q[0] - s * q[1], pose[1] + s * q[0] + c * q[1]


# -- drawings ---------------------------------------------------------------------------------
def test_round_robot_gets_a_disc_with_tangent_wheels(omni3):
    d = drawing_from_robot(omni3)
    radii = np.hypot(d.body[:, 0], d.body[:, 1])
    np.testing.assert_allclose(radii, R_OMNI, rtol=1e-12)
    for i, w in enumerate(d.wheels):
        a = 2 * np.pi * i / 3
        np.testing.assert_allclose([w.x, w.y], [R_OMNI * np.cos(a), R_OMNI * np.sin(a)],
                                   atol=1e-12)
        assert math.isclose(w.psi0, a - np.pi / 2, abs_tol=1e-12)   # ψ = α + β − π/2
        assert w.length == pytest.approx(0.08) and w.kind == "swedish" and w.group is None
    assert d.arrow == pytest.approx(0.8 * R_OMNI)


def test_other_robot_gets_a_padded_hull(tricycle):
    from matplotlib.path import Path as MPath

    d = drawing_from_robot(tricycle)
    hull = MPath(d.body)
    for w in d.wheels:                                     # wheel centres inside
        assert hull.contains_point((w.x, w.y))
    assert not np.allclose(np.hypot(d.body[:, 0], d.body[:, 1]).std(), 0)
    assert d.body[:, 0].max() == pytest.approx(0.5 + 0.1)  # front wheel + margin (max r)
    assert d.steering_names == ("F",) and d.wheels[2].group == 0


def test_steered_headings_follow_wheel_betas(tricycle):
    d = drawing_from_robot(tricycle)
    steer = np.array([[0.0], [0.3], [-0.4]])
    psi = d.wheel_headings(steer)
    np.testing.assert_allclose(psi[:, 2], steer[:, 0], atol=1e-12)      # front: ψ = β_s
    np.testing.assert_allclose(psi[:, :2], 0.0, atol=1e-12)             # rear: along +x


def test_ackermann_group_turns_wheels_differently():
    car = robot_from_dict({"name": "car", "wheels": [
        {"name": "RL", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": 0.3, "r": 0.1},
        {"name": "RR", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": -0.3, "r": 0.1},
        {"name": "FL", "type": "steered", "alpha": math.atan2(0.3, 1), "beta": 0,
         "l": math.hypot(1, 0.3), "r": 0.1},
        {"name": "FR", "type": "steered", "alpha": -math.atan2(0.3, 1), "beta": 0,
         "l": math.hypot(1, 0.3), "r": 0.1},
    ], "steering": [{"name": "front", "type": "ackermann", "wheels": ["FL", "FR"],
                     "wheelbase": 1.0}]})
    d = drawing_from_robot(car)
    delta = 0.35
    psi = d.wheel_headings([[delta]])[0]
    tab = car.table()
    betas = wheel_betas(car, [delta])
    np.testing.assert_allclose(psi, np.array(tab["alpha"]) + np.array(betas) - np.pi / 2,
                               atol=1e-12)
    assert abs(psi[2] - psi[3]) > 0.02                     # inner wheel turns more


def test_frame_polygons_transform():
    d = unicycle_drawing(radius=0.2, wheel_radius=0.05)
    P = frame_polygons(d, [[1.0, 2.0, np.pi / 2], [0.0, 0.0, 0.0]])
    assert P.verts.shape[0] == 2
    tip0 = P.verts[0, P.arrow][3]
    np.testing.assert_allclose(tip0, [1.0, 2.0 + d.arrow], atol=1e-12)
    # left wheel centre (0, 0.2) of the robot frame is at (1 - 0.2, 2) after a quarter turn
    np.testing.assert_allclose(P.verts[0, P.wheels[0]].mean(axis=0), [0.8, 2.0], atol=1e-12)
    np.testing.assert_allclose(P.verts[1, P.body], d.body, atol=1e-12)


def test_wheel_steering_from_trajectory(tricycle):
    d = drawing_from_robot(tricycle)
    t = np.linspace(0, 1, 11)
    tr = make_traj(t, t, 0 * t, 0 * t, {"beta_F": 0.2 * t, "F_deg": 10 * t},
                   units={"F_deg": "deg"})
    np.testing.assert_allclose(wheel_steering_from_trajectory(d, tr, ("beta_F",))[:, 0], 0.2 * t)
    np.testing.assert_allclose(wheel_steering_from_trajectory(d, tr, ("F_deg",))[:, 0],
                               np.deg2rad(10 * t))
    np.testing.assert_allclose(
        wheel_steering_from_trajectory(d, tr, ("beta_F",), times=[0.25])[:, 0], [0.05])
    assert not wheel_steering_from_trajectory(d, tr).any()        # no column "F": zero
    with pytest.raises(InputError, match="did you mean 'beta_F'"):
        wheel_steering_from_trajectory(d, tr, ("beta_f",))
    with pytest.raises(InputError, match="1 steering groups"):
        wheel_steering_from_trajectory(d, tr, ("beta_F", "F_deg"))
    with pytest.raises(InputError, match="no column 'theta'"):
        sample_poses(Trajectory(t=t, x=np.column_stack([t, t]), u=np.zeros((11, 0)),
                                derived=np.zeros((11, 0)), state_names=("x", "y"),
                                state_units=("m", "m"), input_names=(), input_units=()))


def test_sample_poses_unwraps_heading():
    t = np.linspace(0, 1, 11)
    th = np.angle(np.exp(1j * (3.0 + t)))                  # wrapped: jumps from π to −π
    P = sample_poses(make_traj(t, t, t, th), [0.1, 0.15, 0.2])
    np.testing.assert_allclose(P[:, 2], [3.1, 3.15, 3.2], atol=1e-12)


# -- plots ------------------------------------------------------------------------------------
def test_plots_write_png_of_expected_size(tmp_path, circle, omni3):
    d = drawing_from_robot(omni3)
    figs = {
        "path": plot_path(circle, drawing=d),
        "path_every": plot_path(circle, drawing=d, every=1.0),
        "poses": plot_poses(circle["x"][::20], circle["y"][::20], circle["theta"][::20]),
        "speeds": plot_wheel_speeds(np.arange(6.0), np.random.default_rng(0).normal(size=(5, 3)),
                                    ["1", "2", "3"]),
    }
    for name, fig in figs.items():
        out = save_figure(fig, tmp_path / f"{name}.png", dpi=50)
        w, h = fig.get_size_inches()
        with Image.open(out) as im:   # figsize × dpi; widened beyond 6.4 in for labels/legend
            assert im.format == "PNG" and im.size == (round(50 * w), round(50 * h)), name
            assert im.size[1] == 240 and im.size[0] >= 320, name
    ax = figs["path"].axes[0]
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert len(figs["path_every"].axes[0].collections[0].get_paths()) == 5 * (1 + 1 + 3)
    assert figs["speeds"].axes[0].get_ylabel() == "wheel speed φ̇ [rad/s]"


def test_plot_columns_one_axes_per_unit(tmp_path, circle):
    fig = plot_columns(circle, ["x", "y", "theta"])
    axes = fig.axes
    assert len(axes) == 2
    assert axes[0].get_ylabel() == "x, y [m]" and axes[1].get_ylabel() == "theta [rad]"
    assert [t.get_text() for t in axes[0].get_legend().get_texts()] == ["x", "y"]
    assert axes[-1].get_xlabel() == "t [s]"
    fig2, ax = new_figure()
    assert plot_columns(circle, ["x", "y"], ax=ax) is fig2
    with pytest.raises(InputError, match="2 units"):
        plot_columns(circle, ["x", "theta"], ax=ax)
    with pytest.raises(InputError, match="did you mean 'theta'"):
        plot_columns(circle, ["thetaa"])


def test_wheel_speeds_are_a_step_plot():
    t = np.array([0.0, 1.0, 2.0])
    fig = plot_wheel_speeds(t, np.array([[1.0], [2.0]]), ["a"])
    line = fig.axes[0].lines[0]
    x, y = line.get_data()
    # post steps: value 1 on [0, 1), 2 on [1, 2]; the last interval's value held to t[-1]
    np.testing.assert_array_equal(x, t)
    np.testing.assert_array_equal(y, [1.0, 2.0, 2.0])
    assert line.get_drawstyle() == "steps-post"
    with pytest.raises(InputError, match="speeds has shape"):
        plot_wheel_speeds(t, np.ones((5, 2)))


def test_save_figure_is_atomic(tmp_path, monkeypatch, circle):
    fig = plot_path(circle)
    target = tmp_path / "p.png"

    def boom(*a, **k):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(fig, "savefig", boom)
    with pytest.raises(RuntimeError):
        save_figure(fig, target)
    assert os.listdir(tmp_path) == []


# -- animations -------------------------------------------------------------------------------
def test_gif_frames_size_and_pose(tmp_path, circle, omni3):
    d = drawing_from_robot(omni3)
    out = tmp_path / "omni.gif"
    calls = []
    anim = animate(circle, d, out, fps=10, max_frames=100, size=(320, 240),
                   progress=lambda i, n: calls.append((i, n)))
    assert anim.n_frames == 41 and anim.time_scale == pytest.approx(1.0)   # 4 s at 10 fps
    assert calls[0] == (0, 41) and calls[-1] == (40, 41)
    with Image.open(out) as im:
        assert im.size == (320, 240) and im.n_frames == 41
        assert im.info["duration"] == 100 and im.info["loop"] == 0
    frames = gif_frames(out)
    poses = sample_poses(circle, anim.times)
    body, white = rgb255("body_face"), np.array([255, 255, 255])
    q_in = (-0.08, 0.08)        # inside the disc, off the arrow and the wheels
    for k, j in ((0, 20), (10, 30), (25, 5)):
        p_in = world(poses[k], q_in)
        np.testing.assert_array_equal(pixel(frames[k], anim, *p_in), body)
        # half a turn later the robot is elsewhere: the same spot is background again
        assert np.abs(pixel(frames[j], anim, *p_in) - body).max() > 40
        # just outside the robot (beyond wheel, 0.3 m from P) is not robot
        assert np.abs(pixel(frames[k], anim, *world(poses[k], (0.0, -0.3))) - body).max() > 40
    # background stays exact white (fixed palette, exact lookup)
    corner = anim.to_pixel(anim.extent[0] + 0.01, anim.extent[3] - 0.01)
    np.testing.assert_array_equal(frames[7][int(corner[1]) + 2, int(corner[0]) + 2], white)


def test_gif_delta_encoding_is_lossless(tmp_path, circle):
    d = unicycle_drawing()
    a = tmp_path / "a.gif"
    b = tmp_path / "b.gif"
    animate(circle, d, a, fps=5, size=(200, 160), optimize=True)
    animate(circle, d, b, fps=5, size=(200, 160), optimize=False)
    fa, fb = gif_frames(a), gif_frames(b)
    assert len(fa) == len(fb) == 21
    for x, y in zip(fa, fb):
        np.testing.assert_array_equal(x, y)
    assert a.stat().st_size < b.stat().st_size


def test_steered_wheel_turns_between_frames(tmp_path, tricycle):
    d = drawing_from_robot(tricycle)
    t = np.linspace(0.0, 1.0, 11)
    tr = make_traj(t, 0.0, 0.0, 0.0, {"beta_F": -0.5 + t})   # parked, steering −0.5 → +0.5
    out = tmp_path / "tri.gif"
    anim = animate(tr, d, out, fps=10, steer_columns=("beta_F",), size=(400, 300))
    frames = gif_frames(out)
    first, last = frames[0], frames[-1]
    wheel = rgb255("steered")
    centre = np.array([0.5, 0.0])
    for frame, psi, other in ((first, -0.5, 0.5), (last, 0.5, -0.5)):
        along = centre + 0.07 * np.array([math.cos(psi), math.sin(psi)])
        wrong = centre + 0.07 * np.array([math.cos(other), math.sin(other)])
        assert np.abs(pixel(frame, anim, *along) - wheel).max() <= 3
        assert np.abs(pixel(frame, anim, *wrong) - wheel).max() > 40
    # the front-wheel region changed, the rear wheels did not
    c0, r0 = anim.to_pixel(0.5 - 0.12, 0.12)
    c1, r1 = anim.to_pixel(0.5 + 0.12, -0.12)
    region = (slice(int(r0), int(r1)), slice(int(c0), int(c1)))
    assert (first[region] != last[region]).any(axis=-1).sum() > 50
    c0, r0 = anim.to_pixel(-0.12, 0.3)
    c1, r1 = anim.to_pixel(0.12, 0.1)
    rear = (slice(int(r0), int(r1)), slice(int(c0), int(c1)))
    np.testing.assert_array_equal(first[rear], last[rear])


def test_frame_times_capped_and_time_scaled(tmp_path, circle):
    anim = animate(circle, unicycle_drawing(), tmp_path / "c.gif", fps=20, max_frames=17,
                   size=(160, 120))
    assert anim.n_frames == 17
    np.testing.assert_allclose(anim.times, np.linspace(0, 4, 17))
    assert anim.time_scale == pytest.approx(4 * 20 / 16)
    with Image.open(tmp_path / "c.gif") as im:
        assert im.n_frames == 17


def test_mp4_without_ffmpeg_is_an_input_error(tmp_path, monkeypatch, circle):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(InputError, match="ffmpeg"):
        animate(circle, unicycle_drawing(), tmp_path / "c.mp4")
    with pytest.raises(InputError, match="ffmpeg"):
        animate(circle, unicycle_drawing(), tmp_path / "c.bin", fmt="mp4")
    assert os.listdir(tmp_path) == []


def _fake_ffmpeg(tmp_path, body: str) -> str:
    exe = tmp_path / "bin" / "ffmpeg"
    exe.parent.mkdir()
    exe.write_text(f"#!{sys.executable}\nimport sys\n" + textwrap.dedent(body))
    exe.chmod(0o755)
    return str(exe)


def test_mp4_frames_are_piped_to_ffmpeg(tmp_path, monkeypatch, circle):
    # a stand-in ffmpeg that records what it is sent into the output file
    exe = _fake_ffmpeg(tmp_path, """
        data = sys.stdin.buffer.read()
        args = sys.argv[1:]
        with open(args[-1], "w") as f:
            f.write(f"{len(data)} {args[args.index('-s') + 1]} {args[args.index('-r') + 1]}")
    """)
    monkeypatch.setattr(shutil, "which", lambda name: exe)
    out = tmp_path / "out" / "c.mp4"
    anim = animate(circle, unicycle_drawing(), out, fps=5, size=(160, 120))
    assert out.read_text() == f"{anim.n_frames * 160 * 120 * 4} 160x120 5"
    assert os.listdir(out.parent) == ["c.mp4"]


def test_mp4_ffmpeg_failure_leaves_nothing(tmp_path, monkeypatch, circle):
    exe = _fake_ffmpeg(tmp_path, """
        sys.stdin.buffer.read(10)
        sys.stderr.write("Unknown encoder 'libx264'")
        sys.exit(1)
    """)
    monkeypatch.setattr(shutil, "which", lambda name: exe)
    out = tmp_path / "out" / "c.mp4"
    out.parent.mkdir()
    with pytest.raises(InputError, match="libx264"):
        animate(circle, unicycle_drawing(), out, fps=5, size=(160, 120))
    assert os.listdir(out.parent) == []


def test_interrupted_gif_leaves_no_partial_file(tmp_path, monkeypatch, circle):
    out = tmp_path / "c.gif"

    def stop(i, n):
        if i == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        animate(circle, unicycle_drawing(), out, fps=5, size=(160, 120), progress=stop)
    assert os.listdir(tmp_path) == []

    # fail inside the encoder, after it has written part of the stream; an older file stays
    out.write_bytes(b"old")
    real_save = Image.Image.save

    def broken_save(self, fp, *a, **k):
        fp.write(b"GIF89a partial")
        raise OSError("encoder failed")

    monkeypatch.setattr(Image.Image, "save", broken_save)
    with pytest.raises(OSError, match="encoder failed"):
        animate(circle, unicycle_drawing(), out, fps=5, size=(160, 120))
    monkeypatch.setattr(Image.Image, "save", real_save)
    assert out.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["c.gif"]


def test_bad_arguments(tmp_path, circle):
    d = unicycle_drawing()
    with pytest.raises(InputError, match="format"):
        animate(circle, d, tmp_path / "c.avi")
    with pytest.raises(InputError, match="fps"):
        animate(circle, d, tmp_path / "c.gif", fps=0)
    with pytest.raises(InputError, match="max_frames"):
        animate(circle, d, tmp_path / "c.gif", max_frames=0)
    assert os.listdir(tmp_path) == []


def test_import_is_light():
    code = ("import sys, wmrsim.viz; "
            "print(any(m.startswith(('matplotlib', 'PIL')) for m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert res.stdout.strip() == "False"


def test_dirty_rectangles_match_whole_frame_quantisation(tmp_path, monkeypatch, tricycle):
    """The GIF writer's fast path (only the rectangles that can have changed are looked up)
    gives the same frames as quantising and comparing whole frames."""
    import functools
    import importlib

    anim_mod = importlib.import_module("wmrsim.viz.animate")
    from wmrsim.viz import _writers

    t = np.linspace(0.0, 3.0, 301)
    tr = make_traj(t, 0.6 * t, 0.3 * np.sin(2 * t), 0.6 * np.cos(2 * t),
                   {"beta_F": 0.5 * np.sin(3 * t)})
    d = drawing_from_robot(tricycle)
    fast, ref = tmp_path / "fast.gif", tmp_path / "ref.gif"
    animate(tr, d, fast, fps=10, steer_columns=("beta_F",), size=(320, 240))
    monkeypatch.setattr(anim_mod, "write_gif",
                        functools.partial(_writers.write_gif, dirty_rects=False))
    animate(tr, d, ref, fps=10, steer_columns=("beta_F",), size=(320, 240))
    a, b = gif_frames(fast), gif_frames(ref)
    assert len(a) == len(b) == 31
    for k, (x, y) in enumerate(zip(a, b)):
        np.testing.assert_array_equal(x, y, err_msg=f"frame {k}")
