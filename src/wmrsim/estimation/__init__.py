"""State estimation on the robot's own model: where is the robot, given its sensors?

* :mod:`.model` — :class:`StateSpace`, :func:`state_space`: a wmrsim model discretised over
  one filter interval (RK4), with process noise on its states and inputs
* :mod:`.measurements` — :class:`Measurement` and its builders from :mod:`wmrsim.sensors`
  devices (GNSS, gyro, range–bearing)
* :mod:`.epochs` — :class:`Epochs`, :func:`epochs_from_streams`: the filter's time grid and
  the samples on it
* :mod:`.result` — :class:`Estimate`, :class:`Innovations`
* :mod:`.gaussian` — :func:`ekf`, :func:`ukf` (square-root), :func:`rts`, and their array
  cores for ``jax.vmap``/``jax.grad``
* :mod:`.particle` — :func:`pf`: the particle filter (systematic resampling when the effective
  sample size drops), and its array core
* :mod:`.consistency` — :func:`consistency`: NIS, NEES and whiteness against their χ² bands
* :mod:`.augment` — model parameters as states
* :mod:`.tune` — :func:`tune_noise`: process and sensor noise by the innovations' likelihood
* :mod:`.feedback` — :class:`EstimatedLoop`: a sampled controller on an EKF's estimate

The filter library (cuthbertlib, the ``estimation`` extra) is imported inside the filters
only: importing this package does not load it. See docs/estimation.md.
"""

from __future__ import annotations

from .consistency import consistency
from .epochs import Epochs, epochs_from_streams
from .gaussian import ekf, rts, ukf
from .measurements import (
    Measurement,
    gnss_measurement,
    gyro_measurement,
    measurement_for,
    range_bearing_measurement,
)
from .model import StateSpace, state_space
from .particle import pf
from .result import Estimate, Innovations
from .tune import NoiseFit, tune_noise

__all__ = ["Epochs", "epochs_from_streams", "Measurement", "gnss_measurement",
           "gyro_measurement", "measurement_for", "range_bearing_measurement", "StateSpace",
           "state_space", "Estimate", "Innovations", "ekf", "ukf", "rts", "pf", "consistency",
           "tune_noise", "NoiseFit"]
