"""Temporal alignment of demonstrations with DTW (dtaidistance's C implementation), onto one common clock.

Every demonstration is warped onto the time axis of a reference, so that all
aligned demos have the reference's length ``T``. One warping per demo carries
every signal (EE pose, wrench, object poses) along the same path.

How it works, and the choices behind it
---------------------------------------
1. **Features.** The DTW cost uses a few signals per sample (configurable):
   ``force`` (EE force, base frame), ``tool_force`` (the same in the EE's own
   frame: consistent across demos when the contact surface is oriented
   differently each time), ``object_position`` (EE position in every
   object frame; the base frame when nothing is tracked), ``frame_position``
   (the same plus the base frame), ``position`` (base frame only), ``torque``.
   The default is force and object-frame positions: where the task happens
   relative to its objects, not where the objects happened to stand.
   Each feature *group* (a 3-vector: the force, or the position in one frame)
   is centred and divided by its total standard deviation over all demos
   pooled (the square root of its summed column variances), so metres and
   newtons weigh alike while the columns of a group keep their relative size.
   Standardising every column on its own would blow a noise-only column (the
   force across the pressing axis) up to the weight of the real signal.
2. **Resolution.** DTW runs on a decimated copy of the features at
   ``dtw_rate_hz`` (default 10 Hz; a moving average over the decimation factor
   first). The constraints this pipeline looks for change over seconds
   (ω = 2–3 s), so 0.1 s is ample, and it bounds memory and time: without a
   band the DTW holds the full accumulated cost matrix (a 60 s demo at 100 Hz
   would need 288 MB per pair; at 10 Hz it needs 2.9 MB).
3. **Reference.** ``"medoid"`` (default): the demo with the least summed DTW
   distance to the others (``N (N-1) / 2`` decimated DTWs); ``"dba"``: a DBA
   barycenter of the decimated features (``tslearn.barycenters``); or a demo id.
4. **Contact anchors** (``anchors = "contact"``, the default). A single DTW
   over a whole demonstration spreads the end of a repetitive phase: with 3 to
   6 grating passes per demo, some demos' last passes fell on the others' trash
   phase, where they read as a force constraint (the measured spread is in
   ``docs/constraint-extraction.md``, "Contact anchors"). Contact
   onset and release are landmarks every contact demonstration has and that
   no DTW feature weighting pins down as exactly (:mod:`lfdpipe.contact`). So
   each demo's first contact onset and last release are matched to the
   reference's, and DTW aligns the three pieces between them separately (the
   paths are joined; the distance is the root of the pieces' summed squares).
   If a demo (or the reference) has no contact, or a piece would be shorter
   than 2 decimated samples, one DTW over the whole demo is used for all demos
   and a warning says why. With ``reference = "dba"`` there are no reference
   anchors, and one DTW is used. Position-only data (no force group) has no
   contact information at all: one DTW, with an info message, not a warning.
6. **Variables that exist.** The force-based features (``force``, ``tool_force``,
   ``torque``) need the force (torque) group of the data contract; on data
   without it they are dropped with an info message, so the default features
   work on position-only recordings. If no feature is left, it is an error.
5. **Warping map.** From each DTW path, every reference sample ``j`` gets the
   mean demo index of the samples paired with it; this map is made
   non-decreasing, interpolated to full rate, and the demo is resampled at those
   (fractional) indices — linearly, slerp for quaternions. The map is kept:
   ``index_maps[demo_id][j]`` is the demo's own sample index (float) at aligned
   sample ``j``, so any aligned time maps back to each demo's own seconds.

DTW is dtaidistance's C implementation (:func:`_dtw`), which gives tslearn's ``dtw_path`` results
bit for bit, ties included, without tslearn's start-up: its import and the numba compilation of its DTW
on the first call cost every process 6–8 s (``docs/constraint-extraction.md``, "Resolution"). The DBA
barycenter (``reference = "dba"``) is still tslearn's, and pays that start-up.
"""

from __future__ import annotations

import contextlib
import logging
from pathlib import Path
from typing import Callable

import numpy as np

from lfdpipe.config import AlignConfig
from lfdpipe.contact import ContactRule, contact_span
from lfdpipe.errors import InputError
from lfdpipe.frames import demo_in_frames, tool_view
from lfdpipe.records import ALIGN_FEATURES, Alignment, ArmTrack, Demo, DemoSet, MultiArmDemo, MultiArmDemoSet, ObjectTrack
from lfdpipe.rotations import rotation_from_wxyz, rotation_to_wxyz, sign_continuous

log = logging.getLogger(__name__)

FEATURES = ALIGN_FEATURES  # the DTW features ([align] features); the vocabulary is shared with the config
# The variable group each feature needs (features not listed need only the pose).
FEATURE_GROUPS = {"force": "force", "tool_force": "force", "torque": "torque"}


def available_features(demos: DemoSet, features: tuple[str, ...]) -> tuple[str, ...]:
    """The features of ``features`` the demos' variable groups allow (dropped ones logged at info).

    Raises
    ------
    InputError
        When none is left.
    """
    groups = demos.variable_groups
    keep = tuple(f for f in features if FEATURE_GROUPS.get(f, "pose") in groups)
    dropped = [f for f in features if f not in keep]
    if dropped:
        log.info("align: features %s dropped: the data has no %s (variable groups %s)", dropped,
                 "/".join(sorted({FEATURE_GROUPS[f] for f in dropped})), list(groups))
    if not keep:
        raise InputError(demos.source, f"align.features: none of {list(features)} exists in this data (variable"
                                       f" groups {list(groups)}); use object_position, frame_position or position")
    return keep


def demo_features(demo: Demo, features: tuple[str, ...]) -> list[np.ndarray]:
    """The DTW feature groups of one demo, each shape (n, 3), not yet scaled.

    A force-based feature on a demo without that variable group is an ``InputError``
    (:func:`available_features` filters them first).
    """
    for name in features:
        group = FEATURE_GROUPS.get(name)
        if group is not None and group not in demo.variable_groups:
            raise InputError(demo.demo_id, f"align feature {name!r} needs the {group} group, which this"
                                           f" demonstration does not have")
    groups: list[np.ndarray] = []
    views = None
    for name in features:
        if name == "force":
            groups.append(demo.ee_force)
        elif name == "tool_force":
            groups.append(tool_view(demo).force)
        elif name == "torque":
            groups.append(demo.ee_torque)
        elif name == "position":
            groups.append(demo.ee_pos)
        elif name in ("frame_position", "object_position"):
            views = views or demo_in_frames(demo)
            groups.extend(v.pos for frame, v in views.items() if name == "frame_position" or frame != "base")
            if name == "object_position" and not demo.objects:  # nothing tracked: fall back to the base frame
                groups.append(demo.ee_pos)
        else:
            raise ValueError(f"unknown DTW feature {name!r} (expected one of {FEATURES})")
    return groups


def scale_groups(per_demo: list[list[np.ndarray]]) -> list[np.ndarray]:
    """Centre each feature group and divide by its pooled total standard deviation; stack per demo.

    ``per_demo[i][g]`` is group ``g`` of demo ``i``, shape (n_i, k_g). Returns per demo an
    array of shape (n_i, Σ k_g).
    """
    scaled: list[list[np.ndarray]] = [[] for _ in per_demo]
    for g in range(len(per_demo[0])):
        pooled = np.concatenate([groups[g] for groups in per_demo], axis=0)
        mean = pooled.mean(axis=0)
        total_std = float(np.sqrt(pooled.var(axis=0).sum()))
        total_std = total_std if total_std > 1e-12 else 1.0
        for i, groups in enumerate(per_demo):
            scaled[i].append((groups[g] - mean) / total_std)
    return [np.column_stack(s) for s in scaled]


def decimate(x: np.ndarray, factor: int) -> np.ndarray:
    """Moving average over ``factor`` samples, then every ``factor``-th sample (the last one kept)."""
    if factor <= 1:
        return x
    from scipy.ndimage import uniform_filter1d

    smooth = uniform_filter1d(x, size=factor, axis=0, mode="nearest")
    idx = np.arange(0, x.shape[0], factor)
    if idx[-1] != x.shape[0] - 1:
        idx = np.append(idx, x.shape[0] - 1)
    return smooth[idx]


def sakoe_chiba_radius(n: int, m: int, band: float) -> int:
    """The Sakoe–Chiba radius (samples) of ``[align] band`` for series of ``n`` and ``m`` samples.

    ``⌈band · max(n, m)⌉``, at least 1 and at least ``|n − m| + 1`` (so that a path exists). The band
    is tslearn's: sample ``i`` of the shorter series may be paired with samples ``i − r`` to
    ``i + |n − m| + r`` of the longer.
    """
    radius = max(1, int(np.ceil(band * max(n, m))))
    return max(radius, abs(n - m) + 1)


def _dtw(ref: np.ndarray, other: np.ndarray, band: float) -> tuple[list[tuple[int, int]], float]:
    """DTW path and distance between two feature series (dtaidistance's C implementation).

    Parameters
    ----------
    ref, other : ndarray, shapes (n, k) and (m, k)
        Scaled features (dimensionless), one row per decimated sample.
    band : float
        ``[align] band``: Sakoe–Chiba radius as a fraction of the longer series (0: no band).

    Returns
    -------
    path : list of (int, int)
        Index pairs (ref sample, other sample), from (0, 0) to (n − 1, m − 1).
    distance : float
        √(Σ over the path of the squared Euclidean distances), dimensionless.

    Notes
    -----
    The same path and distance as tslearn's ``dtw_path(ref, other, be="numpy")`` (with
    ``global_constraint="sakoe_chiba"``, ``sakoe_chiba_radius`` = :func:`sakoe_chiba_radius`, when
    ``band > 0``), bit for bit, ties included: both accumulate the same costs in the same order,
    and dtaidistance's ``window`` of ``radius + 1`` is tslearn's band of ``radius``. Where two
    predecessors of a cell tie, both prefer the diagonal, but tslearn then prefers the step
    along ``ref`` and dtaidistance the step along the second series, so the series go in swapped
    and the path is transposed back. ``tests/test_align_dtw.py`` checks the equality. Why
    dtaidistance rather than tslearn: tslearn's import (1–2 s) and the numba compilation of its
    DTW on the first call (5–6 s) are paid by every process; dtaidistance's C library imports in
    ≈ 0.2 s and needs no compilation (``reports/bench/extraction.md``). ``use_c=True`` is essential:
    ``dtw_ndim.warping_path`` defaults to its pure-Python loop.
    """
    from dtaidistance import dtw, dtw_ndim

    if dtw.dtw_cc is None:
        raise ImportError("dtaidistance is installed without its C library (dtaidistance.dtw_cc); "
                          "reinstall it from a wheel: pip install -c constraints.txt dtaidistance")
    a = np.ascontiguousarray(other, dtype=np.float64)
    b = np.ascontiguousarray(ref, dtype=np.float64)
    if a.shape[1] == 1:  # dtaidistance takes one-column series as 1-D arrays
        a, b = a[:, 0].copy(), b[:, 0].copy()
    kwargs = {"window": sakoe_chiba_radius(len(ref), len(other), band) + 1} if band > 0 else {}
    path, dist = dtw_ndim.warping_path(a, b, use_c=True, include_distance=True, **kwargs)
    return [(int(j), int(i)) for i, j in path], float(dist)


def _pieces(n: int, cuts: tuple[int, ...]) -> list[tuple[int, int]]:
    edges = (0, *cuts, n)
    return list(zip(edges[:-1], edges[1:]))


def _dtw_pieces(ref: np.ndarray, ref_cuts: tuple[int, ...], other: np.ndarray, cuts: tuple[int, ...],
                band: float) -> tuple[list[list[tuple[int, int]]], float]:
    """DTW between matching pieces of two series split at ``ref_cuts`` / ``cuts``.

    Returns each piece's path (indices local to the piece) and the distance over all
    pieces (root of the summed squared piece distances).
    """
    paths, squared = [], 0.0
    for (r0, r1), (o0, o1) in zip(_pieces(len(ref), ref_cuts), _pieces(len(other), cuts)):
        path, dist = _dtw(ref[r0:r1], other[o0:o1], band)
        paths.append(path)
        squared += dist * dist
    return paths, float(np.sqrt(squared))


def _contact_span(forces: list[np.ndarray], rate_hz: float, rule: ContactRule) -> tuple[int, int] | None:
    """The first contact onset and the last release over the force arrays of a demo's arms (own samples):
    the earliest onset and the latest release of any arm, or None when no arm is ever in contact."""
    spans = [span for f in forces if (span := contact_span(f, rate_hz, rule)) is not None]
    if not spans:
        return None
    return min(s[0] for s in spans), max(s[1] for s in spans)


def contact_anchors(demos: DemoSet | MultiArmDemoSet, coarse_idx: list[np.ndarray], fraction: float
                    ) -> tuple[dict[str, tuple[int, int]], str]:
    """Each demo's first contact onset and last release, own samples; empty dict and why if unusable.

    Several arms: the earliest onset and the latest release of any arm with a force sensor (the task's
    contact span, e.g. from the passive arm's grasp to its release).

    The reason names every demo without a usable contact (the first 5, then how many more) and
    what to do about it.
    """
    rule = ContactRule(fraction=fraction)
    anchors: dict[str, tuple[int, int]] = {}
    no_contact: list[str] = []
    at_edge: list[str] = []
    for d, cidx in zip(demos, coarse_idx):
        forces = ([d.ee_force] if isinstance(d, Demo)
                  else [a.force for a in d.arms.values() if a.force is not None])
        span = _contact_span(forces, demos.rate_hz, rule)
        if span is None:
            no_contact.append(d.demo_id)
            continue
        # the anchors are snapped to decimated samples, so that pieces split exactly there
        cuts = np.searchsorted(cidx, span)
        if cuts[0] < 2 or cuts[1] - cuts[0] < 2 or cidx.size - cuts[1] < 2:
            at_edge.append(d.demo_id)
            continue
        anchors[d.demo_id] = (int(cidx[cuts[0]]), int(cidx[cuts[1]]))
    if not no_contact and not at_edge:
        return anchors, ""

    def few(ids: list[str]) -> str:
        named = ", ".join(repr(i) for i in ids[:5])
        return f"demo {named}" if len(ids) == 1 else f"demos {named}" + (f" and {len(ids) - 5} more" if len(ids) > 5 else "")

    problems = ([f"{few(no_contact)} {'has' if len(no_contact) == 1 else 'have'} no contact"] if no_contact else []) + (
        [f"{few(at_edge)} {'starts or ends' if len(at_edge) == 1 else 'start or end'} in contact"] if at_edge else [])
    return {}, (f"{len(no_contact) + len(at_edge)} of {len(demos)} demos without a usable contact: "
                + "; ".join(problems) + f"; check their wrench and [align] contact_fraction ({fraction:g}), or set "
                '[align] anchors = "none" to align without contact anchors')


def piecewise_index_map(paths: list[list[tuple[int, int]]], ref_cuts: tuple[int, ...], cuts: tuple[int, ...],
                        ref_coarse: np.ndarray, demo_coarse: np.ndarray, n_ref: int, n_demo: int) -> np.ndarray:
    """Full-rate map from per-piece DTW paths; every cut maps exactly onto the demo's cut.

    ``ref_cuts``/``cuts`` index the decimated series; ``ref_coarse``/``demo_coarse`` are
    the full-rate indices of the decimated samples.
    """
    full_ref = _pieces(n_ref, tuple(int(ref_coarse[c]) for c in ref_cuts))
    full_demo = _pieces(n_demo, tuple(int(demo_coarse[c]) for c in cuts))
    out = []
    for path, (cr0, cr1), (cd0, cd1), (fr0, fr1), (fd0, fd1) in zip(
            paths, _pieces(ref_coarse.size, ref_cuts), _pieces(demo_coarse.size, cuts), full_ref, full_demo):
        coarse = path_to_index_map(path, cr1 - cr0)
        out.append(fd0 + upsample_index_map(coarse, ref_coarse[cr0:cr1] - fr0, demo_coarse[cd0:cd1] - fd0,
                                            fr1 - fr0, fd1 - fd0))
    return np.concatenate(out)


def path_to_index_map(path: list[tuple[int, int]], n_ref: int) -> np.ndarray:
    """Mean matched index of the other series for each reference index (non-decreasing), shape (n_ref,)."""
    pairs = np.asarray(path)
    sums = np.bincount(pairs[:, 0], weights=pairs[:, 1], minlength=n_ref)
    counts = np.bincount(pairs[:, 0], minlength=n_ref)
    return np.maximum.accumulate(sums / counts)


def upsample_index_map(coarse: np.ndarray, coarse_ref_idx: np.ndarray, coarse_demo_idx: np.ndarray,
                       n_ref: int, n_demo: int) -> np.ndarray:
    """Full-rate map from a decimated one.

    ``coarse[j]`` is a fractional index into the decimated demo, whose samples sit at
    full-rate indices ``coarse_demo_idx``; reference decimated sample ``j`` sits at
    ``coarse_ref_idx[j]``. Returns, for each full-rate reference index, the full-rate
    demo index (float, non-decreasing, from 0 to ``n_demo - 1``).
    """
    demo_full = np.interp(coarse, np.arange(coarse_demo_idx.size), coarse_demo_idx)
    full = np.interp(np.arange(n_ref), coarse_ref_idx, demo_full)
    full = np.clip(np.maximum.accumulate(full), 0, n_demo - 1)
    full[0], full[-1] = 0.0, n_demo - 1.0
    return full


def _resamplers(n_steps: int, index_map: np.ndarray):
    """``(lin, quat)``: resample an (n, k) array linearly, or unit quaternions by slerp, at ``index_map``."""
    from scipy.spatial.transform import Slerp

    src = np.arange(n_steps, dtype=np.float64)

    def lin(x: np.ndarray | None) -> np.ndarray | None:
        if x is None:
            return None
        return np.column_stack([np.interp(index_map, src, x[:, j]) for j in range(x.shape[1])])

    def quat(q: np.ndarray) -> np.ndarray:
        return sign_continuous(rotation_to_wxyz(Slerp(src, rotation_from_wxyz(q))(index_map)))

    return lin, quat


def warp_demo(demo: Demo | MultiArmDemo, index_map: np.ndarray, rate_hz: float) -> Demo | MultiArmDemo:
    """Resample ``demo`` at fractional sample indices ``index_map`` onto the clock ``k / rate_hz``
    (every arm of a multi-arm demo along the same map)."""
    lin, quat = _resamplers(demo.n_steps, index_map)
    meta = dict(demo.meta)
    meta["aligned"] = True
    t = np.arange(index_map.size) / rate_hz
    objects = {n: ObjectTrack(pos=lin(o.pos), quat=quat(o.quat)) for n, o in demo.objects.items()}
    if isinstance(demo, MultiArmDemo):
        arms = {n: ArmTrack(pos=lin(a.pos), quat=quat(a.quat), force=lin(a.force), torque=lin(a.torque))
                for n, a in demo.arms.items()}
        return MultiArmDemo(demo_id=demo.demo_id, t=t, arms=arms, objects=objects, meta=meta)
    return Demo(demo_id=demo.demo_id, t=t, ee_pos=lin(demo.ee_pos), ee_quat=quat(demo.ee_quat),
                ee_force=lin(demo.ee_force), ee_torque=lin(demo.ee_torque), objects=objects, meta=meta)


def arm_views(demos: DemoSet | MultiArmDemoSet) -> list[DemoSet]:
    """The single-arm data sets the DTW features come from: ``[demos]`` for one arm; for several, each
    arm's view with the shared objects only (:meth:`MultiArmDemoSet.arm` without the other arms, whose
    poses are each a view of their own already)."""
    if isinstance(demos, MultiArmDemoSet):
        return [demos.arm(name, with_other_arms=False) for name in demos.arm_names]
    return [demos]


def joint_features(demos: DemoSet | MultiArmDemoSet, features: tuple[str, ...],
                   views: list[DemoSet] | None = None) -> list[list[np.ndarray]]:
    """Per demo, the DTW feature groups of every arm side by side (:func:`demo_features` of each arm's
    view, arm after arm), not yet scaled. Each arm keeps the features its variable groups allow
    (:func:`available_features`): an arm without a force sensor contributes its positions only.
    ``views``: :func:`arm_views` of ``demos``, when the caller has them already.

    Raises
    ------
    InputError
        When no arm has any of ``features``.
    """
    views = arm_views(demos) if views is None else views
    if len(views) == 1:
        return [demo_features(d, available_features(demos, features)) for d in demos]
    kept = []
    for view in views:
        with contextlib.suppress(InputError):  # this arm has none of them: the others may
            kept.append((view, available_features(view, features)))
    if not kept:
        raise InputError(demos.source, f"align.features: none of {list(features)} exists for any arm of this data"
                                       f" (arms {list(demos.arm_names)}); use object_position, frame_position or position")
    return [[g for view, feats in kept for g in demo_features(view.demos[k], feats)] for k in range(len(demos))]


def _medoid(feats: list[np.ndarray], cuts: list[tuple[int, ...]], band: float, ids: tuple[str, ...],
            progress: Callable[[], None] | None) -> int:
    n = len(feats)
    dist = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            dist[i, j] = dist[j, i] = _dtw_pieces(feats[i], cuts[i], feats[j], cuts[j], band)[1]
            if progress:
                progress()
    totals = dist.sum(axis=1)
    best = int(np.argmin(totals))  # ties: the first in demo-id order
    log.info("medoid %s (summed DTW distance %.3g)", ids[best], totals[best])
    return best


def align_demos(demos: DemoSet | MultiArmDemoSet, options: AlignConfig = AlignConfig(),
                progress: Callable[[], None] | None = None) -> Alignment:
    """Align every demo onto a reference with DTW (see module docstring).

    Several arms: one warping per demonstration for all its arms, from the features of every arm side
    by side (:func:`joint_features`) and the contact span of any arm (:func:`contact_anchors`), so that
    the arms' criteria share one clock (what the arm dominance compares, :mod:`lfdpipe.dominance`).

    Parameters
    ----------
    demos : DemoSet or MultiArmDemoSet
        At least two demonstrations on a common rate.
    options : AlignConfig
    progress : callable, optional
        Called once per DTW computed (for a progress bar).

    Raises
    ------
    InputError
        Fewer than two demos, or an unknown reference id.
    """
    if len(demos) < 2:
        raise InputError(demos.source, f"alignment needs at least 2 demonstrations, got {len(demos)}")
    rate = demos.rate_hz
    factor = max(1, int(round(rate / options.dtw_rate_hz)))
    views = arm_views(demos)
    feats_full = scale_groups(joint_features(demos, options.features, views))
    coarse_idx = []
    for d in demos:
        idx = np.arange(0, d.n_steps, factor)
        coarse_idx.append(idx if idx[-1] == d.n_steps - 1 else np.append(idx, d.n_steps - 1))
    feats = [decimate(f, factor) for f in feats_full]

    anchors: dict[str, tuple[int, int]] = {}
    has_force = any(view.has_force for view in views)
    if options.anchors == "contact" and not has_force:
        log.info("align: no contact anchors: the data has no force (position-only), so no contact"
                 " information; one DTW over every whole demo")
    elif options.anchors == "contact" and options.reference != "dba":
        anchors, why = contact_anchors(demos, coarse_idx, options.contact_fraction)
        if not anchors:
            log.warning("align: no contact anchors (%s); one DTW over every whole demo", why)
    cuts = [tuple(int(c) for c in np.searchsorted(cidx, anchors[d.demo_id])) if anchors else ()
            for d, cidx in zip(demos, coarse_idx)]

    if options.reference == "medoid":
        ref_i = _medoid(feats, cuts, options.band, demos.ids, progress)
        ref_name, ref_feat, ref_len, ref_coarse = demos.ids[ref_i], feats[ref_i], demos.demos[ref_i].n_steps, coarse_idx[ref_i]
    elif options.reference == "dba":
        from tslearn.barycenters import dtw_barycenter_averaging

        ref_feat = dtw_barycenter_averaging(feats, max_iter=options.dba_iterations)  # deterministic
        ref_name = "dba"
        ref_len = int(round(np.median([d.n_steps for d in demos])))
        ref_coarse = np.linspace(0, ref_len - 1, ref_feat.shape[0])
    elif options.reference in demos.ids:
        ref_i = demos.ids.index(options.reference)
        ref_name, ref_feat, ref_len, ref_coarse = options.reference, feats[ref_i], demos.demos[ref_i].n_steps, coarse_idx[ref_i]
    else:
        raise InputError(demos.source, f"align.reference: {options.reference!r} is not 'medoid', 'dba' or one"
                                       f" of the demo ids {list(demos.ids)}")

    ref_cuts = cuts[demos.ids.index(ref_name)] if anchors else ()
    maps, dists, aligned = {}, {}, []
    for d, f, cidx, demo_cuts in zip(demos, feats, coarse_idx, cuts):
        if d.demo_id == ref_name:
            m = np.arange(ref_len, dtype=np.float64)
            dists[d.demo_id] = 0.0
        else:
            paths, dist = _dtw_pieces(ref_feat, ref_cuts, f, demo_cuts, options.band)
            m = piecewise_index_map(paths, ref_cuts, demo_cuts, np.asarray(ref_coarse), cidx, ref_len, d.n_steps)
            dists[d.demo_id] = float(dist)
        if progress:
            progress()
        maps[d.demo_id] = m
        aligned.append(warp_demo(d, m, rate))
    kind = MultiArmDemoSet if isinstance(demos, MultiArmDemoSet) else DemoSet
    return Alignment(aligned=kind(tuple(aligned), source=demos.source), index_maps=maps,
                     reference=ref_name, distances=dists, options=options, rate_hz=rate, anchors=anchors)


def dtw_count(n_demos: int, reference: str) -> int:
    """DTW computations :func:`align_demos` makes for ``n_demos`` (the progress total)."""
    return n_demos * (n_demos - 1) // 2 * (reference == "medoid") + n_demos


def run_align(cfg, demos_dir: Path | None = None, out: Path | None = None, progress=None) -> tuple[Alignment, Path]:
    """The ``align`` stage: ``<work>/demos`` → ``<work>/aligned/`` and ``alignment.parquet`` (with provenance).

    ``demos_dir`` and ``out`` override the pipeline's folders (the table then goes beside ``out``).
    Returns the alignment and the aligned folder.
    """
    from lfdpipe.io import load_dataset, provenance, save_alignment
    from lfdpipe.progress import SILENT

    progress = progress or SILENT
    src = demos_dir or cfg.pipeline.demos
    dataset = load_dataset(src)
    progress.start("align (DTW)", dtw_count(len(dataset), cfg.align.reference))
    alignment = align_demos(dataset, cfg.align, progress=progress.advance)
    out_dir = out or cfg.pipeline.aligned
    table = cfg.pipeline.alignment_table if out is None else Path(out).parent / "alignment.parquet"
    save_alignment(out_dir, table, alignment, provenance(cfg, cfg.align.to_dict(), src))
    return alignment, Path(out_dir)
