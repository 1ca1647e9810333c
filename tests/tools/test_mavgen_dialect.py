"""The committed pymavlink module of the project dialect is exactly what mavgen generates from alphanav.xml."""

from __future__ import annotations

from alphanav.tools import mavgen_dialect


def test_regenerating_the_dialect_module_gives_the_committed_bytes() -> None:
    fresh = mavgen_dialect.generate()
    committed = mavgen_dialect.GENERATED.read_bytes()
    assert fresh == committed, (
        "drivers/mavlink/generated/alphanav.py is stale: run python -m alphanav.tools.mavgen_dialect"
    )


def test_the_dialect_includes_common_and_what_common_includes() -> None:
    names = mavgen_dialect.included_definitions(mavgen_dialect.DIALECT_XML, mavgen_dialect.pymavlink_definitions_dir())
    assert names == ["common.xml", "standard.xml", "minimal.xml"]
