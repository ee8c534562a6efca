"""Pipeline files: one TOML file describes one task.

A pipeline file has a ``[pipeline]`` section naming the folders, and one section
per stage (``[ingest]``, later ``[align]``, ``[segment]`` ...). Every section is
parsed into a frozen dataclass; an unknown key, a wrong type or an invalid value
is a :class:`~lfdpipe.errors.ConfigError` naming the file, the key and what was
expected.

Relative folder paths resolve against the working directory lfdpipe runs in
(the project root when run from the Makefile); absolute paths stay as they are.
"""

from __future__ import annotations

import difflib
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from lfdpipe.errors import ConfigError

AXES = ("x", "y", "z")
QUAT_COMPONENTS = ("w", "x", "y", "z")

# Variable groups of the data contract: the EE pose is always there, force and torque are optional
# (torque only with force). See docs/data-contract.md.
VARIABLE_GROUPS = ("pose", "force", "torque")

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
# Names an object may not take: they would collide with end-effector columns or frame names.
_RESERVED_OBJECT_NAMES = {"ee", "base", "t"}

KNOWN_SECTIONS = ("pipeline", "ingest", "align", "criteria", "segment", "evaluate", "fit")


@dataclass(frozen=True)
class PipelinePaths:
    """The folders of one task (all resolved to absolute paths).

    Attributes
    ----------
    name : str
        Task name, used in reports and artifact metadata.
    raw : Path
        Recordings; never modified by lfdpipe.
    work : Path
        Stage artifacts (ingested dataset under ``work/demos``, alignment, criteria ...).
    processed : Path
        The learned spec (``fsm.json``).
    reports : Path
        Reports and figures.
    """

    name: str
    raw: Path
    work: Path
    processed: Path
    reports: Path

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
    def figures(self) -> Path:
        """Figures, ``<reports>/figures``."""
        return self.reports / "figures"

    @property
    def fsm(self) -> Path:
        """The learned skill, ``<processed>/fsm.json``."""
        return self.processed / "fsm.json"


@dataclass(frozen=True)
class EeConfig:
    """Where the end-effector pose and wrench come from, and which variable groups a recording has.

    ``pose_topic`` is required to ingest MCAP recordings, and ``wrench_topic`` too when
    ``force`` is true; both are unused for CSV. ``wrench_frame`` says how the recorded wrench
    is expressed: ``"base"`` keeps it, ``"ee"`` (sensor/tool frame) rotates force and torque
    into the base frame with the EE orientation at each sample.

    ``force`` and ``torque`` declare the optional variable groups of the recordings (the pose
    is always required): ``force = false`` is a position-only recording (no wrench is read,
    no force columns are written); ``torque = false`` with ``force = true`` is a force-only
    one (a 3-axis load cell: the torque of the wrench is not read). Torque without force is
    refused. ``torque`` defaults to ``force`` (``None`` here resolves to it).
    """

    pose_topic: str | None = None
    wrench_topic: str | None = None
    wrench_frame: str = "base"
    force: bool = True
    torque: bool | None = None

    def __post_init__(self) -> None:
        if self.torque is None:
            object.__setattr__(self, "torque", self.force)
        if self.torque and not self.force:
            raise ConfigError(None, "ingest.ee: torque = true needs force = true (torque-only recordings are"
                                    " not supported; set torque = false for a position-only recording)")

    @property
    def variable_groups(self) -> tuple[str, ...]:
        """The contract's variable groups these recordings carry, e.g. ``("pose", "force")``."""
        return tuple(g for g, on in zip(VARIABLE_GROUPS, (True, self.force, self.torque)) if on)


@dataclass(frozen=True)
class ObjectConfig:
    """One tracked object.

    ``topic`` carries ``PoseStamped``, ``TransformStamped`` or ``TFMessage``;
    for a ``TFMessage`` topic (or a ``TransformStamped`` topic shared by
    several objects) ``child_frame`` picks the transforms by ``child_frame_id``.
    """

    name: str
    topic: str | None = None
    child_frame: str | None = None


@dataclass(frozen=True)
class CsvConfig:
    """How a CSV export maps onto the demonstration data contract.

    Attributes
    ----------
    time_column : str
        Column holding the sample time.
    time_scale : float
        Multiplier to seconds (0.001 for milliseconds, 1e-9 for nanoseconds).
    columns : Mapping[str, str]
        Contract field (``ee_pos_x`` ... ``<object>_quat_z``) to CSV column name.
        A field not listed is looked up under its own name.
    position_scale, force_scale, torque_scale : float
        Multipliers to metres, newtons and newton-metres.
    delimiter : str
        Field separator.
    """

    time_column: str = "t"
    time_scale: float = 1.0
    columns: Mapping[str, str] = field(default_factory=dict)
    position_scale: float = 1.0
    force_scale: float = 1.0
    torque_scale: float = 1.0
    delimiter: str = ","


@dataclass(frozen=True)
class IngestConfig:
    """The ``[ingest]`` section.

    Attributes
    ----------
    rate_hz : float
        Rate of the uniform clock every stream is resampled to, Hz.
    time_source : str
        ``"header"`` (message header stamp) or ``"log"`` (MCAP log time).
    max_gap_s : float
        Longest tracking dropout that is interpolated, s; a longer one rejects the demo.
    include, exclude : tuple of str
        Glob patterns on file names (and relative paths) narrowing a directory search.
    lowpass_cutoff_ratio : float
        Anti-aliasing cut-off as a fraction of ``rate_hz`` for streams recorded
        faster than ``rate_hz`` (0.4 puts it at 80 % of the output Nyquist frequency).
    lowpass_order : int
        Butterworth order of that filter (applied forwards and backwards: zero phase).
    ee : EeConfig
    objects : tuple of ObjectConfig
        In file order.
    csv : CsvConfig
    """

    rate_hz: float = 100.0
    time_source: str = "header"
    max_gap_s: float = 0.5
    include: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ()
    lowpass_cutoff_ratio: float = 0.4
    lowpass_order: int = 4
    ee: EeConfig = field(default_factory=EeConfig)
    objects: tuple[ObjectConfig, ...] = ()
    csv: CsvConfig = field(default_factory=CsvConfig)

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objects)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (echoed into artifact metadata)."""
        return {
            "rate_hz": self.rate_hz,
            "time_source": self.time_source,
            "max_gap_s": self.max_gap_s,
            "include": list(self.include),
            "exclude": list(self.exclude),
            "lowpass_cutoff_ratio": self.lowpass_cutoff_ratio,
            "lowpass_order": self.lowpass_order,
            "ee": {
                "pose_topic": self.ee.pose_topic,
                "wrench_topic": self.ee.wrench_topic,
                "wrench_frame": self.ee.wrench_frame,
                "force": self.ee.force,
                "torque": self.ee.torque,
            },
            "objects": {
                o.name: {"topic": o.topic, "child_frame": o.child_frame} for o in self.objects
            },
            "csv": {
                "time_column": self.csv.time_column,
                "time_scale": self.csv.time_scale,
                "columns": dict(self.csv.columns),
                "position_scale": self.csv.position_scale,
                "force_scale": self.csv.force_scale,
                "torque_scale": self.csv.torque_scale,
                "delimiter": self.csv.delimiter,
            },
        }


def _section_from_dict(cls: type, d: Mapping[str, Any]) -> Any:
    """A section dataclass from its ``to_dict`` form (lists back to tuples; unknown keys dropped,
    missing ones at their defaults, so artifacts written by older versions still load)."""
    default = cls()
    known = {k: d[k] for k in default.to_dict() if k in d}
    return cls(**{k: tuple(v) if isinstance(getattr(default, k), tuple) else v for k, v in known.items()})


@dataclass(frozen=True)
class AlignConfig:
    """The ``[align]`` section: DTW alignment (see :mod:`lfdpipe.align`).

    Attributes
    ----------
    features : tuple of str
        Signals in the DTW cost: ``force``, ``object_position``, ``frame_position``, ``position``, ``torque``.
    reference : str
        ``"medoid"``, ``"dba"`` or a demo id.
    band : float
        Sakoe–Chiba radius as a fraction of the longer decimated series; 0 = unconstrained.
    dtw_rate_hz : float
        Rate the features are decimated to before DTW, Hz.
    dba_iterations : int
        DBA iterations when ``reference = "dba"``.
    anchors : str
        ``"contact"``: every demo's first contact onset and last release are aligned onto the
        reference's, and DTW runs between them (see :mod:`lfdpipe.align`); ``"none"``: one DTW.
    contact_fraction : float
        Contact threshold as a share of a demo's 95th-percentile force (:mod:`lfdpipe.contact`).
    """

    features: tuple[str, ...] = ("force", "object_position")
    reference: str = "medoid"
    band: float = 0.0
    dtw_rate_hz: float = 10.0
    dba_iterations: int = 10
    anchors: str = "contact"
    contact_fraction: float = 0.25

    def to_dict(self) -> dict[str, Any]:
        return {"features": list(self.features), "reference": self.reference, "band": self.band,
                "dtw_rate_hz": self.dtw_rate_hz, "dba_iterations": self.dba_iterations,
                "anchors": self.anchors, "contact_fraction": self.contact_fraction}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "AlignConfig":
        """Inverse of :meth:`to_dict`; keys missing from older artifacts take the defaults."""
        return _section_from_dict(cls, d)


@dataclass(frozen=True)
class CriteriaConfig:
    """The ``[criteria]`` section: variance criteria (see :mod:`lfdpipe.criteria`).

    Attributes
    ----------
    variables : tuple of str
        ``position``, ``force``, ``torque``, ``velocity``; ``velocity`` is the finite-difference EE velocity (m/s).
    window_s : float or None
        ω of ``var_win``, seconds; None (absent or ``"auto"``): derived from the demonstrations'
        duration (:mod:`lfdpipe.windows`).
    scale_percentile : float
        Percentile of a variable's ``var_win`` values that normalises it.
    significance : float
        κ: a sample is significant when ``var_win > κ × noise variance``.
    max_sliding_share : float
        Force is eligible on an axis only while that axis carries at most this share of
        the in-contact motion (natural constraints); 1 disables the rule.
    tool_frame : bool
        Add the end effector's own frame ``"tool"`` as a candidate (for a contact surface
        that is not tracked; see :mod:`lfdpipe.frames`).
    """

    variables: tuple[str, ...] = ("position", "force")
    window_s: float | None = None
    scale_percentile: float = 99.0
    significance: float = 9.0
    max_sliding_share: float = 1.0 / 3.0
    tool_frame: bool = False
    min_axis_ratio: float = 1.0 / 9.0

    def to_dict(self) -> dict[str, Any]:
        return {"variables": list(self.variables), "window_s": self.window_s,
                "scale_percentile": self.scale_percentile, "significance": self.significance,
                "max_sliding_share": self.max_sliding_share, "tool_frame": self.tool_frame,
                "min_axis_ratio": self.min_axis_ratio}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "CriteriaConfig":
        """Inverse of :meth:`to_dict`; keys missing from older artifacts take the defaults."""
        return _section_from_dict(cls, d)


@dataclass(frozen=True)
class SegmentConfig:
    """The ``[segment]`` section (see :mod:`lfdpipe.segment`).

    Attributes
    ----------
    frame_window_s, variable_window_s : float or None
        ω1 and ω2: the sliding-majority windows of the frame and variable votes, s.
    min_state_s : float or None
        Shortest state, s, in every demonstration's own clock.
        None (absent or ``"auto"``): derived from the aligned timeline (:mod:`lfdpipe.windows`).
    frame_rule : str
        ``"endpoint"``: a state's frame is the one in which the demonstrations' end points of the
        state agree best; ``"vote"``: the frame voted over the state's last ω1 on the aligned clock.
    join_handovers : bool
        Join neighbouring states with the same variables unless the end effector rests between them.
    """

    frame_window_s: float | None = None
    variable_window_s: float | None = None
    min_state_s: float | None = None
    frame_rule: str = "endpoint"
    join_handovers: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {"frame_window_s": self.frame_window_s, "variable_window_s": self.variable_window_s,
                "min_state_s": self.min_state_s, "frame_rule": self.frame_rule,
                "join_handovers": self.join_handovers}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "SegmentConfig":
        """Inverse of :meth:`to_dict`; keys missing from older artifacts take the defaults."""
        return _section_from_dict(cls, d)


@dataclass(frozen=True)
class FitConfig:
    """The ``[fit]`` section: the skill models and the FSM spec (see :mod:`lfdpipe.fit`).

    Attributes
    ----------
    seed : int
        Seed of every EM initialisation.
    motion_components, orientation_components, coupling_components : int
        K of the position SEDS, the orientation SEDS and the coupling GMM of each leg.
    force_components, stiffness_components : int
        K of the force and λ GMMs.
    objective : str
        SEDS objective, ``"likelihood"`` or ``"mse"``.
    fit_rate_hz : float
        Rate the demonstrations are subsampled to for the SEDS fits, Hz.
    orientation_alpha : float
        α of every leg's CDS: the speed of the orientation DS (see :mod:`lfdpipe.models.cds`).
    base_stiffness : tuple of 3 float
        K per axis at stiffness factor 1, N/m.
    rotational_stiffness : float
        N·m/rad.
    stiffness_offset, stiffness_gain, stiffness_min, stiffness_max : float
        factor = clip(offset + gain · λ, min, max).
    passes : int
        Passes of a repeated-pass state; 0 = the demonstrations' median.
    tolerance_m, tolerance_rad : float
        Attractor reached within these (at least), m per axis and rad.
    settle_fraction : float
        A leg also ends when its DS speed falls below this share of the legs' median peak speed.
    timeout_factor : float
        A state times out after this many times its longest demonstrated duration.
    """

    seed: int = 0
    motion_components: int = 4
    orientation_components: int = 2
    coupling_components: int = 3
    force_components: int = 3
    stiffness_components: int = 3
    objective: str = "likelihood"
    fit_rate_hz: float = 20.0
    orientation_alpha: float = 3.0
    base_stiffness: tuple[float, float, float] = (1500.0, 1500.0, 1500.0)
    rotational_stiffness: float = 60.0
    stiffness_offset: float = 0.5
    stiffness_gain: float = 0.25
    stiffness_min: float = 0.1
    stiffness_max: float = 1.0
    passes: int = 0
    tolerance_m: float = 0.01
    tolerance_rad: float = 0.1
    settle_fraction: float = 0.02
    timeout_factor: float = 2.0

    def to_dict(self) -> dict[str, Any]:
        d = {f: getattr(self, f) for f in self.__dataclass_fields__}
        d["base_stiffness"] = list(self.base_stiffness)
        return d


@dataclass(frozen=True)
class EvaluateConfig:
    """The ``[evaluate]`` section: ground truth for ``lfdpipe evaluate segmentation``.

    Attributes
    ----------
    tolerance_s : float
        A detected boundary within this many seconds of a true one is a hit.
    phase_topic : str
        MCAP topic (``std_msgs/msg/String``) with the true phase label per sample.
    labels : str or None
        For CSV recordings: the labels file (columns ``time_s,phase``) beside each
        recording, as a pattern with ``{stem}`` (e.g. ``"{stem}_labels.csv"``).
    """

    tolerance_s: float = 1.0
    phase_topic: str = "/lfd/phase"
    labels: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"tolerance_s": self.tolerance_s, "phase_topic": self.phase_topic, "labels": self.labels}


@dataclass(frozen=True)
class PipelineConfig:
    """A parsed pipeline file: the folders and every stage's section (defaults where absent)."""

    path: Path
    pipeline: PipelinePaths
    ingest: IngestConfig
    align: AlignConfig = field(default_factory=lambda: AlignConfig())
    criteria: CriteriaConfig = field(default_factory=lambda: CriteriaConfig())
    segment: SegmentConfig = field(default_factory=lambda: SegmentConfig())
    evaluate: EvaluateConfig = field(default_factory=lambda: EvaluateConfig())
    fit: FitConfig = field(default_factory=lambda: FitConfig())


def check_groups(groups: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """Variable groups in canonical order; ``ValueError`` unless pose is among them and torque has force."""
    unknown = [g for g in groups if g not in VARIABLE_GROUPS]
    if unknown:
        raise ValueError(f"unknown variable group {unknown[0]!r} (expected some of {', '.join(VARIABLE_GROUPS)})")
    if "pose" not in groups:
        raise ValueError("variable groups must include 'pose' (the EE pose is always required)")
    if "torque" in groups and "force" not in groups:
        raise ValueError("variable group 'torque' needs 'force' (torque-only recordings are not supported)")
    return tuple(g for g in VARIABLE_GROUPS if g in groups)


def group_fields(group: str) -> list[str]:
    """The EE columns of one variable group (``"pose"``, ``"force"`` or ``"torque"``)."""
    if group == "pose":
        return [f"ee_pos_{a}" for a in AXES] + [f"ee_quat_{c}" for c in QUAT_COMPONENTS]
    if group in ("force", "torque"):
        return [f"ee_{group}_{a}" for a in AXES]
    raise ValueError(f"unknown variable group {group!r} (expected one of {', '.join(VARIABLE_GROUPS)})")


def contract_fields(object_names: tuple[str, ...] | list[str],
                    groups: tuple[str, ...] | list[str] = VARIABLE_GROUPS) -> list[str]:
    """Column names of the demonstration data contract, in canonical order (``t`` first).

    ``groups`` are the variable groups present (:data:`VARIABLE_GROUPS` by default): the columns
    of an absent group (force, torque) are left out.
    """
    cols = ["t"]
    for group in check_groups(groups):
        cols += group_fields(group)
    for name in object_names:
        cols += [f"{name}_pos_{a}" for a in AXES]
        cols += [f"{name}_quat_{c}" for c in QUAT_COMPONENTS]
    return cols


# ---------------------------------------------------------------------------
# Parsing


def _did_you_mean(word: str, choices: tuple[str, ...] | list[str], fmt: str = "'{}'") -> str:
    """``"; did you mean 'x'?"`` for the closest choice, or ``""``."""
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f"; did you mean {fmt.format(close[0])}?" if close else ""


class _Section:
    """Reads one TOML table, remembering the file and dotted section name for errors."""

    def __init__(self, source: Path, name: str, table: Any):
        self.source = source
        self.name = name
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

    def positive(self, key: str, default: float) -> float:
        value = self.get(key, float, default)
        if not value > 0:
            self.fail(f"{self.key(key)}: expected a positive number, got {value!r}")
        return value

    def choice(self, key: str, choices: tuple[str, ...], default: str) -> str:
        value = self.get(key, str, default)
        if value not in choices:
            self.fail(
                f"{self.key(key)}: expected one of {', '.join(repr(c) for c in choices)}, got {value!r}"
            )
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
        return _Section(self.source, self.key(key), self.table.get(key, {}))


_TYPE_WORDS = {str: "a string", float: "a number", int: "an integer", bool: "true or false",
               list: "a list", dict: "a table"}


def _parse_pipeline(source: Path, table: Any, base_dir: Path) -> PipelinePaths:
    sec = _Section(source, "pipeline", table)
    keys = ("name", "raw", "work", "processed", "reports")
    sec.check_keys(keys)
    for k in keys:
        if k not in sec.table:
            sec.fail(f"[pipeline] missing key '{k}' (expected a {'name' if k == 'name' else 'folder path'})")
    name = sec.get("name", str)
    if not _NAME_RE.match(name):
        sec.fail(f"pipeline.name: expected lower-case letters, digits and '_', got {name!r}")

    def folder(k: str) -> Path:
        p = Path(sec.get(k, str)).expanduser()
        return p if p.is_absolute() else (base_dir / p)

    return PipelinePaths(name=name, raw=folder("raw"), work=folder("work"),
                         processed=folder("processed"), reports=folder("reports"))


def _parse_ingest(source: Path, table: Any) -> IngestConfig:
    sec = _Section(source, "ingest", table)
    sec.check_keys(["rate_hz", "time_source", "max_gap_s", "include", "exclude",
                    "lowpass_cutoff_ratio", "lowpass_order", "ee", "objects", "csv"])

    ee_sec = sec.sub("ee")
    ee_sec.check_keys(["pose_topic", "wrench_topic", "wrench_frame", "force", "torque"])
    has_force = ee_sec.get("force", bool, True)
    has_torque = ee_sec.get("torque", bool, has_force)
    if has_torque and not has_force:
        ee_sec.fail("ingest.ee.torque: torque = true needs force = true (torque-only recordings are not"
                    " supported; for a position-only recording set force = false and leave torque out)")
    ee = EeConfig(
        pose_topic=ee_sec.get("pose_topic", str),
        wrench_topic=ee_sec.get("wrench_topic", str),
        wrench_frame=ee_sec.choice("wrench_frame", ("base", "ee"), "base"),
        force=has_force,
        torque=has_torque,
    )

    objects_sec = sec.sub("objects")
    objects = []
    for name, obj_table in objects_sec.table.items():
        if not _NAME_RE.match(name) or name in _RESERVED_OBJECT_NAMES:
            objects_sec.fail(
                f"[ingest.objects.{name}]: object names must be lower-case letters, digits and '_'"
                f" and not one of {sorted(_RESERVED_OBJECT_NAMES)}, got {name!r}"
            )
        o = objects_sec.sub(name)
        o.check_keys(["topic", "child_frame"])
        objects.append(ObjectConfig(name=name, topic=o.get("topic", str),
                                    child_frame=o.get("child_frame", str)))
    object_names = tuple(o.name for o in objects)

    csv_sec = sec.sub("csv")
    csv_sec.check_keys(["time_column", "time_scale", "columns", "position_scale",
                        "force_scale", "torque_scale", "delimiter"])
    columns_sec = csv_sec.sub("columns")
    valid_fields = contract_fields(object_names)[1:]
    columns = {}
    for k in columns_sec.table:
        if k not in valid_fields:
            csv_sec.fail(
                f"[ingest.csv.columns] unknown contract field '{k}' (expected ee_pos_x..z, ee_quat_w..z,"
                f" ee_force_x..z, ee_torque_x..z or <object>_pos/quat_* for objects"
                f" {list(object_names)})" + _did_you_mean(k, valid_fields)
            )
        columns[k] = columns_sec.get(k, str)
    for group in ("force", "torque"):
        mapped = [k for k in group_fields(group) if k in columns]
        if mapped and group not in ee.variable_groups:
            csv_sec.fail(f"[ingest.csv.columns] {mapped[0]} is mapped, but [ingest.ee] {group} = false"
                         f" (remove the mapping, or set {group} = true if the recordings have {group})")
    csv = CsvConfig(
        time_column=csv_sec.get("time_column", str, "t"),
        time_scale=csv_sec.positive("time_scale", 1.0),
        columns=columns,
        position_scale=csv_sec.positive("position_scale", 1.0),
        force_scale=csv_sec.positive("force_scale", 1.0),
        torque_scale=csv_sec.positive("torque_scale", 1.0),
        delimiter=csv_sec.get("delimiter", str, ","),
    )
    if len(csv.delimiter) != 1:
        csv_sec.fail(f"ingest.csv.delimiter: expected one character, got {csv.delimiter!r}")

    ratio = sec.get("lowpass_cutoff_ratio", float, 0.4)
    if not 0 < ratio < 0.5:
        sec.fail(f"ingest.lowpass_cutoff_ratio: expected a number in (0, 0.5) (a fraction of"
                 f" rate_hz below the output Nyquist frequency), got {ratio!r}")
    order = sec.get("lowpass_order", int, 4)
    if not 1 <= order <= 10:
        sec.fail(f"ingest.lowpass_order: expected an integer from 1 to 10, got {order!r}")
    max_gap = sec.get("max_gap_s", float, 0.5)
    if max_gap < 0:
        sec.fail(f"ingest.max_gap_s: expected a number >= 0, got {max_gap!r}")

    return IngestConfig(
        rate_hz=sec.positive("rate_hz", 100.0),
        time_source=sec.choice("time_source", ("header", "log"), "header"),
        max_gap_s=max_gap,
        include=sec.str_list("include"),
        exclude=sec.str_list("exclude"),
        lowpass_cutoff_ratio=ratio,
        lowpass_order=order,
        ee=ee,
        objects=tuple(objects),
        csv=csv,
    )


def _parse_align(source: Path, table: Any) -> AlignConfig:
    sec = _Section(source, "align", table)
    sec.check_keys(["features", "reference", "band", "dtw_rate_hz", "dba_iterations", "anchors",
                    "contact_fraction"])
    features = sec.str_list("features") or AlignConfig.features
    known = ("force", "tool_force", "object_position", "frame_position", "position", "torque")
    for f in features:
        if f not in known:
            sec.fail(f"align.features: unknown feature {f!r} (expected some of {', '.join(known)})"
                     + _did_you_mean(f, known))
    band = sec.get("band", float, 0.0)
    if not 0.0 <= band <= 1.0:
        sec.fail(f"align.band: expected a fraction from 0 (no band) to 1, got {band!r}")
    iterations = sec.get("dba_iterations", int, 10)
    if iterations < 1:
        sec.fail(f"align.dba_iterations: expected an integer >= 1, got {iterations!r}")
    anchors = sec.get("anchors", str, "contact")
    if anchors not in ("contact", "none"):
        sec.fail(f"align.anchors: expected 'contact' or 'none', got {anchors!r}" + _did_you_mean(anchors, ("contact", "none")))
    fraction = sec.get("contact_fraction", float, 0.25)
    if not 0.0 < fraction < 1.0:
        sec.fail(f"align.contact_fraction: expected a fraction between 0 and 1, got {fraction!r}")
    return AlignConfig(features=features, reference=sec.get("reference", str, "medoid"), band=band,
                       dtw_rate_hz=sec.positive("dtw_rate_hz", 10.0), dba_iterations=iterations,
                       anchors=anchors, contact_fraction=fraction)


def _parse_criteria(source: Path, table: Any) -> CriteriaConfig:
    sec = _Section(source, "criteria", table)
    sec.check_keys(["variables", "window_s", "scale_percentile", "significance", "max_sliding_share",
                    "tool_frame", "min_axis_ratio"])
    variables = sec.str_list("variables") or CriteriaConfig.variables
    known = ("position", "force", "torque", "velocity")
    for v in variables:
        if v not in known:
            sec.fail(f"criteria.variables: unknown variable {v!r} (expected some of {', '.join(known)})"
                     + _did_you_mean(v, known))
    if "position" not in variables:
        sec.fail("criteria.variables: must include 'position' (the default variable of interest)")
    percentile = sec.get("scale_percentile", float, 99.0)
    if not 0 < percentile <= 100:
        sec.fail(f"criteria.scale_percentile: expected a number in (0, 100], got {percentile!r}")
    share = sec.get("max_sliding_share", float, 1.0 / 3.0)
    if not 0 < share <= 1:
        sec.fail(f"criteria.max_sliding_share: expected a number in (0, 1], got {share!r}")
    ratio = sec.get("min_axis_ratio", float, 1.0 / 9.0)
    if not 0 <= ratio <= 1:
        sec.fail(f"criteria.min_axis_ratio: expected a number in [0, 1] (0 disables), got {ratio!r}")
    return CriteriaConfig(variables=variables, window_s=sec.positive_or_auto("window_s"),
                          scale_percentile=percentile, significance=sec.positive("significance", 9.0),
                          max_sliding_share=share, tool_frame=sec.get("tool_frame", bool, False),
                          min_axis_ratio=ratio)


def _parse_segment(source: Path, table: Any) -> SegmentConfig:
    sec = _Section(source, "segment", table)
    sec.check_keys(["frame_window_s", "variable_window_s", "min_state_s", "frame_rule", "join_handovers"])
    return SegmentConfig(frame_window_s=sec.positive_or_auto("frame_window_s"),
                         variable_window_s=sec.positive_or_auto("variable_window_s"),
                         min_state_s=sec.positive_or_auto("min_state_s"),
                         frame_rule=sec.choice("frame_rule", ("endpoint", "vote"), "endpoint"),
                         join_handovers=sec.get("join_handovers", bool, True))


def _parse_fit(source: Path, table: Any) -> FitConfig:
    sec = _Section(source, "fit", table)
    defaults = FitConfig()
    sec.check_keys(list(defaults.to_dict()))
    ints = {}
    for key in ("seed", "motion_components", "orientation_components", "coupling_components",
                "force_components", "stiffness_components", "passes"):
        value = sec.get(key, int, getattr(defaults, key))
        low = 0 if key in ("seed", "passes") else 1
        if value < low:
            sec.fail(f"fit.{key}: expected an integer >= {low}, got {value!r}")
        ints[key] = value
    stiffness = sec.get("base_stiffness", list, list(defaults.base_stiffness))
    if len(stiffness) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0
                                      for v in stiffness):
        sec.fail(f"fit.base_stiffness: expected 3 non-negative numbers (N/m), got {stiffness!r}")
    lo, hi = sec.get("stiffness_min", float, defaults.stiffness_min), sec.get("stiffness_max", float, defaults.stiffness_max)
    if not 0 <= lo < hi:
        sec.fail(f"fit.stiffness_min/stiffness_max: expected 0 <= min < max, got {lo!r}, {hi!r}")
    return FitConfig(**ints, objective=sec.choice("objective", ("likelihood", "mse"), defaults.objective),
                     fit_rate_hz=sec.positive("fit_rate_hz", defaults.fit_rate_hz),
                     orientation_alpha=sec.positive("orientation_alpha", defaults.orientation_alpha),
                     base_stiffness=tuple(float(v) for v in stiffness),
                     rotational_stiffness=sec.positive("rotational_stiffness", defaults.rotational_stiffness),
                     stiffness_offset=sec.get("stiffness_offset", float, defaults.stiffness_offset),
                     stiffness_gain=sec.get("stiffness_gain", float, defaults.stiffness_gain),
                     stiffness_min=lo, stiffness_max=hi,
                     tolerance_m=sec.positive("tolerance_m", defaults.tolerance_m),
                     tolerance_rad=sec.positive("tolerance_rad", defaults.tolerance_rad),
                     settle_fraction=sec.get("settle_fraction", float, defaults.settle_fraction),
                     timeout_factor=sec.positive("timeout_factor", defaults.timeout_factor))


def _parse_evaluate(source: Path, table: Any) -> EvaluateConfig:
    sec = _Section(source, "evaluate", table)
    sec.check_keys(["tolerance_s", "phase_topic", "labels"])
    labels = sec.get("labels", str)
    if labels is not None and "{stem}" not in labels:
        sec.fail(f"evaluate.labels: expected a pattern containing {{stem}} (e.g. '{{stem}}_labels.csv'),"
                 f" got {labels!r}")
    return EvaluateConfig(tolerance_s=sec.positive("tolerance_s", 1.0),
                          phase_topic=sec.get("phase_topic", str, "/lfd/phase"), labels=labels)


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
    for k in data:
        if k not in KNOWN_SECTIONS:
            raise ConfigError(source, f"unknown section [{k}] (expected one of: "
                                      f"{', '.join(KNOWN_SECTIONS)})" + _did_you_mean(k, KNOWN_SECTIONS, "'[{}]'"))
    if "pipeline" not in data:
        raise ConfigError(source, "missing section [pipeline] (expected name, raw, work, processed, reports)")
    base = Path.cwd() if base_dir is None else base_dir
    return PipelineConfig(
        path=source,
        pipeline=_parse_pipeline(source, data["pipeline"], base),
        ingest=_parse_ingest(source, data.get("ingest", {})),
        align=_parse_align(source, data.get("align", {})),
        criteria=_parse_criteria(source, data.get("criteria", {})),
        segment=_parse_segment(source, data.get("segment", {})),
        evaluate=_parse_evaluate(source, data.get("evaluate", {})),
        fit=_parse_fit(source, data.get("fit", {})),
    )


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

