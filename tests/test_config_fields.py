"""Drift test of the pipeline-file declarations: every key is declared once, with a doc, and the
declarations, the shipped pipeline files, the vocabularies of the stages and to_dict/from_dict agree."""

import dataclasses
import typing
from pathlib import Path

import pytest

from lfdpipe import align, config, criteria, records
from lfdpipe.config import load_config

ROOT = Path(__file__).resolve().parents[1]
PIPELINES = sorted((ROOT / "pipelines").glob("*.toml"))


def _tables():
    """Every dataclass a pipeline file is parsed into (the sections and the tables below them)."""
    seen, todo = [], list(config.SECTIONS.values())
    while todo:
        cls = todo.pop(0)
        seen.append(cls)
        for hint in typing.get_type_hints(cls).values():
            item = config.named_tables_item(hint) or hint
            if dataclasses.is_dataclass(item) and item not in seen:
                todo.append(item)
    return seen


TABLES = _tables()


def test_the_tables_are_all_found():
    assert {c.__name__ for c in TABLES} == {
        "PipelinePaths", "IngestConfig", "EeConfig", "ArmConfig", "ObjectConfig", "CsvConfig", "AlignConfig",
        "CriteriaConfig", "SegmentConfig", "EvaluateConfig", "Table2Config", "GeneralizationConfig", "BimanualConfig", "TransportEvalConfig", "FitConfig",
        "ReplayConfig", "SourceConfig", "BphmmConfig", "HmmConfig", "ChangepointConfig", "DominanceConfig", "CycleConfig",
        "HandConfig", "GraspConfig", "GraspDemoConfig", "BulbConfig", "BulbDemoConfig",
        "DyadsConfig", "TransportPrimitivesConfig", "TransportFitConfig"}


@pytest.mark.parametrize("cls", TABLES, ids=lambda c: c.__name__)
def test_every_key_is_declared_with_a_doc(cls):
    for f in dataclasses.fields(cls):
        assert f.metadata.get("doc"), f"{cls.__name__}.{f.name}: declare it with config.key(..., doc=...)"
        assert set(f.metadata) >= {"unit", "choices", "checks", "auto"}, f"{cls.__name__}.{f.name}"
        if f.metadata["choices"]:
            hint = typing.get_type_hints(cls)[f.name]
            assert f.default in f.metadata["choices"] or set(f.default) <= set(f.metadata["choices"])
            assert hint in (str, tuple[str, ...])


@pytest.mark.parametrize("cls", TABLES, ids=lambda c: c.__name__)
def test_class_docstrings_do_not_list_the_keys_by_hand(cls):
    assert "Attributes\n" not in (cls.__doc__ or "")


def test_allowed_values_are_the_stages_vocabularies():
    meta = {(c.__name__, f.name): f.metadata["choices"] for c in TABLES for f in dataclasses.fields(c)}
    assert meta["AlignConfig", "features"] is align.FEATURES is records.ALIGN_FEATURES
    assert meta["CriteriaConfig", "variables"] is criteria.VARIABLES is records.CRITERIA_VARIABLES
    assert meta["SegmentConfig", "frame_rule"] is records.FRAME_RULES
    assert meta["AlignConfig", "anchors"] is records.ALIGN_ANCHORS
    assert meta["IngestConfig", "time_source"] is records.TIME_SOURCES
    assert meta["EeConfig", "wrench_frame"] is records.WRENCH_FRAMES
    assert meta["FitConfig", "objective"] is records.SEDS_OBJECTIVES
    assert meta["DominanceConfig", "variables"] is records.DOMINANCE_VARIABLES
    # The data contract's names are records' (config re-exports them for the stages).
    assert config.contract_fields is records.contract_fields and config.AXES is records.AXES


def test_known_sections_follow_the_pipeline_config():
    assert config.KNOWN_SECTIONS == ("pipeline", "ingest", "source", "align", "criteria", "segment", "dominance", "evaluate", "fit", "cycle",
                                     "replay", "hand", "grasp", "bulb", "dyads", "transport_primitives", "transport_fit")


@pytest.mark.parametrize("path", PIPELINES, ids=lambda p: p.name)
def test_every_shipped_pipeline_parses_and_every_key_is_declared(path):
    import tomllib

    cfg = load_config(path, base_dir=ROOT)
    data = tomllib.loads(path.read_text())

    def check(table, cls, where):
        declared = {f.name: f for f in config.keys(cls)}
        hints = typing.get_type_hints(cls)
        for k, v in table.items():
            assert k in declared, f"{path.name}: [{where}] {k}"
            hint = hints[k]
            if dataclasses.is_dataclass(hint):
                check(v, hint, f"{where}.{k}")
            elif (item := config.named_tables_item(hint)) is not None:
                for name, sub in v.items():
                    check(sub, item, f"{where}.{k}.{name}")

    for name, table in data.items():
        check(table, config.SECTIONS[name], name)
    assert cfg.pipeline.name == path.stem


@pytest.mark.parametrize("path", PIPELINES, ids=lambda p: p.name)
def test_to_dict_from_dict_round_trip_every_section(path):
    import json

    cfg = load_config(path, base_dir=ROOT)
    for name in config.KNOWN_SECTIONS:
        section = getattr(cfg, name)
        plain = json.loads(json.dumps(section.to_dict()))  # as it is stored in artifact metadata
        assert type(section).from_dict(plain) == section, name


@pytest.mark.parametrize("cls", [c for c in TABLES if c not in (config.PipelinePaths, config.ObjectConfig, config.ArmConfig)],
                         ids=lambda c: c.__name__)
def test_from_dict_of_an_older_artifact_takes_the_defaults(cls):
    assert cls.from_dict({}) == cls()
    assert cls.from_dict({**cls().to_dict(), "a_key_of_the_future": 1}) == cls()
