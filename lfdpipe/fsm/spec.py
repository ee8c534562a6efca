"""The FSM spec (``fsm.json``) as dataclasses: everything a runtime needs to execute a skill.

The spec is plain JSON: numbers, strings and nested lists, no references to Python
objects. Arrays are nested lists with the shape in the field's description
(``K`` mixture components, ``D`` joint dimension, ``d`` state dimension). Every
pose, position and force is expressed in the **state's frame** (``State.frame``:
``base`` or an object, whose pose the runtime tracks); quaternions are
``(w, x, y, z)``.

How a runtime executes it (Pais et al., Alg. 3; ``docs/fsm.md``)
-----------------------------------------------------------------
Start in ``states[0]``. In a state, cycle through its ``legs`` (one ``reach`` or
``press`` leg; ``stroke`` then ``return`` for repeated passes); in a leg, integrate the
leg's coupled dynamical system (:class:`Motion`) towards its attractor, and
move on when the attractor is reached within ``tolerance_m`` and
``tolerance_rad`` (or the DS has settled). On every axis whose variable is
``"force"``, while the leg has ``force_control``, command the force predicted by
that axis's :class:`ForceProfile` from the current position; on the other axes,
the impedance ``stiffness`` of :class:`Stiffness`. A state
ends by its :class:`Exit`: its last leg's attractor reached (``"attractor"``)
or ``passes`` cycles completed (``"passes"``), or ``timeout_s``. Then follow the
:class:`Transition` whose ``source`` is the state; ``target = null`` ends the task.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal

FSM_SCHEMA = "lfdpipe.fsm/2"
#: The frame kinds whose pose a runtime reads from a tracked object (:class:`Frame`).
OBJECT_KINDS = ("object", "axial")

Axis = Literal["x", "y", "z"]
# The variables of interest the extraction can choose ([criteria] variables). A runtime controls
# position (impedance) or force; a torque or velocity axis is executed like a position axis.
Variable = Literal["position", "force", "torque", "velocity"]
StateName = Literal["reach", "contact", "passes"]
GainSource = Literal["demonstrations", "config"]
LegName = Literal["reach", "press", "stroke", "return"]


def doc(description: str, **schema: Any) -> Any:
    """A dataclass field with its JSON Schema description (units!) and extra keywords."""
    return field(metadata={"description": description, **schema})


@dataclass(frozen=True)
class Gmm:
    """Gaussian mixture over a joint vector ``(inputs, outputs)``, read out by GMR as E[outputs | inputs]."""

    inputs: list[str] = doc("Names of the input dimensions, in order (e.g. position x, y, z in m, state frame).")
    outputs: list[str] = doc("Names of the output dimensions, in order, with their units in the owner's description.")
    priors: list[float] = doc("Component weights, shape (K,), positive, summing to 1.", minItems=1)
    means: list[list[float]] = doc("Component means, shape (K, D), D = inputs + outputs, inputs first.")
    covariances: list[list[list[float]]] = doc("Component covariances, shape (K, D, D), symmetric positive definite.")


@dataclass(frozen=True)
class Seds:
    """A stable dynamical system ẋ = Σ_k h_k(x) (A_k x + b_k), h_k the posterior of component k
    under the x-marginal of the GMM (SEDS, Khansari-Zadeh & Billard 2011)."""

    attractor: list[float] = doc("x*, shape (d,), the point the system converges to (units of x).")
    priors: list[float] = doc("Component weights, shape (K,).", minItems=1)
    means: list[list[float]] = doc("Means of (x, ẋ), shape (K, 2d): units of x, then per second.")
    covariances: list[list[list[float]]] = doc("Joint covariances of (x, ẋ), shape (K, 2d, 2d).")
    A: list[list[list[float]]] = doc("Regression matrices, shape (K, d, d), 1/s; A_k + A_kᵀ negative definite.")
    b: list[list[float]] = doc("Offsets, shape (K, d), units of x per second; b_k = −A_k x*.")

    def to_model(self):
        """The fitted :class:`~lfdpipe.models.seds.SEDS` (its stability is checked on the way)."""
        from lfdpipe.models.seds import SCHEMA, SEDS

        return SEDS.from_dict({"schema": SCHEMA, "attractor": self.attractor, "priors": self.priors,
                               "means": self.means, "covariances": self.covariances, "A": self.A, "b": self.b})


@dataclass(frozen=True)
class Pose:
    """A pose in the state's frame."""

    position: list[float] = doc("m, shape (3,).", minItems=3, maxItems=3)
    quaternion: list[float] = doc("Unit quaternion (w, x, y, z), shape (4,).", minItems=4, maxItems=4)


@dataclass(frozen=True)
class Motion:
    """Coupled dynamical systems (Shukla & Billard 2012; Pais et al. Alg. 2): orientation follows position.

    Position: ẋ = f_x(x) (``position``, x in m, state frame). Orientation in the leg's
    ``orientation_frame``. Coupling: the desired
    orientation r_d = Ψ(β γ) − Ψ(0), with γ = ‖x − x*‖ (m) and Ψ the GMR of ``coupling``
    (Ψ(0) is subtracted so that r_d(0) = 0 exactly). Orientation: ṙ = α f_r(r − r_d) (``orientation``), where r (rad) is the
    rotation vector of q*⁻¹ ⊗ q, q* the attractor orientation.
    """

    position: Seds = doc("Position DS, d = 3, x in m (state frame), ẋ in m/s.")
    orientation: Seds = doc("Orientation DS on r − r_d, d = 3, rad and rad/s; attractor 0.")
    coupling: Gmm = doc("Ψ: inputs [gamma] (m), outputs [r_x, r_y, r_z] (rad); r_d = Ψ(βγ) − Ψ(0).")
    alpha: float = doc("Speed scale of the orientation DS (dimensionless).", exclusiveMinimum=0)
    beta: float = doc("Amplitude scale of the coupling input (dimensionless).", exclusiveMinimum=0)


@dataclass(frozen=True)
class Leg:
    """One motion towards one attractor."""

    name: LegName = doc("'reach' (the one leg of a state without force axes), 'press' (the one leg of a state "
                        "with force axes), 'stroke' (a pass, in contact) or 'return' (back to the next pass).")
    attractor: Pose = doc("The leg's target: the mean end point of the demonstrations' legs; position in the "
                          "state's frame, quaternion in `orientation_frame`.")
    orientation_frame: str = doc("Frame of the orientation (attractor quaternion and orientation DS): the frame in "
                                 "which the demonstrations' end orientations agree best (one of the spec's frames).")
    free_twist: bool = doc("The demos' twist about the tool axis (EE z) disagreed at the leg's end, so it is free: "
                           "a runtime removes the current twist about EE z relative to the attractor before the "
                           "orientation DS and puts it back after (the attractor quaternion gives the tool axis).")
    motion: Motion = doc("The leg's coupled dynamical system.")
    force_control: bool = doc("Whether the state's force axes are force-controlled during this leg. False on a "
                              "leg the demonstrations made out of contact (the return between passes): there "
                              "every axis follows the leg's DS.")
    tolerance_m: list[float] = doc("Attractor reached when the position error on every position axis of the "
                                   "state's frame is below its value here, m, shape (3,) (force axes do not count): "
                                   "the [fit] tolerance, or the demos' own spread of leg ends if larger.",
                                   minItems=3, maxItems=3)
    tolerance_rad: float = doc("Attractor reached only when the orientation error is also below this, rad.",
                               exclusiveMinimum=0)
    settle_speed: float = doc("The leg also ends when the speed of its position DS at the measured position, "
                              "on the position axes, falls below this (after 0.2 s in the leg), m/s.", minimum=0)
    fallback: str | None = doc("null when every part of `motion` was fitted to the demonstrations. Otherwise "
                               "which part is the linear DS ẋ = −k (x − x*) (a one-component SEDS with "
                               "A = −k I; the coupling then gives r_d = 0) instead, and why: e.g. 'position and "
                               "orientation: linear DS (the demonstrations stay within the leg's tolerance of the "
                               "attractor ...)', or 'orientation: linear DS (no demonstration turns the tool ...)'. "
                               "It is executed and checked like a fitted model.")


@dataclass(frozen=True)
class ForceProfile:
    """Desired force along one axis of the state's frame, by GMR from the position (Pais et al. III-B-2)."""

    axis: Axis = doc("Axis of the state's frame.")
    model: Gmm = doc("inputs [x, y, z] (m, state frame), outputs [force] (N): the force the end effector "
                     "applies to the environment along the axis (the negative of the measured contact force).")


@dataclass(frozen=True)
class StiffnessMap:
    """Stiffness factor from λ: factor = clip(offset + gain · λ, min, max)."""

    offset: float = doc("Factor at λ = 0 (dimensionless).")
    gain: float = doc("Change of the factor per unit λ (dimensionless).")
    min: float = doc("Lowest factor (dimensionless).", minimum=0)
    max: float = doc("Highest factor (dimensionless).", exclusiveMinimum=0)


@dataclass(frozen=True)
class Stiffness:
    """Impedance of the position axes: K_axis = base[axis] · map(λ_axis(x)), λ by GMR (Pais et al. III-B-3)."""

    base: list[float] = doc("Translational stiffness K per axis of the state's frame at factor 1, N/m.",
                            minItems=3, maxItems=3)
    rotational: float = doc("Orientation stiffness, N·m/rad.", minimum=0)
    map: StiffnessMap = doc("λ → stiffness factor.")
    model: Gmm = doc("inputs [x, y, z] (m, state frame), outputs [lambda_x, lambda_y, lambda_z] (eq. 6, in [−2, 2]).")


@dataclass(frozen=True)
class AxisVariables:
    """The variable of interest per axis of the state's frame.

    ``force``: the axis is force-controlled. ``position``: impedance along the leg's DS.
    ``torque`` and ``velocity`` (chosen only when ``[criteria] variables`` lists them) record what
    the extraction found; the runtime executes such an axis like a position axis.
    """

    x: Variable = doc("Variable of interest on x.")
    y: Variable = doc("Variable of interest on y.")
    z: Variable = doc("Variable of interest on z.")


@dataclass(frozen=True)
class AxisValues:
    """One number per axis of the state's frame."""

    x: float = doc("Value on x.")
    y: float = doc("Value on y.")
    z: float = doc("Value on z.")


@dataclass(frozen=True)
class Exit:
    """When a state ends."""

    kind: Literal["attractor", "passes"] = doc("'attractor': the last leg's attractor is reached; "
                                               "'passes': the legs were cycled through `passes` times.")
    passes: int = doc("Cycles through the legs (1 for 'attractor').", minimum=1)
    timeout_s: float = doc("The state ends anyway after this long, s.", exclusiveMinimum=0)


@dataclass(frozen=True)
class Demonstrated:
    """What the demonstrations did in this state (for reading the spec, not for executing it)."""

    n_demos: int = doc("Demonstrations the models were fitted on.", minimum=1)
    duration_s: list[float] = doc("Duration of the state in each demonstration, s, in demo order.")
    passes: list[int] = doc("Contacts (passes) in each demonstration, in demo order.")


@dataclass(frozen=True)
class State:
    """One state of the task (a row of the paper's Table I)."""

    index: int = doc("Position in the sequence, from 0.", minimum=0)
    name: StateName = doc("What the state is, from its variables and exit: 'reach' (no force axis; one 'reach' "
                          "leg), 'contact' (force axes, one 'press' leg) or 'passes' (force axes, repeated "
                          "'stroke' and 'return' legs, exit 'passes').")
    frame: str = doc("Reference frame of everything in the state: one of the spec's frames.")
    variables: AxisVariables = doc("Variable of interest per axis (force: force control; position, and torque "
                                   "or velocity when the extraction chose them: impedance along the leg's DS).")
    lambda_mean: AxisValues = doc("Mean stiffness modulation factor λ per axis over the state (eq. 6).")
    legs: list[Leg] = doc("The motions, cycled in order.", minItems=1)
    force: list[ForceProfile] = doc("One force profile per axis whose variable is 'force'.")
    stiffness: Stiffness = doc("Impedance of the position axes.")
    exit: Exit = doc("When the state ends.")
    demonstrated: Demonstrated = doc("What the demonstrations did.")


@dataclass(frozen=True)
class Transition:
    """Go from ``source`` to ``target`` when ``source`` exits."""

    source: int = doc("State index.", minimum=0)
    target: int | None = doc("Next state index; null ends the task.")
    condition: Literal["exit"] = doc("The source state's exit condition.")


@dataclass(frozen=True)
class Frame:
    """A reference frame of the task."""

    name: str = doc("'base', an object's name in the pipeline file, or 'tool'.")
    kind: Literal["base", "object", "axial", "tool"] = doc(
        "The robot's base frame; a tracked object's frame; the frame of a tracked object symmetric about its z axis "
        "(a bowl): the tracked pose with the twist about z it had when the run began removed (its placed yaw "
        "carries no information, its turning does; docs/fsm.md 'Frames'); or the end effector's own axes at the "
        "base origin (a force frame).")
    source: str = doc("Where the runtime reads the object's pose (the pipeline's topic or CSV prefix); '' for base.")


@dataclass(frozen=True)
class Provenance:
    """What produced the spec."""

    lfdpipe_version: str = doc("lfdpipe version that wrote the file.")
    pipeline: str = doc("Pipeline file.")
    inputs: dict[str, str] = doc("SHA-256 of every input artifact, by path.")
    seed: int = doc("Seed of every random choice of the fit.")
    options: dict[str, Any] = doc("The [fit] options used.")


@dataclass(frozen=True)
class ToolCentrePoint:
    """The tool the demonstrations held: its centre point in the end-effector frame, from the recordings'
    static tool transform. An executor whose mounted tool differs runs the skill for the same tool-point
    poses (docs/replay.md)."""

    offset_m: list[float] = doc("Mean tool-centre-point offset over the demonstrations, shape (3,), m, end-effector frame.",
                                minItems=3, maxItems=3)
    sd_m: list[float] = doc("Its standard deviation over the demonstrations per axis, shape (3,), m.", minItems=3, maxItems=3)
    n_demos: int = doc("Demonstrations it was recorded in (all of them).", minimum=1)


@dataclass(frozen=True)
class FsmSpec:
    """A learned skill: frames, states in order, transitions."""

    schema: Literal["lfdpipe.fsm/2"] = doc("Spec version (2: ``tcp`` added).")
    task: str = doc("Task name.")
    rate_hz: float = doc("Sample rate of the demonstrations and of the models' fit, Hz.", exclusiveMinimum=0)
    frames: list[Frame] = doc("Reference frames: base first, then the objects.", minItems=1)
    states: list[State] = doc("States in execution order.", minItems=1)
    transitions: list[Transition] = doc("One per state.")
    tcp: ToolCentrePoint | None = doc("The tool centre point the demonstrations recorded (poses are the end "
                                      "effector's), or null when the recordings carry none.")
    provenance: Provenance = doc("What produced the spec.")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Any, source: str = "fsm") -> FsmSpec:
        """Build the spec from parsed JSON; ``ValueError`` names the path of a malformed field."""
        return build(cls, data, "$")


ARMS_SCHEMA = "lfdpipe.fsm/3"
#: The spec versions a reader accepts: one arm (``FsmSpec``, version 2) and several (``ArmsSpec``, version 3).
SCHEMAS_READ = (FSM_SCHEMA, ARMS_SCHEMA)


@dataclass(frozen=True)
class PassiveCoupling:
    """The passive arm's force and stiffness in one of its states, as GMR of the active arm's sensed force
    (Pais & Billard, HRI 2014): F_P = E[F_P | F_A], λ_P = E[λ_P | F_A]. While the passive arm is in
    ``state`` (and the active arm runs), these replace that state's own force profiles and λ model."""

    active: str = doc("The active arm (its name among `arms`), whose sensed force is the input.")
    passive: str = doc("The passive arm, whose commanded force and stiffness this sets.")
    state: int = doc("The passive arm's state index the coupling holds in.", minimum=0)
    frame: str = doc("Frame of both forces: one of the passive arm's frames that the active arm's force is "
                     "also expressed in ('base' or a shared object).")
    force: Gmm = doc("inputs [F_A_x, F_A_y, F_A_z] (N, the force sensed on the active arm's end effector), outputs "
                     "[F_P_x, F_P_y, F_P_z] (N, the force the passive arm applies: minus what its sensor reads), frame.")
    stiffness: Gmm = doc("inputs [F_A_x, F_A_y, F_A_z] (N), outputs [K_P_x, K_P_y, K_P_z]: the passive arm's stiffness "
                         "factor λ per axis of the frame (eq. 6), which its state's `stiffness.map` turns into N/m.")


@dataclass(frozen=True)
class LimitCycle:
    """A periodic state of one arm (a choice beyond both papers, docs/bimanual.md "The stir"): while the arm is in
    ``state``, a limit cycle about the z axis of the object ``frame`` replaces that state's motion, force and exit.

    The tool point ``p`` (the EE pose moved by ``tcp_m``) in the object's frame, in cylindrical coordinates
    (r, θ, z): ṙ = −k_radial (r − radius_m), θ̇ = omega_rad_s, ż = −k_axial (z − height_m). The circle
    r = radius_m, z = height_m is its limit cycle, attracting every start with r > 0 (exponentially in r and z)
    for k_radial, k_axial > 0. The task frame co-rotates with the tool point: x radial (outwards), y tangential,
    z the object's axis. x is force-controlled with ``force_n`` (applied outwards) once in contact; y and z are
    impedance axes along the cycle's velocity; the EE keeps the orientation ``quaternion`` in the co-rotating
    frame. Before the press, the tool point is taken (position only, the phase θ held) to the demonstrations' entry
    (``entry_radius_m``, ``entry_height_m``), then down to ``height_m``. The state ends when the tool point has swept
    ``rounds`` turns about the axis (or by ``timeout_s``)."""

    arm: str = doc("The arm (its name among `arms`) whose state this is.")
    state: int = doc("The arm's state index the cycle replaces.", minimum=0)
    frame: str = doc("The object frame whose z axis the cycle turns about (one of the arm's frames).")
    tcp_m: list[float] = doc("The tool point in the end-effector frame, m, shape (3,): the point that circles.",
                             minItems=3, maxItems=3)
    radius_m: float = doc("Radius of the cycle, m (the tool point's mean distance from the axis while stirring).",
                          exclusiveMinimum=0)
    height_m: float = doc("Height of the cycle along the object's z axis, m.")
    entry_radius_m: float = doc("Where the state begins in the demonstrations (the tool point's last descent): its "
                                "mean distance from the axis, m. A runtime first takes the tool point there, at "
                                "`entry_height_m`, then down to `height_m`, then presses outwards.", minimum=0)
    entry_height_m: float = doc("The tool point's mean height there, m (object frame).")
    omega_rad_s: float = doc("Angular speed about the object's z axis, rad/s (positive: counter-clockwise seen "
                             "from +z).")
    k_radial: float = doc("Radial convergence rate, 1/s.", exclusiveMinimum=0)
    k_axial: float = doc("Axial convergence rate, 1/s.", exclusiveMinimum=0)
    quaternion: list[float] = doc("EE orientation (w, x, y, z) in the co-rotating frame (x radial, y tangential, "
                                  "z the axis).", minItems=4, maxItems=4)
    force_n: float = doc("Radial force the tool applies outwards (on the wall) while in contact, N.")
    force_sd_n: float = doc("Its standard deviation over the demonstrations' stirring samples, N.", minimum=0)
    stiffness: list[float] = doc("Impedance of the co-rotating axes, N/m, shape (3,) (the radial one is unused "
                                 "in contact).", minItems=3, maxItems=3)
    rounds: float = doc("Turns to sweep before the state ends (the demonstrations' mean).", exclusiveMinimum=0)
    timeout_s: float = doc("The state ends anyway after this long, s.", exclusiveMinimum=0)
    after_arm: str = doc("The press begins only once this arm has entered its state `after_state` (in every "
                         "demonstration it had: e.g. the holding arm's coupled state, the bowl held), and that state "
                         "does not end while the cycle runs; '' for none.")
    after_state: int = doc("That arm's state index (0 when `after_arm` is '').", minimum=0)
    criterion: float = doc("Mean steady-force criterion of the radial force over the stir (docs/bimanual.md), "
                           "in [−1, 1].")
    demonstrated: dict[str, list[float]] = doc("Per demonstration, in demo order: 'rounds', 'force_n' (mean "
                                               "radial force, N), 'omega_rad_s', 'duration_s', "
                                               "'tangential_force_n' (mean drag along the motion, N; files "
                                               "written before it lack it).")
    k_radial_source: GainSource = field(default="config", metadata={
        "description": "Where `k_radial` comes from: 'demonstrations' (fitted: least squares of the tool point's "
                       "radial velocity on its radial error over the demos' approach to the wall, docs/bimanual.md) "
                       "or 'config' ([cycle] k_radial; files written before it: 'config')."})
    k_axial_source: GainSource = field(default="config", metadata={
        "description": "Where `k_axial` comes from, as `k_radial_source` (the approach: the descent to the "
                       "cycle's height)."})
    k_radial_r2: float | None = field(default=None, metadata={
        "description": "How well the law describes the demos' radial approach: the share of the pooled "
                       "velocity variance the fitted −k·(r − r_touch) explains, in [−1, 1] (below 0 it does not "
                       "describe it, and `k_radial` is the config's); null where no slope was fitted."})
    k_axial_r2: float | None = field(default=None, metadata={
        "description": "The same for `k_axial` and the descent."})
    tangential_force_n: float | None = field(default=None, metadata={
        "description": "The drag the tool must supply along its motion on the surface, N (the 95th percentile of "
                       "the demos' tangential force in the co-rotating frame over the contact). The runtime's "
                       "phase θ_d may lead the tool along the circle by what the cycle travels in 0.1 s, or more "
                       "where the impedance needs more to supply this drag at the tool point: "
                       "`tangential_force_n · (1/stiffness[1] + |tcp_m|²/K_rot)` m, K_rot the state's rotational "
                       "stiffness; null (files written before it, or [cycle] fit_lead false): the travel alone.",
        "minimum": 0})
    free_twist: bool = field(default=False, metadata={
        "description": "The demonstrations' twist about the tool axis (the direction of `tcp_m` in the EE frame; EE "
                       "z when it is zero) in the co-rotating frame varied over the stir by more than the [fit] "
                       "tolerance (a demonstrator does not wind the wrist round with the tool), so it is free: a "
                       "runtime turns the EE's measured tool axis onto that of `quaternion` by the shortest arc and "
                       "keeps its own twist about it (which does not move the tool point). Absent (files written "
                       "before it): false, the whole `quaternion`."})


@dataclass(frozen=True)
class ArmSkill:
    """One arm's skill: a complete single-arm spec (it runs alone on a one-arm robot)."""

    name: str = doc("The arm's name in the pipeline file ([ingest.arms.<name>]); its frames name the other arms.")
    skill: FsmSpec = doc("The arm's spec (schema lfdpipe.fsm/2); the other arms' end effectors are object frames "
                         "of it, their pose read from the other arm.")


@dataclass(frozen=True)
class ArmsSpec:
    """A learned skill of several arms: one state machine per arm, run at once, and the couplings of a passive
    arm's force and stiffness to an active arm's force."""

    schema: Literal["lfdpipe.fsm/3"] = doc("Spec version (3: several arms; a single-arm skill is version 2).")
    task: str = doc("Task name.")
    arms: list[ArmSkill] = doc("Every arm's skill, in the pipeline's arm order.", minItems=2)
    couplings: list[PassiveCoupling] = doc("Per passive arm state, its coupling to the active arm (may be empty).")
    provenance: Provenance = doc("What produced the spec.")
    cycles: list[LimitCycle] = field(default_factory=list, metadata={
        "description": "Periodic states: per arm state, a limit cycle that replaces its motion, force and exit "
                       "(may be empty or absent: files written before it was added)."})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Any, source: str = "fsm") -> ArmsSpec:
        """Build the spec from parsed JSON; ``ValueError`` names the path of a malformed field."""
        return build(cls, data, "$")

    def arm(self, name: str) -> FsmSpec:
        """The skill of arm ``name`` (``KeyError`` naming the arms otherwise)."""
        for a in self.arms:
            if a.name == name:
                return a.skill
        raise KeyError(f"no arm {name!r} (arms: {', '.join(a.name for a in self.arms)})")


def spec_from_dict(data: Any) -> FsmSpec | ArmsSpec:
    """The typed spec of a parsed ``fsm.json`` of either version (:data:`SCHEMAS_READ`), by its ``schema``."""
    kind = ArmsSpec if isinstance(data, dict) and data.get("schema") == ARMS_SCHEMA else FsmSpec
    return kind.from_dict(data)


def build(kind: Any, value: Any, path: str) -> Any:
    """Typed construction of ``kind`` (a dataclass or a typing hint) from JSON ``value``."""
    origin = typing.get_origin(kind)
    if dataclasses.is_dataclass(kind):
        if not isinstance(value, dict):
            raise ValueError(f"{path}: expected an object, got {type(value).__name__}")
        hints = typing.get_type_hints(kind)
        names = [f.name for f in dataclasses.fields(kind)]
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise ValueError(f"{path}: unknown field {unknown[0]!r}")
        optional = {f.name for f in dataclasses.fields(kind)
                    if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING}
        missing = [n for n in names if n not in value and n not in optional]
        if missing:
            raise ValueError(f"{path}: missing field {missing[0]!r}")
        return kind(**{n: build(hints[n], value[n], f"{path}.{n}") for n in names if n in value})
    if kind is Any:
        return value
    if origin is Literal:
        if value not in typing.get_args(kind):
            raise ValueError(f"{path}: expected one of {list(typing.get_args(kind))}, got {value!r}")
        return value
    if origin in (types.UnionType, typing.Union):
        args = typing.get_args(kind)
        if value is None and type(None) in args:
            return None
        return build(next(a for a in args if a is not type(None)), value, path)
    if origin is list:
        if not isinstance(value, list):
            raise ValueError(f"{path}: expected an array, got {type(value).__name__}")
        (item,) = typing.get_args(kind)
        return [build(item, v, f"{path}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise ValueError(f"{path}: expected an object, got {type(value).__name__}")
        _, item = typing.get_args(kind)
        return {str(k): build(item, v, f"{path}.{k}") for k, v in value.items()}
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{path}: expected a number, got {value!r}")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{path}: expected an integer, got {value!r}")
        return value
    if kind in (str, bool):
        if not isinstance(value, kind):
            raise ValueError(f"{path}: expected {kind.__name__}, got {value!r}")
        return value
    raise TypeError(f"{path}: unsupported type {kind!r}")  # pragma: no cover - a spec definition error


def behaviour_sha256(spec_or_doc: Any) -> str:
    """SHA-256 of a spec's canonical JSON **without its** ``provenance``: the identity of what a runtime executes.

    Two fits that produce the same states, transitions, frames and tool centre point have the
    same behaviour hash (a spec of several arms: without every arm's skill's provenance too), wherever their inputs lay (the provenance records local paths and the
    SHA-256 of local artifacts, so the file's own hash differs between checkouts). Evaluation
    results are keyed and reported by this hash. Canonical JSON: sorted keys, 2-space indent,
    trailing newline, no NaN (:func:`lfdpipe.io.dumps_json`); outside Python,
    ``jq -S 'del(.provenance)'`` gives the same document, not always the same bytes.
    """
    import hashlib
    import json

    import copy

    doc = spec_or_doc.to_dict() if hasattr(spec_or_doc, "to_dict") else copy.deepcopy(dict(spec_or_doc))
    doc.pop("provenance", None)
    if doc.get("cycles") == []:  # a spec of several arms without periodic states hashes as one written before them
        doc.pop("cycles")
    for arm in doc.get("arms", []) if doc.get("schema") == ARMS_SCHEMA else []:  # every arm's skill too
        if isinstance(arm, dict) and isinstance(arm.get("skill"), dict):
            arm["skill"].pop("provenance", None)
    text = json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n"
    return hashlib.sha256(text.encode()).hexdigest()
