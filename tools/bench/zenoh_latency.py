"""Benchmark of the Zenoh bridge: publish cost per state and latency to a subscriber in another process.

``python -m alphanav.tools.bench.zenoh_latency [--rate-hz 1000] [--duration-s 5] [--repeats 3] [--via-router]`` prints
JSON. Everything runs on tcp/127.0.0.1 with multicast scouting off: a NavPublisher in this process publishes
:func:`bridge.testing.distinct_nav_state` states at a fixed rate, like the daemon at 1 kHz, and a NavSubscriber
in a child process records, for every state, the time from the ``publish()`` call (passed as the frame's receive
time ``t_recv_mono``) and from the publication (``t_pub_mono``) to its own callback, on the host's monotonic
clock. With ``--via-router`` both are clients of a router in a third process.

Figures are medians over the repeats of each run's percentiles; on a shared machine, quote them with its load.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import statistics
import sys
import time
from typing import Any

from alphanav.bridge.client import NavSubscriber, ReceivedState
from alphanav.bridge.publisher import NavPublisher, PublisherConfig
from alphanav.bridge.schema import encode_state, mono_clock_id, state_message
from alphanav.bridge.session import SessionConfig, open_session
from alphanav.bridge.testing import distinct_nav_state, loopback_endpoint, wait_until
from alphanav.bridge.tracking import percentiles

_VEHICLE = "bench"


def _us(values: list[float]) -> dict[str, float]:
    summary = percentiles(values)
    return {"p50": summary.p50 * 1e6, "p99": summary.p99 * 1e6, "max": summary.max * 1e6}


def _ms(values: list[float]) -> dict[str, float]:
    summary = percentiles(values)
    return {"p50": summary.p50 * 1e3, "p99": summary.p99 * 1e3, "max": summary.max * 1e3}


def measure_serialize_cost(*, n_states: int = 20_000, payload_format: str = "json") -> dict[str, Any]:
    """CPU time per state of building and serializing the wire message (the publishing thread's work before
    ``put``), us: ``{"p50", "p99", "max", "payload_bytes"}``."""
    states = [distinct_nav_state(seq) for seq in range(n_states)]
    costs = []
    size = 0
    clock_id = mono_clock_id()
    for seq, state in enumerate(states):
        t0 = time.perf_counter()
        payload = encode_state(
            state_message(
                state, run_id="r", pub_seq=seq, t_pub_mono=1.0, t_pub_unix=2.0, t_recv_mono=0.5, mono_clock_id=clock_id
            ),
            payload_format,
        )
        costs.append(time.perf_counter() - t0)
        size = len(payload)
    return {**_us(costs), "payload_bytes": size}


# ----------------------------------------------------------------------------------------------------------------
# Child processes


def _router_main(endpoint: str, ready: Any, stop: Any) -> None:
    with open_session(SessionConfig(mode="router", listen=(endpoint,), multicast_scouting=False)):
        ready.set()
        stop.wait(120)


def _subscriber_main(session_kwargs: dict[str, Any], n_states: int, ready: Any, results: Any) -> None:
    from_call: list[float] = []
    from_put: list[float] = []
    seqs: list[int] = []

    def on_state(received: ReceivedState) -> None:
        if received.from_query:
            return
        seqs.append(received.message.pub_seq)
        from_put.append(received.latency_s)
        if received.frame_latency_s is not None:
            from_call.append(received.frame_latency_s)

    session = open_session(SessionConfig(**session_kwargs))
    with session, NavSubscriber(session, vehicle=_VEHICLE, on_state=on_state, fetch_latest=False) as sub:
        ready.set()
        wait_until(lambda: sub.stats().last_pub_seq == n_states - 1, n_states / 100.0 + 30.0, 0.01)
        time.sleep(0.2)  # anything late still counts
        stats = sub.stats()
    results.put({"from_call": from_call, "from_put": from_put, "received": len(set(seqs)), "lost": stats.lost})


# ----------------------------------------------------------------------------------------------------------------


def measure_latency(
    *,
    rate_hz: float = 1000.0,
    duration_s: float = 5.0,
    payload_format: str = "json",
    via_router: bool = False,
) -> dict[str, Any]:
    """Publish at ``rate_hz`` for ``duration_s`` to a subscriber in another process.

    Returns
    -------
    dict
        ``publish_call_us`` (p50, p99, max of the ``publish()`` call: what the estimator's thread pays),
        ``latency_ms`` with ``call_to_callback`` (``publish()`` -> subscriber callback) and ``put_to_callback``
        (publication -> callback), ``states_sent``, ``states_received``, ``lost`` (states the subscriber never
        received, and the gaps it reported) and ``publisher_drops`` (the publisher's own counters).
    """
    ctx = mp.get_context("spawn")
    n_states = round(rate_hz * duration_s)
    endpoint = loopback_endpoint()
    children = []
    stop = ctx.Event()
    if via_router:
        router_ready = ctx.Event()
        router = ctx.Process(target=_router_main, args=(endpoint, router_ready, stop), daemon=True)
        router.start()
        children.append(router)
        if not router_ready.wait(30):
            raise RuntimeError("the router process did not start")
        pub_session = {"mode": "client", "connect": (endpoint,), "multicast_scouting": False}
        sub_session = dict(pub_session)
    else:
        pub_session = {"listen": (endpoint,), "multicast_scouting": False}
        sub_session = {"connect": (endpoint,), "listen": (), "multicast_scouting": False}
    try:
        session = open_session(SessionConfig(**pub_session))  # type: ignore[arg-type]
        config = PublisherConfig(vehicle=_VEHICLE, payload_format=payload_format)
        with session, NavPublisher(session, config) as pub:
            ready, results = ctx.Event(), ctx.Queue()
            sub = ctx.Process(target=_subscriber_main, args=(sub_session, n_states, ready, results), daemon=True)
            sub.start()
            children.append(sub)
            if not ready.wait(30) or not wait_until(lambda: pub.matching, 10.0):
                raise RuntimeError("the subscriber process did not subscribe")
            states = [distinct_nav_state(seq) for seq in range(n_states)]
            call_costs = _publish_paced(pub, states, rate_hz)
            pub.flush(10.0)
            received = results.get(timeout=n_states / 100.0 + 60.0)
            stats = pub.stats()
    finally:
        stop.set()
        for child in children:
            child.join(10)
            if child.is_alive():
                child.kill()
    return {
        "rate_hz": rate_hz,
        "duration_s": duration_s,
        "payload_format": payload_format,
        "via_router": via_router,
        "publish_call_us": _us(call_costs),
        "latency_ms": {"call_to_callback": _ms(received["from_call"]), "put_to_callback": _ms(received["from_put"])},
        "states_sent": n_states,
        "states_received": received["received"],
        "lost": n_states - received["received"],
        "gaps_reported_lost": received["lost"],
        "publisher_drops": stats.dropped,
    }


def _publish_paced(pub: NavPublisher, states: list[Any], rate_hz: float) -> list[float]:
    """Publish at a fixed rate, as the daemon does at each epoch; returns each ``publish()`` call's duration, s."""
    period = 1.0 / rate_hz
    costs = []
    t_next = time.monotonic()
    for state in states:
        delay = t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        t_next += period
        t_call = time.monotonic()
        t0 = time.perf_counter()
        pub.publish(state, t_recv_mono=t_call)
        costs.append(time.perf_counter() - t0)
    return costs


def _median_of(runs: list[dict[str, Any]], *path: str) -> float:
    values = []
    for run in runs:
        value: Any = run
        for key in path:
            value = value[key]
        values.append(value)
    return statistics.median(values)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m alphanav.tools.bench.zenoh_latency", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--rate-hz", type=float, default=1000.0)
    parser.add_argument("--duration-s", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--format", dest="payload_format", choices=["json", "msgpack"], default="json")
    parser.add_argument("--via-router", action="store_true")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    runs = [
        measure_latency(
            rate_hz=args.rate_hz,
            duration_s=args.duration_s,
            payload_format=args.payload_format,
            via_router=args.via_router,
        )
        for _ in range(args.repeats)
    ]
    result = {
        "benchmark": "zenoh_latency",
        "command": " ".join(
            ["python -m alphanav.tools.bench.zenoh_latency", *(argv if argv is not None else sys.argv[1:])]
        ),
        "machine": {
            "cpus": os.cpu_count(),
            "load_avg_1min_before": load_before,
            "load_avg_1min_after": os.getloadavg()[0],
        },
        "median_of_repeats": {
            "publish_call_us_p50": _median_of(runs, "publish_call_us", "p50"),
            "publish_call_us_p99": _median_of(runs, "publish_call_us", "p99"),
            "call_to_callback_ms_p50": _median_of(runs, "latency_ms", "call_to_callback", "p50"),
            "call_to_callback_ms_p99": _median_of(runs, "latency_ms", "call_to_callback", "p99"),
            "put_to_callback_ms_p50": _median_of(runs, "latency_ms", "put_to_callback", "p50"),
            "put_to_callback_ms_p99": _median_of(runs, "latency_ms", "put_to_callback", "p99"),
            "lost_states": _median_of(runs, "lost"),
        },
        "serialize_us": measure_serialize_cost(payload_format=args.payload_format),
        "runs": runs,
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
