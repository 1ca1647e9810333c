"""The machine-readable JSON Schema of every payload of the bridge, generated from the code, shipped as files.

``bridge/schemas/<schema name>.schema.json`` (installed with the package) is what :func:`json_schema` gives for
that message: msgspec's own rendering of the struct (``msgspec.json.schema``), with ``$schema``, ``$id`` and the
``schema`` field pinned to the message's name. A test keeps the files equal to the code; after a change of
:mod:`bridge.schema` (new optional fields at the end, per its versioning rules), rewrite them with::

    python -m alphanav.bridge.jsonschema --write

The schemas describe the JSON encoding; the msgpack encoding carries the same fields and types.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any, Final

import msgspec

from .schema import (
    SCHEMA_HEALTH,
    SCHEMA_NAV_STATE,
    SCHEMA_STATUS,
    HealthMessage,
    NavStateMessage,
    StatusMessage,
)

#: Where the shipped files are.
SCHEMA_DIR: Final = Path(__file__).parent / "schemas"

MESSAGES: Final[dict[str, type[msgspec.Struct]]] = {
    SCHEMA_NAV_STATE: NavStateMessage,
    SCHEMA_HEALTH: HealthMessage,
    SCHEMA_STATUS: StatusMessage,
}


def json_schema(name: str) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the message of schema ``name`` (``"alphanav.nav_state.v1"``)."""
    typ = MESSAGES[name]
    body = msgspec.json.schema(typ)
    doc: dict[str, Any] = {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": name, **body}
    top = doc["$defs"][typ.__name__]
    top["properties"]["schema"] = {"const": name}  # a payload of another schema (or version) is not valid
    return doc


def render(name: str) -> str:
    """The file text of ``name``'s schema: sorted keys, two-space indent, final newline (stable diffs)."""
    return json.dumps(json_schema(name), indent=2, sort_keys=True) + "\n"


def path_of(name: str) -> Path:
    """The shipped file of ``name``'s schema."""
    return SCHEMA_DIR / f"{name}.schema.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help="rewrite the shipped files from the code")
    args = parser.parse_args(argv)
    stale = []
    for name in MESSAGES:
        text = render(name)
        path = path_of(name)
        if args.write:
            path.write_text(text, encoding="utf-8")
            print(f"wrote {path}")
        elif not path.is_file() or path.read_text(encoding="utf-8") != text:
            stale.append(str(path))
    for p in stale:
        print(f"stale: {p} (python -m alphanav.bridge.jsonschema --write)")
    return 1 if stale else 0


if __name__ == "__main__":
    raise SystemExit(main())
