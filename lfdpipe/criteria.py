"""The variance criteria of Pais et al. (eqs. 3–5), per frame, variable and axis.

For aligned demonstrations ``X`` of one frame/variable/axis, shape (N, T):

- ``var_trial[t] = Var_i X[i, t]``: variance across the N demonstrations at each
  aligned sample (eq. 3: consistency across trials);
- ``var_win[t] = mean_i Var X[i, t-h : t+h]``: variance within a window of
  ``ω`` seconds around ``t`` in each demo, averaged over demos (eq. 4: change
  within a demonstration);
- ``C[t] = var_win_n[t] − var_trial_n[t]`` (eq. 5), from the normalised variances.

Choices the paper leaves open
-----------------------------
- **Window edges.** The window is centred (``h = ω/2`` each side), not the
  paper's forward ``t : t+ω``, so a change is attributed to when it happens, not
  ω/2 earlier; near the ends it shrinks to the samples that exist.
- **Normalisation.** Both variances are divided by one scale per *variable*
  (position, force, …), shared by all frames and axes: the 99th percentile of
  that variable's ``var_win`` over all frames, axes and samples — "a large
  within-demonstration change" of the variable — and clipped to [0, 1]. The
  scale comes from ``var_win`` alone because ``var_trial`` mostly measures how
  far apart the experimenter placed the objects, which says nothing about the
  task (with it in the scale, the spread of object layouts compressed every
  position value; ``docs/constraint-extraction.md``, "Normalisation"). Sharing the scale across frames keeps frames
  comparable within a variable (``var_win`` summed over the axes does not
  depend on a static frame's orientation), and a per-variable scale makes m²
  and N² comparable. The percentile, not the maximum, keeps one force spike at
  touchdown from compressing every other force value. ``C`` is then already in
  [−1, 1] and is not rescaled again (rescaling each series by its own extreme
  would destroy the comparison between series).
- **Significance** (postulate (a): a variable must change within a
  demonstration to matter). Each signal's noise variance is estimated from its
  first differences, ``σ² = (1.4826 · MAD(ΔX))² / 2`` pooled over demos and
  time (robust to motion, which moves the median little). A sample is
  *significant* when ``var_win > κ σ²`` (``κ = significance``, default 9: the
  in-window standard deviation exceeds three noise standard deviations). The
  segmenter lets only significant variables win a vote.
- **Natural constraints** (an extension; Mason 1981, the basis of hybrid
  position/force control): along a direction in which the end effector slides
  while in contact, the environment constrains motion, not force, so force is
  not a controllable constraint there — the friction force along a grating
  stroke is consistent and changing, yet it is a consequence of the sliding,
  not something the demonstrator imposes. Per frame and axis,
  ``sliding[t]`` is the share of the in-contact motion that goes along that
  axis: ``Σ_i Σ_win c_i v_{i,a}² / Σ_i Σ_win c_i |v_i|²`` over the window and
  the demos, with ``c_i`` = 1 where demo ``i``'s force above its free-motion
  level (the median of its first 0.5 s, as in :mod:`lfdpipe.contact`: a sensor
  bias or a held tool's weight is no contact) is significant (``> κ`` × its noise
  level) and ``v`` the EE velocity in that frame. Force is
  *eligible* on an axis where ``sliding ≤ max_sliding_share`` (default 1/3,
  the isotropic share of three axes: an axis carrying more than its share of
  the in-contact motion is a sliding direction); with no in-contact motion,
  every axis is eligible. ``max_sliding_share = 1`` turns the rule off (the
  paper's criterion alone). Without force (position-only data) nothing is known
  to be in contact: ``sliding`` is 0 and every axis is eligible.
- **Variables that exist.** The criteria are computed for the configured
  variables that the data has (force and torque are optional variable groups,
  :mod:`lfdpipe.records`); the others are dropped with an info message, and
  ``Criteria.variables`` lists the ones computed.
"""

from __future__ import annotations

import logging

import numpy as np

from lfdpipe import windows
from lfdpipe.config import CriteriaConfig
from lfdpipe.contact import force_excess
from lfdpipe.frames import TOOL, demo_in_frames, frame_names, rigid_classes
from lfdpipe.rotations import rotation_from_wxyz
from lfdpipe.records import CRITERIA_VARIABLES, Criteria, DemoSet, MultiArmDemoSet

log = logging.getLogger(__name__)

VARIABLES = CRITERIA_VARIABLES  # [criteria] variables; the vocabulary is shared with the config
# The variable group of the data contract each variable needs (position and velocity: the pose).
VARIABLE_GROUP = {"position": "pose", "velocity": "pose", "force": "force", "torque": "torque"}


def effective_variables(demos: DemoSet, variables: tuple[str, ...]) -> tuple[str, ...]:
    """The configured ``variables`` that the demos' variable groups hold (the dropped ones logged at info)."""
    keep = tuple(v for v in variables if VARIABLE_GROUP[v] in demos.variable_groups)
    dropped = [v for v in variables if v not in keep]
    if dropped:
        log.info("criteria: variables %s dropped: the data has no %s (variable groups %s)", dropped,
                 "/".join(dropped), list(demos.variable_groups))
    return keep


def window_sum(x: np.ndarray, window: int) -> np.ndarray:
    """Sum over a centred window of ``window`` samples (odd) along the last axis, clipped at the ends."""
    half = window // 2
    T = x.shape[-1]
    s = np.concatenate([np.zeros(x.shape[:-1] + (1,)), np.cumsum(x, axis=-1)], axis=-1)
    idx = np.arange(T)
    return s[..., np.clip(idx + half + 1, 0, T)] - s[..., np.clip(idx - half, 0, T)]


def windowed_variance(x: np.ndarray, window: int) -> np.ndarray:
    """Variance of ``x`` over a centred window of ``window`` samples, per row.

    Near the ends the window shrinks to the samples that exist. Cumulative sums
    of the row-centred data (centring avoids the cancellation error of the
    naive ``E[x²] − E[x]²`` formula on offset data).

    Parameters
    ----------
    x : ndarray, shape (..., T)
    window : int
        Odd window length in samples (an even one is made odd by adding one).

    Returns
    -------
    ndarray, shape (..., T)
        Population variance (``ddof = 0``).
    """
    x = np.asarray(x, dtype=np.float64)
    xc = x - x.mean(axis=-1, keepdims=True)
    n = window_sum(np.ones(x.shape[-1]), window)
    mean = window_sum(xc, window) / n
    var = window_sum(xc * xc, window) / n - mean * mean
    return np.maximum(var, 0.0)


def noise_variance(x: np.ndarray) -> float:
    """Robust noise variance of signals ``x`` (N, T) from first differences (see module docstring)."""
    d = np.diff(x, axis=-1).ravel()
    mad = np.median(np.abs(d - np.median(d)))
    return float((1.4826 * mad) ** 2 / 2.0)


CHI2_3_MEDIAN = 2.365973884375338  # median of a chi-square variable with 3 degrees of freedom


def noise_trace(x: np.ndarray) -> float:
    """Robust noise variance of a 3-vector signal, summed over its axes: ``x`` (3, N, T), unit².

    From the squared norms of the first differences: for white noise of variance σ² per axis,
    ``|ΔX|² = 2σ² χ²₃``, so ``3σ² = 3 · median |ΔX|² / (2 · median χ²₃)``. Norms do not change
    under a constant rotation, so a frame that is a rigid transform of another gets the same
    estimate (the per-axis MAD estimate does not), and a frame's significance test on the
    trace does not depend on its orientation.
    """
    d = np.diff(x, axis=-1)
    return float(3.0 * np.median((d * d).sum(axis=0)) / (2.0 * CHI2_3_MEDIAN))


def signal_cube(demos: DemoSet, views: list[dict], frames: tuple[str, ...],
                variables: tuple[str, ...]) -> np.ndarray:
    """Stack the aligned demos' variables per frame, shape (F, V, 3, N, T).

    ``views[i]`` is :func:`~lfdpipe.frames.demo_in_frames` of demo ``i``.
    """
    lengths = {d.n_steps for d in demos}
    if len(lengths) != 1:
        raise ValueError(f"criteria need aligned demonstrations of one length, got lengths {sorted(lengths)}")
    T = lengths.pop()
    cube = np.empty((len(frames), len(variables), 3, len(demos), T))
    dt = 1.0 / demos.rate_hz
    for i, demo_views in enumerate(views):
        for f, frame in enumerate(frames):
            view = demo_views[frame]
            for v, var in enumerate(variables):
                values = np.gradient(view.pos, dt, axis=0) if var == "velocity" else view.variable(var)
                cube[f, v, :, i, :] = values.T
    return cube


def compute_criteria(demos: DemoSet, options: CriteriaConfig = CriteriaConfig()) -> Criteria:
    """Eqs. 3–5 for every frame, variable and axis of aligned demonstrations.

    Parameters
    ----------
    demos : DemoSet
        Aligned: every demo has the same number of samples (``lfdpipe align``).
    options : CriteriaConfig
    """
    for v in options.variables:
        if v not in VARIABLES:
            raise ValueError(f"criteria.variables: unknown variable {v!r} (expected one of {VARIABLES})")
    variables = effective_variables(demos, tuple(options.variables))
    frames = frame_names(demos.object_names, options.tool_frame)
    views = [demo_in_frames(d, options.tool_frame) for d in demos]
    cube = signal_cube(demos, views, frames, variables)
    rate = demos.rate_hz
    duration = (cube.shape[-1] - 1) / rate
    window_s = windows.resolve(options.window_s, windows.base_window_s(duration), "criteria.window_s", duration)
    window = int(round(window_s * rate)) | 1
    var_trial = cube.var(axis=3)                                   # (F, V, 3, T)
    var_win = windowed_variance(cube, window).mean(axis=3)         # (F, V, 3, T)
    noise = np.array([[[noise_variance(cube[f, v, a]) for a in range(3)]
                       for v in range(cube.shape[1])] for f in range(cube.shape[0])])
    trace = np.array([[noise_trace(cube[f, v]) for v in range(cube.shape[1])] for f in range(cube.shape[0])])
    scale = np.array([np.percentile(var_win[:, v], options.scale_percentile) for v in range(cube.shape[1])])
    scale = np.where(scale > 0, scale, 1.0)
    vt_n = np.clip(var_trial / scale[None, :, None, None], 0.0, 1.0)
    vw_n = np.clip(var_win / scale[None, :, None, None], 0.0, 1.0)
    sliding = sliding_share(demos, views, frames, window, options.significance)
    return Criteria(
        t=demos.demos[0].t.copy(), frames=frames, variables=variables,
        var_trial=var_trial, var_win=var_win, var_trial_n=vt_n, var_win_n=vw_n,
        criterion=vw_n - vt_n, significant=significant(var_win, noise, options, variables),
        scale=scale, noise_var=noise, window=window, options=options, sliding=sliding,
        force_eligible=sliding <= options.max_sliding_share + 1e-12, noise_trace=trace,
        speed=median_speed(demos), rigid_to=rigid_classes(demos, frames),
    )


SPEED_SPAN_S = 0.2  # s: the displacement over this span gives the speed (a tremor of ≥ 5 Hz cancels)


def median_speed(demos: DemoSet, span_s: float = SPEED_SPAN_S) -> np.ndarray:
    """Median over aligned demonstrations of the EE speed in base, shape (T,), m/s (aligned clock).

    Each demo's speed is ``|p(t + h) − p(t − h)| / 2h`` with ``2h = span_s`` (clipped at the
    ends): a hand tremor of a few millimetres at 8–12 Hz adds about 3 cm/s to a finite-difference
    speed and would hide every pause; over one tremor period it cancels.
    """
    rate = demos.rate_hz
    h = max(1, int(round(span_s * rate / 2)))
    speeds = []
    for d in demos:
        n = d.n_steps
        hi, lo = np.minimum(np.arange(n) + h, n - 1), np.maximum(np.arange(n) - h, 0)
        speeds.append(np.linalg.norm(d.ee_pos[hi] - d.ee_pos[lo], axis=1) * rate / np.maximum(hi - lo, 1))
    return np.median(speeds, axis=0)


def significant(var_win: np.ndarray, noise: np.ndarray, options: CriteriaConfig,
                variables: tuple[str, ...]) -> np.ndarray:
    """Where a variable changes within the window beyond noise (and, for force, beside its frame's strongest axis).

    ``var_win`` (F, V, 3, T), ``noise`` (F, V, 3); returns bool (F, V, 3, T).
    """
    sig = var_win > options.significance * noise[..., None]
    if options.min_axis_ratio > 0:
        for v, name in enumerate(variables):
            if name in ("force", "torque"):
                strongest = var_win[:, v].max(axis=1, keepdims=True)     # (F, 1, T)
                sig[:, v] &= var_win[:, v] >= options.min_axis_ratio * strongest
    return sig


def sliding_share(demos: DemoSet, views: list[dict], frames: tuple[str, ...], window: int,
                  kappa: float) -> np.ndarray:
    """Share of the in-contact EE motion along each axis of each frame, shape (F, 3, T), in [0, 1].

    See the module docstring (natural constraints). Samples with no in-contact
    motion in the window get 0 (no evidence of sliding); so does everything without force.
    """
    if not demos.has_force:  # position-only: no contact information, so no sliding evidence
        return np.zeros((len(frames), 3, demos.demos[0].n_steps))
    dt = 1.0 / demos.rate_hz
    force = np.stack([d.ee_force for d in demos])                     # (N, T, 3), base frame
    noise = np.mean([noise_variance(force[:, :, a]) for a in range(3)])
    # above each demo's free-motion level (a sensor bias or a held tool's weight is no contact)
    excess = np.stack([force_excess(f, demos.rate_hz) for f in force])  # (N, T)
    contact = (excess ** 2 > kappa * 3 * noise).astype(np.float64)
    share = np.zeros((len(frames), 3, force.shape[1]))
    base_vel = [np.gradient(d.ee_pos, dt, axis=0) for d in demos]
    for f, frame in enumerate(frames):
        if frame == TOOL:  # the EE's linear velocity along the tool's own axes (the frame turns with the tool)
            vel = np.stack([rotation_from_wxyz(d.ee_quat).inv().apply(v) for d, v in zip(demos, base_vel)])
        else:
            vel = np.stack([np.gradient(v[frame].pos, dt, axis=0) for v in views])  # (N, T, 3)
        per_axis = window_sum((contact[:, :, None] * vel ** 2).transpose(0, 2, 1), window).sum(axis=0)
        total = per_axis.sum(axis=0, keepdims=True)
        share[f] = np.divide(per_axis, total, out=np.zeros_like(per_axis), where=total > 1e-18)
    return share


def arm_criteria(demos: MultiArmDemoSet, options: CriteriaConfig = CriteriaConfig()) -> dict[str, Criteria]:
    """Per arm (in order), :func:`compute_criteria` of its view (:meth:`MultiArmDemoSet.arm`: that arm as the
    end effector, the shared objects and every other arm's end effector as frames) on the aligned clock
    all arms share (the HRI'14 paper's per-arm constraints)."""
    return {arm: compute_criteria(demos.arm(arm), options) for arm in demos.arm_names}


def run_criteria(cfg) -> Criteria | dict[str, Criteria]:
    """The ``criteria`` stage: ``<work>/aligned/`` → ``<work>/criteria.parquet`` (with provenance); with
    several arms, every arm's criteria in that one table (:func:`arm_criteria`, ``lfdpipe.io.save_arm_criteria``)."""
    from lfdpipe.io import load_dataset, provenance, save_arm_criteria, save_criteria

    demos = load_dataset(cfg.pipeline.aligned)
    prov = provenance(cfg, cfg.criteria.to_dict(), cfg.pipeline.aligned)
    if isinstance(demos, MultiArmDemoSet):
        crits = arm_criteria(demos, cfg.criteria)
        save_arm_criteria(cfg.pipeline.criteria_table, crits, prov)
        return crits
    crit = compute_criteria(demos, cfg.criteria)
    save_criteria(cfg.pipeline.criteria_table, crit, prov)
    return crit
