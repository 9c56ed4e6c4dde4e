"""Make the sensor log of scenarios/estimation/ (run from the repository root):

    python scenarios/estimation/make_logs.py

``diffdrive_log/`` — one CSV file per sensor of ``diffdrive_encoders_gnss.toml``, as a robot
would log them: ``wheels.csv`` (the encoders' tick counts, ``t [s], ticks_R, ticks_L``) and
``gnss.csv`` (the fixes, ``t [s], x [m], y [m]``), no truth. The robot is the scenario's with
its right wheel 0.25 % larger than the table says (r = 0.0802 m against 0.08 m: a robot is never
its drawing) and the sensors' seeds changed (other noise than a simulated run's), so
``wmrsim estimate diffdrive_encoders_gnss.toml --data scenarios/estimation/diffdrive_log``
filters a log the scenario did not make. Each file's header comments say how it was made.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "src"))

#: The right wheel's radius of the logged robot [m] (the table's: 0.08 m).
R_RIGHT = 0.0802


def write(path: Path, header: list[str], cols: dict, fmt: dict) -> None:
    lines = [f"# {h}" for h in header]
    lines.append(", ".join(cols))
    arr = np.column_stack(list(cols.values()))
    for row in arr:
        lines.append(", ".join(fmt[c].format(v) for c, v in zip(cols, row)))
    path.write_text("\n".join(lines) + "\n")
    print(f"{path.relative_to(HERE)}: {arr.shape[0]} rows, {path.stat().st_size} bytes")


def diffdrive_log() -> None:
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.fit_data import free_params
    from wmrsim.scenario.fit_params import set_values
    from wmrsim.scenario.fit_table import FitSpec
    from wmrsim.sensors.run import simulate_sensors

    scn = load_scenario(HERE / "diffdrive_encoders_gnss.toml")
    free = free_params(scn, ["r[R]"], FitSpec(), "make_logs")
    params = set_values(scn.params, free, np.array([R_RIGHT]))
    sensors = {n: dataclasses.replace(d, seed=d.seed + 100) for n, d in scn.sensors.items()}
    _, streams = simulate_sensors(scn.model, scn.x0, scn.inputs, scn.t_span, params,
                                  sensors=sensors, solver=scn.solver, rtol=scn.rtol,
                                  atol=scn.atol)
    out = HERE / "diffdrive_log"
    out.mkdir(exist_ok=True)
    made = (f"made by scenarios/estimation/make_logs.py from {scn.source.split('/')[-1]}: its "
            f"robot with r[R] = {R_RIGHT} m, sensor seeds + 100")
    enc = streams["wheels"]
    write(out / "wheels.csv", [made, f"wheel encoders, {sensors['wheels'].ticks_per_rev} ticks "
                               f"per revolution at {sensors['wheels'].rate_hz:g} Hz"],
          {"t [s]": enc.t, "ticks_R": enc["ticks_R"], "ticks_L": enc["ticks_L"]},
          {"t [s]": "{:.2f}", "ticks_R": "{:.0f}", "ticks_L": "{:.0f}"})
    g = streams["gnss"]
    write(out / "gnss.csv", [made, f"GNSS fixes at {sensors['gnss'].rate_hz:g} Hz, sigma "
                             f"{sensors['gnss'].sigma:g} m, {g.info['dropped']} lost"],
          {"t [s]": g.t, "x [m]": g["x"], "y [m]": g["y"]},
          {"t [s]": "{:.2f}", "x [m]": "{:.4f}", "y [m]": "{:.4f}"})


if __name__ == "__main__":
    diffdrive_log()
