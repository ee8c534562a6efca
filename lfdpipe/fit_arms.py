"""The skill of several arms (Pais & Billard, HRI 2014): one state machine per arm, and the passive arm's
force and stiffness coupled to the active arm's force (``lfdpipe.fsm/3``, :class:`~lfdpipe.fsm.spec.ArmsSpec`).

Inputs: the ingested and aligned demonstrations of several arms, every arm's segmentation and criteria on
the clock they share, and the arm dominance (``lfdpipe dominance``). Output: an ``ArmsSpec``.

- **Every arm's skill** is the single-arm fit (:func:`lfdpipe.fit.fit_skill`) of its view: that arm as the
  end effector, the shared objects and the other arms' end effectors as frames (a frame named after an
  arm has that arm's pose topic as its source). It is a complete ``lfdpipe.fsm/2`` spec.
- **Couplings.** For every state of every arm, the dominance over the state's samples gives each arm's role
  (:func:`lfdpipe.dominance.state_roles`). Where another arm *leads* the state (it is active in some variable
  and passive in none) and this arm is active in none, this arm is *passive* there: its force and stiffness
  factor become GMR of the leader's sensed force, ``p(F_P, F_A)`` and ``p(λ_P, F_A)``
  (:func:`lfdpipe.models.coupling.fit_coupling`, the samples of every aligned demonstration over the state).
  Both arms need a force sensor (F_A is the input, F_P the output); a state without one keeps its own
  models only.
- **The coupling frame** is the passive state's frame when the active arm's force can be expressed in it
  too (``base`` or a shared object), else ``base``: it may be the active arm itself, whose view has no
  frame of its own end effector.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

from lfdpipe.config import FitConfig
from lfdpipe.errors import InputError
from lfdpipe.fit import FitReport, fit_skill
from lfdpipe.fsm import spec as S
from lfdpipe.records import Criteria, Dominance, MultiArmDemoSet, Segmentation


def coupling_frame(state_frame: str, active: Criteria, passive: Criteria) -> str:
    """The frame a coupling's forces are expressed in (module docstring)."""
    return state_frame if state_frame in active.frames and state_frame in passive.frames else "base"


def _gmm(mixture) -> S.Gmm:
    d = mixture.to_dict()
    return S.Gmm(inputs=d["inputs"], outputs=d["outputs"], priors=d["priors"], means=d["means"],
                 covariances=d["covariances"])


def fit_couplings(aligned: MultiArmDemoSet, segs: Mapping[str, Segmentation], crits: Mapping[str, Criteria],
                  dom: Dominance, min_share: float, seed: int = 0) -> list[S.PassiveCoupling]:
    """Every passive arm state's coupling to the state's leader (module docstring), in arm and state order."""
    from lfdpipe.dominance import state_roles
    from lfdpipe.models.coupling import coupling_samples, fit_coupling

    out = []
    for passive in aligned.arm_names:
        for st in segs[passive].states:
            (roles,) = state_roles(dom, [(st.start_index, st.end_index)], min_share)
            active = roles.leader
            if active is None or active == passive or "active" in roles.roles[passive].values():
                continue
            if "force" not in crits[active].variables or "force" not in crits[passive].variables:
                continue
            frame = coupling_frame(st.frame, crits[active], crits[passive])
            fa, fp, kp = coupling_samples(aligned.arm(active), aligned.arm(passive), crits[passive], frame,
                                          st.start_index, st.end_index)
            c = fit_coupling(fa, fp, kp, frame, random_state=seed)
            out.append(S.PassiveCoupling(active=active, passive=passive, state=st.index, frame=frame,
                                         force=_gmm(c.force), stiffness=_gmm(c.stiffness)))
    return out


def fit_arms(demos: MultiArmDemoSet, segs: Mapping[str, Segmentation], aligned: MultiArmDemoSet,
             crits: Mapping[str, Criteria], dom: Dominance, options: FitConfig = FitConfig(), *,
             min_share: float = 0.5, task: str = "task", frame_sources: Mapping[str, str] | None = None,
             provenance: Mapping[str, Any] | None = None,
             progress: Callable[[str], None] | None = None) -> tuple[S.ArmsSpec, dict[str, FitReport]]:
    """Every arm's skill and the couplings (module docstring).

    Parameters
    ----------
    demos, aligned : MultiArmDemoSet
        The ingested demonstrations (own clocks) and the aligned ones (the shared clock).
    segs, crits : mapping arm → Segmentation, Criteria
        Every arm's segmentation and criteria (``io.load_arm_segments``, ``io.load_arm_criteria``).
    dom : Dominance
        The arm dominance on the shared clock (``lfdpipe dominance``).
    frame_sources : mapping, optional
        Where a runtime reads each frame's pose: the objects' topics and the arms' pose topics.
    """
    arms = list(demos.arm_names)
    if list(segs) != arms or list(crits) != arms or list(dom.arms) != arms:
        raise InputError(demos.source, f"the arms of the segments {list(segs)}, criteria {list(crits)} and dominance "
                                       f"{list(dom.arms)} differ from the demonstrations' {arms}: re-run from align")
    skills, reports = [], {}
    for arm in arms:
        skill, reports[arm] = fit_skill(demos.arm(arm), segs[arm], aligned.arm(arm), crits[arm], options, task=task,
                                        frame_sources=frame_sources, provenance=provenance, progress=progress)
        skills.append(S.ArmSkill(name=arm, skill=skill))
    couplings = fit_couplings(aligned, segs, crits, dom, min_share, options.seed)
    prov = skills[0].skill.provenance
    return S.ArmsSpec(schema=S.ARMS_SCHEMA, task=task, arms=skills, couplings=couplings, provenance=prov), reports


def run_fit_arms(cfg, out=None, progress=None) -> tuple[S.ArmsSpec, dict[str, FitReport], Any]:
    """The ``fit`` stage of several arms: their segments, criteria and dominance, the demos and the aligned demos →
    ``<processed>/fsm.json`` (``lfdpipe.fsm/3``, checked before it is written) and ``<reports>/fsm.md``."""
    from lfdpipe.dominance import load_dominance
    from lfdpipe.fsm.show import states_table
    from lfdpipe.fsm.validate import arms_problems
    from lfdpipe.io import (atomic_write_bytes, load_arm_criteria, load_arm_segments, load_dataset, sha256_file,
                            shown_path, write_json)
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    paths = cfg.pipeline
    segs = load_arm_segments(paths.segments)
    crits = load_arm_criteria(paths.criteria_table)
    dom = load_dominance(paths.dominance_table)
    demos, aligned = load_dataset(paths.demos), load_dataset(paths.aligned)
    if not isinstance(demos, MultiArmDemoSet) or not isinstance(aligned, MultiArmDemoSet):
        raise InputError(paths.demos, "expected the demonstrations of several arms (re-run ingest and align)")
    inputs = {shown_path(p): sha256_file(p) for p in [paths.segments, paths.criteria_table, paths.dominance_table,
                                                       *sorted(paths.demos.glob("*.parquet"))]}
    sources = {o.name: o.topic or o.name for o in cfg.ingest.objects}
    sources.update({a.name: a.pose_topic or a.name for a in cfg.ingest.arms})
    progress.start("fit (arms)", sum(len(s.states) for s in segs.values()))
    spec, reports = fit_arms(demos, segs, aligned, crits, dom, cfg.fit, min_share=cfg.dominance.min_share,
                             task=paths.name, frame_sources=sources,
                             provenance={"pipeline": str(cfg.path), "inputs": inputs},
                             progress=lambda label: progress.advance())
    problems = arms_problems(spec)
    if problems:
        raise InputError(paths.segments, "the fitted spec is not valid: " + "; ".join(problems[:3]))
    written = write_json(out or paths.fsm, spec.to_dict())
    if out is None:
        atomic_write_bytes(paths.reports / "fsm.md", states_table(spec).encode())
    return spec, reports, written
