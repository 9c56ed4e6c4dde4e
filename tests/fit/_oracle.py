"""Independent oracles for the calibration tests: numpy/scipy models that make robot logs.

Nothing here imports wmrsim. The equations are written from the docs (docs/physics.md,
docs/models/*.md, the model docstrings), integrated with ``scipy.integrate.solve_ivp``
(DOP853, tight tolerances) interval by interval between the command updates (the inputs are
held there: a zero-order hold, as ``interp = "previous"`` reads a log), sampled, given seeded
Gaussian noise, and written as a CSV log (units in the header, docs/calibration.md §1) with a
scenario TOML whose ``[fit]`` table fits it.

Models (``x, y, θ`` the pose of the reference point P in the world frame):

* **differential drive** with unequal wheel radii ``r_R``, ``r_L`` and half track ``l``
  (wheel R at ``y = −l``, wheel L at ``y = +l``), spin rates ``φ̇_R``, ``φ̇_L`` in::

      v = (r_R φ̇_R + r_L φ̇_L)/2,   ω = (r_R φ̇_R − r_L φ̇_L)/(2 l)
      ẋ = v cos θ,  ẏ = v sin θ,  θ̇ = ω

* **kinematic bicycle**, wheelbase ``d``, half rear track ``b``, wheel radius ``r``; rear
  speed ``v`` and steering ``β_s`` in; ``ω = v tan β_s / d``, the pose as above, and the
  wheel spin rates ``φ̇_L = (v − b ω)/r``, ``φ̇_R = (v + b ω)/r``, ``φ̇_F = v/(r cos β_s)``;

* **skid-steer** (Kozłowski & Pazderski) with LuGre friction per wheel (force units), four
  wheels at ``X = (a, −b, −b, a)``, ``Y = (c, c, −c, −c)``, torques ``τ_L``, ``τ_R`` in::

      v_i = v_x − Y_i ω,  g(v) = Fc + (Fs − Fc) exp(−(v/vs)²)
      ż_i = v_i − σ0 |v_i| z_i / g(v_i),   F_i = σ0 z_i + σ1 ż_i + σ2 v_i
      m v̇_x = (τ_L + τ_R)/r − m x_ICR ω² − Σ F_i
      (I + m x_ICR²) ω̇ = c (τ_R − τ_L)/r + m x_ICR ω v_x + Σ Y_i F_i
      ẋ = v_x cos θ + x_ICR ω sin θ,  ẏ = v_x sin θ − x_ICR ω cos θ,  θ̇ = ω

  and the Coulomb law ``F = Fc tanh(v/v_eps)`` (the wrong structure of the misfit test).

The issue's failing case (60 s, 100 Hz, five parameters from 40 % off) is
:func:`issue25_skid_steer_case`::

    PYTHONPATH=src python -c "import sys; sys.path.insert(0, 'tests/fit'); \\
        import _oracle; print(_oracle.issue25_skid_steer_case('/tmp/issue25'))"
    wmrsim fit /tmp/issue25/skid_steer_rough.toml --out /tmp/issue25/out
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

RTOL, ATOL = 1e-11, 1e-13


# -- integration ------------------------------------------------------------------------------
def integrate_held(rhs, x0, t, u, rtol: float = RTOL, atol: float = ATOL):
    """States at the sample times ``t`` (n,) of ``ẋ = rhs(x, u_k)`` with ``u`` (n, m) held
    from ``t[k]`` to ``t[k+1]`` (zero-order hold); consecutive equal rows are one interval
    (fewer solver restarts). Returns (n, n_x)."""
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    X = np.empty((t.size, len(x0)))
    X[0] = x0
    x = np.asarray(x0, float)
    k = 0
    while k < t.size - 1:
        j = k + 1
        while j < t.size - 1 and np.array_equal(u[j], u[k]):
            j += 1
        uk = u[k].copy()
        sol = solve_ivp(lambda _t, s, uk=uk: rhs(s, uk), (t[k], t[j]), x, method="DOP853",
                        t_eval=t[k + 1:j + 1], rtol=rtol, atol=atol)
        if sol.status != 0:
            raise RuntimeError(f"solve_ivp failed on [{t[k]}, {t[j]}]: {sol.message}")
        X[k + 1:j + 1] = sol.y.T
        x = sol.y[:, -1]
        k = j
    return X


def hold(t_cmd, values, t):
    """Commands ``values`` (n_cmd, m) given at ``t_cmd``, read at ``t`` with a zero-order
    hold (the last command at or before each time)."""
    i = np.searchsorted(t_cmd, t + 1e-12, side="right") - 1
    return np.asarray(values)[np.clip(i, 0, len(t_cmd) - 1)]


# -- models -----------------------------------------------------------------------------------
def diffdrive_rhs(p):
    """``ẋ`` of the differential drive, ``p`` = {r_R, r_L, l}; ``u = (φ̇_R, φ̇_L)``."""
    rR, rL, l = p["r_R"], p["r_L"], p["l"]

    def f(s, u):
        v = 0.5 * (rR * u[0] + rL * u[1])
        w = (rR * u[0] - rL * u[1]) / (2 * l)
        return np.array([v * np.cos(s[2]), v * np.sin(s[2]), w])
    return f


def bicycle_rhs(p):
    """``ẋ`` of the kinematic bicycle, ``p`` = {d, b, r}; ``u = (v, β_s)``."""
    d = p["d"]

    def f(s, u):
        v = u[0]
        return np.array([v * np.cos(s[2]), v * np.sin(s[2]), v * np.tan(u[1]) / d])
    return f


def bicycle_derived(p, u):
    """``(ω, φ̇_L, φ̇_R, φ̇_F)`` (n, 4) of the bicycle at inputs ``u`` (n, 2)."""
    v, bs = u[:, 0], u[:, 1]
    w = v * np.tan(bs) / p["d"]
    return np.column_stack([w, (v - p["b"] * w) / p["r"], (v + p["b"] * w) / p["r"],
                            v / np.cos(bs) / p["r"]])


SKID_FIXED = {"r": 0.1, "c": 0.215, "a": 0.131, "b": 0.131, "x_icr": 0.03, "sigma0": 20.0,
              "sigma1": 5.0, "vs": 0.1}


def skid_rhs(p, law: str = "lugre"):
    """``ẋ`` (5 + 4 LuGre states) of the skid-steer; ``p`` has m, I, r, c, a, b, x_icr and
    the friction's sigma0, sigma1, sigma2, Fc, Fs, vs (LuGre) or Fc, v_eps (Coulomb)."""
    Y = np.array([p["c"], p["c"], -p["c"], -p["c"]])
    m, I, r, c, xi = p["m"], p["I"], p["r"], p["c"], p["x_icr"]
    Jz = I + m * xi ** 2

    def f(s, u):
        th, vx, w = s[2], s[3], s[4]
        v = vx - Y * w
        if law == "lugre":
            z = s[5:9]
            g = p["Fc"] + (p["Fs"] - p["Fc"]) * np.exp(-(v / p["vs"]) ** 2)
            zd = v - p["sigma0"] * np.abs(v) * z / g
            F = p["sigma0"] * z + p["sigma1"] * zd + p["sigma2"] * v
        else:
            zd = np.zeros(0)
            F = p["Fc"] * np.tanh(v / p["v_eps"])
        vxd = ((u[0] + u[1]) / r - m * xi * w ** 2 - F.sum()) / m
        wd = (c * (u[1] - u[0]) / r + m * xi * w * vx + (Y * F).sum()) / Jz
        pose = [vx * np.cos(th) + xi * w * np.sin(th), vx * np.sin(th) - xi * w * np.cos(th), w]
        return np.concatenate([pose, [vxd, wd], zd])
    return f


# -- manoeuvres -------------------------------------------------------------------------------
def _phases(phases, rate: float):
    """Piecewise-constant commands from ``[(duration, *values), ...]``, updated at ``rate``
    Hz: ``(t_cmd, values)``."""
    t, vals, t0 = [], [], 0.0
    for dur, *v in phases:
        n = int(round(dur * rate))
        t += list(t0 + np.arange(n) / rate)
        vals += [v] * n
        t0 += dur
    return np.round(np.array(t), 9), np.array(vals, float)


def diffdrive_commands(T: float, seed: int = 0):
    """Wheel speed commands [rad/s] for ``T`` s: straight runs, left and right turns of
    several radii, a spin in place and speed changes (nominal robot r = 0.08, l = 0.25)."""
    rng = np.random.default_rng(seed)
    phases, t = [], 0.0
    kinds = [(0.4, 0.0), (0.3, 0.6), (0.3, -0.6), (0.0, 0.8), (0.5, -0.3), (0.2, 0.9),
             (0.0, -0.8), (0.6, 0.2)]
    k = int(rng.integers(len(kinds)))
    while t < T - 1e-9:
        v, w = kinds[k % len(kinds)]
        v *= 1 + 0.2 * rng.uniform(-1, 1)
        dur = min(float(rng.uniform(1.5, 3.0)), T - t)
        phases.append((dur, (v + 0.25 * w) / 0.08, (v - 0.25 * w) / 0.08))
        t += dur
        k += 1
    return phases


def bicycle_commands(T: float, seed: int = 0):
    """Speed [m/s] and steering [rad] for ``T`` s: speed changes, left and right turns."""
    rng = np.random.default_rng(seed)
    phases, t = [], 0.0
    steer = [0.0, 0.35, -0.3, 0.15, -0.4, 0.25]
    k = int(rng.integers(len(steer)))
    while t < T - 1e-9:
        dur = min(float(rng.uniform(1.0, 2.5)), T - t)
        phases.append((dur, float(rng.uniform(0.6, 1.6)), steer[k % len(steer)]
                       * (1 + 0.2 * rng.uniform(-1, 1))))
        t += dur
        k += 1
    return phases


def skid_commands(T: float, seed: int = 0, scale: float = 1.0):
    """Torques [N m] for ``T`` s: speed changes, turns both ways, spins, stops (zero torque:
    the robot coasts to rest on its friction) and slow crawls (the Stribeck range)."""
    rng = np.random.default_rng(seed)
    menu = [(1.0, 1.0), (1.6, 1.2), (0.8, 1.8), (1.8, 0.6), (0.0, 0.0), (-0.6, 0.6),
            (0.3, 0.3), (1.2, 1.2), (0.5, -0.5), (0.0, 0.0), (0.25, 0.45), (2.0, 2.0)]
    phases, t = [], 0.0
    k = int(rng.integers(len(menu)))
    while t < T - 1e-9:
        tl, tr = menu[k % len(menu)]
        a = 1 + 0.15 * rng.uniform(-1, 1)
        dur = min(float(rng.uniform(1.5, 3.5)), T - t)
        phases.append((dur, tl * a * scale, tr * a * scale))
        t += dur
        k += 1
    return phases


# -- logs -------------------------------------------------------------------------------------
@dataclass
class Log:
    """A generated log and its scenario: ``scenario``, ``csv`` the files; ``truth`` and
    ``start`` the free parameters' true and start values (wmrsim names); ``clean`` the
    noise-free channels (n, k); ``y`` the noisy ones; ``sigma`` (k,); ``t`` (n,)."""

    scenario: Path
    csv: Path
    truth: dict
    start: dict
    t: np.ndarray
    channels: tuple
    sigma: np.ndarray
    clean: np.ndarray
    y: np.ndarray
    inputs: dict = field(default_factory=dict)
    render: object = None

    def with_start(self, start: dict, name: str) -> Path:
        """The same scenario with other start values (``name``.toml beside the log)."""
        f = self.scenario.with_name(f"{name}.toml")
        f.write_text(self.render(start, name))
        return f


def _write_csv(path: Path, header: list[str], cols: dict) -> None:
    lines = [f"# {h}" for h in header] + [", ".join(cols)]
    arr = np.column_stack(list(cols.values()))
    lines += [", ".join(f"{v:.12g}" for v in row) for row in arr]
    path.write_text("\n".join(lines) + "\n")


def _toml_value(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return repr(float(v)) if isinstance(v, float) else str(v)


def _toml(tables: dict) -> str:
    """A small TOML writer: top-level keys, then tables (nested dicts become [a.b])."""
    out = []

    def emit(prefix, d):
        def inline(v):
            return not isinstance(v, dict) or "log" in v
        scal = {k: v for k, v in d.items() if inline(v)}
        subs = {k: v for k, v in d.items() if not inline(v)}
        if prefix and (scal or not subs):
            out.append(f"\n[{prefix}]")
        for k, v in scal.items():
            key = k if k.replace("_", "").isalnum() else f'"{k}"'
            out.append(f"{key} = {_toml_value(v)}")
        for k, v in subs.items():
            emit(f"{prefix}.{k}" if prefix else k, v)

    emit("", tables)
    return "\n".join(out).lstrip("\n") + "\n"


def _noise(rng, clean, sigma):
    return clean + rng.normal(size=clean.shape) * sigma


def _sample_times(T: float, hz: float):
    return np.round(np.arange(0.0, T + 1e-9, 1.0 / hz), 9)


def diffdrive_log(folder, *, truth=None, start=None, T: float = 16.0, hz: float = 10.0,
                  seed: int = 0, channels=("x", "y", "theta"), sigma=None,
                  segments: int | str = "auto", product_only: bool = False,
                  name: str = "diffdrive",
                  cmd_seed: int = 0) -> Log:
    """A differential-drive log (wheel speeds in, pose out) and its scenario in ``folder``.

    ``truth`` = {r_R, r_L, l} (default 0.0805, 0.0795, 0.262). Free parameters ``r[0]``
    (wheel R), ``r[1]`` (wheel L), ``l[0,1]``; with ``product_only`` one radius for both
    wheels, ``r[0,1]`` and ``l[0,1]`` (r_R = r_L = truth r_R), so a heading-only log sees
    only r/l. ``start``: wmrsim name → start value (default: 30 % off).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tr = dict(r_R=0.0805, r_L=0.0795, l=0.262) if truth is None else dict(truth)
    if product_only:
        tr["r_L"] = tr["r_R"]
        names = {"r[0,1]": tr["r_R"], "l[0,1]": tr["l"]}
    else:
        names = {"r[0]": tr["r_R"], "r[1]": tr["r_L"], "l[0,1]": tr["l"]}
    start = {k: v * 1.3 for k, v in names.items()} if start is None else dict(start)
    sig_all = {"x": 0.005, "y": 0.005, "theta": 0.005}
    sig_all.update(sigma or {})
    sigma_v = np.array([sig_all[c] for c in channels])
    t = _sample_times(T, hz)
    tc, vals = _phases(diffdrive_commands(T, cmd_seed), hz)
    u = hold(tc, vals, t)
    X = integrate_held(diffdrive_rhs(tr), np.zeros(3), t, u)
    clean = X[:, [("x", "y", "theta").index(c) for c in channels]]
    y = _noise(np.random.default_rng(seed), clean, sigma_v)
    csv = folder / f"{name}.csv"
    cols = {"t [s]": t, "phi_dot_R [rad/s]": u[:, 0], "phi_dot_L [rad/s]": u[:, 1]}
    units = {"x": "m", "y": "m", "theta": "rad"}
    cols.update({f"{c} [{units[c]}]": y[:, k] for k, c in enumerate(channels)})
    _write_csv(csv, ["independent oracle (numpy/scipy): differential drive, unequal radii",
                     f"true values: r_R = {tr['r_R']} m, r_L = {tr['r_L']} m, l = {tr['l']} m",
                     f"noise seed {seed}: " + ", ".join(f"{c} sigma {s}" for c, s in
                                                       zip(channels, sigma_v))], cols)

    def render(start, name):
        r0 = start.get("r[0,1]", start.get("r[0]"))
        r1 = start.get("r[0,1]", start.get("r[1]"))
        wheels = [{"name": "R", "type": "fixed", "alpha": "-pi/2", "beta": "pi",
                   "l": start["l[0,1]"], "r": r0},
                  {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0,
                   "l": start["l[0,1]"], "r": r1}]
        text = _toml({"name": name, "model": "wheeled",
                      "inputs": {"phi_dot_R": {"log": csv.name},
                                 "phi_dot_L": {"log": csv.name}},
                      "simulation": {"t_end": float(t[-1]), "dt_out": 1.0 / hz},
                      "output": {"animation": False},
                      "fit": {"data": [csv.name], "params": list(names),
                              "segments": segments,
                              "sigma": {c: float(s) for c, s in zip(channels, sigma_v)}}})
        return text.replace("[inputs]", "[robot]\nname = \"oracle_diffdrive\"\n"
                            + "".join("\n[[robot.wheels]]\n" + "".join(
                                f"{k} = {_toml_value(v)}\n" for k, v in w.items())
                                for w in wheels) + "\n[inputs]")

    scn = folder / f"{name}.toml"
    scn.write_text(render(start, name))
    return Log(scn, csv, names, start, t, tuple(channels), sigma_v, clean, y,
               {"phi_dot_R": u[:, 0], "phi_dot_L": u[:, 1]}, render)


BICYCLE_CHANNELS = ("x", "y", "theta", "phi_dot_L", "phi_dot_R", "phi_dot_F")


def bicycle_log(folder, *, truth=None, start=None, T: float = 15.0, hz: float = 10.0,
                seed: int = 0, segments: int | str = "auto", name: str = "bicycle",
                cmd_seed: int = 1, sigma=None, bias=None) -> Log:
    """A bicycle log (speed and steering in; pose and the three wheel speeds out) and its
    scenario; free ``d``, ``b``, ``r`` (default truth 1.1, 0.35, 0.16). ``sigma`` channel →
    noise level over the defaults (0.01 m, 0.005 rad, 0.05 rad/s); ``bias`` channel →
    constant offset added to the measurement."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tr = dict(d=1.1, b=0.35, r=0.16) if truth is None else dict(truth)
    start = {k: v * 1.3 for k, v in tr.items()} if start is None else dict(start)
    sig = dict(zip(BICYCLE_CHANNELS, (0.01, 0.01, 0.005, 0.05, 0.05, 0.05)))
    sig.update(sigma or {})
    sigma = np.array([sig[c] for c in BICYCLE_CHANNELS])
    t = _sample_times(T, hz)
    tc, vals = _phases(bicycle_commands(T, cmd_seed), hz)
    u = hold(tc, vals, t)
    X = integrate_held(bicycle_rhs(tr), np.zeros(3), t, u)
    clean = np.column_stack([X, bicycle_derived(tr, u)[:, 1:]])
    y = _noise(np.random.default_rng(seed), clean, sigma)
    for c, off in (bias or {}).items():
        y[:, BICYCLE_CHANNELS.index(c)] += off
    csv = folder / f"{name}.csv"
    cols = {"t [s]": t, "v [m/s]": u[:, 0], "beta_s [rad]": u[:, 1]}
    units = ("m", "m", "rad", "rad/s", "rad/s", "rad/s")
    cols.update({f"{c} [{un}]": y[:, k] for k, (c, un) in enumerate(zip(BICYCLE_CHANNELS,
                                                                         units))})
    _write_csv(csv, ["independent oracle (numpy/scipy): kinematic bicycle",
                     f"true values: d = {tr['d']} m, b = {tr['b']} m, r = {tr['r']} m",
                     f"noise seed {seed}"], cols)

    def render(start, name):
        return _toml({
            "name": name, "model": "bicycle",
            "params": {k: float(v) for k, v in start.items()},
            "inputs": {"v": {"log": csv.name}, "beta_s": {"log": csv.name}},
            "simulation": {"t_end": float(t[-1]), "dt_out": 1.0 / hz},
            "output": {"animation": False},
            "fit": {"data": [csv.name], "params": ["d", "b", "r"], "segments": segments,
                    "sigma": dict(zip(BICYCLE_CHANNELS, sigma.tolist()))}})

    scn = folder / f"{name}.toml"
    scn.write_text(render(start, name))
    return Log(scn, csv, dict(tr), start, t, BICYCLE_CHANNELS, sigma, clean, y,
               {"v": u[:, 0], "beta_s": u[:, 1]}, render)


SKID_TRUTH = {"m": 50.0, "I": 2.0, "friction.sigma2": 20.0, "friction.Fc": 0.45,
              "friction.Fs": 0.6}
SKID_CHANNELS = ("x", "y", "theta", "vx", "omega")
SKID_SIGMA = {"x": 0.01, "y": 0.01, "theta": 0.005, "vx": 0.02, "omega": 0.02}


def skid_params(values: dict) -> dict:
    """The oracle's flat parameter dict from wmrsim names (``friction.Fc`` → ``Fc``) over
    :data:`SKID_FIXED`."""
    p = dict(SKID_FIXED)
    p.update({k.split(".")[-1]: float(v) for k, v in values.items()})
    return p


def skid_simulate(values: dict, t, u, law: str = "lugre"):
    """The skid-steer's states at ``t`` (n, 5 [+4]) from rest (bristles relaxed)."""
    n = 9 if law == "lugre" else 5
    return integrate_held(skid_rhs(skid_params(values), law), np.zeros(n), t, u,
                          rtol=1e-10, atol=1e-12)


def skid_log(folder, *, truth=None, start=None, T: float = 20.0, hz: float = 20.0,
             seed: int = 0, segments: int | str = "auto", channels=SKID_CHANNELS,
             name: str = "skid",
             free=None, cmd_seed: int = 2, cmd_rate: float = 10.0, bias=None,
             fit_law: str = "lugre", torque_scale: float = 1.0, sigma=None) -> Log:
    """A skid-steer LuGre log (torques in; the ``channels`` out) and its scenario.

    ``truth`` wmrsim name → value over :data:`SKID_TRUTH` (fixed values :data:`SKID_FIXED`,
    written into the scenario as known); ``free`` the free parameters (default the keys of
    SKID_TRUTH); ``start`` their start values (default 30 % off); torque commands updated at
    ``cmd_rate`` Hz (logged at ``hz``); ``bias`` channel → constant offset added to the
    measurement (a sensor bias no model has); ``fit_law`` the law the scenario fits with
    (``"coulomb"`` for the wrong-structure test: ``Fc`` and ``v_eps`` 0.01); ``sigma``
    channel → noise level over :data:`SKID_SIGMA`; ``torque_scale`` multiplies the torques."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tr = dict(SKID_TRUTH)
    tr.update(truth or {})
    free = list(tr) if free is None else list(free)
    start = {k: tr[k] * 1.3 for k in free} if start is None else dict(start)
    sig = dict(SKID_SIGMA)
    sig.update(sigma or {})
    sigma = np.array([sig[c] for c in channels])
    t = _sample_times(T, hz)
    tc, vals = _phases(skid_commands(T, cmd_seed, torque_scale), cmd_rate)
    u = hold(tc, vals, t)
    X = skid_simulate(tr, t, u)
    clean = X[:, [SKID_CHANNELS.index(c) for c in channels]]
    y = _noise(np.random.default_rng(seed), clean, sigma)
    for c, off in (bias or {}).items():
        y[:, channels.index(c)] += off
    csv = folder / f"{name}.csv"
    units = {"x": "m", "y": "m", "theta": "rad", "vx": "m/s", "omega": "rad/s"}
    cols = {"t [s]": t, "tau_left [N m]": u[:, 0], "tau_right [N m]": u[:, 1]}
    cols.update({f"{c} [{units[c]}]": y[:, k] for k, c in enumerate(channels)})
    _write_csv(csv, ["independent oracle (numpy/scipy): skid-steer, LuGre friction per wheel",
                     "true values: " + ", ".join(f"{k} = {v}" for k, v in tr.items()),
                     "fixed: " + ", ".join(f"{k} = {v}" for k, v in SKID_FIXED.items()),
                     f"sampling {hz} Hz, {T} s; torques updated at {cmd_rate} Hz, held",
                     f"noise seed {seed}: " + ", ".join(f"{c} sigma {s}" for c, s in
                                                       zip(channels, sigma))
                     + (f"; bias {bias}" if bias else "")], cols)

    def render(start, name):
        vals0 = dict(tr)
        vals0.update(start)
        body = {k: SKID_FIXED[k] for k in ("r", "c", "a", "b", "x_icr")}
        body.update({k: float(vals0[k]) for k in ("m", "I")})
        if fit_law == "lugre":
            fr = {k: SKID_FIXED[k] for k in ("sigma0", "sigma1", "vs")}
            fr.update({k: float(vals0[f"friction.{k}"]) for k in ("sigma2", "Fc", "Fs")})
        else:
            fr = {"Fc": float(vals0["friction.Fc"]), "v_eps": 0.01}
        body["friction"] = fr
        return _toml({
            "name": name, "model": "skid_steer", "options": {"friction": fit_law},
            "params": body,
            "inputs": {"tau_left": {"log": csv.name}, "tau_right": {"log": csv.name}},
            "simulation": {"t_end": float(t[-1]), "dt_out": 1.0 / hz, "rtol": 1e-8,
                           "atol": 1e-10},
            "output": {"animation": False},
            "fit": {"data": [csv.name], "params": free, "segments": segments,
                    "sigma": {c: float(s) for c, s in zip(channels, sigma)}}})

    scn = folder / f"{name}.toml"
    scn.write_text(render(start, name))
    return Log(scn, csv, {k: tr[k] for k in free}, start, t, tuple(channels), sigma, clean, y,
               {"tau_left": u[:, 0], "tau_right": u[:, 1]}, render)


#: the start of the issue's failing case: 25–45 % off, both ways, valid (Fc < Fs)
ISSUE25_FACTORS = {"m": 1.4, "I": 0.6, "friction.sigma2": 1.4, "friction.Fc": 0.6,
                   "friction.Fs": 1.4}


def issue25_skid_steer_case(folder, *, segments: int = 12, seed: int = 25,
                            factors=None, torque_scale: float = 1.0) -> Log:
    """The issue-25 case: 60 s of a skid-steer with LuGre friction at 100 Hz, pose, forward
    speed and turn rate measured (σ: x, y 0.01 m, θ 0.005 rad, vx 0.02 m/s, ω 0.02 rad/s),
    torques in; free m, I, friction.sigma2, friction.Fc, friction.Fs, started 40 % off
    (:data:`ISSUE25_FACTORS`), ``segments`` shooting segments. Writes
    ``skid_steer_rough.csv`` and ``skid_steer_rough.toml`` into ``folder``; returns the
    :class:`Log` (``log.truth``, ``log.start``). ``torque_scale`` multiplies the torques
    (2: a faster, harder run — speeds to ≈ 1 m/s)."""
    f = ISSUE25_FACTORS if factors is None else factors
    start = {k: SKID_TRUTH[k] * f[k] for k in SKID_TRUTH}
    return skid_log(folder, T=60.0, hz=100.0, seed=seed, segments=segments,
                    name="skid_steer_rough", start=start, torque_scale=torque_scale)


# -- random starts ----------------------------------------------------------------------------
def random_starts(truth: dict, n: int = 20, spread: float = 0.5, seed: int = 0,
                  valid=None) -> list[dict]:
    """``n`` start dicts, each value ``truth · U(1 − spread, 1 + spread)`` (seeded); draws
    that ``valid(start)`` refuses (e.g. Fc > Fs) are drawn again."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        s = {k: v * float(rng.uniform(1 - spread, 1 + spread)) for k, v in truth.items()}
        if valid is None or valid(s):
            out.append(s)
    return out


def skid_valid(s: dict) -> bool:
    """A LuGre start wmrsim accepts: Fc ≤ Fs (positivity holds within ±50 %)."""
    return s.get("friction.Fc", 0) <= s.get("friction.Fs", np.inf)
