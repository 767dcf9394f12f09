"""Compiled (numba) loops of the finite-rotation kernels of :mod:`.rotations` and the chord sums of
:meth:`.model.Model.curve_length`.

On the models of a Newton iteration (tens of nodes) the NumPy versions are bound by the per-call
overhead of 20-40 small array operations, not by arithmetic; one loop over the batch with scalar
3x3 algebra does the same work in about a microsecond, and stays O(n) (and faster than NumPy,
with no temporaries) at 10 000 entries.

Each loop repeats the NumPy reference's operations in the reference's order (the same
association of every sum and product, the same series switch-overs and quaternion branches; numba
compiles without fast-math, so no contraction into fused multiply-adds), and ``sqrt``, ``sin`` and
``atan2`` are the C library's on both paths: the results are bitwise equal to the NumPy fallback
(tests/unit/test_kinematics_kernel.py checks both paths on random rotations up to and at pi).

Optional: used when ``numba`` imports (extra ``fast``) and the environment variable
``BENDACT_NO_NUMBA`` is not ``1``. numba is imported lazily, on the first call, so importing
bendact does not pay for it; ``cache=True`` keeps the machine code in ``__pycache__``.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from bendact_cli.mechanics._compiled import LazyKernel, njit



# ----------------------------------------------------------------------------- loops (compiled)
def _ab(theta):  # pragma: no cover - compiled
    """a = sin t / t, b = (1 - cos t)/t^2: rotations._ab, element by element."""
    t2s = theta * theta
    if theta < 1e-4:
        return 1.0 - t2s / 6.0, 0.5 - t2s / 24.0
    sh = math.sin(0.5 * theta) / theta
    return math.sin(theta) / theta, 2.0 * sh * sh


def _rodrigues(x, y, z):  # pragma: no cover - compiled
    """The nine entries (row by row) of exp(v^) for v = (x, y, z): I + a v^ + b v^2 written out,
    a = sin t / t, b = (1 - cos t) / t^2 (rotations.expm_so3, in scalars: registers, not arrays)."""
    t2 = x * x + y * y + z * z
    a, b = _ab(math.sqrt(t2))
    c = 1.0 - b * t2
    bx = b * x
    by = b * y
    bz = b * z
    ax = a * x
    ay = a * y
    az = a * z
    return (c + bx * x, bx * y - az, bx * z + ay,
            bx * y + az, c + by * y, by * z - ax,
            bx * z - ay, by * z + ax, c + bz * z)


def _expm_loop(v, out):  # pragma: no cover - compiled
    """out (3, 3, m) = exp(v^) for v (3, m) (rotations.expm_so3)."""
    for e in range(v.shape[1]):
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rodrigues(v[0, e], v[1, e], v[2, e])
        out[0, 0, e] = r00
        out[0, 1, e] = r01
        out[0, 2, e] = r02
        out[1, 0, e] = r10
        out[1, 1, e] = r11
        out[1, 2, e] = r12
        out[2, 0, e] = r20
        out[2, 1, e] = r21
        out[2, 2, e] = r22


def _rotate_loop(v, F, out):  # pragma: no cover - compiled
    """out (3, 3, m) = exp(v^) F for v (3, m), F (3, 3, m): the spin update of frames (eq. 47),
    each product entry summed as einsum("ijn,jkn->ikn") sums it (from zero, j = 0, 1, 2 in turn);
    the rotation stays in scalars (registers), not a scratch array."""
    for e in range(v.shape[1]):
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rodrigues(v[0, e], v[1, e], v[2, e])
        for k in range(3):
            f0 = F[0, k, e]
            f1 = F[1, k, e]
            f2 = F[2, k, e]
            out[0, k, e] = ((0.0 + r00 * f0) + r01 * f1) + r02 * f2
            out[1, k, e] = ((0.0 + r10 * f0) + r11 * f1) + r12 * f2
            out[2, k, e] = ((0.0 + r20 * f0) + r21 * f1) + r22 * f2


def _shepperd(R, e, q):  # pragma: no cover - compiled
    """Unnormalised quaternion of R[:, :, e] from the largest of the four pivots (first on ties, as
    np.argmax) into q (4,): rotations.quaternion_from_matrix before its normalisation."""
    tr = R[0, 0, e] + R[1, 1, e] + R[2, 2, e]
    piv = 0
    best = tr
    for k in range(3):
        if R[k, k, e] > best:
            best = R[k, k, e]
            piv = k + 1
    if piv == 0:
        q[0] = 1.0 + tr
        q[1] = R[2, 1, e] - R[1, 2, e]
        q[2] = R[0, 2, e] - R[2, 0, e]
        q[3] = R[1, 0, e] - R[0, 1, e]
    elif piv == 1:
        q[0] = R[2, 1, e] - R[1, 2, e]
        q[1] = 1.0 + 2.0 * R[0, 0, e] - tr
        q[2] = R[0, 1, e] + R[1, 0, e]
        q[3] = R[0, 2, e] + R[2, 0, e]
    elif piv == 2:
        q[0] = R[0, 2, e] - R[2, 0, e]
        q[1] = R[0, 1, e] + R[1, 0, e]
        q[2] = 1.0 + 2.0 * R[1, 1, e] - tr
        q[3] = R[1, 2, e] + R[2, 1, e]
    else:
        q[0] = R[1, 0, e] - R[0, 1, e]
        q[1] = R[0, 2, e] + R[2, 0, e]
        q[2] = R[1, 2, e] + R[2, 1, e]
        q[3] = 1.0 + 2.0 * R[2, 2, e] - tr


def _quaternion_loop(R, out):  # pragma: no cover - compiled
    """out (4, m): unit quaternions (w >= 0) of R (3, 3, m) (rotations.quaternion_from_matrix)."""
    q = np.empty(4)
    for e in range(R.shape[2]):
        _shepperd(R, e, q)
        qn = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        sgn = -1.0 if q[0] / qn < 0.0 else 1.0
        for k in range(4):
            out[k, e] = q[k] / qn if sgn > 0.0 else -(q[k] / qn)


def _unit_log(q):  # pragma: no cover - compiled
    """Normalise the quaternion q (4,) in place to |q| = 1 with w >= 0 and return the factor f of its
    log, v = f (x, y, z) (rotations.logm_so3: series below |xyz| = 1e-6)."""
    qn = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for k in range(4):
        q[k] /= qn
    if q[0] < 0.0:
        for k in range(4):
            q[k] = -q[k]
    w = q[0]
    s = math.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if s < 1e-6:
        return (2.0 / w) * (1.0 - s * s / (3.0 * w * w))
    return 2.0 * math.atan2(s, w) / s


def _logm_loop(R, out):  # pragma: no cover - compiled
    """out (3, m) = log of R (3, 3, m), |v| in [0, pi] (rotations.logm_so3)."""
    q = np.empty(4)
    for e in range(R.shape[2]):
        _shepperd(R, e, q)
        f = _unit_log(q)
        for k in range(3):
            out[k, e] = f * q[k + 1]


def _log_half_loop(R, theta, half):  # pragma: no cover - compiled
    """theta (3, m) = log R and half (3, 3, m) = exp(log(R)/2) for R (3, 3, m)
    (rotations.log_and_half: the trace branch for the whole batch when every trace is positive,
    else Shepperd's largest pivot)."""
    m = R.shape[2]
    all_positive = True
    for e in range(m):
        if not R[0, 0, e] + R[1, 1, e] + R[2, 2, e] > 0.0:
            all_positive = False
            break
    q = np.empty(4)
    for e in range(m):
        if all_positive:
            q[0] = 1.0 + (R[0, 0, e] + R[1, 1, e] + R[2, 2, e])
            q[1] = R[2, 1, e] - R[1, 2, e]
            q[2] = R[0, 2, e] - R[2, 0, e]
            q[3] = R[1, 0, e] - R[0, 1, e]
        else:
            _shepperd(R, e, q)
        f = _unit_log(q)   # (the trace branch has w = (1 + tr) / |q| > 0: no sign flip there)
        for k in range(3):
            theta[k, e] = f * q[k + 1]
        hw = q[0] + 1.0
        hx = q[1]
        hy = q[2]
        hz = q[3]
        hn = math.sqrt(hw * hw + hx * hx + hy * hy + hz * hz)
        hw /= hn
        hx /= hn
        hy /= hn
        hz /= hn
        half[0, 0, e] = 1 - 2 * (hy * hy + hz * hz)
        half[0, 1, e] = 2 * (hx * hy - hw * hz)
        half[0, 2, e] = 2 * (hx * hz + hw * hy)
        half[1, 0, e] = 2 * (hx * hy + hw * hz)
        half[1, 1, e] = 1 - 2 * (hx * hx + hz * hz)
        half[1, 2, e] = 2 * (hy * hz - hw * hx)
        half[2, 0, e] = 2 * (hx * hz - hw * hy)
        half[2, 1, e] = 2 * (hy * hz + hw * hx)
        half[2, 2, e] = 1 - 2 * (hx * hx + hy * hy)


def _is_rotation_loop(R, tol):  # pragma: no cover - compiled
    """True if every R[:, :, e] has |RᵀR - 1| < tol entry-wise and |det R - 1| < tol (NaN fails)."""
    for e in range(R.shape[2]):
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += R[k, i, e] * R[k, j, e]
                if not abs(s - (1.0 if i == j else 0.0)) < tol:
                    return False
        det = (R[0, 0, e] * (R[1, 1, e] * R[2, 2, e] - R[1, 2, e] * R[2, 1, e])
               - R[0, 1, e] * (R[1, 0, e] * R[2, 2, e] - R[1, 2, e] * R[2, 0, e])
               + R[0, 2, e] * (R[1, 0, e] * R[2, 1, e] - R[1, 1, e] * R[2, 0, e]))
        if not abs(det - 1.0) < tol:
            return False
    return True


def _scatter_loop(idx, f, total, peak):  # pragma: no cover - compiled
    """total[idx] += f entry by entry in order (np.bincount's sum, bitwise) for end forces f (12, m)
    [f_i, m_i, f_j, m_j] and their indices idx (12, m); peak (4,) <- the running max |.| of the four
    row triples (f_i, m_i, f_j, m_j), NaN once any entry of the triple is NaN (as np.max)."""
    for c in range(4):
        mx = peak[c]
        nan = mx != mx
        for r in range(3 * c, 3 * c + 3):
            for e in range(f.shape[1]):
                v = f[r, e]
                total[idx[r, e]] += v
                a = abs(v)
                if a != a:
                    nan = True
                elif a > mx:
                    mx = a
        peak[c] = math.nan if nan else mx


def _chord_loop(x, a, b, out):  # pragma: no cover - compiled
    """out (m,) = |x[:, b] - x[:, a]| (d·d summed as einsum("in,in->n") sums it)."""
    for e in range(a.shape[0]):
        d0 = x[0, b[e]] - x[0, a[e]]
        d1 = x[1, b[e]] - x[1, a[e]]
        d2 = x[2, b[e]] - x[2, a[e]]
        out[e] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


# ----------------------------------------------------------------------------- build
#: the namespace of compiled loops, or None (numba missing, ``BENDACT_NO_NUMBA=1``, or the build failed)
kernels = LazyKernel(lambda: _build())


def _build():
    jit = njit
    g = globals()
    # the helpers first, in place of their Python versions: the loops resolve them as globals of
    # this module when they are compiled
    for name in ("_ab", "_rodrigues", "_shepperd", "_unit_log"):
        if not hasattr(g[name], "py_func"):      # (not yet a numba dispatcher)
            g[name] = jit(g[name])
    ns = SimpleNamespace(
        expm=jit(_expm_loop),
        rotate=jit(_rotate_loop),
        quaternion=jit(_quaternion_loop),
        logm=jit(_logm_loop),
        log_half=jit(_log_half_loop),
        chords=jit(_chord_loop),
        scatter=jit(_scatter_loop),
        is_rotation=jit(_is_rotation_loop),
    )
    return ns
