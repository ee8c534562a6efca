"""The shared JSON helpers of lfdpipe.io: strict-JSON cleaning and schema problems with JSON paths."""

import math

import numpy as np
import pytest

from lfdpipe.io import dumps_json, finite_json, json_schema_problems

SCHEMA = {"type": "object", "required": ["a", "b"],
          "properties": {"a": {"type": "array", "items": {"type": "number"}}, "b": {"type": "string"}}}


def test_finite_json_replaces_every_non_finite_float_at_any_depth():
    doc = {"x": math.nan, "y": [1.0, math.inf, (np.float64(-np.inf), 2)], "z": {"w": np.float32(0.5)}, "s": "nan"}
    out = finite_json(doc)
    assert out == {"x": None, "y": [1.0, None, [None, 2]], "z": {"w": 0.5}, "s": "nan"}
    dumps_json(out)  # strict JSON (allow_nan=False) accepts it
    with pytest.raises(ValueError):
        dumps_json(doc)


def test_json_schema_problems_name_the_json_path_sorted_and_limited():
    assert json_schema_problems(SCHEMA, {"a": [1, 2.5], "b": "ok"}) == []
    probs = json_schema_problems(SCHEMA, {"a": [1, "two", "three"], "b": 3})
    assert probs[0].startswith("$.a[1]: 'two' is not of type 'number'")
    assert [p.split(":")[0] for p in probs] == ["$.a[1]", "$.a[2]", "$.b"]
    assert len(json_schema_problems(SCHEMA, {"a": [1, "two", "three"], "b": 3}, limit=2)) == 2
    assert json_schema_problems(SCHEMA, {"a": []}) == ["$: 'b' is a required property"]
