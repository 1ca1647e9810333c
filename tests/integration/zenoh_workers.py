"""Processes of the Zenoh integration tests: ``python -m tests.integration.zenoh_workers ROLE [options]``.

Roles: ``router`` (a Python session in router mode, standing in for zenohd), ``publisher`` (a NavPublisher
sending :func:`bridge.testing.distinct_nav_state` states at a fixed rate) and ``subscriber`` (a NavSubscriber
checking every state it receives against the state its ``seq`` stands for).

Each prints JSON lines on stdout, one per event (``{"event": "ready", ...}``), and reads commands on stdin, one
per line (``go``, ``stop``); end of stdin means "close cleanly and exit".
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from typing import Any

import zenoh

from alphanav.bridge.client import NavSubscriber, ReceivedState
from alphanav.bridge.publisher import NavPublisher, PublisherConfig
from alphanav.bridge.session import SessionConfig, open_session
from alphanav.bridge.testing import distinct_nav_state, wait_until
from alphanav.bridge.tracking import percentiles

_print_lock = threading.Lock()


def emit(event: str, **fields: Any) -> None:
    """One event as a JSON line on stdout."""
    with _print_lock:
        sys.stdout.write(json.dumps({"event": event, **fields}) + "\n")
        sys.stdout.flush()


class Commands:
    """Lines from stdin, read on a thread; EOF is the command "eof"."""

    def __init__(self) -> None:
        self._lines: list[str] = []
        self._cond = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in sys.stdin:
            with self._cond:
                self._lines.append(line.strip())
                self._cond.notify_all()
        with self._cond:
            self._lines.append("eof")
            self._cond.notify_all()

    def wait(self, *names: str, timeout_s: float | None = None) -> str | None:
        """Block until one of ``names`` (or "eof") arrives; returns it, or None on timeout."""
        wanted = {*names, "eof"}
        with self._cond:
            found = self._cond.wait_for(lambda: any(line in wanted for line in self._lines), timeout_s)
            if not found:
                return None
            line = next(line for line in self._lines if line in wanted)
            if line != "eof":  # end of input stays seen by every later wait
                self._lines.remove(line)
            return line

    def seen(self, name: str) -> bool:
        with self._cond:
            return name in self._lines or "eof" in self._lines


def session_config(args: argparse.Namespace) -> SessionConfig:
    return SessionConfig(
        mode=args.mode,
        connect=tuple(args.connect),
        listen=tuple(args.listen),
        multicast_scouting=False,
    )


def run_router(args: argparse.Namespace, commands: Commands) -> None:
    with open_session(SessionConfig(mode="router", listen=tuple(args.listen), multicast_scouting=False)):
        emit("ready")
        commands.wait("stop")


def run_publisher(args: argparse.Namespace, commands: Commands) -> None:
    config = PublisherConfig(vehicle=args.vehicle, queue_depth=args.queue_depth, health_period_s=0.5)
    with open_session(session_config(args)) as session, NavPublisher(session, config) as pub:
        emit("ready", run_id=pub.run_id)
        command = probe_until(session, args.probe_key, commands, "go", "burst")
        if args.wait_matching and not wait_until(lambda: pub.matching, 10.0):
            emit("error", message="no subscriber matched within 10 s")
            return
        if command == "burst":
            run_burst(pub, args)
        else:
            run_paced(pub, session, args, commands)
        pub.flush(5.0)
        emit("done", stats=_stats_dict(pub))
        commands.wait("stop")


def probe_until(session: zenoh.Session, key: str | None, commands: Commands, *names: str) -> str | None:
    """Wait for one of the commands ``names``, putting a probe on ``key`` every 20 ms meanwhile (if a key is given).

    A subscriber that received a probe has had every declaration it made before its probe subscriber reach this
    publisher (one session's declarations travel in order), so the test can wait for each subscriber's "probed"
    before saying "go", however slowly a loaded machine propagates them: no state is published to a subscriber
    that this publisher does not know yet. Zenoh's matching status says only that some subscriber matches.
    """
    if key is None:
        return commands.wait(*names)
    while True:
        session.put(key, b"probe")
        line = commands.wait(*names, timeout_s=0.02)
        if line is not None:
            return line


def run_paced(pub: NavPublisher, pub_session: zenoh.Session, args: argparse.Namespace, commands: Commands) -> None:
    """Publish ``count`` states at ``rate_hz``, like a sensor: after a stall, catch up at once."""
    period = 1.0 / args.rate_hz
    costs = []
    t_next = time.monotonic()
    for seq in range(args.count):
        if commands.seen("stop"):
            break
        delay = t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        t_next += period
        state = distinct_nav_state(seq)
        t0 = time.perf_counter()
        pub.publish(state, t_recv_mono=time.monotonic())
        costs.append(time.perf_counter() - t0)
        if seq % 1000 == 999:
            emit("progress", seq=seq)
        if seq + 1 == args.hold_at:  # wait for the test to say the others are ready; a sensor would not
            emit("holding", next_seq=seq + 1)
            if probe_until(pub_session, args.probe_key, commands, "go") != "go":
                break
            t_next = time.monotonic()
    summary = percentiles(costs)
    emit("published", count=len(costs), publish_cost_p50_s=summary.p50, publish_cost_p99_s=summary.p99)


def run_burst(pub: NavPublisher, args: argparse.Namespace) -> None:
    """Publish ``count`` states as fast as possible (the output side is expected to fall behind)."""
    for seq in range(args.count):
        pub.publish(distinct_nav_state(seq))
    emit("burst_done", stats=_stats_dict(pub))


def _stats_dict(pub: NavPublisher) -> dict[str, Any]:
    stats = pub.stats()
    return {
        "states_in": stats.states_in,
        "accepted": stats.accepted,
        "published": stats.published,
        "dropped": stats.dropped,
        "queued": stats.queued,
    }


class Checker:
    """Checks each received state: order, equality with what its seq stands for, and gaps."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.pub_seqs: list[int] = []
        self.mismatches = 0
        self.not_increasing = 0
        self.from_query: list[int] = []
        self.latencies: list[float] = []
        self.frame_latencies: list[float] = []
        self.restarts = 0
        self.gap_events: list[tuple[int, int]] = []  # (pub_seq after the gap, states missed)

    def __call__(self, received: ReceivedState) -> None:
        msg = received.message
        with self.lock:
            if received.to_nav_state() != distinct_nav_state(msg.seq):
                self.mismatches += 1
            if self.pub_seqs and msg.pub_seq <= self.pub_seqs[-1] and received.check.verdict.value != "restart":
                self.not_increasing += 1
            if received.check.missed:
                self.gap_events.append((msg.pub_seq, received.check.missed))
            self.pub_seqs.append(msg.pub_seq)
            if received.from_query:
                self.from_query.append(msg.pub_seq)
            else:
                self.latencies.append(received.latency_s)
                if received.frame_latency_s is not None:
                    self.frame_latencies.append(received.frame_latency_s)

    def summary(self, sub: NavSubscriber) -> dict[str, Any]:
        stats = sub.stats()
        with self.lock:
            latency = percentiles(self.latencies)
            frame = percentiles(self.frame_latencies)
            return {
                "received": len(self.pub_seqs),
                "first_pub_seq": self.pub_seqs[0] if self.pub_seqs else None,
                "last_pub_seq": self.pub_seqs[-1] if self.pub_seqs else None,
                "distinct": len(set(self.pub_seqs)),
                "mismatches": self.mismatches,
                "not_increasing": self.not_increasing,
                "from_query": self.from_query,
                "gap_events": self.gap_events,
                "gaps": stats.gaps,
                "lost": stats.lost,
                "restarts": stats.restarts,
                "duplicates": stats.duplicates,
                "out_of_order": stats.out_of_order,
                "decode_errors": stats.decode_errors,
                "latency_p50_s": latency.p50,
                "latency_p99_s": latency.p99,
                "frame_latency_p50_s": frame.p50,
                "frame_latency_p99_s": frame.p99,
            }


def run_subscriber(args: argparse.Namespace, commands: Commands) -> None:
    checker = Checker()
    probed = threading.Event()
    losses = [0]  # publisher liveliness lost so far: a probe after a loss is reported again, with this round

    def on_liveliness(alive: bool) -> None:
        if not alive:
            losses[0] += 1
            probed.clear()
        emit("alive", alive=alive)

    with (
        open_session(session_config(args)) as session,
        NavSubscriber(
            session,
            vehicle=args.vehicle,
            on_state=checker,
            on_liveliness=on_liveliness,
            fetch_latest=args.fetch_latest,
        ) as sub,
    ):
        if args.probe_key is not None:  # declared after the state subscription: see probe_until

            def on_probe(_sample: zenoh.Sample) -> None:
                if not probed.is_set():
                    probed.set()
                    emit("probed", round=losses[0])

            probe_sub = session.declare_subscriber(args.probe_key, on_probe)
        emit("ready", latest=checker.from_query)
        deadline = time.monotonic() + args.timeout_s
        while time.monotonic() < deadline:
            if commands.wait("stop", "summary", timeout_s=0.05) is not None:
                break
            if args.expect and sub.stats().last_pub_seq == args.expect - 1:
                break
        emit("summary", **checker.summary(sub))
        if args.probe_key is not None:
            probe_sub.undeclare()
        commands.wait("stop")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="zenoh_workers")
    parser.add_argument("role", choices=["router", "publisher", "subscriber"])
    parser.add_argument("--mode", default="peer", choices=["peer", "client"])
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--vehicle", default="itest")
    parser.add_argument("--rate-hz", type=float, default=1000.0)
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--queue-depth", type=int, default=1024)
    parser.add_argument("--expect", type=int, default=0, help="subscriber: stop once pub_seq EXPECT-1 arrived")
    parser.add_argument("--timeout-s", type=float, default=30.0)
    parser.add_argument("--no-fetch-latest", dest="fetch_latest", action="store_false")
    parser.add_argument("--hold-at", type=int, default=0, help="publisher: after HOLD_AT states, wait for another 'go'")
    parser.add_argument("--probe-key", help="publisher: put probes here until 'go'; subscriber: say 'probed' at one")
    parser.add_argument("--wait-matching", action="store_true", help="publisher: start once a subscriber matches")
    args = parser.parse_args(argv)
    commands = Commands()
    {"router": run_router, "publisher": run_publisher, "subscriber": run_subscriber}[args.role](args, commands)


if __name__ == "__main__":
    main()
