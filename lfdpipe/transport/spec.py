"""The joint-transport FSM spec (``lfdpipe.transport/1``): what the robot carrier executes.

Agravante et al. (ICRA 2014, annex of the reference document) split the robot's 6 DOF of its grip
(control frame ``cf``) into three groups, all fed to one admittance controller (eq. 1):

- x, y, φ_z: a finite-state machine of constant-velocity **motion primitives** (Bussy et al. 2012)
  whose transitions are **haptic cues** (the partner pulls or pushes the table);
- z, φ_x: a vision PD (eq. 11) that keeps the ball at a goal point of the table;
- φ_y: compliant (φ_y,d = 0).

This module holds the spec of all three as plain, versioned JSON (``lfdpipe/transport/transport.schema.json``,
generated from these dataclasses by :mod:`lfdpipe.transport.schema`).

Frames and sign convention (the paper's, stated here once)
----------------------------------------------------------
The **walking frame** is the robot's grip frame at the start, levelled: x from the robot towards the
partner along the table's long axis, z up, y = z × x (to the robot's left). The **table frame** ``t`` has its
origin at the centre of the table top, the same axes when the table is level. Velocities of the states are
in the walking frame (m/s, m/s, rad/s). φ_x is the roll about x (right-handed: φ_x > 0 lifts the table's
+y edge), z is the height of the robot's grip. Then, for a ball at ``(x, y)`` in the table frame,
``m ẍ = m g z_r / l_t`` (eq. 5; z_r the robot's end height above the partner's) and ``m ÿ = -m g φ_x``
(eq. 6), exactly as in the paper, so eq. 10 reads as printed: **K_p,x > 0, K_d,x > 0, K_p,y < 0,
K_d,y < 0** (index x: the gains of z from the ball's x; index y: the gains of φ_x from the ball's y).
:meth:`TransportSpec.from_dict` (and so :func:`load_spec`) refuses gains that violate it.

The interaction wrench of the cues is the wrench the partner exerts on the robot through the table,
measured at the robot's grip, in the walking frame, minus its value at the start (the F/T sensor is tared
with the table held level and at rest, so the carried weight is not a cue): the partner pulling the table
away from the robot gives ``fx > 0``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from lfdpipe.errors import InputError
from lfdpipe.fsm.spec import Provenance, build, doc

__all__ = ["AXES", "CUE_COMPONENTS", "PRIMITIVES", "TRANSPORT_SCHEMA", "Admittance", "HapticCue",
           "PrimitiveState", "TransportSpec", "Transition", "Velocity", "VisionGains", "eq10_violations",
           "load_spec", "save_spec"]

TRANSPORT_SCHEMA = "lfdpipe.transport/1"
#: Order of the 6 DOF of every 6-vector (admittance parameters, poses, wrenches).
AXES = ("x", "y", "z", "phi_x", "phi_y", "phi_z")
#: The named components of the interaction wrench a cue may threshold (N for f*, N·m for t*).
CUE_COMPONENTS = ("fx", "fy", "fz", "tx", "ty", "tz")
#: The motion primitives of Bussy et al.: held (stop, constant) or ramps of ``duration_s`` (accelerate, decelerate).
PRIMITIVES = ("stop", "accelerate", "constant", "decelerate")

Primitive = Literal["stop", "accelerate", "constant", "decelerate"]
Component = Literal["fx", "fy", "fz", "tx", "ty", "tz"]


@dataclass(frozen=True)
class Velocity:
    """A velocity of the robot's grip in the walking frame."""

    x: float = doc("Forward velocity (towards the partner), m/s.")
    y: float = doc("Lateral velocity (to the robot's left), m/s.")
    phi_z: float = doc("Turning rate about the vertical, rad/s (counter-clockwise seen from above).")

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.phi_z)


@dataclass(frozen=True)
class PrimitiveState:
    """One motion primitive: the reference velocity of x, y, φ_z while the state is active."""

    name: str = doc("Unique state name.", minLength=1)
    primitive: Primitive = doc("stop and constant hold `velocity` until a cue; accelerate and decelerate ramp "
                               "linearly from the velocity on entry to `velocity` over `duration_s`.")
    velocity: Velocity = doc("The velocity held (stop, constant) or reached at the end of the ramp (accelerate, "
                             "decelerate), walking frame; a stop state's velocity is zero.")
    duration_s: float | None = doc("Ramp time of accelerate/decelerate, s (> 0); null for stop and constant.")


@dataclass(frozen=True)
class HapticCue:
    """A threshold on one component of the interaction wrench, held for a time."""

    component: Component = doc("Component of the tared interaction wrench at the robot's grip, walking frame "
                               "(fx, fy, fz in N; tx, ty, tz in N·m).")
    direction: Literal["positive", "negative"] = doc("positive: the component exceeds +threshold; negative: it "
                                                     "falls below -threshold.")
    threshold: float = doc("Magnitude of the threshold, N or N·m (> 0).", exclusiveMinimum=0)
    hold_s: float = doc("The condition must hold continuously this long, s (>= 0).", minimum=0)


@dataclass(frozen=True)
class Transition:
    """An edge of the FSM: taken on its cue, or when the source's ramp is done (cue null)."""

    source: str = doc("Name of the source state.")
    target: str = doc("Name of the target state.")
    cue: HapticCue | None = doc("The haptic cue that fires the transition; null: fires when the source state's "
                                "`duration_s` has elapsed (the end of an accelerate/decelerate ramp).")


@dataclass(frozen=True)
class Admittance:
    """The virtual mass-spring-damper of eq. 1, diagonal, per DOF in the order x, y, z, φ_x, φ_y, φ_z."""

    mass: list[float] = doc("M, shape (6,): kg for x, y, z; kg·m² for φ_x, φ_y, φ_z; > 0.", minItems=6, maxItems=6)
    damping: list[float] = doc("B, shape (6,): N·s/m; N·m·s/rad; > 0.", minItems=6, maxItems=6)
    stiffness: list[float] = doc("K, shape (6,): N/m; N·m/rad; >= 0 (0: pure damper, the DOF follows the force).",
                                 minItems=6, maxItems=6)


@dataclass(frozen=True)
class VisionGains:
    """The PD of eq. 11 from the ball's position in the table frame to the robot's z and φ_x."""

    kp_x: float = doc("K_p,x: z from the ball's x error, m/m; eq. 10 requires > 0.")
    kd_x: float = doc("K_d,x: z from the ball's x velocity, m·s/m = s; eq. 10 requires > 0.")
    kp_y: float = doc("K_p,y: φ_x from the ball's y error, rad/m; eq. 10 requires < 0.")
    kd_y: float = doc("K_d,y: φ_x from the ball's y velocity, rad·s/m; eq. 10 requires < 0.")
    goal_m: list[float] = doc("The ball's goal (x_d, y_d) in the table frame, m, shape (2,).",
                              minItems=2, maxItems=2)


@dataclass(frozen=True)
class TransportSpec:
    """A learned joint-transport skill: the primitive FSM for x, y, φ_z, the admittance, the vision PD."""

    schema: Literal["lfdpipe.transport/1"] = doc("Spec version.")
    task: str = doc("Task name.")
    frame: Literal["walking"] = doc("Frame of the states' velocities and of the cues' wrench: the robot's "
                                    "levelled grip frame, x towards the partner, z up.")
    initial: str = doc("Name of the state the FSM starts in.")
    states: list[PrimitiveState] = doc("The motion primitives.", minItems=1)
    transitions: list[Transition] = doc("Edges; from one state, the first listed whose cue fires is taken.")
    admittance: Admittance = doc("M, B, K of eq. 1.")
    vision: VisionGains = doc("The PD gains of eq. 11 (checked against eq. 10 on load) and the ball goal.")
    provenance: Provenance = doc("What produced the spec (the learner's options, inputs, seed).")

    def __post_init__(self) -> None:
        problems = _problems(self)
        if problems:
            raise ValueError(problems[0])

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Any) -> TransportSpec:
        """Build and check the spec from parsed JSON; ``ValueError`` names the path of a bad field."""
        return build(cls, data, "$")

    def state(self, name: str) -> PrimitiveState:
        """The state called ``name``."""
        return next(s for s in self.states if s.name == name)


def eq10_violations(kp_x: float, kd_x: float, kp_y: float, kd_y: float) -> list[str]:
    """The conditions of eq. 10 (thin-beam closed loop asymptotically stable) that the gains violate.

    Empty when ``K_p,x > 0, K_d,x > 0, K_p,y < 0, K_d,y < 0`` (sign convention: module docstring).
    """
    out = []
    for name, value, positive in (("K_p,x", kp_x, True), ("K_d,x", kd_x, True),
                                  ("K_p,y", kp_y, False), ("K_d,y", kd_y, False)):
        ok = math.isfinite(value) and (value > 0 if positive else value < 0)
        if not ok:
            out.append(f"{name} must be {'> 0' if positive else '< 0'}, got {value}")
    return out


def _problems(spec: TransportSpec) -> list[str]:
    out: list[str] = []
    v = spec.vision
    bad = eq10_violations(v.kp_x, v.kd_x, v.kp_y, v.kd_y)
    if bad:
        out.append("vision gains violate eq. 10 (the thin-beam closed loop of eq. 9 would be unstable): "
                   + "; ".join(bad))
    if len(v.goal_m) != 2 or not all(math.isfinite(g) for g in v.goal_m):
        out.append(f"vision.goal_m: expected 2 finite numbers (m), got {v.goal_m}")
    a = spec.admittance
    for name, values, strict in (("mass", a.mass, True), ("damping", a.damping, True), ("stiffness", a.stiffness, False)):
        if len(values) != 6:
            out.append(f"admittance.{name}: expected 6 values ({', '.join(AXES)}), got {len(values)}")
        elif not all(math.isfinite(x) and (x > 0 if strict else x >= 0) for x in values):
            out.append(f"admittance.{name}: expected {'> 0' if strict else '>= 0'} finite values, got {values}")
    names = [s.name for s in spec.states]
    if len(set(names)) != len(names):
        out.append(f"states: duplicate state name in {names}")
    if spec.initial not in names:
        out.append(f"initial: {spec.initial!r} is not a state (states: {names})")
    for s in spec.states:
        ramp = s.primitive in ("accelerate", "decelerate")
        if ramp and not (s.duration_s is not None and math.isfinite(s.duration_s) and s.duration_s > 0):
            out.append(f"states[{s.name!r}].duration_s: a {s.primitive} state needs a ramp time > 0 s, "
                       f"got {s.duration_s}")
        if not ramp and s.duration_s is not None:
            out.append(f"states[{s.name!r}].duration_s: a {s.primitive} state has none (null), got {s.duration_s}")
        if s.primitive == "stop" and any(x != 0 for x in s.velocity.as_tuple()):
            out.append(f"states[{s.name!r}].velocity: a stop state's velocity is zero, got {s.velocity}")
        if not all(math.isfinite(x) for x in s.velocity.as_tuple()):
            out.append(f"states[{s.name!r}].velocity: expected finite numbers, got {s.velocity}")
    for k, tr in enumerate(spec.transitions):
        for end in ("source", "target"):
            if getattr(tr, end) not in names:
                out.append(f"transitions[{k}].{end}: {getattr(tr, end)!r} is not a state (states: {names})")
        if tr.cue is None and tr.source in names:
            src = spec.states[names.index(tr.source)]
            if src.duration_s is None:
                out.append(f"transitions[{k}]: no cue, but its source {tr.source!r} ({src.primitive}) never ends")
        if tr.cue is not None and not (math.isfinite(tr.cue.threshold) and tr.cue.threshold > 0):
            out.append(f"transitions[{k}].cue.threshold: expected > 0, got {tr.cue.threshold}")
        if tr.cue is not None and not (math.isfinite(tr.cue.hold_s) and tr.cue.hold_s >= 0):
            out.append(f"transitions[{k}].cue.hold_s: expected >= 0 s, got {tr.cue.hold_s}")
    return out


def load_spec(path: str | Path) -> TransportSpec:
    """Read a ``transport.json``; a malformed or unsafe spec is one :class:`InputError` line naming the file.

    Checked as :func:`validate_document`: the dataclass fields (with eq. 10), then the shipped JSON Schema.

    Raises
    ------
    InputError
        Not JSON, not ``lfdpipe.transport/1``, a bad field, or gains violating eq. 10.
    """
    from lfdpipe.io import read_json

    path = Path(path)
    data = read_json(path)
    if not isinstance(data, dict) or data.get("schema") != TRANSPORT_SCHEMA:
        got = data.get("schema") if isinstance(data, dict) else type(data).__name__
        raise InputError(path, f"schema: expected {TRANSPORT_SCHEMA!r}, got {got!r}")
    return validate_document(data, path)


def validate_document(doc: Any, where: str | Path) -> TransportSpec:
    """The spec of the JSON document ``doc`` (read from, or to be written to, ``where``), checked twice: by
    :meth:`TransportSpec.from_dict` (field types, states, transitions, eq. 10; its messages name the field and
    the reason) and against the shipped ``transport.schema.json`` (the published contract).

    Raises
    ------
    InputError
        The first problem, one line: ``<where>: <field path>: <what was expected>``.
    """
    import jsonschema

    from lfdpipe.transport.schema import shipped

    try:
        spec = TransportSpec.from_dict(doc)
    except (ValueError, TypeError) as exc:
        raise InputError(where, str(exc)) from None
    errors = sorted(jsonschema.Draft202012Validator(shipped()).iter_errors(doc), key=lambda e: list(e.path))
    if errors:
        e = errors[0]
        raise InputError(where, f"{'/'.join(map(str, e.path)) or '$'}: {e.message}")
    return spec


def save_spec(path: str | Path, spec: TransportSpec) -> Path:
    """Write ``spec`` as canonical JSON, atomically."""
    from lfdpipe.io import write_json

    return write_json(path, spec.to_dict())
