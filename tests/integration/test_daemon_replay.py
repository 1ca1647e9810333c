"""``alphanav replay`` on simulator logs: byte-identical output run after run, right against the truth, the
summary; and the live pipeline (a python-can virtual bus fed in real time) giving exactly the replay's states."""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from alphanav.drivers.can.config import ALPHANAV_SIGNALS, BusConfig, CanConfig
from alphanav.tools import replay as replay_cmd
from alphanav.tools.daemon.config import DaemonConfig, PipelineConfig, builtin
from alphanav.tools.daemon.daemon import Daemon
from alphanav.tools.daemon.demo import demo_errors, estimator_config
from alphanav.tools.daemon.output import read_states
from alphanav.tools.daemon.sdnotify import Notifier
from alphanav.tools.sim import SimResult, Simulator
from alphanav.tools.sim.live import CanLink, LiveSender
from tests.integration.daemon_helpers import judge, simulator, truth, write_logs

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick

SCENARIO, DURATION_S, SEED = "car-figure8", 8.0, 11


@pytest.fixture(scope="module")
def logs_dir(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    yield write_logs(tmp_path_factory.mktemp("sim"), SCENARIO, DURATION_S, SEED, ("log", "tlog"))


def _replay(logs_dir: Path, out: Path, *extra: str) -> int:
    parser = argparse.ArgumentParser()
    replay_cmd.configure(parser)
    args = parser.parse_args(["--out", str(out), "--no-progress", *extra])
    return replay_cmd.run(args)


def test_replay_is_byte_identical_run_after_run_and_follows_the_truth(
    logs_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files = ["--can", str(logs_dir / "sim.log"), "--mavlink", str(logs_dir / "sim.tlog")]
    assert _replay(logs_dir, tmp_path / "a.jsonl", *files) == 0
    summary = capsys.readouterr().out
    assert _replay(logs_dir, tmp_path / "b.jsonl", *files, "--speed", "20") == 0
    first = (tmp_path / "a.jsonl").read_bytes()
    assert first == (tmp_path / "b.jsonl").read_bytes()  # and at another speed
    states = read_states(tmp_path / "a.jsonl")
    assert [s["seq"] for s in states] == list(range(len(states)))
    assert len(states) > 0.85 * DURATION_S * 1000  # every epoch after levelling (1 s) and the first fix
    verdict = judge(states, truth(SCENARIO, DURATION_S, SEED), settle_s=4.0)
    assert verdict.n > 3000 and verdict.inside_3sigma >= 0.95, verdict
    # the summary: log span, speed, per-source samples and rejections, updates, health flags
    lines = summary.splitlines()
    assert lines[0].startswith(f"replay: {DURATION_S - 0.001:.2f} s of log in ") and "x real time" in lines[0]
    assert "  can (can, " in summary and "samples specific_force 8000, angular_acceleration 8000" in summary
    assert "    updates gps_position: " in summary and "    updates gyro: " in summary
    assert "  mavlink (mavlink, " in summary and "ignored: unsupported_message 16000" in summary
    assert f"  out: {tmp_path / 'a.jsonl'} ({len(states)} states)" in summary


def test_replay_refuses_what_it_cannot_read(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _replay(tmp_path, tmp_path / "x.jsonl", "--can", str(tmp_path / "missing.log")) == 2
    assert "cannot open CAN log" in capsys.readouterr().err
    assert _replay(tmp_path, tmp_path / "x.jsonl", "--mavlink", str(tmp_path / "x.log")) == 2
    assert "a MAVLink replay reads a .tlog file" in capsys.readouterr().err
    assert _replay(tmp_path, tmp_path / "x.jsonl", "--can", "a.log", "--speed", "fast") == 2
    assert "--speed 'fast': expected max, real or a factor > 0" in capsys.readouterr().err


def _stalling(sim: Simulator, chunk_s: float, at: int, stall_s: float) -> Iterator[SimResult]:
    """The simulation's chunks, with the sender's thread held up ``stall_s`` before chunk ``at`` (a loaded
    machine's stall, made to happen every run)."""
    for i, chunk in enumerate(sim.chunks(chunk_s)):
        if i == at:
            time.sleep(stall_s)
        yield chunk


def test_the_live_pipeline_gives_the_states_of_the_replay(logs_dir: Path, tmp_path: Path) -> None:
    """Frames sent live onto a virtual bus, read by the daemon's threads, give the replay's states exactly.

    The sender stamps each frame with the time it was due (``scheduled_stamps``), so the decoder sees the
    receive times of the log whatever the sender's thread did; it is held up 0.6 s mid-run to prove it (longer
    than the epoch timeout, the 8-bit counter's wrap and the source timeout). The reader's queue holds the
    whole run, so a starved estimator falls behind without dropping (the overflow policy is tested in
    tests/tools/test_daemon_parts.py), and the daemon stops once its source has read every frame sent. The
    merger's hold limit (``max_hold_s``) is the one real-time choice of a live pipeline: a GPS fix that waits for
    the IMU epoch of its time is let go after ``max_hold_s`` of the host's clock, so on a machine loaded enough to
    hold up the reader that long the order would depend on the scheduler; it is set out of reach here (the limit
    itself is tested on a controlled clock in tests/tools/test_merger.py).
    """
    channel = f"daemon-live-{time.monotonic_ns()}"
    can = CanConfig(source="can", signals=ALPHANAV_SIGNALS, bus=BusConfig(interface="virtual", channel=channel))
    cfg = DaemonConfig(
        can=(can,),
        estimator=estimator_config(demo_errors(), aligned=False),
        pipeline=PipelineConfig(publish=False, queue_depth=100_000, max_hold_s=3600.0),
    )
    loaded = builtin(cfg)
    daemon = Daemon(loaded, notifier=Notifier({}), out_path=tmp_path / "live.jsonl")
    daemon.start()
    source = daemon._readers[0].source
    try:
        sim = _stalling(simulator(SCENARIO, DURATION_S, SEED), chunk_s=1.0, at=4, stall_s=0.6)
        link = CanLink(channel=channel, scheduled_stamps=True)
        with LiveSender(sim, can_link=link, speed=2.0) as sender:
            assert sender.join(timeout=300.0)  # a hang guard only: nothing is lost however long it takes
        sent = sender.sent_can
        assert sent == int(DURATION_S * 1000 * 6 + DURATION_S * 10 * 5)
        while source.counters()["frames"] < sent and daemon.processing_error is None:  # pytest-timeout guards
            time.sleep(0.02)
    finally:
        final = daemon.stop("test")
    assert source.counters()["frames"] == sent
    assert _replay(logs_dir, tmp_path / "replay.jsonl", "--can", str(logs_dir / "sim.log")) == 0
    live, replayed = (tmp_path / "live.jsonl").read_bytes(), (tmp_path / "replay.jsonl").read_bytes()
    assert final["states"] == live.count(b"\n") > 6000
    assert live == replayed
