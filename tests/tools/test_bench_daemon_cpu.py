"""The end-to-end benchmark's CPU share of the daemon: read from /proc, as a share of one core (no timing asserted)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from alphanav.tools.bench.daemon_latency import _cpu_s, cpu_share


def test_cpu_time_of_a_process_and_its_end() -> None:
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        c = _cpu_s(child.pid)
        assert c is not None and c >= 0.0
        own = _cpu_s(os.getpid())
        assert own is not None and own > 0.0  # this process has run the imports
    finally:
        assert child.stdin is not None
        child.stdin.close()
        child.wait()
    assert _cpu_s(child.pid) is None  # gone (reaped)


def test_share_of_one_core() -> None:
    assert cpu_share(1, (10.0, 2.0), (30.0, 4.5))["share_of_one_core"] == 0.125
    assert cpu_share(1, (10.0, 2.0), (30.0, None))["share_of_one_core"] is None


def test_the_rate_option_is_the_hil_senders() -> None:
    from alphanav.tools.bench.daemon_latency import main

    with pytest.raises(SystemExit) as exc:  # refused before anything starts: the demo has its own rate
        main(["--source", "demo", "--rate-hz", "4000"])
    assert exc.value.code == 2
