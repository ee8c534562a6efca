"""Eq. 1: the admittance controller reproduces the mass-spring-damper response to a force step."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfdpipe.transport.admittance import AdmittanceFrame, AdmittanceParams, step_response


def _simulate(m, b, k, force, axis, dt=2e-4, duration=2.0, yaw=0.0):
    params = AdmittanceParams(np.full(6, m), np.full(6, b), np.full(6, k))
    pose = np.zeros(6)
    pose[5] = yaw
    frame = AdmittanceFrame(params, pose)
    f = np.zeros(6)
    f[axis] = force
    n = int(round(duration / dt))
    out = np.empty(n)
    for i in range(n):
        out[i] = frame.step(dt, f, pose, np.zeros(6), np.zeros(6))[axis] - pose[axis]
    return (np.arange(n) + 1) * dt, out


@pytest.mark.parametrize("m, b, k", [(8.0, 60.0, 3000.0),    # under-damped (ζ ≈ 0.19)
                                     (8.0, 2 * np.sqrt(8 * 3000.0), 3000.0),  # critical
                                     (8.0, 800.0, 3000.0),   # over-damped
                                     (10.0, 80.0, 0.0)])     # a damper: the x, y, φ_z of the shipped specs
@pytest.mark.parametrize("axis", [0, 3])
def test_force_step_matches_the_analytic_response(m, b, k, axis):
    t, x = _simulate(m, b, k, 10.0, axis)
    exact = step_response(m, b, k, 10.0, t)
    assert np.abs(x - exact).max() <= 5e-3 * np.abs(exact).max()  # semi-implicit Euler, first order in dt
    if k > 0:
        assert x[-1] == pytest.approx(10.0 / k, rel=0.02 if b > 100 else 0.2)


@settings(max_examples=40, deadline=None)
@given(m=st.floats(1.0, 20.0), b=st.floats(5.0, 500.0), k=st.floats(0.0, 5000.0), f=st.floats(-30.0, 30.0),
       yaw=st.floats(-3.0, 3.0))
def test_response_turns_with_the_walking_frame(m, b, k, f, yaw):
    """A force along the walking frame's x gives the same response whatever the heading (M, B, K per DOF of
    the walking frame), and a torque about the walking x axis the same roll."""
    params = AdmittanceParams(np.array([m, 2 * m, m, m, 2 * m, m]), np.array([b, 3 * b, b, b, 3 * b, b]),
                              np.array([k, 0.5 * k, k, k, 0.5 * k, k]))
    c, s = np.cos(yaw), np.sin(yaw)
    out = []
    for heading, force in ((0.0, np.array([f, 0, 0, f, 0, 0])), (yaw, np.array([c * f, s * f, 0, c * f, s * f, 0]))):
        pose = np.zeros(6)
        pose[5] = heading
        frame = AdmittanceFrame(params, pose)
        for _ in range(300):
            frame.step(1e-3, force, pose, np.zeros(6), np.zeros(6))
        d = frame.x - pose
        out.append((c * d[0] + s * d[1], -s * d[0] + c * d[1], d[3]) if heading else (d[0], d[1], d[3]))
    assert np.allclose(out[0], out[1], atol=1e-12 + 1e-9 * abs(f))


def test_lateral_force_moves_along_the_walking_frame():
    params = AdmittanceParams(np.ones(6), np.array([10.0, 100.0, 10, 1, 1, 1]), np.zeros(6))
    pose = np.zeros(6)
    pose[5] = np.pi / 2  # facing world +y: walking x = world y
    frame = AdmittanceFrame(params, pose)
    for _ in range(2000):
        frame.step(1e-3, np.array([0.0, 5.0, 0, 0, 0, 0]), pose, np.zeros(6), np.zeros(6))
    assert frame.v[1] == pytest.approx(0.5, rel=0.05)  # forward damping 10 N·s/m, not the lateral 100


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="AdmittanceParams.mass"):
        AdmittanceParams(np.zeros(6), np.ones(6), np.ones(6))
    with pytest.raises(ValueError, match="AdmittanceParams.stiffness"):
        AdmittanceParams(np.ones(6), np.ones(6), -np.ones(6))
