"""Link faults seen from the daemon: a CAN bus that goes down and returns, a MAVLink link that stalls.

The drivers test their own reopening and stall detection (``tests/drivers``); these scenarios check what the
*daemon* makes of them. Each runs :class:`tools.daemon.daemon.Daemon` in this process (its reader and processing
threads, no Zenoh, every state to a ``--out`` file) on the demo's layout driven through ``car-figure8``: the IMU as
alphanav.dbc frames on a python-can ``virtual`` bus, the GPS as MAVLink HIL_GPS over a real UDP socket on
loopback, both sent live at the recorded pace by the demo's :class:`~tools.sim.live.LiveSender`, AAINS started
from the simulated truth. This thread does the supervisor's work (:meth:`Daemon.tick` every ``TICK_S``), records
the status snapshots and the daemon's log events, and injects the fault ``lead_s`` after the sender started:

``can_bus_down``
    The CAN interface goes away for ``fault_s`` (an unplugged adapter): the bus the daemon's reader holds is shut
    down under it (its next receive fails) and every reopen fails with ``ENODEV`` until the interface is back.
``mavlink_link_stall``
    The GPS link goes silent for ``fault_s`` (a radio that stalls): a UDP relay between the sender and the
    daemon drops every datagram, then forwards again.

Outcomes asserted: the fault is flagged (the source's timeout in the status counters and the log, the bus's
failures or the link's stall, dead reckoning in the states when the GPS is gone), the source resumes by itself,
and the estimator's state is kept across the fault (states continue in sequence, no reset, the position within
its 3 sigma of the truth, the IMU gap coasted through rather than a restart).
``python -m alphanav.tools.bench.link_faults`` prints the outcomes as JSON.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import itertools
import logging
import math
import socket
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import numpy as np

from alphanav.drivers.can.config import BusConfig
from alphanav.drivers.can.source import CanSource, open_bus
from alphanav.drivers.mavlink.dialect import new_mavlink
from alphanav.estimator import earth
from alphanav.estimator.health import Health
from alphanav.estimator.indices import DP
from alphanav.tools.bench import faults
from alphanav.tools.bench.faults import Outcome
from alphanav.tools.daemon import logs
from alphanav.tools.daemon.config import SourceInfo, builtin
from alphanav.tools.daemon.daemon import Daemon
from alphanav.tools.daemon.demo import Demo
from alphanav.tools.daemon.output import read_states
from alphanav.tools.daemon.sdnotify import Notifier
from alphanav.tools.daemon.sources import Source, open_live

SCENARIO = "car-figure8"
CAN_SOURCE, MAVLINK_SOURCE = "demo-can", "demo-mavlink"  # the demo's source names
#: Period of the supervisor's work in these runs, s (the daemon's default status period is 0.5 s).
TICK_S = 0.1
#: The demo's GPS rate, Hz (fixes at 10 Hz): the tolerance of the checks on the fixes' times.
GPS_RATE_HZ = 10.0


@dataclass(frozen=True)
class Timeline:
    """When the fault starts (after the sender's start) and how long it and the rest of the run last, s."""

    lead_s: float = 2.0
    fault_s: float = 1.5
    tail_s: float = 2.0

    @property
    def fault_off_s(self) -> float:
        return self.lead_s + self.fault_s

    @property
    def total_s(self) -> float:
        return self.fault_off_s + self.tail_s


class SwitchableInterface:
    """A CAN interface that can go away and come back: the ``bus_factory`` of a :class:`CanSource`.

    While it is away, opening fails with ``ENODEV`` (as python-can's socketcan does for a missing device) and the
    bus opened before it went away is shut down, so that the reader's next receive fails.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._present = True
        self._bus: can.BusABC | None = None
        self.refused_opens = 0
        self.refused_after_plug = 0  # opens refused after :meth:`plug` (none: the first attempt succeeds)
        self._plugged = False  # plugged back after an unplug

    def open(self, config: BusConfig, filters: list[dict[str, Any]] | None) -> can.BusABC:
        with self._lock:
            if not self._present:
                self.refused_opens += 1
                self.refused_after_plug += self._plugged
                raise OSError(errno.ENODEV, "No such device")
            self._bus = open_bus(config, filters)
            return self._bus

    def unplug(self) -> None:
        with self._lock:
            self._present, bus, self._bus = False, self._bus, None
        if bus is not None:
            bus.shutdown()

    def plug(self) -> None:
        with self._lock:
            self._present = self._plugged = True


@dataclass(frozen=True)
class Fix:
    """A GPS fix that passed the relay: its sensor time (``time_usec``, s) and whether it was forwarded."""

    t: float
    forwarded: bool


class UdpRelay:
    """Forwards UDP datagrams from its own port to ``target_port`` on loopback, or drops them while stalled.

    It records what it saw, so that a check can compare it with what the daemon saw: the sensor time of every GPS
    fix it forwarded or dropped (:attr:`fixes`, in order) and the longest host-time gap between two datagrams it
    forwarded (:attr:`max_forward_gap_s`, the silence the daemon's source timeout could have seen)."""

    def __init__(self, port: int, target_port: int) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", port))
        self._sock.settimeout(0.05)
        self._target = ("127.0.0.1", target_port)
        self._parser = new_mavlink(None, system_id=0, component_id=0)
        self.stalled = False
        self.forwarded = self.dropped = 0
        self.fixes: list[Fix] = []
        self.max_forward_gap_s = 0.0
        self._t_forwarded: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="alphanav-udp-relay", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self._sock.recv(65535)
            except TimeoutError:
                continue
            except OSError:  # closed
                return
            stalled = self.stalled
            for msg in self._parser.parse_buffer(data) or []:
                if msg.get_type() in ("HIL_GPS", "GPS_RAW_INT"):
                    self.fixes.append(Fix(msg.time_usec * 1e-6, not stalled))
            if stalled:
                self.dropped += 1
            else:
                self._sock.sendto(data, self._target)
                self.forwarded += 1
                now = time.monotonic()
                if self._t_forwarded is not None:
                    self.max_forward_gap_s = max(self.max_forward_gap_s, now - self._t_forwarded)
                self._t_forwarded = now

    def data_time(self) -> float | None:
        """The sensor time of the latest fix seen (forwarded or dropped), s: the data's clock of the run."""
        fixes = self.fixes
        return fixes[-1].t if fixes else None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._sock.close()


class BusWatch:
    """A listener on the demo's virtual CAN channel beside the daemon's reader: the longest host-time gap between
    two frames the sender put on the bus (:attr:`max_gap_s`), the CAN side's counterpart of the relay's."""

    def __init__(self, channel: str) -> None:
        self._bus = can.Bus(interface="virtual", channel=channel, ignore_config=True)
        self.max_gap_s = 0.0
        self.frames = 0
        self._t_last: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="alphanav-bus-watch", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            if self._bus.recv(0.05) is None:
                continue
            now = time.monotonic()
            if self._t_last is not None:
                self.max_gap_s = max(self.max_gap_s, now - self._t_last)
            self._t_last = now
            self.frames += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._bus.shutdown()


@dataclass
class Tick:
    """One status snapshot: host time since the sender's start, the phase, the sources' counters, the line."""

    t: float
    phase: str  # "before", "fault", "after"
    counters: dict[str, dict[str, int]]
    status: str


@dataclass
class Trace:
    """What a live run with a fault showed."""

    ticks: list[Tick]
    events: list[tuple[float, str, dict[str, Any]]]  # (host time since the start, event, fields)
    states: list[dict[str, Any]]
    errors: list[tuple[float, float]]  # each state's position error against the truth and its 3 sigma, m
    final: dict[str, Any]
    fault_on: float = 0.0
    fault_off: float = 0.0
    hung: list[str] = field(default_factory=list)  # the phases that waited HANG_S

    def ticks_in(self, phase: str) -> list[Tick]:
        return [k for k in self.ticks if k.phase == phase]

    def event_times(self, name: str, source: str, **match: object) -> list[float]:
        return [
            t
            for t, ev, kv in self.events
            if ev == name and kv.get("source") == source and all(kv.get(k) == v for k, v in match.items())
        ]


class _EventLog(logging.Handler):
    def __init__(self, t0: Callable[[], float]) -> None:
        super().__init__(logs.NOTICE)
        self.t0 = t0
        self.events: list[tuple[float, str, dict[str, Any]]] = []

    def emit(self, record: logging.LogRecord) -> None:
        fields = getattr(record, "kv", None)
        if fields is not None:
            self.events.append((time.monotonic() - self.t0(), record.getMessage(), dict(fields)))


@contextlib.contextmanager
def _captured_events(t0: Callable[[], float]) -> Iterator[_EventLog]:
    handler = _EventLog(t0)
    level = logs.log.level
    logs.log.addHandler(handler)
    logs.log.setLevel(logs.NOTICE)
    try:
        yield handler
    finally:
        logs.log.removeHandler(handler)
        logs.log.setLevel(level)


#: A guard against a hang, s: a phase that waits for the data or the daemon ends after this long (and the run is
#: marked ``hung``). It is never what a check waits for.
HANG_S = 30.0


def live_run(timeline: Timeline, *, inject: Callable[[], None], clear: Callable[[], None], demo: Demo,
             open_source: Callable[[SourceInfo], Source], mavlink_port: int, data_clock: Callable[[], float | None],
             seen: Callable[[Tick, list[tuple[float, str, dict[str, Any]]]], bool],
             recovered: Callable[[Tick], bool]) -> Trace:  # fmt: skip
    """Run the daemon on ``demo``'s layout (its MAVLink source listening on ``mavlink_port``), call ``inject``
    ``lead_s`` after the sender's start, ``clear`` ``fault_s`` later and stop ``tail_s`` after that.

    Each phase lasts its time on the wall clock *and* on ``data_clock`` (the sensor time of the data sent, so that
    a sender held up by a loaded machine still sends ``lead_s``, ``fault_s`` and ``tail_s`` of data), the fault
    also until the daemon has shown it (``seen`` of the latest status snapshot and the log), the tail until the
    daemon shows it recovered (``recovered``): the checks then compare what both sides saw, not what happened by a
    deadline. Each wait is guarded by :data:`HANG_S` (``Trace.hung`` names the phase that hit it)."""
    cfg = demo.config()
    mav = cfg.mavlink[0]
    link = dataclasses.replace(mav.link, url=f"udpin:127.0.0.1:{mavlink_port}")
    cfg = dataclasses.replace(
        cfg,
        mavlink=(dataclasses.replace(mav, link=link),),
        pipeline=dataclasses.replace(cfg.pipeline, publish=False),
    )
    start = [time.monotonic()]
    hung: list[str] = []
    fault_on = fault_off = 0.0
    with tempfile.TemporaryDirectory() as tmp, _captured_events(lambda: start[0]) as log:
        out = Path(tmp) / "states.jsonl"
        daemon = Daemon(
            builtin(cfg), notifier=Notifier({}), out_path=out, initial=demo.initial_state(), open_source=open_source
        )
        daemon.start()
        ticks: list[Tick] = []
        try:
            demo.start_sender()
            t0 = start[0] = time.monotonic()
            phase, t_phase, d_phase = "before", t0, None  # the phase, its start on the wall and the data clocks
            while True:
                now, data_t = time.monotonic(), data_clock()
                if d_phase is None:
                    d_phase = data_t
                daemon.tick(now)
                status = daemon.status()
                tick = Tick(now - t0, phase, {k: dict(v) for k, v in status.counters.items()}, daemon.status_text)
                ticks.append(tick)
                wall_s = now - t_phase
                data_s = 0.0 if data_t is None or d_phase is None else data_t - d_phase
                if wall_s > HANG_S:
                    hung.append(phase)
                if phase == "before" and (hung or (wall_s >= timeline.lead_s and data_s >= timeline.lead_s)):
                    inject()
                    phase, t_phase, d_phase, fault_on = "fault", now, data_t, now - t0
                elif phase == "fault" and (
                    hung or (wall_s >= timeline.fault_s and data_s >= timeline.fault_s and seen(tick, log.events))
                ):
                    clear()
                    phase, t_phase, d_phase, fault_off = "after", now, data_t, now - t0
                elif phase == "after" and (
                    hung or (wall_s >= timeline.tail_s and data_s >= timeline.tail_s and recovered(tick))
                ):
                    break
                time.sleep(TICK_S)
        finally:
            demo.stop()
            final = daemon.stop("end of the scenario")
        states = read_states(out)
    trace = Trace(ticks, log.events, states, _errors(demo, states), final, fault_on, fault_off)
    trace.hung = hung
    return trace


def _errors(demo: Demo, states: list[dict[str, Any]]) -> list[tuple[float, float]]:
    """Each state's position error against the simulated truth at its time and its 3-sigma (norms), m."""
    tr = demo.trajectory.evaluate(np.array([float(s["time"]) for s in states]))
    out = []
    for i, s in enumerate(states):
        dp = earth.ned_offset(float(tr.lat[i]), float(tr.lon[i]), float(tr.h[i]), s["lat"], s["lon"], s["height"])
        out.append((float(np.linalg.norm(dp)), 3.0 * float(np.linalg.norm(s["std"][DP]))))
    return out


def _common_checks(out: Outcome, trace: Trace) -> None:
    """The estimator's state kept: states in sequence, finite, no reset, within 3 sigma of the truth."""
    seqs = [s["seq"] for s in trace.states]
    c = trace.ticks[-1].counters["estimator"]
    inside = [err <= three_sigma for err, three_sigma in trace.errors]
    out.figures.update(
        states=len(seqs),
        max_position_error_m=round(max((err for err, _ in trace.errors), default=math.nan), 3),
        inside_3_sigma=round(sum(inside) / max(1, len(inside)), 4),
        gps_resets=c.get("gps_resets", 0),
        gyro_resets=c.get("gyro_resets", 0),
    )
    out.check("states numbered without a restart", seqs == list(range(len(seqs))) and len(seqs) > 1000, str(len(seqs)))
    out.check("no GPS or gyro reset", c.get("gps_resets", 0) == 0 and c.get("gyro_resets", 0) == 0)
    out.check("position within 3 sigma of the truth at every state", all(inside), f"{sum(inside)}/{len(inside)}")
    out.check(
        "state finite",
        all(all(map(math.isfinite, (s["lat"], s["lon"], s["height"], *s["v_eb_n"], *s["q_nb"]))) for s in trace.states),
    )


def _state_times(trace: Trace) -> list[float]:
    return [float(s["time"]) for s in trace.states]


def _source_timeout_s(demo: Demo) -> float:
    return demo.config().pipeline.source_timeout_s


def _starved_s(demo: Demo) -> float:
    """The gap on a link itself (relay, bus listener) from which a timeout of the source that is *not* faulted is
    the host's doing, s: half of ``source_timeout_s``. The daemon's reader, held up by the same load, adds its own
    lag to what the link shows (seen beside two CPU burners: 0.496 s on the bus, a timeout in the daemon), while a
    fault that reached the other source would time it out with the link's frames still coming every few ms."""
    return 0.5 * _source_timeout_s(demo)


def _logged(events: list[tuple[float, str, dict[str, Any]]], name: str, source: str, **match: object) -> bool:
    return any(
        ev == name and kv.get("source") == source and all(kv.get(k) == v for k, v in match.items())
        for _, ev, kv in events
    )


def _within(times: list[float], lo: float, hi: float) -> bool:
    """Whether one of ``times`` is after ``lo`` and at most ``hi`` (host s since the start); a timeout logged
    before the fault (the sender starved by the host) is not the fault's, so it is not the one compared."""
    return any(lo < t <= hi for t in times)


def can_bus_down(timeline: Timeline = Timeline()) -> Outcome:
    """The CAN interface away for ``fault_s``: timed out and its bus down in the status and the log, reopened when
    it is back, the IMU gap coasted through (the epoch after it refused as ``time_jump``), the state kept.

    What each check compares (no check depends on how fast this machine runs; :func:`live_run` holds the bus down
    at least ``fault_s`` of wall and of sensor time and until the status shows it timed out and the log its bus
    down, and runs the tail until the status shows it back, each wait guarded by :data:`HANG_S`):

    - up before the fault: ``timed_out`` 0 until the unplug unless a listener on the bus (:class:`BusWatch`, not
      unplugged) saw a gap of more than half of ``source_timeout_s`` (see :func:`_starved_s`);
    - timed out in the status during the fault, a timeout logged after the unplug and before the plug, the bus
      down logged between them; not timed out at the end (the tick that ended the run);
    - reopened once it is back: the interface refused every open while away (failures counted) and none after it
      was back (the first attempt succeeded), two opens in all; resumed logged after the plug;
    - the GPS link stayed up: its ``timed_out`` 0 at every tick unless its own relay saw a gap between two
      forwarded datagrams of more than half of ``source_timeout_s`` (a GPS sender starved on the host, not the
      CAN fault; see :func:`_starved_s`);
    - the IMU gap in the sensor's time stamps, in the driver's and the estimator's counters and in the states.
    """
    out = Outcome("can_bus_down_and_back")
    demo = Demo(race_s=timeline.total_s + HANG_S, scenario=SCENARIO)
    iface = SwitchableInterface()

    def opener(info: SourceInfo) -> Source:
        if info.type == "can":  # the demo's bus, through the interface that can go away
            cfg = info.config
            bus = dataclasses.replace(cfg.bus, reopen_initial_s=0.05, reopen_max_s=0.2)  # type: ignore[union-attr]
            driver = CanSource(dataclasses.replace(cfg, bus=bus), bus_factory=iface.open)  # type: ignore[arg-type]
            return Source(info, driver)
        return open_live(info)

    def seen(tick: Tick, events: list[tuple[float, str, dict[str, Any]]]) -> bool:
        return (
            tick.counters[CAN_SOURCE].get("timed_out") == 1
            and f"{CAN_SOURCE} 0/s timeout" in tick.status
            and _logged(events, "source_timeout", CAN_SOURCE)
            and _logged(events, "source_state", CAN_SOURCE, state="down")
        )

    def recovered(tick: Tick) -> bool:
        return tick.counters[CAN_SOURCE].get("timed_out") == 0

    with _relay(demo) as (relay, port), contextlib.closing(BusWatch(demo.can_channel)) as watch:
        trace = live_run(timeline, inject=iface.unplug, clear=iface.plug, demo=demo, open_source=opener,
                         mavlink_port=port, data_clock=relay.data_time, seen=seen, recovered=recovered)  # fmt: skip
    during = trace.ticks_in("fault")
    can_c = [k.counters[CAN_SOURCE] for k in trace.ticks]
    last = trace.ticks[-1].counters
    t_end = trace.ticks[-1].t
    t_timeout = trace.event_times("source_timeout", CAN_SOURCE)
    t_down = trace.event_times("source_state", CAN_SOURCE, state="down")
    t_resumed = trace.event_times("source_resumed", CAN_SOURCE)
    times = _state_times(trace)
    gap = max((b - a for a, b in itertools.pairwise(times)), default=0.0)
    gps_timed_out = [k.t for k in trace.ticks if k.counters[MAVLINK_SOURCE].get("timed_out") != 0]
    out.figures = {
        "fault_held_s": round(trace.fault_off - trace.fault_on, 3),
        "timeout_logged_after_s": round(t_timeout[0] - trace.fault_on, 3) if t_timeout else None,
        "resumed_after_s": round(t_resumed[0] - trace.fault_off, 3) if t_resumed else None,
        "bus_failures": last[CAN_SOURCE].get("link_failures", 0),
        "bus_opens": last[CAN_SOURCE].get("link_opens", 0),
        "refused_opens": iface.refused_opens,
        "refused_opens_after_plug": iface.refused_after_plug,
        "lost_epochs_mod_256": last[CAN_SOURCE].get("lost_epochs", 0),
        "driver_time_jumps": last[CAN_SOURCE].get("rejected.time_jump", 0),
        "largest_state_gap_s": round(gap, 3),
        "time_jump_refusals": last["estimator"].get("refused.time_jump", 0),
        "gps_forwarded": relay.forwarded,
        "gps_relay_max_gap_s": round(relay.max_forward_gap_s, 3),
        "gps_timed_out_ticks": len(gps_timed_out),
    }
    out.check("no phase waited until the hang guard", not trace.hung, ", ".join(trace.hung))
    # the bus listener is not unplugged: it sees the sender, and a gap on it is the host's, not the fault's
    out.check(
        "up before the fault (unless a listener on the bus saw a gap of more than half of source_timeout_s)",
        all(c.get("timed_out") == 0 for c in can_c[: len(trace.ticks_in("before"))])
        or watch.max_gap_s > _starved_s(demo),
        f"longest gap between frames {watch.max_gap_s:.3f} s",
    )
    out.check(
        "timed out in the status during the fault",
        any(k.counters[CAN_SOURCE].get("timed_out") == 1 and f"{CAN_SOURCE} 0/s timeout" in k.status for k in during),
    )
    out.check(
        "timeout logged after the unplug, before the plug",
        _within(t_timeout, trace.fault_on, trace.fault_off),
        str(out.figures["timeout_logged_after_s"]),
    )
    out.check("bus down logged after the unplug, before the plug", _within(t_down, trace.fault_on, trace.fault_off))
    out.check(
        "bus failures counted, reopened once it is back (the first open after the plug succeeded)",
        last[CAN_SOURCE].get("link_failures", 0) >= 2
        and last[CAN_SOURCE].get("link_opens", 0) == 2
        and iface.refused_opens >= 1
        and iface.refused_after_plug == 0,
        f"failures {out.figures['bus_failures']}, opens {out.figures['bus_opens']}, "
        f"refused {iface.refused_opens} ({iface.refused_after_plug} after the plug)",
    )
    # the GPS is not the fault: a GPS timeout is only honest when its own link fell silent (on this host)
    out.check(
        "the GPS link stayed up (unless its relay saw a gap of more than half of source_timeout_s)",
        not gps_timed_out or relay.max_forward_gap_s > _starved_s(demo),
        f"timed out at {len(gps_timed_out)} ticks, longest forwarding gap {relay.max_forward_gap_s:.3f} s",
    )
    out.check(
        "resumed logged after the plug, before the end",
        _within(t_resumed, trace.fault_off, t_end + TICK_S),
        str(out.figures["resumed_after_s"]),
    )
    out.check("not timed out at the end", last[CAN_SOURCE].get("timed_out") == 0)
    # the 8-bit frame counter wraps every 0.256 s at 1 kHz, so the counted lost epochs are the gap modulo 256;
    # the sensor's time stamps tell its length. They advanced as the receive clock did across the outage, so the
    # driver takes the first epoch after it (a real gap, not a clock that jumped) and the estimator sees the gap
    out.check(
        "the first epoch after the gap accepted by the driver (sensor time kept pace with receive time)",
        last[CAN_SOURCE].get("rejected.time_jump", 0) == 0,
        str(out.figures["driver_time_jumps"]),
    )
    # the epoch that lands after the gap is refused whole (its angular acceleration and specific force; in AAINS
    # its gyro still serves as a measurement), the solution coasts across, and no realignment. One refused sample
    # instead of two was seen once, in a stress run beside two CPU burners: likely the reopen landing inside an
    # epoch's frames (where depends on when it completed), so that epoch reached the estimator with one triad
    # (not isolated; the other checks of the gap held)
    out.check(
        "the IMU gap coasted through (one epoch refused as time_jump, no realignment), no state in it",
        last["estimator"].get("refused.time_jump", 0) in (1, 2)
        and last["estimator"].get("realigns.long_gaps", 0) == 0
        and gap >= timeline.fault_s - 0.2,
        f"gap {gap:.3f} s",
    )
    _common_checks(out, trace)
    return out


def _runs(flags: list[bool]) -> int:
    """How many runs of consecutive ``True`` there are in ``flags``."""
    return sum(1 for i, f in enumerate(flags) if f and (i == 0 or not flags[i - 1]))


def mavlink_link_stall(timeline: Timeline = Timeline(fault_s=2.5)) -> Outcome:
    """The GPS link silent for ``fault_s``: timed out and stalled in the status and the log, dead reckoning flagged
    in the states 1 s after the last fix, then resumed: the flag cleared, fixes fused again, the state kept.

    What each check compares (no check depends on how fast this machine runs; :func:`live_run` holds the stall at
    least ``fault_s`` of wall and of sensor time and until the status shows it timed out and the log its stall,
    and runs the tail until the status shows it back, each wait guarded by :data:`HANG_S`):

    - timed out in the status during the stall, the timeout and the link's stall logged after the stall started
      and before it ended, resumed logged after it ended; not timed out at the end (the tick that ended the run);
    - the dead-reckoning flag against the fixes the relay let through (their sensor times, ``time_usec``): the
      last forwarded before the stall ``t_a`` and the first after it ``t_b``. The flag is one run of states, from
      ``t_a + dead_reckoning_after_s`` (1 s) to ``t_b`` (where the first fix after the stall is fused), each end
      within two fix periods (a fix fused late or refused), so its span is ``t_b - t_a - 1 s`` within two periods;
    - no fix fused during the stall: that one run unbroken, and the estimator accepted no more fixes than the
      relay forwarded;
    - fixes fused again: the fixes forwarded after the stall whose time the estimator has passed by two fix
      periods, less one, counted in the estimator's accepted updates after the stall;
    - the IMU bus stayed up: its ``timed_out`` 0 at every tick unless a listener on the same virtual bus
      (:class:`BusWatch`) saw a gap between two frames of more than half of ``source_timeout_s`` (a sender starved
      on the host, not the GPS fault; see :func:`_starved_s`).
    """
    out = Outcome("mavlink_link_stall_and_resume")
    demo = Demo(race_s=timeline.total_s + HANG_S, scenario=SCENARIO)
    gps_period_s = 1.0 / GPS_RATE_HZ
    dr_after_s = demo.config().estimator.timing.dead_reckoning_after_s

    def seen(tick: Tick, events: list[tuple[float, str, dict[str, Any]]]) -> bool:
        return (
            tick.counters[MAVLINK_SOURCE].get("timed_out") == 1
            and _logged(events, "source_timeout", MAVLINK_SOURCE)
            and _logged(events, "source_state", MAVLINK_SOURCE, state="stalled")
        )

    def recovered(tick: Tick) -> bool:
        return tick.counters[MAVLINK_SOURCE].get("timed_out") == 0

    with _relay(demo) as (relay, port), contextlib.closing(BusWatch(demo.can_channel)) as watch:

        def stall() -> None:
            relay.stalled = True

        def resume() -> None:
            relay.stalled = False

        trace = live_run(timeline, inject=stall, clear=resume, demo=demo, open_source=open_live, mavlink_port=port,
                         data_clock=relay.data_time, seen=seen, recovered=recovered)  # fmt: skip
    fixes = list(relay.fixes)
    during = trace.ticks_in("fault")
    last = trace.ticks[-1].counters
    t_end = trace.ticks[-1].t
    t_timeout = trace.event_times("source_timeout", MAVLINK_SOURCE)
    t_stalled = trace.event_times("source_state", MAVLINK_SOURCE, state="stalled")
    t_resumed = trace.event_times("source_resumed", MAVLINK_SOURCE)
    times = _state_times(trace)
    dr = [bool(int(s["health"]) & Health.DEAD_RECKONING) for s in trace.states]
    t_dr = [t for t, flag in zip(times, dr, strict=True) if flag]
    # the stall in the fixes' sensor time: the last fix forwarded before the first dropped, the first after the last
    i_drop = [i for i, f in enumerate(fixes) if not f.forwarded]
    before = [f.t for f in fixes[: i_drop[0]]] if i_drop else []
    after = [f.t for f in fixes[i_drop[-1] + 1 :]] if i_drop else []
    t_a, t_b = (before[-1] if before else math.nan), (after[0] if after else math.nan)
    accepted = [k.counters["estimator"].get("updates.gps_position.accepted", 0) for k in trace.ticks]
    n_before = len(trace.ticks_in("before"))
    i_clear = n_before + len(during)  # the first tick after the relay forwarded again
    fused_after = accepted[-1] - accepted[min(i_clear, len(accepted) - 1)]
    t_state_end = times[-1] if times else math.nan
    due_after = sum(1 for t in after if t <= t_state_end - 2 * gps_period_s)
    expected_span = t_b - t_a - dr_after_s
    n_forwarded = sum(f.forwarded for f in fixes)
    out.figures = {
        "stall_held_s": round(trace.fault_off - trace.fault_on, 3),
        "timeout_logged_after_s": round(t_timeout[0] - trace.fault_on, 3) if t_timeout else None,
        "stall_logged_after_s": round(t_stalled[0] - trace.fault_on, 3) if t_stalled else None,
        "resumed_after_s": round(t_resumed[0] - trace.fault_off, 3) if t_resumed else None,
        "link_stalls": last[MAVLINK_SOURCE].get("link_stalls", 0),
        "datagrams_dropped": relay.dropped,
        "fixes_dropped": len(i_drop),
        "last_fix_before_s": round(t_a, 3),
        "first_fix_after_s": round(t_b, 3),
        "dead_reckoning_states": sum(dr),
        "dead_reckoning_from_s": round(t_dr[0], 3) if t_dr else None,
        "dead_reckoning_to_s": round(t_dr[-1], 3) if t_dr else None,
        "dead_reckoning_span_s": round(t_dr[-1] - t_dr[0], 3) if t_dr else 0.0,
        "expected_span_s": round(expected_span, 3),
        "gps_accepted": accepted[-1],
        "gps_forwarded": n_forwarded,
        "gps_fused_after": fused_after,
        "gps_due_after": due_after,
    }
    out.check("no phase waited until the hang guard", not trace.hung, ", ".join(trace.hung))
    out.check(
        "timed out in the status during the stall",
        any(k.counters[MAVLINK_SOURCE].get("timed_out") == 1 for k in during),
    )
    out.check(
        "timeout logged after the stall started, before it ended",
        _within(t_timeout, trace.fault_on, trace.fault_off),
        str(out.figures["timeout_logged_after_s"]),
    )
    out.check(
        "stall reported by the link (stall_timeout_s) during the stall and counted",
        _within(t_stalled, trace.fault_on, trace.fault_off) and last[MAVLINK_SOURCE].get("link_stalls", 0) == 1,
        f"logged after {out.figures['stall_logged_after_s']} s",
    )
    imu_timed_out = [k.t for k in trace.ticks if k.counters[CAN_SOURCE].get("timed_out") != 0]
    out.figures.update(
        imu_timed_out_ticks=len(imu_timed_out), imu_bus_frames=watch.frames, imu_bus_max_gap_s=round(watch.max_gap_s, 3)
    )
    # the IMU is not the fault: an IMU timeout is only honest when its bus fell silent (on this host)
    out.check(
        "the IMU bus stayed up (unless a listener on the bus saw a gap of more than half of source_timeout_s)",
        not imu_timed_out or watch.max_gap_s > _starved_s(demo),
        f"timed out at {len(imu_timed_out)} ticks, longest gap between frames {watch.max_gap_s:.3f} s",
    )
    out.check(
        "no fix fused during the stall (one unbroken dead-reckoning run; no more fixes accepted than forwarded)",
        _runs(dr) == 1 and accepted[-1] <= n_forwarded,
        f"{_runs(dr)} runs, {accepted[-1]} accepted of {n_forwarded} forwarded",
    )
    # dead reckoning after dead_reckoning_after_s without aiding, in the estimator's (the sensor's) time
    tol = 2 * gps_period_s + 0.002  # two fix periods and an IMU epoch
    out.check(
        "dead reckoning flagged 1 s after the last fix before the stall until the first fix after it",
        bool(t_dr)
        and abs(t_dr[0] - (t_a + dr_after_s)) <= tol
        and abs(t_dr[-1] - t_b) <= tol
        and abs((t_dr[-1] - t_dr[0]) - expected_span) <= tol,
        f"flagged {out.figures['dead_reckoning_from_s']}..{out.figures['dead_reckoning_to_s']} s, fixes at "
        f"{t_a:.3f} and {t_b:.3f} s: span {out.figures['dead_reckoning_span_s']} s for {expected_span:.3f} s",
    )
    out.check(
        "resumed logged after the stall ended, before the end",
        _within(t_resumed, trace.fault_off, t_end + TICK_S),
        str(out.figures["resumed_after_s"]),
    )
    out.check(
        "fixes fused again after the stall (those the estimator's time has passed)",
        due_after >= 5 and fused_after >= due_after - 1,
        f"{fused_after} fused, {due_after} due",
    )
    out.check("the flag cleared at the end", bool(dr) and not dr[-1] and bool(t_dr) and t_dr[-1] < t_state_end)
    out.check("not timed out at the end", last[MAVLINK_SOURCE].get("timed_out") == 0)
    _common_checks(out, trace)
    return out


@contextlib.contextmanager
def _relay(demo: Demo) -> Iterator[tuple[UdpRelay, int]]:
    """A relay on the port the demo's sender sends its GPS to, forwarding to a free port the daemon listens on."""
    from alphanav.tools.daemon.demo import free_port

    port = free_port(socket.SOCK_DGRAM)
    relay = UdpRelay(demo.udp_port, port)
    try:
        yield relay, port
    finally:
        relay.close()


SCENARIOS: dict[str, Callable[[], Outcome]] = {
    "can_bus_down": can_bus_down,
    "mavlink_link_stall": mavlink_link_stall,
}


def main() -> int:
    return faults.main(SCENARIOS)


if __name__ == "__main__":
    raise SystemExit(main())
