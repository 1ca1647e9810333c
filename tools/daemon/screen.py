"""The demo's one-screen live status, redrawn about twice a second on a terminal.

What it shows: the sources with their sample rates per kind, queue, drops, rejections and state; the estimator's
rate, states, publication and latency; the health flags; position, velocity, attitude, rate and angular
acceleration; the error against the simulated truth (position with the filter's own 3-sigma, velocity,
attitude); the updates fused and rejected; where to watch the states (``alphanav echo ...``). On a terminal the
screen is redrawn in place; otherwise (a pipe, a log file) the same block is printed every few seconds.
"""

from __future__ import annotations

import math
import sys
from typing import IO, TYPE_CHECKING

from .pipeline import KIND_NAMES

if TYPE_CHECKING:
    from .daemon import Daemon
    from .demo import Demo

_CLEAR = "\x1b[H\x1b[2J"

#: Rejection reasons explained under the sources (given whether this is the demo): the ones that come with
#: ``ok`` in normal running and look like a fault to someone who has not read the documentation.
REASON_MEANINGS = {
    "bad_status": lambda demo: (
        "samples the sensor flagged in its status word; in the demo, the simulated gyros saturating in the flips "
        "(AAINS carries the rate on the angular accelerometers meanwhile)"
        if demo
        else "samples the sensor flagged in its status word (saturation or a fault), not used"
    ),
    "incomplete_epoch": lambda demo: "an epoch that lacked some of its frames (a frame lost or late), not used",
    "sequence_gap": lambda demo: "epochs lost between two received ones (counted, the next one is used)",
}


def _f(value: float | None, fmt: str, unit: str = "") -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, fmt) + unit


def render(daemon: Daemon, demo: Demo | None, now: float) -> list[str]:
    """The lines of the screen (no control characters)."""
    status = daemon.status()
    rates, counters = status.rates_hz, status.counters
    pipe = counters.get("pipeline", {})
    est = counters.get("estimator", {})
    lines = []
    title = "alphanav demo: " + (
        f"{demo.simulator.config.scenario} (race {demo.race_s:.0f} s, {demo.variant})" if demo else ""
    )
    lines.append(f"{title}   AAINS   uptime {status.uptime_s:6.1f} s")
    if demo is not None:
        lines.append(f"watch it:  {demo.echo_command()}")
    lines.append("")
    lines.append(f"{'source':<14}{'kind':<22}{'rate Hz':>9}{'queue':>7}{'dropped':>9}{'rejected':>10}  state")
    shown: set[str] = set()
    for r in daemon.infos:
        c = counters.get(r.name, {})
        kinds = [k for k in KIND_NAMES if k in r.kinds]
        rejected = c.get("rejected", 0)
        reasons = sorted(((v, k[9:]) for k, v in c.items() if k.startswith("rejected.")), reverse=True)[:2]
        src_state = status.source_states.get(r.name, "up")
        word = "timeout" if c.get("timed_out") else ("ok" if src_state in ("up", "replay") else src_state)
        shown.update(k for _, k in reasons)
        for j, kind in enumerate(kinds):
            rate = rates.get(f"{r.name}.{kind}", 0.0)
            head = (
                f"{r.name:<14}{kind:<22}{rate:9.1f}{c.get('queue_depth', 0):7d}{c.get('queue_dropped', 0):9d}"
                f"{rejected:10d}  {word}"
                if j == 0
                else f"{'':<14}{kind:<22}{rate:9.1f}"
            )
            if j == 0 and reasons:
                head += "  (" + ", ".join(f"{k} {v}" for v, k in reasons) + ")"
            lines.append(head)
    for reason in sorted(shown):  # what the rejections next to "ok" mean, where a reader would not know
        meaning = REASON_MEANINGS.get(reason)
        if meaning:
            lines.append(f"  {reason}: {meaning(demo is not None)}")
    lines.append("")
    lat50, lat99 = pipe.get("latency_p50_us"), pipe.get("latency_p99_us")
    lines.append(
        f"estimator   {rates.get('estimator', 0.0):7.1f} Hz   states {pipe.get('states', 0)}   published "
        f"{rates.get('published', 0.0):.0f}/s   frame->publish p50 {_f(lat50 and lat50 / 1e3, '.2f', ' ms')}"
        f"  p99 {_f(lat99 and lat99 / 1e3, '.2f', ' ms')}"
    )
    state = daemon.pipeline.latest
    if state is None:
        lines.append("waiting for the first state ...")
        return lines
    lines.append("health      " + (", ".join(state.health_names()) or "ok"))
    v = state.v_eb_n
    roll, pitch, yaw = (math.degrees(a) for a in state.euler())
    lines.append(
        f"position    {math.degrees(state.lat):.7f} deg  {math.degrees(state.lon):.7f} deg  {state.height:8.2f} m"
        f"   (t = {state.time:.3f} s)"
    )
    lines.append(f"velocity    N {v[0]:7.2f}  E {v[1]:7.2f}  D {v[2]:7.2f} m/s   speed {math.hypot(*v):6.2f} m/s")
    lines.append(f"attitude    roll {roll:7.1f}  pitch {pitch:6.1f}  yaw {yaw:7.1f} deg")
    w, a = state.omega_ib_b, state.alpha_ib_b
    lines.append(
        f"rate        {w[0]:7.2f} {w[1]:7.2f} {w[2]:7.2f} rad/s   "
        f"angular accel {a[0]:7.1f} {a[1]:7.1f} {a[2]:7.1f} rad/s^2"
    )
    if demo is not None:
        e = demo.errors_of(state)
        inside = "inside" if e["position_m"] <= e["position_3sigma_m"] else "OUTSIDE"
        lines.append(
            f"vs truth    position {e['position_m']:.2f} m ({inside} 3-sigma {e['position_3sigma_m']:.2f} m)   "
            f"velocity {e['velocity_mps']:.3f} m/s   attitude {e['attitude_deg']:.3f} deg"
        )

    def upd(kind: str) -> str:
        return f"{est.get(f'updates.{kind}.accepted', 0)} fused / {est.get(f'updates.{kind}.rejected', 0)} rejected"

    lines.append(
        f"updates     gyro {upd('gyro')}   GPS position {upd('gps_position')}   velocity {upd('gps_velocity')}"
    )
    refused = {k[8:]: n for k, n in est.items() if k.startswith("refused.")}
    if refused:
        lines.append("refused     " + ", ".join(f"{k} {n}" for k, n in sorted(refused.items())))
    return lines


class Screen:
    """Draws :func:`render` on ``stream``: in place on a terminal, else a block every ``plain_period_s``."""

    def __init__(self, stream: IO[str] | None = None, *, plain_period_s: float = 5.0) -> None:
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self._period = plain_period_s
        self._next_plain = 0.0

    def show(self, lines: list[str], now: float) -> None:
        if self.tty:
            self.stream.write(_CLEAR + "\n".join(lines) + "\n")
        elif now >= self._next_plain:
            self._next_plain = now + self._period
            self.stream.write("\n".join(lines) + "\n\n")
        else:
            return
        self.stream.flush()
