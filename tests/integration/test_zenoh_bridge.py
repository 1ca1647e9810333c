"""The bridge across processes, over real Zenoh sessions on tcp/127.0.0.1 with multicast scouting off.

Publisher, subscribers and routers are separate processes (``zenoh_workers``); a Python session in router mode
stands in for zenohd. Latency figures are printed for information only: performance is measured by
``python -m alphanav.tools.bench.zenoh_latency``, never asserted here.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable

import pytest

from alphanav.bridge.testing import loopback_endpoint

from .conftest import Worker

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick

Spawn = Callable[..., Worker]
NO_DROPS = {"queue_full": 0, "non_finite": 0, "encode_error": 0, "put_error": 0, "closed": 0}


def _report(name: str, summary: dict) -> None:
    print(
        f"{name}: received {summary['received']}, lost {summary['lost']}, latency p50 "
        f"{summary['latency_p50_s'] * 1e3:.3f} ms p99 {summary['latency_p99_s'] * 1e3:.3f} ms, frame->subscriber p50 "
        f"{summary['frame_latency_p50_s'] * 1e3:.3f} ms p99 {summary['frame_latency_p99_s'] * 1e3:.3f} ms"
    )


def test_1khz_for_10s_peer_to_peer_every_state_arrives_in_order_and_equal(spawn: Spawn) -> None:
    endpoint = loopback_endpoint()
    count = 10_000
    sub = spawn("subscriber", "--listen", endpoint, "--expect", str(count), "--timeout-s", "60", "--no-fetch-latest")
    sub.wait_event("ready")
    pub = spawn("publisher", "--connect", endpoint, "--count", str(count), "--rate-hz", "1000", "--wait-matching")
    pub.wait_event("ready")
    sub.wait_event("alive", alive=True)
    pub.send("go")
    done = pub.wait_event("done", timeout_s=40)
    summary = sub.wait_event("summary", timeout_s=20)
    _report("peer-to-peer 1 kHz x 10 s", summary)
    assert done["stats"]["published"] == count and done["stats"]["dropped"] == NO_DROPS, done["stats"]
    assert (summary["received"], summary["distinct"]) == (count, count)
    assert (summary["first_pub_seq"], summary["last_pub_seq"]) == (0, count - 1)
    assert summary["not_increasing"] == 0, "states arrived out of order"
    assert summary["mismatches"] == 0, "a decoded state differs from the state sent"
    assert (summary["gaps"], summary["lost"], summary["decode_errors"]) == (0, 0, {})


def _clients_of_a_router(spawn: Spawn, endpoint: str, count: int, *sub_args: str) -> tuple[Worker, Worker, Worker]:
    """A router, and a subscriber and a publisher of ``count`` states as its clients, connected and ready."""
    router = spawn("router", "--listen", endpoint)
    router.wait_event("ready")
    client = ("--mode", "client", "--connect", endpoint)
    sub = spawn("subscriber", *client, "--expect", str(count), "--no-fetch-latest", *sub_args)
    pub = spawn("publisher", *client, "--count", str(count), "--wait-matching")
    sub.wait_event("ready")
    pub.wait_event("ready")
    sub.wait_event("alive", alive=True)
    return router, sub, pub


def test_clients_of_a_router_receive_every_state(spawn: Spawn) -> None:
    count = 2000
    _, sub, pub = _clients_of_a_router(spawn, loopback_endpoint(), count)
    pub.send("go")
    pub.wait_event("done", timeout_s=30)
    summary = sub.wait_event("summary")
    _report("client -> router -> client 1 kHz x 2 s", summary)
    assert (summary["received"], summary["distinct"], summary["last_pub_seq"]) == (count, count, count - 1)
    assert (summary["mismatches"], summary["not_increasing"], summary["lost"]) == (0, 0, 0)


def test_a_late_joiner_gets_the_latest_state_and_sees_the_token_go_on_close(spawn: Spawn) -> None:
    endpoint = loopback_endpoint()
    pub = spawn("publisher", "--listen", endpoint, "--count", "50")
    pub.wait_event("ready")
    pub.send("go")  # nobody listens yet
    assert pub.wait_event("done")["stats"]["published"] == 50
    sub = spawn("subscriber", "--connect", endpoint)
    ready = sub.wait_event("ready")
    assert ready["latest"] == [49]  # at once, from the latest-state queryable
    sub.wait_event("alive", alive=True)
    pub.send("stop")  # clean close: the token is undeclared
    assert pub.stop() == 0
    sub.wait_event("alive", alive=False)
    sub.send("summary")
    summary = sub.wait_event("summary")
    assert (summary["received"], summary["mismatches"], summary["lost"]) == (1, 0, 0)


def test_the_liveliness_token_goes_when_the_publisher_is_killed(spawn: Spawn) -> None:
    endpoint = loopback_endpoint()
    sub = spawn("subscriber", "--listen", endpoint, "--no-fetch-latest")
    sub.wait_event("ready")
    pub = spawn("publisher", "--connect", endpoint)
    pub.wait_event("ready")
    sub.wait_event("alive", alive=True)
    pub.kill()  # SIGKILL: no undeclaration; the closed link ends the token
    sub.wait_event("alive", alive=False, timeout_s=15)


def test_a_stalled_subscriber_never_stalls_the_publisher_and_every_drop_is_counted(spawn: Spawn) -> None:
    endpoint = loopback_endpoint()
    count = 30_000
    sub = spawn("subscriber", "--listen", endpoint, "--expect", str(count), "--no-fetch-latest")
    sub.wait_event("ready")
    pub = spawn("publisher", "--connect", endpoint, "--count", str(count), "--queue-depth", "64", "--wait-matching")
    pub.wait_event("ready")
    sub.wait_event("alive", alive=True)
    sub.signal(signal.SIGSTOP)  # its socket stops draining: the publisher's Zenoh queue blocks
    try:
        pub.send("burst")
        # publish() returned 30,000 times while the output was stuck (were it blocking, this would time out).
        burst = pub.wait_event("burst_done", timeout_s=20)["stats"]
    finally:
        sub.signal(signal.SIGCONT)
    assert burst["states_in"] == count and burst["dropped"]["queue_full"] > 0
    final = pub.wait_event("done", timeout_s=20)["stats"]
    summary = sub.wait_event("summary", timeout_s=20)
    dropped = final["dropped"]["queue_full"]
    assert final["published"] + dropped == count and final["queued"] == 0
    # Every loss happened in the publisher's queue and was counted there. The subscriber sees it as gaps, except
    # for states dropped before the first one it received (the burst starves the publishing thread at first), which
    # the first pub_seq it received accounts for.
    assert summary["received"] == final["published"]
    assert summary["lost"] + summary["first_pub_seq"] == dropped
    assert summary["last_pub_seq"] == count - 1  # the queue keeps the freshest states
    assert (summary["mismatches"], summary["not_increasing"]) == (0, 0)


def test_a_killed_and_restarted_subscriber_does_not_disturb_the_publisher(spawn: Spawn) -> None:
    endpoint = loopback_endpoint()
    count, hold_at = 4000, 2000
    # every start waits until each subscriber has received the publisher's probe, which proves the publisher knows
    # its state subscription (Zenoh's matching status says only that *some* subscriber matches); the publisher holds
    # after 2,000 states until the newcomer is probed too. The subscribers' timeouts only guard hangs.
    probe = ("--probe-key", "itest/probe")
    pub = spawn("publisher", "--listen", endpoint, "--count", str(count), "--hold-at", str(hold_at), *probe)
    pub.wait_event("ready")
    guard = ("--no-fetch-latest", "--timeout-s", "300", *probe)
    steady = spawn("subscriber", "--connect", endpoint, "--expect", str(count), *guard)
    victim = spawn("subscriber", "--connect", endpoint, *guard)
    for sub in (steady, victim):
        sub.wait_event("ready")
        sub.wait_event("alive", alive=True)
        sub.wait_event("probed")
    pub.send("go")
    pub.wait_event("progress", seq=999)
    victim.kill()
    pub.wait_event("holding", next_seq=hold_at)  # the publisher went on past the kill, undisturbed
    newcomer = spawn("subscriber", "--connect", endpoint, "--expect", str(count), *guard)
    newcomer.wait_event("ready")
    newcomer.wait_event("alive", alive=True)
    newcomer.wait_event("probed")
    pub.send("go")
    final = pub.wait_event("done", timeout_s=120)["stats"]  # a hang guard: done comes when all were published
    steady_summary = steady.wait_event("summary", timeout_s=120)  # when pub_seq count-1 arrived; a hang guard
    new_summary = newcomer.wait_event("summary", timeout_s=120)
    assert final["published"] == count and final["dropped"] == NO_DROPS
    assert (steady_summary["received"], steady_summary["lost"], steady_summary["mismatches"]) == (count, 0, 0)
    assert new_summary["last_pub_seq"] == count - 1 and new_summary["first_pub_seq"] > 1999
    assert new_summary["received"] == count - new_summary["first_pub_seq"]
    assert (new_summary["lost"], new_summary["mismatches"]) == (0, 0)


def test_a_router_restart_is_survived_and_the_gap_it_causes_is_reported(spawn: Spawn) -> None:
    endpoint = loopback_endpoint()
    count, hold_at = 6000, 3000
    # The publisher holds after 3,000 states (the router is killed after 1,000) until the subscriber has received
    # its probe through the restarted router: the subscription is routed again before the stream resumes, however
    # slowly a loaded machine reconnects (the publisher would otherwise finish into the void). The timeouts only
    # guard hangs.
    probe = ("--probe-key", "itest/probe")
    router = spawn("router", "--listen", endpoint)
    router.wait_event("ready")
    client = ("--mode", "client", "--connect", endpoint)
    sub = spawn("subscriber", *client, "--expect", str(count), "--no-fetch-latest", "--timeout-s", "300", *probe)
    pub = spawn("publisher", *client, "--count", str(count), "--wait-matching", "--hold-at", str(hold_at), *probe)
    sub.wait_event("ready")
    pub.wait_event("ready")
    sub.wait_event("alive", alive=True)
    pub.send("go")
    pub.wait_event("progress", seq=999)
    router.kill()
    sub.wait_event("alive", alive=False)  # the route to the publisher went with the router
    time.sleep(0.3)
    restarted = spawn("router", "--listen", endpoint)
    restarted.wait_event("ready")
    sub.wait_event("alive", alive=True, timeout_s=60)  # both clients reconnected
    pub.wait_event("holding", next_seq=hold_at)
    sub.wait_event("probed", round=1, timeout_s=60)  # its subscription reached the publisher through the new router
    pub.send("go")
    final = pub.wait_event("done", timeout_s=120)["stats"]
    summary = sub.wait_event("summary", timeout_s=120)
    _report("across a router restart", summary)
    assert final["published"] == count
    assert summary["last_pub_seq"] == count - 1, "the stream did not resume after the router came back"
    assert summary["gaps"] >= 1 and summary["lost"] > 0
    assert summary["received"] + summary["lost"] == count  # every state accounted for: received or reported lost
    assert summary["restarts"] == 0  # the same publisher run, not a restart
    assert (summary["mismatches"], summary["not_increasing"]) == (0, 0)
