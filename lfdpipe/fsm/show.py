"""A human table of an FSM spec's states, in the spirit of the paper's Table I (Markdown)."""

from __future__ import annotations

from lfdpipe.config import AXES
from lfdpipe.fsm.spec import ArmsSpec, FsmSpec


# Variable of interest per axis: x position, **F** force; τ torque and v velocity (executed as position axes).
_MARK = {"position": "x", "force": "**F**", "torque": "τ", "velocity": "v"}


def _fmt(values, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in values) + ")"


def _motion(leg) -> str:
    """A leg's motion model: 'CDS (K=…)', or the linear DS with the fallback's reason."""
    k = len(leg.motion.position.priors)
    return f"CDS (K={k})" if leg.fallback is None else f"CDS (K={k}); fallback: {leg.fallback}"


def _cell(text: str) -> str:
    """Text that stays inside one Markdown table cell."""
    return " ".join(str(text).split()).replace("|", "\\|")


def states_table(spec: FsmSpec | ArmsSpec) -> str:
    """Markdown: one row per state (constraints, encoding, exit), then one row per leg; for a spec of several
    arms, each arm's tables under its own heading, then the couplings.

    Every value of a row is the row's own: the legs table takes each leg's frame, motion model
    (with its fallback, if any), tolerance and settle speed from that leg.
    """
    if isinstance(spec, ArmsSpec):
        return arms_table(spec)
    lines = [f"# {spec.task}: {len(spec.states)} states", "",
             f"Schema `{spec.schema}`, frames {', '.join(f.name for f in spec.frames)}, "
             f"{spec.rate_hz:g} Hz; written by lfdpipe {spec.provenance.lfdpipe_version} from "
             f"`{spec.provenance.pipeline}` (seed {spec.provenance.seed}).", "",
             (f"Poses of the end effector; the tool centre point the demonstrations recorded is at "
              f"{_fmt(spec.tcp.offset_m)} ± {_fmt(spec.tcp.sd_m)} m in its frame ({spec.tcp.n_demos} demonstrations)."
              if spec.tcp is not None else "Poses of the end effector; the recordings carry no tool centre point."), "",
             "| state | name | frame | x | y | z | λ (x, y, z) | encoding | exit |",
             "|---|---|---|---|---|---|---|---|---|"]
    for st in spec.states:
        variables = [getattr(st.variables, a) for a in AXES]
        lam = _fmt([getattr(st.lambda_mean, a) for a in AXES], 2)
        ks = sorted({len(leg.motion.position.priors) for leg in st.legs})
        enc = [f"CDS×{len(st.legs)} (K={'/'.join(map(str, ks))})"]
        enc += [f"F_{fp.axis} GMR (K={len(fp.model.priors)})" for fp in st.force]
        enc.append(f"λ GMR (K={len(st.stiffness.model.priors)})")
        ex = (f"{st.exit.passes} passes" if st.exit.kind == "passes" else "attractor") + f", ≤ {st.exit.timeout_s:.1f} s"
        lines.append(f"| ψ{st.index + 1} | {st.name} | {st.frame} | " + " | ".join(
            _MARK.get(v, "x") for v in variables) + f" | {lam} | {', '.join(enc)} | {ex} |")
    lines += ["", "| state | leg | force control | attractor position (m, state frame) | attractor quaternion "
              "(w, x, y, z) | orientation frame | motion | tolerance | settles below |",
              "|---|---|---|---|---|---|---|---|---|"]
    for st in spec.states:
        for leg in st.legs:
            forced = ", ".join(fp.axis for fp in st.force) if leg.force_control and st.force else "–"
            lines.append(f"| ψ{st.index + 1} | {leg.name} | {forced} | {_fmt(leg.attractor.position)} | "
                         f"{_fmt(leg.attractor.quaternion)} | {leg.orientation_frame}"
                         f"{' (free twist)' if leg.free_twist else ''} | {_cell(_motion(leg))} | "
                         f"({', '.join(f'{v * 1000:.0f}' for v in leg.tolerance_m)}) mm, {leg.tolerance_rad:.2f} rad | "
                         f"{leg.settle_speed * 1000:.1f} mm/s |")
    return "\n".join(lines) + "\n"


def arms_table(spec: ArmsSpec) -> str:
    """Markdown of a spec of several arms: each arm's :func:`states_table` (headings one level down), then one
    row per coupling of a passive arm's state to an active arm's force."""
    lines = [f"# {spec.task}: {len(spec.arms)} arms", "",
             f"Schema `{spec.schema}`; arms {', '.join(f'{a.name} ({len(a.skill.states)} states)' for a in spec.arms)}; "
             f"written by lfdpipe {spec.provenance.lfdpipe_version} from `{spec.provenance.pipeline}`.", ""]
    for arm in spec.arms:
        table = states_table(arm.skill).replace(f"# {arm.skill.task}:", f"## Arm {arm.name}:", 1)
        lines += [table.rstrip("\n"), ""]
    lines += ["## Couplings of the passive arm (HRI'14: its force and stiffness follow the active arm's force)", ""]
    if not spec.couplings:
        lines += ["None: no state of an arm was passive while another led.", ""]
        return "\n".join(lines)
    lines += ["| passive arm | its state | active arm | frame | F_P GMR | λ_P GMR |", "|---|---|---|---|---|---|"]
    for c in spec.couplings:
        lines.append(f"| {c.passive} | ψ{c.state + 1} | {c.active} | {c.frame} | K={len(c.force.priors)} | "
                     f"K={len(c.stiffness.priors)} |")
    return "\n".join(lines) + "\n"
