"""Make the synthetic robot logs of scenarios/fit/ (run from the repository root):

    python scenarios/fit/make_logs.py

Each log is simulated with wmrsim from known ("true") parameters, sampled, given Gaussian noise
from a seeded generator, and written as CSV with the model, the true values, the noise levels
and the sampling in its header comments. The inputs are logged commands, held between samples
(the simulation uses the same zero-order hold), and are written without noise.

* ``skid_steer.csv`` — the skid-steer robot (LuGre friction) driven by varying torques;
  pose and body speeds measured: fit m, I, σ2, Fc, x_ICR.
* ``trailers_reverse.csv`` — a tractor with two trailers reversing while steering; a GPS-like
  track of the last trailer (position and heading) and the tractor's heading: fit L and Lh of
  each trailer. Reversing is unstable, so this log needs multiple shooting.
* ``odometry_cw.csv``, ``odometry_ccw.csv`` — a differential drive driving a 2 m square
  clockwise and counter-clockwise (Borenstein's UMBmark), wheel speeds logged, pose tracked
  at 10 Hz: fit both wheel radii and the half track, from both logs at once.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "src"))


def write(name: str, header: list[str], cols: dict, digits: int = 7) -> None:
    lines = [f"# {h}" for h in header]
    lines.append(", ".join(cols))
    arr = np.column_stack(list(cols.values()))
    for row in arr:
        lines.append(", ".join(f"{v:.{digits}g}" for v in row))
    (HERE / name).write_text("\n".join(lines) + "\n")
    print(f"{name}: {arr.shape[0]} rows, {(HERE / name).stat().st_size} bytes")


def skid_steer() -> None:
    import equinox as eqx

    from wmrsim import simulate
    from wmrsim.inputs.signals import Table
    from wmrsim.models.skid_steer import SkidSteer

    rng = np.random.default_rng(1)
    m = SkidSteer()
    true = dict(m=50.0, I=2.0, x_icr=0.05, sigma2=20.0, Fc=5.0)
    p = eqx.tree_at(lambda q: (q.m, q.I, q.x_icr, q.friction.sigma2, q.friction.Fc,
                               q.friction.Fs, q.friction.vs),
                    m.default_params(), (true["m"], true["I"], true["x_icr"], true["sigma2"],
                                         true["Fc"], 7.0, 0.2))
    hz, T = 50, 40.0
    t = np.round(np.arange(0, T + 1e-9, 1 / hz), 6)
    tl = 8 + 4 * np.sin(2 * np.pi * 0.13 * t) + 3 * np.sin(2 * np.pi * 0.41 * t + 1)
    tr = 8 + 4 * np.sin(2 * np.pi * 0.17 * t + 2) + 3 * np.sin(2 * np.pi * 0.37 * t)
    tl, tr = np.round(tl, 4), np.round(tr, 4)
    u = {"tau_left": Table(t, tl, "previous"), "tau_right": Table(t, tr, "previous")}
    traj = simulate(m, {}, u, (0.0, T), p, ts=t, rtol=1e-11, atol=1e-13)
    assert traj.status == "success", traj.message
    sig = {"x": 0.02, "y": 0.02, "theta": 0.01, "vx": 0.02, "omega": 0.02}
    cols = {"t [s]": t, "tau_left [N m]": tl, "tau_right [N m]": tr}
    for c, s in sig.items():
        unit = dict(zip(m.state_names, m.state_units))[c]
        cols[f"{c} [{unit}]"] = traj[c] + rng.normal(0, s, t.size)
    write("skid_steer.csv", [
        "wmrsim synthetic log: model skid_steer, friction lugre, no lateral friction",
        f"true values: m = {true['m']} kg, I = {true['I']} kg m^2, friction.sigma2 = "
        f"{true['sigma2']} N s/m, friction.Fc = {true['Fc']} N, x_icr = {true['x_icr']} m",
        "fixed: r = 0.1, c = 0.215, a = b = 0.131, sigma0 = 20, sigma1 = 5, Fs = 7, vs = 0.2; "
        "initial state 0",
        f"sampling: {hz} Hz, {T:g} s; inputs tau_left, tau_right held between samples (no "
        "noise)",
        "noise (Gaussian, seed 1): " + ", ".join(f"{c} sigma {s}" for c, s in sig.items()),
    ], cols)


def trailers() -> None:
    from wmrsim import simulate
    from wmrsim.inputs.signals import Table
    from wmrsim.models.trailers import TrailerParams, Trailers

    rng = np.random.default_rng(2)
    m = Trailers(n=2)
    L, Lh = [0.66, 0.5], [0.2, 0.15]
    p = TrailerParams(np.array(L), np.array(Lh), 0.0)
    hz, T = 20, 24.0
    t = np.round(np.arange(0, T + 1e-9, 1 / hz), 6)
    w0 = np.round(0.02 * np.sin(2 * np.pi * 0.1 * t) + 0.01 * np.sin(2 * np.pi * 0.23 * t), 6)
    v0 = np.where((t // 4.0) % 2 == 0, -0.25, 0.25)     # 4 s back, 4 s forward, ...
    u = {"omega_0": Table(t, w0, "previous"), "v_0": Table(t, v0, "previous")}
    traj = simulate(m, {}, u, (0.0, T), p, ts=t, rtol=1e-11, atol=1e-13)
    assert traj.status == "success", traj.message
    beta = np.max(np.abs(np.column_stack([traj["beta_1"], traj["beta_2"]])))
    sig = {"x_2": 0.02, "y_2": 0.02, "theta_2": 0.01, "theta_0": 0.005}
    cols = {"t [s]": t, "omega_0 [rad/s]": w0, "v_0 [m/s]": v0}
    for c, s in sig.items():
        unit = dict(zip(m.state_names, m.state_units))[c]
        cols[f"{c} [{unit}]"] = traj[c] + rng.normal(0, s, t.size)
    write("trailers_reverse.csv", [
        "wmrsim synthetic log: model trailers, N = 2, 4 s reversing (unstable) and 4 s forward "
        "in turn, steering a little",
        f"true values: L = {L} m, Lh = {Lh} m, x_icr = 0",
        f"largest joint angle reached: {beta:.3f} rad; initial state 0",
        f"sampling: {hz} Hz, {T:g} s; inputs omega_0, v_0 held between samples (no noise)",
        "noise (Gaussian, seed 2): " + ", ".join(f"{c} sigma {s}" for c, s in sig.items()),
        "x_2, y_2, theta_2: a GPS-like track of the last trailer; theta_0: the tractor's "
        "heading",
    ], cols)


def odometry() -> None:
    from wmrsim import simulate
    from wmrsim.inputs.signals import Table
    from wmrsim.kinematics.robot import robot_from_dict
    from wmrsim.models.wheeled import WheeledParams, WheeledRobot

    true_r, true_l = (0.0805, 0.0795), 0.262
    robot = robot_from_dict(ODOMETRY_ROBOT, "robot")
    m = WheeledRobot(robot)
    p0 = m.default_params()
    p = WheeledParams(p0.alpha, p0.beta, np.array([true_l, true_l]), np.array(true_r),
                      p0.gamma)
    hz, side, v, w = 10, 2.0, 0.4, 0.8
    t_line, t_turn = side / v, (np.pi / 2) / w
    for k, (name, sign) in enumerate((("odometry_cw.csv", -1), ("odometry_ccw.csv", 1))):
        rng = np.random.default_rng(3 + k)
        seq = []
        for _ in range(4):
            seq += [(t_line, v, 0.0), (t_turn, 0.0, sign * w)]
        T = sum(d for d, _, _ in seq)
        t = np.round(np.arange(0, T + 1e-9, 1 / hz), 6)
        vv, ww = np.zeros(t.size), np.zeros(t.size)
        t0 = 0.0
        for d, a, b in seq:
            sel = (t >= t0 - 1e-9) & (t < t0 + d - 1e-9)
            vv[sel], ww[sel] = a, b
            t0 += d
        # the commanded wheel speeds for the nominal robot (r = 0.08, l = 0.25)
        phi_r = np.round((vv + 0.25 * ww) / 0.08, 5)
        phi_l = np.round((vv - 0.25 * ww) / 0.08, 5)
        u = {"phi_dot_R": Table(t, phi_r, "previous"), "phi_dot_L": Table(t, phi_l, "previous")}
        traj = simulate(m, {}, u, (0.0, T), p, ts=t, rtol=1e-11, atol=1e-13)
        assert traj.status == "success", traj.message
        sig = {"x": 0.005, "y": 0.005, "theta": 0.005}
        cols = {"t [s]": t, "phi_dot_R [rad/s]": phi_r, "phi_dot_L [rad/s]": phi_l}
        for c, s in sig.items():
            unit = dict(zip(m.state_names, m.state_units))[c]
            cols[f"{c} [{unit}]"] = traj[c] + rng.normal(0, s, t.size)
        write(name, [
            "wmrsim synthetic log: model wheeled, a differential drive (two fixed wheels R, L), "
            f"{'clockwise' if sign < 0 else 'counter-clockwise'} {side:g} m square "
            "(UMBmark)",
            f"true values: r = [{true_r[0]}, {true_r[1]}] m (wheels R, L), l = {true_l} m "
            "(half track, both wheels); nominal r = 0.08, l = 0.25",
            f"sampling: {hz} Hz, {T:g} s; inputs phi_dot_R, phi_dot_L (the nominal robot's "
            "commands) held between samples (no noise)",
            f"noise (Gaussian, seed {3 + k}): " + ", ".join(f"{c} sigma {s}"
                                                          for c, s in sig.items()),
        ], cols)


ODOMETRY_ROBOT = {
    "name": "diffdrive_odometry",
    "wheels": [
        {"name": "R", "type": "fixed", "alpha": "-pi/2", "beta": "pi", "l": 0.25, "r": 0.08},
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": 0.25, "r": 0.08},
    ],
}


if __name__ == "__main__":
    import jax

    with jax.enable_x64(True):
        which = sys.argv[1:] or ["skid_steer", "trailers", "odometry"]
        for w in which:
            {"skid_steer": skid_steer, "trailers": trailers, "odometry": odometry}[w]()
