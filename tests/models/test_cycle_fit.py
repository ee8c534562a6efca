"""What the limit cycle learns beyond its circle (lfdpipe.models.cycle): the convergence rates k_r, k_z from the
demonstrations' approach onto the circle, and the tangential drag that sizes the runtime's phase lead
(lfdpipe.fsm.runtime.cycle_lead_m); the spec fields that carry them, with and without (older files)."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfdpipe.fsm import runtime as RT
from lfdpipe.fsm import spec as S
from lfdpipe.models.cycle import (GAIN_RANGE, approach_samples, convergence_rate, coordinate_velocity, drag_force)

RATE = 100.0


def _approach(k: float, e0: float, rng, noise_m: float, hover: float | None = None, k_first: float = 3.0,
              rest_s: float = 0.4, tail_s: float = 1.0) -> np.ndarray:
    """A coordinate's error (n,) m onto its target 0, sampled at RATE: at rest ``rest_s`` at ``hover`` (first
    reached from 2·hover at ``k_first`` /s when given) or at ``e0``, then ė = −k e from there, for 4/k + tail_s s;
    plus white tracking noise of SD ``noise_m``."""
    parts = []
    if hover is not None:
        t = np.arange(int(1.5 * RATE)) / RATE
        parts.append(hover + hover * np.exp(-k_first * t))
        e0 = hover + hover * math.exp(-k_first * 1.5)
    parts.append(np.full(int(rest_s * RATE), e0))
    t = np.arange(int((4.0 / k + tail_s) * RATE)) / RATE
    parts.append(e0 * np.exp(-k * t))
    x = np.concatenate(parts)
    return x + rng.normal(0.0, noise_m, x.size)


def _fit(errors) -> tuple[float, bool]:
    es, vs = [], []
    for e in errors:
        v = coordinate_velocity(e, RATE)
        m = approach_samples(e, v)
        es.append(e[m])
        vs.append(v[m])
    return convergence_rate(np.concatenate(es), np.concatenate(vs), fallback=5.0)[:2]


@settings(max_examples=40, deadline=None)
@given(k=st.floats(0.8, 15.0), e0=st.floats(0.02, 0.15), sign=st.sampled_from([-1.0, 1.0]),
       noise=st.floats(0.0, 2e-4), seed=st.integers(0, 2**16))
def test_the_rate_of_an_exponential_approach_is_recovered_from_noisy_demos(k, e0, sign, noise, seed):
    """Six demos converge onto their target by ė = −k e (after a rest, from either side, each its own start,
    0–0.2 mm of tracking noise): the pooled least-squares rate is k within 10 %, marked fitted. (An approach whose
    top speed k·e0 stays under twice the rest speed is no approach by definition: left out.)"""
    from hypothesis import assume

    from lfdpipe.models.cycle import REST_M_S

    assume(k * e0 * 0.7 >= 2 * REST_M_S)
    rng = np.random.default_rng(seed)
    demos = [sign * _approach(k, e0 * rng.uniform(0.7, 1.3), rng, noise) for _ in range(6)]
    k_hat, fitted = _fit(demos)
    assert fitted
    assert k_hat == pytest.approx(k, rel=0.10)


def test_an_earlier_move_to_a_hover_is_not_the_approach():
    """The demonstrators first come down to a hover above the bowl (another target), rest, then descend onto the
    circle: only the last approach counts (a fit over the whole span would mix in the first move's rate)."""
    rng = np.random.default_rng(3)
    demos = [_approach(6.0, 0.0, rng, 1e-4, hover=0.09, k_first=1.0) for _ in range(4)]
    e = demos[0]
    m = approach_samples(e, coordinate_velocity(e, RATE))
    assert m[-1] and not m[: int(1.5 * RATE) + int(0.4 * RATE)].any()
    k_hat, fitted = _fit(demos)
    assert fitted and k_hat == pytest.approx(6.0, rel=0.1)
    assert convergence_rate(e[m], coordinate_velocity(e, RATE)[m], 5.0).r2 > 0.9
    every = [convergence_rate(d, coordinate_velocity(d, RATE), 5.0) for d in demos]
    assert all(not f or k < 4.0 for k, f, _ in every)   # the whole span: no first-order law, or under 4 /s


def test_the_rate_falls_back_without_enough_samples_errors_or_convergence():
    rng = np.random.default_rng(0)
    e = _approach(4.0, 0.05, rng, 1e-4)
    v = coordinate_velocity(e, RATE)
    assert convergence_rate(e[:10], v[:10], 5.0) == (5.0, False, None)          # too few samples
    still = rng.normal(0.0, 1e-4, 300)
    assert convergence_rate(still, coordinate_velocity(still, RATE), 5.0) == (5.0, False, None)  # errors: noise
    away = e[::-1].copy()                                                         # diverging: k < 0
    assert convergence_rate(away, coordinate_velocity(away, RATE), 2.5) == (2.5, False, None)
    fast = 0.05 * np.exp(-200.0 * np.arange(50) / 1000.0)                         # beyond the range: clipped
    assert convergence_rate(fast, -200.0 * fast, 5.0)[:2] == (GAIN_RANGE[1], True)
    slow = 0.05 * np.exp(-0.1 * np.arange(50) / RATE)
    assert convergence_rate(slow, -0.1 * slow, 5.0)[:2] == (GAIN_RANGE[0], True)
    ramp = np.linspace(0.03, 0.0, 100)                                            # a constant-speed approach
    flat = convergence_rate(ramp, np.full(100, -0.03) + rng.normal(0, 1e-3, 100), 5.0)
    assert flat[:2] == (5.0, False) and flat.r2 < 0                                # no first-order law: falls back
    assert not approach_samples(still * 0.0, still * 0.0).any()


def test_the_drag_is_the_high_quantile_of_the_tangential_force():
    """Coulomb friction μ·F_n with a press of 5 ± 1 N and μ = 0.4: the drag is the 95th percentile of μ·F_n."""
    rng = np.random.default_rng(1)
    fn = rng.normal(5.0, 1.0, 5000)
    f_t = 0.4 * fn
    assert drag_force(f_t) == pytest.approx(0.4 * np.percentile(fn, 95), rel=1e-9)
    assert drag_force(f_t) == pytest.approx(0.4 * (5.0 + 1.645), rel=0.03)
    assert drag_force(np.array([])) == 0.0 and drag_force(-f_t) == 0.0


def _cycle(**changes) -> S.LimitCycle:
    base = dict(arm="right", state=1, frame="bowl", tcp_m=[0.0, 0.0, 0.25], radius_m=0.08, height_m=0.04,
                entry_radius_m=0.05, entry_height_m=0.19, omega_rad_s=2.0, k_radial=2.0, k_axial=6.0,
                quaternion=[1.0, 0.0, 0.0, 0.0], force_n=5.0, force_sd_n=1.0, stiffness=[1500.0, 1500.0, 1500.0],
                rounds=3.0, timeout_s=30.0, after_arm="", after_state=0, criterion=0.8,
                demonstrated={"rounds": [3.0]}, k_radial_source="demonstrations", k_axial_source="config",
                k_radial_r2=0.5, k_axial_r2=None, tangential_force_n=4.0)
    base.update(changes)
    return S.LimitCycle(**base)


def test_the_new_fields_round_trip_and_a_cycle_without_them_keeps_the_old_behaviour():
    c = _cycle()
    doc = dataclasses.asdict(c)
    assert S.build(S.LimitCycle, doc, "$") == c
    new = ("k_radial_source", "k_axial_source", "k_radial_r2", "k_axial_r2", "tangential_force_n")
    old = {k: v for k, v in doc.items() if k not in new}
    o = S.build(S.LimitCycle, old, "$")
    assert [getattr(o, k) for k in new] == ["config", "config", None, None, None]
    assert RT.cycle_lead_m(o, 60.0) == pytest.approx(RT.CYCLE_LEAD_S * 2.0 * 0.08)
    with pytest.raises(ValueError, match="k_radial_source"):
        S.build(S.LimitCycle, {**doc, "k_radial_source": "guess"}, "$")


def test_the_lead_supplies_the_drag_through_the_tool_points_compliance_or_the_travel():
    """lead = max(travel in CYCLE_LEAD_S, drag · (1/K_t + |tcp|²/K_rot)): a large drag leads further, a small
    one keeps the travel; no orientation spring counted without a tool offset."""
    travel = RT.CYCLE_LEAD_S * 2.0 * 0.08
    big = _cycle(tangential_force_n=20.0)
    assert RT.cycle_lead_m(big, 60.0) == pytest.approx(20.0 * (1 / 1500 + 0.25 ** 2 / 60.0))
    assert RT.cycle_lead_m(_cycle(tangential_force_n=1.0), 60.0) == pytest.approx(travel)
    assert RT.cycle_lead_m(_cycle(tangential_force_n=40.0, tcp_m=[0.0, 0.0, 0.0])) == pytest.approx(40.0 / 1500)
    assert RT.cycle_lead_m(_cycle(tangential_force_n=20.0, stiffness=[1500.0, 0.0, 1500.0])) == pytest.approx(travel)
