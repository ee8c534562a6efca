"""Typed records passed between stages.

Notation used throughout lfdpipe
--------------------------------
- ``n`` samples of one demonstration on a uniform clock; ``t`` in seconds from
  the demonstration's first sample.
- Positions in metres, forces in newtons, torques in newton-metres, all in the
  robot base frame ``RF_0`` unless a name says otherwise.
- Quaternions are unit and ordered ``(w, x, y, z)`` everywhere after ingest
  (MuJoCo's order), sign-continuous along a demonstration (consecutive samples
  have a non-negative dot product) with ``w >= 0`` at the first sample.

Variable groups
---------------
The contract's end-effector variables come in groups (:data:`VARIABLE_GROUPS`):
``"pose"`` (position and orientation) is always present; ``"force"`` and ``"torque"`` are
optional, and torque needs force. A recording without a force sensor is *position-only*
(groups ``("pose",)``), one with a 3-axis load cell is *force-only* (``("pose", "force")``).
An absent group is ``None`` on the record (``Demo.ee_force``, ``Demo.ee_torque``), never
zero-filled: zeros would read as "no contact" where the truth is "not measured".
``Demo.variable_groups``, ``Demo.has_force`` and ``Demo.has_torque`` say which are there; a
:class:`DemoSet` requires every demo to have the same groups.

The on-disk form of a :class:`Demo` is one Parquet file whose columns are
:func:`contract_fields` of its objects and groups (the columns of an absent
group are simply not there), with the groups in the file metadata (``variable_groups``;
see ``docs/data-contract.md``).

Several arms
------------
A recording of a multi-arm (e.g. bimanual) task is a :class:`MultiArmDemo`: one :class:`ArmTrack` per arm
(``[ingest.arms.<name>]``, in configuration order, each with its own variable groups) and the shared
objects; on disk its columns are arm-prefixed (``<arm>_ee_pos_x`` ..., :func:`multiarm_contract_fields`)
and its schema is ``lfdpipe.demo/2``. :meth:`MultiArmDemo.arm` is the single-arm :class:`Demo` view the
stages work on (the other arms as objects). :class:`Demo` and :class:`DemoSet` are unchanged.

Vocabularies
------------
The closed sets of names that a pipeline file may use and a stage acts on (DTW features, criteria
variables, the segment frame rules ...) live here too, so that :mod:`lfdpipe.config` (which checks
them) and the stage modules (which import the config) share one definition without an import cycle.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Callable, Iterator, Mapping

import numpy as np

from lfdpipe.errors import InputError

if TYPE_CHECKING:  # the config imports this module (vocabularies, contract fields)
    from lfdpipe.config import AlignConfig, CriteriaConfig, SegmentConfig

AXES = ("x", "y", "z")
QUAT_COMPONENTS = ("w", "x", "y", "z")

# Variable groups of the data contract: the EE pose is always there, force and torque are optional
# (torque only with force). See docs/data-contract.md.
VARIABLE_GROUPS = ("pose", "force", "torque")

# Vocabularies of the pipeline file ([ingest], [align], [criteria], [segment], [fit]).
TIME_SOURCES = ("header", "log")            # ingest.time_source: message header stamp or MCAP log time
WRENCH_FRAMES = ("base", "ee")              # ingest.ee.wrench_frame: the frame the wrench is recorded in
OBJECT_SYMMETRIES = ("none", "axial")       # ingest.objects.<name>.symmetry: "axial" drops the yaw about its z
ALIGN_FEATURES = ("force", "tool_force", "object_position", "frame_position", "position", "torque")
ALIGN_ANCHORS = ("contact", "none")         # align.anchors
CRITERIA_VARIABLES = ("position", "force", "torque", "velocity")
FRAME_RULES = ("endpoint", "vote")          # segment.frame_rule (lfdpipe.segment.state_frame)
SEGMENT_METHODS = ("variance", "bphmm", "hmm", "changepoint")  # segment.method (lfdpipe.segmenters)
SEGMENTER_FEATURES = ("position", "orientation", "velocity", "force", "body_velocity", "body_velocity_scaled",
                      "differential")  # segment.features (lfdpipe.segmenters.features)
BPHMM_EMISSIONS = ("ar1", "gaussian")       # segment.bphmm.emission
BPHMM_COVARIANCE_PRIORS = ("huang_wand", "iw")  # segment.bphmm.covariance_prior
CHANGEPOINT_COSTS = ("normal", "l2", "rbf")  # segment.changepoint.cost
SEDS_OBJECTIVES = ("likelihood", "mse")     # fit.objective (lfdpipe.models.seds)


def present_groups(has_force: bool, has_torque: bool) -> tuple[str, ...]:
    """The variable groups of an end effector with those sensors, in canonical order: ``("pose",)``,
    ``("pose", "force")`` or ``("pose", "force", "torque")``."""
    return tuple(g for g, on in zip(VARIABLE_GROUPS, (True, has_force, has_torque)) if on)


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
    return cols + object_fields(object_names)


def object_fields(object_names: tuple[str, ...] | list[str]) -> list[str]:
    """The columns of tracked objects: ``<name>_pos_x`` ... ``<name>_quat_z`` per object, in order."""
    return [f"{name}_{part}_{c}" for name in object_names
            for part, comps in (("pos", AXES), ("quat", QUAT_COMPONENTS)) for c in comps]

def arm_group_fields(arm: str, group: str) -> list[str]:
    """The columns of one variable group of one arm of a multi-arm demo: ``<arm>_`` + :func:`group_fields`."""
    return [f"{arm}_{c}" for c in group_fields(group)]


def multiarm_contract_fields(arm_names: tuple[str, ...] | list[str], object_names: tuple[str, ...] | list[str],
                             groups: Mapping[str, tuple[str, ...] | list[str]] | None = None) -> list[str]:
    """Column names of a multi-arm demonstration, in canonical order: ``t``, then per arm (in ``arm_names``
    order) its groups' columns (``<arm>_ee_pos_x`` ... ``<arm>_ee_torque_z``), then the objects' columns.

    ``groups`` maps an arm to its variable groups (all of :data:`VARIABLE_GROUPS` for an arm it leaves out).
    """
    cols = ["t"]
    for arm in arm_names:
        for group in check_groups((groups or {}).get(arm, VARIABLE_GROUPS)):
            cols += arm_group_fields(arm, group)
    return cols + object_fields(object_names)


DEMO_SCHEMA = "lfdpipe.demo/1"
MULTIARM_DEMO_SCHEMA = "lfdpipe.demo/2"       # a multi-arm demo (arm-prefixed columns, metadata ``arms``)
DEMO_SCHEMAS_READ = (DEMO_SCHEMA, MULTIARM_DEMO_SCHEMA)
ALIGNMENT_SCHEMA = "lfdpipe.alignment/1"
FRAMES_SCHEMA = "lfdpipe.frames/1"
CRITERIA_SCHEMA = "lfdpipe.criteria/1"
ARM_CRITERIA_SCHEMA = "lfdpipe.arm-criteria/1"  # several arms' criteria in one table (lfdpipe.io.save_arm_criteria)
SEGMENTS_SCHEMA = "lfdpipe.segments/2"
ARM_SEGMENTS_SCHEMA = "lfdpipe.arm-segments/1"  # several arms' segments.json (lfdpipe.segment.arm_segments_document)
SEGMENTS_SCHEMAS_READ = ("lfdpipe.segments/1", SEGMENTS_SCHEMA)  # /2 added method and the demos' sequences
DOMINANCE_SCHEMA = "lfdpipe.dominance/1"
DOMINANCE_VARIABLES = ("position", "force")  # the variables arm dominance is decided for (Pais & Billard 2014)
ROLES = ("active", "passive", "independent")  # an arm's role in a state, per variable (lfdpipe.dominance)
_QUAT_NORM_TOL = 1e-6


def _as_array(name: str, demo_id: str, value: Any, width: int | None, n: int | None) -> np.ndarray:
    arr = np.ascontiguousarray(value, dtype=np.float64)
    expected = (n,) if width is None else (n, width)
    if arr.ndim != len(expected) or (n is not None and arr.shape[0] != n) or (
        width is not None and arr.shape[1] != width
    ):
        shape = "(n,)" if width is None else f"(n, {width})"
        raise InputError(demo_id, f"field {name}: expected shape {shape} with n={n}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr).reshape(arr.shape[0], -1).all(axis=1))[0])
        raise InputError(demo_id, f"field {name}: non-finite value at sample {bad}")
    return arr


def _check_quat(name: str, demo_id: str, quat: np.ndarray) -> None:
    norm_err = np.abs(np.linalg.norm(quat, axis=1) - 1.0)
    if norm_err.size and norm_err.max() > _QUAT_NORM_TOL:
        i = int(norm_err.argmax())
        raise InputError(demo_id, f"field {name}: quaternion at sample {i} has norm "
                                  f"{np.linalg.norm(quat[i]):.9f}, expected 1")


def _checked_clock(did: Any, t: Any) -> np.ndarray:
    """The validated clock ``t`` of a demo (non-empty id, >= 2 samples, strictly increasing from 0 s)."""
    if not isinstance(did, str) or not did:
        raise InputError(None, f"demo_id: expected a non-empty string, got {did!r}")
    t = _as_array("t", did, t, None, None)
    n = t.shape[0]
    if n < 2:
        raise InputError(did, f"field t: expected at least 2 samples, got {n}")
    dt = np.diff(t)
    if not np.all(dt > 0):
        raise InputError(did, "field t: expected strictly increasing times")
    if abs(t[0]) > 1e-9:
        raise InputError(did, f"field t: expected the first sample at 0 s, got {t[0]!r}")
    return t


def _checked_ee(prefix: str, did: str, n: int, pos: Any, quat: Any, force: Any,
                torque: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """One end effector's validated arrays; errors name the fields ``<prefix>_pos`` ... (``ee_pos`` for a Demo)."""
    if torque is not None and force is None:
        raise InputError(did, f"field {prefix}_torque: given without {prefix}_force (torque needs force;"
                              " torque-only recordings are not supported)")
    out = [None if value is None and name in ("force", "torque") else _as_array(f"{prefix}_{name}", did, value, width, n)
           for name, value, width in (("pos", pos, 3), ("quat", quat, 4), ("force", force, 3), ("torque", torque, 3))]
    _check_quat(f"{prefix}_quat", did, out[1])
    return out[0], out[1], out[2], out[3]


def _checked_objects(did: str, n: int, objects: Mapping[str, "ObjectTrack"]) -> Mapping[str, "ObjectTrack"]:
    checked = {}
    for obj_name, track in objects.items():
        pos = _as_array(f"{obj_name}_pos", did, track.pos, 3, n)
        quat = _as_array(f"{obj_name}_quat", did, track.quat, 4, n)
        _check_quat(f"{obj_name}_quat", did, quat)
        checked[obj_name] = ObjectTrack(pos=pos, quat=quat)
    return MappingProxyType(checked)


def _object_columns(objects: Mapping[str, "ObjectTrack"]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name, track in objects.items():
        for j, c in enumerate(AXES):
            out[f"{name}_pos_{c}"] = track.pos[:, j]
        for j, c in enumerate(QUAT_COMPONENTS):
            out[f"{name}_quat_{c}"] = track.quat[:, j]
    return out


def _ee_columns(prefix: str, pos: np.ndarray, quat: np.ndarray, force: np.ndarray | None,
                torque: np.ndarray | None) -> dict[str, np.ndarray]:
    """The columns ``<prefix>_pos_x`` ... of one end effector's groups present (``prefix`` ``ee`` or ``<arm>_ee``)."""
    out: dict[str, np.ndarray] = {}
    for name, arr, comps in (("pos", pos, AXES), ("quat", quat, QUAT_COMPONENTS), ("force", force, AXES),
                             ("torque", torque, AXES)):
        if arr is None:
            continue
        for j, c in enumerate(comps):
            out[f"{prefix}_{name}_{c}"] = arr[:, j]
    return out


def _groups_from_columns(did: str, columns: Mapping[str, np.ndarray], groups: Any,
                         fields: Callable[[str], list[str]], where: str) -> tuple[str, ...]:
    """The variable groups of one end effector's columns: ``groups`` checked against them, or inferred (None).

    ``fields(group)`` are the group's columns; ``where`` names the metadata entry in errors.
    """
    if groups is None:
        groups = ["pose"] + [g for g in VARIABLE_GROUPS[1:] if any(c in columns for c in fields(g))]
    else:
        for g in VARIABLE_GROUPS[1:]:
            extra = [c for c in fields(g) if c in columns]
            if g not in groups and extra:
                raise InputError(did, f"column '{extra[0]}' of variable group '{g}' is present, but the"
                                      f" metadata's {where} {list(groups)} leave the group out")
    try:
        return check_groups(tuple(groups))
    except ValueError as exc:
        raise InputError(did, str(exc)) from None


def _require_columns(did: str, columns: Mapping[str, np.ndarray], wanted: list[str],
                     fields: Callable[[str], list[str]]) -> None:
    """InputError naming the first of ``wanted`` missing from ``columns`` (and its group's rule)."""
    for col in wanted:
        if col not in columns:
            group = next((g for g in VARIABLE_GROUPS if col in fields(g)), None)
            what = (f" (variable group '{group}' is all of {', '.join(fields(group))} or none of them)"
                    if group in ("force", "torque") else "")
            raise InputError(did, f"missing column '{col}' of the demonstration data contract{what}")


def _stack(columns: Mapping[str, np.ndarray], prefix: str, comps: tuple[str, ...]) -> np.ndarray:
    return np.column_stack([np.asarray(columns[f"{prefix}_{c}"], dtype=np.float64) for c in comps])


@dataclass(frozen=True, eq=False)
class ObjectTrack:
    """Pose of one tracked object over a demonstration.

    Attributes
    ----------
    pos : ndarray, shape (n, 3)
        Object frame origin, metres, base frame.
    quat : ndarray, shape (n, 4)
        Object frame orientation ``(w, x, y, z)``, base frame.
    """

    pos: np.ndarray
    quat: np.ndarray


class _OnClock:
    """What a demonstration of either kind (:class:`Demo`, :class:`MultiArmDemo`) offers about its clock
    ``t`` (s, uniform, from 0) and its tracked ``objects``."""

    t: np.ndarray
    objects: Mapping[str, ObjectTrack]

    @property
    def n_steps(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])

    @property
    def rate_hz(self) -> float:
        """Sample rate, Hz (from the median sample spacing)."""
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(self.objects)


@dataclass(frozen=True, eq=False)
class Demo(_OnClock):
    """One demonstration on a uniform clock (the demonstration data contract).

    Attributes
    ----------
    demo_id : str
        The recording's file stem; unique within a dataset.
    t : ndarray, shape (n,)
        Seconds from the first sample, uniform spacing ``1 / rate_hz``.
    ee_pos : ndarray, shape (n, 3)
        End-effector position, metres, base frame.
    ee_quat : ndarray, shape (n, 4)
        End-effector orientation ``(w, x, y, z)``, base frame.
    ee_force : ndarray, shape (n, 3), or None
        Force at the end effector, newtons, base frame; None in a position-only recording.
    ee_torque : ndarray, shape (n, 3), or None
        Torque at the end effector (about the sensor origin), newton-metres, base frame; None
        when the recording has no torque (position-only or force-only). Needs ``ee_force``.
    objects : Mapping[str, ObjectTrack]
        Tracked objects by name, in configuration order.
    meta : Mapping[str, Any]
        Provenance (source file and hash, topics, rates, gaps filled, ingest config ...);
        plain JSON values only.

    Arrays are validated (shape, finiteness, unit quaternions) and stored as C-contiguous
    float64. They stay writeable (scipy's rotation kernels reject read-only buffers); stages
    never modify a record they were given.
    """

    demo_id: str
    t: np.ndarray
    ee_pos: np.ndarray
    ee_quat: np.ndarray
    ee_force: np.ndarray | None
    ee_torque: np.ndarray | None
    objects: Mapping[str, ObjectTrack] = field(default_factory=dict)
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        did = self.demo_id
        t = _checked_clock(did, self.t)
        n = t.shape[0]
        set_ = object.__setattr__
        set_(self, "t", t)
        pos, quat, force, torque = _checked_ee("ee", did, n, self.ee_pos, self.ee_quat, self.ee_force, self.ee_torque)
        for name, value in (("ee_pos", pos), ("ee_quat", quat), ("ee_force", force), ("ee_torque", torque)):
            set_(self, name, value)
        set_(self, "objects", _checked_objects(did, n, self.objects))
        set_(self, "meta", MappingProxyType(dict(self.meta)))

    @property
    def has_force(self) -> bool:
        """Whether the recording has the force group (``ee_force`` is an array, not None)."""
        return self.ee_force is not None

    @property
    def has_torque(self) -> bool:
        """Whether the recording has the torque group (``ee_torque`` is an array, not None)."""
        return self.ee_torque is not None

    @property
    def variable_groups(self) -> tuple[str, ...]:
        """The contract's variable groups present, in canonical order: ``("pose",)``,
        ``("pose", "force")`` or ``("pose", "force", "torque")``."""
        return present_groups(self.has_force, self.has_torque)

    def columns(self) -> dict[str, np.ndarray]:
        """The contract columns of the groups present, in canonical order, as 1-D arrays."""
        return {"t": self.t, **_ee_columns("ee", self.ee_pos, self.ee_quat, self.ee_force, self.ee_torque),
                **_object_columns(self.objects)}

    @classmethod
    def from_columns(cls, demo_id: str, columns: Mapping[str, np.ndarray],
                     object_names: tuple[str, ...] | list[str],
                     meta: Mapping[str, Any] | None = None,
                     groups: tuple[str, ...] | list[str] | None = None) -> "Demo":
        """Build a demo from contract columns (the inverse of :meth:`columns`).

        ``groups`` are the variable groups the columns must hold (e.g. from the file's
        metadata); ``None`` infers them: an optional group (force, torque) is present when
        any of its columns is, and must then be complete.

        Raises :class:`InputError` naming the first missing column, a column of a group that
        ``groups`` says is absent, or a torque group without force.
        """
        groups = _groups_from_columns(demo_id, columns, groups, group_fields, "variable_groups")
        _require_columns(demo_id, columns, contract_fields(tuple(object_names), groups), group_fields)
        return cls(
            demo_id=demo_id,
            t=np.asarray(columns["t"], dtype=np.float64),
            ee_pos=_stack(columns, "ee_pos", AXES),
            ee_quat=_stack(columns, "ee_quat", QUAT_COMPONENTS),
            ee_force=_stack(columns, "ee_force", AXES) if "force" in groups else None,
            ee_torque=_stack(columns, "ee_torque", AXES) if "torque" in groups else None,
            objects=_objects_from_columns(columns, object_names),
            meta=dict(meta or {}),
        )


def _objects_from_columns(columns: Mapping[str, np.ndarray], object_names: Any) -> dict[str, "ObjectTrack"]:
    return {name: ObjectTrack(pos=_stack(columns, f"{name}_pos", AXES), quat=_stack(columns, f"{name}_quat", QUAT_COMPONENTS))
            for name in object_names}


class _DemoCollection:
    """What a data set of demonstrations offers whatever its kind (:class:`DemoSet`, :class:`MultiArmDemoSet`):
    ``len``, iteration and lookup by ``demo_id`` over ``demos`` (sorted by id), and the properties every demo
    shares."""

    demos: tuple
    source: str | None

    def _sorted_checked(self) -> tuple:
        """``demos`` sorted by id, after the checks every kind shares: not empty, unique ids, the same
        tracked objects and the same rate (:class:`InputError` naming the first demo that differs)."""
        where = self.source
        demos = tuple(sorted(self.demos, key=lambda d: d.demo_id))
        if not demos:
            raise InputError(where, "dataset is empty (expected at least one demonstration)")
        ids = [d.demo_id for d in demos]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise InputError(where, f"demo_id {dup[0]!r} appears more than once")
        first = demos[0]
        for d in demos[1:]:
            if set(d.object_names) != set(first.object_names):
                raise InputError(where, f"demo {d.demo_id!r} tracks objects {list(d.object_names)}, "
                                        f"but {first.demo_id!r} tracks {list(first.object_names)}")
            if abs(d.rate_hz - first.rate_hz) > 1e-6 * first.rate_hz:
                raise InputError(where, f"demo {d.demo_id!r} is sampled at {d.rate_hz:.6g} Hz, "
                                        f"but {first.demo_id!r} at {first.rate_hz:.6g} Hz")
        return demos

    def __len__(self) -> int:
        return len(self.demos)

    def __iter__(self) -> Iterator:
        return iter(self.demos)

    def __getitem__(self, demo_id: str):
        for d in self.demos:
            if d.demo_id == demo_id:
                return d
        raise KeyError(demo_id)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(d.demo_id for d in self.demos)

    @property
    def object_names(self) -> tuple[str, ...]:
        return self.demos[0].object_names

    @property
    def rate_hz(self) -> float:
        return self.demos[0].rate_hz


@dataclass(frozen=True, eq=False)
class DemoSet(_DemoCollection):
    """The demonstrations of one task: same objects, same rate, same variable groups, unique ids.

    Demos are kept sorted by ``demo_id`` so that every stage sees them in the same order.
    """

    demos: tuple[Demo, ...]
    source: str | None = None

    def __post_init__(self) -> None:
        demos = self._sorted_checked()
        for d in demos[1:]:
            if d.variable_groups != demos[0].variable_groups:
                raise InputError(self.source, f"demo {d.demo_id!r} has variable groups {list(d.variable_groups)}, "
                                              f"but {demos[0].demo_id!r} has {list(demos[0].variable_groups)} (every "
                                              f"demo of a dataset must have the same; see [ingest.ee] force/torque)")
        object.__setattr__(self, "demos", demos)


    @property
    def variable_groups(self) -> tuple[str, ...]:
        """The variable groups every demo has (see :attr:`Demo.variable_groups`)."""
        return self.demos[0].variable_groups

    @property
    def has_force(self) -> bool:
        return self.demos[0].has_force

    @property
    def has_torque(self) -> bool:
        return self.demos[0].has_torque


# Metadata keys whose value in a multi-arm demo is per arm (``{arm: value}``) and, in a single-arm view
# (:meth:`MultiArmDemo.arm`), that arm's value: the tool centre point and the frame the wrench was recorded in.
PER_ARM_META = ("tcp", "wrench_frame_recorded")
_RESERVED_ARM_NAMES = ("ee", "base", "t")


@dataclass(frozen=True, eq=False)
class ArmTrack:
    """One arm's end effector over a multi-arm demonstration (the arrays of a :class:`Demo`'s EE).

    Attributes
    ----------
    pos : ndarray, shape (n, 3)
        End-effector position, metres, base frame.
    quat : ndarray, shape (n, 4)
        End-effector orientation ``(w, x, y, z)``, base frame.
    force : ndarray, shape (n, 3), or None
        Force at the end effector, newtons, base frame; None when the arm has no force sensor.
    torque : ndarray, shape (n, 3), or None
        Torque about the sensor origin, newton-metres, base frame; None without torque. Needs ``force``.

    The arrays are validated (shapes, finiteness, unit quaternions, torque needs force) by the
    :class:`MultiArmDemo` that holds the track, with errors naming ``<arm>_ee_pos`` etc.
    """

    pos: np.ndarray
    quat: np.ndarray
    force: np.ndarray | None = None
    torque: np.ndarray | None = None

    @property
    def has_force(self) -> bool:
        return self.force is not None

    @property
    def has_torque(self) -> bool:
        return self.torque is not None

    @property
    def variable_groups(self) -> tuple[str, ...]:
        """This arm's variable groups, in canonical order (see :attr:`Demo.variable_groups`)."""
        return present_groups(self.has_force, self.has_torque)


@dataclass(frozen=True, eq=False)
class MultiArmDemo(_OnClock):
    """One demonstration of a multi-arm (e.g. bimanual) task on a uniform clock.

    Attributes
    ----------
    demo_id : str
        The recording's file stem; unique within a dataset.
    t : ndarray, shape (n,)
        Seconds from the first sample, uniform spacing ``1 / rate_hz``.
    arms : Mapping[str, ArmTrack]
        Every arm's end effector by arm name, in configuration order (``[ingest.arms.<name>]``); at least 2.
        Each arm has its own variable groups (one may have a force sensor, the other not).
    objects : Mapping[str, ObjectTrack]
        Tracked objects shared by the arms, by name, in configuration order.
    meta : Mapping[str, Any]
        Provenance, as for :class:`Demo`; the keys of :data:`PER_ARM_META` hold ``{arm: value}``.

    Arm names are lower-case identifiers, not ``ee``/``base``/``t``, and not an object's name; the on-disk
    columns are ``<arm>_ee_pos_x`` ... (:meth:`columns`). The stages work on one arm at a time through
    :meth:`arm`, a :class:`Demo` view.
    """

    demo_id: str
    t: np.ndarray
    arms: Mapping[str, ArmTrack]
    objects: Mapping[str, ObjectTrack] = field(default_factory=dict)
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        did = self.demo_id
        t = _checked_clock(did, self.t)
        n = t.shape[0]
        set_ = object.__setattr__
        set_(self, "t", t)
        if len(self.arms) < 2:
            raise InputError(did, f"arms: expected at least 2 arms (one arm is a Demo), got {list(self.arms)}")
        arms = {}
        for name, track in self.arms.items():
            if not isinstance(name, str) or not re.match(r"^[a-z][a-z0-9_]*$", name) or name in _RESERVED_ARM_NAMES:
                raise InputError(did, f"arms: arm names must be lower-case letters, digits and '_' and not one of"
                                      f" {list(_RESERVED_ARM_NAMES)}, got {name!r}")
            if name in self.objects:
                raise InputError(did, f"arms: arm {name!r} has the name of a tracked object")
            clash = next((o for o in self.objects if o == f"{name}_ee" or o.startswith(f"{name}_ee_")), None)
            if clash is not None:
                raise InputError(did, f"objects: object {clash!r} would collide with the columns of arm {name!r}")
            arms[name] = ArmTrack(*_checked_ee(f"{name}_ee", did, n, track.pos, track.quat, track.force, track.torque))
        set_(self, "arms", MappingProxyType(arms))
        set_(self, "objects", _checked_objects(did, n, self.objects))
        set_(self, "meta", MappingProxyType(dict(self.meta)))


    @property
    def arm_names(self) -> tuple[str, ...]:
        return tuple(self.arms)


    @property
    def variable_groups(self) -> Mapping[str, tuple[str, ...]]:
        """Per arm, its variable groups, e.g. ``{"right": ("pose", "force"), "left": ("pose",)}``."""
        return MappingProxyType({name: track.variable_groups for name, track in self.arms.items()})

    def columns(self) -> dict[str, np.ndarray]:
        """The contract columns (:func:`multiarm_contract_fields`), as 1-D arrays: ``t``, every arm's groups
        present (``<arm>_ee_pos_x`` ... ``<arm>_ee_torque_z``), then the objects'."""
        out: dict[str, np.ndarray] = {"t": self.t}
        for name, tr in self.arms.items():
            out.update(_ee_columns(f"{name}_ee", tr.pos, tr.quat, tr.force, tr.torque))
        out.update(_object_columns(self.objects))
        return out

    @classmethod
    def from_columns(cls, demo_id: str, columns: Mapping[str, np.ndarray],
                     arm_names: tuple[str, ...] | list[str], object_names: tuple[str, ...] | list[str],
                     meta: Mapping[str, Any] | None = None,
                     groups: Mapping[str, tuple[str, ...] | list[str]] | None = None) -> "MultiArmDemo":
        """Build a demo from its contract columns (the inverse of :meth:`columns`).

        ``groups`` maps each arm to the variable groups its columns must hold (the file's metadata); an
        arm it leaves out (or ``None``) has its groups inferred from the columns, as in
        :meth:`Demo.from_columns`. Raises :class:`InputError` naming the first missing column, a column
        of a group the metadata leaves out, or a torque group without force.
        """
        _require_columns(demo_id, columns, ["t"], group_fields)
        arms = {}
        for arm in arm_names:
            fields = functools.partial(arm_group_fields, arm)
            arm_groups = _groups_from_columns(demo_id, columns, (groups or {}).get(arm), fields,
                                              f"variable_groups of arm {arm!r}")
            _require_columns(demo_id, columns, [c for g in arm_groups for c in fields(g)], fields)
            p = f"{arm}_ee"
            arms[arm] = ArmTrack(pos=_stack(columns, f"{p}_pos", AXES), quat=_stack(columns, f"{p}_quat", QUAT_COMPONENTS),
                                 force=_stack(columns, f"{p}_force", AXES) if "force" in arm_groups else None,
                                 torque=_stack(columns, f"{p}_torque", AXES) if "torque" in arm_groups else None)
        _require_columns(demo_id, columns, object_fields(object_names), group_fields)
        return cls(demo_id=demo_id, t=np.asarray(columns["t"], dtype=np.float64), arms=arms,
                   objects=_objects_from_columns(columns, object_names), meta=dict(meta or {}))

    def arm(self, name: str, with_other_arms: bool = True) -> Demo:
        """A single-arm view of this demonstration: arm ``name`` as the end effector.

        The view has the shared objects and, with ``with_other_arms``, every other arm's end-effector pose
        as an object track named after that arm (after the shared objects, in arm order), so that a
        constraint relative to the other hand can be found when no object is tracked. Its meta is this
        demo's, with ``arm`` (the arm's name), ``other_arms`` (the arms added as objects) and the keys of
        :data:`PER_ARM_META` resolved to the arm's value. The arrays are shared, not copied.

        Raises ``KeyError`` naming the known arms for an unknown ``name``.
        """
        if name not in self.arms:
            raise KeyError(f"no arm {name!r} (arms: {', '.join(self.arms)})")
        track = self.arms[name]
        others = [a for a in self.arms if a != name] if with_other_arms else []
        objects = {**self.objects, **{a: ObjectTrack(pos=self.arms[a].pos, quat=self.arms[a].quat) for a in others}}
        meta = dict(self.meta)
        for k in PER_ARM_META:
            if isinstance(meta.get(k), Mapping):
                meta[k] = meta[k].get(name)
        meta.update(arm=name, other_arms=others)
        return Demo(demo_id=self.demo_id, t=self.t, ee_pos=track.pos, ee_quat=track.quat, ee_force=track.force,
                    ee_torque=track.torque, objects=objects, meta=meta)


@dataclass(frozen=True, eq=False)
class MultiArmDemoSet(_DemoCollection):
    """The multi-arm demonstrations of one task: same arms (in the same order), same objects, same rate,
    same variable groups per arm, unique ids; kept sorted by ``demo_id`` (as :class:`DemoSet`)."""

    demos: tuple[MultiArmDemo, ...]
    source: str | None = None

    def __post_init__(self) -> None:
        where = self.source
        demos = self._sorted_checked()
        first = demos[0]
        for d in demos[1:]:
            if d.arm_names != first.arm_names:
                raise InputError(where, f"demo {d.demo_id!r} has arms {list(d.arm_names)}, but {first.demo_id!r}"
                                        f" has {list(first.arm_names)}")
            for arm in first.arm_names:
                if d.variable_groups[arm] != first.variable_groups[arm]:
                    raise InputError(where, f"demo {d.demo_id!r} has variable groups {list(d.variable_groups[arm])}"
                                            f" for arm {arm!r}, but {first.demo_id!r} has"
                                            f" {list(first.variable_groups[arm])} (every demo of a dataset must have"
                                            f" the same; see [ingest.arms.{arm}] force/torque)")
        object.__setattr__(self, "demos", demos)

    @property
    def arm_names(self) -> tuple[str, ...]:
        return self.demos[0].arm_names

    @property
    def variable_groups(self) -> Mapping[str, tuple[str, ...]]:
        """Per arm, the variable groups every demo has for it."""
        return self.demos[0].variable_groups

    def arm(self, name: str, with_other_arms: bool = True) -> DemoSet:
        """Every demo's single-arm view (:meth:`MultiArmDemo.arm`) as a :class:`DemoSet`."""
        return DemoSet(tuple(d.arm(name, with_other_arms) for d in self.demos), source=self.source)


@dataclass(frozen=True, eq=False)
class Alignment:
    """Demonstrations on a common clock, and how each maps back to its own clock.

    Attributes
    ----------
    aligned : DemoSet or MultiArmDemoSet
        Every demo resampled onto the reference clock: all have ``n_steps == T``
        and ``t = k / rate_hz``. Several arms: every arm along its demo's one warping
        (:meth:`arm` gives one arm's view).
    index_maps : Mapping[str, ndarray]
        Per demo id, shape (T,): the demo's own (fractional) sample index at each aligned sample.
    reference : str
        The reference demo id, or ``"dba"``.
    distances : Mapping[str, float]
        DTW distance of each demo to the reference (standardised, decimated features).
    options : AlignConfig
    rate_hz : float
    anchors : Mapping[str, tuple[int, int]]
        Per demo id, its first contact onset and last release (own samples) that were matched
        across demos; empty when the alignment was not anchored.
    """

    aligned: DemoSet | MultiArmDemoSet
    index_maps: Mapping[str, np.ndarray]
    reference: str
    distances: Mapping[str, float]
    options: AlignConfig
    rate_hz: float = field(default=100.0)
    anchors: Mapping[str, tuple[int, int]] = field(default_factory=dict)

    @property
    def n_steps(self) -> int:
        return self.aligned.demos[0].n_steps

    def demo_time(self, demo_id: str, aligned_index: np.ndarray | float) -> np.ndarray:
        """Seconds on demo ``demo_id``'s own clock at (fractional) aligned sample(s)."""
        m = self.index_maps[demo_id]
        return np.interp(aligned_index, np.arange(m.size), m) / self.rate_hz

    @property
    def multi_arm(self) -> bool:
        return isinstance(self.aligned, MultiArmDemoSet)

    @property
    def arm_names(self) -> tuple[str, ...]:
        """The arms of a multi-arm alignment, in order; empty for one arm."""
        return self.aligned.arm_names if self.multi_arm else ()

    def arm(self, name: str, with_other_arms: bool = True) -> "Alignment":
        """One arm's view of a multi-arm alignment: the same warping maps and reference, its aligned demos
        :meth:`MultiArmDemoSet.arm` (``ValueError`` on a single-arm alignment, ``KeyError`` on an unknown arm)."""
        if not self.multi_arm:
            raise ValueError("a single-arm alignment has no arm views")
        return Alignment(aligned=self.aligned.arm(name, with_other_arms), index_maps=self.index_maps,
                         reference=self.reference, distances=self.distances, options=self.options,
                         rate_hz=self.rate_hz, anchors=self.anchors)


@dataclass(frozen=True, eq=False)
class Criteria:
    """Variances and criteria on the aligned clock.

    Arrays are indexed ``[frame, variable, axis, t]`` with ``frames``,
    ``variables`` and axes ``x, y, z`` (of that frame).

    Attributes
    ----------
    t : ndarray, shape (T,), s on the aligned clock
    frames, variables : tuple of str
    var_trial, var_win : ndarray, shape (F, V, 3, T)
        Raw variances, unit² (m², N², ...).
    var_trial_n, var_win_n : ndarray, shape (F, V, 3, T)
        Normalised to [0, 1].
    criterion : ndarray, shape (F, V, 3, T)
        ``var_win_n − var_trial_n`` in [−1, 1].
    significant : ndarray of bool, shape (F, V, 3, T)
    scale : ndarray, shape (V,)
        Normalisation scale per variable, unit².
    noise_var : ndarray, shape (F, V, 3)
        Estimated noise variance per signal, unit².
    noise_trace : ndarray, shape (F, V)
        Estimated noise variance of each variable's 3-vector (the trace), unit²; invariant to a
        constant rotation of the frame (see :func:`lfdpipe.criteria.noise_trace`).
    speed : ndarray, shape (T,), m/s
        Median over the demonstrations of the EE speed (base frame) on the aligned clock.
    window : int
        ω in samples (odd).
    options : CriteriaConfig
    sliding : ndarray, shape (F, 3, T)
        Share of the in-contact EE motion along each axis of each frame.
    force_eligible : ndarray of bool, shape (F, 3, T)
        ``sliding <= options.max_sliding_share``: force may be the variable of interest there.
    rigid_to : tuple of int, length F
        Per frame, the earliest frame it is a constant rigid transform of in every demonstration
        (itself if none; :func:`lfdpipe.frames.rigid_classes`).
    """

    t: np.ndarray
    frames: tuple[str, ...]
    variables: tuple[str, ...]
    var_trial: np.ndarray
    var_win: np.ndarray
    var_trial_n: np.ndarray
    var_win_n: np.ndarray
    criterion: np.ndarray
    significant: np.ndarray
    scale: np.ndarray
    noise_var: np.ndarray
    window: int
    options: CriteriaConfig
    sliding: np.ndarray
    force_eligible: np.ndarray
    noise_trace: np.ndarray | None = None
    speed: np.ndarray | None = None
    rigid_to: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.rigid_to is None:  # artifacts written before attachments were detected: none known
            object.__setattr__(self, "rigid_to", tuple(range(len(self.frames))))
        if self.noise_trace is None:  # artifacts written before the trace existed: the per-axis sum
            object.__setattr__(self, "noise_trace", np.asarray(self.noise_var).sum(axis=-1))
        if self.speed is None:  # no speed recorded: none known (no rest points)
            object.__setattr__(self, "speed", np.zeros(np.asarray(self.t).size))

    def index(self, frame: str, variable: str, axis: str) -> tuple[int, int, int]:
        return self.frames.index(frame), self.variables.index(variable), AXES.index(axis)

    def series(self, name: str, frame: str, variable: str, axis: str) -> np.ndarray:
        """One time series, e.g. ``series("criterion", "grater", "force", "z")``, shape (T,)."""
        f, v, a = self.index(frame, variable, axis)
        return getattr(self, name)[f, v, a]

    @property
    def rate_hz(self) -> float:
        return float(1.0 / np.median(np.diff(self.t)))


@dataclass(frozen=True)
class State:
    """One state of the task on the aligned clock.

    ``start_index`` inclusive, ``end_index`` exclusive (aligned samples); ``start``
    and ``end`` in aligned seconds; ``variables`` and ``lam`` per axis ``x, y, z``
    of ``frame``.
    """

    index: int
    start_index: int
    end_index: int
    start: float
    end: float
    frame: str
    variables: Mapping[str, str]
    lam: Mapping[str, float]

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "start": self.start, "end": self.end, "start_index": self.start_index,
                "end_index": self.end_index, "frame": self.frame, "variables": dict(self.variables),
                "lambda": dict(self.lam)}


def _default_segment_options() -> SegmentConfig:
    from lfdpipe.config import SegmentConfig

    return SegmentConfig()


@dataclass(frozen=True, eq=False)
class Segmentation:
    """The states, and the per-sample decisions they came from.

    Attributes
    ----------
    frames : tuple of str
    states : tuple of State
    frame_label : ndarray of int, shape (T,)
        Voted frame (index into ``frames``) per aligned sample.
    variable_label : ndarray of int, shape (3, T)
        Voted variable (index into ``variables``) per axis of the voted frame.
    variables : tuple of str
    options : SegmentConfig
    demo_boundaries_s : mapping of str to tuple of float
        Per demonstration id, its segmentation points (the interior state changes) in its own
        seconds; empty until mapped through the alignment (``segment.demo_boundaries``).
    method : str
        The ``[segment] method`` that cut the task (``"variance"``, ``"bphmm"``, ``"hmm"``,
        ``"changepoint"``).
    demo_sequences : mapping of str to tuple of (float, int)
        For the methods other than ``variance``: per demonstration, its shared-label sequence run-length
        encoded, ``((start_s, label), ...)`` in its own seconds (equal labels are the same primitive
        in every demo). Empty for ``variance`` (its states are its labels).
    n_labels : int
        The number of distinct shared labels (0 for ``variance``).
    """

    frames: tuple[str, ...]
    variables: tuple[str, ...]
    states: tuple[State, ...]
    frame_label: np.ndarray
    variable_label: np.ndarray
    options: SegmentConfig = field(default_factory=_default_segment_options)
    demo_boundaries_s: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    method: str = "variance"
    demo_sequences: Mapping[str, tuple[tuple[float, int], ...]] = field(default_factory=dict)
    n_labels: int = 0

    @property
    def boundaries(self) -> list[int]:
        """Interior state changes, aligned sample indices."""
        return [s.start_index for s in self.states[1:]]


NO_ARM = -1  # ``Dominance.dominant``: no arm dominates at that sample


@dataclass(frozen=True, eq=False)
class Dominance:
    """Which arm dominates, per variable and aligned sample (:func:`lfdpipe.dominance.arm_dominance`).

    Arrays are indexed ``[arm, variable, t]`` or ``[variable, t]`` with ``arms`` and
    ``variables``; every arm's criteria are on the one shared aligned clock ``t``.

    Attributes
    ----------
    t : ndarray, shape (T,), s on the shared aligned clock
    arms : tuple of str
        Arm names, in the order given (``dominant`` indexes them).
    variables : tuple of str
        Among :data:`DOMINANCE_VARIABLES` (``"position"``, ``"force"``): those every arm has.
    score : ndarray, shape (A, V, T)
        Each arm's evidence for the variable, dimensionless in [−1, 1]: the best over the
        considered frames of the variable's 3-vector criterion on the arms' shared scale
        (``lfdpipe.dominance``); NaN where the variable changes beyond noise in none of them.
    raw : ndarray of int, shape (V, T)
        The per-sample decision before smoothing: an arm index, or :data:`NO_ARM`.
    dominant : ndarray of int, shape (V, T)
        The decision after the vote window and the minimum duration: an arm index, or
        :data:`NO_ARM` (neither dominates).
    margin : ndarray, shape (V, T)
        Per sample, the best arm's floored score minus the runner-up's, ≥ 0, same units as
        ``score`` (0 where all arms are at or below the floor).
    options : Mapping[str, Any]
        The :class:`lfdpipe.config.DominanceConfig` used, as plain values.
    """

    t: np.ndarray
    arms: tuple[str, ...]
    variables: tuple[str, ...]
    score: np.ndarray
    raw: np.ndarray
    dominant: np.ndarray
    margin: np.ndarray
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        A, V, T = len(self.arms), len(self.variables), np.asarray(self.t).size
        set_ = object.__setattr__
        set_(self, "t", np.asarray(self.t, dtype=np.float64))
        set_(self, "arms", tuple(self.arms))
        set_(self, "variables", tuple(self.variables))
        for name, shape, dtype in (("score", (A, V, T), np.float64), ("raw", (V, T), np.int64),
                                   ("dominant", (V, T), np.int64), ("margin", (V, T), np.float64)):
            arr = np.asarray(getattr(self, name), dtype=dtype)
            if arr.shape != shape:
                raise ValueError(f"Dominance.{name}: expected shape {shape}, got {arr.shape}")
            set_(self, name, arr)
        for name in ("raw", "dominant"):
            arr = getattr(self, name)
            if arr.size and (arr.min() < NO_ARM or arr.max() >= A):
                raise ValueError(f"Dominance.{name}: values must be {NO_ARM} (none) or an arm index < {A}")
        set_(self, "options", MappingProxyType(dict(self.options)))

    def series(self, variable: str) -> np.ndarray:
        """The decided arm index per sample for ``variable`` (:data:`NO_ARM` for none), shape (T,)."""
        return self.dominant[self.variables.index(variable)]

    def dominant_names(self, variable: str) -> list[str | None]:
        """Per sample, the dominant arm's name for ``variable``, or None."""
        return [None if k == NO_ARM else self.arms[k] for k in self.series(variable).tolist()]

    def to_columns(self) -> dict[str, np.ndarray]:
        """The long table form: one row per (variable, t); columns ``variable, t, raw, dominant, margin``
        and ``score_<arm>`` per arm (NaN: no significant evidence). Arm indices as in ``arms``."""
        V, T = self.dominant.shape
        cols: dict[str, np.ndarray] = {
            "variable": np.repeat(np.array(self.variables, dtype=object), T),
            "t": np.tile(self.t, V),
            "raw": self.raw.reshape(-1),
            "dominant": self.dominant.reshape(-1),
            "margin": self.margin.reshape(-1),
        }
        for a, arm in enumerate(self.arms):
            cols[f"score_{arm}"] = self.score[a].reshape(-1)
        return cols

    def metadata(self) -> dict[str, Any]:
        """What the long table does not hold: schema, arms, variables, options (plain JSON values)."""
        return {"schema": DOMINANCE_SCHEMA, "arms": list(self.arms), "variables": list(self.variables),
                "options": dict(self.options)}

    @classmethod
    def from_columns(cls, columns: Mapping[str, np.ndarray], metadata: Mapping[str, Any]) -> "Dominance":
        """The inverse of :meth:`to_columns` and :meth:`metadata`; ``ValueError`` on another schema."""
        if metadata.get("schema") != DOMINANCE_SCHEMA:
            raise ValueError(f"metadata schema is {metadata.get('schema')!r}, expected {DOMINANCE_SCHEMA!r}")
        arms, variables = tuple(metadata["arms"]), tuple(metadata["variables"])
        V = len(variables)
        T = np.asarray(columns["t"]).size // max(V, 1)
        shape = (V, T)
        return cls(t=np.asarray(columns["t"], dtype=np.float64)[:T].copy(), arms=arms, variables=variables,
                   score=np.stack([np.asarray(columns[f"score_{a}"], dtype=np.float64).reshape(shape) for a in arms]),
                   raw=np.asarray(columns["raw"]).reshape(shape), dominant=np.asarray(columns["dominant"]).reshape(shape),
                   margin=np.asarray(columns["margin"], dtype=np.float64).reshape(shape),
                   options=dict(metadata.get("options", {})))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON form (lists; a NaN score is ``None``), read back by :meth:`from_dict`."""
        score = [[[None if not np.isfinite(v) else float(v) for v in row] for row in arm] for arm in self.score]
        return {**self.metadata(), "t": self.t.tolist(), "score": score, "raw": self.raw.tolist(),
                "dominant": self.dominant.tolist(), "margin": self.margin.tolist()}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> "Dominance":
        """The inverse of :meth:`to_dict`; ``ValueError`` on another schema."""
        if doc.get("schema") != DOMINANCE_SCHEMA:
            raise ValueError(f"schema is {doc.get('schema')!r}, expected {DOMINANCE_SCHEMA!r}")
        score = np.array([[[np.nan if v is None else v for v in row] for row in arm] for arm in doc["score"]],
                         dtype=np.float64).reshape(len(doc["arms"]), len(doc["variables"]), len(doc["t"]))
        return cls(t=np.asarray(doc["t"], dtype=np.float64), arms=tuple(doc["arms"]),
                   variables=tuple(doc["variables"]), score=score,
                   raw=np.asarray(doc["raw"], dtype=np.int64).reshape(len(doc["variables"]), -1),
                   dominant=np.asarray(doc["dominant"], dtype=np.int64).reshape(len(doc["variables"]), -1),
                   margin=np.asarray(doc["margin"], dtype=np.float64).reshape(len(doc["variables"]), -1),
                   options=dict(doc.get("options", {})))


@dataclass(frozen=True)
class StateRoles:
    """Each arm's role in one state, per variable (:func:`lfdpipe.dominance.state_roles`).

    ``start_index`` inclusive, ``end_index`` exclusive (shared aligned samples). ``roles[arm][variable]``
    is one of :data:`ROLES`: ``"active"`` (the arm that dominates the variable over the state),
    ``"passive"`` (another arm, while one is active), ``"independent"`` (no arm dominates: each arm
    is encoded on its own). ``dominant[variable]`` names the active arm or is None; ``share[variable]``
    is the share of the state's samples on which that arm dominates (of the most dominant arm when
    none qualifies), in [0, 1]. ``leader`` is the state's active arm overall: the one arm that is
    active in some variable and passive in none (None when no arm is, e.g. one arm leads in
    position and the other in force, or no arm dominates anything); the other arms are then the
    passive ones whose force and stiffness follow the leader's force.
    """

    index: int
    start_index: int
    end_index: int
    roles: Mapping[str, Mapping[str, str]]
    dominant: Mapping[str, str | None]
    share: Mapping[str, float]
    leader: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "start_index": self.start_index, "end_index": self.end_index,
                "roles": {a: dict(r) for a, r in self.roles.items()}, "dominant": dict(self.dominant),
                "share": dict(self.share), "leader": self.leader}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> "StateRoles":
        return cls(index=int(doc["index"]), start_index=int(doc["start_index"]), end_index=int(doc["end_index"]),
                   roles={a: dict(r) for a, r in doc["roles"].items()}, dominant=dict(doc["dominant"]),
                   share={k: float(v) for k, v in doc["share"].items()}, leader=doc.get("leader"))
