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
#: How long a fix forwarded just before a stall may take to be fused on a loaded machine, s.
IN_FLIGHT_S = 0.5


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

    def open(self, config: BusConfig, filters: list[dict[str, Any]] | None) -> can.BusABC:
        with self._lock:
            if not self._present:
                self.refused_opens += 1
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
            self._present = True


class UdpRelay:
    """Forwards UDP datagrams from its own port to ``target_port`` on loopback, or drops them while stalled."""

    def __init__(self, port: int, target_port: int) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", port))
        self._sock.settimeout(0.05)
        self._target = ("127.0.0.1", target_port)
        self.stalled = False
        self.forwarded = self.dropped = 0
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
            if self.stalled:
                self.dropped += 1
            else:
                self._sock.sendto(data, self._target)
                self.forwarded += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._sock.close()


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
    extra: dict[str, Any] = field(default_factory=dict)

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


def live_run(timeline: Timeline, *, inject: Callable[[], None], clear: Callable[[], None], demo: Demo,
             open_source: Callable[[SourceInfo], Source], mavlink_port: int) -> Trace:  # fmt: skip
    """Run the daemon on ``demo``'s layout (its MAVLink source listening on ``mavlink_port``), call ``inject``
    ``lead_s`` after the sender's start and ``clear`` ``fault_s`` later; stop ``tail_s`` after that."""
    cfg = demo.config()
    mav = cfg.mavlink[0]
    link = dataclasses.replace(mav.link, url=f"udpin:127.0.0.1:{mavlink_port}")
    cfg = dataclasses.replace(
        cfg,
        mavlink=(dataclasses.replace(mav, link=link),),
        pipeline=dataclasses.replace(cfg.pipeline, publish=False),
    )
    start = [time.monotonic()]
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
            on, off, end = t0 + timeline.lead_s, t0 + timeline.lead_s + timeline.fault_s, t0 + timeline.total_s
            phase = "before"
            while (now := time.monotonic()) < end:
                if phase == "before" and now >= on:
                    inject()
                    phase = "fault"
                elif phase == "fault" and now >= off:
                    clear()
                    phase = "after"
                daemon.tick(now)
                status = daemon.status()
                ticks.append(
                    Tick(now - t0, phase, {k: dict(v) for k, v in status.counters.items()}, daemon.status_text)
                )
                time.sleep(TICK_S)
        finally:
            demo.stop()
            final = daemon.stop("end of the scenario")
        states = read_states(out)
    return Trace(ticks, log.events, states, _errors(demo, states), final, timeline.lead_s, timeline.fault_off_s)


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


def can_bus_down(timeline: Timeline = Timeline()) -> Outcome:
    """The CAN interface away for ``fault_s``: timed out and its bus down in the status and the log, reopened when
    it is back, the IMU gap coasted through (the epoch after it refused as ``time_jump``), the state kept."""
    out = Outcome("can_bus_down_and_back")
    demo = Demo(race_s=timeline.total_s + 2.0, scenario=SCENARIO)
    iface = SwitchableInterface()

    def opener(info: SourceInfo) -> Source:
        if info.type == "can":  # the demo's bus, through the interface that can go away
            cfg = info.config
            bus = dataclasses.replace(cfg.bus, reopen_initial_s=0.05, reopen_max_s=0.2)  # type: ignore[union-attr]
            driver = CanSource(dataclasses.replace(cfg, bus=bus), bus_factory=iface.open)  # type: ignore[arg-type]
            return Source(info, driver)
        return open_live(info)

    with _relay(demo) as (relay, port):
        trace = live_run(timeline, inject=iface.unplug, clear=iface.plug, demo=demo, open_source=opener,
                         mavlink_port=port)  # fmt: skip
    during, after = trace.ticks_in("fault"), trace.ticks_in("after")
    can_c = [k.counters[CAN_SOURCE] for k in trace.ticks]
    last = trace.ticks[-1].counters
    t_timeout = trace.event_times("source_timeout", CAN_SOURCE)
    t_down = trace.event_times("source_state", CAN_SOURCE, state="down")
    t_resumed = trace.event_times("source_resumed", CAN_SOURCE)
    times = _state_times(trace)
    gap = max((b - a for a, b in itertools.pairwise(times)), default=0.0)
    out.figures = {
        "timeout_logged_after_s": round(t_timeout[0] - trace.fault_on, 3) if t_timeout else None,
        "resumed_after_s": round(t_resumed[0] - trace.fault_off, 3) if t_resumed else None,
        "bus_failures": last[CAN_SOURCE].get("link_failures", 0),
        "bus_opens": last[CAN_SOURCE].get("link_opens", 0),
        "refused_opens": iface.refused_opens,
        "lost_epochs_mod_256": last[CAN_SOURCE].get("lost_epochs", 0),
        "driver_time_jumps": last[CAN_SOURCE].get("rejected.time_jump", 0),
        "largest_state_gap_s": round(gap, 3),
        "time_jump_refusals": last["estimator"].get("refused.time_jump", 0),
        "gps_forwarded": relay.forwarded,
    }
    out.check("up before the fault", all(c.get("timed_out") == 0 for c in can_c[: len(trace.ticks_in("before"))]))
    out.check(
        "timed out in the status during the fault",
        any(k.counters[CAN_SOURCE].get("timed_out") == 1 and f"{CAN_SOURCE} 0/s timeout" in k.status for k in during),
    )
    out.check(
        "timeout logged within 1 s (source_timeout_s 0.5 s, ticks every 0.1 s, a loaded machine)",
        bool(t_timeout) and 0.0 < t_timeout[0] - trace.fault_on <= 1.0,
        str(out.figures["timeout_logged_after_s"]),
    )
    out.check("bus down logged", bool(t_down) and trace.fault_on <= t_down[0] <= trace.fault_off)
    out.check(
        "bus failures counted, reopened once it is back",
        last[CAN_SOURCE].get("link_failures", 0) >= 2 and last[CAN_SOURCE].get("link_opens", 0) == 2,
        f"failures {out.figures['bus_failures']}, opens {out.figures['bus_opens']}",
    )
    out.check("the GPS link stayed up", all(k.counters[MAVLINK_SOURCE].get("timed_out") == 0 for k in trace.ticks))
    out.check(
        "resumed within 1 s of the bus's return (reopen attempts every 0.2 s at most)",
        bool(t_resumed) and 0.0 < t_resumed[0] - trace.fault_off <= 1.0,
        str(out.figures["resumed_after_s"]),
    )
    out.check("not timed out at the end", all(k.counters[CAN_SOURCE].get("timed_out") == 0 for k in after[-5:]))
    # the 8-bit frame counter wraps every 0.256 s at 1 kHz, so the counted lost epochs are the gap modulo 256;
    # the sensor's time stamps tell its length. They advanced as the receive clock did across the outage, so the
    # driver takes the first epoch after it (a real gap, not a clock that jumped) and the estimator sees the gap
    out.check(
        "the first epoch after the gap accepted by the driver (sensor time kept pace with receive time)",
        last[CAN_SOURCE].get("rejected.time_jump", 0) == 0,
        str(out.figures["driver_time_jumps"]),
    )
    # the epoch that lands after the gap is refused whole (its angular acceleration and specific force; in AAINS
    # its gyro still serves as a measurement), the solution coasts across, and no realignment
    out.check(
        "the IMU gap coasted through (one epoch refused as time_jump, no realignment), no state in it",
        last["estimator"].get("refused.time_jump", 0) == 2
        and last["estimator"].get("realigns.long_gaps", 0) == 0
        and gap >= timeline.fault_s - 0.2,
        f"gap {gap:.3f} s",
    )
    _common_checks(out, trace)
    return out


def mavlink_link_stall(timeline: Timeline = Timeline(fault_s=2.5)) -> Outcome:
    """The GPS link silent for ``fault_s``: timed out and stalled in the status and the log, dead reckoning flagged
    in the states within 1 s of the last fix, then resumed: the flag cleared, fixes fused again, the state kept."""
    out = Outcome("mavlink_link_stall_and_resume")
    demo = Demo(race_s=timeline.total_s + 2.0, scenario=SCENARIO)
    with _relay(demo) as (relay, port):

        def stall() -> None:
            relay.stalled = True

        def resume() -> None:
            relay.stalled = False

        trace = live_run(timeline, inject=stall, clear=resume, demo=demo, open_source=open_live, mavlink_port=port)
    during, after = trace.ticks_in("fault"), trace.ticks_in("after")
    last = trace.ticks[-1].counters
    t_timeout = trace.event_times("source_timeout", MAVLINK_SOURCE)
    t_stalled = trace.event_times("source_state", MAVLINK_SOURCE, state="stalled")
    t_resumed = trace.event_times("source_resumed", MAVLINK_SOURCE)
    times = _state_times(trace)
    dr = [bool(int(s["health"]) & Health.DEAD_RECKONING) for s in trace.states]
    # the stall in the states' (sensor) time: the states flagged, and the last state
    t_dr = [t for t, flag in zip(times, dr, strict=True) if flag]
    accepted = [k.counters["estimator"].get("updates.gps_position.accepted", 0) for k in trace.ticks]
    n_before = len(trace.ticks_in("before"))
    # a fix the relay forwarded just before the stall may still be in flight (socket, reader, merge, the estimator
    # waiting for the IMU to pass its time) at the first ticks of it: the window starts IN_FLIGHT_S into the stall
    i_from = next((i for i, k in enumerate(trace.ticks) if k.t >= trace.fault_on + IN_FLIGHT_S), n_before)
    gps_during = accepted[n_before + len(during) - 1] - accepted[i_from]
    out.figures = {
        "timeout_logged_after_s": round(t_timeout[0] - trace.fault_on, 3) if t_timeout else None,
        "stall_logged_after_s": round(t_stalled[0] - trace.fault_on, 3) if t_stalled else None,
        "resumed_after_s": round(t_resumed[0] - trace.fault_off, 3) if t_resumed else None,
        "link_stalls": last[MAVLINK_SOURCE].get("link_stalls", 0),
        "datagrams_dropped": relay.dropped,
        "dead_reckoning_states": sum(dr),
        "dead_reckoning_span_s": round(t_dr[-1] - t_dr[0], 3) if t_dr else 0.0,
        "gps_fused_during_stall": gps_during,
        "gps_fused_after": accepted[-1] - accepted[n_before + len(during) - 1],
    }
    out.check(
        "timed out in the status during the stall",
        any(k.counters[MAVLINK_SOURCE].get("timed_out") == 1 for k in during),
    )
    out.check(
        "timeout logged within 1 s (source_timeout_s 0.5 s, ticks every 0.1 s, a loaded machine)",
        bool(t_timeout) and 0.0 < t_timeout[0] - trace.fault_on <= 1.0,
        str(out.figures["timeout_logged_after_s"]),
    )
    out.check(
        "stall reported by the link (stall_timeout_s) and counted",
        bool(t_stalled) and last[MAVLINK_SOURCE].get("link_stalls", 0) == 1,
        f"logged after {out.figures['stall_logged_after_s']} s",
    )
    out.check("the IMU bus stayed up", all(k.counters[CAN_SOURCE].get("timed_out") == 0 for k in trace.ticks))
    out.check(f"no fix fused during the stall (from {IN_FLIGHT_S} s into it)", gps_during == 0, str(gps_during))
    # dead reckoning after 1 s without aiding: flagged for the stall less about 1 s (fixes come at 10 Hz)
    span = out.figures["dead_reckoning_span_s"]
    out.check(
        "dead reckoning flagged 1 s into the stall until the fixes return",
        timeline.fault_s - 1.0 - 0.3 <= span <= timeline.fault_s - 1.0 + 0.3,
        f"{span:.3f} s flagged",
    )
    out.check(
        "resumed within 1 s of the link's return",
        bool(t_resumed) and 0.0 < t_resumed[0] - trace.fault_off <= 1.0,
        str(out.figures["resumed_after_s"]),
    )
    out.check("fixes fused again after the stall", out.figures["gps_fused_after"] >= 10 * (timeline.tail_s - 1.0))
    out.check("the flag cleared at the end", not any(dr[-500:]))
    out.check(
        "not timed out nor stalled at the end",
        all(k.counters[MAVLINK_SOURCE].get("timed_out") == 0 for k in after[-5:]),
    )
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
