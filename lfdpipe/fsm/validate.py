"""Checks of an ``fsm.json``: the JSON Schema, then what a schema cannot say.

Semantic checks: every SEDS model satisfies the stability conditions (A_k + A_kᵀ ≺ 0,
b_k = −A_k x*, Σ_k ≻ 0, consistent with its GMM: :meth:`lfdpipe.models.seds.SEDS.check_stability`);
every GMM has positive priors summing to 1 and symmetric positive-definite covariances of the
declared dimension; quaternions are unit; every state's frame is a declared frame; the force
profiles are exactly the force axes; a state's name and legs agree with its variables and exit
(``reach``: no force axis, one ``reach`` leg; ``contact``: force axes, one ``press`` leg;
``passes``: exit ``passes``, ``stroke`` and ``return`` legs); the transitions chain the states. Each problem is
reported with its JSON path.
"""

from __future__ import annotations

import math

from typing import Any

import numpy as np

from lfdpipe.config import AXES
from lfdpipe.fsm import spec as S


def schema_problems(data: Any) -> list[str]:
    """Violations of the shipped JSON Schema of the document's version (``lfdpipe.fsm/3`` for several arms,
    else ``lfdpipe.fsm/2``), as ``"$.path: message"`` (at most 20)."""
    from lfdpipe.fsm.schema import shipped
    from lfdpipe.io import json_schema_problems

    version = S.ARMS_SCHEMA if isinstance(data, dict) and data.get("schema") == S.ARMS_SCHEMA else S.FSM_SCHEMA
    return json_schema_problems(shipped(version), data, limit=20)


def _gmm_problems(g: S.Gmm, path: str, n_in: int | None = None, n_out: int | None = None) -> list[str]:
    out = []
    D = len(g.inputs) + len(g.outputs)
    if n_in is not None and len(g.inputs) != n_in:
        out.append(f"{path}.inputs: expected {n_in} inputs, got {len(g.inputs)}")
    if n_out is not None and len(g.outputs) != n_out:
        out.append(f"{path}.outputs: expected {n_out} outputs, got {len(g.outputs)}")
    try:
        pri, mu, cov = (np.asarray(g.priors, float), np.asarray(g.means, float), np.asarray(g.covariances, float))
    except ValueError:
        return out + [f"{path}: means or covariances are ragged arrays"]
    K = pri.size
    if mu.shape != (K, D):
        return out + [f"{path}.means: expected shape ({K}, {D}), got {mu.shape}"]
    if cov.shape != (K, D, D):
        return out + [f"{path}.covariances: expected shape ({K}, {D}, {D}), got {cov.shape}"]
    if not np.all(np.isfinite(mu)) or not np.all(np.isfinite(cov)) or not np.all(np.isfinite(pri)):
        return out + [f"{path}: non-finite values"]
    if np.any(pri <= 0) or abs(pri.sum() - 1) > 1e-6:
        out.append(f"{path}.priors: expected positive weights summing to 1, got sum {pri.sum():.9g}")
    from lfdpipe.models.gmr import min_correlation_eigenvalue

    min_eig = min_correlation_eigenvalue(cov)   # scale-free: the units of a GMM's columns differ
    for k in range(K):
        if np.abs(cov[k] - cov[k].T).max() > 1e-9 * max(1.0, np.abs(cov[k]).max()):
            out.append(f"{path}.covariances[{k}]: not symmetric")
        elif not min_eig[k] > 0:
            out.append(f"{path}.covariances[{k}]: not positive definite")
    return out


def _seds_problems(m: S.Seds, path: str, d: int = 3) -> list[str]:
    from lfdpipe.errors import LfdpipeError

    if len(m.attractor) != d:
        return [f"{path}.attractor: expected {d} values, got {len(m.attractor)}"]
    try:
        m.to_model()
    except LfdpipeError as exc:
        return [f"{path}: {exc.message}"]
    except ValueError as exc:
        return [f"{path}: malformed arrays ({exc})"]
    return []


def _quat_problems(q: list[float], path: str) -> list[str]:
    n = float(np.linalg.norm(q))
    return [] if abs(n - 1.0) < 1e-6 else [f"{path}: quaternion norm is {n:.9g}, expected 1"]


def semantic_problems(spec: S.FsmSpec) -> list[str]:
    """What the schema cannot check (see the module docstring)."""
    out = []
    names = [f.name for f in spec.frames]
    if len(set(names)) != len(names):
        out.append("$.frames: frame names repeat")
    if names and names[0] != "base":
        out.append(f"$.frames[0].name: expected 'base' first, got {names[0]!r}")
    if spec.tcp is not None:
        if not np.all(np.isfinite(spec.tcp.offset_m)) or not np.all(np.isfinite(spec.tcp.sd_m)):
            out.append("$.tcp: expected finite offset_m and sd_m")
        elif min(spec.tcp.sd_m) < 0:
            out.append("$.tcp.sd_m: expected standard deviations >= 0")
    for k, st in enumerate(spec.states):
        p = f"$.states[{k}]"
        if st.index != k:
            out.append(f"{p}.index: expected {k}, got {st.index}")
        if st.frame not in names:
            out.append(f"{p}.frame: {st.frame!r} is not one of the frames {names}")
        force_axes = [a for a in AXES if getattr(st.variables, a) == "force"]
        kind = "passes" if st.exit.kind == "passes" else ("contact" if force_axes else "reach")
        if st.name != kind:
            out.append(f"{p}.name: expected {kind!r} for a state with force axes {force_axes} and exit "
                       f"{st.exit.kind!r}, got {st.name!r}")
        leg_names = {"passes": ["stroke", "return"], "contact": ["press"], "reach": ["reach"]}[kind]
        if [leg.name for leg in st.legs] != leg_names:
            out.append(f"{p}.legs: expected legs {leg_names} in a {kind!r} state, got {[leg.name for leg in st.legs]}")
        profiled = [fp.axis for fp in st.force]
        if sorted(profiled) != sorted(force_axes):
            out.append(f"{p}.force: expected one profile per force axis {force_axes}, got {profiled}")
        for j, fp in enumerate(st.force):
            out += _gmm_problems(fp.model, f"{p}.force[{j}].model", 3, 1)
        out += _gmm_problems(st.stiffness.model, f"{p}.stiffness.model", 3, 3)
        if not st.stiffness.map.min < st.stiffness.map.max:
            out.append(f"{p}.stiffness.map: expected min < max")
        for j, leg in enumerate(st.legs):
            q = f"{p}.legs[{j}]"
            out += _quat_problems(leg.attractor.quaternion, f"{q}.attractor.quaternion")
            if leg.orientation_frame not in names:
                out.append(f"{q}.orientation_frame: {leg.orientation_frame!r} is not one of the frames {names}")
            out += _seds_problems(leg.motion.position, f"{q}.motion.position")
            out += _seds_problems(leg.motion.orientation, f"{q}.motion.orientation")
            out += _gmm_problems(leg.motion.coupling, f"{q}.motion.coupling", 1, 3)
            if not np.allclose(leg.motion.position.attractor, leg.attractor.position, atol=1e-6):
                out.append(f"{q}.motion.position.attractor: differs from the leg's attractor position")
        if st.exit.kind == "attractor" and st.exit.passes != 1:
            out.append(f"{p}.exit.passes: expected 1 for kind 'attractor', got {st.exit.passes}")
    sources = [t.source for t in spec.transitions]
    if sorted(sources) != list(range(len(spec.states))):
        out.append(f"$.transitions: expected one transition from every state 0..{len(spec.states) - 1}, got sources {sources}")
    for j, t in enumerate(spec.transitions):
        if t.target is not None and not 0 <= t.target < len(spec.states):
            out.append(f"$.transitions[{j}].target: {t.target} is not a state index")
    if spec.transitions and all(t.target is not None for t in spec.transitions):
        out.append("$.transitions: no transition ends the task (target null)")
    return out


def arms_problems(spec: S.ArmsSpec) -> list[str]:
    """What the schema cannot check in a spec of several arms: every arm's skill as :func:`semantic_problems`
    (paths ``$.arms[i].skill…``), unique arm names, and per coupling: known and distinct arms, a state of the
    passive arm, a frame of it, 3 → 3 GMMs whose inputs are the active arm's force."""
    out = []
    names = [a.name for a in spec.arms]
    if len(set(names)) != len(names):
        out.append(f"$.arms: arm names repeat: {names}")
    for i, arm in enumerate(spec.arms):
        out += [f"$.arms[{i}].skill{p[1:]}" for p in semantic_problems(arm.skill)]
        if arm.skill.task != spec.task:
            out.append(f"$.arms[{i}].skill.task: {arm.skill.task!r} differs from the task {spec.task!r}")
    for j, c in enumerate(spec.couplings):
        p = f"$.couplings[{j}]"
        if c.active not in names or c.passive not in names or c.active == c.passive:
            out.append(f"{p}: expected two different arms of {names}, got active {c.active!r}, passive {c.passive!r}")
            continue
        passive = spec.arm(c.passive)
        if not 0 <= c.state < len(passive.states):
            out.append(f"{p}.state: {c.state} is not a state of arm {c.passive!r} ({len(passive.states)} states)")
        if c.frame not in [f.name for f in passive.frames]:
            out.append(f"{p}.frame: {c.frame!r} is not a frame of arm {c.passive!r}")
        for name, g in (("force", c.force), ("stiffness", c.stiffness)):
            out += _gmm_problems(g, f"{p}.{name}", 3, 3)
            if not all(x.startswith("F_A_") for x in g.inputs):
                out.append(f"{p}.{name}.inputs: expected the active arm's force F_A_x, F_A_y, F_A_z, got {g.inputs}")
    keys = [(c.passive, c.state) for c in spec.couplings]
    if len(set(keys)) != len(keys):
        out.append("$.couplings: two couplings for one state of a passive arm")
    for j, c in enumerate(spec.cycles):
        p = f"$.cycles[{j}]"
        if c.arm not in names:
            out.append(f"{p}.arm: {c.arm!r} is not one of the arms {names}")
            continue
        skill = spec.arm(c.arm)
        if not 0 <= c.state < len(skill.states):
            out.append(f"{p}.state: {c.state} is not a state of arm {c.arm!r} ({len(skill.states)} states)")
        if c.frame not in [f.name for f in skill.frames if f.kind in S.OBJECT_KINDS]:
            out.append(f"{p}.frame: {c.frame!r} is not an object frame of arm {c.arm!r}")
        if c.after_arm and (c.after_arm not in names or c.after_arm == c.arm
                            or not 0 <= c.after_state < len(spec.arm(c.after_arm).states)):
            out.append(f"{p}.after_arm: {c.after_arm!r} state {c.after_state} is not a state of another arm")
        if abs(math.sqrt(sum(v * v for v in c.quaternion)) - 1.0) > 1e-6:
            out.append(f"{p}.quaternion: not a unit quaternion")
    if len({(c.arm, c.state) for c in spec.cycles}) != len(spec.cycles):
        out.append("$.cycles: two cycles for one state of an arm")
    return out


def validate_document(data: Any) -> tuple[S.FsmSpec | S.ArmsSpec | None, list[str]]:
    """Schema first (of the document's version); if it passes, the typed spec and its semantic problems."""
    problems = schema_problems(data)
    if problems:
        return None, problems
    spec = S.spec_from_dict(data)
    return spec, (arms_problems(spec) if isinstance(spec, S.ArmsSpec) else semantic_problems(spec))
