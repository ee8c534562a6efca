"""``lfdpipe evaluate transport``: the joint-transport skill over many random runs, against two baselines.

Every run is one :class:`Scenario` (drawn from ``SeedSequence(seed)``'s i-th child): the partner's walking
plan (:func:`~lfdpipe.sim.transport.carriers.draw_intention`), the ball's start on the table, 0–``pushes``
pushes on the ball (a horizontal velocity change of ``push_speed_m_s`` in a random direction, as a 0.1 s
force), the robot's walking disturbance (amplitudes × a drawn scale, a drawn phase), and the partner's own ball
goal (the robot's goal moved by ``partner_goal_offset_m`` in a random direction; used only by the
equal-collaboration modes). Each scenario runs in every mode (:data:`MODES`), so the modes are compared on
the same partner, ball and disturbances:

=====================  =======================================================================================
``vision_haptics``     the paper's system: admittance (the spec's M, B, K), FSM on x, y, φ_z, vision PD on z, φ_x
``passive_follower``   haptics only: the same admittance and FSM, z and φ_x held level (no vision task)
``vision_only``        vision only: the vision PD on z, φ_x, x, y, φ_z held, stiff (K = 3000 N/m, 150 N·m/rad
                       on every DOF) and force-blind (no haptic compliance, no cues)
``equal``              ``vision_haptics`` with a partner who keeps the ball at their own goal (equal collaboration)
``equal_compliant``    ``equal`` with the robot's z and φ_x stiffness and damping × ``compliance`` (the paper's
                       remedy: a more compliant robot)
=====================  =======================================================================================

The partner never keeps the ball in the first three modes (the paper's partner was told to be "passive").

Metrics per run (:func:`run_metrics`): ``ball_kept`` (the ball's centre never left the table top);
``t_fell`` s; ``ball_rms_m``: RMS distance of the true ball to the robot's goal while on the table
(``ball_rms_partner_goal_m``: to the partner's own goal, equal-collaboration modes only);
``partner_mean_n`` / ``partner_peak_n``: mean and peak norm of the interaction force at the partner's hand
(tared: minus the settled carrying force); ``robot_weight_share``: the robot's mean vertical carrying force
over the weight of table and ball; ``robot_fz_n`` and ``robot_tx_nm``: mean vertical force and roll torque at
the robot's grip (the paper's Fig. 9: F_z ≈ 12 N, τ_x ≈ 0); ``travel_m``: the table's path length;
``plan_m``: what the partner's plan would cover in the time (their speed × time), ``progress`` = ratio.
Runs stop when the ball fell; force metrics are over the time run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lfdpipe.progress import SILENT, Progress

__all__ = ["COLUMNS", "MODES", "Scenario", "draw_scenarios", "run_evaluate_transport", "run_metrics", "run_one",
           "summarise"]

MODES = ("vision_haptics", "passive_follower", "vision_only", "equal", "equal_compliant")
COLUMNS = ("scenario", "mode", "ball_kept", "t_fell", "ball_rms_m", "ball_rms_partner_goal_m", "partner_mean_n", "partner_peak_n",
           "robot_weight_share", "robot_fz_n", "robot_tx_nm", "travel_m", "plan_m", "progress", "fsm_transitions")
STIFF_K = (3000.0, 3000.0, 3000.0, 150.0, 150.0, 150.0)
STIFF_B = (600.0, 600.0, 600.0, 30.0, 30.0, 30.0)


@dataclass(frozen=True)
class Scenario:
    """One random run setup (see the module docstring). Lengths m, times s, forces N, angles rad."""

    index: int
    intention: Any  # Intention
    ball_xy: tuple[float, float]
    pushes: tuple[Any, ...]  # BallPush
    gait_scale: float
    gait_phase: float
    partner_goal: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "intention": self.intention.to_dict(), "ball_xy": list(self.ball_xy),
                "pushes": [p.to_dict() for p in self.pushes], "gait_scale": self.gait_scale,
                "gait_phase": self.gait_phase, "partner_goal": list(self.partner_goal)}


def draw_scenarios(cfg, goal: Sequence[float]) -> list[Scenario]:
    """``cfg.n`` scenarios of a :class:`~lfdpipe.config.TransportEvalConfig` (scenario i from child i of
    ``SeedSequence(cfg.seed)``), around the robot's ``goal`` (x_d, y_d), m."""
    from lfdpipe.sim.transport.carriers import draw_intention
    from lfdpipe.sim.transport.world import BallPush, WorldConfig

    ball_mass = WorldConfig().ball.mass_kg
    out = []
    for i, child in enumerate(np.random.SeedSequence(cfg.seed).spawn(cfg.n)):
        rng = np.random.default_rng(child)
        intention = draw_intention(rng, cfg.duration_s)
        ball = (float(rng.uniform(*cfg.ball_x_m)), float(rng.uniform(*cfg.ball_y_m)))
        pushes = []
        for _ in range(int(rng.integers(0, cfg.pushes + 1))):
            t = float(rng.uniform(1.0, cfg.duration_s - 1.0))
            speed, ang = float(rng.uniform(*cfg.push_speed_m_s)), float(rng.uniform(0, 2 * math.pi))
            force = ball_mass * speed / 0.1
            pushes.append(BallPush(t, (force * math.cos(ang), force * math.sin(ang)), 0.1))
        ang = float(rng.uniform(0, 2 * math.pi))
        pg = (goal[0] + cfg.partner_goal_offset_m * math.cos(ang), goal[1] + cfg.partner_goal_offset_m * math.sin(ang))
        out.append(Scenario(i, intention, ball, tuple(sorted(pushes, key=lambda p: p.t)),
                            float(rng.uniform(*cfg.gait_scale)), float(rng.uniform(0, 2 * math.pi)), pg))
    return out


def robot_for_mode(spec, mode: str, gait, compliance: float = 0.3):
    """The robot carrier of ``mode`` (:data:`MODES`) for ``spec``."""
    from lfdpipe.sim.transport.carriers import RobotCarrier
    from lfdpipe.transport.admittance import AdmittanceParams
    from lfdpipe.transport.control import TransportController

    params = AdmittanceParams.from_spec(spec.admittance)
    if mode == "vision_only":
        params = AdmittanceParams(params.mass, np.array(STIFF_B), np.array(STIFF_K))
        return RobotCarrier(params, TransportController(spec, fsm=False), gait=gait, haptics=False)
    if mode == "equal_compliant":
        b, k = params.damping.copy(), params.stiffness.copy()
        b[[2, 3]] *= compliance
        k[[2, 3]] *= compliance
        params = AdmittanceParams(params.mass, b, k)
    return RobotCarrier(params, TransportController(spec, vision=(mode != "passive_follower")), gait=gait)


def run_one(spec, scenario: Scenario, mode: str, duration_s: float, compliance: float = 0.3):
    """Run ``scenario`` in ``mode``: the :class:`~lfdpipe.sim.transport.world.TransportTrace`."""
    from lfdpipe.sim.transport.carriers import BallGoal, Gait, HumanCarrier
    from lfdpipe.sim.transport.world import TransportWorld

    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    g = Gait()
    s = scenario.gait_scale
    gait = Gait(step_hz=g.step_hz, vertical_m=g.vertical_m * s, lateral_m=g.lateral_m * s, roll_rad=g.roll_rad * s,
                phase=scenario.gait_phase)
    robot = robot_for_mode(spec, mode, gait, compliance)
    goal = BallGoal(goal_m=scenario.partner_goal) if mode.startswith("equal") else None
    human = HumanCarrier(scenario.intention, ball_goal=goal)
    rng = np.random.default_rng(np.random.SeedSequence([scenario.index, MODES.index(mode), 17]))
    world = TransportWorld(robot, human, ball_xy=scenario.ball_xy, pushes=scenario.pushes, rng=rng,
                           scenario={"scenario": scenario.to_dict(), "mode": mode})
    return world.run(duration_s)


def run_metrics(trace, goal: Sequence[float], plan_speed: np.ndarray | None = None,
                partner_goal: Sequence[float] | None = None) -> dict[str, Any]:
    """The metrics of one run (module docstring). ``plan_speed`` (n,) m/s: the partner's planned speed;
    ``partner_goal`` (2,) m: the partner's own ball goal (equal collaboration), else None."""
    from lfdpipe.sim.transport.world import WorldConfig

    wc = WorldConfig()
    weight = (wc.table.mass_kg + wc.ball.mass_kg) * 9.81
    on = trace.on_table
    err = trace.ball_table[on, :2] - np.asarray(goal, dtype=float)
    rear, front = ("rear", "front") if trace.kinds["rear"] == "robot" else ("front", "rear")
    fp = trace.wrench[front][:, :3] - trace.wrench[front][0, :3]
    fmag = np.linalg.norm(fp, axis=1)
    robot_fz = -trace.wrench[rear][:, 2]
    steps = np.linalg.norm(np.diff(trace.table_pos[:, :2], axis=0), axis=1)
    dt = 1.0 / trace.rate_hz
    plan = float(np.sum(plan_speed[: trace.t.size]) * dt) if plan_speed is not None else float("nan")
    travel = float(steps.sum())
    fsm = trace.status[rear].get("fsm_state")
    switches = int(np.sum(fsm[1:] != fsm[:-1])) if fsm is not None and fsm.size > 1 else 0
    err_p = trace.ball_table[on, :2] - np.asarray(partner_goal, dtype=float) if partner_goal is not None else None
    return {"ball_kept": bool(trace.ball_kept), "t_fell": trace.t_fell,
            "ball_rms_m": float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))) if err.size else float("nan"),
            "ball_rms_partner_goal_m": (float(np.sqrt(np.mean(np.sum(err_p ** 2, axis=1))))
                                        if err_p is not None and err_p.size else float("nan")),
            "partner_mean_n": float(fmag.mean()), "partner_peak_n": float(fmag.max()),
            "robot_weight_share": float(robot_fz.mean() / weight), "robot_fz_n": float(robot_fz.mean()),
            "robot_tx_nm": float(trace.wrench_walking[rear][:, 3].mean()), "travel_m": travel, "plan_m": plan,
            "progress": travel / plan if plan > 0 else float("nan"), "fsm_transitions": switches}


def plan_speed(intention, t: np.ndarray) -> np.ndarray:
    """The partner's planned speed at times ``t`` (the phase's speed, no ramps), m/s."""
    return np.array([intention.at(float(x)).speed for x in t])


def evaluate(spec, scenarios: Sequence[Scenario], modes: Sequence[str], duration_s: float, compliance: float,
             progress: Progress = SILENT, keep: Sequence[tuple[int, str]] = ()) -> tuple[list[dict], dict]:
    """Every scenario in every mode: the rows (:data:`COLUMNS`) and the traces of the ``keep`` runs."""
    rows, kept = [], {}
    goal = spec.vision.goal_m
    progress.start("transport runs", len(scenarios) * len(modes))
    t_plan = np.arange(int(round(duration_s * 100)) + 1) / 100.0
    for sc in scenarios:
        speeds = plan_speed(sc.intention, t_plan)
        for mode in modes:
            trace = run_one(spec, sc, mode, duration_s, compliance)
            own = sc.partner_goal if mode.startswith("equal") else None
            rows.append({"scenario": sc.index, "mode": mode, **run_metrics(trace, goal, speeds, own)})
            if (sc.index, mode) in keep:
                kept[(sc.index, mode)] = trace
            progress.advance()
    return rows, kept


def _stat(values: Sequence[float]) -> dict[str, float]:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"mean": float("nan"), "sd": float("nan"), "n": 0}
    return {"mean": float(v.mean()), "sd": float(v.std(ddof=1)) if v.size > 1 else 0.0, "n": int(v.size)}


def _wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a share ``k / n`` (95 %)."""
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return mid - half, mid + half


def summarise(rows: Sequence[dict]) -> dict[str, dict[str, Any]]:
    """Per mode: the share of runs keeping the ball (with its 95 % Wilson interval) and mean ± SD of the rest."""
    out = {}
    for mode in dict.fromkeys(r["mode"] for r in rows):
        rs = [r for r in rows if r["mode"] == mode]
        k = sum(r["ball_kept"] for r in rs)
        lo, hi = _wilson(k, len(rs))
        out[mode] = {"runs": len(rs), "ball_kept": {"share": k / len(rs), "low": lo, "high": hi},
                     **{c: _stat([r[c] for r in rs]) for c in COLUMNS[4:]}}
    return out


def run_evaluate_transport(cfg, n: int | None = None, seed: int | None = None, spec_path: Path | None = None,
                           out: Path | None = None, progress: Progress = SILENT,
                           command: str = "lfdpipe evaluate transport") -> tuple[dict[str, Any], dict[str, Path]]:
    """The ``evaluate transport`` stage: load the spec (refusing eq. 10 violations), run, summarise, report.

    Writes ``<reports>/report.md``, ``runs.csv``, ``summary.json`` and ``figures/fig7_ball_path.png``,
    ``fig8_vision_dofs.png``, ``fig9_wrench.png``; returns the result document and the paths.
    """
    from dataclasses import replace

    from lfdpipe.io import atomic_write_bytes, finite_json, shown_path, write_json
    from lfdpipe.transport.report import figures, rows_to_csv, to_markdown
    from lfdpipe.transport.spec import load_spec

    ecfg = cfg.evaluate.transport
    if n is not None:
        ecfg = replace(ecfg, n=int(n))
    if seed is not None:
        ecfg = replace(ecfg, seed=int(seed))
    if cfg.source.generator is not None and ecfg.seed == cfg.source.seed:
        from lfdpipe.errors import ConfigError

        raise ConfigError(cfg.path, f"[evaluate.transport] seed = {ecfg.seed} is the demonstrations' [source] seed: "
                                    f"the evaluation's scenarios must be drawn independently of them")
    path = Path(spec_path) if spec_path is not None else (
        cfg.pipeline.processed / "transport.json" if ecfg.spec is None else Path(ecfg.spec))
    spec = load_spec(path)
    scenarios = draw_scenarios(ecfg, spec.vision.goal_m)
    keep = [(0, m) for m in MODES]
    rows, traces = evaluate(spec, scenarios, MODES, ecfg.duration_s, ecfg.compliance, progress, keep)
    summary = summarise(rows)
    prov = {"task": cfg.pipeline.name, "command": command, "spec": shown_path(path),
            "spec_provenance": spec.provenance.__dict__ | {"inputs": dict(sorted(spec.provenance.inputs.items()))},
            "config": ecfg.to_dict(), "modes": list(MODES), "columns": list(COLUMNS)}
    result = {"schema": "lfdpipe.evaluate-transport/1", "summary": summary, "rows": rows, "provenance": prov,
              "scenarios": [s.to_dict() for s in scenarios]}
    reports = Path(out) if out is not None else cfg.pipeline.reports
    (reports / "figures").mkdir(parents=True, exist_ok=True)
    paths = {"md": reports / "report.md", "csv": reports / "runs.csv", "json": reports / "summary.json"}
    paths.update(figures(traces, spec, reports / "figures"))
    atomic_write_bytes(paths["md"], to_markdown(summary, rows, prov, spec, traces, reports).encode())
    atomic_write_bytes(paths["csv"], rows_to_csv(rows).encode())
    write_json(paths["json"], finite_json(result))
    return result, paths

