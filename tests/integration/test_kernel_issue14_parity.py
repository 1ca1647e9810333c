"""Issue 14's hooks on the compiled kernel and on the numpy reference: the same counters and health bits.

The kernel runs the 18-state epochs and updates in C; the recovery's yaw filters, the attitude reset and the
unmodelled-gyro-bias watch stay in Python and are fed from the kernel's results (estimator/kernel/path.py). Two
runs where they act, each on both paths (``ALPHANAV_KERNEL``): a racing drone started mid-lap in a 3 g turn, whose
attitude is reset from the yaw filters (TINS), and an 18-state AAINS on a gyro with a 1,000 deg/h bias, which the
watch flags. The states agree to rounding (tests/estimator/test_kernel_estimator.py); here the decisions must be
equal: every counter and the union of the health bits.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from gyro_bias_runs import run as bias_run
from moving_start import run as moving_run

from alphanav.estimator import kernel
from alphanav.estimator.health import Health
from alphanav.estimator.kernel import ENV_VAR
from alphanav.estimator.state import Mode

# whether the compiled module imports, whatever ALPHANAV_KERNEL says (the tests set it themselves)
MOD, REASON = kernel._import()
pytestmark = pytest.mark.skipif(MOD is None, reason=REASON)


def test_attitude_reset_of_a_moving_start_is_the_same_on_both_paths(monkeypatch: pytest.MonkeyPatch) -> None:
    runs = {}
    for path in ("numpy", "c"):
        monkeypatch.setenv(ENV_VAR, path)
        runs[path] = moving_run(Mode.TINS, "drone-race", 5.0, 180.0, duration_s=12.0)
    ref, got = runs["numpy"], runs["c"]
    assert ref.counters.get("realigns.attitude", 0) >= 1 and ref.health_seen & Health.ATTITUDE_RESET
    assert got.counters == ref.counters
    assert got.health_seen == ref.health_seen
    assert abs(got.horizontal_m - ref.horizontal_m).max() < 1e-6


def test_unmodelled_gyro_bias_flag_is_the_same_on_both_paths(monkeypatch: pytest.MonkeyPatch) -> None:
    runs = {}
    for path in ("numpy", "c"):
        monkeypatch.setenv(ENV_VAR, path)
        runs[path] = bias_run(Mode.AAINS, 1000.0, duration_s=20.0)
    ref, got = runs["numpy"], runs["c"]
    assert ref.counters.get("gyro_bias_unmodelled", 0) >= 1 and ref.health_seen & Health.GYRO_BIAS_UNMODELLED
    assert got.counters == ref.counters
    assert got.health_seen == ref.health_seen
