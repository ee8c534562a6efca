"""The JSON Schemas of ``fsm.json``, generated from the spec dataclasses.

One arm (``lfdpipe.fsm/2``, :class:`~lfdpipe.fsm.spec.FsmSpec`) is shipped as
``lfdpipe/fsm/fsm.schema.json``, several arms (``lfdpipe.fsm/3``, :class:`~lfdpipe.fsm.spec.ArmsSpec`)
as ``lfdpipe/fsm/fsm-arms.schema.json``; a test checks that the shipped files are what
:func:`generate` gives, so they cannot drift apart. Regenerate them with
``python -m lfdpipe.fsm.schema > lfdpipe/fsm/fsm.schema.json`` and
``python -m lfdpipe.fsm.schema --arms > lfdpipe/fsm/fsm-arms.schema.json``. Every dataclass becomes a
``$defs`` entry; fields carry their descriptions (with units) and are required unless they have a default; no
other properties are allowed.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from functools import cache
from importlib import resources
from typing import Any, Literal

from lfdpipe.fsm.spec import ARMS_SCHEMA, FSM_SCHEMA, ArmsSpec, FsmSpec

SCHEMA_URI = "https://json-schema.org/draft/2020-12/schema"


def type_schema(kind: Any, defs: dict[str, Any]) -> dict[str, Any]:
    """The JSON Schema of the type ``kind`` (a spec dataclass, ``Literal``, union, ``list``, ``dict``, scalar).

    A dataclass is added to ``defs`` (by class name, once) as an object whose properties are its fields,
    each with its ``dataclasses.field`` metadata (``description`` with units) merged in, all required and
    no other properties; the returned schema is then a ``$ref`` to it. Raises ``TypeError`` for a type
    without a JSON Schema (a spec definition error). Shared by every spec generated from dataclasses
    (:mod:`lfdpipe.transport.schema` too).
    """
    origin = typing.get_origin(kind)
    if dataclasses.is_dataclass(kind):
        name = kind.__name__
        if name not in defs:
            defs[name] = {}  # placeholder against recursion
            hints = typing.get_type_hints(kind)
            props = {}
            for f in dataclasses.fields(kind):
                meta = dict(f.metadata)
                props[f.name] = {**type_schema(hints[f.name], defs), **meta}
            defs[name] = {"type": "object", "description": " ".join((kind.__doc__ or "").split()),
                          "properties": props, "required": [f.name for f in dataclasses.fields(kind) if _required(f)],
                          "additionalProperties": False}
        return {"$ref": f"#/$defs/{name}"}
    if kind is Any:
        return {}
    if origin is Literal:
        values = list(typing.get_args(kind))
        return {"const": values[0]} if len(values) == 1 else {"enum": values}
    if origin in (types.UnionType, typing.Union):
        return {"anyOf": [type_schema(a, defs) for a in typing.get_args(kind)]}
    if origin is list:
        (item,) = typing.get_args(kind)
        return {"type": "array", "items": type_schema(item, defs)}
    if origin is dict:
        _, item = typing.get_args(kind)
        return {"type": "object", "additionalProperties": type_schema(item, defs)}
    if kind is type(None):
        return {"type": "null"}
    simple = {float: "number", int: "integer", str: "string", bool: "boolean"}
    if kind in simple:
        return {"type": simple[kind]}
    raise TypeError(f"no JSON Schema for {kind!r}")  # pragma: no cover - a spec definition error


def _required(f: dataclasses.Field) -> bool:
    """A field is required unless it has a default (added later: older files may lack it)."""
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


#: The shipped schema file of each spec version.
SCHEMA_FILES = {FSM_SCHEMA: "fsm.schema.json", ARMS_SCHEMA: "fsm-arms.schema.json"}


def dataclass_schema(kind: type, schema_id: str, title: str) -> dict[str, Any]:
    """The JSON Schema document (draft 2020-12) of the spec dataclass ``kind``.

    The top-level object is ``kind``'s own entry; every nested dataclass is a ``$defs`` entry;
    ``$id`` is ``urn:<schema_id>`` (the spec's ``schema`` string, e.g. ``lfdpipe.fsm/2``).
    """
    defs: dict[str, Any] = {}
    type_schema(kind, defs)
    top = defs.pop(kind.__name__)
    return {"$schema": SCHEMA_URI, "$id": f"urn:{schema_id}", "title": title, **top, "$defs": defs}


def generate(version: str = FSM_SCHEMA) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of :class:`~lfdpipe.fsm.spec.FsmSpec` (``version`` ``lfdpipe.fsm/2``)
    or of :class:`~lfdpipe.fsm.spec.ArmsSpec` (``lfdpipe.fsm/3``)."""
    kind = {FSM_SCHEMA: FsmSpec, ARMS_SCHEMA: ArmsSpec}[version]
    title = "lfdpipe FSM spec" + (" of several arms" if kind is ArmsSpec else "")
    return dataclass_schema(kind, version, title)


@cache
def shipped(version: str = FSM_SCHEMA) -> dict[str, Any]:
    """The schema file shipped in the package for ``version``."""
    return json.loads(resources.files("lfdpipe.fsm").joinpath(SCHEMA_FILES[version]).read_text(encoding="utf-8"))


def main() -> None:
    import sys

    version = ARMS_SCHEMA if "--arms" in sys.argv[1:] else FSM_SCHEMA
    print(json.dumps(generate(version), indent=2, ensure_ascii=False))


if __name__ == "__main__":
    main()
