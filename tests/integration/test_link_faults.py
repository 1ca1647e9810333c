"""The daemon through a CAN bus that goes down and returns and a MAVLink link that stalls (tools/bench/link_faults.py):
each flagged in the status and the log, resumed by itself, the estimator's state kept."""

from __future__ import annotations

import pytest

from alphanav.tools.bench.link_faults import SCENARIOS

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_link_fault_scenario(name: str) -> None:
    outcome = SCENARIOS[name]()
    failed = [f"{what} ({detail})" if detail else what for what, ok, detail in outcome.checks if not ok]
    assert len(outcome.checks) >= 10, "a scenario must check something"
    assert not failed, f"{outcome.name}: {failed}; figures {outcome.figures}"
