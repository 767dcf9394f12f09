"""Finite rotations, batched over a trailing axis (thesis section 3.4.3, eqs. 30-34, 46).

Every function accepts a single item (vector shape ``(3,)``, matrix shape ``(3, 3)``) or a batch
with the batch axes LAST (``(3, n)``, ``(3, 3, n)``, or more trailing axes).

Conventions
-----------
* ``hat(v) @ u == cross(v, u)``.
* ``expm_so3(v)`` is the rotation by the angle ``|v|`` about ``v`` (Rodrigues, eq. 46).
* ``logm_so3`` is its inverse with ``|v| in [0, pi]``.
* ``t_operator(v)`` is the operator T of eq. (34): ``T = 1 + (1-cos t)/t^2 v^ + (t - sin t)/t^3 v^2``.
  It is the left-trivialised differential of exp:
  ``d/de [expm(v + e dv)] expm(v)^T |_(e=0) = hat(T(v) dv)``.
* Spatial spin update of a frame (eq. 47): ``Lambda <- expm(w) Lambda``.

All coefficient functions use series expansions near zero so nothing divides by zero and
relative accuracy is kept down to tiny angles; the log is computed through a quaternion
(Shepperd's method), which stays accurate up to and at ``pi``.
"""

from __future__ import annotations

import math

import numpy as np

from bendact_cli.mechanics import _kinematics_kernel as _kk

__all__ = [
    "hat",
    "vee",
    "expm_so3",
    "logm_so3",
    "t_operator",
    "t_operator_inverse",
    "compose",
    "transpose",
    "matvec",
    "is_rotation",
    "frame_from_tangent",
    "rotation_from_tangent",
    "rotation_about_axis",
    "rotation_between",
    "interpolate_frames",
    "tangent_angle_frame",
    "quaternion_from_matrix",
    "rotate_vector",
    "t_operator_apply",
    "log_and_half",
    "rotate_frames",
]


_F64 = np.dtype(np.float64)


def _flat(a, lead: int):
    """(a C-contiguous (lead dims, m) view or copy of ``a``, its batch shape): the compiled loops
    take one trailing batch axis (the common case, one batch axis already contiguous, is passed as
    it is: on small batches these few calls cost as much as the loop)."""
    if a.ndim == lead + 1:
        return (a if a.flags.c_contiguous else np.ascontiguousarray(a)), None
    batch = a.shape[lead:]
    return np.ascontiguousarray(a.reshape(a.shape[:lead] + (math.prod(batch),))), batch


def _shaped(out, lead: tuple, batch):
    return out if batch is None else out.reshape(lead + batch)


def hat(v):
    """Skew matrix of ``v``: shape (3, ...) -> (3, 3, ...)."""
    v = np.asarray(v, dtype=float)
    z = np.zeros_like(v[0])
    return np.array([[z, -v[2], v[1]], [v[2], z, -v[0]], [-v[1], v[0], z]])


def vee(S):
    """Axial vector of the skew part of ``S``: (3, 3, ...) -> (3, ...)."""
    S = np.asarray(S, dtype=float)
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


def compose(A, B):
    """Batched matrix product ``A @ B`` for (3, 3, ...) arrays."""
    return np.einsum("ik...,kj...->ij...", A, B)


def transpose(A):
    """Batched transpose of (3, 3, ...) arrays."""
    return np.swapaxes(A, 0, 1)


def matvec(A, v):
    """Batched ``A @ v``: (3, 3, ...) x (3, ...) -> (3, ...)."""
    return np.einsum("ik...,k...->i...", A, v)


def _ab(theta):
    """a = sin t / t and b = (1 - cos t)/t^2 for t >= 0 (series below 1e-4)."""
    theta = np.asarray(theta, dtype=float)
    small = theta < 1e-4
    t = np.where(small, 1.0, theta)
    t2s = theta * theta
    a = np.where(small, 1.0 - t2s / 6.0, np.sin(t) / t)
    sh = np.sin(0.5 * t) / t
    b = np.where(small, 0.5 - t2s / 24.0, 2.0 * sh * sh)
    return a, b


def _c(theta):
    """c = (t - sin t)/t^3 for t >= 0 (series below 0.1)."""
    theta = np.asarray(theta, dtype=float)
    small = theta < 0.1
    t = np.where(small, 1.0, theta)
    t2 = theta * theta
    c_series = 1.0 / 6.0 + t2 * (-1.0 / 120.0 + t2 * (1.0 / 5040.0 + t2 * (-1.0 / 362880.0 + t2 / 39916800.0)))
    return np.where(small, c_series, (t - np.sin(t)) / (t * t * t))


def _coefficients(theta):
    """Return a = sin t / t, b = (1 - cos t)/t^2, c = (t - sin t)/t^3, accurate for all t >= 0."""
    a, b = _ab(theta)
    return a, b, _c(theta)


def _cross(a, b):
    """Cross product along axis 0 of (3, ...) arrays (faster than np.cross for small batches)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def expm_so3(v):
    """Rotation matrix exp(v^) by Rodrigues' formula (eq. 46): (3, ...) -> (3, 3, ...).

    Written as R = cos t 1 + a v^ + b v vᵀ (a = sin t/t, b = (1 - cos t)/t^2), component-wise."""
    v = np.asarray(v, dtype=float)
    k = _kk.kernels()
    if k is not None:
        vf, batch = _flat(v, 1)
        out = np.empty((3, 3, vf.shape[1]))
        k.expm(vf, out)
        return _shaped(out, (3, 3), batch)
    return _expm_so3_numpy(v)


def rotate_frames(v, F):
    """Frames turned by the spatial spins ``v`` (3, ...) [rad]: ``exp(v^) F`` for F (3, 3, ...)
    (the spin update of eq. 47), the same numbers as ``compose(expm_so3(v), F)`` in one pass."""
    k = _kk.kernels()
    if k is not None and type(v) is np.ndarray and type(F) is np.ndarray and v.ndim == 2 and F.ndim == 3:
        # the Newton update's case (one batch axis, float64, C-contiguous: the compiled loop takes the
        # arrays as they are; the general checks below cost twice the loop on a small rod)
        sv, sF = v.shape, F.shape
        if sv[0] == 3 and sF[0] == 3 and sF[1] == 3 and sF[2] == sv[1] and v.dtype is _F64 and F.dtype is _F64 \
                and v.flags.c_contiguous and F.flags.c_contiguous:
            out = np.empty(sF)
            k.rotate(v, F, out)
            return out
    v = np.asarray(v, dtype=float)
    F = np.asarray(F, dtype=float)
    if k is not None and v.shape[:1] == (3,) and F.shape[:2] == (3, 3) and F.shape[2:] == v.shape[1:]:
        vf, batch = _flat(v, 1)
        Ff, _ = _flat(F, 2)
        out = np.empty_like(Ff)
        k.rotate(vf, Ff, out)
        return _shaped(out, (3, 3), batch)
    return np.einsum("ij...,jk...->ik...", _expm_so3_numpy(v), F)


def _expm_so3_numpy(v):
    """NumPy reference of :func:`expm_so3` (v a float array)."""
    x, y, z = v[0], v[1], v[2]
    t2 = x * x + y * y + z * z
    a, b = _ab(np.sqrt(t2))
    c = 1.0 - b * t2          # = cos t
    bx, by, bz = b * x, b * y, b * z
    ax, ay, az = a * x, a * y, a * z
    return np.array([[c + bx * x, bx * y - az, bx * z + ay],
                     [bx * y + az, c + by * y, by * z - ax],
                     [bx * z - ay, by * z + ax, c + bz * z]])


def rotate_vector(v, u):
    """exp(v^) u without forming the matrix: (3, ...) x (3, ...) -> (3, ...)."""
    v = np.asarray(v, dtype=float)
    t2 = np.einsum("i...,i...->...", v, v)
    a, b = _ab(np.sqrt(t2))
    vxu = _cross(v, u)
    return u + a * vxu + b * _cross(v, vxu)


def t_operator_apply(v, u):
    """T(v^) u (eq. 34) without forming the matrix: u + b v×u + c v×(v×u)."""
    v = np.asarray(v, dtype=float)
    theta = np.sqrt(np.einsum("i...,i...->...", v, v))
    _, b = _ab(theta)
    c = _c(theta)
    vxu = _cross(v, u)
    return u + b * vxu + c * _cross(v, vxu)


def quaternion_from_matrix(R):
    """Unit quaternion (w, x, y, z) with w >= 0 of rotation matrices (3, 3, ...) -> (4, ...).

    Shepperd's method: the largest of the four candidate pivots is used, so the result is
    accurate for every angle including pi.
    """
    R = np.asarray(R, dtype=float)
    k = _kk.kernels()
    if k is not None:
        Rf, batch = _flat(R, 2)
        out = np.empty((4, Rf.shape[2]))
        k.quaternion(Rf, out)
        return _shaped(out, (4,), batch)
    return _quaternion_numpy(R)


def _quaternion_numpy(R):
    """NumPy reference of :func:`quaternion_from_matrix` (R a float array)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    piv = np.array([tr, R[0, 0], R[1, 1], R[2, 2]])
    k = np.argmax(piv, axis=0)
    # Candidate quaternions (unnormalised, each scaled by 4 * its pivot component)
    q0 = np.array([1.0 + tr, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    q1 = np.array([R[2, 1] - R[1, 2], 1.0 + 2.0 * R[0, 0] - tr, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0]])
    q2 = np.array([R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], 1.0 + 2.0 * R[1, 1] - tr, R[1, 2] + R[2, 1]])
    q3 = np.array([R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], 1.0 + 2.0 * R[2, 2] - tr])
    q = np.where(k == 0, q0, np.where(k == 1, q1, np.where(k == 2, q2, q3)))
    q = q / np.sqrt(np.einsum("i...,i...->...", q, q))
    return np.where(q[0] < 0.0, -q, q)


def _quaternion_fast(R):
    """Quaternion (w >= 0) via the trace branch when every rotation is below 120 deg (trace > 0:
    the pivot 1 + tr >= 1 is safe), otherwise Shepperd's method."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if np.all(tr > 0.0):
        q = np.array([1.0 + tr, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        return q / np.sqrt(np.einsum("i...,i...->...", q, q))
    return _quaternion_numpy(R)


def _log_from_quaternion(q):
    w = q[0]
    qv = q[1:]
    s = np.sqrt(np.einsum("i...,i...->...", qv, qv))
    small = s < 1e-6
    ss = np.where(small, 1.0, s)
    ws = np.where(small, w, 1.0)
    f = np.where(small, (2.0 / ws) * (1.0 - s * s / (3.0 * ws * ws)), 2.0 * np.arctan2(s, w) / ss)
    return f * qv


def _matrix_from_quaternion(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def log_and_half(R):
    """(log(R) (3, ...), exp(log(R)/2) (3, 3, ...)) in one pass through the quaternion: the half
    rotation is the normalised (q + 1) (eq. 31's exp(Θ/2) without a second Rodrigues evaluation)."""
    R = np.asarray(R, dtype=float)
    k = _kk.kernels()
    if k is not None:
        Rf, batch = _flat(R, 2)
        theta, half = np.empty((3, Rf.shape[2])), np.empty_like(Rf)
        k.log_half(Rf, theta, half)
        return _shaped(theta, (3,), batch), _shaped(half, (3, 3), batch)
    q = _quaternion_fast(R)
    theta = _log_from_quaternion(q)
    h = q.copy()
    h[0] += 1.0
    h = h / np.sqrt(np.einsum("i...,i...->...", h, h))
    return theta, _matrix_from_quaternion(h)


def logm_so3(R):
    """Rotation vector v (|v| in [0, pi]) with exp(v^) = R: (3, 3, ...) -> (3, ...)."""
    R = np.asarray(R, dtype=float)
    k = _kk.kernels()
    if k is not None:
        Rf, batch = _flat(R, 2)
        out = np.empty((3, Rf.shape[2]))
        k.logm(Rf, out)
        return _shaped(out, (3,), batch)
    q = _quaternion_numpy(R)
    w = q[0]
    qv = q[1:]
    s = np.sqrt(np.einsum("i...,i...->...", qv, qv))
    theta = 2.0 * np.arctan2(s, w)
    small = s < 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        f_direct = theta / s
    # w ~ 1 when s is small (w >= 0): 2 atan(s/w)/s = (2/w)(1 - s^2/(3 w^2) + ...)
    ws = np.where(small, w, 1.0)
    f_series = (2.0 / ws) * (1.0 - s * s / (3.0 * ws * ws))
    f = np.where(small, f_series, f_direct)
    return f * qv


def t_operator(v):
    """Operator T(v^) of eq. (34): (3, ...) -> (3, 3, ...)."""
    v = np.asarray(v, dtype=float)
    theta = np.sqrt(np.einsum("i...,i...->...", v, v))
    _, b, c = _coefficients(theta)
    V = hat(v)
    V2 = np.einsum("ik...,kj...->ij...", V, V)
    eye = np.eye(3).reshape((3, 3) + (1,) * (v.ndim - 1))
    return eye + b * V + c * V2


def t_operator_inverse(v):
    """Inverse of T(v^): 1 - v^/2 + (1/t^2)(1 - (t/2) cot(t/2)) v^2 (valid for |v| < 2 pi)."""
    v = np.asarray(v, dtype=float)
    theta = np.sqrt(np.einsum("i...,i...->...", v, v))
    t2 = theta * theta
    small = theta < 0.1
    with np.errstate(divide="ignore", invalid="ignore"):
        half = 0.5 * theta
        d_direct = (1.0 - half * np.cos(half) / np.sin(half)) / t2
    d_series = 1.0 / 12.0 + t2 * (1.0 / 720.0 + t2 * (1.0 / 30240.0 + t2 / 1209600.0))
    d = np.where(small, d_series, d_direct)
    V = hat(v)
    V2 = np.einsum("ik...,kj...->ij...", V, V)
    eye = np.eye(3).reshape((3, 3) + (1,) * (v.ndim - 1))
    return eye - 0.5 * V + d * V2


def is_rotation(R, tol: float = 1e-9) -> bool:
    """True if every matrix of the batch is orthonormal with determinant +1 (within ``tol``)."""
    R = np.asarray(R, dtype=float)
    if R.shape[:2] != (3, 3):
        return False
    k = _kk.kernels()
    if k is not None:
        # (the determinant by cofactors, not LU: the two differ by rounding, ~1e-16 against ``tol``)
        return bool(k.is_rotation(_flat(R, 2)[0], float(tol)))
    if not np.all(np.isfinite(R)):
        return False
    RtR = np.einsum("ki...,kj...->ij...", R, R)
    eye = np.eye(3).reshape((3, 3) + (1,) * (R.ndim - 2))
    det = np.linalg.det(np.moveaxis(R, (0, 1), (-2, -1)))
    return bool(np.all(np.abs(RtR - eye) < tol) and np.all(np.abs(det - 1.0) < tol))


def _normalise(v):
    n = np.sqrt(np.einsum("i...,i...->...", v, v))
    return v / n, n


def frame_from_tangent(tangent, a2_hint=(0.0, 0.0, 1.0)):
    """Frames (3, 3, ...) with a1 = tangent/|tangent| and a2 = the part of ``a2_hint`` normal to a1.

    Parameters
    ----------
    tangent: (3, ...) array
        Direction of the centre line (a1, the section normal).
    a2_hint: (3,) or (3, ...) array
        Direction the a2 director should point to (e.g. the bending axis of in-plane bending
        about the principal axis 2). Must not be parallel to the tangent; if it is, a fallback
        axis (global x, then y) is used.

    Returns columns (a1, a2, a3) with a3 = a1 x a2.
    """
    t = np.asarray(tangent, dtype=float)
    a1, nt = _normalise(t)
    if np.any(nt == 0.0):
        raise ValueError("tangent vector of zero length")
    h = np.asarray(a2_hint, dtype=float)
    if h.ndim == 1:
        h = h.reshape((3,) + (1,) * (t.ndim - 1))
    h = np.broadcast_to(h, t.shape)
    a2 = h - np.einsum("i...,i...->...", h, a1) * a1
    n2 = np.sqrt(np.einsum("i...,i...->...", a2, a2))
    for fallback in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)):
        bad = n2 < 1e-8
        if not np.any(bad):
            break
        fb = np.broadcast_to(np.array(fallback).reshape((3,) + (1,) * (t.ndim - 1)), t.shape)
        alt = fb - np.einsum("i...,i...->...", fb, a1) * a1
        a2 = np.where(bad, alt, a2)
        n2 = np.sqrt(np.einsum("i...,i...->...", a2, a2))
    a2 = a2 / n2
    a3 = np.cross(a1, a2, axis=0)
    return np.stack([a1, a2, a3], axis=1)


#: Alias kept for the contract name.
rotation_from_tangent = frame_from_tangent


def rotation_about_axis(axis, angle):
    """Rotation matrix (3, 3) (or batch) by ``angle`` [rad] about ``axis`` (3,)."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=0)
    return expm_so3(axis * angle)


def rotation_between(a, b):
    """Smallest rotation taking unit direction ``a`` to ``b`` ((3, ...) each) -> (3, 3, ...)."""
    a, _ = _normalise(np.asarray(a, dtype=float))
    b, _ = _normalise(np.asarray(b, dtype=float))
    axis = np.cross(a, b, axis=0)
    s = np.sqrt(np.einsum("i...,i...->...", axis, axis))
    c = np.einsum("i...,i...->...", a, b)
    angle = np.arctan2(s, c)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(s > 1e-12, axis / s * angle, 0.0 * axis)
    # antiparallel: any axis normal to a
    anti = (s <= 1e-12) & (c < 0)
    if np.any(anti):
        perp = frame_from_tangent(a, (0.0, 0.0, 1.0))[:, 1]
        v = np.where(anti, perp * np.pi, v)
    return expm_so3(v)


def interpolate_frames(R0, R1, t):
    """Spherical interpolation exp(t log(R1 R0^T)) R0 between two frames (3, 3).

    ``t`` is an array of parameters (n,) in [0, 1]; returns (3, 3, n).
    """
    R0 = np.asarray(R0, dtype=float)
    R1 = np.asarray(R1, dtype=float)
    v = logm_so3(R1 @ R0.T)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    return np.einsum("ijn,jk->ikn", expm_so3(v[:, None] * t[None, :]), R0)


def tangent_angle_frame(angle, plane_normal=(0.0, 0.0, 1.0), reference=(1.0, 0.0, 0.0), twist=0.0):
    """Frame whose tangent a1 makes ``angle`` [rad] with ``reference`` in the plane normal to
    ``plane_normal`` (counter-clockwise about it), with a2 = plane_normal before the ``twist``
    [rad] about a1 is applied. Convenience for planar end conditions (e.g. section 3.6.1).
    """
    n = np.asarray(plane_normal, dtype=float)
    n = n / np.linalg.norm(n)
    e = np.asarray(reference, dtype=float)
    e = e - e.dot(n) * n
    e = e / np.linalg.norm(e)
    t = np.cos(angle) * e + np.sin(angle) * np.cross(n, e)
    F = frame_from_tangent(t, n)
    if twist:
        F = expm_so3(F[:, 0] * twist) @ F
    return F
