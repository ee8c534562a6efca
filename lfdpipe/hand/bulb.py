"""The bulb-screwing skill learned from demonstrations (Li et al., V-C, Fig. 11–12): spec ``lfdpipe.bulb/1``.

Input per demonstration, a :class:`BulbSeries` (the sensor side only, see
:func:`lfdpipe.hand.bulb_features.bulb_series`):

- ``phi``: task progress from the tracked bulb, the paper's "distance from the current configuration to the
  goal": ``φ = 1 − (ψ_end − ψ) / turn`` with ψ the bulb's unwrapped heading about the socket axis, ψ_end
  its last (seated) value and ``turn`` the socket's full turn (2π);
- ``x``: the virtual frame's heading about the axis (eq. 7–8's ``r_x = p3 − p1`` of the contact points),
  unwrapped inside each grasp, rad;
- ``f``: the manipulating torque on the bulb about the axis, N·m;
- ``segments``: the sample ranges with all three pads in contact (one per grasp).

:func:`learn_bulb` runs eq. 13–14 (or eq. 12 with damping) on windows inside each grasp
(:func:`lfdpipe.hand.impedance.windowed_fits`), keeps the windows where the stationarity assumption holds
(fit ``R² >= min_r2``: a window straddling a move of the reference does not fit a constant ``x_r``), and
fits Fig. 12b's model (:class:`~lfdpipe.hand.impedance.StiffnessSchedule`) to the pooled windows (the spec)
and to each demonstration's (the per-demo curves of Fig. 12b). The executor's parameters come from the
same data: the reference turn per grasp (median over grasps of the largest learned ``x_r`` minus ``x`` at
the grasp's start), the rolling ratio (median over grasps of the bulb's turn over the frame's turn) and the
slip phase (the learned break point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np

from lfdpipe.hand.impedance import StiffnessSchedule, fit_schedule, windowed_fits
from lfdpipe.hand.slip import PAPER_MU

__all__ = ["BULB_SCHEMA", "WINDOWS_SCHEMA", "BulbLearnParams", "BulbSeries", "WindowTable", "learn_bulb", "load_bulb_spec",
           "load_windows", "spec_problems", "shipped_schema"]

BULB_SCHEMA = "lfdpipe.bulb/1"
_SCHEMA_FILE = "bulb.schema.json"


@dataclass(frozen=True, eq=False)
class BulbSeries:
    """One demonstration as the learning sees it (module docstring).

    Attributes
    ----------
    demo_id : str
    t : ndarray, shape (n,)
        s.
    phi : ndarray, shape (n,)
        Progress, 1 at the end (seated).
    x : ndarray, shape (n,)
        Virtual-frame heading, rad (NaN outside grasps).
    f : ndarray, shape (n,)
        Manipulating torque about the axis, N·m (NaN outside grasps).
    bulb : ndarray, shape (n,)
        The bulb's unwrapped heading, rad.
    segments : tuple of (int, int)
        Grasps: sample ranges, stop exclusive.
    rate_hz : float
    """

    demo_id: str
    t: np.ndarray
    phi: np.ndarray
    x: np.ndarray
    f: np.ndarray
    bulb: np.ndarray
    segments: tuple[tuple[int, int], ...]
    rate_hz: float


@dataclass(frozen=True)
class BulbLearnParams:
    """The learning's parameters (``[bulb]`` of the pipeline file).

    Attributes
    ----------
    window_s, stride_s : float
        Window length N_t and step, s.
    k_lim : float
        Eq. 14's bound on the stiffness, N·m/rad (the paper: 100 N·mm/deg = 5.73 N·m/rad).
    dx_lim_deg : float
        Eq. 14's bound on ``|x_r − x|``, deg (the paper: 60).
    dxdot_lim : float or None
        Eq. 14's bound on ``|ẋ_r − ẋ|``, rad/s (with damping only).
    damping : bool
        Fit eq. 12's damping too (else eq. 13).
    min_r2 : float
        Windows with a worse fit are left out.
    min_excursion_deg : float
        Windows whose ``x`` moves less are left out (``K`` not identifiable).
    bins : int
        Bins of φ of the tabulated curve.
    """

    window_s: float = 0.15
    stride_s: float = 0.025
    k_lim: float = math.degrees(0.1)
    dx_lim_deg: float = 60.0
    dxdot_lim: float | None = None
    damping: bool = False
    min_r2: float = 0.9
    min_excursion_deg: float = 0.3
    bins: int = 20

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True, eq=False)
class WindowTable:
    """Every kept window of every demonstration.

    Attributes
    ----------
    demo : ndarray of int, shape (m,)
        Index of the demonstration.
    sample : ndarray of int, shape (m,)
        Centre sample.
    phi, stiffness, damping, reference, lead, r2 : ndarray, shape (m,)
        φ at the centre; K (N·m/rad); D (N·m·s/rad); x_r (rad); ``x_r − x`` at the centre (rad); fit R².
    """

    demo: np.ndarray
    sample: np.ndarray
    phi: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    reference: np.ndarray
    lead: np.ndarray
    r2: np.ndarray
    extra: dict = field(default_factory=dict)


def _windows(series: BulbSeries, params: BulbLearnParams):
    w = max(3, round(params.window_s * series.rate_hz))
    s = max(1, round(params.stride_s * series.rate_hz))
    xdot = np.gradient(np.nan_to_num(series.x), 1.0 / series.rate_hz) if params.damping else None
    fits = windowed_fits(series.x, series.f, xdot, series.segments, window=w, stride=s, k_lim=params.k_lim,
                         dx_lim=math.radians(params.dx_lim_deg), dxdot_lim=params.dxdot_lim,
                         min_excursion=math.radians(params.min_excursion_deg))
    return [(c, fit) for c, fit in fits if np.isfinite(fit.r2) and fit.r2 >= params.min_r2]


def learn_bulb(demos: list[BulbSeries], params: BulbLearnParams = BulbLearnParams(),
               provenance: dict | None = None) -> tuple[dict, WindowTable]:
    """The spec (a JSON-able dict, :data:`BULB_SCHEMA`) and the kept windows (module docstring).

    Raises
    ------
    ValueError
        Fewer than 3 kept windows in all.
    """
    rows = []
    per_demo = []
    turns, ratios = [], []
    for i, s in enumerate(demos):
        kept = _windows(s, params)
        for c, fit in kept:
            rows.append((i, c, s.phi[c], fit.stiffness[0, 0], fit.damping[0, 0], fit.reference[0],
                         fit.reference[0] - s.x[c], fit.r2))
        if len(kept) >= 3:
            sch = fit_schedule(np.array([s.phi[c] for c, _ in kept]), np.array([f.stiffness[0, 0] for _, f in kept]),
                               k_lim=params.k_lim)
            per_demo.append({"demo_id": s.demo_id, "windows": len(kept), **sch.to_dict()})
        else:
            per_demo.append({"demo_id": s.demo_id, "windows": len(kept), "k_start": None, "k_end": None,
                             "phi_break": None})
        for a, b in s.segments:
            seg = [fit.reference[0] for c, fit in kept if a <= c < b]
            if seg:
                turns.append(max(seg) - s.x[a])
            dx = s.x[b - 1] - s.x[a]
            if abs(dx) > math.radians(2.0):
                ratios.append((s.bulb[b - 1] - s.bulb[a]) / dx)
    if len(rows) < 3:
        raise ValueError(f"learn_bulb: only {len(rows)} windows passed the fit test (R² >= {params.min_r2})")
    arr = np.array(rows, dtype=float)
    table = WindowTable(demo=arr[:, 0].astype(int), sample=arr[:, 1].astype(int), phi=arr[:, 2],
                        stiffness=arr[:, 3], damping=arr[:, 4], reference=arr[:, 5], lead=arr[:, 6], r2=arr[:, 7])
    sch = fit_schedule(table.phi, table.stiffness, k_lim=params.k_lim)
    edges = np.linspace(0.0, 1.0, params.bins + 1)
    curve = {"phi": [], "stiffness": [], "stiffness_sd": [], "lead": [], "windows": []}
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (table.phi >= lo) & ((table.phi < hi) | (hi == 1.0))
        if sel.sum():
            curve["phi"].append(float(0.5 * (lo + hi)))
            curve["stiffness"].append(float(np.median(table.stiffness[sel])))
            curve["stiffness_sd"].append(float(np.std(table.stiffness[sel])))
            curve["lead"].append(float(np.median(table.lead[sel])))
            curve["windows"].append(int(sel.sum()))
    spec = {
        "schema": BULB_SCHEMA,
        "task": "bulb",
        "units": {"stiffness": "N·m/rad", "angle": "rad", "torque": "N·m", "phi": "1"},
        "stiffness": sch.to_dict(),
        "curve": curve,
        "per_demo": per_demo,
        "damping": float(np.median(table.damping)),
        "executor": {
            "cycle_turn": float(np.median(turns)) if turns else math.radians(60.0),
            "rolling_ratio": float(np.median(ratios)) if ratios else 1.0,
            "slip_phase": float(sch.phi_break),
            "mu": PAPER_MU,  # the slip test of the executor (lfdpipe.hand.slip)
        },
        "learning": {**params.to_dict(), "demos": len(demos), "windows": int(len(rows))},
        "provenance": dict(provenance or {}),
    }
    return spec, table


# -------------------------------------------------------------------------------------------- schema --
def shipped_schema() -> dict:
    """The JSON Schema of ``lfdpipe.bulb/1`` (``lfdpipe/hand/bulb.schema.json``)."""
    import json

    return json.loads(resources.files("lfdpipe.hand").joinpath(_SCHEMA_FILE).read_text(encoding="utf-8"))


def spec_problems(data: Any) -> list[str]:
    """Violations of the schema, then of what it cannot say (``k_end <= k_lim``, curve lengths), as
    ``"$.path: message"``."""
    from lfdpipe.io import json_schema_problems

    out = json_schema_problems(shipped_schema(), data, limit=20)
    if out:
        return out
    c = data["curve"]
    n = len(c["phi"])
    for k in ("stiffness", "stiffness_sd", "lead", "windows"):
        if len(c[k]) != n:
            out.append(f"$.curve.{k}: expected {n} values (as curve.phi), got {len(c[k])}")
    lim = data["learning"]["k_lim"]
    for k in ("k_start", "k_end"):
        if data["stiffness"][k] > lim * (1 + 1e-9):
            out.append(f"$.stiffness.{k}: {data['stiffness'][k]} exceeds learning.k_lim {lim} (eq. 14)")
    return out


def load_bulb_spec(path) -> tuple[dict, StiffnessSchedule]:
    """Read and validate a bulb spec; :class:`~lfdpipe.errors.InputError` naming the file and the field."""
    from lfdpipe.errors import InputError
    from lfdpipe.io import read_json

    data = read_json(path)
    if not isinstance(data, dict) or data.get("schema") != BULB_SCHEMA:
        got = data.get("schema") if isinstance(data, dict) else type(data).__name__
        raise InputError(path, f"schema: expected {BULB_SCHEMA!r}, got {got!r}")
    problems = spec_problems(data)
    if problems:
        raise InputError(path, problems[0])
    return data, StiffnessSchedule.from_dict(data["stiffness"])


# --------------------------------------------------------------------------------------------- stage --
def spec_path(cfg):
    """``<processed>/bulb.json``: the learned spec."""
    return cfg.pipeline.processed / "bulb.json"


def windows_path(cfg):
    """``<work>/bulb_windows.parquet``: every kept window (the points of Fig. 12)."""
    return cfg.pipeline.work / "bulb_windows.parquet"


WINDOWS_SCHEMA = "lfdpipe.bulb_windows/1"
_WINDOW_COLUMNS = ("demo_id", "sample", "t", "phi", "stiffness", "damping", "reference", "lead", "r2")


def load_windows(path) -> dict[str, np.ndarray]:
    """Read ``bulb_windows.parquet`` (:func:`run_learn_bulb`): its columns, checked.

    Raises
    ------
    InputError
        Missing file, another schema, or a missing column (named).
    """
    from lfdpipe.errors import InputError
    from lfdpipe.io import read_parquet

    cols, meta = read_parquet(path, " (run `lfdpipe learn bulb` first)")
    if meta.get("schema") != WINDOWS_SCHEMA:
        raise InputError(path, f"metadata schema is {meta.get('schema')!r}, expected {WINDOWS_SCHEMA!r}")
    for c in _WINDOW_COLUMNS:
        if c not in cols:
            raise InputError(path, f"column {c!r}: missing (expected in a {WINDOWS_SCHEMA} file)")
    return cols


def learn_params(bulb) -> BulbLearnParams:
    """The learning's parameters from ``[bulb]``."""
    return BulbLearnParams(window_s=bulb.window_s, stride_s=bulb.stride_s, k_lim=bulb.k_lim,
                           dx_lim_deg=bulb.dx_lim_deg, dxdot_lim=bulb.dxdot_lim, damping=bulb.damping,
                           min_r2=bulb.min_r2, min_excursion_deg=bulb.min_excursion_deg)


def run_learn_bulb(cfg, progress=None) -> tuple[dict, list]:
    """The ``learn bulb`` stage: ``<work>/demos/*.parquet`` (hand demos) → ``<processed>/bulb.json`` (validated)
    and ``<work>/bulb_windows.parquet``. Returns the spec and the paths written."""
    from lfdpipe.errors import InputError
    from lfdpipe.hand.bulb_features import bulb_series
    from lfdpipe.hand.records import load_hand_demos
    from lfdpipe.io import provenance, write_json, write_parquet
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    demos = [d for d in load_hand_demos(cfg.pipeline.demos) if d.object_name == "bulb"]
    if not demos:
        raise InputError(cfg.pipeline.demos, "no bulb demos here (object 'bulb'); run `lfdpipe simulate hand` with "
                                             "[hand] task = \"bulb\"")
    progress.start("bulb features", len(demos))
    series = []
    for d in demos:
        series.append(bulb_series(d))
        progress.advance()
    params = learn_params(cfg.bulb)
    prov = provenance(cfg, params.to_dict(), cfg.pipeline.demos)
    try:
        spec, table = learn_bulb(series, params, provenance=prov)
    except ValueError as exc:
        raise InputError(cfg.pipeline.demos, str(exc)) from None
    problems = spec_problems(spec)
    if problems:
        raise InputError(cfg.pipeline.demos, "the learned bulb spec is not valid: " + "; ".join(problems[:3]))
    ids = np.array([s.demo_id for s in series])
    cols = {"demo_id": ids[table.demo], "sample": table.sample, "t": np.array([series[i].t[c] for i, c in
                                                                               zip(table.demo, table.sample)]),
            "phi": table.phi, "stiffness": table.stiffness, "damping": table.damping, "reference": table.reference,
            "lead": table.lead, "r2": table.r2}
    written = [write_json(spec_path(cfg), spec),
               write_parquet(windows_path(cfg), cols, {"schema": WINDOWS_SCHEMA, **prov})]
    return spec, written
