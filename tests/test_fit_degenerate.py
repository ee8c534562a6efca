"""Fit on degenerate but valid demonstrations: a spec, never a crash.

Each case takes the small synthetic grating dataset of ``test_fit.py`` and makes one state's
motion degenerate the way third-party tasks did: the tool held still, a motion along one axis
of the state's frame only, a state a few samples long, or only two demonstrations.
"""

import copy
import dataclasses
import json

import numpy as np

from lfdpipe.io import segmentation_from_document
import pytest

from lfdpipe.errors import InputError
from lfdpipe.fit import fit_skill
from lfdpipe.fsm.validate import semantic_problems, validate_document
from lfdpipe.records import DemoSet
from lfdpipe.rotations import rotation_from_wxyz

from test_fit import build_inputs


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    return build_inputs(tmp_path_factory.mktemp("degenerate"))


def _first_state_end(doc, demo) -> int:
    return int(round(doc["demos"][demo.demo_id]["boundaries_s"][0] * demo.rate_hz))


def _with_first_state(demos: DemoSet, doc, path) -> DemoSet:
    """Every demo's first state replaced by ``path(demo, end)``: EE positions (end, 3), base frame,
    with the orientation held at the state's last sample."""
    out = []
    for d in demos:
        end = _first_state_end(doc, d)
        pos, quat = d.ee_pos.copy(), d.ee_quat.copy()
        pos[:end] = path(d, end)
        quat[:end] = quat[end]
        out.append(dataclasses.replace(d, ee_pos=pos, ee_quat=quat))
    return DemoSet(tuple(out), source=demos.source)


def _valid(spec):
    assert semantic_problems(spec) == []
    parsed, problems = validate_document(json.loads(json.dumps(spec.to_dict())))
    assert problems == [] and parsed == spec


def test_a_tool_held_still_gives_a_spec_with_a_recorded_fallback(inputs):
    cfg, demos, doc, aligned, crit = inputs
    rng = np.random.default_rng(0)

    def still(d, end):  # the tool held at its end point, with 1e-12 m of numerical noise
        return d.ee_pos[end] + 1e-12 * rng.normal(size=(end, 3))

    spec, _ = fit_skill(_with_first_state(demos, doc, still), segmentation_from_document(doc), aligned, crit, cfg.fit)
    _valid(spec)
    leg = spec.states[0].legs[0]
    assert leg.fallback.startswith("position and orientation: linear DS (the demonstrations stay within "
                                   "the leg's tolerance of the attractor")      # what and why
    # the other legs keep their fitted position models (the generator's orientation is constant)
    assert all(lg.fallback is None or lg.fallback.startswith("orientation:") for st in spec.states[1:] for lg in st.legs)
    assert all(len(lg.motion.position.priors) == cfg.fit.motion_components for st in spec.states[1:] for lg in st.legs)
    # the fallback is the linear DS ẋ = −k (x − x*) with k > 0
    model = leg.motion.position.to_model()
    x_star = np.asarray(leg.attractor.position)
    v = model.predict(x_star + [0.01, 0.0, 0.0])
    assert v[0] < 0 and abs(v[1]) < 1e-12 and abs(v[2]) < 1e-12


def test_a_motion_along_one_axis_of_the_state_frame_fits(inputs):
    """The trigger of "Matrix is not positive definite": y and z constant in the state's frame."""
    cfg, demos, doc, aligned, crit = inputs
    frame = doc["states"][0]["frame"]

    def along_x(d, end):
        track = d.objects[frame]
        R = rotation_from_wxyz(track.quat[end])
        local_end = R.inv().apply(d.ee_pos[end] - track.pos[end])
        s = np.linspace(0.15, 0.0, end) ** 2 / 0.15
        local = local_end + np.column_stack([-s, np.zeros(end), np.zeros(end)])
        return track.pos[end] + R.apply(local)

    spec, _ = fit_skill(_with_first_state(demos, doc, along_x), segmentation_from_document(doc), aligned, crit, cfg.fit)
    _valid(spec)
    leg = spec.states[0].legs[0]
    # a real motion: the position is fitted, only the (held) orientation is the linear DS
    assert leg.fallback == "orientation: linear DS (no demonstration turns the tool by 0.001 rad or more)"
    assert len(leg.motion.position.priors) == cfg.fit.motion_components
    model = leg.motion.position.to_model()
    x_star = np.asarray(leg.attractor.position)
    path = model.integrate(x_star + [-0.1, 0.0, 0.0], dt=0.01, n_steps=3000)
    assert np.linalg.norm(path[-1] - x_star) < 2e-3


def test_a_state_a_few_samples_long_fits(inputs):
    cfg, demos, doc, aligned, crit = inputs
    short = copy.deepcopy(doc)
    first = short["states"][0]
    cut = dict(first, index=1, start=first["end"] - 0.06, start_index=first["end_index"] - 6)
    short["states"] = [dict(first, end=cut["start"], end_index=cut["start_index"]), cut] + [
        dict(s, index=s["index"] + 1) for s in short["states"][1:]]
    for entry in short["demos"].values():
        b = entry["boundaries_s"]
        entry["boundaries_s"] = [round(b[0] - 0.06, 2)] + b          # 6 samples at 100 Hz
    spec, _ = fit_skill(demos, segmentation_from_document(short), aligned, crit, cfg.fit)
    _valid(spec)
    assert len(spec.states) == 4
    assert all(len(st.legs) >= 1 for st in spec.states)
    assert spec.states[1].demonstrated.duration_s == pytest.approx([0.06] * len(demos), abs=0.011)


def test_two_demonstrations_are_enough(inputs):
    cfg, demos, doc, aligned, crit = inputs
    two = DemoSet(demos.demos[:2], source=demos.source)
    doc2 = dict(doc, demos={d.demo_id: doc["demos"][d.demo_id] for d in two})
    spec, _ = fit_skill(two, segmentation_from_document(doc2), aligned, crit, cfg.fit)
    _valid(spec)
    assert all(st.demonstrated.n_demos == 2 for st in spec.states)


def test_one_demonstration_is_a_one_line_error(inputs):
    cfg, demos, doc, aligned, crit = inputs
    one = DemoSet(demos.demos[:1], source="work/demos")
    with pytest.raises(InputError, match=r"^work/demos: fitting needs at least 2 demonstrations, got 1$"):
        fit_skill(one, segmentation_from_document(doc), aligned, crit, cfg.fit)



def _with_tcp(demos: DemoSet, offsets) -> DemoSet:
    """Each demo's ``meta["tcp"]`` set to the next offset (m, EE frame), or removed for ``None``."""
    out = []
    for d, off in zip(demos, offsets):
        meta = {k: v for k, v in d.meta.items() if k != "tcp"}
        if off is not None:
            meta["tcp"] = {"offset_m": list(off), "quat_wxyz": [1.0, 0.0, 0.0, 0.0], "origin": "/tf_static[tcp]"}
        out.append(dataclasses.replace(d, meta=meta))
    return DemoSet(tuple(out), source=demos.source)


def test_the_spec_records_the_demonstrations_tool_centre_point(inputs):
    """Mean and SD over the demonstrations (m, EE frame); none recorded → null; a mixed set is refused."""
    from lfdpipe.fit import tool_centre_point

    demos = inputs[1]
    n = len(demos)
    lengths = np.linspace(0.2, 0.3, n)
    tcp = tool_centre_point(_with_tcp(demos, [(0.0, 0.0, v) for v in lengths]))
    assert tcp.n_demos == n and tcp.offset_m == pytest.approx([0.0, 0.0, lengths.mean()], abs=1e-6)
    assert tcp.sd_m == pytest.approx([0.0, 0.0, lengths.std()], abs=1e-6)
    assert tool_centre_point(_with_tcp(demos, [None] * n)) is None
    mixed = _with_tcp(demos, [(0.0, 0.0, 0.2)] * (n - 1) + [None])
    with pytest.raises(InputError, match=rf"demo {list(demos)[-1].demo_id}: no tool centre point \(meta.tcp\), while"
                                         rf" {n - 1} other demonstrations have one"):
        tool_centre_point(mixed)
