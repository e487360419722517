"""Reference trajectories: boundary conditions, derivatives, limits."""

import numpy as np
import pytest

import robodyn
from robodyn.control import fourier_series, minimum_jerk, quintic, via_points


def numeric_derivatives(ref, t, h=1e-6):
    qp, qm = ref.evaluate(t + h)[0], ref.evaluate(t - h)[0]
    vp, vm = ref.evaluate(t + h)[1], ref.evaluate(t - h)[1]
    return (qp - qm) / (2 * h), (vp - vm) / (2 * h)


@pytest.mark.parametrize("make", [
    lambda: quintic([0.1, -0.2], [0.8, 0.4], 1.3, v0=[0.2, 0.0], a1=[0.0, -0.5]),
    lambda: minimum_jerk([0.1, -0.2], [0.8, 0.4], 1.3),
    lambda: via_points([[0.0, 0.0], [0.5, -0.3], [0.2, 0.4], [0.0, 0.1]], [0.0, 0.7, 1.5, 2.0]),
    lambda: fourier_series([0.1, 0.2], [[0.3, -0.1, 0.05], [0.2, 0.1, -0.2]], [[0.1, 0.0, 0.1], [-0.1, 0.3, 0.0]], 2.5),
])
def test_velocity_and_acceleration_are_the_derivatives(make):
    ref = make()
    t = np.linspace(0.05, ref.duration - 0.05, 37)
    _, v, a = ref.evaluate(t)
    dq, dv = numeric_derivatives(ref, t)
    np.testing.assert_allclose(v, dq, atol=1e-6)
    np.testing.assert_allclose(a, dv, atol=1e-5)


def test_boundary_conditions():
    ref = quintic([0.1, -0.2], [0.8, 0.4], 1.3, v0=[0.2, 0.0], v1=[0.0, 0.1], a0=[0.3, 0.0], a1=[0.0, -0.5])
    q, v, a = ref.evaluate(np.array([0.0, 1.3]))
    np.testing.assert_allclose(q, [[0.1, -0.2], [0.8, 0.4]], atol=1e-14)
    np.testing.assert_allclose(v, [[0.2, 0.0], [0.0, 0.1]], atol=1e-13)
    np.testing.assert_allclose(a, [[0.3, 0.0], [0.0, -0.5]], atol=1e-12)
    mj = minimum_jerk([0.0], [1.0], 2.0)
    q, v, a = mj.evaluate(np.array([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(q[:, 0], [0.0, 0.5, 1.0], atol=1e-15)
    np.testing.assert_allclose(v[:, 0], [0.0, 1.875 / 2.0, 0.0], atol=1e-15)  # peak speed 15/8 (q1 - q0) / T
    # the default quintic is the minimum-jerk motion
    np.testing.assert_allclose(quintic([0.0], [1.0], 2.0).evaluate(0.7)[0], mj.evaluate(0.7)[0], atol=1e-14)


def test_via_points_pass_through_and_rest_at_the_ends():
    points = np.array([[0.0, 0.0], [0.5, -0.3], [0.2, 0.4], [0.0, 0.1]])
    ref = via_points(points, [0.0, 0.7, 1.5, 2.0])
    q, v, a = ref.evaluate(np.array([0.0, 0.7, 1.5, 2.0]))
    np.testing.assert_allclose(q, points, atol=1e-12)
    np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(a[[0, -1]], 0.0, atol=1e-10)
    with pytest.raises(robodyn.DataError, match="must start at 0 and increase"):
        via_points(points, [0.0, 1.0, 0.5, 2.0])


def test_fourier_series_is_periodic():
    ref = fourier_series([0.1], [[0.3, -0.1]], [[0.1, 0.2]], 2.5)
    np.testing.assert_allclose([x for x in ref.evaluate(0.0)], [x for x in ref.evaluate(2.5)], atol=1e-13)
    with pytest.raises(robodyn.DataError, match="need shapes"):
        fourier_series([0.1, 0.2], [[0.3]], [[0.1]], 1.0)


def test_limits_are_checked_with_the_joint_and_time():
    model = robodyn.load("ur5")
    q0 = np.zeros(6)
    quintic(q0, q0 + 0.5, 2.0).check_model_limits(model)  # fine
    with pytest.raises(robodyn.DataError, match=r"velocity limit of 'shoulder_pan_joint' at t = 0.356 s: 3.15"):
        quintic(q0, q0 + 2.0, 1.0).check_model_limits(model)
    with pytest.raises(robodyn.DataError, match=r"acceleration limit of 'joint 1'"):
        minimum_jerk([0, 0], [0.1, 1.0], 1.0).check_limits(acceleration=3.0)
    with pytest.raises(robodyn.DataError, match="duration must be positive"):
        quintic(q0, q0, 0.0)
