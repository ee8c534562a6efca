"""``io.load_segments``: segments.json back to a schema-checked Segmentation, with clear errors."""

import copy
import json

import numpy as np
import pytest

from lfdpipe.config import SegmentConfig
from lfdpipe.errors import InputError
from lfdpipe.io import load_segments, segmentation_from_document, write_json
from lfdpipe.records import Segmentation, State
from lfdpipe.segment import label_runs, segments_document

GOLDEN = __import__("pathlib").Path(__file__).parent / "golden" / "segments_grating_seed11.json"


def small_segmentation() -> Segmentation:
    frame_label = np.array([1, 1, 1, 0, 0, 2, 2, 2])
    variable_label = np.array([[0] * 8, [0] * 8, [0, 0, 1, 1, 1, 0, 0, 0]])
    states = tuple(State(index=k, start_index=a, end_index=b, start=a / 100, end=b / 100, frame=f,
                         variables={"x": "position", "y": "position", "z": v}, lam={"x": 0.1, "y": 0.2, "z": -0.3})
                   for k, (a, b, f, v) in enumerate([(0, 3, "grater", "position"), (3, 5, "grater", "force"),
                                                     (5, 8, "bowl", "position")]))
    return Segmentation(frames=("base", "grater", "bowl"), variables=("position", "force"), states=states,
                        frame_label=frame_label, variable_label=variable_label,
                        options=SegmentConfig(min_state_s=0.5, frame_rule="vote"),
                        demo_boundaries_s={"d0": (0.031, 0.052), "d1": (0.029, 0.06)})


def test_a_saved_segmentation_loads_back_equal(tmp_path):
    seg = small_segmentation()
    path = write_json(tmp_path / "segments.json",
                      segments_document(seg, None, {"options": seg.options.to_dict()}))
    back = load_segments(path)
    assert back.frames == seg.frames and back.variables == seg.variables and back.states == seg.states
    np.testing.assert_array_equal(back.frame_label, seg.frame_label)
    np.testing.assert_array_equal(back.variable_label, seg.variable_label)
    assert back.options == seg.options and back.boundaries == seg.boundaries == [3, 5]
    assert dict(back.demo_boundaries_s) == dict(seg.demo_boundaries_s)


def test_labels_are_run_length_encoded_with_names():
    assert label_runs(np.array([1, 1, 0, 0, 0, 2]), ("base", "grater", "bowl")) == [[0, "grater"], [2, "base"],
                                                                                    [5, "bowl"]]


def test_the_golden_document_loads():
    seg = load_segments(GOLDEN)
    assert [s.frame for s in seg.states] == ["grater", "grater", "bowl"]
    assert seg.frame_label.shape == (seg.states[-1].end_index,) and seg.variable_label.shape[0] == 3
    assert set(seg.demo_boundaries_s) == {f"demo_{i:02d}" for i in range(6)}


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(schema="lfdpipe.segments/0"), "schema is 'lfdpipe.segments/0', expected 'lfdpipe.segments/2'"),
    (lambda d: d["states"][1].update(frame="table"), "states[1].frame: 'table' is not one of"),
    (lambda d: d["states"][0].pop("lambda"), "states[0]: missing or malformed field"),
    (lambda d: d["demos"]["d0"].update(boundaries_s="3.1"), "demos.d0.boundaries_s: expected a list of seconds"),
    (lambda d: d["labels"]["frame"].__setitem__(1, [2, "table"]), "labels.frame: 'table' is not one of"),
    (lambda d: d["labels"]["z"].__setitem__(0, [1, "position"]), "labels.z: run starts must increase from 0"),
    (lambda d: d["labels"].update(n_samples=0), "labels.n_samples: expected a positive integer"),
])
def test_a_malformed_document_names_the_file_and_the_field(tmp_path, edit, message):
    seg = small_segmentation()
    doc = json.loads(json.dumps(segments_document(seg, None, {})))
    bad = copy.deepcopy(doc)
    edit(bad)
    path = tmp_path / "segments.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(InputError) as err:
        load_segments(path)
    assert str(path) in str(err.value) and message in str(err.value)


def test_a_missing_file_says_which_stage_writes_it(tmp_path):
    with pytest.raises(InputError, match=r"run `lfdpipe segment` first"):
        load_segments(tmp_path / "segments.json")


def test_a_document_without_labels_still_loads_its_states():
    doc = json.loads(json.dumps(segments_document(small_segmentation(), None, {})))
    del doc["labels"]
    seg = segmentation_from_document(doc)
    assert len(seg.states) == 3 and seg.frame_label.size == 0


def test_a_segmenters_shared_labels_load_back_and_a_version_1_document_still_loads(tmp_path):
    from dataclasses import replace

    seg = replace(small_segmentation(), method="hmm", n_labels=3,
                  demo_sequences={"d0": ((0.0, 0), (0.031, 2), (0.052, 0)), "d1": ((0.0, 1), (0.06, 2))})
    doc = segments_document(seg, None, {"options": seg.options.to_dict()})
    assert doc["demos"]["d0"]["sequence"] == [[0.0, 0], [0.031, 2], [0.052, 0]] and doc["method"] == "hmm"
    back = load_segments(write_json(tmp_path / "segments.json", doc))
    assert back.method == "hmm" and back.n_labels == 3 and dict(back.demo_sequences) == dict(seg.demo_sequences)
    old = copy.deepcopy(doc)
    old.update(schema="lfdpipe.segments/1")
    for k in ("method", "n_labels"):
        old.pop(k)
    for entry in old["demos"].values():
        entry.pop("sequence")
    v1 = segmentation_from_document(old)
    assert v1.method == "variance" and v1.n_labels == 0 and not v1.demo_sequences and v1.states == seg.states
    bad = copy.deepcopy(doc)
    bad["demos"]["d1"]["sequence"] = [[0.0, 1], [0.06, 3]]  # label 3 of 3 labels
    with pytest.raises(InputError, match=r"demos\.d1\.sequence: expected \[\[start_s, label\]"):
        segmentation_from_document(bad, "x.json")
