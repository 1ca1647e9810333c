"""The shipped JSON Schemas equal what the code generates, and real payloads validate against them."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from alphanav.bridge import jsonschema as shipped
from alphanav.bridge.schema import SCHEMA_NAV_STATE, encode_state, state_message
from alphanav.bridge.testing import distinct_nav_state

GOLDEN = Path(__file__).parent / "golden"


@pytest.mark.parametrize("name", list(shipped.MESSAGES))
def test_shipped_file_equals_the_code(name: str) -> None:
    path = shipped.path_of(name)
    assert path.is_file(), f"{path} missing: python -m alphanav.bridge.jsonschema --write"
    assert path.read_text(encoding="utf-8") == shipped.render(name), "stale: python -m alphanav.bridge.jsonschema"


def test_the_check_command_reports_no_stale_file() -> None:
    assert shipped.main([]) == 0


@pytest.mark.parametrize(
    ("golden", "name"),
    [
        ("nav_state.v1.json", "alphanav.nav_state.v1"),
        ("health.v1.json", "alphanav.health.v1"),
        ("status.v1.json", "alphanav.status.v1"),
    ],
)
def test_golden_payloads_validate(golden: str, name: str) -> None:
    doc = json.loads((GOLDEN / golden).read_bytes())
    jsonschema.Draft202012Validator(json.loads(shipped.path_of(name).read_text())).validate(doc)


def test_a_state_with_time_fields_and_covariance_validates_and_a_wrong_one_does_not() -> None:
    schema_doc = json.loads(shipped.path_of(SCHEMA_NAV_STATE).read_text())
    validator = jsonschema.Draft202012Validator(schema_doc)
    msg = state_message(
        distinct_nav_state(5, covariance=True),
        run_id="r" * 32,
        pub_seq=1,
        t_pub_mono=1.0,
        t_pub_unix=2.0,
        time_base="host_monotonic",
        time_unix=1767225600.0,
    )
    doc = json.loads(encode_state(msg))
    validator.validate(doc)
    errors = [
        {**doc, "schema": "alphanav.nav_state.v2"},  # another version
        {**doc, "q_nb": doc["q_nb"][:3]},  # a quaternion of three numbers
        {k: v for k, v in doc.items() if k != "lat"},  # a required field missing
        {**doc, "time_unix": "now"},
    ]
    for bad in errors:
        assert not validator.is_valid(bad), bad
