"""The built-in demo (``alphanav run`` with no configuration anywhere): a simulated drone race, live.

The simulator's ``drone-race`` (31 m/s laps of an 80 m oval, banked 2.5 g turns, shaking, a flip every 4 s:
up to about 430 rad/s^2 and 31 rad/s) is sent in real time by :class:`tools.sim.live.LiveSender` from this
process: the IMU (angular accelerometers, accelerometers, gyros) as alphanav.dbc frames onto a python-can
``virtual`` bus (in-process only, which is why the sender runs here), the GPS as MAVLink HIL_GPS packets (NED
velocity) over UDP on loopback. The daemon reads both like any other configuration: a CAN source and a MAVLink
source, AAINS, Zenoh as a peer on loopback (``tcp/127.0.0.1:7447``, or a free port when that one is taken).

Choices, and why:

- Sensors: the ``industrial`` grade (ADIS16465-class IMU, ZED-F9P-class GNSS) with the gyro's bias, scale
  factor and misalignment errors removed: this project's AAINS has no gyro error states yet (docs/estimator.md, "left
  for later"), and with them the gyro updates are rejected in every flip. The gyros' range (500 deg/s) is kept, so
  they saturate in the flips (counted ``bad_status`` rejections); AAINS carries the rate through on the angular
  accelerometers meanwhile, the point of the architecture.
- Initial state: the race starts at full speed in a 2.5 g turn, where levelling on the specific force cannot
  work (it assumes rest); the demo knows its truth, so the estimator starts from the simulated state 1 ms
  before the first sample, with the configured initial uncertainties. A vehicle levels at rest instead.
- Noise settings from :mod:`tools.sim.tuning` (the simulated densities and bias spreads).
- GFINS (``alphanav run --demo --demo-mode GFINS``): instead of the triads, six accelerometers on the faces of a
  0.2 m cube (``cube_6(0.1)``, each of the industrial grade) in alphanav.dbc's accelerometer-array layout, no
  gyro; the estimator runs on its numpy path (the compiled kernel has no array input). Not the paper's
  12-accelerometer array with 1 m arms: in the race's 31 rad/s flips its outer accelerometers would see
  ``omega^2 rho`` = 960 m/s^2, beyond the layout's 167 m/s^2 (every such epoch rejected as over-range); on the
  cube the largest is 62.5 m/s^2, within the industrial accelerometer's 8 g. The estimator's accelerometer range
  check is off in GFINS (it would apply to the derived specific force): the array's header carries each
  accelerometer's over-range. A gyro-free INS in this race is poor (the derived angular-acceleration bias of 2 mg
  turn-on accelerometers is 0.14 rad/s^2, 1 sigma): the demo shows it running, not competing with AAINS.
- Both sources are timed on the simulator's clock (CAN ``time_policy = "sensor"``, MAVLink ``offset_s = 0``):
  one clock, stated with ``pipeline.sensor_clocks_shared``.

The ``dronecan-gps`` variant (``alphanav run --demo dronecan-gps``) replaces the MAVLink GPS with a DroneCAN GNSS
receiver on the same CAN bus as the IMU, as on a drone: node 30 sends ``uavcan.equipment.gnss.Fix2``,
``uavcan.equipment.gnss.Auxiliary`` and a NodeStatus every second, serialized and framed by the ``dronecan`` library
(:class:`tools.sim.dronecan_out.DroneCanEncoder`) and sent by the same sender as the IMU frames, on its schedule.
A second CAN source reads the bus as DroneCAN (``protocol = "dronecan"``, the fixes of node 30 only, kernel filters:
Fix2 and NodeStatus reach it, the Auxiliary does not), its Fix2 ``timestamp`` on the simulator's clock
(``time_policy = "sensor"``, ``time_offset_s`` taking off the node's boot offset). Not a ``dronecan`` node object:
the library's python-can driver would receive every IMU frame of the bus as well (4,000 a second, queued without
bound on a virtual bus, each parsed by the library in Python), and it sends on its own thread, unscheduled.
"""

from __future__ import annotations

import dataclasses
import errno
import math
import os
import socket
from typing import TYPE_CHECKING, Any

import numpy as np

from alphanav.bridge.publisher import PublisherConfig
from alphanav.bridge.ros2.publisher import RosConfig
from alphanav.bridge.session import SessionConfig
from alphanav.drivers.can.config import ALPHANAV_SIGNALS, BusConfig, CanConfig, SignalMap, alphanav_array_map
from alphanav.drivers.dronecan.config import DroneCanConfig, InputMap
from alphanav.drivers.dronecan.types import FIX2, NODE_STATUS
from alphanav.drivers.mavlink.config import GpsConfig, LinkConfig, MavlinkConfig, TimeConfig
from alphanav.drivers.mavlink.odometry import OdometryOutConfig
from alphanav.estimator import earth
from alphanav.estimator.accel_array import ArrayConfig, cube_6
from alphanav.estimator.config import EstimatorConfig, InitConfig, LimitsConfig
from alphanav.estimator.indices import DP
from alphanav.estimator.navigator import InitialState
from alphanav.estimator.state import Mode, NavState
from alphanav.tools.sim import Simulator
from alphanav.tools.sim.errors import SensorErrors
from alphanav.tools.sim.kinematics import Trajectory
from alphanav.tools.sim.presets import grade_errors
from alphanav.tools.sim.tuning import init_config, noise_config

from . import DEMO_VARIANTS
from .config import DaemonConfig, PipelineConfig

if TYPE_CHECKING:
    import can

SCENARIO = "drone-race"
VEHICLE = "demo"
CAN_SOURCE, MAVLINK_SOURCE, DRONECAN_SOURCE = "demo-can", "demo-mavlink", "demo-dronecan"
VARIANTS = DEMO_VARIANTS
DEFAULT_PORT = 7447
#: Length of the simulated race when no --duration is given, s (then the demo ends by itself).
DEFAULT_RACE_S = 3600.0
RATE_HZ = 1000.0
SEED = 1
#: The demo's modes: the default, and the gyro-free one with :data:`DEMO_ARRAY`.
DEMO_MODES = ("AAINS", "GFINS")
#: The accelerometer array of the GFINS demo (module docstring: why not the paper's 1 m arms).
DEMO_ARRAY: ArrayConfig = cube_6(0.1)


def demo_errors() -> SensorErrors:
    """The industrial grade without the gyro errors AAINS cannot estimate yet (see the module docstring)."""
    e = grade_errors("industrial")
    gyro = dataclasses.replace(
        e.gyro,
        bias_turn_on_std_dph=0.0,
        bias_gauss_markov_std_dph=0.0,
        bias_gauss_markov_tau_s=0.0,
        scale_factor_std_ppm=0.0,
        misalignment_std_mrad=0.0,
    )
    return dataclasses.replace(e, gyro=gyro)


def estimator_config(
    errors: SensorErrors, *, rate_hz: float = RATE_HZ, aligned: bool = True, mode: Mode = Mode.AAINS
) -> EstimatorConfig:
    """AAINS (or ``mode``; GFINS on :data:`DEMO_ARRAY`) with the noise of ``errors``: small initial uncertainties
    when started from a known state, else levelling at the start with an unknown start velocity (10 m/s, 1 sigma:
    a GPS without velocity, such as GPS_RAW_INT, gives the estimator none to start from, and a simulated run
    starts in motion)."""
    base = (
        InitConfig(
            position_std_m=1.0, velocity_std_mps=0.1, level_std_deg=0.2, heading_std_deg=1.0, angular_rate_std_rps=0.01
        )
        if aligned
        else InitConfig(velocity_std_mps=10.0)
    )
    si = errors.accel.to_si(), errors.angular_accel.to_si()
    return EstimatorConfig(
        mode=mode,
        noise=noise_config(errors, rate_hz),
        init=init_config(errors, base),
        limits=LimitsConfig(
            accel_range_mps2=0.0 if mode is Mode.GFINS else si[0].range, angular_accel_range_rps2=si[1].range
        ),
        accel_array=DEMO_ARRAY if mode is Mode.GFINS else None,
    )


def imu_signals(*, gyro_max_time_jump_s: float | None = None, epoch_timeout_s: float | None = None) -> SignalMap:
    """alphanav.dbc's IMU triads, without its GPS frames.

    ``gyro_max_time_jump_s``: the CAN driver measures a time jump from the last epoch it accepted, and epochs
    rejected for their values (a saturated gyro's ``bad_status``) do not count; the demo's gyros saturate for up
    to 0.3 s in a flip, longer than the default 0.25 s, so the demo allows more.

    ``epoch_timeout_s``: the demo's simulator sends from a thread of the daemon's own process onto a virtual bus,
    which stamps a frame when it is sent; on a loaded machine that thread can stall inside an epoch for longer
    than the default 50 ms, which a sensor sending its frames back to back never does.
    """
    a = dataclasses.replace(ALPHANAV_SIGNALS, gps=None)
    if epoch_timeout_s is not None:
        a = a.with_triads(epoch_timeout_s=epoch_timeout_s)
    if a.angular_rate is not None and gyro_max_time_jump_s is not None:
        a = dataclasses.replace(
            a, angular_rate=dataclasses.replace(a.angular_rate, max_time_jump_s=gyro_max_time_jump_s)
        )
    return a


def gps_config(errors: SensorErrors, message: str) -> GpsConfig:
    """The simulated receiver: HIL_GPS carries no accuracies, so they come from the simulated noise."""
    g = errors.gps
    return GpsConfig(
        message=message,
        lever_arm_b=tuple(g.lever_arm_b_m),  # type: ignore[arg-type]
        pos_std_ne_m=max(g.position_noise_ne_m, 0.01),
        pos_std_d_m=max(g.position_noise_d_m, 0.01),
        vel_std_mps=max(g.velocity_noise_mps, 0.01),
    )


def free_port(kind: int, preferred: int = 0) -> int:
    """``preferred`` if it is free on 127.0.0.1 (TCP or UDP by ``kind``), else a port the kernel picks."""
    for port in (preferred, 0) if preferred else (0,):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:
                    continue
                raise
            return int(s.getsockname()[1])
    raise OSError("no free port")  # pragma: no cover (the kernel always has one)


class Demo:
    """The demo's simulator, sender and configuration.

    Parameters
    ----------
    race_s : float
        Length of the simulated race, s.
    listen : str or None
        Zenoh endpoint to listen on (default ``tcp/127.0.0.1:7447``, or a free port when that one is taken).
    scenario : str
        The simulator's scenario (the drone race; the link-fault scenarios drive the gentler ``car-figure8``).
    variant : str
        One of :data:`VARIANTS`: the GPS as MAVLink HIL_GPS over UDP (default) or as a DroneCAN node on the CAN bus.
    outputs : bool
        Also every consumer output (``alphanav run --demo --outputs``): the ROS 2 topics on the demo's own Zenoh
        session (domain 0; ``alphanav echo --ros --connect <listen>`` shows them) and MAVLink ODOMETRY to
        ``udpout:127.0.0.1:14540``.
    mode : str
        ``"AAINS"`` (the triads) or ``"GFINS"`` (the accelerometer array :data:`DEMO_ARRAY`, no gyro).
    """

    def __init__(
        self,
        *,
        race_s: float = DEFAULT_RACE_S,
        listen: str | None = None,
        scenario: str = SCENARIO,
        variant: str = VARIANTS[0],
        outputs: bool = False,
        mode: str = "AAINS",
    ) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"demo variant {variant!r}: one of {', '.join(VARIANTS)}")
        self.variant = variant
        self.dronecan = variant == "dronecan-gps"
        if mode not in DEMO_MODES:
            raise ValueError(f"demo mode {mode!r}: expected one of {', '.join(DEMO_MODES)}")
        self.mode = Mode(mode)
        self.outputs = outputs
        self.errors = demo_errors()
        self.simulator = Simulator(scenario, duration_s=race_s, seed=SEED, errors=self.errors, rate_hz=RATE_HZ)
        self.race_s = race_s
        self.trajectory = Trajectory(self.simulator.scenario.motion, self.simulator.config.start)
        self.listen = listen or f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM, DEFAULT_PORT)}"
        self.udp_port = free_port(socket.SOCK_DGRAM)
        self.can_channel = f"alphanav-demo-{os.getpid()}"
        self.sender: Any = None
        #: Data type ids the DroneCAN source reads (its kernel filters pass them).
        self._dronecan_read: frozenset[int] = frozenset()
        if self.dronecan:
            from alphanav.drivers.dronecan.types import message_type

            self._dronecan_read = frozenset(message_type(m).data_type_id for m in (FIX2, NODE_STATUS))

    def config(self) -> DaemonConfig:
        """The daemon configuration of the demo."""
        if self.mode is Mode.GFINS:  # the array alone on the bus (ArrayMap's epoch_timeout_s as the triads' below)
            array = dataclasses.replace(alphanav_array_map(len(DEMO_ARRAY.positions_b_m)), epoch_timeout_s=0.2)
            signals = SignalMap(accel_array=array)
        else:
            signals = imu_signals(gyro_max_time_jump_s=1.0, epoch_timeout_s=0.2)  # below the counter's 0.256 s wrap
        can = CanConfig(
            source=CAN_SOURCE,
            signals=signals,
            time_policy="sensor",
            bus=BusConfig(interface="virtual", channel=self.can_channel, kernel_filters=True),
        )
        mav = MavlinkConfig(
            name=MAVLINK_SOURCE,
            link=LinkConfig(
                url=f"udpin:127.0.0.1:{self.udp_port}", heartbeat_interval_s=None, timesync_interval_s=None
            ),
            imus=(),
            angular_accels=(),
            gps=(gps_config(self.errors, "HIL_GPS"),),
            time=TimeConfig(offset_s=0.0),
        )
        return DaemonConfig(
            # dronecan-gps: the GPS from a DroneCAN node on the IMU's bus, no MAVLink source
            can=(can, self.dronecan_config()) if self.dronecan else (can,),
            mavlink=() if self.dronecan else (mav,),
            estimator=estimator_config(self.errors, mode=self.mode),
            zenoh=SessionConfig(mode="peer", listen=(self.listen,), connect=(), multicast_scouting=False),
            output=PublisherConfig(vehicle=VEHICLE),
            pipeline=PipelineConfig(sensor_clocks_shared=True),
            ros2=RosConfig(enabled=True, session="shared") if self.outputs else RosConfig(),
            mavlink_out=self.mavlink_out(),
        )

    def dronecan_config(self) -> DroneCanConfig:
        """The ``dronecan-gps`` variant's GNSS source: the fixes of the simulated receiver's node, on the bus of
        the IMU."""
        from alphanav.tools.sim.dronecan_out import GNSS_NODE, NODE_CLOCK_OFFSET_US

        return DroneCanConfig(
            source=DRONECAN_SOURCE,
            bus=BusConfig(interface="virtual", channel=self.can_channel, kernel_filters=True),
            gps=InputMap(message=FIX2, node_id=GNSS_NODE),
            specific_force=None,
            angular_rate=None,
            angular_acceleration=None,
            time_policy="sensor",
            time_offset_s=-NODE_CLOCK_OFFSET_US * 1e-6,  # the node's clock runs ahead of the simulation's
            lever_arm_b=tuple(self.errors.gps.lever_arm_b_m),  # type: ignore[arg-type]
        )

    def reader_of(self, frame: can.Message) -> str:
        """Which of the demo's CAN sources reads ``frame`` (each passes only its frames: kernel filters)."""
        if not frame.is_extended_id:
            return CAN_SOURCE  # alphanav.dbc's IMU frames (11-bit identifiers)
        dtid = (frame.arbitration_id >> 8) & 0xFFFF
        return DRONECAN_SOURCE if dtid in self._dronecan_read else "-"  # "-": the Auxiliary, read by none

    def mavlink_out(self) -> OdometryOutConfig:
        """With ``outputs``: ODOMETRY to ``udpout:127.0.0.1:14540`` (PX4 SITL's offboard port), sent on the host
        clock until an autopilot answers TIMESYNC, so that a listener without TIMESYNC sees the messages too."""
        if not self.outputs:
            return OdometryOutConfig()
        return OdometryOutConfig(enabled=True, require_timesync=False)

    def initial_state(self) -> InitialState:
        """The simulated state one IMU period before the first sample, the true sensor inputs with it."""
        t0 = -1.0 / RATE_HZ
        tr = self.trajectory.evaluate(np.array([t0]))

        def v3(a: np.ndarray) -> tuple[float, float, float]:
            x, y, z = a[0].tolist()
            return (x, y, z)

        w, x, y, z = tr.q_nb[0].tolist()
        return InitialState(
            time=t0,
            lat=float(tr.lat[0]),
            lon=float(tr.lon[0]),
            height=float(tr.h[0]),
            v_eb_n=v3(tr.v_eb_n),
            q_nb=(w, x, y, z),
            omega_ib_b=v3(tr.omega_ib_b),
            f_ib_b=v3(tr.f_ib_b),
            alpha_ib_b=v3(tr.alpha_ib_b),
            omega_gyro_b=v3(tr.omega_ib_b),
        )

    def can_encoder(self) -> Any:
        """The sender's CAN encoder: the IMU triads (AAINS) or the accelerometer array (GFINS), without the GPS."""
        from alphanav.estimator.accel_array import AccelArray
        from alphanav.tools.sim.accel_array import ArraySimulator
        from alphanav.tools.sim.can_out import CanEncoder

        if self.mode is Mode.GFINS:  # each accelerometer of the triad's grade, from its own seeded streams
            asim = ArraySimulator(AccelArray(DEMO_ARRAY), self.errors.accel.to_si(), SEED, RATE_HZ)
            return CanEncoder(include_gps=False, include_triads=False, array=asim)
        return CanEncoder(include_gps=False)

    def start_sender(self) -> None:
        """Start sending (after the daemon's sources are open: a virtual bus delivers only to open buses)."""
        from alphanav.tools.sim.live import CanLink, Frames, LiveSender, UdpLink
        from alphanav.tools.sim.mavlink_out import MavlinkEncoder

        if self.dronecan:
            from alphanav.tools.sim.dronecan_out import DroneCanEncoder

            self.sender = LiveSender(
                self.simulator,
                can_link=CanLink(interface="virtual", channel=self.can_channel, scheduled_stamps=True),
                can_encoder=Frames(self.can_encoder(), DroneCanEncoder(include_imu=False, auxiliary=True)),
                # two sources read the bus, each only its frames: the frames are counted by the one that reads them
                # (main._work_off waits for each to have read its count)
                can_key=self.reader_of,
                chunk_s=0.1,
            ).start()
            return
        self.sender = LiveSender(
            self.simulator,
            # frames stamped when due, as a sensor on a real bus is: the simulation shares the daemon's process,
            # and its thread held up (the GIL, a chunk being computed) is not the sensor being late
            can_link=CanLink(interface="virtual", channel=self.can_channel, scheduled_stamps=True),
            udp=UdpLink(host="127.0.0.1", port=self.udp_port),
            # the IMU only on the bus (the GPS goes as HIL_GPS): every frame sent is one the CAN source reads,
            # which is how the end of a race knows the sources have read it all (main._work_off)
            can_encoder=self.can_encoder(),
            mavlink_encoder=MavlinkEncoder(gps_message="HIL_GPS", include_imu=False),
            chunk_s=0.1,  # simulate a little at a time: each chunk holds the interpreter while it is computed
        ).start()

    @property
    def ended(self) -> bool:
        """The race is over (or the sender failed: see :attr:`sender_error`)."""
        return self.sender is not None and not self.sender.running

    @property
    def sender_error(self) -> BaseException | None:
        return None if self.sender is None else self.sender.error

    def sent(self) -> dict[str, int]:
        """Frames and packets the sender has sent so far, by the name of the daemon's source that reads them."""
        if self.sender is None:
            return {}
        if self.dronecan:
            by = self.sender.sent_can_by
            return {CAN_SOURCE: by.get(CAN_SOURCE, 0), DRONECAN_SOURCE: by.get(DRONECAN_SOURCE, 0)}
        return {CAN_SOURCE: self.sender.sent_can, MAVLINK_SOURCE: self.sender.sent_mavlink}

    def stop(self) -> None:
        if self.sender is not None:
            self.sender.stop()

    def errors_of(self, state: NavState) -> dict[str, float]:
        """The state against the simulated truth at its time: position (m), its 3-sigma, velocity (m/s),
        attitude (deg)."""
        tr = self.trajectory.evaluate(np.array([state.time]))
        dp = earth.ned_offset(float(tr.lat[0]), float(tr.lon[0]), float(tr.h[0]), state.lat, state.lon, state.height)
        sd = np.array(state.std[DP])
        dv = np.array(state.v_eb_n) - tr.v_eb_n[0]
        q, qt = np.array(state.q_nb), tr.q_nb[0]
        dot = abs(float(np.dot(q, qt)))  # cos of half the rotation between them
        return {
            "position_m": float(np.linalg.norm(dp)),
            "position_3sigma_m": float(3.0 * np.linalg.norm(sd)),
            "velocity_mps": float(np.linalg.norm(dv)),
            "attitude_deg": math.degrees(2.0 * math.acos(min(1.0, dot))),
        }

    def echo_command(self) -> str:
        """How to watch the demo's states from another terminal."""
        return f"alphanav echo --vehicle {VEHICLE} --no-multicast-scouting --connect {self.listen}"
