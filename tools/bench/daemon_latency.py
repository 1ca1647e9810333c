"""End-to-end latency of the running daemon: frame receipt -> state in a Zenoh subscriber in another process.

``python -m alphanav.tools.bench.daemon_latency [--source hil|demo] [--duration-s 20] [--skip-s 3] [--rate-hz 1000]``
starts ``alphanav run`` as a subprocess and subscribes to its states from this process:

- ``hil`` (default): the daemon with ``tools/examples/mavlink-hil.toml`` (ports changed), fed a 1 kHz (``--rate-hz``)
  ``car-figure8`` run as MAVLink over UDP (HIGHRES_IMU, ANGULAR_ACCELERATION, GPS_RAW_INT) by a sender in this
  process: the daemon's process does only the daemon's work;
- ``demo``: ``alphanav run --demo``, the built-in drone race, whose simulator sends from the daemon's own
  process (a python-can virtual bus works within one process only), so that its cost is in the figures.

Printed as JSON: the frame-to-callback latency (``t_recv_mono`` of the frame that completed the epoch to this
process's callback, one host clock), the publish-to-callback latency, their p50, p99 and max over the states
after ``--skip-s``, the states lost, and the daemon's own frame-to-publish p50/p99 from its final counters;
``hil``: the daemon's CPU time (user + system, all its threads, from ``/proc/<pid>/stat``) over the sender's steady
1 kHz run after ``--skip-s`` of wall time, as a share of one core (``daemon_cpu``); the load average before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from alphanav.bridge.client import NavSubscriber, ReceivedState
from alphanav.bridge.session import SessionConfig, open_session
from alphanav.bridge.testing import free_tcp_port

ROOT = Path(__file__).resolve().parents[2]
_FINAL = re.compile(r"event=final_counters group=(\S+) (.*)")


def _percentiles(values: list[float]) -> dict[str, float | int | None]:
    if not values:
        return {"p50_ms": None, "p99_ms": None, "max_ms": None, "count": 0}
    v = sorted(values)
    at = lambda q: v[min(len(v) - 1, max(0, round(q * len(v)) - 1))]  # noqa: E731
    return {"p50_ms": round(at(0.5) * 1e3, 3), "p99_ms": round(at(0.99) * 1e3, 3), "max_ms": round(v[-1] * 1e3, 3),
            "count": len(v)}  # fmt: skip


def hil_config_text(*, udp_port: int, endpoint: str, vehicle: str, output: str = "") -> str:
    """``tools/examples/mavlink-hil.toml`` listening on ``udp_port``, Zenoh on ``endpoint``, as ``vehicle``;
    ``output`` adds keys to its ``[output]`` table (``"max_rate_hz = 200.0"``)."""
    text = (ROOT / "tools" / "examples" / "mavlink-hil.toml").read_text()
    text = text.replace("udpin:127.0.0.1:14560", f"udpin:127.0.0.1:{udp_port}")
    text = text.replace("tcp/127.0.0.1:7447", endpoint)
    return text.replace('vehicle = "hil"', f'vehicle = "{vehicle}"' + (f"\n{output}" if output else ""))


def _hil_config(tmp: Path, udp: int, endpoint: str, fifo: int) -> Path:
    text = hil_config_text(udp_port=udp, endpoint=endpoint, vehicle="demo")
    if fifo:
        text += f"\n[realtime]\nsched_fifo_priority = {fifo}\nrequired = true\n"
    path = tmp / "hil.toml"
    path.write_text(text)
    return path


def _status_kib(pid: int) -> dict[str, int]:
    """VmRSS and VmHWM (peak) of a process from ``/proc/<pid>/status``, KiB (empty once it has gone)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return {}
    out = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[key] = int(value.split()[0])
    return out


def _cpu_s(pid: int) -> float | None:
    """User + system CPU time (s) of a process and all its threads so far, from ``/proc/<pid>/stat`` (None once
    it has gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()  # after the command name, which may hold spaces
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime (fields 14, 15)


def cpu_share(pid: int, before: tuple[float, float | None], after: tuple[float, float | None]) -> dict[str, Any]:
    """The CPU share of one core between two ``(monotonic s, cpu s)`` readings of ``pid``."""
    (t0, c0), (t1, c1) = before, after
    if c0 is None or c1 is None or t1 <= t0:
        return {"cpu_s": None, "wall_s": round(t1 - t0, 3), "share_of_one_core": None}
    return {
        "cpu_s": round(c1 - c0, 3),
        "wall_s": round(t1 - t0, 3),
        "share_of_one_core": round((c1 - c0) / (t1 - t0), 4),
    }


class RssSampler:
    """Samples a process's resident memory every ``period_s`` from a thread until :meth:`stop` or its end.

    ``samples`` are ``(seconds since start, VmRSS KiB)``; ``peak_kib`` is the kernel's high-water mark (VmHWM)
    at the last sample, which also covers peaks between samples.
    """

    def __init__(self, pid: int, period_s: float) -> None:
        self.pid, self.period_s = pid, period_s
        self.samples: list[tuple[float, int]] = []
        self.peak_kib = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="alphanav-rss", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        t0 = time.monotonic()
        while not self._stop.is_set():
            status = _status_kib(self.pid)
            if not status:
                return
            self.samples.append((round(time.monotonic() - t0, 3), status["VmRSS"]))
            self.peak_kib = status.get("VmHWM", self.peak_kib)
            self._stop.wait(self.period_s)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


def measure(
    source: str,
    duration_s: float,
    skip_s: float,
    tmp: Path,
    fifo: int = 0,
    rss_period_s: float = 0.0,
    rate_hz: float = 1000.0,
) -> dict[str, Any]:
    """One run of the daemon (see the module docstring); with ``rss_period_s`` > 0 the result also has ``rss``:
    the daemon's resident memory sampled at that period (``samples`` of (s, KiB), ``peak_kib``). ``rate_hz``: the
    IMU rate of the ``hil`` sender's simulation (its GPS stays at the scenario's rate).

    What is measured does not depend on how fast the machine is: the sender starts once the daemon has logged
    ``started`` (not after a guessed sleep); ``hil`` runs until the sender has sent ``duration_s`` of data, then
    the daemon is stopped with SIGTERM (it publishes all it computed) and the subscriber waits for every state
    it published; ``skip_s`` leaves out the states of the first seconds of estimator time, not of wall time.
    """
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    cmd = [sys.executable, "-m", "alphanav.tools.cli", "run"]
    udp = 0
    if source == "demo":
        cmd += ["--duration", str(duration_s), "--demo", "--no-screen", "--listen", endpoint]
    else:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            udp = s.getsockname()[1]
        cmd += ["--config", str(_hil_config(tmp, udp, endpoint, fifo))]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    rss = RssSampler(proc.pid, rss_period_s) if rss_period_s > 0 else None
    lines: list[str] = []
    started = threading.Event()

    def read_stderr() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append(line)
            if "event=started" in line:
                started.set()
        started.set()  # it ended without starting: the checks below report it

    reader = threading.Thread(target=read_stderr, name="alphanav-bench-stderr", daemon=True)
    reader.start()
    frame, publish = [], []
    lock = threading.Lock()
    t_first: list[float] = []

    def on_state(r: ReceivedState) -> None:
        if not t_first:
            t_first.append(r.message.time)
        if r.message.time - t_first[0] < skip_s:
            return
        with lock:
            publish.append(r.latency_s)
            if r.frame_latency_s is not None and r.clock == "monotonic":
                frame.append(r.frame_latency_s)

    cfg = SessionConfig(connect=(endpoint,), listen=(), multicast_scouting=False)
    sender = None
    cpu: dict[str, Any] = {}
    try:
        started.wait(120.0)  # a hang guard: a loaded machine takes seconds to import and open everything
        with open_session(cfg) as session, NavSubscriber(session, vehicle="demo", on_state=on_state) as sub:
            if source == "hil":
                from alphanav.tools.daemon.demo import demo_errors
                from alphanav.tools.sim import Simulator
                from alphanav.tools.sim.live import LiveSender, UdpLink

                sim = Simulator("car-figure8", duration_s=duration_s, seed=1, errors=demo_errors(), rate_hz=rate_hz)
                sender = LiveSender(sim, udp=UdpLink(port=udp), chunk_s=0.1).start()
                # the daemon's CPU over the steady run: from skip_s of sending (start-up done) to the sender's end
                sender.join(min(skip_s, 0.5 * duration_s))
                before = (time.monotonic(), _cpu_s(proc.pid))
                sender.join(duration_s + 600.0)
                cpu = cpu_share(proc.pid, before, (time.monotonic(), _cpu_s(proc.pid)))
                if proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
            proc.wait(duration_s + 600.0)
            reader.join(10.0)
            published = _published(lines)
            deadline = time.monotonic() + 30.0  # what the daemon published before it exited is on its way
            while sub.stats().received < published and time.monotonic() < deadline:
                time.sleep(0.02)
            stats = sub.stats()
    finally:
        if rss is not None:
            rss.stop()
        if sender is not None:
            sender.stop()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        reader.join(10.0)
        if proc.stderr is not None:
            proc.stderr.close()
    stderr = "".join(lines)
    groups = {g: dict(kv.split("=", 1) for kv in rest.split()) for g, rest in _FINAL.findall(stderr)}
    daemon = groups.get("pipeline", {})
    dropped = sum(int(c.get("queue_dropped", 0)) for c in groups.values())
    # one source runs inline (no queue): a reader that falls behind loses datagrams in the socket's buffer instead
    kernel = sum(int(c.get("kernel_dropped", 0)) for c in groups.values())
    memory = {"rss": {"samples": rss.samples, "peak_kib": rss.peak_kib}} if rss is not None else {}
    with lock:
        return {
            **memory,
            "exit_status": proc.returncode,
            "frame_to_subscriber": _percentiles(frame),
            "publish_to_subscriber": _percentiles(publish),
            "received": stats.received,
            "gaps": stats.gaps,
            "lost": stats.lost,
            "daemon_frame_to_publish_us": {k: int(v) for k, v in daemon.items() if k.startswith("latency_")},
            "daemon_states": int(daemon.get("states", 0)),
            "daemon_queue_dropped": dropped,
            "daemon_kernel_dropped": kernel,
            "messages_sent": sender.sent_mavlink if sender is not None else 0,
            "messages_read": sum(int(c.get("frames", 0)) for c in groups.values()),
            "daemon_cpu": cpu,
        }


def _published(lines: list[str]) -> int:
    """``published=`` of the daemon's ``stopped`` line (0 without one)."""
    for line in reversed(lines):
        if "event=stopped" in line:
            found = re.search(r" published=(\d+)", line)
            return int(found.group(1)) if found else 0
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m alphanav.tools.bench.daemon_latency", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--source", choices=["hil", "demo"], default="hil")
    parser.add_argument("--duration-s", type=float, default=20.0)
    parser.add_argument(
        "--skip-s", type=float, default=3.0, help="leave out the first seconds of estimator time (start-up)"
    )
    parser.add_argument("--fifo", type=int, default=0, help="hil: [realtime] sched_fifo_priority of the daemon")
    parser.add_argument("--rate-hz", type=float, default=1000.0, help="hil: the sender's IMU rate (issue 18: 4000)")
    args = parser.parse_args(argv)
    if args.source != "hil" and args.rate_hz != 1000.0:
        parser.error("--rate-hz applies to --source hil (the demo's rate is its own)")
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        result = measure(args.source, args.duration_s, args.skip_s, Path(tmp), args.fifo, rate_hz=args.rate_hz)
    result["source"], result["sched_fifo_priority"], result["rate_hz"] = args.source, args.fifo, args.rate_hz
    result["load_avg_1min_before"] = load_before
    result["load_avg_1min_after"] = os.getloadavg()[0]
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
