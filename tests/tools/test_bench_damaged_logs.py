"""The bench's damaged-log replays: a bad line loses nothing, a replaced frame line at most its epoch."""

from __future__ import annotations

from alphanav.tools.bench.damaged_logs import CASES, damaged_log_replays
from alphanav.tools.replay_checks import EXIT_DAMAGED


def test_damaged_log_replays_meet_their_targets() -> None:
    r = damaged_log_replays(duration_s=2.0)
    by_name = {c["case"]: c for c in r["cases"]}
    assert list(by_name) == [c[0] for c in CASES]
    for case in r["cases"]:
        assert case["exit_code"] == EXIT_DAMAGED, case  # every case damaged something, states came out
        assert case["passed"] in (True, None), case
        assert 0 < case["states"] <= case["undamaged_states"] > 900, case
    assert by_name["a garbage line between two frames"]["identical"]
    assert by_name["a frame line replaced by garbage"]["lost_states"] <= 1
    assert by_name["a BLF cut at 75 %"]["recovered_share"] > 0.3
