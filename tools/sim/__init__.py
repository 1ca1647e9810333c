"""The trajectory and sensor simulator (``alphanav sim``): truth plus angular-accelerometer, accelerometer, gyro
and GPS data with realistic errors, as estimator samples, CAN logs, tlogs, or live on a bus and a UDP link.

Library use::

    from alphanav.tools.sim import simulate, Start
    r = simulate("car-figure8", duration_s=60.0, seed=1, grade="ideal", start=Start(lat_deg=45.0))
    for sample in r.samples():          # estimator.samples objects, in time order
        ...
    r.truth.lat, r.truth.v_eb_n, r.truth.q_nb, r.truth.alpha_ib_b   # the truth at the IMU epochs

Modules: :mod:`.jet` (exact derivatives), :mod:`.curves` (curve terms), :mod:`.kinematics` (truth and ideal
sensors on WGS84), :mod:`.scenarios` and :mod:`.scenario_file` (named and file scenarios), :mod:`.errors` and
:mod:`.presets` (error models and grades), :mod:`.imu_model` and :mod:`.gps_model` (applying them),
:mod:`.simulate` (runs and results, the time base), :mod:`.can_out`, :mod:`.mavlink_out`, :mod:`.truth_file`,
:mod:`.files` (writers), :mod:`.live` (real-time sending). The command is :mod:`alphanav.tools.sim_cli`, beside
this package (so that its ``--help`` does not import numpy).
"""

from __future__ import annotations

from .errors import (
    AccelErrors,
    AngularAccelErrors,
    GpsErrors,
    GyroErrors,
    ImuTiming,
    SensorErrors,
    errors_with_overrides,
)
from .kinematics import Motion, Start, Trajectory, Truth
from .presets import GRADES, grade_errors
from .scenarios import SCENARIOS, Scenario, describe_scenarios, get_scenario
from .simulate import SimConfig, SimResult, Simulator, simulate

__all__ = [
    "GRADES",
    "SCENARIOS",
    "AccelErrors",
    "AngularAccelErrors",
    "GpsErrors",
    "GyroErrors",
    "ImuTiming",
    "Motion",
    "Scenario",
    "SensorErrors",
    "SimConfig",
    "SimResult",
    "Simulator",
    "Start",
    "Trajectory",
    "Truth",
    "describe_scenarios",
    "errors_with_overrides",
    "get_scenario",
    "grade_errors",
    "simulate",
]
