"""Stability along a load path: inertia of the tangent stiffness, critical points, branch jumps.

Definitions
-----------
* Equilibrium path (load control): states u(λ) with f_int(u) = f(λ), λ the load factor and f(λ)
  the external nodal forces. The tangent stiffness K = ∂f_int/∂u (free DoFs). For an exactly
  variational element (trusses, cables) it is the Hessian of the potential energy at an equilibrium
  of conservative (dead) loads, symmetric there, and its symmetric part K_s = (K + Kᵀ)/2 carries
  the stability: the spatial-spin tangent is non-symmetric away from equilibrium. The GEM rod
  element (one-point quadrature, midpoint frame) is not exactly variational: its forces are the
  gradient of its strain energy only up to terms of the order of the element's turning angle, its
  tangent keeps a skew part at equilibrium (1-5 % of max |K| on coarse curved meshes), and K_s
  differs from the potential's Hessian by terms of the order (turning angle) x (axial stiffness),
  which exceed the soft bending stiffnesses of coarse 3-D meshes: K_s indefinite on stable paths,
  while the eigenvalues of K follow those of the Hessian (the Bathe-Bolourchi bend in 4 elements at
  λ = 0.34: lowest eigenvalue of the second-difference Hessian of the potential 4.209, of K 4.210,
  of K_s -13.2; at λ = 1: 6.927, 6.925, -5.8e4). The watch therefore counts the eigenvalues of K
  itself there (:func:`critical_count`).
* Inertia: (n₋, n₀, n₊) = the numbers of negative, zero and positive eigenvalues of K_s. By
  Sylvester's law of inertia they equal the signs of the pivots D of a factorisation
  P K_s Pᵀ = L D Lᵀ (any symmetric permutation P). A state is *stable* when n₋ = n₀ = 0 (a strict
  minimum of the potential energy); K_s positive definite also proves every eigenvalue of a
  non-symmetric K right of zero. The count the watch follows (:func:`critical_count`): n₋ + n₀ of
  K_s when that is 0 or K is symmetric, else the number of eigenvalues of K with Re λ <= 0.
* Critical point: a load factor λ_c at which an eigenvalue of K (of K_s when symmetric) crosses zero
  along the path (det K → 0). With φ the critical mode (K_s φ = 0) and Δf the load increment, it is a
  *limit point* when φ·Δf ≠ 0 (the load cannot grow further along the path: snap-through under
  load control) and a *bifurcation* when φ·Δf = 0 (another path crosses; a symmetric structure
  under symmetric load buckling into an antisymmetric mode, the Euler column). Numerically, at the
  stable end of the bracket: the share of the critical mode in the compliance Δf·K⁻¹Δf tends to 1
  at a limit point and to 0 at a bifurcation (:func:`classify_critical_point`).
* Branch jump: a load step from a stable state a to a converged state b at λ_b that is not on the
  path through a (the issue: an arch inverted past its snap-through, reported as an ordinary
  state). The engines' tests, all cheap:
  (i) the converged state's own tangent keeps the inertia of the path (a bifurcated primary path
  goes on with n₋ = 1) — refused, then located;
  (ii) the work-conjugate displacement Δv = Δf·Δu of the step stays within ``JUMP_RATIO`` times
  the linear prediction Δf·K⁻¹Δf with the tangent at either end (:func:`jump_ratio`): on a smooth
  branch Δv/Δλ² is the mean compliance along the step; for a quadratic fold the step that ends
  exactly at the limit point has ratio 2 against the start tangent, while a jump to a far branch
  moves many times its prediction — refused, then located;
  (iii) in the bisection every Newton iterate keeps the inertia of the path: past a limit point
  Newton's iterates from the stable side cross the unstable branch, so there (small steps from the
  stable side, where Newton stays in the stable region below a fold: concave load-displacement
  curve) an indefinite iterate marks the target as beyond the critical point. Outside the bisection
  iterates are not checked (session 4): large steps on a stable path wander through indefinite
  tangents (the Bathe-Bolourchi bend does at every load step) and converge to states the end-state
  tests (i), (ii) certify;
  (iv) a trust region: a step far beyond a limit point (an arch loaded at 25x its snap-through
  load in its first step) can leap over the unstable region in its first Newton correction and
  converge on the far branch through positive definite tangents only, with a displacement close
  to its linear prediction, which no end-state test sees; so the first correction of a watched
  step may turn a section by at most ``LEAP_ROTATION`` and move a node by at most
  ``LEAP_TRANSLATION`` x the structure size, unless the stiffness along the correction D stays
  positive on its straight segment (D·K D at its quarter points above a tenth of its value at the
  base: a leap over a snap-through crosses the region of negative stiffness between the branches, a
  flexible structure stiffening under load does not), else the step is halved.
  A refused step is bracketed and bisected by :func:`locate_critical_point`; a confirmed critical
  point ends a load-controlled path; a path whose steps are halved down to the engine's limit is
  located the same way and stopped at a critical point when its lowest stiffness has (nearly)
  vanished there, otherwise reported as a plain non-convergence.

Method (why pivots, not eigsh)
------------------------------
The count comes from the pivots of one symmetric factorisation: LAPACK ``dsytrf`` (Bunch-Kaufman
LDLᵀ, 1x1 and 2x2 pivots, exact Sylvester count, n³/3 flops) for dense tangents, SuperLU in
symmetric mode (diagonal pivoting on a symmetric minimum-degree ordering, so P_r = P_c and
U = D Lᵀ) for sparse ones, with the dense factorisation as fallback when SuperLU has to pivot off
the diagonal. One factorisation costs less than the Newton solve that comes with it and gives the
*whole* count, while shift-invert ``eigsh`` needs the same factorisation plus Lanczos iterations
and only sees the eigenvalues near its shift. The lowest mode is computed only once, at a located
critical point, to classify it (:func:`lowest_mode`).

Cost of a dense count (a watched solve takes one per converged step). Rod-chain tangents are
dense arrays filled to 4-15 % above 64 DoFs (a band along the node order); OpenBLAS's unblocked
Bunch-Kaufman (dsytf2: rank-1 updates that skip the zero entries of the pivot column) factorises
them 2-7x faster than the blocked one (dlasyf + dgemm, which is faster on full matrices), so
matrices filled below ``UNBLOCKED_FILL`` (estimated on ~16 rows) are factorised unblocked; up to
LAPACK's block size (nb = 64) both are the same code. Same algorithm, same pivot rule: only the
order of the floating-point sums of the trailing update differs, so the pivots agree to rounding
(measured on rod tangents: within 5e-14 of the largest) and the count can differ only where a
pivot lies within rounding of zero or of the zero test — an exactly singular K_s, whose n₋/n₀
split is round-off whatever the factorisation. A stable state (1x1 pivots, all positive, none
small) is read off min/max of D without the full sign count. With numba (module
``_stability_kernel``) the count is one compiled call: K + Kᵀ written straight into LAPACK's layout,
the fill estimate, scipy's own dsytrf (through ``scipy.linalg.cython_lapack``, with the same
workspace size: the same pivots bit for bit as the f2py call of the fallback, tests/unit/
test_stability_count.py) and the stable-case test (about half the cost at 27-120 DoFs:
benchmarks/bench_stability.py --counts); ``BENDACT_NO_NUMBA=1`` or no numba: the f2py path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import lapack

from bendact_cli.mechanics.solvers import _stability_kernel as _sk

__all__ = ["Inertia", "CriticalPoint", "tangent_inertia", "critical_count", "skew_ratio", "SKEW_TOL", "lowest_mode", "classify_critical_point",
           "jump_ratio", "LEAP_ROTATION", "LEAP_TRANSLATION", "locate_critical_point", "JUMP_RATIO",
           "NEAR_CRITICAL_COMPLIANCE", "BIFURCATION_SHARE", "ZERO_PIVOT", "NEAR_CRITICAL", "leaps",
           "prescribed_motion", "conservative_moments", "dof_scale", "classify_bracket", "critical_message"]

#: a converged load step whose conjugate displacement exceeds this multiple of the linear prediction
#: (with the tangent at either end) jumped to another branch (see the module docstring)
JUMP_RATIO = 3.0
#: a base state whose compliance Δf·K⁻¹Δf exceeds this multiple of the path start's is near-critical
NEAR_CRITICAL_COMPLIANCE = 5.0
#: share of the critical mode in the load compliance below which a critical point is a bifurcation
BIFURCATION_SHARE = 0.5
#: pivots |d| <= ZERO_PIVOT * max |d| count as zero (singular tangent)
ZERO_PIVOT = 1e-13
#: sparse tangents up to this size fall back to the dense LDLᵀ when SuperLU pivots off the diagonal
DENSE_FALLBACK = 4000


@dataclass(frozen=True)
class Inertia:
    """Numbers of negative, zero and positive eigenvalues of the symmetric part of a tangent
    (free DoFs), and the smallest |pivot| relative to the largest (a distance-to-singularity
    indicator, not an eigenvalue). ``method``: "ldlt" (dense Bunch-Kaufman) or "superlu"."""

    negative: int
    zero: int
    positive: int
    min_pivot: float
    method: str

    @property
    def stable(self) -> bool:
        """Positive definite: a strict minimum of the potential energy."""
        return self.negative == 0 and self.zero == 0

    @property
    def n(self) -> int:
        return self.negative + self.zero + self.positive


def _symmetric_part(K):
    if sp.issparse(K):
        K = sp.csc_matrix(K)
        return ((K + K.T) * 0.5).tocsc()
    K = np.asarray(K, float)
    return 0.5 * (K + K.T)


def _pivot_signs(d: np.ndarray, method: str, zero_tol: float) -> Inertia:
    d = np.asarray(d, float)
    if d.size == 0:
        return Inertia(0, 0, 0, 1.0, method)
    mag = np.abs(d)
    big = float(mag.max())
    small = mag <= zero_tol * big if big > 0 else np.ones(d.size, bool)
    zero = int(np.count_nonzero(small))
    neg = int(np.count_nonzero((d < 0) & ~small))
    return Inertia(neg, zero, d.size - neg - zero, float(mag.min()) / big if big > 0 else 0.0, method)


#: LAPACK's Bunch-Kaufman LDLᵀ (scipy's f2py wrapper, float64) and its workspace query, looked up once
_dsytrf = lapack.dsytrf
_dsytrf_lwork = lapack.dsytrf_lwork
#: workspace of the blocked factorisation per matrix order (the query costs a microsecond a call)
_SYTRF_LWORK: dict[int, int] = {}
#: a tangent filled below this share of nonzeros (rod chains above 64 DoFs: 4-15 %) is factorised unblocked
#: (module docstring); denser ones blocked
UNBLOCKED_FILL = 0.25


def _sytrf_lwork(Ks: np.ndarray, n: int) -> int:
    """dsytrf's workspace for Ks (n, n): n, the least scipy accepts (nb = 1: the unblocked algorithm,
    dsytf2), at orders up to LAPACK's block size nb, where the blocked code runs that very algorithm on
    the whole matrix, and for sparsely filled matrices (fill estimated on about 16 rows); else the
    blocked size n·nb."""
    lw = _SYTRF_LWORK.get(n)
    if lw is None:
        lw = _SYTRF_LWORK[n] = max(int(_dsytrf_lwork(n, lower=1)[0]), 1)
    if lw >= n * n:   # nb = lw / n >= n: the blocked code has no block step
        return n
    rows = Ks[::max(n // 16, 1)]
    return n if np.count_nonzero(rows) <= UNBLOCKED_FILL * rows.size else lw


def _dense_inertia(Ks: np.ndarray, zero_tol: float, overwrite: bool = False, symmetric: bool = False) -> Inertia:
    """Bunch-Kaufman inertia of the lower triangle of Ks (n, n), f2py's dsytrf (the NumPy fallback of
    :func:`_compiled_inertia`). ``symmetric``: Ks is exactly symmetric (K + Kᵀ), so its transpose, a
    Fortran-ordered view of the same matrix, goes to LAPACK without the copy f2py makes of a C-ordered
    array (same numbers, same pivots)."""
    n = Ks.shape[0]
    if n == 0:
        return Inertia(0, 0, 0, 1.0, "ldlt")
    if symmetric and Ks.flags.c_contiguous:
        Ks = Ks.T
    ldu, ipiv, info = _dsytrf(Ks, lower=1, lwork=_sytrf_lwork(Ks, n), overwrite_a=int(overwrite))
    if info < 0:   # pragma: no cover - illegal argument: cannot happen with a square float array
        raise ValueError(f"dsytrf: illegal argument {-info}")
    return _pivot_inertia(ldu, ipiv, zero_tol)


def _compiled_inertia(kernel, K: np.ndarray, zero_tol: float, symmetrize: bool) -> Inertia:
    """:func:`_dense_inertia` of K + Kᵀ (``symmetrize``) or of K (n, n) in one compiled call (module
    ``_stability_kernel``: the symmetric part formed into LAPACK's layout, the same fill estimate and
    workspace, scipy's dsytrf, the stable-case test): the same pivots, so the same inertia."""
    n = K.shape[0]
    if n == 0:
        return Inertia(0, 0, 0, 1.0, "ldlt")
    lw = _SYTRF_LWORK.get(n)
    if lw is None:
        lw = _SYTRF_LWORK[n] = max(int(_dsytrf_lwork(n, lower=1)[0]), 1)
    a = np.empty((n, n))
    ipiv = np.empty(n, np.int32)
    info, one_by_one, finite, lo, hi, _ = kernel.ldlt(K, symmetrize, lw, UNBLOCKED_FILL, a, ipiv)
    if info < 0:   # pragma: no cover - illegal argument: cannot happen with a square float array
        raise ValueError(f"dsytrf: illegal argument {-info}")
    if one_by_one and finite and lo > zero_tol * hi:   # the stable case (below: the same test)
        return Inertia(0, 0, n, float(lo / hi), "ldlt")
    return _pivot_inertia(a.T, ipiv, zero_tol)   # (a.T: LAPACK's Fortran-ordered L D Lᵀ)


def _pivot_inertia(ldu: np.ndarray, ipiv: np.ndarray, zero_tol: float) -> Inertia:
    """Inertia of D of dsytrf's lower-storage factorisation: ``ldu`` (n, n) (D on the diagonal, the 2x2
    blocks' off-diagonal entries below it), ``ipiv`` (n,) LAPACK's pivot indices."""
    n = ldu.shape[0]
    # D: 1x1 pivots where ipiv > 0; 2x2 blocks at k, k+1 where ipiv[k] = ipiv[k+1] < 0 (lower storage);
    # each block contributes its two eigenvalues (closed form of a symmetric 2x2 matrix)
    diag = ldu.diagonal()
    one_by_one = ipiv.min() > 0   # 1x1 pivots only: D = diag
    if one_by_one:
        lo, hi = diag.min(), diag.max()
        if lo > zero_tol * hi:   # every pivot positive and none small (False on NaN / inf): the stable case
            return Inertia(0, 0, n, float(lo / hi), "ldlt")
    if not np.isfinite(np.abs(diag).max()):   # a non-finite tangent propagates into its pivots (NaN: max NaN)
        return Inertia(0, n, 0, 0.0, "ldlt")
    if one_by_one:
        return _pivot_signs(diag, "ldlt", zero_tol)
    eig = diag.copy()
    neg = ipiv < 0
    idx = np.arange(n)
    run_start = np.maximum.accumulate(np.where(neg, 0, idx + 1))
    k = np.flatnonzero(neg & ((idx - run_start) % 2 == 0) & (idx + 1 < n))   # first row of each block
    a, b, c = diag[k], ldu[k + 1, k], diag[k + 1]
    mean, rad = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    eig[k], eig[k + 1] = mean - rad, mean + rad
    return _pivot_signs(eig, "ldlt", zero_tol)


def tangent_inertia(K, *, zero_tol: float = ZERO_PIVOT, symmetrize: bool = True) -> Inertia:
    """Inertia of the (symmetric part of the) tangent K: dense (n, n) array or scipy sparse matrix.

    Pivots of a symmetric LDLᵀ (see the module docstring); |d| <= zero_tol max |d| count as zero.
    Cost: one factorisation (about that of the Newton solve on the same matrix)."""
    if not sp.issparse(K):
        K = np.asarray(K, float)
        kernel = _sk.kernels() if K.ndim == 2 else None
        if kernel is not None:
            return _compiled_inertia(kernel, K, zero_tol, symmetrize)
        # K + Kᵀ (not halved: the inertia is scale-free), a fresh array the factorisation may overwrite
        return _dense_inertia(K + K.T if symmetrize else K, zero_tol, overwrite=symmetrize, symmetric=symmetrize)
    Ks = _symmetric_part(K) if symmetrize else K
    n = Ks.shape[0]
    if n == 0:
        return Inertia(0, 0, 0, 1.0, "superlu")
    try:
        lu = spla.splu(Ks, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options=dict(SymmetricMode=True))
    except RuntimeError:   # exactly singular
        lu = None
    if lu is not None and np.array_equal(lu.perm_r, lu.perm_c):
        return _pivot_signs(lu.U.diagonal(), "superlu", zero_tol)
    if n <= DENSE_FALLBACK:
        return tangent_inertia(Ks.toarray(), zero_tol=zero_tol, symmetrize=False)
    return Inertia(0, n, 0, 0.0, "superlu")   # could not factor symmetrically: report as singular


#: relative skew part max |K - Kᵀ| / max |K| above which a tangent counts as materially non-symmetric
#: (:func:`critical_count`); the round-off of the central-difference tangents is ~1e-9
SKEW_TOL = 1e-6
#: non-symmetric tangents up to this size get all their eigenvalues (dense ``eigvals``); larger ones the
#: few nearest zero (shift-invert ``eigs``)
NONSYMMETRIC_DENSE = 1500


def skew_ratio(K) -> float:
    """max |K - Kᵀ| / max |K| of a tangent (dense or sparse): 0 for a symmetric matrix."""
    if sp.issparse(K):
        K = sp.csr_matrix(K)
        big = abs(K).max() if K.nnz else 0.0
        d = K - K.T
        skew = abs(d).max() if d.nnz else 0.0
    else:
        K = np.asarray(K, float)
        big = np.abs(K).max(initial=0.0)
        # K - Kᵀ is exactly antisymmetric (IEEE subtraction), so its largest entry is its largest modulus
        skew = (K - K.T).max(initial=0.0)
    return float(skew / big) if big > 0 else 0.0


def _eigenvalues_near_zero(K, k: int) -> np.ndarray:
    """All eigenvalues of a (non-symmetric) tangent up to ``NONSYMMETRIC_DENSE``, else the k nearest zero."""
    n = K.shape[0]
    if n <= NONSYMMETRIC_DENSE or k >= n - 1:
        A = K.toarray() if sp.issparse(K) else np.asarray(K, float)
        return np.linalg.eigvals(A)
    return spla.eigs(sp.csc_matrix(K), k=k, sigma=0.0, which="LM", return_eigenvectors=False)


def _eigenvalues_of_K(K, inertia=None, skew_tol: float = SKEW_TOL) -> bool:
    """The tangent is judged on its own eigenvalues (:func:`critical_count`): materially non-symmetric
    with an indefinite symmetric part."""
    inertia = tangent_inertia(K) if inertia is None else inertia
    return inertia.negative + inertia.zero > 0 and skew_ratio(K) > skew_tol


def _nonsymmetric_mode(K, s):
    """(λ, φ, ψ) of the scaled non-symmetric tangent Â = S K S (dense, n <= ``NONSYMMETRIC_DENSE``;
    else shift-invert for λ and φ, ψ from Âᵀ): λ the eigenvalue nearest zero (its real part), φ / ψ its
    right / left eigenvectors (real parts) in scaled DoFs."""
    n = K.shape[0]
    if sp.issparse(K) and n > NONSYMMETRIC_DENSE:
        A = (sp.diags(s) @ sp.csc_matrix(K) @ sp.diags(s)).tocsc()
        lam, phi = spla.eigs(A, k=1, sigma=0.0, which="LM")
        lt, psi = spla.eigs(A.T.tocsc(), k=1, sigma=0.0, which="LM")
        return float(lam[0].real), phi[:, 0].real, psi[:, 0].real
    A = K.toarray() if sp.issparse(K) else np.asarray(K, float)
    A = s[:, None] * A * s[None, :]
    w, vl, vr = sla.eig(A, left=True, right=True)
    i = int(np.argmin(np.abs(w)))
    return float(w[i].real), vr[:, i].real, vl[:, i].real


def critical_count(K, *, zero_tol: float = ZERO_PIVOT, skew_tol: float = SKEW_TOL) -> int:
    """The number the watch follows along a load path: eigenvalues of the tangent K on or left of zero.

    A critical point of a load-controlled path is where K itself turns singular (a real eigenvalue of K
    crosses zero; det K -> 0): a limit point or a bifurcation. The count is n₋ + n₀ of the symmetric
    part K_s (:func:`tangent_inertia`, exact and cheap) when that is 0 — K_s positive definite gives
    Re λ > 0 for every eigenvalue of K (Re v*Kv = v*K_s v > 0), no critical point — or when K is
    symmetric (skew ratio <= ``skew_tol``: an energy Hessian at equilibrium, round-off aside). A
    *materially* non-symmetric tangent whose symmetric part is indefinite is counted on its own
    eigenvalues: the number with Re λ <= 0 or |λ| <= zero_tol max |λ|. Why: the GEM rod element (one-point
    quadrature, midpoint frame) is not exactly variational (module docstring): its tangent keeps a skew
    part at equilibrium (2.5 % of max |K| for a 45° bend in 4 elements, stress-free) and its K_s is no
    Hessian, indefinite on stable paths while every eigenvalue of K stays well right of zero (the
    Bathe-Bolourchi bend in 4 elements: the lowest eigenvalue of K_s crosses zero at λ = 0.334, min Re
    λ(K) rises from 3.6 to 6.9 along the path, as the potential's Hessian does; in 2 and 3 elements K_s
    is indefinite already at rest). Complex pairs left of zero count twice (two real eigenvalues that
    met), so the count keeps its parity = sign det K. Cost: one LDLᵀ; the
    eigenvalues (n³ for n <= ``NONSYMMETRIC_DENSE``, else the n₋(K_s) + 6 nearest zero by
    shift-invert) only for such tangents."""
    inertia = tangent_inertia(K, zero_tol=zero_tol)
    c = inertia.negative + inertia.zero
    if c == 0 or skew_ratio(K) <= skew_tol:
        return c
    n = K.shape[0]
    try:
        ev = _eigenvalues_near_zero(K, min(n - 2, c + 6))
    except (RuntimeError, spla.ArpackError, np.linalg.LinAlgError):
        # shift-invert failed on a singular K, or K not finite (an infinite entry: skew ratio NaN): count it singular
        return c
    if not np.all(np.isfinite(ev)):
        return c
    big = float(np.max(np.abs(ev), initial=0.0))
    return int(np.sum((ev.real <= 0.0) | (np.abs(ev) <= zero_tol * big)))


def lowest_mode(K, dof_scale=None):
    """Eigenvalue nearest to zero and its mode of the symmetric tangent in scaled DoFs:
    K̂ = S K_s S with S = diag(dof_scale) (e.g. 1 for translations, 1/Lc for rotations, so that K̂
    is in N/m throughout; default 1). The scaling is fixed, not the state's diagonal, which would
    normalise away the very stiffness that vanishes. Returns (mu, phi (n,)) with phi in the original
    DoFs. Dense eigh for n <= 2000, else shift-invert eigsh around 0."""
    n = K.shape[0]
    s = np.ones(n) if dof_scale is None else np.asarray(dof_scale, float)
    if _eigenvalues_of_K(K):   # K_s is no energy Hessian here: the eigenvalue of K (critical_count)
        mu, phi, _ = _nonsymmetric_mode(K, s)
        return mu, s * phi
    Ks = _symmetric_part(K)
    if sp.issparse(Ks) and n > 2000:
        A = sp.diags(s) @ Ks @ sp.diags(s)
        mu, v = spla.eigsh(A.tocsc(), k=1, sigma=0.0, which="LM")
        return float(mu[0]), s * v[:, 0]
    A = Ks.toarray() if sp.issparse(Ks) else Ks
    A = s[:, None] * A * s[None, :]
    w, v = sla.eigh(A)
    i = int(np.argmin(np.abs(w)))
    return float(w[i]), s * v[:, i]


def classify_critical_point(K, load_increment, dof_scale=None, *, mu_floor: float = 0.0,
                            bifurcation_share: float = BIFURCATION_SHARE):
    """Kind of the critical point approached by a stable state of tangent K, load increment Δf (n,).

    The compliance to the load splits over the eigenpairs (μ_i, φ_i) of the scaled symmetric
    tangent K̂ (see :func:`lowest_mode`): ĉ = Δf̂·K̂⁻¹Δf̂ = Σ (φ_i·Δf̂)² / μ_i. Near a limit point the
    critical term (φ_c·Δf̂)²/μ_c dominates and grows without bound (φ_c·Δf ≠ 0); near a bifurcation
    it vanishes (φ_c·Δf → 0: the load does not excite the mode). The *share* of the critical term
    ∈ [0, 1] therefore tends to 1 or 0; the point is a limit point when it exceeds
    ``bifurcation_share`` (0.5). Very close to λ_c a bifurcation of a structure symmetric only to
    round-off (φ_c·Δf ~ 1e-8) behaves as the limit point of a slightly imperfect one (the critical
    term ε²/μ_c grows as μ_c -> 0), so μ_c is floored at ``mu_floor`` in the critical term (the
    engines: sqrt(rtol) x the lowest eigenvalue at the path start, the value a fold reaches at the
    bracket width rtol). (The bare alignment |φ̂·Δf̂| / |Δf̂| is not used: it tends to zero at a
    bifurcation only as fast as μ_c, and a pin-roller layout mixes symmetric and antisymmetric modes.)

    A materially non-symmetric tangent with an indefinite symmetric part (:func:`critical_count`) is
    classified on K itself: ĉ = Σ (Δf̂·φ_i)(ψ_i·Δf̂) / (λ_i ψ_i·φ_i) with right / left eigenvectors
    φ_i / ψ_i (a limit point: the load has a component along the left null vector, ψ_c·Δf ≠ 0).

    Returns (kind, share, mu) with kind "limit point" or "bifurcation" and mu the eigenvalue nearest
    zero of K̂."""
    n = K.shape[0]
    s = np.ones(n) if dof_scale is None else np.asarray(dof_scale, float)
    fh = s * np.asarray(load_increment, float)
    if _eigenvalues_of_K(K):
        mu, ph, ps = _nonsymmetric_mode(K, s)
        A = K.toarray() if sp.issparse(K) else np.asarray(K, float)
        comp = float(fh @ sla.solve(s[:, None] * A * s[None, :], fh)) if n <= NONSYMMETRIC_DENSE else \
            float(fh @ spla.spsolve((sp.diags(s) @ sp.csc_matrix(K) @ sp.diags(s)).tocsc(), fh))
        pp = float(ps @ ph)
        if mu == 0 or comp == 0 or pp == 0:
            return "limit point", 1.0, mu
        proj = float(ph @ fh) * float(ps @ fh) / pp
        critical = proj / mu
        floored = proj / np.copysign(max(abs(mu), mu_floor), mu)
        rest = max(comp - critical, 0.0)
        share = abs(floored) / (abs(floored) + rest) if abs(floored) + rest > 0 else 1.0
        return ("bifurcation" if share <= bifurcation_share else "limit point"), float(share), mu
    mu, phi = lowest_mode(K, dof_scale)
    ph = phi / s
    ph2 = float(ph @ ph)
    Ks = _symmetric_part(K)
    if sp.issparse(Ks):
        comp = float(fh @ spla.spsolve((sp.diags(s) @ Ks @ sp.diags(s)).tocsc(), fh))
    else:
        comp = float(fh @ sla.solve(s[:, None] * Ks * s[None, :], fh, assume_a="sym"))
    if mu == 0 or comp == 0:
        return "limit point", 1.0, mu
    proj = float(ph @ fh) ** 2 / ph2
    critical = proj / mu
    floored = proj / max(mu, mu_floor)
    rest = max(comp - critical, 0.0)
    share = floored / (floored + rest) if floored + rest > 0 else 1.0
    return ("bifurcation" if share <= bifurcation_share else "limit point"), float(share), mu


def jump_ratio(load_increment, displacement, linear_start, linear_end=None, linear_path_start=None) -> float:
    """Branch-jump indicator of a converged load step a -> b: Δf·Δu over its linear prediction.

    ``linear_start`` = K_a⁻¹Δf, ``linear_end`` = K_b⁻¹Δf, ``linear_path_start`` = K_0⁻¹Δf at the
    start of the path (n,) each. On a smooth branch Δf·Δu / Δλ² is the mean compliance along the
    step, between the end compliances c_a = Δf·K_a⁻¹Δf and c_b when it is monotone, so the
    prediction is max(c_a, c_b). From a *near-critical* base (c_a > ``NEAR_CRITICAL_COMPLIANCE``
    c_0: its lowest stiffness has mostly gone) c_a no longer bounds anything — a base sitting on a
    limit point predicts any displacement — so the prediction is min(c_a, c_b): towards the limit
    point the ratio stays <= 2 (quadratic fold), a stiffening step is halved until it passes.
    A step on a smooth stable branch has 0 < ratio <= ~2; a ratio above ``JUMP_RATIO`` or <= 0
    is a jump. Returns +inf when no prediction is positive."""
    df = np.asarray(load_increment, float)
    ca = float(df @ linear_start)
    cb = float(df @ linear_end) if linear_end is not None else ca
    c0 = float(df @ linear_path_start) if linear_path_start is not None else None
    near = c0 is not None and c0 > 0 and ca > NEAR_CRITICAL_COMPLIANCE * c0
    pos = [c for c in (ca, cb) if c > 0]
    if not pos:
        return np.inf
    p = min(pos) if near else max(pos)
    return float(df @ np.asarray(displacement, float)) / p


#: trust region of a watched load step, check (iv): its first Newton correction may turn a section
#: by at most LEAP_ROTATION [rad] and move a node by at most LEAP_TRANSLATION x the structure size
LEAP_ROTATION = 0.2
LEAP_TRANSLATION = 0.05


@dataclass
class CriticalPoint:
    """A critical point bracketed on a load path: the stable state at ``lower`` and a rejected step
    to ``upper`` (upper - lower <= rtol max(|lower|, |upper|)). ``load_factor`` = the midpoint.
    kind "limit point" | "bifurcation" (see the module docstring); ``negative`` the n₋ of the
    stable side; ``alignment`` the share of the critical mode in the load compliance (-> 1 at a
    limit point, -> 0 at a bifurcation); ``state`` the caller's stable state at
    ``lower``; ``evaluations`` the trial solves of the bisection."""

    lower: float
    upper: float
    kind: str = "limit point"
    negative: int = 0
    alignment: float = float("nan")
    state: Any = None
    evaluations: int = 0
    rtol: float = 1e-3
    stiffness_ratio: float = float("nan")   # mu at ``lower`` / mu at the start of the path (scaled)

    @property
    def load_factor(self) -> float:
        return 0.5 * (self.lower + self.upper)

    @property
    def tolerance(self) -> float:
        return 0.5 * (self.upper - self.lower)

    def describe(self, what: str = "load factor") -> str:
        """One line: 'limit point at load factor 6.301 (± 0.003; stable up to 6.298)'."""
        return (f"{self.kind} at {what} {self.load_factor:.5g} (± {self.tolerance:.2g}; "
                f"stable path kept up to {self.lower:.5g})")


def locate_critical_point(advance: Callable, lam_lo: float, state_lo, lam_hi: float, *,
                          rtol: float = 1e-3, max_evaluations: int = 60):
    """Bracket and bisect the load factor of a critical point.

    ``advance(lam_from, state_from, lam_to) -> (ok, state_to)`` is one certified load step of the
    caller (ok: converged, every iterate kept the inertia of ``state_from``, no branch jump);
    ``lam_lo`` / ``state_lo`` a stable converged state, ``lam_hi`` > ``lam_lo`` a load factor whose
    step was rejected. Bisects until ``hi - lo <= rtol max(|lo|, |hi|)`` (every trial from the
    current stable state), then re-tries ``hi`` from the final ``lo``: if that step is accepted the
    first rejection was a false alarm (a step too large for Newton's basin) and the function
    returns ``(None, lam, state)`` to let the caller go on stepping from there; otherwise
    ``(CriticalPoint, lo, state_lo)`` (kind still to be classified by the caller, who has the
    tangent: :func:`classify_critical_point`)."""
    lo, hi, st = float(lam_lo), float(lam_hi), state_lo
    n = 0
    while hi - lo > rtol * max(abs(lo), abs(hi), np.finfo(float).tiny) and n < max_evaluations:
        mid = 0.5 * (lo + hi)
        ok, st_mid = advance(lo, st, mid)
        n += 1
        if ok:
            lo, st = mid, st_mid
        else:
            hi = mid
    ok, st_hi = advance(lo, st, hi)
    n += 1
    if ok:
        return None, hi, st_hi
    return CriticalPoint(lower=lo, upper=hi, state=st, evaluations=n, rtol=rtol), lo, st


# ---------------------------------------------------------------- shared by the load-stepping engines
#: a watched load path whose Newton fails with the lowest (scaled) tangent eigenvalue below this
#: fraction of its value at the start is stopped at a critical point, not at a plain step-cut failure
NEAR_CRITICAL = 0.2


def leaps(D, extent: float) -> bool:
    """An increment D (6, n) (translations [m], spins [rad]) beyond the trust region of a watched step:
    a spin above ``LEAP_ROTATION`` or a translation above ``LEAP_TRANSLATION`` x ``extent`` [m]."""
    # (compiled: the same sums in one pass; one node: einsum sums its single column in another order)
    k = _sk.kernels() if type(D) is np.ndarray and D.ndim == 2 and D.shape[0] == 6 and D.shape[1] > 1 else None
    if k is not None and D.dtype == np.float64:
        return bool(k.leaps(D, LEAP_ROTATION, LEAP_TRANSLATION * extent)[2])
    umax = np.sqrt(np.einsum("in,in->n", D[:3], D[:3])).max(initial=0.0)
    wmax = np.sqrt(np.einsum("in,in->n", D[3:], D[3:])).max(initial=0.0)
    return bool(wmax > LEAP_ROTATION or umax > LEAP_TRANSLATION * extent)


def prescribed_motion(x_start, x_target, held6, frame_motion, Lc: float) -> bool:
    """A path drives held DoFs: positions x_start -> x_target (3, n) at the held translations
    ``held6[:3]`` differ by more than 1e-12 Lc, or a held frame turns (``frame_motion`` (3, 3, k), the
    log of the relative rotations). Such paths may cross bifurcations on purpose (displacement
    control keeps them unique): the engines only report their inertia."""
    return bool(np.any(np.abs(np.asarray(x_target) - np.asarray(x_start))[held6[:3]] > 1e-12 * max(Lc, 1e-300))
                or np.any(np.abs(frame_motion) > 1e-12))


def conservative_moments(loads, free6) -> bool:
    """Nodal moments (loads[3:] (3, n)) are dead loads with spatially fixed axes: conservative only where
    their node can turn about a single axis (free6 (6, n) bool); elsewhere their work depends on the
    rotation path, the symmetric tangent is no energy Hessian and its inertia no stability criterion."""
    loads = np.asarray(loads, float)
    moment_nodes = np.any(loads[3:] != 0.0, axis=0) & np.any(free6[3:], axis=0)
    return not np.any(free6[3:, moment_nodes].sum(axis=0) > 1)


def dof_scale(n_nodes: int, Lc: float) -> np.ndarray:
    """(6, n) DoF scale of :func:`lowest_mode`: 1 for translations, 1/Lc for spins (reduce it to the
    free DoFs with the engine's numbering)."""
    return np.vstack([np.ones((3, n_nodes)), np.full((3, n_nodes), 1.0 / Lc)])


def classify_bracket(cp: CriticalPoint, K_start, K_lower, load_increment, scale, *, rtol: float,
                     negative: int = 0) -> CriticalPoint:
    """Fill in a located point's ``kind``, ``alignment``, ``stiffness_ratio`` and ``negative``:
    :func:`classify_critical_point` of the tangent ``K_lower`` at its stable end with the floor
    sqrt(rtol) x |lowest eigenvalue of ``K_start``| (tangent at the path start); ``scale`` (nf,) the
    free DoFs' scale (:func:`dof_scale`), ``load_increment`` (nf,) the load per unit load factor."""
    mu0, _ = lowest_mode(K_start, scale)
    cp.kind, cp.alignment, mu = classify_critical_point(K_lower, load_increment, scale,
                                                        mu_floor=np.sqrt(rtol) * abs(mu0))
    cp.stiffness_ratio = mu / mu0 if mu0 else np.nan
    cp.negative = int(negative or 0)
    return cp


def critical_message(cp: CriticalPoint, reason: str = "") -> str:
    """The engines' stop message of a confirmed critical point (``reason``: why the step beyond it was
    refused; empty = Newton failed beyond it)."""
    return (f"{cp.describe()}: the tangent stiffness stops being positive definite and load control "
            f"cannot pass it ({reason or 'Newton fails beyond it'} at load factor {cp.upper:.5g}; "
            f"lowest stiffness {cp.stiffness_ratio:.2g} of the initial)")
