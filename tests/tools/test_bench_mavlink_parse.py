"""The MAVLink parse benchmark runs and reports consistent numbers (no timing is asserted)."""

from __future__ import annotations

import json

import pytest

from alphanav.tools.bench import mavlink_parse


def test_the_benchmark_stream_decodes_to_the_expected_samples() -> None:
    report = mavlink_parse.bench_mavlink_parse(n_messages=300, repeats=1)
    frames = mavlink_parse.hil_stream(300)
    assert report["n_messages"] == len(frames) == 300
    assert report["bytes"] == sum(map(len, frames))
    ids = [f[7] | f[8] << 8 | f[9] << 16 for f in frames]
    # HIGHRES_IMU (105) gives 2 samples, ANGULAR_ACCELERATION (52600) and GPS_RAW_INT (24) one each
    assert report["samples"] == 2 * ids.count(105) + ids.count(52600) + ids.count(24) == 446
    rates = report["messages_per_s"]
    assert set(rates) == {
        "driver_datagram",
        "driver_stream",
        "framer_only",
        "pymavlink_parse_buffer",
        "pymavlink_parse_char",
        "driver_datagram_gps_only",
        "driver_datagram_gps_only_checked",
    }
    assert all(r > 0 for r in rates.values())
    assert report["ignored_skip_crc_speedup"] == pytest.approx(
        rates["driver_datagram_gps_only"] / rates["driver_datagram_gps_only_checked"], rel=1e-2
    )
    assert report["ratio"] == pytest.approx(rates["driver_datagram"] / rates["pymavlink_parse_char"], rel=1e-2)
    assert abs(sum(report["profile_driver"]["shares"].values()) - 1.0) < 0.01
    json.dumps(report)


def test_the_command_prints_json(capsys: object) -> None:
    assert mavlink_parse.main(["--messages", "100", "--repeats", "1"]) == 0
    out = capsys.readouterr().out  # type: ignore[attr-defined]
    assert json.loads(out)["benchmark"] == "mavlink_parse"
