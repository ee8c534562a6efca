"""Pipeline files: one TOML file describes one task.

A pipeline file has a ``[pipeline]`` section naming the folders, and one section
per stage (``[ingest]``, ``[align]``, ``[criteria]`` ...). Every section is
parsed into a frozen dataclass; an unknown key, a wrong type or an invalid value
is a :class:`~lfdpipe.errors.ConfigError` naming the file, the key and what was
expected.

Every key is declared once, as a field of its section's dataclass made by :func:`key`: the
default, and in the field's metadata its description (``doc``, Markdown), unit, allowed values
(``choices``, from the shared vocabularies in :mod:`lfdpipe.records`) and value checks. One generic
parser (:func:`_parse_table`) reads any section from those fields, and one generic
``to_dict`` / ``from_dict`` (:class:`Section`) writes and reads it back; ``docs/pipeline-files.md``
is generated from the same metadata (:mod:`lfdpipe.configdoc`).

Relative folder paths resolve against the working directory lfdpipe runs in
(the project root when run from the Makefile); absolute paths stay as they are.
"""

from __future__ import annotations

import collections.abc
import dataclasses
import difflib
import re
import tomllib
import typing
from dataclasses import MISSING, dataclass, field
from pathlib import Path
from types import UnionType
from typing import Any, Callable, Mapping

from lfdpipe.errors import ConfigError
# The data contract's names live in lfdpipe.records; re-exported here for the stages that import them
# from the config (``from lfdpipe.config import AXES``).
from lfdpipe.records import (ALIGN_ANCHORS, ALIGN_FEATURES, AXES, BPHMM_COVARIANCE_PRIORS,  # noqa: F401
                             BPHMM_EMISSIONS, CHANGEPOINT_COSTS,
                             CRITERIA_VARIABLES, DOMINANCE_VARIABLES, FRAME_RULES, QUAT_COMPONENTS, SEGMENT_METHODS, SEGMENTER_FEATURES, SEDS_OBJECTIVES, OBJECT_SYMMETRIES, TIME_SOURCES, VARIABLE_GROUPS, WRENCH_FRAMES,
                             check_groups, contract_fields, group_fields, multiarm_contract_fields, present_groups)

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
# Names an object may not take: they would collide with end-effector columns or frame names.
_RESERVED_OBJECT_NAMES = {"ee", "base", "t"}

# A check of one value: ``(value, where) -> None`` when it is fine, else the whole error message
# (``where`` is the dotted key, e.g. ``ingest.rate_hz``).
Check = Callable[[Any, str], "str | None"]


def rule(ok: Callable[[Any], bool], expected: str) -> Check:
    """A :data:`Check`: ``"<key>: expected <expected>, got <value>"`` unless ``ok(value)``."""
    def check(value: Any, where: str) -> str | None:
        return None if ok(value) else f"{where}: expected {expected}, got {value!r}"
    return check


POSITIVE = rule(lambda v: v > 0, "a positive number")


def at_least(low: int) -> Check:
    return rule(lambda v: v >= low, f"an integer >= {low}")


def key(default: Any = MISSING, doc: str = "", *, factory: Callable[[], Any] | None = None,
        unit: str | None = None, choices: tuple[str, ...] | None = None, checks: tuple[Check, ...] = (),
        auto: bool = False, expected: str | None = None, suggest: bool = False, item: str = "value",
        shown: str | None = None, what: str | None = None, table_key: bool = False) -> Any:
    """One key of a pipeline-file section, declared once: a dataclass field with its metadata.

    Parameters
    ----------
    default, factory
        The value when the key is absent (no default: a required key).
    doc : str
        What the key means (Markdown; the table cell of ``docs/pipeline-files.md``).
    unit : str, optional
        Unit of the value, e.g. ``"Hz"``, ``"s"``, ``"N/m"``.
    choices : tuple of str, optional
        The allowed values of a string, or of the items of a list of strings.
    checks : tuple of :data:`Check`
        Value checks, in order, on a value that is not None.
    auto : bool
        A positive number of seconds, or None when absent or ``"auto"`` (derived by the stage).
    expected, suggest
        For ``choices`` of a string: the expected-clause of the error (default ``one of 'a', 'b'``),
        and whether a close match is suggested.
    item : str
        For ``choices`` of a list: what one item is called in the error ("unknown feature 'x'").
    shown : str, optional
        The default as the docs show it, when it is not the value itself (e.g. ``"derived"``).
    what : str, optional
        What a required key holds, for the missing-key error (``"a name"``).
    table_key : bool
        The field is the name of its TOML table (``[ingest.objects.<name>]``), not a key in it.
    """
    meta = {"doc": doc, "unit": unit, "choices": choices, "checks": tuple(checks), "auto": auto,
            "expected": expected, "suggest": suggest, "item": item, "shown": shown, "what": what,
            "table_key": table_key}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


class Section:
    """The generic plain-JSON form of a section dataclass (echoed into artifact metadata)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON: lists for tuples, tables for nested sections, named tables by their name."""
        hints = _hints(type(self))
        return {f.name: _plain(getattr(self, f.name), hints[f.name]) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Any:
        """Inverse of :meth:`to_dict`; unknown keys are dropped and keys missing from older artifacts
        take the defaults."""
        hints = _hints(cls)
        return cls(**{f.name: _unplain(d[f.name], hints[f.name]) for f in dataclasses.fields(cls) if f.name in d})


def keys(cls: type) -> list[dataclasses.Field]:
    """The keys of a section: its fields, without the one naming the table."""
    return [f for f in dataclasses.fields(cls) if not f.metadata.get("table_key")]


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def optional_type(hint: Any) -> Any:
    """``X`` of ``X | None``, else None."""
    if typing.get_origin(hint) in (UnionType, typing.Union):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return args[0]
    return None


def named_tables_item(hint: Any) -> type | None:
    """The item dataclass of ``tuple[Item, ...]`` whose item has a :func:`key` with ``table_key``."""
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if args and dataclasses.is_dataclass(args[0]):
            return args[0]
    return None


def table_key_name(cls: type) -> str:
    return next(f.name for f in dataclasses.fields(cls) if f.metadata.get("table_key"))


def _plain(value: Any, hint: Any) -> Any:
    item = named_tables_item(hint)
    if item is not None:
        name = table_key_name(item)
        return {getattr(v, name): {k: x for k, x in v.to_dict().items() if k != name} for v in value}
    if isinstance(value, Section):
        return value.to_dict()
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, Path):
        return str(value)
    return value


def _unplain(value: Any, hint: Any) -> Any:
    item = named_tables_item(hint)
    if item is not None:
        return tuple(item.from_dict({table_key_name(item): k, **v}) for k, v in value.items())
    if dataclasses.is_dataclass(hint):
        return hint.from_dict(value)
    if typing.get_origin(hint) is tuple:
        return tuple(tuple(v) if isinstance(v, list) else v for v in value)
    if hint is Path:
        return Path(value)
    if typing.get_origin(hint) in (collections.abc.Mapping, dict):
        return dict(value)
    return value


@dataclass(frozen=True)
class PipelinePaths(Section):
    """The ``[pipeline]`` section: the folders of one task, all resolved to absolute paths.

    Keys: the fields below (their ``doc`` metadata; ``docs/pipeline-files.md``).
    """

    name: str = key(doc="task name (lower-case letters, digits, `_`), used in reports and artifact metadata",
                    what="a name", checks=(rule(lambda v: bool(_NAME_RE.match(v)), "lower-case letters, digits and '_'"),))
    raw: Path = key(doc="recordings; lfdpipe never modifies them")
    work: Path = key(doc="stage artifacts; ingest writes its dataset to `<work>/demos/`, then alignment, criteria ...")
    processed: Path = key(doc="the learned spec (`fsm.json`)")
    reports: Path = key(doc="reports and figures")
    extends: str | None = key(None, "a base pipeline file (relative to this file's folder) whose tables this file "
                                    "overrides key by key, e.g. to re-root its folders (`lfdpipe batch` does) or to "
                                    "change one stage's options; the folders still resolve against the working "
                                    "directory")

    @property
    def demos(self) -> Path:
        """The ingested dataset folder, ``<work>/demos``."""
        return self.work / "demos"

    @property
    def aligned(self) -> Path:
        """Aligned demonstrations (same contract as ``demos``), ``<work>/aligned``."""
        return self.work / "aligned"

    @property
    def alignment_table(self) -> Path:
        """Warping maps of every demo, ``<work>/alignment.parquet``."""
        return self.work / "alignment.parquet"

    @property
    def frames_table(self) -> Path:
        """Aligned EE variables in every frame, ``<work>/frames.parquet``."""
        return self.work / "frames.parquet"

    @property
    def criteria_table(self) -> Path:
        """Variances and criteria, ``<work>/criteria.parquet``."""
        return self.work / "criteria.parquet"

    @property
    def segments(self) -> Path:
        """States and per-demo segmentation points, ``<work>/segments.json``."""
        return self.work / "segments.json"

    @property
    def dominance_table(self) -> Path:
        """Which arm dominates, per sample and variable, and the arms' roles per joint state (several arms),
        ``<work>/dominance.parquet``."""
        return self.work / "dominance.parquet"

    @property
    def figures(self) -> Path:
        """Figures, ``<reports>/figures``."""
        return self.reports / "figures"

    @property
    def fsm(self) -> Path:
        """The learned skill, ``<processed>/fsm.json``."""
        return self.processed / "fsm.json"


@dataclass(frozen=True)
class EeConfig(Section):
    """``[ingest.ee]``: where the end-effector pose and wrench come from, and which variable groups
    a recording has (keys: the fields' ``doc`` metadata).

    ``torque`` defaults to ``force`` (``None`` here resolves to it); torque without force is refused.
    """

    pose_topic: str | None = key(None, "`geometry_msgs/msg/PoseStamped` (or `TransformStamped`) of the end "
                                       "effector in the base frame; required for MCAP, unused for CSV")
    tcp_topic: str | None = key(None, "`tf2_msgs/msg/TFMessage` (e.g. `/tf_static`) or `TransformStamped` with the "
                                       "static transform from the end effector to the mounted tool's centre point; "
                                       "MCAP only, optional. The fit records its mean in the spec (`tcp`) so the "
                                       "executor can run the skill with a tool of another length")
    tcp_frame: str | None = key(None, "the tool centre point's `child_frame_id` on `tcp_topic` (required for a "
                                       "`TFMessage` topic)")
    wrench_topic: str | None = key(None, "`geometry_msgs/msg/WrenchStamped`; required for MCAP unless "
                                         "`force = false` (then it is not read), unused for CSV")
    wrench_frame: str = key("base", "how the recorded wrench is expressed: `\"base\"` keeps it as recorded; "
                                    "`\"ee\"` (sensor/tool frame) rotates force and torque into the base frame "
                                    "with the EE orientation at each sample", choices=WRENCH_FRAMES)
    force: bool = key(True, "the recordings have a force sensor. `false`: a position-only recording, with no "
                            "wrench topic and no force or torque columns read or written")
    torque: bool | None = key(None, "the recordings have torque. `false` with `force = true`: force-only (a "
                                    "3-axis load cell: the torque of the wrench is not read). `true` with "
                                    "`force = false` is refused", shown="= `force`")

    def __post_init__(self) -> None:
        if self.torque is None:
            object.__setattr__(self, "torque", self.force)
        if self.torque and not self.force:
            raise ConfigError(None, f"{self.table}: torque = true needs force = true (torque-only recordings are"
                                    " not supported; set torque = false for a position-only recording)")

    @classmethod
    def _validate(cls, values: dict[str, Any], sec: _Section) -> None:
        if values["torque"] and not values["force"]:
            sec.fail(f"{sec.key('torque')}: torque = true needs force = true (torque-only recordings are not"
                     " supported; for a position-only recording set force = false and leave torque out)")

    @property
    def table(self) -> str:
        """The dotted name of this table in a pipeline file (``ingest.ee``), for messages."""
        return "ingest.ee"

    @property
    def variable_groups(self) -> tuple[str, ...]:
        """The contract's variable groups these recordings carry, e.g. ``("pose", "force")``."""
        return present_groups(self.force, self.torque)


def _object_name(value: str, where: str) -> str | None:
    if not _NAME_RE.match(value) or value in _RESERVED_OBJECT_NAMES:
        return (f"{where}: object names must be lower-case letters, digits and '_'"
                f" and not one of {sorted(_RESERVED_OBJECT_NAMES)}, got {value!r}")
    return None


def _arm_name(value: str, where: str) -> str | None:
    if not _NAME_RE.match(value) or value in _RESERVED_OBJECT_NAMES:
        return (f"{where}: arm names must be lower-case letters, digits and '_'"
                f" and not one of {sorted(_RESERVED_OBJECT_NAMES)}, got {value!r}")
    return None


@dataclass(frozen=True, kw_only=True)
class ArmConfig(EeConfig):
    """``[ingest.arms.<name>]``: one arm of a multi-arm recording, with the keys of ``[ingest.ee]`` (its
    pose, tool centre point and wrench sources, and its variable groups; the fields' ``doc`` metadata).

    The arm's contract columns are ``<name>_ee_pos_x`` ... (``docs/data-contract.md``, "Several arms").
    """

    name: str = key(doc="the arm's name: the table's name (a prefix of its columns, e.g. `right_ee_pos_x`)",
                    table_key=True, checks=(_arm_name,))

    @property
    def table(self) -> str:
        """The dotted name of this table in a pipeline file (``ingest.arms.<name>``), for messages."""
        return f"ingest.arms.{self.name}"


@dataclass(frozen=True)
class ObjectConfig(Section):
    """``[ingest.objects.<name>]``: one tracked object (keys: the fields' ``doc`` metadata)."""

    name: str = key(doc="the object's name: the table's name", table_key=True, checks=(_object_name,))
    topic: str | None = key(None, "`PoseStamped`, `TransformStamped` or `tf2_msgs/msg/TFMessage`; required for MCAP")
    child_frame: str | None = key(None, "picks transforms by `child_frame_id`: required for a `TFMessage` topic, "
                                        "optional for a `TransformStamped` topic that several objects share")
    symmetry: str = key("none", "`axial`: the object is symmetric about its own z axis (a bowl, a cup, a bottle), so the "
                                "yaw it was placed at carries no information: its frame is the tracked pose with the twist "
                                "about z it had at the start removed, at ingest (per demonstration) and at run time (per "
                                "run); how it turns after is kept (docs/data-contract.md \"Objects symmetric about their "
                                "axis\"). `none`: the tracked pose as it is",
                        choices=OBJECT_SYMMETRIES)


@dataclass(frozen=True)
class CsvConfig(Section):
    """``[ingest.csv]``: how a CSV export maps onto the demonstration data contract (keys: the fields'
    ``doc`` metadata)."""

    time_column: str = key("t", "the column holding the sample time")
    time_scale: float = key(1.0, "multiplier to seconds (0.001 for milliseconds, 1e-9 for nanoseconds)",
                            checks=(POSITIVE,))
    columns: Mapping[str, str] = key(
        doc="contract field (`ee_pos_x` ... `<object>_quat_z`) → CSV column, e.g. `ee_quat_w = \"qw\"`. The force "
            "(torque) columns are read only with `[ingest.ee] force` (`torque`) true, and mapping them otherwise "
            "is an error. A field that is not listed is looked up under its own name, so a CSV that already uses "
            "the contract's names needs no mapping. Quaternion components are mapped one by one, so any "
            "component order in the file works.", factory=dict, shown="identity")
    position_scale: float = key(1.0, "multiplier to metres", checks=(POSITIVE,))
    force_scale: float = key(1.0, "multiplier to newtons", checks=(POSITIVE,))
    torque_scale: float = key(1.0, "multiplier to newton-metres", checks=(POSITIVE,))
    delimiter: str = key(",", "field separator", checks=(rule(lambda v: len(v) == 1, "one character"),))


@dataclass(frozen=True)
class IngestConfig(Section):
    """The ``[ingest]`` section (keys: the fields' ``doc`` metadata; ``docs/pipeline-files.md``)."""

    rate_hz: float = key(100.0, "rate of the uniform clock every stream is resampled to", unit="Hz",
                         checks=(POSITIVE,))
    time_source: str = key("header", "`\"header\"` (message header stamp) or `\"log\"` (MCAP log time)",
                           choices=TIME_SOURCES)
    max_gap_s: float = key(0.5, "longest tracking dropout that is interpolated; a longer one rejects the demo",
                           unit="s", checks=(rule(lambda v: v >= 0, "a number >= 0"),))
    include: tuple[str, ...] = key((), "glob patterns on file names or paths relative to the searched folder; "
                                       "empty means all `*.mcap` and `*.csv`")
    exclude: tuple[str, ...] = key((), "glob patterns on file names or paths relative to the searched folder; "
                                       "matching recordings are left out")
    lowpass_cutoff_ratio: float = key(
        0.4, "anti-aliasing cut-off as a fraction of `rate_hz`, for streams recorded faster than `rate_hz` "
             "(0.4 puts it at 80 % of the output Nyquist frequency); in (0, 0.5)",
        checks=(rule(lambda v: 0 < v < 0.5, "a number in (0, 0.5) (a fraction of rate_hz below the output"
                                            " Nyquist frequency)"),))
    lowpass_order: int = key(4, "Butterworth order of that filter (applied forwards and backwards: zero phase)",
                             checks=(rule(lambda v: 1 <= v <= 10, "an integer from 1 to 10"),))
    ee: EeConfig = key(doc="the end effector: pose and wrench sources, variable groups", factory=EeConfig)
    arms: tuple[ArmConfig, ...] = key(
        (), "one table per arm of a multi-arm (e.g. bimanual) recording, kept in file order")
    objects: tuple[ObjectConfig, ...] = key((), "one table per tracked object, kept in file order")
    csv: CsvConfig = key(doc="CSV exports, one file per demonstration", factory=CsvConfig)

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objects)

    @property
    def axial_objects(self) -> tuple[str, ...]:
        """The objects symmetric about their z axis (``symmetry = "axial"``), in file order."""
        return tuple(o.name for o in self.objects if o.symmetry == "axial")

    @property
    def arm_names(self) -> tuple[str, ...]:
        """The arms of a multi-arm pipeline (``[ingest.arms.<name>]``), in file order; empty for one arm."""
        return tuple(a.name for a in self.arms)

    @property
    def multi_arm(self) -> bool:
        """Whether the recordings have several arms (``[ingest.arms]``) instead of one end effector."""
        return bool(self.arms)

    def arm(self, name: str) -> ArmConfig:
        """The ``[ingest.arms.<name>]`` table; ``KeyError`` for an unknown arm."""
        for a in self.arms:
            if a.name == name:
                return a
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """As :meth:`Section.to_dict`, with ``arms`` left out of a single-arm section and ``ee`` (unused) out of a
        multi-arm one: single-arm artifacts and stage hashes stay as they were before arms existed."""
        out = super().to_dict()
        del out["ee" if self.arms else "arms"]
        return out

    @classmethod
    def _validate(cls, values: dict[str, Any], sec: _Section) -> None:
        object_names = tuple(o.name for o in values["objects"])
        arms = values["arms"]
        if "arms" in sec.table:
            if "ee" in sec.table:
                sec.fail("[ingest.ee] and [ingest.arms] are both given: a recording has one end effector"
                         " ([ingest.ee]) or several arms ([ingest.arms.<name>], at least 2), not both")
            if len(arms) < 2:
                sec.fail(f"[ingest.arms] expected at least 2 arms, got {len(arms)}"
                         f" ({', '.join(repr(a.name) for a in arms) or 'none'}); one arm is [ingest.ee]")
            arm_names = tuple(a.name for a in arms)
            for obj in object_names:
                if obj in arm_names:
                    sec.fail(f"[ingest.objects.{obj}] has the name of arm [ingest.arms.{obj}] (an arm is a frame of"
                             f" the other arms' views; give the object or the arm another name)")
                clash = next((a for a in arm_names if obj == f"{a}_ee" or obj.startswith(f"{a}_ee_")), None)
                if clash is not None:
                    sec.fail(f"[ingest.objects.{obj}]: object names may not begin with '{clash}_ee' (the columns"
                             f" and streams of arm [ingest.arms.{clash}]); give the object another name")
        columns = values["csv"].columns
        valid_fields = (multiarm_contract_fields([a.name for a in arms], object_names)[1:] if arms
                        else contract_fields(object_names)[1:])
        expected = ("<arm>_ee_pos_x..z, <arm>_ee_quat_w..z, <arm>_ee_force_x..z, <arm>_ee_torque_x..z for arms"
                    f" {[a.name for a in arms]}" if arms else
                    "ee_pos_x..z, ee_quat_w..z, ee_force_x..z, ee_torque_x..z")
        for k in columns:
            if k not in valid_fields:
                sec.fail(f"[ingest.csv.columns] unknown contract field '{k}' (expected {expected}"
                         f" or <object>_pos/quat_* for objects {list(object_names)})" + _did_you_mean(k, valid_fields))
        for ee in arms or (values["ee"],):
            prefix = f"{ee.name}_" if arms else ""
            for group in ("force", "torque"):
                mapped = [prefix + k for k in group_fields(group) if prefix + k in columns]
                if mapped and group not in ee.variable_groups:
                    sec.fail(f"[ingest.csv.columns] {mapped[0]} is mapped, but [{ee.table}] {group} = false"
                             f" (remove the mapping, or set {group} = true if the recordings have {group})")


@dataclass(frozen=True)
class AlignConfig(Section):
    """The ``[align]`` section: DTW alignment (see :mod:`lfdpipe.align`; keys: the fields' ``doc`` metadata)."""

    features: tuple[str, ...] = key(
        ("force", "object_position"),
        "signals in the DTW cost. On data without force (torque) the force-based ones are dropped, and it is "
        "an error if none is left", choices=ALIGN_FEATURES, item="feature")
    reference: str = key("medoid", "`\"medoid\"`, `\"dba\"` or a demo id")
    band: float = key(0.0, "Sakoe–Chiba radius as a fraction of the longer decimated series; 0 = unconstrained",
                      checks=(rule(lambda v: 0.0 <= v <= 1.0, "a fraction from 0 (no band) to 1"),))
    dtw_rate_hz: float = key(10.0, "rate the features are decimated to before DTW", unit="Hz", checks=(POSITIVE,))
    dba_iterations: int = key(10, "DBA iterations when `reference = \"dba\"`", checks=(at_least(1),))
    anchors: str = key("contact", "`\"contact\"`: every demo's first contact onset and last release are matched "
                                  "onto the reference's, and DTW runs between them (without force: one DTW, as "
                                  "`\"none\"`); `\"none\"`: one DTW per demo",
                       choices=ALIGN_ANCHORS, expected="'contact' or 'none'", suggest=True)
    contact_fraction: float = key(0.25, "contact threshold, share of a demo's 95th-percentile force above free "
                                        "motion (`lfdpipe.contact`)",
                                  checks=(rule(lambda v: 0.0 < v < 1.0, "a fraction between 0 and 1"),))


def _has_position(value: tuple[str, ...], where: str) -> str | None:
    return None if "position" in value else f"{where}: must include 'position' (the default variable of interest)"


@dataclass(frozen=True)
class CriteriaConfig(Section):
    """The ``[criteria]`` section: variance criteria (see :mod:`lfdpipe.criteria`; keys: the fields' ``doc``
    metadata)."""

    variables: tuple[str, ...] = key(
        ("position", "force"),
        "candidate variables (must include `position`); `velocity` is the finite-difference EE velocity (m/s). "
        "Those the data lacks (force, torque) are dropped. `torque` and `velocity` states are executed like "
        "position axes by the FSM runtime", choices=CRITERIA_VARIABLES, item="variable", checks=(_has_position,))
    window_s: float | None = key(None, "ω of `var_win` (centred); absent or `\"auto\"`: `min(1 s, D/14)` for an "
                                       "aligned timeline of D seconds ([lfdpipe/windows.py](../lfdpipe/windows.py))",
                                 unit="s", auto=True)
    scale_percentile: float = key(99.0, "percentile of a variable's `var_win` values that normalises it",
                                  checks=(rule(lambda v: 0 < v <= 100, "a number in (0, 100]"),))
    significance: float = key(9.0, "κ: a sample is significant where `var_win > κ ×` noise variance",
                              checks=(POSITIVE,))
    max_sliding_share: float = key(
        1.0 / 3.0, "natural constraints: force is eligible on an axis only while that axis carries at most this "
                   "share of the in-contact motion; 1 disables", shown="1/3",
        checks=(rule(lambda v: 0 < v <= 1, "a number in (0, 1]"),))
    tool_frame: bool = key(False, "add the end effector's own frame `tool` as a candidate (for a contact surface "
                                  "that is not tracked; see `lfdpipe.frames`)")
    min_axis_ratio: float = key(
        1.0 / 9.0, "ρ: a force axis is significant only with `var_win ≥ ρ ×` the frame's strongest force axis; "
                   "0 disables", shown="1/9",
        checks=(rule(lambda v: 0 <= v <= 1, "a number in [0, 1] (0 disables)"),))


@dataclass(frozen=True)
class BphmmConfig(Section):
    """``[segment.bphmm]``: the BP-HMM segmenter (:mod:`lfdpipe.segmenters.bphmm`; docs/segmenters.md)."""

    emission: str = key("ar1", "the behaviours' emission model: `\"ar1\"` (a first-order vector autoregression) "
                               "or `\"gaussian\"`", choices=BPHMM_EMISSIONS)
    n_iter: int = key(60, "MCMC iterations per chain", checks=(at_least(1),))
    n_chains: int = key(2, "independent chains; the sample with the best collapsed joint log probability is kept",
                        checks=(at_least(1),))
    gamma: float = key(2.0, "the IBP mass γ: the expected number of behaviours per series", checks=(POSITIVE,))
    kappa: float = key(50.0, "the sticky self-transition weight κ", checks=(at_least(0),))
    covariance_prior: str = key("huang_wand", "the behaviours' covariance prior: `\"huang_wand\"` (hierarchical, "
                                              "eqs. 2.3-2.4) or `\"iw\"` (inverse Wishart)",
                                choices=BPHMM_COVARIANCE_PRIORS)


@dataclass(frozen=True)
class HmmConfig(Section):
    """``[segment.hmm]``: the Gaussian HMM baseline (:mod:`lfdpipe.segmenters.hmm`)."""

    n_states: int | None = key(None, "the number of states; absent: chosen by BIC in 1 … max_states",
                               checks=(at_least(1),))
    max_states: int = key(8, "the most states BIC may choose", checks=(at_least(1),))
    covariance_type: str = key("full", "`\"full\"` or `\"diag\"` covariances", choices=("full", "diag"))
    stickiness: float = key(10.0, "extra Dirichlet pseudo-count on the transition matrix's diagonal",
                            checks=(at_least(0),))


@dataclass(frozen=True)
class ChangepointConfig(Section):
    """``[segment.changepoint]``: the change-point baseline (:mod:`lfdpipe.segmenters.changepoint`)."""

    cost: str = key("normal", "ruptures' segment cost: `\"normal\"` (mean and covariance), `\"l2\"` (mean), "
                              "`\"rbf\"` (kernel)", choices=CHANGEPOINT_COSTS)
    penalty_factor: float = key(1.0, "PELT's penalty is this × (parameters per segment) × log n", checks=(POSITIVE,))
    min_size_s: float = key(1.0, "the shortest segment", unit="s", checks=(POSITIVE,))
    max_states: int = key(8, "the most labels the clustering of the segments may use", checks=(at_least(1),))


@dataclass(frozen=True)
class SegmentConfig(Section):
    """The ``[segment]`` section (see :mod:`lfdpipe.segment`; keys: the fields' ``doc`` metadata)."""

    frame_window_s: float | None = key(None, "ω1, the frame vote window (sliding majority); absent or "
                                             "`\"auto\"`: 2ω", unit="s", auto=True)
    variable_window_s: float | None = key(None, "ω2, the variable vote window (sliding majority); absent or "
                                                "`\"auto\"`: 3ω", unit="s", auto=True)
    min_state_s: float | None = key(None, "a state shorter than this in any demonstration's own seconds is "
                                          "merged into a neighbour; absent or `\"auto\"`: ω", unit="s", auto=True)
    frame_rule: str = key("endpoint", "a state's frame: `\"endpoint\"`, where the demonstrations' end points of the "
                                      "state agree best; `\"vote\"`, the frame voted over the state's last ω1 on the "
                                      "aligned clock (the literal per-window rule)", choices=FRAME_RULES)
    join_handovers: bool = key(True, "neighbouring states with the same variables are one motion unless the end "
                                     "effector rests between them")
    method: str = key("variance", "how the task is cut: `\"variance\"` (the paper's criterion on the aligned demos), "
                                  "`\"bphmm\"`, `\"hmm\"` or `\"changepoint\"` (each demo on its own clock, recurring "
                                  "primitives sharing a label; docs/segmenters.md)", choices=SEGMENT_METHODS)
    features: tuple[str, ...] = key(("position", "force"), "what the segmenters other than `variance` see, each "
                                    "demo resampled to rate_hz (lfdpipe.segmenters.features)",
                                    choices=SEGMENTER_FEATURES, item="feature")
    rate_hz: float = key(10.0, "the rate the segmenters other than `variance` see the demos at", unit="Hz",
                         checks=(POSITIVE,))
    seed: int = key(0, "seed of the segmenters' random choices", checks=(at_least(0),))
    regroup: str = key("none", "`\"invariant\"`: keep a segmenter's cuts and relabel its segments by a descriptor "
                               "invariant to rigid transforms and time scaling (docs/segmenters.md); `\"none\"`: its "
                               "own labels", choices=("none", "invariant"))
    regroup_min_s: float = key(0.5, "with regroup: a segment shorter than this joins the one before it", unit="s",
                               checks=(POSITIVE,))
    regroup_absorb: str = key("before", "with regroup: which neighbour a segment shorter than regroup_min_s joins "
                                        "(the first and last: their only one): `\"before\"`, the one before it; "
                                        "`\"likelihood\"`, the one under whose diagonal Gaussian in the segmenter's "
                                        "features its samples are likelier", choices=("before", "likelihood"))
    regroup_max_groups: int = key(8, "with regroup: the most labels", checks=(at_least(1),))
    regroup_reg_covar: float = key(0.01, "with regroup: the variance floor of the segments' mixture, in units of the "
                                         "descriptors' variance over all segments (a group is never tighter than "
                                         "this; 0.01: a tenth of an SD)", checks=(POSITIVE,))
    regroup_descriptor: str = key("path", "with regroup: what describes a segment: `\"path\"`, the shape of its path "
                                          "and the spread of its orientations (invariant to rigid transforms, time "
                                          "scaling and the tool's mounting); `\"path+tool\"`, also its net "
                                          "displacement in the tool's frame (tells an approach from a retreat; "
                                          "assumes the tool is held the same way throughout); "
                                          "`\"path+tool+contact\"`, also the share of its samples in contact",
                                  choices=("path", "path+tool", "path+tool+contact"))
    regroup_rest_m: float = key(0.0, "with regroup: a segment along which the tool travels less than this (a rest) "
                                     "joins a neighbour (the first: the next; any other: the one before); 0: off",
                                unit="m", checks=(at_least(0),))
    bphmm: BphmmConfig = key(doc="`method = \"bphmm\"`", factory=BphmmConfig)
    hmm: HmmConfig = key(doc="`method = \"hmm\"`", factory=HmmConfig)
    changepoint: ChangepointConfig = key(doc="`method = \"changepoint\"`", factory=ChangepointConfig)


@dataclass(frozen=True)
class DominanceConfig(Section):
    """The ``[dominance]`` section: which arm dominates, per time step and variable, in a task of several arms
    (:mod:`lfdpipe.dominance`, docs/bimanual.md; keys: the fields' ``doc`` metadata)."""

    variables: tuple[str, ...] = key(DOMINANCE_VARIABLES, "the variables dominance is decided for; those an arm "
                                                          "lacks (force without a sensor) are dropped",
                                     choices=DOMINANCE_VARIABLES, item="variable")
    frames: tuple[str, ...] = key((), "the frames whose criteria count (each a frame of every arm, e.g. a shared "
                                      "object); empty: the frames every arm has (base and the shared objects, not the frames named after an arm), the best one counting")
    min_score: float = key(0.0, "floor of an arm's score (criterion units, in [−1, 1]): below it the arm holds no "
                                "constraint in that variable")
    min_margin: float = key(0.1, "least lead over the other arm's score for a dominance (criterion units); nearer "
                                 "is symmetric coordination (none)", checks=(rule(lambda v: v >= 0, "a number >= 0"),))
    vote_window_s: float | None = key(None, "width of the majority vote over the per-sample decisions; absent or "
                                            "`\"auto\"`: 3ω", unit="s", auto=True)
    min_duration_s: float | None = key(None, "shortest dominance run kept; absent or `\"auto\"`: ω", unit="s",
                                       auto=True)
    activity: bool = key(True, "where the criteria decide no position dominance, the one arm that moves relative "
                               "to the task (its position changes beyond noise in a shared object's frame; base "
                               "without objects) while the other holds still dominates: the paper's passive arm, "
                               "whose motion is insignificant (docs/bimanual.md)")
    activity_ratio: float = key(10.0, "`activity`: an arm moves where the other holds still when its position's "
                                      "variance within the window is at least this many times every other arm's "
                                      "(in the same frame) besides beyond noise; a grasp's compliance moves the "
                                      "holding hand by a millimetre, above the tracking noise",
                                checks=(rule(lambda v: v >= 1, "a number >= 1"),))
    min_share: float = key(0.5, "share of a state's samples an arm must dominate to be active there",
                           checks=(rule(lambda v: 0 < v <= 1, "a number in (0, 1]"),))
    passive_frames: str = key("learned", "`fit`: the frames of a passive arm's states. `learned`: as the segmenter "
                                         "chose them; `hold` (a choice beyond the paper, docs/bimanual.md): its "
                                         "coupled states in base (it keeps the object in place in space), never in "
                                         "another arm's frame; `object`: its coupled states in the shared object's "
                                         "frame ([cycle] object, else the first), position on every axis (the arm "
                                         "meets the object there before it holds it; the hold itself is in place)",
                              choices=("learned", "hold", "object"))


@dataclass(frozen=True)
class CycleConfig(Section):
    """The ``[cycle]`` section: a periodic state of an arm that presses steadily while circling about a shared
    object's axis (stirring; :mod:`lfdpipe.fit_arms`, docs/bimanual.md "The stir"). A choice beyond both papers,
    off by default; only pipelines of several arms read it."""

    enabled: bool = key(False, "look for a stir in every arm: a steady, significant radial force (the steady "
                               "criterion in the frame co-rotating with the tool point about the object's axis) "
                               "while every demonstration circles the axis; found, it becomes a state of its own "
                               "run by a limit cycle")
    object: str = key("", "the shared object whose z axis the stir turns about; empty: the first object")
    min_criterion: float = key(0.5, "least steady criterion of the radial force over the stir (in [−1, 1]: 1 − "
                                    "spread / level)", checks=(rule(lambda v: -1 <= v < 1, "a number in [-1, 1)"),))
    min_rounds: float = key(1.0, "least turns about the axis every demonstration must sweep over its stir",
                            checks=(POSITIVE,))
    entry_height_m: float = key(0.06, "the stir state begins at the tool point's last descent: the last sample "
                                      "before the touch at least this far above the touch height (the cycle "
                                      "brings the tool down to its height; the state before it only above it)",
                                unit="m", checks=(at_least(0),))
    fit_gains: bool = key(True, "fit the limit cycle's radial and axial convergence rates from the demonstrations' "
                                "approach onto the circle (least squares of velocity on error, clipped to 0.5–20 "
                                "/s); false: k_radial and k_axial")
    k_radial: float = key(5.0, "radial convergence rate of the limit cycle where it is not fitted (fit_gains false, "
                               "or too few, too small or non-converging approach samples)", unit="1/s",
                          checks=(POSITIVE,))
    k_axial: float = key(5.0, "axial convergence rate of the limit cycle where it is not fitted (as k_radial)",
                         unit="1/s", checks=(POSITIVE,))
    fit_lead: bool = key(True, "size the runtime's phase lead from the demonstrations' tangential drag (its 95th "
                               "percentile over the contact, divided by the tangential stiffness); false: the "
                               "lead is what the cycle travels in 0.1 s")


@dataclass(frozen=True)
class FitConfig(Section):
    """The ``[fit]`` section: the skill models and the FSM spec (see :mod:`lfdpipe.fit`; keys: the fields'
    ``doc`` metadata)."""

    seed: int = key(0, "seed of every EM initialisation", checks=(at_least(0),))
    motion_components: int = key(4, "K of the position SEDS of each leg", checks=(at_least(1),))
    orientation_components: int = key(2, "K of the orientation SEDS of each leg", checks=(at_least(1),))
    coupling_components: int = key(3, "K of the coupling GMM of each leg", checks=(at_least(1),))
    force_components: int = key(3, "K of the force GMMs", checks=(at_least(1),))
    stiffness_components: int = key(3, "K of the λ GMMs", checks=(at_least(1),))
    objective: str = key("likelihood", "SEDS objective", choices=SEDS_OBJECTIVES)
    seds_stall_tol: float = key(1e-6, "a SEDS fit stops once its loss fell by at most this × max(|loss|, 1) over the "
                                "last seds_n_iter_no_change iterations; 0 runs to L-BFGS-B's own criterion",
                                checks=(at_least(0),))
    seds_n_iter_no_change: int = key(10, "the window of that criterion, in L-BFGS-B iterations", checks=(at_least(1),))
    fit_rate_hz: float = key(20.0, "rate the demonstrations are subsampled to for the SEDS fits", unit="Hz",
                             checks=(POSITIVE,))
    orientation_alpha: float = key(3.0, "α of every leg's CDS: the speed of the orientation DS "
                                        "(`lfdpipe.models.cds`); α = 1 lags the coupling by 11–19° on the CDS "
                                        "tests, α = 3 by 4–8°", checks=(POSITIVE,))
    base_stiffness: tuple[float, float, float] = key(
        (1500.0, 1500.0, 1500.0), "K per axis of the state's frame at stiffness factor 1 (the gains of the "
                                  "simulated controller)", unit="N/m",
        checks=(rule(lambda v: len(v) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool) and x >= 0
                                                   for x in v), "3 non-negative numbers (N/m)"),))
    rotational_stiffness: float = key(60.0, "orientation stiffness (the simulated controller's)", unit="N·m/rad",
                                      checks=(POSITIVE,))
    stiffness_offset: float = key(0.5, "stiffness factor = clip(offset + gain · λ, min, max): the offset")
    stiffness_gain: float = key(0.25, "the gain of that map")
    stiffness_min: float = key(0.1, "the lowest factor (0 <= min < max)")
    stiffness_max: float = key(1.0, "the highest factor")
    passes: int = key(0, "passes of a repeated-pass state; 0 = the demonstrations' median", checks=(at_least(0),))
    tolerance_m: float = key(0.01, "attractor reached within this (at least: the demos' own spread of leg ends "
                                   "where that is larger), per position axis", unit="m",
                             checks=(POSITIVE,))
    tolerance_rad: float = key(0.1, "and within this orientation error (at least; likewise)", unit="rad",
                               checks=(POSITIVE,))
    settle_fraction: float = key(0.02, "a leg also ends when its DS speed falls below this share of the legs' "
                                       "median peak speed")
    timeout_factor: float = key(2.0, "timeout = this × the state's longest demonstrated duration",
                                checks=(POSITIVE,))
    cycles: str = key("labels", "where a repeated-pass state comes from besides contact counting: `\"labels\"`, "
                                "a stretch of segments whose shared labels repeat (a segmenter other than "
                                "`variance`) becomes one state cycling the recurring label types (docs/segmenters.md, "
                                "\"Cycles from recurring labels\"); `\"contacts\"`: contact counting only",
                      choices=("labels", "contacts"))
    cycle_min_repeats: int = key(3, "with cycles = \"labels\": the fewest repetitions of a label pattern that make a "
                                    "cycle, in every demonstration", checks=(at_least(2),))

    @classmethod
    def _validate(cls, values: dict[str, Any], sec: _Section) -> None:
        lo, hi = values["stiffness_min"], values["stiffness_max"]
        if not 0 <= lo < hi:
            sec.fail(f"fit.stiffness_min/stiffness_max: expected 0 <= min < max, got {lo!r}, {hi!r}")


TABLE2_MODES = ("pos", "imp", "amp")
#: The paper's Table II: trials 1-5 replay D_i with pos, then imp four times; trial 6 runs amp four times.
TABLE2_PAPER_TRIALS = (("pos", "imp", "imp", "imp", "imp"),) * 5 + (("amp", "amp", "amp", "amp"),)


def _table2_trials(value: Any, where: str) -> str | None:
    if not isinstance(value, (list, tuple)) or not value:
        return f"{where}: expected a list of trials, each a list of modes, got {value!r}"
    for i, trial in enumerate(value):
        if not (isinstance(trial, (list, tuple)) and trial and all(isinstance(m, str) for m in trial)):
            return f"{where}[{i}]: expected a non-empty list of modes ('pos', 'imp', 'amp'), got {trial!r}"
        for m in trial:
            if m not in TABLE2_MODES:
                return (f"{where}[{i}]: unknown mode {m!r} (expected 'pos', 'imp' or 'amp'; every trial begins"
                        f" with its gcp demonstration by itself)" + _did_you_mean(m, TABLE2_MODES))
    return None


@dataclass(frozen=True)
class Table2Config(Section):
    """``[evaluate.table2]``: the protocol of ``lfdpipe evaluate table2`` (the paper's Table II; see
    :mod:`lfdpipe.evaluate.table2` and docs/evaluation.md; keys: the fields' ``doc`` metadata)."""

    trials: tuple[tuple[str, ...], ...] = key(
        TABLE2_PAPER_TRIALS, "one list per trial: the modes of its rounds R1, R2, … after the trial's teacher "
        "demonstration D_i (gcp, a fresh vegetable); every round replays D_i (`pos`, `imp`) or runs the spec "
        "(`amp`) on the same, shrinking vegetable: `\"pos\"`, `\"imp\"` or `\"amp\"` each", checks=(_table2_trials,),
        shown='the paper\'s: 5 × `["pos", "imp", "imp", "imp", "imp"]`, then `["amp", "amp", "amp", "amp"]`')
    repeats: int = key(3, "the whole protocol this many times, with independent seeds (`--repeats`)",
                       checks=(at_least(1),))
    seed: int = key(12, "seed of the protocol (`--seed`): repeat k, trial i draws from child (k, i) of "
                        "`numpy.random.SeedSequence(seed)`", checks=(at_least(0),))
    demo_passes: int = key(5, "passes of every teacher demonstration D_i (the paper's 5)", checks=(at_least(1),))
    amp_passes: int = key(5, "passes the spec's repeated-pass state runs in an `amp` round (the paper added the "
                             "count as an exit condition for the evaluation); 0 = the spec's own",
                          checks=(at_least(0),))
    compensate: bool = key(True, "`pos`/`imp`: move the recorded path down by how much shorter the replayed "
                                 "vegetable is than D_i's at the same moment (the paper's replays)")
    min_length_m: float = key(0.07, "a round runs only on a vegetable at least this long (the holder grips 4 cm; "
                                    "the paper's trials ended at 6.5-9.7 cm); the trial's later rounds are not "
                                    "run, as the paper's trials 2 and 3 end after R3", unit="m", checks=(POSITIVE,))
    vegetable: str | None = key(None, "the type of every trial's vegetable (the paper used one); absent: drawn per "
                                      "trial, as the teacher's demonstrations draw it: `\"carrot\"`, "
                                      "`\"zucchini\"` or `\"cucumber\"`",
                                checks=(rule(lambda v: v in ("carrot", "zucchini", "cucumber"),
                                             "'carrot', 'zucchini' or 'cucumber'"),))


#: The variants ``lfdpipe evaluate generalization`` runs (lfdpipe.evaluate.generalization): the learned spec and
#: its three ablations.
GENERALIZATION_VARIANTS: tuple[str, ...] = ("amp", "base_frame", "fixed_stiffness", "position_only")


@dataclass(frozen=True)
class GeneralizationConfig(Section):
    """The ``[evaluate.generalization]`` section: ``lfdpipe evaluate generalization`` (docs/generalization.md)."""

    n: int = key(50, "unseen layouts drawn (each run with every variant)", checks=(at_least(1),))
    seed: int = key(12, "seed of the layout draws (layout i from the i-th child of `SeedSequence(seed)`)",
                    checks=(at_least(0),))
    variants: tuple[str, ...] = key(GENERALIZATION_VARIANTS, "what runs on every layout: `amp` (the learned "
                                    "spec), `base_frame` (re-fit with every state in the base frame), "
                                    "`fixed_stiffness` (stiffness factor 1: no λ modulation), `position_only` "
                                    "(no force control: position on every axis)",
                                    choices=GENERALIZATION_VARIANTS, item="variant")


@dataclass(frozen=True)
class BimanualConfig(Section):
    """The ``[evaluate.bimanual]`` section: ``lfdpipe evaluate bimanual`` (docs/bimanual.md, "Replaying both arms")."""

    n: int = key(20, "unseen stirring setups drawn (each run in the modes `coupled`, `stiff_hold`, "
                     "`fixed_impedance`)", checks=(at_least(1),))
    seed: int = key(1015, "seed of the setup draws (setup i from the i-th child of `SeedSequence(seed)`, the "
                          "stirring world's `draw_stirring_setup`); it must differ from `[source] seed`, the "
                          "demonstrations'", checks=(at_least(0),))


# --- joint transport (issue 17; docs/joint-transport.md) -------------------------------------------------


def _range_rule(lo_ok: Callable[[float], bool], what: str) -> Check:
    return rule(lambda v: len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
                and v[0] <= v[1] and all(lo_ok(x) for x in v), f"a range [low, high] of {what}")


@dataclass(frozen=True)
class TransportEvalConfig(Section):
    """The ``[evaluate.transport]`` section: ``lfdpipe evaluate transport`` (docs/joint-transport.md)."""

    n: int = key(50, "random runs (scenarios), each run in every mode", checks=(at_least(1),))
    seed: int = key(1017, "seed of the scenarios (scenario i from child i of `SeedSequence(seed)`); it must differ "
                          "from the demonstrations' seed", checks=(at_least(0),))
    duration_s: float = key(10.0, "length of a run (it ends earlier when the ball falls)", unit="s",
                            checks=(rule(lambda v: v >= 5, "at least 5 s"),))
    spec: str | None = key(None, "the spec to run (`lfdpipe.transport/1`), relative to the working folder; absent: "
                                 "`<processed>/transport.json`, the learned one")
    pushes: int = key(2, "most pushes on the ball per run (0 … pushes, uniform)", checks=(at_least(0),))
    push_speed_m_s: tuple[float, float] = key((0.1, 0.3), "range of a push's velocity change of the ball", unit="m/s",
                                              checks=(_range_rule(lambda x: x > 0, "positive speeds"),))
    ball_x_m: tuple[float, float] = key((-0.1, 0.35), "range of the ball's start x, table frame (x towards the "
                                                      "partner; the camera does not see x < -0.45)", unit="m",
                                        checks=(_range_rule(lambda x: abs(x) < 0.5, "x on the table"),))
    ball_y_m: tuple[float, float] = key((-0.15, 0.15), "range of the ball's start y, table frame", unit="m",
                                        checks=(_range_rule(lambda x: abs(x) < 0.25, "y on the table"),))
    gait_scale: tuple[float, float] = key((0.5, 1.5), "range of the factor on the walking disturbance's amplitudes",
                                          checks=(_range_rule(lambda x: x >= 0, "non-negative factors"),))
    partner_goal_offset_m: float = key(0.12, "equal collaboration: distance of the partner's own ball goal from the "
                                             "robot's (direction drawn per run)", unit="m",
                                       checks=(rule(lambda v: v >= 0, "a non-negative number"),))
    compliance: float = key(0.3, "`equal_compliant`: factor on the robot's z and φ_x stiffness and damping",
                            checks=(rule(lambda v: 0 < v <= 1, "a number in (0, 1]"),))


@dataclass(frozen=True)
class EvaluateConfig(Section):
    """The ``[evaluate]`` section: ground truth for ``lfdpipe evaluate segmentation`` (keys: the fields'
    ``doc`` metadata)."""

    tolerance_s: float = key(1.0, "a detected boundary within this of a true one is a hit", unit="s",
                             checks=(POSITIVE,))
    phase_topic: str = key("/lfd/phase", "MCAP topic of the true phase label per sample (`std_msgs/msg/String`)")
    labels: str | None = key(None, "for CSV recordings: the labels file (columns `time_s,phase`) beside each "
                                   "recording, as a pattern with `{stem}`, e.g. `\"{stem}_labels.csv\"`",
                             checks=(rule(lambda v: "{stem}" in v,
                                          "a pattern containing {stem} (e.g. '{stem}_labels.csv')"),))
    table2: Table2Config = key(doc="`lfdpipe evaluate table2`: the paper's Table II protocol", factory=Table2Config)
    generalization: GeneralizationConfig = key(doc="`lfdpipe evaluate generalization`: unseen layouts and the "
                                                   "ablations", factory=GeneralizationConfig)
    bimanual: BimanualConfig = key(doc="`lfdpipe evaluate bimanual`: a spec of several arms on both arms of the "
                                       "stirring world, against two baselines", factory=BimanualConfig)
    transport: TransportEvalConfig = key(doc="`lfdpipe evaluate transport`: the joint-transport skill over random "
                                             "runs against two baselines", factory=TransportEvalConfig)


def parse_setups(text: str) -> list[int]:
    """Setup indices from ``"3"``, ``"0-4"`` or ``"0-2,7"`` (inclusive ranges); ``ValueError`` otherwise."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        lo, _, hi = part.partition("-")
        if not lo.isdigit() or (hi and not hi.isdigit()):
            raise ValueError(f"expected setup indices like 3, 0-4 or 0-2,7, got {text!r}")
        out.extend(range(int(lo), int(hi or lo) + 1))
    if not out:
        raise ValueError(f"expected setup indices like 3, 0-4 or 0-2,7, got {text!r}")
    return out


def _setup_indices(value: str, where: str) -> str | None:
    try:
        parse_setups(value)
    except (ValueError, AttributeError):
        return f"{where}: expected setup indices like \"3\", \"0-4\" or \"0-2,7\", got {value!r}"
    return None


#: Where ``lfdpipe run`` gets demonstrations when the raw folder holds none: the MuJoCo world's teacher
#: (``lfdpipe simulate demos``) or the kinematic generator (``lfdpipe synthetic demos``).
GENERATORS = ("simulate", "synthetic", "primitives", "dyads")
SYNTHETIC_TASKS = ("grating", "grating_fixed", "polish_rack", "scoop", "peeling")
#: The MuJoCo worlds ``[source] generator = "simulate"`` records in (``[source] world``).
SIMULATED_WORLDS = ("grating", "stirring", "hand")
#: How a rotated instance of the primitives benchmark carries the tool (``[source] orientation``, lfdpipe.primitives).
PRIMITIVE_ORIENTATIONS = ("continuous", "rigid")


@dataclass(frozen=True)
class SourceConfig(Section):
    """The ``[source]`` section: a simulated source of demonstrations. With ``generator`` set, the pipeline
    has a first stage that writes ``n`` demonstrations into the empty raw folder (``lfdpipe run``); absent,
    the raw folder holds the lab's recordings (keys: the fields' ``doc`` metadata)."""

    generator: str | None = key(None, "`\"simulate\"` (the MuJoCo grating world and its teacher, `lfdpipe simulate "
                                      "demos`), `\"synthetic\"` (the kinematic generator, `lfdpipe synthetic "
                                      "demos`) or `\"primitives\"` (the toy benchmark of primitive motion "
                                      "categories, `lfdpipe synthetic primitives`, [primitives.md](primitives.md)) or "
                                      "`\"dyads\"` (two simulated people carrying the table of the joint-transport "
                                      "world, `lfdpipe simulate dyads`, [joint-transport.md](joint-transport.md)); "
                                      "absent: recordings only",
                                checks=(rule(lambda v: v in GENERATORS,
                                             "'simulate', 'synthetic', 'primitives' or 'dyads'"),))
    world: str = key("grating", "the simulated world of `generator = \"simulate\"`: `\"grating\"` (one arm, "
                                "[grating-world.md](grating-world.md)) or `\"stirring\"` (two arms stirring in a held "
                                "bowl, [stirring-world.md](stirring-world.md); the pipeline's `[ingest.arms]` read its "
                                "topics) or `\"hand\"` (a three-finger hand holding an object, "
                                "[object-impedance.md](object-impedance.md); its `[hand]` section)",
                 choices=SIMULATED_WORLDS)
    active_arm: str = key("protocol", "who stirs (`world = \"stirring\"`): `\"protocol\"` the paper's (the right arm "
                                      "in the first half of the demonstrations, the left in the second), or "
                                      "`\"right\"` / `\"left\"` in every demonstration (one role's data set, what "
                                      "the learning stages need)", choices=("protocol", "right", "left"))
    n: int = key(18, "demonstrations written (`--n`)", checks=(at_least(1),))
    seed: int = key(0, "seed of the demonstrations (`--seed`); the same seed writes the same bytes",
                    checks=(at_least(0),))
    task: str = key("grating", "the kinematic generator's built-in task (`synthetic` only, `--task`)",
                    choices=SYNTHETIC_TASKS)
    exp: int = key(3, "the experiment of the primitives benchmark (`primitives` only, `--exp`): 1 invariant "
                      "instances, 2 translated (a continuous trajectory), 3 translated and rotated",
                   checks=(rule(lambda v: v in (1, 2, 3), "1, 2 or 3"),))
    primitives: int = key(6, "instances of primitive motion categories per series (`primitives` only, "
                             "`--primitives`)", checks=(at_least(1),))
    scale: bool = key(False, "scale every instance's duration and size by factors drawn from [0.6, 1.5] "
                             "(`primitives` only, Exp 2 and 3, `--scale`)")
    orientation: str = key("continuous", "how a rotated instance carries the tool (`primitives` only, "
                                         "`--orientation`): `\"continuous\"` turns the path and the rotational "
                                         "motion, the tool starting where the previous instance left it; "
                                         "`\"rigid\"` turns the whole instance, tool included (the orientation "
                                         "jumps at Exp 3's boundaries)", choices=PRIMITIVE_ORIENTATIONS)

    @classmethod
    def _validate(cls, values: dict[str, Any], sec: _Section) -> None:
        if values["scale"] and values["exp"] == 1:
            sec.fail("source.scale: Exp 1 has invariant instances (no scaling); scale applies to exp = 2 or 3")


# ---------------------------------------------------------------------------
# Joint transport: the learning half (dyad demonstrations, primitives, the transport FSM; docs/joint-transport.md)


def _n_numbers(n: int, unit: str, low: float | None = None, strict: bool = False) -> Check:
    def ok(v: Any) -> bool:
        return (isinstance(v, (list, tuple)) and len(v) == n
                and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
                and (low is None or all((x > low) if strict else (x >= low) for x in v)))
    bound = "" if low is None else f" {'>' if strict else '>='} {low:g}"
    return rule(ok, f"{n} numbers{bound} ({unit})")


@dataclass(frozen=True)
class DyadsConfig(Section):
    """The ``[dyads]`` section: the runs of ``lfdpipe simulate dyads`` (``[source] generator = "dyads"``; their
    number and seed are ``[source] n`` and ``seed``; :mod:`lfdpipe.sim.transport.dyad`)."""

    duration_s: float = key(40.0, "length of one dyad run (the leader's plan fills it)", unit="s",
                            checks=(rule(lambda v: v >= 10, "a number >= 10"),))


@dataclass(frozen=True)
class TransportPrimitivesConfig(Section):
    """The ``[transport_primitives]`` section: ``lfdpipe segment-primitives`` (:mod:`lfdpipe.transport.primitives`) and
    ``lfdpipe evaluate primitives``."""

    table: str = key("table", "the `[ingest.objects]` name of the carried table")
    follower: str = key("rear", "the `[ingest.arms]` name of the follower, the carrier the robot replaces "
                                "(its wrench gives the cues)")
    window_s: float = key(0.25, "Savitzky–Golay window of the table's velocity", unit="s", checks=(POSITIVE,))
    seg_rate_hz: float = key(10.0, "rate of the change-point search", unit="Hz", checks=(POSITIVE,))
    penalty_factor: float = key(1.0, "multiplier of the BIC-like penalty 2d·log n (noise-variance units)",
                                checks=(POSITIVE,))
    min_duration_s: float = key(0.4, "shortest primitive", unit="s", checks=(POSITIVE,))
    noise_floor: float = key(2e-3, "lowest noise SD of a velocity axis (m/s, m/s, rad/s)", checks=(POSITIVE,))
    v_stop: tuple[float, float, float] = key((0.08, 0.1, 0.08), "speed below which an axis is stopped "
                                             "(forward m/s, lateral m/s, turning rad/s)",
                                             checks=(_n_numbers(3, "m/s, m/s, rad/s", 0.0, strict=True),))
    dv_tol: tuple[float, float, float] = key((0.1, 0.12, 0.1), "velocity change over a primitive below which the "
                                             "axis is constant (forward m/s, lateral m/s, turning rad/s)",
                                             checks=(_n_numbers(3, "m/s, m/s, rad/s", 0.0, strict=True),))
    tare_s: float = key(0.3, "the follower's wrench is tared by its mean over the first `tare_s` of a run",
                        unit="s", checks=(POSITIVE,))
    tolerance_s: float = key(0.5, "`evaluate primitives`: a detected boundary within this of a true one is a hit",
                             unit="s", checks=(POSITIVE,))


#: The wrench components a learned transport cue may threshold (``[transport_fit] components``).
TRANSPORT_CUE_COMPONENTS = ("fx", "fy", "fz", "tx", "ty", "tz")


@dataclass(frozen=True)
class TransportFitConfig(Section):
    """The ``[transport_fit]`` section: ``lfdpipe learn transport`` (:mod:`lfdpipe.transport.learn`): the haptic
    cues learned from the follower's wrench, and the robot's admittance and vision gains copied into the spec
    (design values, not learned)."""

    pre_s: float = key(0.6, "a cue's window starts this long before the primitive boundary", unit="s",
                       checks=(rule(lambda v: v >= 0, "a number >= 0"),))
    post_s: float = key(2.0, "and ends this long after it", unit="s", checks=(POSITIVE,))
    hold_s: float = key(0.15, "the cues' hold (a design value: the follower's threshold and latency are not "
                              "separable in the recordings, docs/joint-transport.md)", unit="s",
                        checks=(rule(lambda v: v >= 0, "a number >= 0"),))
    quantile: float = key(0.5, "the threshold of a transition: this quantile of its occurrences' force `hold_s` "
                               "before the follower's response", checks=(rule(lambda v: 0 <= v <= 1, "a number in [0, 1]"),))
    min_count: int = key(3, "fewest occurrences (over all runs) of a primitive type or a transition kept in the FSM",
                         checks=(at_least(1),))
    components: tuple[str, ...] = key(("fx", "fy", "tz"), "the wrench components a cue may threshold",
                                      choices=TRANSPORT_CUE_COMPONENTS, item="component")
    admittance_mass: tuple[float, ...] = key((8.0, 8.0, 8.0, 0.8, 0.8, 0.8), "the spec's M of eq. 1 (x, y, z, φ_x, "
                                             "φ_y, φ_z)", unit="kg, kg·m²", checks=(_n_numbers(6, "kg, kg·m²", 0.0,
                                                                                            strict=True),))
    admittance_damping: tuple[float, ...] = key((80.0, 80.0, 200.0, 8.0, 8.0, 8.0), "the spec's B",
                                                unit="N·s/m, N·m·s/rad",
                                                checks=(_n_numbers(6, "N·s/m, N·m·s/rad", 0.0, strict=True),))
    admittance_stiffness: tuple[float, ...] = key((0.0, 0.0, 1500.0, 30.0, 0.0, 0.0), "the spec's K (0: the DOF "
                                                  "follows the force)", unit="N/m, N·m/rad",
                                                  checks=(_n_numbers(6, "N/m, N·m/rad", 0.0),))
    kp_x: float = key(0.4, "vision PD K_p,x (eq. 11; eq. 10: > 0)", unit="m/m")
    kd_x: float = key(0.3, "vision PD K_d,x (eq. 10: > 0)", unit="s")
    kp_y: float = key(-0.3, "vision PD K_p,y (eq. 10: < 0)", unit="rad/m")
    kd_y: float = key(-0.25, "vision PD K_d,y (eq. 10: < 0)", unit="rad·s/m")
    goal_m: tuple[float, float] = key((0.15, 0.0), "the ball's goal in the table frame (the paper's 15 cm towards "
                                      "the partner)", unit="m", checks=(_n_numbers(2, "m"),))

    @classmethod
    def _validate(cls, values: dict[str, Any], sec: _Section) -> None:
        from lfdpipe.transport.spec import eq10_violations

        bad = eq10_violations(values["kp_x"], values["kd_x"], values["kp_y"], values["kd_y"])
        if bad:
            sec.fail(f"[{sec.name}] vision gains violate eq. 10 (the thin-beam closed loop would be unstable): "
                     + "; ".join(bad))


@dataclass(frozen=True)
class ReplayConfig(Section):
    """The ``[replay]`` section: the drawn setups ``lfdpipe replay`` runs the learned spec on when the command
    names none (keys: the fields' ``doc`` metadata)."""

    setups: str | None = key(None, "setup indices of `seed`, e.g. `\"3\"`, `\"0-4\"` or `\"0-2,7\"` (`--setup`); "
                                   "set, the pipeline has a `replay` stage (the MuJoCo grating world's tasks only); "
                                   "absent, `lfdpipe replay` without `--setup` runs setup 0",
                             checks=(_setup_indices,))
    seed: int = key(7, "seed of the drawn setups (`--seed`); the default demonstrations use 0, so 7 is unseen",
                    checks=(at_least(0),))


# --- the hand family (docs/object-impedance.md): [hand] the data layer, [grasp] part (a) ------------------

#: The hand world's objects (lfdpipe.sim.hand.objects.OBJECTS, without importing MuJoCo here).
HAND_OBJECTS = ("glass", "cup", "screwdriver_side", "screwdriver_top", "bulb")
#: The hand family's tasks (``[hand] task``): robust grasping (issue 16 a) and the bulb (issue 16 b).
HAND_TASKS = ("grasp", "bulb")


_NON_NEGATIVE = rule(lambda v: v >= 0, "a non-negative number")


def _distinct(value: Any, where: str) -> str | None:
    return None if len(set(value)) == len(value) else f"{where}: expected distinct names, got {list(value)!r}"


def _topic(value: Any, where: str) -> str | None:
    ok = isinstance(value, str) and value.startswith("/") and len(value) > 1
    return None if ok else f"{where}: expected a topic name starting with '/', got {value!r}"


@dataclass(frozen=True)
class HandConfig(Section):
    """The ``[hand]`` section: the hand family's demonstrations and their ingest (``world = "hand"``;
    docs/object-impedance.md, the recording contract in docs/data-contract.md)."""

    task: str = key("grasp", "what the demonstrations show: `\"grasp\"` (robust grasping under perturbation, the "
                             "`[grasp]` section) or `\"bulb\"` (screwing a bulb in)", choices=HAND_TASKS)
    objects: tuple[str, ...] = key(("glass", "cup", "screwdriver_side", "screwdriver_top"),
                                   "the objects (grasps) demonstrated, each a recording name prefix", choices=HAND_OBJECTS,
                                   item="object", checks=(_distinct,))
    n: int = key(10, "demonstrations per object (`--n`)", checks=(at_least(1),))
    seed: int = key(0, "seed of the demonstrations (`--seed`): object i, demonstration k draws from child (i, k) of "
                       "`numpy.random.SeedSequence(seed)`; the same seed writes the same bytes", checks=(at_least(0),))
    rate_hz: float = key(240.0, "the uniform clock of the ingested demos (the paper's OptiTrack rate)", unit="Hz",
                         checks=(POSITIVE,))
    max_gap_s: float = key(0.5, "longest object-tracking dropout that ingest interpolates; a longer one rejects the "
                                "recording", unit="s", checks=(POSITIVE,))
    object_topic: str = key("/optitrack/object", "the object pose (`geometry_msgs/msg/PoseStamped`)", checks=(_topic,))
    joint_topic: str = key("/hand/joint_states", "the hand's joints (`sensor_msgs/msg/JointState`)", checks=(_topic,))
    tip_prefix: str = key("/hand", "fingertip topics are `<tip_prefix>/<finger>/contact_force` (`WrenchStamped`), "
                                   "`…/contact_point` and `…/contact_normal` (`Vector3Stamped`)", checks=(_topic,))
    fingers: tuple[str, ...] = key(("thumb", "index", "middle"), "the fingertips read (the grasp's three)",
                                   choices=("thumb", "index", "middle", "ring"), item="finger", checks=(_distinct,))

    @classmethod
    def _validate(cls, values: dict[str, Any], sec: _Section) -> None:
        objects, task = values["objects"], values["task"]
        if task == "bulb" and tuple(objects) != ("bulb",):
            sec.fail(f"hand.objects: task 'bulb' has the one object ['bulb'], got {list(objects)!r}")
        if task == "grasp" and "bulb" in objects:
            sec.fail("hand.objects: the bulb sits in its socket; task 'grasp' takes the glass, cup and screwdriver "
                     f"grasps, got {list(objects)!r}")


@dataclass(frozen=True)
class GraspDemoConfig(Section):
    """The ``[grasp.demo]`` section: the robust-grasping demonstrator (``simulate hand`` with task ``grasp``;
    docs/object-impedance.md)."""

    demo_s: float = key(5.0, "length of one perturbation demonstration after the grasp is set and held at rest",
                        unit="s",
                        checks=(POSITIVE,))
    perturb_force_n: float = key(0.3, "σ of the random perturbation force per axis", unit="N", checks=(POSITIVE,))
    perturb_torque_nm: float = key(0.01, "σ of the random perturbation torque per axis", unit="N·m",
                                   checks=(_NON_NEGATIVE,))
    perturb_hold_s: float = key(0.02, "each random wrench is held this long, then a new one is drawn (a broadband "
                                      "perturbation: much shorter than the grasp's natural period)", unit="s",
                                checks=(POSITIVE,))
    sweeps: int = key(2, "workspace sweeps per object (zero object stiffness, the demonstrator's hand drags the object "
                                "around; eq. 10)",
                      checks=(at_least(1),))
    sweep_s: float = key(8.0, "length of one workspace sweep", unit="s", checks=(POSITIVE,))
    sweep_m: float = key(0.012, "amplitude of the sweeping hand's path along each reference axis", unit="m",
                         checks=(POSITIVE,))
    sweep_deg: float = key(12.0, "amplitude of its rotation about each reference axis", unit="deg", checks=(POSITIVE,))


@dataclass(frozen=True)
class GraspConfig(Section):
    """The ``[grasp]`` section: robust grasping (issue 16 a): eq. 9–10 and ``evaluate grasp``; the demonstrator in
    ``[grasp.demo]`` (docs/object-impedance.md)."""

    demo: GraspDemoConfig = key(doc="the demonstrator (`simulate hand`)", factory=GraspDemoConfig)
    base_stiffness: float = key(300.0, "α of eq. 9: the learned translational stiffness has this mean eigenvalue "
                                       "(the rotational one k d², d the grasp radius)", unit="N/m", checks=(POSITIVE,))
    gmm_max_components: int = key(6, "the workspace GMM's component count is chosen by BIC in 1 … this",
                                  checks=(at_least(1),))
    coverage: float = key(0.9545, "share of the sweep samples inside the workspace: L_thresh is the (1 − coverage) "
                                  "quantile of their log-likelihoods (the paper's 2 σ, 95.45 %)",
                          checks=(rule(lambda v: 0 < v < 1, "a share in (0, 1)"),))
    boundary_gain: float = key(1.0, "workspace-boundary stiffening: outside the workspace the stiffness is scaled up "
                                    "by 1 + gain · min(1, (L_thresh − log p) / boundary_width)", checks=(_NON_NEGATIVE,))
    boundary_width: float = key(4.0, "the log-likelihood drop below L_thresh over which the stiffening ramps to its "
                                     "full value", checks=(POSITIVE,))
    eval_n: int = key(50, "random perturbations per object and condition in `evaluate grasp` (`--n`)",
                      checks=(at_least(1),))
    eval_seed: int = key(16, "seed of the evaluation's perturbations (`--seed`)", checks=(at_least(0),))
    eval_force_n: float = key(3.0, "magnitude of an evaluation perturbation (a constant force in a random "
                                   "direction at a random point of the grasp)", unit="N", checks=(POSITIVE,))
    eval_s: float = key(0.3, "how long an evaluation perturbation is held", unit="s", checks=(POSITIVE,))
    drop_m: float = key(0.02, "an object farther than this from its reference (or a pad off it) counts as dropped",
                        unit="m", checks=(POSITIVE,))


# --- the bulb (issue 16 b; docs/object-impedance.md#the-bulb) ------------------------------------------------

#: The constant-stiffness baselines of ``evaluate bulb`` (``[bulb] baselines``): the learned schedule's value
#: before the break, its mean over φ in [0, 1], its maximum.
BULB_BASELINES = ("start", "mean", "max")

_SHARE = rule(lambda v: 0 < v < 1, "a number in (0, 1)")


@dataclass(frozen=True)
class BulbDemoConfig(Section):
    """The ``[bulb.demo]`` section: the bulb demonstrator's ground truth (``simulate hand`` with task ``bulb``;
    docs/object-impedance.md)."""

    true_k_start: float = key(0.0573, "the demonstrator's ground-truth stiffness about the socket axis before the "
                                      "break (each demonstration draws ±10 %; the paper's 1 N·mm/deg)", unit="N·m/rad",
                              checks=(POSITIVE,))
    true_k_end: float = key(0.2292, "its value at φ = 1 (±10 %; the paper's upper bound, 4 N·mm/deg)", unit="N·m/rad",
                            checks=(POSITIVE,))
    true_break: float = key(0.8, "the break point in task progress φ (±0.03 per demonstration; the paper's 0.8)",
                            checks=(_SHARE,))


@dataclass(frozen=True)
class BulbConfig(Section):
    """The ``[bulb]`` section: screwing a bulb in (issue 16 b): eq. 11–14's windowed learning and ``evaluate
    bulb`` (Algorithm 1); the demonstrator in ``[bulb.demo]`` (docs/object-impedance.md)."""

    demo: BulbDemoConfig = key(doc="the demonstrator (`simulate hand`)", factory=BulbDemoConfig)
    window_s: float = key(0.15, "window N_t of eq. 12–13", unit="s", checks=(POSITIVE,))
    stride_s: float = key(0.025, "step between windows", unit="s", checks=(POSITIVE,))
    k_lim: float = key(5.73, "eq. 14's bound on every element of K (the paper's 100 N·mm/deg)", unit="N·m/rad",
                       checks=(POSITIVE,))
    dx_lim_deg: float = key(60.0, "eq. 14's bound on |x_r − x| (the paper's 60 deg)", unit="deg", checks=(POSITIVE,))
    damping: bool = key(False, "fit eq. 12's damping too (with ẋ_r = 0 in a window); false: eq. 13, the paper's "
                               "\"damping usually ignored\"")
    dxdot_lim: float | None = key(None, "eq. 14's bound on |ẋ_r − ẋ| (with `damping`): faster windows are left out",
                                  unit="rad/s", checks=(POSITIVE,))
    min_r2: float = key(0.9, "a window is kept when eq. 13 fits it with this R² (a window over a move of the "
                              "reference does not fit a constant x_r)", checks=(_SHARE,))
    min_excursion_deg: float = key(0.3, "a window whose virtual frame turns less is left out (K not identifiable)",
                                   unit="deg", checks=(POSITIVE,))
    eval_n: int = key(20, "trials per strategy in `evaluate bulb` (`--n`)", checks=(at_least(1),))
    eval_seed: int = key(16, "seed of the trials' placements and starts (`--seed`); trial k draws from "
                             "`default_rng([seed, k])`", checks=(at_least(0),))
    eval_phi: float = key(0.7, "the progress the executor is told a trial starts at (the true start is within "
                               "±0.03 of it): the first part of the turn, the same for every strategy, is skipped",
                          checks=(_SHARE,))
    squeeze: float = key(1.5, "the executor's grasp-spring force per pad at the first grasp", unit="N",
                         checks=(POSITIVE,))
    squeeze_step: float = key(0.25, "its increase after each slip (Algorithm 1's K_g + 2.5 N/m per regrasp)",
                              unit="N", checks=(_NON_NEGATIVE,))
    baselines: tuple[str, ...] = key(("start", "mean", "max"), "the constant-stiffness baselines run with the same "
                                     "Algorithm 1: the learned value before the break, the learned mean over φ, the "
                                     "learned maximum", choices=BULB_BASELINES, item="baseline", checks=(_distinct,))
    max_cycles: int = key(12, "grasps per trial at most", checks=(at_least(1),))


@dataclass(frozen=True)
class PipelineConfig:
    """A parsed pipeline file: the folders and every stage's section (defaults where absent).

    The fields after ``path`` are the file's sections, in order, by their TOML names.
    """

    path: Path
    pipeline: PipelinePaths
    ingest: IngestConfig
    source: SourceConfig = field(default_factory=lambda: SourceConfig())
    align: AlignConfig = field(default_factory=lambda: AlignConfig())
    criteria: CriteriaConfig = field(default_factory=lambda: CriteriaConfig())
    segment: SegmentConfig = field(default_factory=lambda: SegmentConfig())
    dominance: DominanceConfig = field(default_factory=lambda: DominanceConfig())
    evaluate: EvaluateConfig = field(default_factory=lambda: EvaluateConfig())
    fit: FitConfig = field(default_factory=lambda: FitConfig())
    cycle: CycleConfig = field(default_factory=lambda: CycleConfig())
    replay: ReplayConfig = field(default_factory=lambda: ReplayConfig())
    hand: HandConfig = field(default_factory=lambda: HandConfig())
    grasp: GraspConfig = field(default_factory=lambda: GraspConfig())
    bulb: BulbConfig = field(default_factory=lambda: BulbConfig())
    dyads: DyadsConfig = field(default_factory=lambda: DyadsConfig())
    transport_primitives: TransportPrimitivesConfig = field(default_factory=lambda: TransportPrimitivesConfig())
    transport_fit: TransportFitConfig = field(default_factory=lambda: TransportFitConfig())


# The sections of a pipeline file, in order, and the dataclass of each.
SECTIONS: dict[str, type] = {name: hint for name, hint in typing.get_type_hints(PipelineConfig).items()
                             if name != "path"}
KNOWN_SECTIONS = tuple(SECTIONS)


# ---------------------------------------------------------------------------
# Parsing


def _did_you_mean(word: str, choices: tuple[str, ...] | list[str], fmt: str = "'{}'") -> str:
    """``"; did you mean 'x'?"`` for the closest choice, or ``""``."""
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f"; did you mean {fmt.format(close[0])}?" if close else ""


_TYPE_WORDS = {str: "a string", float: "a number", int: "an integer", bool: "true or false",
               list: "a list", dict: "a table"}


class _Section:
    """Reads one TOML table, remembering the file and dotted section name for errors."""

    def __init__(self, source: Path, name: str, table: Any, base_dir: Path | None = None):
        self.source = source
        self.name = name
        self.base_dir = base_dir
        if not isinstance(table, dict):
            self.fail(f"[{name}] must be a table, got {type(table).__name__}")
        self.table: dict[str, Any] = table

    def fail(self, message: str) -> None:
        raise ConfigError(self.source, message)

    def key(self, key: str) -> str:
        return f"{self.name}.{key}"

    def check_keys(self, allowed: tuple[str, ...] | list[str]) -> None:
        for k in self.table:
            if k not in allowed:
                self.fail(f"[{self.name}] unknown key '{k}' (expected one of: {', '.join(allowed)})"
                          + _did_you_mean(k, allowed))

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = None) -> Any:
        if key not in self.table:
            return default
        value = self.table[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        # TOML integers are valid floats; booleans are not numbers here.
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, bool) and bool not in kinds:
            ok = False
        else:
            ok = isinstance(value, kinds)
        if not ok:
            expected = " or ".join(_TYPE_WORDS.get(k, k.__name__) for k in kinds)
            self.fail(f"{self.key(key)}: expected {expected}, got {value!r}")
        return value

    def str_list(self, key: str) -> tuple[str, ...]:
        value = self.get(key, list, [])
        if not all(isinstance(v, str) for v in value):
            self.fail(f"{self.key(key)}: expected a list of strings, got {value!r}")
        return tuple(value)

    def positive_or_auto(self, key: str) -> float | None:
        """A positive number, or None when the key is absent or ``"auto"``."""
        value = self.get(key, (float, str), None)
        if value is None or value == "auto":
            return None
        if isinstance(value, str) or not value > 0:
            self.fail(f"{self.key(key)}: expected a positive number of seconds or \"auto\", got {value!r}")
        return value

    def sub(self, key: str) -> "_Section":
        return _Section(self.source, self.key(key), self.table.get(key, {}), self.base_dir)


def default_of(f: dataclasses.Field) -> Any:
    """The value of a key that is absent (its default, or a fresh one from its factory)."""
    if f.default_factory is not MISSING:
        return f.default_factory()
    return f.default


def _read(sec: _Section, f: dataclasses.Field, hint: Any) -> Any:
    """The value of one key from its section's table, by the field's type and metadata (unchecked)."""
    name, meta = f.name, f.metadata
    if dataclasses.is_dataclass(hint):
        return _parse_table(hint, sec.sub(name))
    item = named_tables_item(hint)
    if item is not None:
        tables = sec.sub(name)
        key_field = next(k for k in dataclasses.fields(item) if k.metadata.get("table_key"))
        out = []
        for table_name in tables.table:
            for check in key_field.metadata["checks"]:
                if (message := check(table_name, f"[{tables.key(table_name)}]")) is not None:
                    tables.fail(message)
            out.append(_parse_table(item, tables.sub(table_name), {key_field.name: table_name}))
        return tuple(out)
    if typing.get_origin(hint) is collections.abc.Mapping:
        table = sec.sub(name)
        return {k: table.get(k, str) for k in table.table}
    if name not in sec.table:
        if f.default is MISSING and f.default_factory is MISSING:
            what = meta["what"] or ("a folder path" if hint is Path else _TYPE_WORDS[hint])
            sec.fail(f"[{sec.name}] missing key '{name}' (expected {what})")
        return default_of(f)
    if meta["auto"]:
        return sec.positive_or_auto(name)
    if hint == tuple[str, ...]:
        value = sec.str_list(name) or default_of(f)
        choices = meta["choices"]
        for v in value if choices else ():
            if v not in choices:
                sec.fail(f"{sec.key(name)}: unknown {meta['item']} {v!r} (expected some of {', '.join(choices)})"
                         + _did_you_mean(v, choices))
        return value
    if typing.get_origin(hint) is tuple:  # a fixed number of numbers: read as a list, checked, then floats
        return sec.get(name, list)
    if hint is Path:
        p = Path(sec.get(name, str)).expanduser()
        return p if p.is_absolute() else (sec.base_dir or Path.cwd()) / p
    value = sec.get(name, optional_type(hint) or hint)
    choices = meta["choices"]
    if choices and value not in choices:
        expected = meta["expected"] or "one of " + ", ".join(repr(c) for c in choices)
        sec.fail(f"{sec.key(name)}: expected {expected}, got {value!r}"
                 + (_did_you_mean(value, choices) if meta["suggest"] else ""))
    return value


def _parse_table(cls: type, sec: _Section, given: Mapping[str, Any] | None = None) -> Any:
    """A section dataclass from its TOML table: the keys its fields declare (:func:`key`), each read by
    its type, checked by its checks, then the section's own ``_validate`` across keys."""
    sec.check_keys([f.name for f in keys(cls)])
    hints = _hints(cls)
    values: dict[str, Any] = dict(given or {})
    for f in keys(cls):
        value = _read(sec, f, hints[f.name])
        for check in f.metadata["checks"]:
            if value is not None and (message := check(value, sec.key(f.name))) is not None:
                sec.fail(message)
        if typing.get_origin(hints[f.name]) is tuple and isinstance(value, list):  # checked numbers (or lists)
            value = tuple(tuple(v) if isinstance(v, list) else float(v) for v in value)
        values[f.name] = value
    validate = getattr(cls, "_validate", None)
    if validate is not None:
        validate(values, sec)
    return cls(**values)


def _merged(base: dict, over: dict) -> dict:
    """``base`` with ``over``'s keys: tables merged key by key, any other value replaced."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merged(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _extended(data: dict, source: Path, seen: frozenset) -> dict:
    """The tables of a file with ``[pipeline] extends = "base.toml"``: the base file's (itself possibly
    extending another; a relative path is relative to the extending file's folder), overridden key
    by key by this file's. Without ``extends``: ``data`` unchanged."""
    pipeline = data.get("pipeline")
    if not isinstance(pipeline, dict) or "extends" not in pipeline:
        return data
    base = pipeline["extends"]
    if not isinstance(base, str) or not base:
        raise ConfigError(source, f"pipeline.extends: expected the path of a pipeline file, got {base!r}")
    path = Path(base).expanduser()
    path = path if path.is_absolute() else source.parent / path
    if path.resolve() in seen or path.resolve() == source.resolve():
        raise ConfigError(source, f"pipeline.extends: {path} extends itself (a cycle)")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = "not found" if isinstance(exc, FileNotFoundError) else f"cannot be read ({exc})"
        raise ConfigError(source, f"pipeline.extends: the base pipeline file {path} {reason}") from None
    try:
        base_data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(path, f"not valid TOML: {exc}") from None
    return _merged(_extended(base_data, path, seen | {source.resolve()}), data)


def parse_config(text: str, source: Path, base_dir: Path | None = None) -> PipelineConfig:
    """Parse the text of a pipeline file.

    Parameters
    ----------
    text : str
        TOML text.
    source : Path
        The file it came from (named in errors).
    base_dir : Path, optional
        Folder relative paths resolve against; the current working directory by default.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, f"not valid TOML: {exc}") from None
    data = _extended(data, Path(source), frozenset())
    for k in data:
        if k not in KNOWN_SECTIONS:
            raise ConfigError(source, f"unknown section [{k}] (expected one of: "
                                      f"{', '.join(KNOWN_SECTIONS)})" + _did_you_mean(k, KNOWN_SECTIONS, "'[{}]'"))
    if "pipeline" not in data:
        raise ConfigError(source, f"missing section [pipeline] (expected "
                                  f"{', '.join(f.name for f in keys(PipelinePaths))})")
    base = Path.cwd() if base_dir is None else base_dir
    return PipelineConfig(path=source, **{name: _parse_table(cls, _Section(source, name, data.get(name, {}), base))
                                          for name, cls in SECTIONS.items()})


def load_config(path: str | Path, base_dir: Path | None = None) -> PipelineConfig:
    """Read and parse a pipeline file (see :func:`parse_config`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(path, "pipeline file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(path, f"cannot read pipeline file: {exc}") from None
    return parse_config(text, path, base_dir)
