"""The JSON Schema of ``transport.json`` (``lfdpipe.transport/1``), generated from the spec dataclasses.

Shipped as ``lfdpipe/transport/transport.schema.json``; a test checks the shipped file is what
:func:`generate` gives. Regenerate with ``python -m lfdpipe.transport.schema > lfdpipe/transport/transport.schema.json``.
The generator is the FSM spec's (:func:`lfdpipe.fsm.schema.dataclass_schema`): every dataclass a ``$defs`` entry, every field
required with its description (units), no other properties. The sign conditions of eq. 10 are not expressible
per field in JSON Schema (they are, but a schema-only check would hide the reason): :func:`lfdpipe.transport.spec.load_spec`
enforces them with a one-line reason.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

from lfdpipe.fsm.schema import dataclass_schema
from lfdpipe.transport.spec import TRANSPORT_SCHEMA, TransportSpec

SCHEMA_FILE = "transport.schema.json"


def generate() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of :class:`~lfdpipe.transport.spec.TransportSpec`."""
    return dataclass_schema(TransportSpec, TRANSPORT_SCHEMA, "lfdpipe joint-transport spec")


@cache
def shipped() -> dict[str, Any]:
    """The schema file shipped in the package."""
    return json.loads(resources.files("lfdpipe.transport").joinpath(SCHEMA_FILE).read_text(encoding="utf-8"))


def main() -> None:
    print(json.dumps(generate(), indent=2, ensure_ascii=False))


if __name__ == "__main__":
    main()
