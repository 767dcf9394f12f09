"""Unit tests of mechanics/rotations.py (eqs. 34, 46, 47)."""

import numpy as np
import pytest

from bendact_cli.mechanics import rotations as rot

RNG = np.random.default_rng(1234)
ROUND_OFF = 1e-12  # double precision, a few ulps times the matrix size


def random_vectors(n, max_angle):
    v = RNG.normal(size=(3, n))
    v /= np.linalg.norm(v, axis=0)
    return v * RNG.uniform(0.0, max_angle, n)


def test_hat_vee_roundtrip_and_cross_product():
    v = RNG.normal(size=(3, 50))
    u = RNG.normal(size=(3, 50))
    assert np.allclose(rot.vee(rot.hat(v)), v)
    assert np.allclose(rot.matvec(rot.hat(v), u), np.cross(v, u, axis=0))


def test_exp_is_rotation_and_matches_scipy_expm():
    from scipy.linalg import expm

    v = random_vectors(20, 3.0)
    R = rot.expm_so3(v)
    assert rot.is_rotation(R, tol=ROUND_OFF)
    for k in range(20):
        assert np.allclose(R[:, :, k], expm(rot.hat(v[:, k])), atol=1e-13)


@pytest.mark.parametrize("max_angle", [1e-12, 1e-7, 1e-3, 0.5, 3.0, np.pi - 1e-9])
def test_log_of_exp_is_identity(max_angle):
    v = random_vectors(400, max_angle)
    w = rot.logm_so3(rot.expm_so3(v))
    # absolute accuracy ~1e-14 near zero, relative ~1e-12 up to pi - 1e-9
    assert np.all(np.abs(w - v) <= 1e-14 + 1e-12 * np.linalg.norm(v, axis=0))


def test_log_near_pi_is_accurate():
    # angle exactly at and just below pi: the axis must be recovered (sign ambiguity only at pi)
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    for angle in (np.pi - 1e-9, np.pi - 1e-6, np.pi - 1e-3):
        w = rot.logm_so3(rot.expm_so3(axis * angle))
        assert np.allclose(w, axis * angle, atol=1e-9)
    w = rot.logm_so3(rot.expm_so3(axis * np.pi))
    assert np.isclose(np.linalg.norm(w), np.pi)
    assert np.allclose(np.abs(w), np.abs(axis * np.pi), atol=1e-9)


def test_exp_of_log_is_identity_for_random_rotations():
    from scipy.spatial.transform import Rotation

    R = np.moveaxis(Rotation.random(500, random_state=3).as_matrix(), 0, -1)
    assert np.allclose(rot.expm_so3(rot.logm_so3(R)), R, atol=1e-12)


def test_small_angle_series_are_smooth():
    # coefficients continuous across the series threshold
    theta = np.array([0.1 - 1e-12, 0.1 + 1e-12])
    a, b, c = rot._coefficients(theta)
    assert abs(c[0] - c[1]) < 1e-12
    a0, b0, c0 = rot._coefficients(np.array([0.0]))
    assert (a0[0], b0[0], c0[0]) == (1.0, 0.5, 1.0 / 6.0)


@pytest.mark.parametrize("max_angle", [1e-8, 0.05, 1.0, 3.0])
def test_t_operator_is_left_differential_of_exp(max_angle):
    """Eq. (34): d/de exp(v + e dv) exp(v)^T = hat(T(v) dv), checked by central differences."""
    v = random_vectors(30, max_angle)
    dv = RNG.normal(size=(3, 30))
    h = 1e-6
    dR = (rot.expm_so3(v + h * dv) - rot.expm_so3(v - h * dv)) / (2 * h)
    omega = rot.vee(rot.compose(dR, rot.transpose(rot.expm_so3(v))))
    assert np.allclose(omega, rot.matvec(rot.t_operator(v), dv), atol=1e-8)


def test_t_operator_inverse():
    v = random_vectors(50, 3.0)
    P = rot.compose(rot.t_operator(v), rot.t_operator_inverse(v))
    assert np.allclose(P, np.eye(3)[:, :, None], atol=1e-12)


def test_frame_from_tangent_and_interpolation():
    t = RNG.normal(size=(3, 10))
    F = rot.frame_from_tangent(t, (0.0, 0.0, 1.0))
    assert rot.is_rotation(F)
    assert np.allclose(F[:, 0], t / np.linalg.norm(t, axis=0))
    # tangent parallel to the hint falls back to another axis
    F = rot.frame_from_tangent(np.array([0.0, 0.0, 2.0]), (0.0, 0.0, 1.0))
    assert rot.is_rotation(F)
    R0 = rot.expm_so3(np.array([0.1, 0.2, 0.3]))
    R1 = rot.expm_so3(np.array([-1.0, 0.5, 0.7]))
    G = rot.interpolate_frames(R0, R1, [0.0, 0.5, 1.0])
    assert np.allclose(G[:, :, 0], R0) and np.allclose(G[:, :, 2], R1)


def test_rotation_between_and_tangent_angle_frame():
    a = RNG.normal(size=(3, 20))
    b = RNG.normal(size=(3, 20))
    Q = rot.rotation_between(a, b)
    assert np.allclose(rot.matvec(Q, a / np.linalg.norm(a, axis=0)), b / np.linalg.norm(b, axis=0))
    Q = rot.rotation_between(np.array([1.0, 0, 0]), np.array([-1.0, 0, 0]))
    assert np.allclose(Q @ [1.0, 0, 0], [-1.0, 0, 0])
    F = rot.tangent_angle_frame(np.radians(30))
    assert np.allclose(F[:, 0], [np.cos(np.radians(30)), np.sin(np.radians(30)), 0])
    assert np.allclose(F[:, 1], [0, 0, 1])


def test_is_rotation_rejects_reflections_and_nan():
    assert not rot.is_rotation(np.diag([1.0, 1.0, -1.0]))
    assert not rot.is_rotation(np.full((3, 3), np.nan))
    assert not rot.is_rotation(2 * np.eye(3))


@pytest.mark.parametrize("max_angle", [1e-9, 0.3, 2.0, np.pi - 1e-6])
def test_log_and_half_matches_log_and_exp(max_angle):
    v = random_vectors(200, max_angle)
    theta, half = rot.log_and_half(rot.expm_so3(v))
    assert np.allclose(theta, v, atol=1e-12)
    assert np.allclose(half, rot.expm_so3(0.5 * v), atol=1e-12)
