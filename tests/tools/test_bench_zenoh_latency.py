"""The Zenoh benchmark runs end to end and accounts for every state (its figures are not asserted)."""

from __future__ import annotations

import math

from alphanav.tools.bench.zenoh_latency import measure_latency, measure_serialize_cost


def test_latency_run_accounts_for_every_state() -> None:
    run = measure_latency(rate_hz=500.0, duration_s=0.4)
    assert run["states_sent"] == 200
    assert run["states_received"] + run["lost"] == run["states_sent"]
    assert run["states_received"] > 0
    for key in ("call_to_callback", "put_to_callback"):
        figures = run["latency_ms"][key]
        assert 0 < figures["p50"] <= figures["p99"] <= figures["max"] and math.isfinite(figures["max"])
    # publish() -> callback includes publication -> callback
    assert run["latency_ms"]["call_to_callback"]["p50"] >= run["latency_ms"]["put_to_callback"]["p50"]
    assert set(run["publisher_drops"]) >= {"queue_full", "non_finite"}


def test_serialize_cost_reports_the_payload_size() -> None:
    cost = measure_serialize_cost(n_states=200)
    assert cost["payload_bytes"] > 1000 and 0 < cost["p50"] <= cost["p99"]
