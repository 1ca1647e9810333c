"""The batch candump replay (drivers/can/batch.py) against the per-frame replay: equal samples and health.

Each log is replayed both ways, with small blocks so that a log of a few seconds makes many of them; a damaged
log must give the per-frame path's samples and rejections too, with the damaged blocks read frame by frame.
"""

from __future__ import annotations

import math
import random
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from alphanav.drivers.can.batch import BatchCanReplay, BatchLogReplay
from alphanav.drivers.can.candump_block import parse_block
from alphanav.drivers.can.config import CanConfig
from alphanav.drivers.can.logfiles import parse_candump_line
from alphanav.drivers.can.replay import CanReplay
from alphanav.estimator.samples import Sample
from alphanav.tools.replay import default_config

BLOCK = 4096  # bytes: about 85 lines


@pytest.fixture(scope="module")
def clean_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from alphanav.tools.daemon.demo import demo_errors
    from alphanav.tools.sim import Simulator
    from alphanav.tools.sim.files import write_run

    out = tmp_path_factory.mktemp("batch")
    sim = Simulator("car-figure8", duration_s=1.5, seed=3, errors=demo_errors(), rate_hz=1000.0)
    write_run(sim, out, formats=("log", "asc", "blf"))
    return out / "sim.log"


def _both(path: Path, *, gps: bool, **kwargs: object) -> tuple[list[Sample], list[Sample], CanReplay, BatchCanReplay]:
    cfg = default_config(can=True, mavlink=not gps).can[0]
    one = CanReplay(path, cfg, mapped_only=cfg.bus.kernel_filters, **kwargs)  # type: ignore[arg-type]
    per_frame = list(one)
    two = BatchCanReplay(path, cfg, mapped_only=cfg.bus.kernel_filters, block_bytes=BLOCK, **kwargs)  # type: ignore[arg-type]
    batch = list(two)
    return per_frame, batch, one, two


def _same(per_frame: list[Sample], batch: list[Sample], one: CanReplay, two: BatchCanReplay) -> None:
    assert len(batch) == len(per_frame)
    for k, (a, b) in enumerate(zip(per_frame, batch, strict=True)):
        assert repr(a) == repr(b), f"sample {k}"  # repr: the float values bit for bit, the types too
    assert two.health() == one.health()
    assert two.decoder.health() == one.decoder.health()


@pytest.mark.parametrize("gps", [False, True], ids=["imu", "imu+gps"])
def test_a_clean_log_gives_the_per_frame_samples_and_counts(clean_log: Path, gps: bool) -> None:
    per_frame, batch, one, two = _both(clean_log, gps=gps)
    _same(per_frame, batch, one, two)
    assert len(batch) > 4000
    # only the first epochs of each group (no counter, no clock yet) frame by frame, a few dozen lines at a time
    assert two.blocks > 50 and two.fallback_lines < 0.05 * len(clean_log.read_text().splitlines())
    assert set(two.fallback_reasons) == {"group_state"}
    if gps:
        assert any(type(s).__name__ == "GpsFix" for s in batch)


def _variant(name: str) -> CanConfig:
    """The can-only configuration (IMU and GPS frames) with one setting changed."""
    base = default_config(can=True, mavlink=False).can[0]
    assert isinstance(base, CanConfig)
    sig = base.signals
    c, s = math.cos(0.3), math.sin(0.3)
    rot = ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
    force = replace(sig.specific_force, C_bs=rot, x=replace(sig.specific_force.x, scale=0.5, sign=-1))
    return {
        "receive": replace(base, time_policy="receive"),
        "offset": replace(base, time_offset_s=0.125),
        "rotated_scaled": replace(base, signals=replace(sig, angular_rate=replace(sig.angular_rate, C_bs=rot),
                                                        specific_force=force)),
        "host": replace(base, time_policy="host"),
    }[name]  # fmt: skip


@pytest.mark.parametrize("name", ["receive", "offset", "rotated_scaled", "host"])
def test_other_settings_give_the_per_frame_samples_too(clean_log: Path, name: str) -> None:
    cfg = _variant(name)
    one = CanReplay(clean_log, cfg)
    two = BatchCanReplay(clean_log, cfg, block_bytes=BLOCK)
    _same(list(one), list(two), one, two)
    if name == "host":  # its offset filter runs epoch by epoch: every block frame by frame
        assert two.blocks == 0
    else:
        assert two.blocks > 50


def _damaged(src: Path, dst: Path, edit: str) -> Path:
    lines = src.read_text().splitlines(keepends=True)
    at = len(lines) // 2
    if edit == "bad_line":
        lines[at] = "(1704067200.5x) can0 garbage\n"
        lines.insert(at + 400, "\n")  # a blank line: not a frame, still counted in the line numbers
        lines.insert(at + 700, "(1704067201.000000) can0 100#00112233\r\n")
    elif edit == "reordered":  # the next epoch's ANG_ACCEL_XY before this one's ANG_ACCEL_Z
        ids = [line.split()[2][:4] for line in lines]
        at = next(k for k in range(at, len(lines)) if ids[k : k + 7] == ["100#", "101#", *ids[k + 2 : k + 6], "100#"])
        lines[at + 1], lines[at + 6] = lines[at + 6], lines[at + 1]
    elif edit == "dropped":
        del lines[at]
    elif edit == "counter_jump":  # the epochs from here on counted 17 further
        for k in range(at, len(lines)):
            t, ch, frame = lines[k].split()[:3]
            ident, data = frame.split("#")
            lines[k] = f"{t} {ch} {ident}#{(int(data[:2], 16) + 17) % 256:02X}{data[2:]} R\n"
    elif edit == "bad_status":  # an XY frame's status byte with every fault bit set
        at = next(k for k in range(at, len(lines)) if " 100#" in lines[k])
        t, ch, frame = lines[at].split()[:3]
        ident, data = frame.split("#")
        lines[at] = f"{t} {ch} {ident}#{data[:-2]}FF R\n"
    elif edit == "time_step":  # the sensor clock steps 0.5 s ahead on one epoch's Z frames
        for k in range(at, at + 12):
            t, ch, frame = lines[k].split()[:3]
            ident, data = frame.split("#")
            if ident in ("101", "103", "105"):
                stamp = int.from_bytes(bytes.fromhex(data[8:16]), "little") + 500_000
                lines[k] = f"{t} {ch} {ident}#{data[:8]}{stamp.to_bytes(4, 'little').hex().upper()} R\n"
    elif edit == "other_channel":
        lines[at] = lines[at].replace("can0", "can1")
    dst.write_text("".join(lines))
    return dst


@pytest.mark.parametrize(
    "edit", ["bad_line", "reordered", "dropped", "counter_jump", "bad_status", "time_step", "other_channel"]
)
def test_a_damaged_log_gives_the_per_frame_samples_and_rejections(clean_log: Path, tmp_path: Path, edit: str) -> None:
    path = _damaged(clean_log, tmp_path / f"{edit}.log", edit)
    per_frame, batch, one, two = _both(path, gps=True, channel="can0" if edit == "other_channel" else None)
    _same(per_frame, batch, one, two)
    rejected = one.health().rejected
    assert two.fallback_blocks >= 2 and two.blocks > 20  # the damage read frame by frame, the rest in blocks
    assert two.fallback_lines < 1000  # about FALLBACK_LINES around each damage, not whole blocks
    # what the per-frame path made of the damage (the batch path made the same, checked above)
    expected = {
        "bad_line": {"bad_line", "bad_length", "incomplete_epoch"},  # the garbage took a frame's place
        "reordered": set(),  # two frames of successive epochs swapped: the two pending epochs absorb it
        "dropped": {"incomplete_epoch"},
        "counter_jump": {"sequence_gap", "incomplete_epoch"},  # from the middle of an epoch
        "bad_status": {"bad_status"},
        "time_step": {"time_jump"},
        "other_channel": {"incomplete_epoch"},
    }[edit]
    assert set(rejected) == expected
    if edit == "bad_line":
        assert rejected["bad_line"] == 1 and two.health().detail["replay"]["first_unreadable"][0].startswith("line ")
    if edit == "reordered":
        reasons = two.fallback_reasons
        assert reasons["incomplete_epochs"] or reasons["interleaved_epochs"], reasons
    if edit == "other_channel":
        assert two.skipped_frames == one.skipped_frames == 1


def test_the_block_parser_gives_the_line_parser_frames(tmp_path: Path) -> None:
    text = (
        "(1704067200.000218) can0 100#008A0200C6FDFF00 R\n"
        "(1704067200.000219) can0 12345678#0102 T\n"
        "(1.5) vcan1 7FF#\n"
        "(1704067200.000220) 3 2A0000FF#DEADBEEF r\n"  # an error frame (extended, CAN_ERR_FLAG)
        "(1704067200.000221) can0 100#008a0200c6fdff01 R\n"  # the first line's length: its template, lower case hex
    )
    block = parse_block(text.encode(), {})
    assert block is not None
    msgs = [parse_candump_line(k, line, lambda r, d: pytest.fail(d)) for k, line in enumerate(text.splitlines(), 1)]
    for k, m in enumerate(msgs):
        assert m is not None
        assert block.timestamp[k] == m.timestamp
        assert int(block.arbitration_id[k]) == m.arbitration_id
        assert bool(block.extended[k]) == m.is_extended_id
        assert bool(block.is_error[k]) == m.is_error_frame
        assert int(block.dlc[k]) == m.dlc
        assert int(block.data_le[k]) == int.from_bytes(bytes(m.data), "little")
        tpl = block.templates[int(block.template_of[k])]
        assert (tpl.channel, tpl.is_rx) == (m.channel, m.is_rx)
    # a line that is no plain classic frame sends the whole block to the line parser
    for bad in ("(1.5) can0 100##1AA\n", "(1.5) can0 100#R\n", "(1.5)  can0 100#00\n", "(1.5e3) can0 100#00\n"):
        assert parse_block((text + bad).encode(), {}) is None, bad
    assert np.isfinite(block.timestamp).all()


def test_block_time_stamps_are_the_line_parser_floats_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    for decimals in range(1, 7):  # one template per block: 10 digits before the point, these after it
        lines = [
            f"({int(w)}.{int(f):0{decimals}d}) can0 100#00 R"
            for w, f in zip(rng.integers(10**9, 2 * 10**9, 500), rng.integers(0, 10**decimals, 500), strict=True)
        ]
        block = parse_block(("\n".join(lines) + "\n").encode(), {})
        assert block is not None
        assert block.timestamp.tolist() == [float(line[1 : line.index(")")]) for line in lines]
    # 17 digits reach past 2**53, where the integer is no longer exact: such a block is read line by line
    assert parse_block(b"(1704067200.1234567) can0 100#00 R\n", {}) is None


@pytest.mark.parametrize("seed", range(3))
def test_random_damage_gives_the_per_frame_samples_and_counts(clean_log: Path, tmp_path: Path, seed: int) -> None:
    """Bytes changed, cut out and inserted at random places: whatever it makes, both paths make the same."""
    rng = random.Random(seed)
    data = bytearray(clean_log.read_bytes())
    for _ in range(rng.randint(2, 6)):
        k = rng.randrange(len(data))
        what = rng.random()
        if what < 0.4:
            data[k] = rng.randrange(256)
        elif what < 0.7:
            del data[k : k + rng.randint(1, 200)]
        else:
            data[k:k] = rng.choice([b"\n", b"\r", b"(1.0) can0 100#00 R\n", b"garbage\n", b"\xff"])
    path = tmp_path / "random.log"
    path.write_bytes(bytes(data))
    per_frame, batch, one, two = _both(path, gps=True)
    _same(per_frame, batch, one, two)
    assert one.health().rejected  # the damage did something


def _flip(data: bytes, share: float) -> bytes:
    k = int(len(data) * share)
    return data[:k] + bytes([data[k] ^ 0x5A]) + data[k + 1 :]


@pytest.mark.parametrize(
    ("suffix", "damage"),
    [(".asc", None), (".blf", None), (".asc", "garbage line"), (".blf", "byte flipped"), (".blf", "cut")],
)
def test_asc_and_blf_by_blocks_give_the_per_frame_samples_and_counts(
    clean_log: Path, tmp_path: Path, suffix: str, damage: str | None
) -> None:
    path = clean_log.with_suffix(suffix)
    if damage is not None:
        data = path.read_bytes()
        if damage == "garbage line":
            lines = data.splitlines(keepends=True)
            cut = b"   0.750000 1  102             Rx   d 8 00 59 24\n"  # a frame line with 3 of its 8 bytes
            data = b"".join([*lines[: len(lines) // 2], cut, *lines[len(lines) // 2 :]])
        elif damage == "byte flipped":
            data = _flip(data, 0.5)
        else:
            data = data[: len(data) * 2 // 3]
        path = tmp_path / f"damaged{suffix}"
        path.write_bytes(data)
    cfg = default_config(can=True, mavlink=False).can[0]
    one = CanReplay(path, cfg)
    two = BatchLogReplay(path, cfg, block_frames=500)
    _same(list(one), list(two), one, two)
    assert two.blocks > 10
    if damage is not None:
        assert one.health().rejected.keys() & {"bad_line", "damaged_log"}
