"""The FSM spec: shipped schema = generated schema, validation errors name the path, the table, the CLI."""

import copy
import re
import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from typer.testing import CliRunner

from lfdpipe.cli import app
from lfdpipe.fsm.schema import generate, shipped
from lfdpipe.fsm.show import states_table
from lfdpipe.fsm.spec import FsmSpec, behaviour_sha256
from lfdpipe.fsm.validate import validate_document

GOLDEN_FSM = Path(__file__).resolve().parent / "golden" / "fsm_grating_seed11.json"


@pytest.fixture
def spec_doc():
    return json.loads(GOLDEN_FSM.read_text())


def test_shipped_schema_is_the_generated_one():
    assert shipped() == generate(), "regenerate: python -m lfdpipe.fsm.schema > lfdpipe/fsm/fsm.schema.json"
    jsonschema.Draft202012Validator.check_schema(shipped())


def test_the_shipped_schema_of_several_arms_is_the_generated_one_and_every_field_is_described():
    from lfdpipe.fsm.spec import ARMS_SCHEMA

    assert shipped(ARMS_SCHEMA) == generate(ARMS_SCHEMA), \
        "regenerate: python -m lfdpipe.fsm.schema --arms > lfdpipe/fsm/fsm-arms.schema.json"
    schema = shipped(ARMS_SCHEMA)
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["properties"]["schema"] == {"const": ARMS_SCHEMA, "description": schema["properties"]["schema"]["description"]}
    for name, definition in [("ArmsSpec", schema), *schema["$defs"].items()]:
        for field, prop in definition["properties"].items():
            assert prop.get("description"), f"{name}.{field}"


def test_every_field_has_a_description():
    schema = generate()
    for name, definition in [("FsmSpec", schema), *schema["$defs"].items()]:
        assert definition["description"], name
        for field, prop in definition["properties"].items():
            assert prop.get("description"), f"{name}.{field}"


def test_the_golden_spec_is_valid(spec_doc):
    spec, problems = validate_document(spec_doc)
    assert problems == [] and isinstance(spec, FsmSpec)


def _broken(doc, edit):
    doc = copy.deepcopy(doc)
    edit(doc)
    return validate_document(doc)[1]


def _unstable(doc):
    A = np.asarray(doc["states"][0]["legs"][0]["motion"]["position"]["A"])
    doc["states"][0]["legs"][0]["motion"]["position"]["A"] = (-A).tolist()


def _not_pd(doc):
    cov = doc["states"][1]["force"][0]["model"]["covariances"]
    cov[0] = (-np.asarray(cov[0])).tolist()


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.pop("task"), r"^\$: 'task' is a required property"),
    (lambda d: d["states"][0].update(frame=3), r"^\$\.states\[0\]\.frame: 3 is not of type 'string'"),
    (lambda d: d["states"][0]["variables"].update(z="effort"), r"\$\.states\[0\]\.variables\.z: 'effort' is not one of"),
    (lambda d: d.update(schema="lfdpipe.fsm/0"), r"^\$\.schema: 'lfdpipe.fsm/2' was expected"),
    (lambda d: d["states"][0].update(frame="table"), r"\$\.states\[0\]\.frame: 'table' is not one of the frames"),
    (_unstable, r"\$\.states\[0\]\.legs\[0\]\.motion\.position: .*A_k \+ A_kᵀ"),
    (_not_pd, r"\$\.states\[1\]\.force\[0\]\.model\.covariances\[0\]: not positive definite"),
    (lambda d: d["states"][1].update(force=[]), r"\$\.states\[1\]\.force: expected one profile per force axis \['z'\]"),
    (lambda d: d["states"][0]["legs"][0]["attractor"].update(quaternion=[1.0, 0.1, 0.0, 0.0]),
     r"attractor\.quaternion: quaternion norm is 1\.00498"),
    (lambda d: d["transitions"][2].update(target=7), r"\$\.transitions\[2\]\.target: 7 is not a state index"),
    (lambda d: d["states"][2]["stiffness"]["model"].update(priors=[0.5, 0.2, 0.2]),
     r"stiffness\.model\.priors: expected positive weights summing to 1"),
    (lambda d: d["states"][0].update(name="contact"),
     r"^\$\.states\[0\]\.name: expected 'reach' for a state with force axes \[\] and exit 'attractor', got 'contact'"),
    (lambda d: d["states"][0]["legs"][0].update(name="press"),
     r"^\$\.states\[0\]\.legs: expected legs \['reach'\] in a 'reach' state, got \['press'\]"),
    (lambda d: d["states"][0]["legs"][0].update(name="approach"), r"legs\[0\]\.name: 'approach' is not one of"),
    (lambda d: d["states"][0]["legs"][0].update(fallback=3), r"legs\[0\]\.fallback: 3 is not valid"),
])
def test_each_problem_is_named_by_its_path(spec_doc, edit, message):
    problems = _broken(spec_doc, edit)
    assert any(re.search(message, p) for p in problems), problems


def test_the_behaviour_hash_ignores_provenance_and_sees_every_executed_number(spec_doc):
    base = behaviour_sha256(spec_doc)
    moved = copy.deepcopy(spec_doc)  # the same fit in another checkout: other paths, other artifact hashes
    moved["provenance"]["pipeline"] = "/elsewhere/pipelines/grating.toml"
    moved["provenance"]["inputs"] = {"/elsewhere/" + k: "f" * 64 for k in spec_doc["provenance"]["inputs"]}
    assert behaviour_sha256(moved) == base == behaviour_sha256(FsmSpec.from_dict(spec_doc))
    assert len(base) == 64 and "provenance" in spec_doc  # the document itself is not changed
    for edit in (lambda d: d["states"][0]["stiffness"]["map"].update(gain=0.2501),
                 lambda d: d["transitions"].reverse(), lambda d: d.update(rate_hz=d["rate_hz"] + 1)):
        other = copy.deepcopy(spec_doc)
        edit(other)
        assert behaviour_sha256(other) != base


def test_table_of_states_reads_like_table_one(spec_doc):
    spec, _ = validate_document(spec_doc)
    table = states_table(spec)
    assert "| ψ2 | passes | grater | x | x | **F** |" in table
    assert "passes, ≤" in table and "| ψ2 | stroke | z |" in table and "| ψ2 | return | – |" in table
    assert table.count("\n| ψ") == 3 + 4  # 3 states, 4 legs
    assert "the tool centre point the demonstrations recorded is at (0.000, 0.000, 0.000)" in table
    # every row has the header's number of cells, and each leg's values are its own
    for block in (b for b in table.split("\n\n") if b.startswith("|")):
        rows = [r for r in block.splitlines() if r.startswith("|")]
        assert len({r.count(" | ") for r in rows if not r.startswith("|---")}) == 1, block
    stroke = next(r for r in table.splitlines() if r.startswith("| ψ2 | stroke |"))
    leg = spec.states[1].legs[0]
    assert f"| {leg.orientation_frame} | CDS (K=4); fallback: orientation: linear DS" in stroke
    assert stroke.endswith(f"| {leg.settle_speed * 1000:.1f} mm/s |")
    assert "| ψ1 | reach | – |" in table and "fallback" not in next(
        r for r in table.splitlines() if r.startswith("| ψ1 | reach | – |"))


def test_a_fallback_leg_is_valid_and_shown(spec_doc):
    from lfdpipe.fsm.spec import Seds
    from lfdpipe.models.seds import SEDS

    doc = copy.deepcopy(spec_doc)
    leg = doc["states"][2]["legs"][0]
    m = SEDS.linear(np.asarray(leg["attractor"]["position"]), gain=1.2, spread=0.02).to_dict()
    leg["motion"]["position"] = {k: m[k] for k in ("attractor", "priors", "means", "covariances", "A", "b")}
    leg["fallback"] = "position and orientation: linear DS (the demonstrations stay within the leg's tolerance)"
    spec, problems = validate_document(doc)
    assert problems == [] and isinstance(spec.states[2].legs[0].motion.position, Seds)
    table = states_table(spec)
    assert "| ψ3 | reach | bowl | x | x | x |" in table and "CDS×1 (K=1)" in table
    row = next(r for r in table.splitlines() if r.startswith("| ψ3 | reach | – |"))
    assert "CDS (K=1); fallback: position and orientation: linear DS (the demonstrations stay within" in row


def test_cli_validate_and_show(tmp_path, spec_doc):
    runner = CliRunner()
    good = tmp_path / "fsm.json"
    good.write_text(json.dumps(spec_doc))
    result = runner.invoke(app, ["fsm", "validate", str(good)])
    assert result.exit_code == 0, result.output
    assert result.stdout == f"{good}: valid lfdpipe.fsm/2 spec, 3 states\n" and result.stderr == ""
    quiet = runner.invoke(app, ["-q", "fsm", "validate", str(good)])
    assert quiet.exit_code == 0 and quiet.stdout == "" and quiet.stderr == ""
    result = runner.invoke(app, ["fsm", "show", str(good), "--out", str(tmp_path / "fsm.md")])
    assert result.exit_code == 0 and "| ψ1 | reach | grater |" in result.stdout
    assert (tmp_path / "fsm.md").read_text() == result.stdout

    bad = copy.deepcopy(spec_doc)
    _unstable(bad)
    bad["states"][0]["frame"] = "table"
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    result = runner.invoke(app, ["fsm", "validate", str(path)])
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert all(line.startswith(f"Error: {path}: $.states[0]") for line in lines) and len(lines) >= 2
    assert "Traceback" not in result.output

    (tmp_path / "junk.json").write_text("{not json")
    result = runner.invoke(app, ["fsm", "show", str(tmp_path / "junk.json")])
    assert result.exit_code == 1 and "junk.json: not JSON" in result.stderr
    result = runner.invoke(app, ["fsm", "validate", str(tmp_path / "missing.json")])
    assert result.exit_code == 1 and "missing.json: file not found" in result.stderr


def test_runner_desired_position_leads_a_held_arm_by_at_most_the_cap(spec_doc):
    from lfdpipe.fsm.runtime import Observation, SkillRunner

    spec = FsmSpec.from_dict(spec_doc)
    identity = (np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    runner = SkillRunner(spec, dt=0.01, max_lead_m=0.03)
    held = Observation(ee_pos=np.array([-0.15, 0.08, 0.12]), ee_quat=np.array([0.0, 1.0, 0.0, 0.0]),
                       objects={"grater": identity, "bowl": identity})
    leads = [np.linalg.norm(runner.command(held).pos - held.ee_pos) for _ in range(300)]
    # starts at the measured position: the first set-point is one DS step (capped) from it
    first_step = np.linalg.norm(spec.states[0].legs[0].motion.position.to_model().predict(held.ee_pos)) * 0.01
    assert leads[0] == pytest.approx(min(first_step, 0.03), rel=1e-9, abs=1e-12)
    assert max(leads) <= 0.03 + 1e-9 and leads[-1] > 0.029  # runs ahead, up to the cap
    assert runner.state == 0                   # a held arm does not reach the attractor
