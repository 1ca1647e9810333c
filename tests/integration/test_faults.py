"""Every fault-injection scenario of tools/bench/faults.py has the outcome it must have."""

from __future__ import annotations

import pytest

from alphanav.tools.bench.faults import SCENARIOS

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_fault_scenario(name: str) -> None:
    outcome = SCENARIOS[name]()
    failed = [f"{what} ({detail})" if detail else what for what, ok, detail in outcome.checks if not ok]
    assert outcome.checks, "a scenario must check something"
    assert not failed, f"{outcome.name}: {failed}; figures {outcome.figures}"
