"""``alphanav echo`` as a separate process against a publisher in this process, over tcp/127.0.0.1."""

from __future__ import annotations

import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import msgspec
import pytest

from alphanav.bridge.publisher import NavPublisher, PublisherConfig
from alphanav.bridge.schema import NavStateMessage, StatusMessage
from alphanav.bridge.session import SessionConfig, open_session
from alphanav.bridge.testing import distinct_nav_state, loopback_endpoint, wait_until

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def publishing() -> Iterator[tuple[NavPublisher, str]]:
    endpoint = loopback_endpoint()
    config = SessionConfig(listen=(endpoint,), multicast_scouting=False)
    with open_session(config) as session, NavPublisher(session, PublisherConfig(vehicle="uav9")) as pub:
        yield pub, endpoint


def _echo(endpoint: str, *args: str) -> subprocess.Popen[bytes]:
    command = [sys.executable, "-m", "alphanav.tools.cli", "echo", "--vehicle", "uav9", "--no-multicast-scouting"]
    command += ["--connect", endpoint, "--duration", "20", *args]
    return subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _feed_until_done(pub: NavPublisher, proc: subprocess.Popen[bytes]) -> tuple[bytes, bytes]:
    """Publish paced states once echo subscribed, until it exits; returns its (stdout, stderr)."""
    assert wait_until(lambda: pub.matching or proc.poll() is not None, 15.0), "echo did not subscribe"
    stop = threading.Event()

    def feed() -> None:
        seq = 0
        while not stop.is_set():
            pub.publish(distinct_nav_state(seq))
            seq += 1
            stop.wait(0.002)

    feeder = threading.Thread(target=feed)
    feeder.start()
    try:
        out, err = proc.communicate(timeout=30)
    finally:
        stop.set()
        feeder.join()
    return out, err


def test_json_lines_are_the_states_published(publishing: tuple[NavPublisher, str]) -> None:
    pub, endpoint = publishing
    proc = _echo(endpoint, "--json", "--count", "25", "--no-latest")
    out, err = _feed_until_done(pub, proc)
    assert proc.returncode == 0, err.decode()
    lines = out.splitlines()
    assert len(lines) == 25
    messages = [msgspec.json.decode(line, type=NavStateMessage) for line in lines]
    first = messages[0].seq
    assert [m.seq for m in messages] == list(range(first, first + 25))
    assert all(m.to_nav_state() == distinct_nav_state(m.seq) for m in messages)
    summary = re.search(rb"received (\d+), gaps 0, lost 0", err)  # the closing summary goes to stderr
    assert summary is not None and int(summary.group(1)) >= 25, err.decode()


def test_human_view_shows_state_rate_latency_and_losses(publishing: tuple[NavPublisher, str]) -> None:
    pub, endpoint = publishing
    proc = _echo(endpoint, "--count", "200", "--refresh-hz", "20")
    out, err = _feed_until_done(pub, proc)
    assert proc.returncode == 0, err.decode()
    lines = [line for line in out.decode().splitlines() if line.startswith("seq ")]
    assert lines, out.decode()
    assert all("AAINS" in line and "°N" in line and "Hz" in line and "gaps 0 lost 0" in line for line in lines)
    assert "# publisher alive" in out.decode()
    assert "received" in err.decode()


def test_status_is_printed_as_json(publishing: tuple[NavPublisher, str]) -> None:
    pub, endpoint = publishing
    proc = _echo(endpoint, "--status")
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err.decode()
    status = msgspec.json.decode(out, type=StatusMessage)
    assert status.vehicle == "uav9" and status.run_id == pub.run_id


def test_a_bad_vehicle_name_is_refused_with_exit_status_2() -> None:
    proc = _echo(loopback_endpoint(), "--vehicle", "uav/9")  # the later --vehicle wins
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert b"single key chunk" in err


def test_no_router_or_peer_reached_is_a_clear_error_with_exit_status_1() -> None:
    proc = _echo(loopback_endpoint(), "--timeout", "0.5")  # nothing listens on that port
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    assert b"no Zenoh router or peer reached within 0.5 s" in err and b"TLS" in err


def test_a_session_without_the_publisher_is_a_clear_error_with_exit_status_1() -> None:
    endpoint = loopback_endpoint()
    with open_session(SessionConfig(listen=(endpoint,), multicast_scouting=False)):  # a node, no publisher
        proc = _echo(endpoint, "--timeout", "1")
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    assert b"but no publisher of alphanav/uav9/nav/state within 1 s" in err
