"""``alphanav run`` as a process: end to end from simulated MAVLink over UDP to a Zenoh subscriber in this
process (rate, no gaps, errors within the filter's 3 sigma), the README's run command (the built-in demo), and
signals with systemd's notify protocol (READY, WATCHDOG, STATUS, STOPPING; SIGTERM exits 0 losing nothing)."""

from __future__ import annotations

import signal
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from alphanav.bridge.client import ReceivedState
from alphanav.bridge.testing import free_tcp_port
from alphanav.tools.bench.daemon_latency import hil_config_text
from alphanav.tools.daemon.config import DEFAULT_CONFIG_PATH
from alphanav.tools.daemon.output import read_states
from alphanav.tools.sim.live import LiveSender, UdpLink
from tests.integration.daemon_helpers import judge, simulator, truth
from tests.integration.daemon_process import NotifySocket, daemon_process, received_as_dict, subscriber

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick


class Collector:
    """States received on a Zenoh thread, kept in order."""

    def __init__(self) -> None:
        self.states: list[ReceivedState] = []
        self._lock = threading.Lock()

    def __call__(self, r: ReceivedState) -> None:
        with self._lock:
            self.states.append(r)

    def count(self) -> int:
        with self._lock:
            return len(self.states)

    def wait_for(self, n: int, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while self.count() < n:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True

    def wait_for_time(self, t: float, timeout_s: float) -> bool:
        """Wait for a state of estimator time ``t`` or later (the sender's data worked off, however slowly)."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:
                if self.states and self.states[-1].message.time >= t:
                    return True
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_hil_over_udp_to_a_zenoh_subscriber_at_the_configured_rate_within_3_sigma(tmp_path: Path) -> None:
    udp, endpoint = _free_udp_port(), f"tcp/127.0.0.1:{free_tcp_port()}"
    config = tmp_path / "hil.toml"
    text = hil_config_text(udp_port=udp, endpoint=endpoint, vehicle="e2e", output="max_rate_hz = 200.0")
    # the whole run fits in the reader's queue: on a starved machine the estimator falls behind the sender by more
    # than the default 8,192 samples, and that overflow is dropped and counted by design (test_daemon_parts.py);
    # this test is about every epoch arriving, not that policy
    config.write_text(text + "\n[pipeline]\nqueue_depth = 100000\n")
    duration_s, seed = 10.0, 5
    got = Collector()
    with daemon_process("--config", str(config), "--out", str(tmp_path / "out.jsonl")) as daemon:
        daemon.wait_event("started")
        with subscriber(endpoint, "e2e", tmp_path, got) as sub:
            with LiveSender(simulator("car-figure8", duration_s, seed), udp=UdpLink(port=udp)) as sender:
                assert sender.join(timeout=300.0)  # a hang guard
            # the daemon has worked off the last epoch sent (at 200 Hz a state within 5 ms of it); a hang guard
            assert got.wait_for_time(duration_s - 0.007, 120.0), "the last epochs sent never came out"
            # SIGTERM loses nothing the daemon received: what it published is what the subscriber must get
            daemon.proc.send_signal(signal.SIGTERM)
            assert daemon.wait() == 0
            stopped = daemon.wait_event("stopped")
            assert got.wait_for(int(stopped["published"]), 60.0)  # in flight when it exited; a hang guard
            n = got.count()
            stats = sub.stats()
    assert int(stopped["published"]) == n == stats.received and int(stopped["queued"]) == 0
    assert stats.gaps == 0 and stats.lost == 0
    times = np.array([r.message.time for r in got.states])
    assert [r.message.pub_seq for r in got.states] == list(range(n))
    assert np.allclose(np.diff(times), 0.005, atol=1e-6)  # 200 Hz of estimator time, every one of them
    assert n > 0.85 * (duration_s - 1.0) * 200  # all but levelling and the first fix
    verdict = judge((received_as_dict(r) for r in got.states), truth("car-figure8", duration_s, seed), settle_s=4.0)
    assert verdict.n > 800 and verdict.inside_3sigma >= 0.95, verdict
    # the --out file has every epoch (1 kHz), of which the published states are every fifth
    written = read_states(tmp_path / "out.jsonl")
    assert len(written) == int(stopped["states"]) == int(stopped["written"])
    assert [s["seq"] for s in written][::5][:n] == [r.message.seq for r in got.states]


@pytest.mark.skipif(DEFAULT_CONFIG_PATH.exists(), reason=f"{DEFAULT_CONFIG_PATH} exists: run would not be the demo")
def test_the_readme_run_command_starts_the_demo_and_publishes(tmp_path: Path) -> None:
    got = Collector()
    # a race of 4 s of simulated time (4,000 epochs at 1 kHz), which ends the demo once the sources have read it
    # all: how many states it makes does not depend on how fast this machine sends them (a wall-clock --duration
    # did); the --duration is only a hang guard
    with daemon_process("--race", "4", "--duration", "300") as daemon:
        demo = daemon.wait_event("demo")  # where to connect, as the log says (7447 or a free port)
        assert demo["watch"] == f"alphanav echo --vehicle demo --no-multicast-scouting --connect {demo['zenoh']}"
        with subscriber(demo["zenoh"], "demo", tmp_path, got):
            assert got.wait_for(1000, 60.0), "the demo published fewer than 1000 states"  # a hang guard
            assert daemon.wait(300.0) == 0  # the race's end ends it; a hang guard
        stopped = daemon.wait_event("stopped")
        assert daemon.events_named("stopping")[0]["reason"] == "the simulated race is over"
    assert not daemon.events_named("demo_unread")
    assert daemon.events_named("ready") and int(stopped["published"]) == int(stopped["states"]) > 3000
    screen = "".join(daemon.stdout)
    for part in ("alphanav demo: drone-race", "demo-can", "angular_acceleration", "demo-mavlink", "vs truth"):
        assert part in screen
    errors = [float(x.split(" m (")[0]) for x in screen.split("vs truth    position ")[1:]]
    assert errors and max(errors) < 5.0  # metres from the simulated truth, on every screen shown


def test_sigterm_with_systemd_notify_stops_cleanly_and_loses_nothing(tmp_path: Path) -> None:
    notify = NotifySocket(tmp_path / "notify.sock")
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    env = {"NOTIFY_SOCKET": str(notify.path), "WATCHDOG_USEC": "200000"}  # a ping every 0.1 s
    got = Collector()
    try:
        args = ("--demo", "--no-screen", "--listen", endpoint, "--duration", "120")
        with daemon_process(*args, env=env) as daemon:
            daemon.wait_event("started")
            with subscriber(endpoint, "demo", tmp_path, got) as sub:
                assert notify.receive_until(lambda m: notify.index("READY=1") is not None, 30.0)
                ready = notify.index("READY=1")
                assert ready is not None
                after = lambda key: notify.index(key, after=ready)  # noqa: E731
                assert notify.receive_until(lambda m: after("WATCHDOG=1") and after("STATUS="), 10.0)
                assert got.wait_for(500, 20.0)
                daemon.proc.send_signal(signal.SIGTERM)
                assert daemon.wait() == 0
                stopped = daemon.wait_event("stopped")
                assert got.wait_for(int(stopped["published"]), 10.0)
                stats = sub.stats()
            assert notify.receive_until(lambda m: notify.index("STOPPING=1") is not None, 5.0)
    finally:
        notify.close()
    # READY once, then pings and status lines, STOPPING last
    stopping = notify.index("STOPPING=1")
    assert stopping is not None and stopping > notify.index("WATCHDOG=1", after=ready)  # type: ignore[operator]
    assert sum("READY=1" in m for m in notify.messages) == 1
    assert notify.messages[ready][1].startswith("STATUS=first state published: AAINS")
    status = [line for m in notify.messages[ready + 1 :] for line in m if line.startswith("STATUS=AAINS")]
    assert status and "demo-can" in status[-1] and "health" in status[-1]
    assert daemon.events_named("stopping")[0]["reason"] == "SIGTERM"
    # every state computed was published and received: nothing lost on the way out
    assert int(stopped["states"]) == int(stopped["published"]) == stats.received == got.count()
    assert int(stopped["queued"]) == 0 and stats.gaps == 0 and stats.lost == 0
    assert [r.message.pub_seq for r in got.states] == list(range(got.count()))


def test_sighup_reloads_log_level_and_decimation_and_refuses_a_broken_file(tmp_path: Path) -> None:
    udp, endpoint = _free_udp_port(), f"tcp/127.0.0.1:{free_tcp_port()}"
    text = hil_config_text(udp_port=udp, endpoint=endpoint, vehicle="hup")
    config = tmp_path / "hup.toml"
    config.write_text(text)
    with daemon_process("--config", str(config)) as daemon:
        started = daemon.wait_event("started")
        with subscriber(endpoint, "hup", tmp_path, Collector()) as sub:
            assert sub.wait_alive(True, timeout_s=10.0)  # connected: the daemon's liveliness token is seen
            status = sub.fetch_status(timeout_s=5.0)
            assert status is not None and status.settings.every_n == 1 and status.daemon is not None
            assert status.daemon.config_digest == started["digest"]
            assert status.daemon.counters["hil"]["queue_depth"] == 0  # the provider answers from Zenoh's thread
            assert "timed_out" in status.daemon.counters["hil"] and "pipeline" in status.daemon.counters
            changed = text.replace('vehicle = "hup"', 'vehicle = "hup"\nevery_n = 4')
            changed = changed.replace('mode = "AAINS"', 'mode = "AAINS"\nuse_gps = true\n[log]\nlevel = "info"')
            changed = changed.replace("velocity_std_mps = 10.0", "velocity_std_mps = 5.0")
            config.write_text(changed)
            daemon.proc.send_signal(signal.SIGHUP)
            reload = daemon.wait_event("reload")
            assert reload["needs_restart"] == "estimator"
            assert sub.fetch_status(timeout_s=5.0).settings.every_n == 4  # type: ignore[union-attr]
            config.write_text(changed.replace("every_n = 4", "every_n = 0"))
            daemon.proc.send_signal(signal.SIGHUP)
            deadline = time.monotonic() + 10.0
            while len(daemon.events_named("reload")) < 2 and time.monotonic() < deadline:
                time.sleep(0.05)
            refused = daemon.events_named("reload")[1]
            assert (
                refused["result"] == "refused, nothing changed"
                and "output.every_n: expected an integer >= 1, got 0" in refused["error"]
            )
            assert sub.fetch_status(timeout_s=5.0).settings.every_n == 4  # type: ignore[union-attr]
        daemon.proc.send_signal(signal.SIGINT)
        assert daemon.wait() == 0
    assert daemon.events_named("stopping")[0]["reason"] == "SIGINT"
