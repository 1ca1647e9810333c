"""TOML tables onto configuration dataclasses: every mistake gives one message with key, file and line."""

from __future__ import annotations

import tomllib

import pytest

from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.state import Mode
from alphanav.tools.daemon.tomlmap import ConfigError, SourceText, build

GOOD = """\
[estimator]
mode = "TINS"
use_gps = false

[estimator.noise]
accel_noise_density = 3e-4
gyro_rate_hz = 400

[estimator.gates]
gps_position_sigma = 4
"""


def _build(text: str) -> EstimatorConfig:
    src = SourceText("alphanav.toml", text)
    return build(EstimatorConfig, tomllib.loads(text)["estimator"], src, prefix="estimator")


def test_a_good_table_builds_with_defaults_for_the_rest() -> None:
    cfg = _build(GOOD)
    assert cfg.mode is Mode.TINS
    assert cfg.use_gps is False
    assert cfg.noise.accel_noise_density == 3e-4
    assert cfg.noise.gyro_rate_hz == 400.0 and isinstance(cfg.noise.gyro_rate_hz, float)
    assert cfg.gates.gps_position_sigma == 4.0
    assert cfg.gates.gyro_sigma == EstimatorConfig().gates.gyro_sigma


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            GOOD.replace("use_gps = false", "use_gsp = false"),
            "alphanav.toml:3: estimator.use_gsp: unknown key (known here: accel_array, covariance, gates, "
            "gyro_bias_states, init, kernel, limits, mode, noise, recovery, timing, use_gps)",
        ),
        (
            GOOD.replace('mode = "TINS"', 'mode = "INS"'),
            "alphanav.toml:2: estimator.mode: expected one of 'TINS', 'AINS', 'AAINS', 'GFINS', got 'INS'",
        ),
        (
            GOOD.replace("accel_noise_density = 3e-4", 'accel_noise_density = "3e-4"'),
            "alphanav.toml:6: estimator.noise.accel_noise_density: expected a number, got '3e-4'",
        ),
        (
            GOOD.replace("use_gps = false", "use_gps = 1"),
            "alphanav.toml:3: estimator.use_gps: expected true or false, got 1",
        ),
        (
            GOOD + "\n[estimator.covariance]\npropagation_decimation = 0\n",
            "alphanav.toml:13: estimator.covariance.propagation_decimation: expected an integer within 1..100000, "
            "got 0",
        ),
    ],
)
def test_broken_tables_give_one_exact_message(text: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        _build(text)
    assert str(err.value) == message
