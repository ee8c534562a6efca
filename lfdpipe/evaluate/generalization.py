"""Generalisation of the learned skill to unseen layouts, and three ablations (``lfdpipe evaluate generalization``).

The learned spec (``<processed>/fsm.json``) and three variants of it run on the same ``n`` unseen
layouts of the grating world: the grater and the bowl at random poses in the arm's reachable space,
drawn from a distribution wider than the teacher's training layouts, with vegetables of every type
and length of the supported range. docs/generalization.md gives the distributions, definitions and
measured results.

Layouts (:func:`draw_layouts`)
------------------------------
Layout ``i`` of seed ``s`` draws everything from the ``i``-th child of ``SeedSequence(s)``, so a layout
does not depend on ``n`` or on the worker count. Per layout (:data:`EVALUATION`; the teacher's training
distribution, :mod:`lfdpipe.sim.variability`, beside it in :data:`TRAINING`):

* vegetable: type uniform over carrot, zucchini, cucumber; length uniform over the whole supported
  range 0.10–0.35 m whatever the type (training: the type's own range); mass uniform 40–150 g
  (training 50–110 g), the radius the one of that length and mass, clipped to the supported
  10–20 mm (which then sets the mass);
* start pose: the training one (``home`` plus the uniform joint offsets ``START_JITTER``, the tip 12 cm
  above the table, no contact, 0.15 rad inside the joint limits): the layouts are what is new;
* grater origin: uniform in area over the ring 0.20–0.85 m from the base axis, any bearing (training:
  30, 45 or 65 cm ± 3 cm from the start flange); yaw uniform over the circle; inclination uniform
  20–70° (the world's whole range; training 25–55°); its lower board end 0–15 cm above the table
  (training 1–8 cm);
* bowl: 0.15–0.55 m from the grater origin in a uniform direction (training 0.22–0.40 m), yaw uniform;
* a draw is kept when :class:`~lfdpipe.sim.scene.Scenario` accepts it (on the table, clear of the base
  and of each other, the wrist within reach at the blade and above the bowl), when the start pose
  touches neither object, and when the training's
  IK check (:func:`lfdpipe.sim.variability._reachable`: the stroke's ends and the hover point with the
  vegetable on the inward normal, and the point above the bowl, 0.1 rad inside every joint limit)
  passes; every rejection is counted by its reason.

Variants (:data:`lfdpipe.config.GENERALIZATION_VARIANTS`)
---------------------------------------------------------
``amp``
    The learned spec as ``lfdpipe replay`` runs it.
``base_frame`` (a)
    Re-fitted (:func:`base_frame_spec`) from the same demonstrations, aligned demonstrations and
    criteria as ``lfdpipe fit``, with every state of the segmentation in the base frame (its
    variables unchanged, λ recomputed in base) and the demonstrations given to the fit without their
    object tracks, so that the orientation of every leg is in base too: no reference-frame change
    at all (the paper's Fig. 13 argument).
``fixed_stiffness`` (b)
    The learned spec with every state's stiffness map replaced by the constant factor 1
    (``offset`` 1, ``gain`` 0): K = base stiffness (1500 N/m) on every position axis throughout, eq. 7
    with λ = 1 (:func:`fixed_stiffness_spec`).
``position_only`` (c)
    Force control off: every force variable replaced by position, the force profiles dropped
    (:func:`position_only_spec`); the stroke's z is then its leg's learned position DS, with the
    λ-modulated stiffness. This equals a re-fit with position on z that keeps the demonstrated pass
    structure: ``fit_skill`` fits the legs' motions, tolerances and λ from positions and the criteria
    only; the variables decide the force profiles, the legs' ``force_control`` and whether the
    state is repeated passes (a plain re-fit would merge the passes state into one reach leg, which
    ablates the passes as well as the force).

Runs and definitions
--------------------
Every (layout, variant) is one independent simulation, :func:`run_layout` (a top-level pure
function of picklable inputs → the ``lfdpipe.replay/1`` report), dispatched by :func:`evaluate_runs`
to any :class:`concurrent.futures.Executor` (a ``ProcessPoolExecutor`` over ``--jobs`` local cores; a
Dask cluster's, ``--scheduler``: :mod:`lfdpipe.cluster`). An exception in a run is its report
(outcome ``error``, the reason), never the others' end. All variants of a layout use the same F/T
noise seed. Every run's report is stored as it ends (``<work>/generalization/runs/``, with
:func:`run_identity`) and reused by a later sweep of exactly the same run (:mod:`lfdpipe.sweep`), so
a stopped sweep resumes.

A run **completes the task** (:func:`judge`) when (i) it neither stopped (safety, simulation error)
nor raised; (ii) every state of the spec was entered and exited, in order; (iii) the passes state
exited by its own condition (its N cycles, not its timeout) and the process model counted at least
N passes over the grater (strokes sweeping ≥ 50 % of the blade within 2 cm of its surface,
successful or not); (iv) at the end the vegetable's tip is above the bowl (horizontally within its
9 cm outer radius of the centre, above the rim). A reach that ends by its timeout still counts when
the rest holds; *strict* completion also needs every state to exit by its own condition. Per
variant: completion rate with the Wilson 95 % interval, SP_ratio = successful passes (at most N per
run) / the spec's N passes per layout (a run that stopped early has its missing passes counted as
failed), grams per pass made.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter
from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from lfdpipe.config import GENERALIZATION_VARIANTS
from lfdpipe.io import shown_path
from lfdpipe.fsm import spec as S

log = logging.getLogger(__name__)

GENERALIZATION_SCHEMA = "lfdpipe.generalization/1"
Z95 = 1.959963984540054  # two-sided 95 % normal quantile

VARIANT_LABELS = {
    "amp": "amp (learned spec)",
    "base_frame": "(a) base frame only",
    "fixed_stiffness": "(b) λ fixed at 1",
    "position_only": "(c) no force control",
}


# ---------------------------------------------------------------------------
# Distributions


@dataclass(frozen=True)
class LayoutDistribution:
    """The evaluation's layout distribution (see the module docstring). Lengths m, angles deg, masses kg."""

    grater_radius_m: tuple[float, float] = (0.20, 0.85)
    inclination_deg: tuple[float, float] = (20.0, 70.0)
    clearance_m: tuple[float, float] = (0.0, 0.15)
    bowl_distance_m: tuple[float, float] = (0.15, 0.55)
    vegetable_length_m: tuple[float, float] = (0.10, 0.35)
    vegetable_radius_m: tuple[float, float] = (0.010, 0.020)
    vegetable_mass_kg: tuple[float, float] = (0.040, 0.150)
    max_tries: int = 5000


EVALUATION = LayoutDistribution()


def training_distribution() -> dict[str, Any]:
    """The teacher's training distribution (:func:`lfdpipe.sim.variability.draw_setup`), from its constants."""
    from lfdpipe.sim.scene import VEGETABLE_MASS_RANGE, VEGETABLE_SIZE_RANGES
    from lfdpipe.sim.variability import LAYOUT_DISTANCES

    return {
        "flange_distance_m": [(round(d - 0.03, 3), round(d + 0.03, 3)) for d in LAYOUT_DISTANCES],
        "grater_radius_m": (0.25, 0.72),  # variability._PRE_RADIUS, the pre-filter
        "inclination_deg": (25.0, 55.0),
        "clearance_m": (0.01, 0.08),
        "bowl_distance_m": (0.22, 0.40),
        "vegetable_length_m": {k: v[0] for k, v in VEGETABLE_SIZE_RANGES.items()},
        "vegetable_mass_kg": VEGETABLE_MASS_RANGE,
    }


@dataclass(frozen=True)
class Layout:
    """One unseen layout: the world (``scenario``, with the start pose), the run's F/T noise seed, and
    what was drawn (``clearance_m``: the lower board end above the table; ``start_flange_m``: the start
    pose's flange, base frame; ``tries``: draws until this one was accepted)."""

    index: int
    scenario: Any  # lfdpipe.sim.scene.Scenario
    noise_seed: int
    clearance_m: float
    start_flange_m: tuple[float, float, float]
    tries: int

    def features(self) -> dict[str, Any]:
        """The layout's numbers for the tables (m, deg, g)."""
        s = self.scenario
        g, b, fl = np.asarray(s.grater_position), np.asarray(s.bowl_position), np.asarray(self.start_flange_m)
        return {
            "layout": self.index, "vegetable": s.vegetable, "length_m": round(s.vegetable_length, 4),
            "radius_m": round(s.vegetable_radius, 5), "mass_g": round(1000 * s.vegetable_mass, 1),
            "grater_x_m": round(float(g[0]), 4), "grater_y_m": round(float(g[1]), 4), "grater_z_m": round(float(g[2]), 4),
            "grater_radius_m": round(float(np.hypot(g[0], g[1])), 4),
            "flange_distance_m": round(float(np.hypot(*(g[:2] - fl[:2]))), 4),
            "yaw_deg": round(math.degrees(s.grater_yaw), 1), "inclination_deg": round(math.degrees(s.grater_inclination), 1),
            "clearance_m": round(self.clearance_m, 4),
            "bowl_x_m": round(float(b[0]), 4), "bowl_y_m": round(float(b[1]), 4),
            "bowl_distance_m": round(float(np.hypot(*(b[:2] - g[:2]))), 4),
            "outside_training": ";".join(self.outside_training()) or "",
        }

    def outside_training(self) -> list[str]:
        """Which of the layout's draws lie outside the training distribution's support (empty: inside)."""
        tr = training_distribution()
        f = {k: v for k, v in self._raw().items()}
        out = []
        if not any(lo <= f["flange_distance_m"] <= hi for lo, hi in tr["flange_distance_m"]):
            out.append("flange distance")
        if not tr["grater_radius_m"][0] <= f["grater_radius_m"] <= tr["grater_radius_m"][1]:
            out.append("grater radius")
        if not tr["inclination_deg"][0] <= f["inclination_deg"] <= tr["inclination_deg"][1]:
            out.append("inclination")
        if not tr["clearance_m"][0] <= f["clearance_m"] <= tr["clearance_m"][1]:
            out.append("height")
        if not tr["bowl_distance_m"][0] <= f["bowl_distance_m"] <= tr["bowl_distance_m"][1]:
            out.append("bowl distance")
        lo, hi = tr["vegetable_length_m"][self.scenario.vegetable]
        if not lo <= f["length_m"] <= hi:
            out.append("length for its type")
        if not tr["vegetable_mass_kg"][0] <= f["mass_kg"] <= tr["vegetable_mass_kg"][1]:
            out.append("mass")
        return out

    def _raw(self) -> dict[str, float]:
        s = self.scenario
        g, b, fl = np.asarray(s.grater_position), np.asarray(s.bowl_position), np.asarray(self.start_flange_m)
        return {"flange_distance_m": float(np.hypot(*(g[:2] - fl[:2]))), "grater_radius_m": float(np.hypot(g[0], g[1])),
                "inclination_deg": math.degrees(s.grater_inclination), "clearance_m": self.clearance_m,
                "bowl_distance_m": float(np.hypot(*(b[:2] - g[:2]))), "length_m": s.vegetable_length,
                "mass_kg": s.vegetable_mass}


_REJECTIONS = (  # (substring of the ScenarioError message, counted reason)
    ("board reaches", "grater below the table"),
    ("footprint corner", "grater off the table"),
    ("from the robot base axis, less than", "too close to the base"),
    ("pressing the vegetable", "grater out of the wrist's reach"),
    ("not entirely on the table", "bowl off the table"),
    ("overlaps the grater", "bowl overlaps the grater"),
    ("above the rim puts the wrist", "bowl out of the wrist's reach"),
)


def rejection_reason(message: str) -> str:
    """The counted reason of a rejected draw, from :class:`~lfdpipe.sim.scene.ScenarioError`'s message."""
    for needle, reason in _REJECTIONS:
        if needle in message:
            if reason == "too close to the base":
                return "bowl too close to the base" if message.startswith("Scenario.bowl") else "grater too close to the base"
            return reason
    return "other: " + message[:60]


def draw_vegetable(rng: np.random.Generator, dist: LayoutDistribution = EVALUATION) -> tuple[str, float, float]:
    """(type, length m, radius m): type uniform, length uniform over ``dist.vegetable_length_m``, mass uniform
    over ``dist.vegetable_mass_kg``, the radius the one of that length and mass (clipped to
    ``dist.vegetable_radius_m``, which then sets the mass: a 0.35 m vegetable of radius 10 mm weighs 108 g)."""
    from lfdpipe.sim.variability import VEGETABLE_TYPES, radius_for_mass

    vegetable = VEGETABLE_TYPES[int(rng.integers(len(VEGETABLE_TYPES)))]
    length = float(rng.uniform(*dist.vegetable_length_m))
    mass = float(rng.uniform(*dist.vegetable_mass_kg))
    radius = min(max(radius_for_mass(length, mass), dist.vegetable_radius_m[0]), dist.vegetable_radius_m[1])
    return vegetable, round(length, 6), round(radius, 6)


def draw_layout(seed_seq: np.random.SeedSequence, index: int, dist: LayoutDistribution = EVALUATION,
                rejections: Counter | None = None) -> Layout:
    """Layout ``index`` from its own ``seed_seq`` (see the module docstring); rejected draws go into ``rejections``.

    Raises
    ------
    RuntimeError
        No valid layout within ``dist.max_tries`` draws (the ranges are broken).
    """
    from lfdpipe.sim.scene import (BOWL_DEPTH, GRATER_THICKNESS, TABLE_TOP_Z, Scenario, ScenarioError,
                                   build_model)
    from lfdpipe.sim.teacher import TeacherParams
    from lfdpipe.sim.variability import _reachable, _start_pose

    rng = np.random.default_rng(seed_seq)
    rejections = Counter() if rejections is None else rejections
    vegetable, length, radius = draw_vegetable(rng, dist)
    model = build_model(Scenario(vegetable=vegetable, vegetable_length=length, vegetable_radius=radius))
    q_init, flange = _start_pose(rng, model)
    params = TeacherParams()
    r_lo, r_hi = dist.grater_radius_m
    for tries in range(1, dist.max_tries + 1):
        r = math.sqrt(float(rng.uniform(r_lo ** 2, r_hi ** 2)))  # uniform in area
        bearing = float(rng.uniform(-math.pi, math.pi))
        yaw = float(rng.uniform(-math.pi, math.pi))
        incl = math.radians(float(rng.uniform(*dist.inclination_deg)))
        clearance = float(rng.uniform(*dist.clearance_m))
        z = 0.10 * math.sin(incl) + GRATER_THICKNESS + clearance  # the lower board end (x = +0.10) above the table
        d_bowl = float(rng.uniform(*dist.bowl_distance_m))
        gb = float(rng.uniform(-math.pi, math.pi))
        bowl_yaw = float(rng.uniform(-math.pi, math.pi))
        xy = r * np.array([math.cos(bearing), math.sin(bearing)])
        bowl_xy = xy + d_bowl * np.array([math.cos(gb), math.sin(gb)])
        try:
            scenario = Scenario(
                grater_position=(round(float(xy[0]), 5), round(float(xy[1]), 5), round(z, 5)),
                grater_yaw=round(yaw, 6), grater_inclination=round(incl, 6),
                bowl_position=(round(float(bowl_xy[0]), 5), round(float(bowl_xy[1]), 5), TABLE_TOP_Z + BOWL_DEPTH),
                bowl_yaw=round(bowl_yaw, 6), vegetable=vegetable, vegetable_length=length, vegetable_radius=radius,
                q_init=tuple(round(float(v), 6) for v in q_init))
        except ScenarioError as exc:
            rejections[rejection_reason(exc.message)] += 1
            continue
        if _touches_at_start(scenario):
            rejections["start pose touches the grater or bowl"] += 1
            continue
        if not _reachable(scenario, params):
            rejections["arm cannot reach it (IK)"] += 1
            continue
        return Layout(index=index, scenario=scenario, noise_seed=int(seed_seq.generate_state(1)[0]),
                      clearance_m=round(clearance, 6), start_flange_m=tuple(round(float(v), 5) for v in flange),
                      tries=tries)
    raise RuntimeError(f"draw_layout({index}): no valid layout in {dist.max_tries} draws for a {length:.3f} m"
                       f" {vegetable}")


def _touches_at_start(scenario) -> bool:
    """Whether the arm or the vegetable touches anything in the start pose with the layout's objects placed."""
    import mujoco

    from lfdpipe.sim.scene import build_model, make_data

    model = build_model(scenario)
    data = make_data(model, scenario)
    mujoco.mj_forward(model, data)
    return data.ncon > 0


def draw_layouts(n: int, seed: int, dist: LayoutDistribution = EVALUATION) -> tuple[list[Layout], Counter]:
    """The first ``n`` layouts of ``seed`` and the rejected draws by reason (see the module docstring)."""
    rejections: Counter = Counter()
    children = np.random.SeedSequence(seed).spawn(n)
    return [draw_layout(children[i], i, dist, rejections) for i in range(n)], rejections


# ---------------------------------------------------------------------------
# Ablation specs


def _mark(spec: S.FsmSpec, ablation: str, source_sha: str | None = None) -> S.FsmSpec:
    """The spec with ``provenance.options.ablation`` (and the source spec's hash among the inputs)."""
    prov = spec.provenance
    inputs = dict(prov.inputs)
    if source_sha is not None:
        inputs["source spec (behaviour sha256)"] = source_sha
    return replace(spec, provenance=replace(prov, options={**prov.options, "ablation": ablation}, inputs=inputs))


def spec_sha(spec_or_doc: S.FsmSpec | Mapping[str, Any]) -> str:
    """The spec's behaviour hash (:func:`lfdpipe.fsm.spec.behaviour_sha256`: canonical JSON without provenance)."""
    return S.behaviour_sha256(spec_or_doc)


def fixed_stiffness_spec(spec: S.FsmSpec) -> S.FsmSpec:
    """Ablation (b): every state's stiffness factor fixed at 1 (map offset 1, gain 0): K = base stiffness,
    eq. 7 with λ = 1. The λ model stays in the file, unused; nothing else changes."""
    states = []
    for st in spec.states:
        m = st.stiffness.map
        fixed = S.StiffnessMap(offset=1.0, gain=0.0, min=m.min if m.min < 1.0 else 0.0, max=max(m.max, 1.0))
        states.append(replace(st, stiffness=replace(st.stiffness, map=fixed)))
    return _mark(replace(spec, states=states), "fixed_stiffness", spec_sha(spec))


def position_only_spec(spec: S.FsmSpec) -> S.FsmSpec:
    """Ablation (c): force control off. Every ``force`` variable becomes ``position`` and the force profiles
    go; a ``contact`` state (force axes, one ``press`` leg) becomes a ``reach`` state with a ``reach`` leg.
    Legs, motions, λ and exits are the learned ones (see the module docstring for why this equals a
    re-fit with position on those axes that keeps the pass structure)."""
    states = []
    for st in spec.states:
        variables = S.AxisVariables(**{a: ("position" if getattr(st.variables, a) == "force" else getattr(st.variables, a))
                                       for a in ("x", "y", "z")})
        legs, name = st.legs, st.name
        if st.name == "contact":
            name = "reach"
            legs = [replace(leg, name="reach") for leg in st.legs]
        states.append(replace(st, variables=variables, force=[], legs=legs, name=name))
    return _mark(replace(spec, states=states), "position_only", spec_sha(spec))


def base_frame_segmentation(segments, crit):
    """The segmentation with every state in the base frame: variables kept, λ (the state's mean of
    eq. 6) recomputed from the criteria in base, the per-sample frame labels all base."""
    from lfdpipe.frames import BASE

    f = crit.frames.index(BASE)
    pos = crit.variables.index("position") if "position" in crit.variables else None
    force = crit.variables.index("force") if "force" in crit.variables else None
    states = []
    for st in segments.states:
        a, b = st.start_index, st.end_index
        lam = {}
        for i, ax in enumerate(("x", "y", "z")):
            c_x = crit.criterion[f, pos, i, a:b] if pos is not None else np.zeros(b - a)
            c_f = crit.criterion[f, force, i, a:b] if force is not None else np.zeros(b - a)
            lam[ax] = round(float((c_x - c_f).mean()), 6)
        states.append(replace(st, frame=BASE, lam=lam))
    return replace(segments, states=tuple(states), frame_label=np.full_like(segments.frame_label, f))


def without_objects(demos):
    """The demonstrations without their object tracks (the fit then sees the base frame only)."""
    from lfdpipe.records import DemoSet

    return DemoSet(tuple(replace(d, objects={}) for d in demos), source=demos.source)


def base_frame_spec(demos, segments, aligned, crit, options, **fit_kwargs) -> S.FsmSpec:
    """Ablation (a): :func:`lfdpipe.fit.fit_skill` on :func:`base_frame_segmentation` with the demonstrations
    (and aligned ones) :func:`without_objects`: every position, force and orientation in base.

    Raises
    ------
    InputError
        The fitted spec is not valid (``fsm validate``'s semantic checks).
    """
    from lfdpipe.errors import InputError
    from lfdpipe.fit import fit_skill
    from lfdpipe.fsm.validate import semantic_problems

    spec, _ = fit_skill(without_objects(demos), base_frame_segmentation(segments, crit), without_objects(aligned),
                        crit, options, **fit_kwargs)
    problems = semantic_problems(spec)
    if problems:
        raise InputError("segments.json", "the base-frame ablation's spec is not valid: " + "; ".join(problems[:3]))
    return _mark(spec, "base_frame")


def variant_specs(spec: S.FsmSpec, variants: Sequence[str], cfg=None) -> dict[str, S.FsmSpec]:
    """The spec of every variant (``base_frame`` re-fits from ``cfg``'s interim artifacts), each validated."""
    from lfdpipe.errors import InputError
    from lfdpipe.fsm.validate import validate_document

    out = {}
    for v in variants:
        if v == "amp":
            out[v] = spec
        elif v == "fixed_stiffness":
            out[v] = fixed_stiffness_spec(spec)
        elif v == "position_only":
            out[v] = position_only_spec(spec)
        elif v == "base_frame":
            if cfg is None:
                raise ValueError("variant base_frame re-fits: give the pipeline config")
            from lfdpipe.fit import fit_inputs

            demos, segments, aligned, crit, kwargs = fit_inputs(cfg)
            out[v] = base_frame_spec(demos, segments, aligned, crit, cfg.fit, **kwargs)
        else:
            raise ValueError(f"unknown variant {v!r} (expected one of {GENERALIZATION_VARIANTS})")
        _, problems = validate_document(out[v].to_dict())
        if problems:
            raise InputError(None, f"variant {v}: not a valid spec: " + "; ".join(problems[:3]))
    return out


# ---------------------------------------------------------------------------
# Runs


def run_layout(spec_doc: Mapping[str, Any], scenario, params=None, seed: int = 0) -> dict[str, Any]:
    """One run: the spec document ``spec_doc`` (validated by the caller) on ``scenario`` with the executor
    ``params`` (default :class:`~lfdpipe.replay.executor.ExecutorParams`) and F/T noise ``seed``.

    The unit of parallel work: a top-level function of picklable inputs returning a plain report
    (``lfdpipe.replay/1``, :func:`lfdpipe.replay.run.run_amp`). An exception is returned as the report
    of an ``error`` run with its reason, never raised.
    """
    wall = time.perf_counter()
    try:
        from lfdpipe.replay.executor import ExecutorParams
        from lfdpipe.replay.run import run_amp

        spec = S.FsmSpec.from_dict(spec_doc)
        return run_amp(spec, scenario, params if params is not None else ExecutorParams(), seed=seed)
    except Exception as exc:  # one failing layout is a row of the table, never the end of the others
        return error_report(f"{type(exc).__name__}: {exc}", time.perf_counter() - wall)


def error_report(reason: str, wall_s: float = 0.0) -> dict[str, Any]:
    """The report of a run that raised instead of ending (outcome ``error``)."""
    from lfdpipe.replay.run import REPLAY_SCHEMA

    return {"schema": REPLAY_SCHEMA, "mode": "amp", "outcome": "error", "reason": reason, "duration_s": 0.0,
            "states": [], "passes": [], "n_passes": 0, "successful_passes": 0, "grated_g": 0.0,
            "timing": {"wall_s": round(wall_s, 3), "real_time_factor": None}}


@dataclass(frozen=True)
class RunTask:
    """One (variant, layout) run: its key and :func:`run_layout`'s arguments."""

    variant: str
    layout: int
    spec_doc: Mapping[str, Any] = field(repr=False)
    scenario: Any = field(repr=False)
    params: Any = None
    seed: int = 0


def run_name(task: RunTask) -> str:
    """The stored run's file name (without ``.json``): ``<variant>_<layout>``, the layout 3 digits."""
    return f"{task.variant}_{task.layout:03d}"


def run_identity(task: RunTask, spec_sha256: str | None = None) -> dict[str, Any]:
    """Everything a run's report depends on (plain JSON): the variant and its spec's hash
    (:func:`spec_sha`, computed when not given), the layout's index, world (the scenario, start pose
    included) and F/T noise seed, the executor's parameters, and the code and package versions
    (:func:`lfdpipe.sweep.environment`). A stored run is reused only when this is equal."""
    from lfdpipe.replay.executor import ExecutorParams
    from lfdpipe.sweep import environment

    params = task.params if task.params is not None else ExecutorParams()
    return {"kind": "generalization run", "variant": task.variant, "layout": task.layout,
            "spec_behaviour_sha256": spec_sha256 or spec_sha(task.spec_doc), "scenario": asdict(task.scenario),
            "noise_seed": int(task.seed), "executor": asdict(params),
            "environment": environment("lfdpipe.evaluate.generalization")}


def evaluate_runs(tasks: Sequence[RunTask], executor: Executor | None = None, progress=None,
                  on_result: Callable[[RunTask, dict[str, Any]], None] | None = None,
                  store=None) -> list[dict[str, Any]]:
    """The report of every task, in order: :func:`run_layout` through ``executor`` (any
    :class:`concurrent.futures.Executor`: a process pool, or a Dask client's ``get_executor()``), or
    in this process when ``None``. A run whose future fails (a broken worker, an unpicklable input) is
    reported as an ``error`` run with the reason; the others go on. ``on_result(task, report)`` is
    called as each run ends (in completion order).

    ``store`` (a :class:`lfdpipe.sweep.ResultStore`): every run's report is stored as it ends
    (:func:`run_name`, :func:`run_identity`) and a stored report of exactly the same run is reused
    instead of running it (``on_result`` is not called for those). ``error`` reports are not
    stored: they run again next time. A cancelled future (the executor dropped the work, e.g. a lost
    Dask scheduler) ends the sweep with ``concurrent.futures.CancelledError``."""
    from concurrent.futures import CancelledError

    from lfdpipe.sweep import run_resumable

    def failed(k: int, exc: BaseException) -> dict[str, Any]:
        if isinstance(exc, CancelledError):  # the executor dropped the work (e.g. a lost Dask scheduler): stop
            raise exc
        return error_report(f"worker failed: {type(exc).__name__}: {exc}")

    keys = None
    if store is not None:
        shas: dict[int, str] = {}  # one hash per spec document, not per run
        keys = [(run_name(t), run_identity(t, shas.setdefault(id(t.spec_doc), spec_sha(t.spec_doc))))
                for t in tasks]
    return run_resumable(run_layout, [(t.spec_doc, t.scenario, t.params, t.seed) for t in tasks],
                         label="generalization", store=store, keys=keys,
                         keep=lambda report: report.get("outcome") != "error", executor=executor,
                         progress=progress, on_error=failed,
                         on_result=None if on_result is None else (lambda k, report: on_result(tasks[k], report)))


# ---------------------------------------------------------------------------
# Judging and summarising


OUTCOME_COLOURS = {
    "completed": "tab:green",
    "passes incomplete": "tab:orange",
    "not above the bowl": "tab:purple",
    "stopped": "tab:red",
    "error": "black",
}


def judge(report: Mapping[str, Any], spec: S.FsmSpec, scenario) -> dict[str, Any]:
    """Task completion of one run (see the module docstring): ``completed``, ``strict``, ``category`` (a key of
    :data:`OUTCOME_COLOURS`), ``reason`` (why not, or what was tolerated), ``tip_to_bowl_m``."""
    from lfdpipe.sim.scene import BOWL_RADIUS

    outcome = report.get("outcome")
    n_states = len(spec.states)
    visits = list(report.get("states", []))
    out = {"completed": False, "strict": False, "tip_to_bowl_m": None}
    if outcome == "error":
        return {**out, "category": "error", "reason": f"error: {report.get('reason', '')}"}
    if outcome != "completed":
        return {**out, "category": "stopped", "reason": f"stopped: {report.get('reason', '')}"}
    done = [v for v in visits if v.get("exit") not in (None, "stopped")]
    indices = [v["index"] for v in done]
    if indices != list(range(n_states)):
        missing = next((k for k in range(n_states) if k not in indices), n_states - 1)
        return {**out, "category": "passes incomplete" if spec.states[missing].exit.kind == "passes" else "stopped",
                "reason": f"state {missing} ({spec.states[missing].name}) not finished"}
    exits = {v["index"]: v["exit"] for v in done}
    tolerated = []
    for k, st in enumerate(spec.states):
        if st.exit.kind == "passes":
            made = int(report.get("n_passes", 0))
            if exits[k] != "passes":
                return {**out, "category": "passes incomplete",
                        "reason": f"state {k} (passes) timed out; {made} passes over the grater of {st.exit.passes}"}
            if made < st.exit.passes:
                return {**out, "category": "passes incomplete",
                        "reason": f"{made} passes over the grater of {st.exit.passes}"}
        elif exits[k] == "timeout":
            tolerated.append(f"state {k} ({st.name}) timed out")
    tip = report.get("end", {}).get("tip_m")
    if tip is None:
        return {**out, "category": "not above the bowl", "reason": "no end pose in the report"}
    bowl = np.asarray(scenario.bowl_position)
    off = float(np.hypot(tip[0] - bowl[0], tip[1] - bowl[1]))
    out["tip_to_bowl_m"] = round(off, 4)
    if off > BOWL_RADIUS or tip[2] < bowl[2]:
        where = f"{100 * off:.1f} cm from the bowl's centre" if off > BOWL_RADIUS else \
            f"{100 * (bowl[2] - tip[2]):.1f} cm below the rim"
        return {**out, "category": "not above the bowl", "reason": f"ends with the tip {where}"}
    return {**out, "completed": True, "strict": not tolerated, "category": "completed",
            "reason": "; ".join(tolerated) + (" (tip above the bowl)" if tolerated else "")}


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95 % by default); (0, 1) for ``n = 0``."""
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def summarise(rows: Sequence[Mapping[str, Any]], passes_per_run: int) -> dict[str, Any]:
    """Completion (rate, Wilson 95 % CI, strict rate), SP_ratio, grams per pass and failure reasons of ``rows``
    (one per run: :func:`judge`'s fields plus ``successful_passes``, ``n_passes``, ``grated_g``)."""
    n = len(rows)
    k = sum(bool(r["completed"]) for r in rows)
    lo, hi = wilson_interval(k, n)
    sp = sum(int(r["successful_passes"]) for r in rows)
    credited = sum(min(int(r["successful_passes"]), passes_per_run) for r in rows)  # at most N per run
    made = sum(int(r["n_passes"]) for r in rows)
    grams = [float(r["grated_g"]) for r in rows]
    failures = Counter(r["category"] for r in rows if not r["completed"])
    fig12 = Counter(f for r in rows for f in r.get("pass_failures", []))
    return {
        "n": n, "completed": k, "completion": k / n if n else float("nan"), "ci95": (lo, hi),
        "strict": sum(bool(r["strict"]) for r in rows),
        "successful_passes": sp, "passes_credited": credited, "passes_made": made,
        "passes_commanded": passes_per_run * n,
        "sp_ratio": credited / (passes_per_run * n) if n else float("nan"),
        "sp_per_made": sp / made if made else float("nan"),
        "grams": sum(grams), "grams_per_pass": sum(grams) / made if made else float("nan"),
        "grams_mean": float(np.mean(grams)) if grams else float("nan"),
        "grams_sd": float(np.std(grams, ddof=1)) if len(grams) > 1 else float("nan"),
        "failures": dict(sorted(failures.items())), "pass_failures": dict(sorted(fig12.items())),
    }


def passes_per_run(spec: S.FsmSpec) -> int:
    """Passes the spec commands per run (the ``passes`` of its repeated-pass states)."""
    return sum(st.exit.passes for st in spec.states if st.exit.kind == "passes")


@dataclass
class GeneralizationResult:
    """Everything the outputs are made of."""

    layouts: list[Layout]
    rejections: Counter
    variants: list[str]
    rows: list[dict[str, Any]]  # one per (variant, layout), in variant-major order
    summary: dict[str, dict[str, Any]]  # per variant; also per variant and group
    provenance: dict[str, Any]
    reports: list[dict[str, Any]] = field(default_factory=list, repr=False)
    training_xy: list[tuple[float, float]] = field(default_factory=list)


def run_row(layout: Layout, variant: str, report: Mapping[str, Any], spec: S.FsmSpec) -> dict[str, Any]:
    """One run's row: the layout's features, the variant, the run's numbers and :func:`judge`."""
    verdict = judge(report, spec, layout.scenario)
    return {**layout.features(), "variant": variant, "outcome": report.get("outcome"),
            "run_reason": report.get("reason", ""), **verdict,
            "successful_passes": int(report.get("successful_passes", 0)), "n_passes": int(report.get("n_passes", 0)),
            "grated_g": round(float(report.get("grated_g", 0.0)), 4), "duration_s": report.get("duration_s", 0.0),
            "wall_s": (report.get("timing") or {}).get("wall_s"),
            "pass_failures": [p["failure"] for p in report.get("passes", []) if p.get("failure")]}


GROUP_DRAWS = ("flange distance", "inclination", "height", "bowl distance", "length for its type", "mass")


def groups(rows: Sequence[Mapping[str, Any]], n_pass: int) -> dict[str, dict[str, Any]]:
    """:func:`summarise` of subsets of one variant's rows: inside the training support, outside it on each
    of :data:`GROUP_DRAWS`, outside on three or more draws, and per vegetable type."""
    def outside(r):
        return [d for d in r["outside_training"].split(";") if d]

    out = {"inside the training support": summarise([r for r in rows if not outside(r)], n_pass)}
    for d in GROUP_DRAWS:
        out[f"outside training: {d}"] = summarise([r for r in rows if d in outside(r)], n_pass)
    out["outside training on 3 or more draws"] = summarise([r for r in rows if len(outside(r)) >= 3], n_pass)
    for veg in ("carrot", "zucchini", "cucumber"):
        out[f"{veg}s"] = summarise([r for r in rows if r["vegetable"] == veg], n_pass)
    return out


def evaluate_generalization(spec: S.FsmSpec, layouts: Sequence[Layout], variants: Sequence[str] = ("amp",),
                            specs: Mapping[str, S.FsmSpec] | None = None, executor: Executor | None = None,
                            params=None, progress=None, on_result=None, store=None
                            ) -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[str, dict[str, Any]]]:
    """Run every variant on every layout; (rows, reports, summary). ``specs``: the variants' specs
    (:func:`variant_specs`; ``amp`` = ``spec`` when absent); ``on_result``, ``store``: :func:`evaluate_runs`'."""
    specs = dict(specs or {})
    specs.setdefault("amp", spec)
    missing = [v for v in variants if v not in specs]
    if missing:
        raise ValueError(f"no spec for variant(s) {missing}")
    docs = {v: specs[v].to_dict() for v in variants}
    tasks = [RunTask(v, lay.index, docs[v], lay.scenario, params, lay.noise_seed) for v in variants for lay in layouts]
    reports = evaluate_runs(tasks, executor, progress, on_result, store)
    by_index = {lay.index: lay for lay in layouts}
    rows = [run_row(by_index[t.layout], t.variant, r, specs[t.variant]) for t, r in zip(tasks, reports)]
    summary = {}
    for v in variants:
        vr = [r for r in rows if r["variant"] == v]
        n_pass = passes_per_run(specs[v])
        summary[v] = summarise(vr, n_pass)
        summary[v]["groups"] = groups(vr, n_pass)
    return rows, reports, summary


# ---------------------------------------------------------------------------
# Outputs


def _pct(x: float) -> str:
    return "–" if x != x else f"{100 * x:.1f} %"


def _num(x: float, fmt: str = ".2f") -> str:
    return "–" if x != x else format(x, fmt)


def summary_line(v: str, s: Mapping[str, Any]) -> str:
    """One row of the per-variant table."""
    lo, hi = s["ci95"]
    fails = ", ".join(f"{c} {k}" for k, c in s["failures"].items()) or "–"
    return (f"| {VARIANT_LABELS.get(v, v)} | {s['completed']} / {s['n']} | {_pct(s['completion'])} "
            f"| {_pct(lo)} – {_pct(hi)} | {s['strict']} | {s['passes_credited']} / {s['passes_commanded']} "
            f"({_pct(s['sp_ratio'])}) | {_pct(s['sp_per_made'])} | {_num(s['grams_per_pass'])} "
            f"| {_num(s['grams_mean'])} ± {_num(s['grams_sd'])} | {fails} |")


def distribution_table() -> list[str]:
    """The training and evaluation distributions side by side (Markdown lines)."""
    tr, ev = training_distribution(), EVALUATION
    lengths = ", ".join(f"{k} {lo:.2f}–{hi:.2f}" for k, (lo, hi) in tr["vegetable_length_m"].items())
    flange = ", ".join(f"{lo:.2f}–{hi:.2f}" for lo, hi in tr["flange_distance_m"])
    return [
        "| draw | training (`sim.variability.draw_setup`, the 18 demonstrations) | evaluation (this command) |",
        "|---|---|---|",
        "| vegetable type | by index: carrot, zucchini, cucumber in turn | uniform over the three |",
        f"| length (m) | the type's own range: {lengths} | uniform {ev.vegetable_length_m[0]:.2f}–"
        f"{ev.vegetable_length_m[1]:.2f} whatever the type |",
        f"| radius, mass | the type's radius range, moved to keep 50–110 g | mass uniform "
        f"{1000 * ev.vegetable_mass_kg[0]:.0f}–{1000 * ev.vegetable_mass_kg[1]:.0f} g, the radius of that length "
        f"and mass clipped to {1000 * ev.vegetable_radius_m[0]:.0f}–{1000 * ev.vegetable_radius_m[1]:.0f} mm |",
        "| start pose | `home` + uniform joint offsets `START_JITTER` | the same |",
        f"| grater position | {flange} m from the start flange (horizontal), uniform direction; pre-filter "
        f"{tr['grater_radius_m'][0]:.2f}–{tr['grater_radius_m'][1]:.2f} m from the base axis | uniform in area over "
        f"{ev.grater_radius_m[0]:.2f}–{ev.grater_radius_m[1]:.2f} m from the base axis, any bearing |",
        "| grater yaw | uniform over the circle | the same |",
        f"| inclination (°) | uniform {tr['inclination_deg'][0]:.0f}–{tr['inclination_deg'][1]:.0f} | uniform "
        f"{ev.inclination_deg[0]:.0f}–{ev.inclination_deg[1]:.0f} (the world's whole range) |",
        f"| lower board end above the table (m) | uniform {tr['clearance_m'][0]:.2f}–{tr['clearance_m'][1]:.2f} | "
        f"uniform {ev.clearance_m[0]:.2f}–{ev.clearance_m[1]:.2f} |",
        f"| bowl | {tr['bowl_distance_m'][0]:.2f}–{tr['bowl_distance_m'][1]:.2f} m from the grater, uniform "
        f"direction and yaw | {ev.bowl_distance_m[0]:.2f}–{ev.bowl_distance_m[1]:.2f} m, likewise |",
        "| kept when | `Scenario` accepts it and the IK check passes | the same checks |",
    ]


def to_markdown(result: GeneralizationResult, title: str) -> str:
    """``generalization.md``: provenance, distributions, the table per variant with CIs, groups, every layout."""
    prov = result.provenance
    n = len(result.layouts)
    lines = [f"# {title}", "",
             f"{n} unseen layouts (seed {prov['seed']}), {len(result.variants)} variant(s); spec "
             f"`{prov['spec']}` (behaviour sha256 `{prov['spec_behaviour_sha256'][:16]}…`); lfdpipe {prov['lfdpipe_version']}; "
             f"{prov['runs']} runs. "
             "Definitions and how each ablation is built: docs/generalization.md.", "",
             "## Results", "",
             "Completion: no stop, every state finished in order, the passes state by its own exit with all its "
             "passes made over the grater, and the vegetable's tip above the bowl at the end (a reach that ended by "
             "its timeout is tolerated; *strict* counts runs whose every state ended by its own condition). CI: "
             "Wilson 95 %. SP_ratio: successful passes (at most the spec's N per layout) over the spec's N passes per "
             "layout; SP / made: all successful passes over the passes the process model counted (it counts a "
             "stroke the blade cuts in two, or a return that slides down the blade, as two).", "",
             "| variant | completed | rate | 95 % CI | strict | successful passes (SP_ratio) | SP / made | g per pass "
             "| g per layout | failures |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    lines += [summary_line(v, result.summary[v]) for v in result.variants]
    lines += ["", "### By group", "",
              "Subsets of the same runs (empty ones left out); a layout is in every group of a draw it has outside "
              "the training range.", "",
              "| variant | group | completed | rate | 95 % CI | SP_ratio | g per pass |", "|---|---|---|---|---|---|---|"]
    for v in result.variants:
        for g, s in result.summary[v]["groups"].items():
            if not s["n"]:
                continue
            lo, hi = s["ci95"]
            ci = f"{_pct(lo)} – {_pct(hi)}" if s["n"] else "–"
            lines.append(f"| {VARIANT_LABELS.get(v, v)} | {g} | {s['completed']} / {s['n']} | {_pct(s['completion'])} "
                         f"| {ci} | {_pct(s['sp_ratio'])} | {_num(s['grams_per_pass'])} |")
    lines += ["", "### Failed passes (the process model's Fig. 12 categories)", "",
              "| variant | " + " | ".join(["missed the target", "incomplete slicing", "excessive force",
                                          "vegetable bent or broken"]) + " |", "|---|---|---|---|---|"]
    for v in result.variants:
        pf = result.summary[v]["pass_failures"]
        lines.append(f"| {VARIANT_LABELS.get(v, v)} | " + " | ".join(str(pf.get(c, 0)) for c in (
            "missed the target", "incomplete slicing", "excessive force", "vegetable bent or broken")) + " |")
    rej = result.rejections
    lines += ["", "## Layouts", "", *distribution_table(), "",
              f"Rejected draws on the way to the {n} layouts: {sum(rej.values())} ("
              + (", ".join(f"{k}: {c}" for k, c in rej.most_common()) or "none") + "). "
              f"Outside the training support (any of its draws): {sum(bool(lay.outside_training()) for lay in result.layouts)}"
              f" of {n}.", "",
              "![layouts](figures/generalization.png)", "", "## Every layout", ""]
    header = ["layout", "vegetable", "length (m)", "mass (g)", "grater (x, y, z) m", "from base (m)",
              "from start (m)", "yaw (°)", "incl. (°)", "bowl dist. (m)", "outside training"]
    header += [f"{v}" for v in result.variants]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    by = {(r["variant"], r["layout"]): r for r in result.rows}
    for lay in result.layouts:
        f = lay.features()
        cells = [str(lay.index), f["vegetable"], f"{f['length_m']:.3f}", f"{f['mass_g']:.0f}",
                 f"({f['grater_x_m']:.2f}, {f['grater_y_m']:.2f}, {f['grater_z_m']:.2f})", f"{f['grater_radius_m']:.2f}",
                 f"{f['flange_distance_m']:.2f}", f"{f['yaw_deg']:.0f}", f"{f['inclination_deg']:.0f}",
                 f"{f['bowl_distance_m']:.2f}", f["outside_training"].replace(";", ", ") or "–"]
        for v in result.variants:
            r = by[(v, lay.index)]
            mark = "✓" if r["completed"] else "✗"
            why = "" if r["completed"] and not r["reason"] else f" {r['reason']}"
            cells.append(f"{mark} {r['successful_passes']}/{r['n_passes']}, {r['grated_g']:.2f} g{why}".replace("|", "/"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


CSV_COLUMNS = ("variant", "layout", "vegetable", "length_m", "radius_m", "mass_g", "grater_x_m", "grater_y_m",
               "grater_z_m", "grater_radius_m", "flange_distance_m", "yaw_deg", "inclination_deg", "clearance_m",
               "bowl_x_m", "bowl_y_m", "bowl_distance_m", "outside_training", "outcome", "run_reason", "completed",
               "strict", "category", "reason", "tip_to_bowl_m", "successful_passes", "n_passes", "grated_g",
               "duration_s", "wall_s")


def rows_to_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    """One CSV row per run (:data:`CSV_COLUMNS`)."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(CSV_COLUMNS), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def plot_layouts(result: GeneralizationResult):
    """Top view of the layouts, one panel per variant, each grater (footprint) and bowl coloured by the
    run's outcome; the training graters (the demonstrations') as grey crosses."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Polygon, Rectangle

    from lfdpipe.sim.scene import BOWL_RADIUS, GRATER_HALF_WIDTH, GRATER_X_EXTENT, TABLE_X_RANGE, TABLE_Y_RANGE

    nv = len(result.variants)
    ncol = min(nv, 2)
    nrow = math.ceil(nv / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.6 * ncol, 4.9 * nrow + 0.6), squeeze=False)
    by = {(r["variant"], r["layout"]): r for r in result.rows}
    for ax in axes.flat[nv:]:
        ax.set_visible(False)
    for ax, v in zip(axes.flat, result.variants):
        ax.add_patch(Rectangle((TABLE_X_RANGE[0], TABLE_Y_RANGE[0]), TABLE_X_RANGE[1] - TABLE_X_RANGE[0],
                               TABLE_Y_RANGE[1] - TABLE_Y_RANGE[0], fill=False, ec="0.6", lw=0.8))
        ax.add_patch(Circle((0, 0), 0.07, color="0.3"))
        if result.training_xy:
            tx, ty = zip(*result.training_xy)
            ax.plot(tx, ty, "+", color="0.55", ms=7, mew=1.2, zorder=2)
        for lay in result.layouts:
            s, r = lay.scenario, by[(v, lay.index)]
            colour = OUTCOME_COLOURS[r["category"]]
            ci, h = math.cos(s.grater_inclination), np.array([math.cos(s.grater_yaw), math.sin(s.grater_yaw)])
            side = np.array([-h[1], h[0]])
            g = np.asarray(s.grater_position[:2])
            x0, x1 = GRATER_X_EXTENT[0] * ci, GRATER_X_EXTENT[1] * ci
            corners = [g + a * h + b * GRATER_HALF_WIDTH * side for a, b in ((x0, -1), (x1, -1), (x1, 1), (x0, 1))]
            ax.add_patch(Polygon(corners, closed=True, fc=colour, ec=colour, alpha=0.45, lw=0.8, zorder=3))
            ax.annotate("", xy=g + 0.06 * h, xytext=g - 0.03 * h, zorder=4,
                        arrowprops={"arrowstyle": "->", "color": colour, "lw": 0.8})
            b = np.asarray(s.bowl_position[:2])
            ax.add_patch(Circle(tuple(b), BOWL_RADIUS, fill=False, ec=colour, lw=0.9, alpha=0.8, zorder=3))
            ax.plot([g[0], b[0]], [g[1], b[1]], color=colour, lw=0.4, alpha=0.5, zorder=2)
            ax.text(g[0], g[1], str(lay.index), fontsize=5, ha="center", va="center", zorder=5)
        sm = result.summary[v]
        lo, hi = sm["ci95"]
        ax.set_title(f"{VARIANT_LABELS.get(v, v)}\n{sm['completed']}/{sm['n']} completed "
                     f"(95 % CI {100 * lo:.0f}–{100 * hi:.0f} %), SP {100 * sm['sp_ratio']:.0f} %", fontsize=9)
        ax.set_xlim(TABLE_X_RANGE[0] - 0.05, TABLE_X_RANGE[1] + 0.05)
        ax.set_ylim(TABLE_Y_RANGE[0] - 0.05, TABLE_Y_RANGE[1] + 0.05)
        ax.set_aspect("equal")
        ax.set_xlabel("base x (m)")
        ax.set_ylabel("base y (m)")
        ax.grid(alpha=0.2)
    handles = [Line2D([], [], marker="s", ls="", color=c, alpha=0.6, label=k) for k, c in OUTCOME_COLOURS.items()]
    handles.append(Line2D([], [], marker="+", ls="", color="0.55", label="training graters"))
    fig.suptitle("Unseen layouts, top view (grater footprint with its cutting direction, bowl circle)", fontsize=10)
    fig.tight_layout(rect=(0, 0.5 / fig.get_figheight(), 1, 1 - 0.45 / fig.get_figheight()))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 0.0))
    return fig


def result_document(result: GeneralizationResult) -> dict[str, Any]:
    """``generalization.json``: provenance, summary, layouts and rows (plain JSON)."""
    def plain(x):
        if isinstance(x, dict):
            return {str(k): plain(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [plain(v) for v in x]
        if isinstance(x, float) and x != x:
            return None
        if isinstance(x, (np.floating, np.integer)):
            return plain(x.item())
        return x

    return plain({"schema": GENERALIZATION_SCHEMA, "provenance": result.provenance, "summary": result.summary,
                  "rejections": dict(result.rejections), "variants": result.variants,
                  "layouts": [{**lay.features(), "noise_seed": lay.noise_seed, "tries": lay.tries,
                               "start_flange_m": list(lay.start_flange_m), "q_init": list(lay.scenario.q_init)}
                              for lay in result.layouts],
                  "rows": result.rows})


def training_graters(demos) -> list[tuple[float, float]]:
    """The demonstrations' grater positions (x, y, m, base) at their first sample."""
    out = []
    for d in demos:
        if "grater" in d.objects:
            p = d.objects["grater"].pos[0]
            out.append((float(p[0]), float(p[1])))
    return out


def write_outputs(result: GeneralizationResult, reports: Path, title: str) -> dict[str, Path]:
    """``generalization.md``, ``.csv``, ``.json`` and ``figures/generalization.png`` under ``reports``, atomically."""
    from lfdpipe.io import atomic_write_bytes, write_json
    from lfdpipe.report.figures import save_figure

    reports = Path(reports)
    paths = {"md": reports / "generalization.md", "csv": reports / "generalization.csv",
             "json": reports / "generalization.json", "figure": reports / "figures" / "generalization.png"}
    atomic_write_bytes(paths["md"], to_markdown(result, title).encode())
    atomic_write_bytes(paths["csv"], rows_to_csv(result.rows).encode())
    write_json(paths["json"], result_document(result))
    save_figure(plot_layouts(result), paths["figure"])
    return paths




def run_evaluate_generalization(cfg, n: int | None = None, seed: int | None = None, jobs: int | None = None,
                                variants: Sequence[str] | None = None, spec_path=None, progress=None,
                                executor: Executor | None = None, out=None, fresh: bool = False
                                ) -> tuple[GeneralizationResult, dict[str, Path]]:
    """The ``evaluate generalization`` stage: draw ``n`` layouts (default ``[evaluate.generalization]``), build
    the variants' specs, run them (``executor``, else a process pool of ``jobs`` workers, one per core by
    default, or in this process for one), write the outputs under ``out`` (default: the pipeline's
    reports folder). The Markdown holds no wall time or worker count (the JSON's provenance does), so
    the same inputs and seed write the same bytes on any machine. Returns the result and the paths
    written.

    Every run's report is stored in ``<work>/generalization/runs/`` as it ends, and a run whose stored
    report is of exactly the same simulation (:func:`run_identity`) is not run again, unless
    ``fresh``: a sweep that was stopped resumes, and writes what an uninterrupted one would. The
    provenance's ``reused`` counts them."""
    from concurrent.futures import ProcessPoolExecutor

    from lfdpipe import __version__
    from lfdpipe.io import load_demoset, write_json
    from lfdpipe.progress import SILENT
    from lfdpipe.replay.run import load_spec

    progress = progress or SILENT
    gcfg = cfg.evaluate.generalization
    n = gcfg.n if n is None else n
    seed = gcfg.seed if seed is None else seed
    variants = list(gcfg.variants if variants is None else variants)
    unknown = [v for v in variants if v not in GENERALIZATION_VARIANTS]
    if unknown or not variants:
        from lfdpipe.errors import ConfigError

        raise ConfigError(None, f"--variants: expected some of {', '.join(GENERALIZATION_VARIANTS)}, got {variants}")
    spec_path = Path(spec_path or cfg.pipeline.fsm)
    spec = load_spec(spec_path)  # validated before any simulation
    wall = time.perf_counter()
    specs = variant_specs(spec, variants, cfg)
    spec_dir = cfg.pipeline.work / "generalization"
    for v, sp in specs.items():
        if v != "amp":
            write_json(spec_dir / f"fsm_{v}.json", sp.to_dict())
    layouts, rejections = draw_layouts(n, seed)
    from lfdpipe.sweep import ResultStore

    store = ResultStore(spec_dir / "runs", fresh=fresh)

    def run(pool):
        return evaluate_generalization(spec, layouts, variants, specs, pool, progress=progress, store=store)

    from lfdpipe.parallel import default_jobs

    jobs = jobs or default_jobs(n * len(variants))
    log.info("generalization: %d layouts, seed %d, variants %s, spec %s, %s", n, seed, variants, spec_path,
             "on the executor given" if executor is not None else f"{jobs} job(s)")
    if executor is not None or jobs <= 1:
        rows, reports, summary = run(executor)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            rows, reports, summary = run(pool)
    wall = time.perf_counter() - wall
    try:
        training = training_graters(load_demoset(cfg.pipeline.demos, stage="evaluate generalization"))
    except Exception:  # the figure's grey crosses only
        training = []
    provenance = {"spec": shown_path(spec_path), "spec_behaviour_sha256": spec_sha(spec), "seed": seed, "n": n,
                  "variants": variants, "variant_spec_behaviour_sha256": {v: spec_sha(sp) for v, sp in specs.items()},
                  "jobs": jobs if executor is None else "executor", "lfdpipe_version": __version__,
                  "pipeline": shown_path(cfg.path), "runs": len(rows), "reused": store.reused,
                  "wall_s": round(wall, 1),
                  "distribution": {"evaluation": asdict(EVALUATION), "training": training_distribution()}}
    result = GeneralizationResult(layouts, rejections, variants, rows, summary, provenance, reports, training)
    paths = write_outputs(result, cfg.pipeline.reports if out is None else Path(out),
                          f"Generalisation of {cfg.pipeline.name}: {n} unseen layouts, {len(variants)} variant(s)")
    return result, paths
