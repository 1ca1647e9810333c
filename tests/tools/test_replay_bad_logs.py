"""``alphanav replay`` on hostile logs: what is readable is replayed, the damage is named, the exit code says it.

One table: each case damages the simulator's logs of a short run, and states the exit code, what the summary or
stderr must say, and how many of the undamaged replay's states must still come out.
"""

from __future__ import annotations

import argparse
import json
import random
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from alphanav.tools import replay as replay_cmd
from alphanav.tools.replay_checks import EXIT_DAMAGED, EXIT_OK, EXIT_UNUSABLE
from alphanav.tools.sim.files import write_run
from alphanav.tools.sim.mavlink_out import MavlinkEncoder
from tests.integration.daemon_helpers import simulator

DURATION_S = 3.0


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    out = tmp_path_factory.mktemp("sim")
    write_run(simulator("car-figure8", DURATION_S, 5), out, formats=("log", "tlog", "blf"))
    write_run(
        simulator("car-figure8", DURATION_S, 5),
        out,
        formats=("tlog",),
        stem="hil",
        mavlink_encoder=MavlinkEncoder(gps_message="HIL_GPS"),
    )
    yield out


def _run(*argv: str) -> int:
    parser = argparse.ArgumentParser()
    replay_cmd.configure(parser)
    return replay_cmd.run(parser.parse_args(["--no-progress", *argv]))


def _states(path: Path) -> list[str]:
    return path.read_text().splitlines() if path.exists() else []


def _lines(data: bytes) -> list[bytes]:
    return data.splitlines(keepends=True)


def _insert(line: bytes) -> Callable[[bytes], bytes]:
    return lambda d: b"".join([*_lines(d)[:9000], line, *_lines(d)[9000:]])


def _replace_frame(d: bytes) -> bytes:
    return b"".join([*_lines(d)[:9000], b"\xde\xad garbage\n", *_lines(d)[9001:]])


def _flip(share: float) -> Callable[[bytes], bytes]:
    def damage(d: bytes) -> bytes:
        k = int(len(d) * share)
        return d[:k] + bytes([d[k] ^ 0x5A]) + d[k + 1 :]

    return damage


def _time_jump(d: bytes) -> bytes:
    """Every tlog record stamp from record 4000 on moved ten days ahead (the frames untouched)."""
    from alphanav.drivers.mavlink.tlog import STAMP, _frame_length

    out, at, records = bytearray(d), 0, 0
    while at + STAMP.size < len(d):
        if records >= 4000:
            STAMP.pack_into(out, at, STAMP.unpack_from(d, at)[0] + 10 * 86400 * 10**6)
        at += STAMP.size + (_frame_length(d, at + STAMP.size) or 0)
        records += 1
    assert records == 6030  # every record walked
    return bytes(out)


# name, which file is damaged, how, exit code, words of the output, the smallest share of the undamaged states
# (1.0: the same states byte for byte); the clean replay gives 1999 states
CASES = [
    ("one garbage line", "sim.log", _insert(b"garbage\n"), EXIT_DAMAGED, ["bad_line 1", "line 9001"], 1.0),
    ("a comment line", "sim.log", _insert(b"# note\n"), EXIT_DAMAGED, ["bad_line 1"], 1.0),
    ("invalid UTF-8", "sim.log", _insert(b"(1.0) vcan0 1\xff#00\n"), EXIT_DAMAGED, ["not ASCII"], 1.0),
    ("a frame replaced", "sim.log", _replace_frame, EXIT_DAMAGED, ["bad_line 1"], 1 - 1.5 / 2000),  # one epoch
    ("BLF cut in half", "sim.blf", lambda d: d[: len(d) // 2], EXIT_DAMAGED, ["damaged_log", "truncated"], 0.24),
    ("BLF byte flipped", "sim.blf", _flip(0.5), EXIT_DAMAGED, ["damaged_log", "container"], 0.5),
    ("tlog garbage", "sim.tlog", lambda d: d[:100000] + b"\x00" * 300 + d[100000:], EXIT_DAMAGED, ["resyncs"], 0.95),
    ("tlog time jump", "sim.tlog", _time_jump, EXIT_OK, ["record_time_jump 1", "frames were kept"], 0.95),
    ("empty log", "sim.log", lambda d: b"", EXIT_UNUSABLE, ["sim.log: the file is empty"], 0.0),
    (
        "random .log",
        "sim.log",
        lambda d: random.Random(7).randbytes(3000),
        EXIT_UNUSABLE,
        ["no frame could be read"],
        0.0,
    ),
    ("random .tlog", "sim.tlog", lambda d: random.Random(8).randbytes(3000), EXIT_UNUSABLE, ["sim.tlog: no"], 0.0),
    ("empty BLF", "sim.blf", lambda d: b"", EXIT_UNUSABLE, ["not a BLF file: 0 bytes"], 0.0),
    ("100-byte BLF", "sim.blf", lambda d: d[:100], EXIT_UNUSABLE, ["not a BLF file"], 0.0),
]


@pytest.mark.parametrize(("name", "target", "damage", "code", "words", "share"), CASES, ids=[c[0] for c in CASES])
def test_a_damaged_log_replays_what_it_can(
    logs: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    name: str,
    target: str,
    damage: Callable[[bytes], bytes],
    code: int,
    words: list[str],
    share: float,
) -> None:
    can = "sim.blf" if target == "sim.blf" else "sim.log"
    clean = tmp_path / "clean.jsonl"
    assert _run("--can", str(logs / can), "--mavlink", str(logs / "sim.tlog"), "--out", str(clean)) == EXIT_OK
    capsys.readouterr()
    bad = tmp_path / target
    bad.write_bytes(damage((logs / target).read_bytes()))
    files = {f: (bad if f == target else logs / f) for f in (can, "sim.tlog")}
    out = tmp_path / "bad.jsonl"
    got = _run("--can", str(files[can]), "--mavlink", str(files["sim.tlog"]), "--out", str(out))
    text = capsys.readouterr()
    assert got == code, text
    for word in words:
        assert word in text.out + text.err, (word, text)
    if code == EXIT_UNUSABLE:
        assert len([ln for ln in text.err.splitlines() if ln.startswith("alphanav replay: ")]) == 1
    states, clean_states = _states(out), _states(clean)
    if share == 1.0:  # a bad line held no frame: the very same states
        assert out.read_bytes() == clean.read_bytes()
    else:  # a lost epoch changes the states after it (one epoch less to integrate): count them
        assert len(states) >= share * len(clean_states)


def test_the_json_summary_shows_the_damage(logs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "sim.log"
    bad.write_bytes(_insert(b"junk\n")((logs / "sim.log").read_bytes()))
    assert _run("--can", str(bad), "--mavlink", str(logs / "sim.tlog"), "--json") == EXIT_DAMAGED
    report = json.loads(capsys.readouterr().out)
    can = report["sources"]["can"]
    assert can["counters"]["rejected.bad_line"] == 1
    assert can["log"]["unreadable"] == {"bad_line": 1} and can["log"]["first_unreadable"][0].startswith("line 9001")
    assert can["log"]["filtered"] == {"standard id": 150}  # the GPS frames: the GPS comes from the tlog
    assert report["exit_code"] == EXIT_DAMAGED and report["estimator"]["states"] > 1000


def test_hil_gps_without_config_names_what_was_ignored(logs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _run("--mavlink", str(logs / "hil.tlog")) == EXIT_UNUSABLE
    out = capsys.readouterr().out
    assert "no state: the estimator never aligned" in out
    assert "ignored these message types: HIL_GPS 30" in out
    assert 'HIL_GPS is read with a --config whose [[mavlink]] source: gps = [{ message = "HIL_GPS" }]' in out


def test_help_documents_the_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        _run("--help")
    text = " ".join(capsys.readouterr().out.split())
    assert "Exit status: 0 when every record of every log was read" in text
    assert "3 when a log was damaged or truncated but states were produced" in text
    assert "2 when nothing usable came out" in text


LOG_CASES = [c for c in CASES if c[1] in ("sim.log", "sim.blf", "sim.tlog")]


@pytest.mark.parametrize(
    ("name", "target", "damage"), [(c[0], c[1], c[2]) for c in LOG_CASES], ids=[c[0] for c in LOG_CASES]
)
def test_batch_replays_a_damaged_log_as_the_per_frame_path(
    logs: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    name: str,
    target: str,
    damage: Callable[[bytes], bytes],
) -> None:
    """``--batch``: the same exit code, summary (counts, reasons, positions), stderr and states byte for byte."""
    bad = tmp_path / target
    bad.write_bytes(damage((logs / target).read_bytes()))
    can = bad if target != "sim.tlog" else logs / "sim.log"
    tlog = bad if target == "sim.tlog" else logs / "sim.tlog"
    seen = []
    for batch in ([], ["--batch"]):
        out = tmp_path / f"out{len(batch)}.jsonl"
        code = _run("--can", str(can), "--mavlink", str(tlog), "--out", str(out), "--json", *batch)
        text = capsys.readouterr()
        summary = json.loads(text.out) if text.out.strip() else None  # None: a log that cannot be opened
        if summary is not None:
            del summary["wall_s"], summary["out"]
        seen.append((code, summary, text.err, out.read_bytes() if out.exists() else b""))
    assert seen[1] == seen[0]
