"""The transport spec: JSON round trip, shipped schema, and refusal of gains that violate eq. 10."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lfdpipe.errors import InputError
from lfdpipe.transport import schema
from lfdpipe.transport.spec import TRANSPORT_SCHEMA, TransportSpec, load_spec, save_spec

HAND_SPEC = Path(__file__).resolve().parents[1] / "fixtures" / "transport" / "hand_spec.json"


def _doc() -> dict:
    return json.loads(HAND_SPEC.read_text())


def test_round_trip(tmp_path):
    spec = load_spec(HAND_SPEC)
    assert spec.schema == TRANSPORT_SCHEMA and spec.initial == "stop"
    out = save_spec(tmp_path / "t.json", spec)
    assert load_spec(out) == spec
    assert TransportSpec.from_dict(spec.to_dict()) == spec


def test_shipped_schema_is_generated():
    assert schema.shipped() == schema.generate()


@pytest.mark.parametrize("field, value, reason", [
    ("kp_x", -0.2, r"K_p,x must be > 0"),
    ("kd_x", 0.0, r"K_d,x must be > 0"),
    ("kp_y", 0.5, r"K_p,y must be < 0"),
    ("kd_y", 0.3, r"K_d,y must be < 0"),
])
def test_impossible_gains_are_refused_with_the_reason(tmp_path, field, value, reason):
    doc = _doc()
    doc["vision"][field] = value
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"bad\.json: vision gains violate eq\. 10.*" + reason) as info:
        load_spec(path)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.update(initial="nowhere"), r"initial: 'nowhere' is not a state"),
    (lambda d: d["transitions"].append({"source": "walk", "target": "x", "cue": None}), r"target: 'x' is not a state"),
    (lambda d: d["states"][1].update(duration_s=None), r"needs a ramp time"),
    (lambda d: d["admittance"].update(mass=[1.0] * 5), r"admittance.mass: expected 6 values"),
    (lambda d: d["transitions"][0]["cue"].update(component="fw"), r"component: expected one of"),
    (lambda d: d.update(schema="lfdpipe.fsm/2"), r"schema: expected 'lfdpipe.transport/1'"),
    (lambda d: d.update(extra=1), r"unknown field 'extra'"),
])
def test_malformed_spec_is_one_line_naming_the_file(tmp_path, edit, match):
    doc = _doc()
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=match):
        load_spec(path)


def test_load_spec_checks_the_shipped_schema(monkeypatch):
    """load_spec holds a document to the shipped JSON Schema, not only to the dataclasses: a stricter shipped
    schema (task at most 3 characters) refuses the fixture with the field's path."""
    strict = json.loads(json.dumps(schema.generate()))
    strict["properties"]["task"]["maxLength"] = 3
    monkeypatch.setattr(schema, "shipped", lambda: strict)
    with pytest.raises(InputError, match=r"hand_spec\.json: task: 'transport' is too long"):
        load_spec(HAND_SPEC)
