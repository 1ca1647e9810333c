"""Key expressions: defaults, custom prefixes, and clear refusals of names Zenoh cannot use."""

from __future__ import annotations

import pytest
import zenoh

from alphanav.bridge.keys import KeyExprError, KeySpace


def test_default_keys_are_under_alphanav_and_the_vehicle() -> None:
    keys = KeySpace(vehicle="uav1")
    assert keys.state == "alphanav/uav1/nav/state"
    assert keys.health == "alphanav/uav1/nav/health"
    assert keys.status == "alphanav/uav1/status"
    assert keys.liveliness == "alphanav/uav1/alive"
    assert set(keys.table().values()) == {keys.state, keys.health, keys.status, keys.liveliness}


def test_prefix_may_have_several_chunks_and_every_key_is_canonical_for_zenoh() -> None:
    keys = KeySpace(prefix="fleet-a/alphanav", vehicle="uav_1.b")
    for key in keys.table().values():
        assert key.startswith("fleet-a/alphanav/uav_1.b/")
        assert str(zenoh.KeyExpr(key)) == key  # Zenoh accepts it unchanged


def test_keys_of_two_vehicles_do_not_intersect() -> None:
    a, b = KeySpace(vehicle="a"), KeySpace(vehicle="b")
    for key in a.table().values():
        for other in b.table().values():
            assert not zenoh.KeyExpr(key).intersects(zenoh.KeyExpr(other))


@pytest.mark.parametrize(
    ("prefix", "vehicle", "message"),
    [
        ("alphanav", "", "vehicle name is empty"),
        ("", "uav1", "prefix is empty"),
        ("alphanav", "uav/1", "single key chunk"),
        ("alphanav/", "uav1", "empty chunk"),
        ("/alphanav", "uav1", "empty chunk"),
        ("alpha//nav", "uav1", "empty chunk"),
        ("alphanav", "*", "wildcard"),
        ("alphanav/**", "uav1", "wildcard"),
        ("alphanav", "uav$*", "wildcard"),
        ("alphanav", "uav#1", "'#'"),
        ("alphanav", "uav?", "'?'"),
        ("alphanav", "uav 1", "' '"),
        ("@alphanav", "uav1", "'@'"),
    ],
)
def test_bad_names_are_refused_with_the_field_and_the_reason(prefix: str, vehicle: str, message: str) -> None:
    with pytest.raises(KeyExprError, match=message.replace("*", r"\*").replace("?", r"\?")):
        KeySpace(prefix=prefix, vehicle=vehicle)


def test_a_non_string_name_is_refused() -> None:
    with pytest.raises(KeyExprError, match="must be a string"):
        KeySpace(vehicle=7)  # type: ignore[arg-type]
