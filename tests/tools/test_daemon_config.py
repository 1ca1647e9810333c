"""The daemon's configuration: the shipped examples are valid, and every broken file gives one exact message
naming file, line, key and what is wrong (a table of cases); check-config's exit codes and output."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from alphanav.drivers.can.config import CanConfig
from alphanav.estimator.state import Mode
from alphanav.tools.daemon import check
from alphanav.tools.daemon.config import DaemonConfig, builtin, load_config, parse_config, sources
from alphanav.tools.daemon.tomlmap import ConfigError, SourceText

EXAMPLES = Path(__file__).resolve().parents[2] / "tools" / "examples"

BASE = """\
[[can]]
source = "imu"
read = ["specific_force", "angular_acceleration", "angular_rate"]
time_policy = "host"

[can.bus]
interface = "socketcan"
channel = "can0"

[[mavlink]]
name = "px4"
link = { url = "udpin:0.0.0.0:14540" }
imus = []
angular_accels = []
gps = [{ message = "GPS_RAW_INT", lever_arm_b = [0.1, 0.0, -0.2] }]

[estimator]
mode = "AAINS"

[pipeline]
reorder_window_s = 0.002
"""
READ = 'read = ["specific_force", "angular_acceleration", "angular_rate"]\n'
OWN_MAP = """
[can.signals.specific_force]
x = { message = "ACCEL_XY", signal = "SpecForceX" }
y = { message = "ACCEL_XY", signal = "SpecForceY" }
z = { message = "ACCEL_Q", signal = "SpecForceZ" }
time_message = "ACCEL_Z"
time_signal = "TimeStamp"

[can.signals.angular_rate]
x = { message = "GYRO_XY", signal = "AngRateX" }
y = { message = "GYRO_XY", signal = "AngRateY" }
z = { message = "GYRO_Z", signal = "AngRateZ" }
time_message = "GYRO_Z"
time_signal = "TimeStamp"
"""
#: The 6-accelerometer cube-face array (estimator.accel_array.cube_6, 0.05 m half side).
GFINS_ARRAY = """
[estimator.accel_array]
positions_b_m = [[0.05, 0, 0], [-0.05, 0, 0], [0, 0.05, 0], [0, -0.05, 0], [0, 0, 0.05], [0, 0, -0.05]]
axes_b = [[0, 0.7071068, 0.7071068], [0, 0.7071068, -0.7071068], [0.7071068, 0, 0.7071068],
  [-0.7071068, 0, 0.7071068], [0.7071068, 0.7071068, 0], [0.7071068, -0.7071068, 0]]
"""
ONE_POINT = "positions_b_m = [[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]]"
FIX = (
    'put every source on the host clock (CAN: time_policy = "host"; MAVLink: leave time.offset_s unset), or, when '
    "their sensor clocks are one clock (a simulator, a sensor unit that stamps everything), give every source a "
    "fixed offset and set pipeline.sensor_clocks_shared = true"
)

BROKEN = [
    (
        BASE.replace("reorder_window_s", "reorder_windw_s"),
        "alphanav.toml:21: pipeline.reorder_windw_s: unknown key (known here: input_dropped_hold_s, latency_window, "
        "max_hold_s, poll_timeout_s, publish, queue_depth, reorder_window_s, sensor_clocks_shared, source_timeout_s, "
        "status_period_s)",
    ),
    (
        BASE.replace('mode = "AAINS"', "mode = 3"),
        "alphanav.toml:18: estimator.mode: expected one of 'TINS', 'AINS', 'AAINS', 'GFINS', got 3",
    ),
    (
        BASE.replace('time_policy = "host"', 'time_policy = "wall"'),
        "alphanav.toml:4: can[0].time_policy: time_policy must be one of ('sensor', 'host', 'receive'), not 'wall'",
    ),
    (
        BASE.replace('channel = "can0"', "channel = can0"),
        "alphanav.toml:8: not valid TOML: Invalid value (at line 8, column 11)",
    ),
    (
        BASE.replace("[0.1, 0.0, -0.2]", "[0.1, 0.0]"),
        "alphanav.toml:15: mavlink[0].gps[0].lever_arm_b: expected an array of 3 values, got [0.1, 0.0]",
    ),
    (
        BASE.replace(READ, "") + "\n".join(OWN_MAP.splitlines()[:4]) + "\n",
        "alphanav.toml:22: can[0].signals.specific_force.z: missing value: a table is required",
    ),
    (
        BASE.replace(READ, 'read = ["angular_acceleration", "angular_rate"]\n'),
        "alphanav.toml:18: estimator.mode: no IMU: no source delivers the specific force (accelerometers) "
        "(CAN: [can.signals.specific_force], MAVLink: imus)",
    ),
    (
        BASE.replace(READ, 'read = ["specific_force", "angular_acceleration"]\n'),
        "alphanav.toml:18: estimator.mode: AAINS needs the angular rate (gyros): no source delivers the angular "
        "rate (gyros) (CAN: [can.signals.angular_rate], MAVLink: imus)",
    ),
    (
        BASE.replace('mode = "AAINS"', 'mode = "GFINS"\n' + GFINS_ARRAY),
        "alphanav.toml:18: estimator.mode: GFINS needs accelerometer-array epochs: no source delivers "
        "accelerometer-array epochs (CAN: array_channels = N with the shipped DBC, or [can.signals.accel_array] with "
        "a user's DBC; MAVLink: accel_arrays)",
    ),
    (
        BASE.replace(
            'mode = "AAINS"',
            'mode = "GFINS"\n' + "\n".join([GFINS_ARRAY.splitlines()[1], ONE_POINT, *GFINS_ARRAY.splitlines()[3:]]),
        ),
        "alphanav.toml:17: estimator: accelerometer array 'user': H has rank 3 < 6 (condition number inf, bound "
        "1e+04): its 6 accelerometers cannot separate angular acceleration from specific force",
    ),
    (
        BASE.replace("imus = []\n", ""),
        "alphanav.toml:10: mavlink[0].imus: the specific force (accelerometers) comes from more than one sensor "
        "(imu, px4): the estimator takes one stream of each kind; keep one (CAN: read = [...] lists the quantities "
        "to read; MAVLink reads imus, angular_accels and gps by default: list only what it should read, e.g. "
        "imus = [])",
    ),
    (
        BASE.replace('name = "px4"', 'name = "imu"'),
        "alphanav.toml:11: mavlink[0].name: the source name 'imu' is used by can[0] already: every source needs "
        "its own name",
    ),
    (
        BASE.replace('time_policy = "host"', 'time_policy = "sensor"'),
        "alphanav.toml:4: can[0].time_policy: sources on different time bases: imu (can[0]) on its sensor clock "
        '(time_policy = "sensor"), px4 (mavlink[0]) on the host clock (time.offset_s unset: the estimated offset '
        f"to the host clock); the estimator needs one time base: {FIX}",
    ),
    (
        BASE.replace('time_policy = "host"', 'time_policy = "sensor"').replace(
            "angular_accels = []", "angular_accels = []\ntime = { offset_s = 0.0 }"
        ),
        'alphanav.toml:15: mavlink[0].time.offset_s: imu (time_policy = "sensor"), px4 (time.offset_s = 0.0) are '
        f"each timed on a sensor clock: the estimator needs one time base: {FIX}",
    ),
    (
        BASE.replace('gps = [{ message = "GPS_RAW_INT", lever_arm_b = [0.1, 0.0, -0.2] }]', "gps = []"),
        "alphanav.toml:17: estimator.use_gps: GPS aiding is on but no source delivers GPS fixes (add one, or set "
        "estimator.use_gps = false)",
    ),
    ('[estimator]\nmode = "AAINS"\n', "alphanav.toml: no source: add a [[can]] or a [[mavlink]] table"),
    (
        BASE + '\n[[mavlink]]\nname = "gcs"\nlink = { url = "udpin:0.0.0.0:14540" }\nimus = []\n'
        "angular_accels = []\ngps = []\n",
        "alphanav.toml:25: mavlink[1].link.url: link 'udpin:0.0.0.0:14540' is opened by px4 already",
    ),
    (
        BASE + "\n[realtime]\nsched_fifo_priority = 120\n",
        "alphanav.toml:24: realtime.sched_fifo_priority: expected an integer within 0..99 (0: normal scheduling), "
        "got 120",
    ),
    (
        BASE + '\n[log]\nlevel = "loud"\n',
        "alphanav.toml:24: log.level: level must be one of debug, info, notice, warning, error, got 'loud'",
    ),
    (
        BASE.replace(READ, "").replace('mode = "AAINS"', 'mode = "TINS"') + OWN_MAP,
        "alphanav.toml:25: can[0].signals.specific_force.z: signal map does not fit the DBC:\n"
        "  signals.specific_force.z: unknown message 'ACCEL_Q' (did you mean ACCEL_Z, ACCEL_XY, ANG_ACCEL_Z?)",
    ),
    (
        BASE.replace('"angular_rate"]', '"angular_rates"]'),
        "alphanav.toml:3: can[0].read: expected a non-empty array of 'specific_force', 'angular_acceleration', "
        "'angular_rate', 'gps', 'accel_array', got ['specific_force', 'angular_acceleration', 'angular_rates']",
    ),
    (
        BASE.replace('message = "GPS_RAW_INT"', 'message = "GPS_RAW"'),
        "alphanav.toml:15: mavlink[0].gps[0].message: gps GPS_RAW id 0: message must be one of "
        "['GLOBAL_POSITION_INT', 'GPS_INPUT', 'GPS_RAW_INT', 'HIL_GPS']",
    ),
    (
        BASE.replace("imus = []", 'imus = [{ message = "HIGHRES_IMU", ids = 1 }]'),
        "alphanav.toml:13: mavlink[0].imus[0].ids: unknown key (known here: C_bs, accel_scale_mps2_per_count, "
        "angular_rate, gyro_scale_rad_s_per_count, id, max_angular_rate_rad_s, max_specific_force_mps2, message, "
        "source, specific_force)",
    ),
    (
        BASE + '\n[zenoh]\nmode = "client"\nmulticast_scouting = false\n',
        "alphanav.toml:23: zenoh: session mode client needs at least one router endpoint in connect (multicast "
        "scouting, which could find one, is off)",
    ),
    (
        BASE + '\n[output]\nvehicle = "uav 1"\n',
        "alphanav.toml:24: output.vehicle: vehicle name 'uav 1': chunk 'uav 1' contains ' '; allowed are letters, "
        "digits, '-', '_' and '.'",
    ),
]


@pytest.mark.parametrize(("text", "message"), BROKEN)
def test_a_broken_file_gives_one_exact_message(text: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_config(text, "alphanav.toml")
    assert str(err.value) == message


def test_the_base_file_is_valid_and_maps_onto_the_parts() -> None:
    cfg = parse_config(BASE, "alphanav.toml").config
    (can,) = cfg.can
    assert isinstance(can, CanConfig) and can.time_policy == "host" and can.signals.gps is None
    assert cfg.mavlink[0].gps[0].lever_arm_b == (0.1, 0.0, -0.2) and cfg.mavlink[0].imus == ()
    assert cfg.estimator.mode is Mode.AAINS
    assert [(i.name, i.time_base) for i in sources(cfg)] == [("imu", "host"), ("px4", "host")]


def test_the_line_of_a_key_in_the_second_array_of_tables() -> None:
    text = '[[mavlink]]\nname = "a"\n\n[[mavlink]]\nname = "b"\nlink = { url = "udpin:x:1",\n  baud = 9 }\n'
    src = SourceText("f.toml", text)
    assert src.where("mavlink[1].name") == "f.toml:5"
    assert src.where("mavlink[0].name") == "f.toml:2"
    assert src.where("mavlink[1].link.baud") == "f.toml:7"  # inside an inline table spread over two lines
    assert src.where("mavlink[1].time") == "f.toml:4"  # absent: its table's header


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_example_is_valid(path: Path) -> None:
    loaded = load_config(path)
    assert loaded.digest.startswith("sha256:") and sources(loaded.config)


def test_the_systemd_unit_example_is_type_notify_with_a_watchdog_and_reload() -> None:
    unit = (EXAMPLES / "alphanav.service").read_text()
    lines = {line.split("=", 1)[0]: line.split("=", 1)[1] for line in unit.splitlines() if "=" in line[:30]}
    assert lines["Type"] == "notify" and lines["WatchdogSec"] == "2"
    assert lines["ExecStart"].endswith("alphanav run --config /etc/alphanav/alphanav.toml")
    assert lines["ExecReload"] == "/bin/kill -HUP $MAINPID"


def test_check_config_prints_ok_or_the_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good, bad = tmp_path / "good.toml", tmp_path / "bad.toml"
    good.write_text(BASE)
    bad.write_text(BASE.replace("imus = []\n", "imus = []\nimu = []\n"))
    assert check.run(argparse.Namespace(path=good, quiet=False)) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{good}: ok (sha256:") and "px4" in out and "states on alphanav/" in out
    assert check.run(argparse.Namespace(path=bad, quiet=False)) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"alphanav check-config: {bad}:14: mavlink[0].imu: unknown key")
    assert check.run(argparse.Namespace(path=tmp_path / "none.toml", quiet=True)) == 2
    assert "cannot read the configuration" in capsys.readouterr().err


def test_a_builtin_configuration_is_validated_like_a_file() -> None:
    with pytest.raises(ConfigError, match="built-in configuration: no source"):
        builtin(DaemonConfig())
