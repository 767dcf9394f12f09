"""The iterations of a plain Newton step in one compiled (numba) call (``bordered.solve_path``'s
``plain_newton``).

``plain_newton`` already runs each iteration on compiled passes (the groups' forces and tangents,
dgetrf, the increment, the frame update, the residual), but pays ~40 µs of Python per iteration
around ~30 µs of compiled work; here the whole loop is one call per Newton step. :func:`loop` runs
the iterations from ``it0`` — at each: the history row, the tests of the general loop (non-finite
residual, the divergence bound, convergence, the iteration limit), the tangent of every group into
the dense (nf, nf) matrix, its LU (dense dgetrf / dgetrs, or the band dgbtrf / dgbtrs of the
pattern's band plan: the same gather, the same tests), the increment with the caps, the frame
rotation, the forces of every group and the residual measure — and returns what the Python loop
would leave: the state, the residual, the last tangent, the second right-hand side's solution of a
watched step (K⁻¹Δp), the increments' move and path, the history rows (residual, α) and how it
ended (:data:`CONVERGED` ... :data:`HANDOFF`).

The same numbers: it calls the same compiled loops as the Python iteration does (the rod and axial
assembly passes, ``_newton_kernel``'s residual / increment / LU loops, the kinematics kernel's
rotation) on the same arrays, the same LAPACK routines (scipy's own, through
``scipy.linalg.cython_lapack``, as ``_newton_kernel`` does for dgetrf) on the same inputs, and repeats
the Python lines' scalar arithmetic in their order (Python's ``max`` keeps its first argument on ties
and NaN, as written below). Where the general loop would need a number this loop does not compute
(the 2-norm merit of the divergence test, taken only when the max-norm bound cannot settle it), it
stops at the top of that iteration (:data:`HANDOFF`) and the Python loop goes on from there.

numba's disk cache keys a function by its own file only: a change to a callee in another file
(the rod kernel, say) would leave the cached machine code stale. The loop is therefore made in a
closure over a stamp of the files it calls into (a digest of their contents): the closure's
value is part of numba's cache key, so any change to those files compiles it afresh, and an unchanged
checkout loads it from ``__pycache__``. The groups' data are flat arrays with an offset table
(:func:`group_data`), one argument type for every structure: one compilation, ~20 s CPU the first time
on this machine (LLVM re-optimises the linked rod pass), then loaded from the cache in ~0.2 s.
"""

from __future__ import annotations

import hashlib
import math
import os
from operator import is_ as _is
from types import SimpleNamespace

import numpy as np

from bendact_cli.mechanics._compiled import LazyKernel

# how a call of the loop ended
CONVERGED, NONFINITE_RESIDUAL, SINGULAR, NONFINITE_INCREMENT, NO_CONVERGENCE, HANDOFF, SOLVE_ERROR = range(7)

#: the files whose compiled functions the loop calls (the stamp of the cache key)
_DEPENDENCIES = ("elements/_rod_kernel.py", "elements/_axial_kernel.py", "_kinematics_kernel.py",
                 "solvers/_newton_kernel.py", "solvers/_plain_kernel.py", "_compiled.py")


def dependency_stamp(root=None) -> int:
    """An integer digest of the contents of :data:`_DEPENDENCIES` (paths relative to
    ``root``, default the ``mechanics`` package: the closure value that keys numba's cache of the loop)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) if root is None else os.fspath(root)
    h = hashlib.sha256()
    for rel in _DEPENDENCIES:
        with open(os.path.join(root, rel), "rb") as fh:
            h.update(rel.encode() + b"\0" + fh.read() + b"\0")
    return int(h.hexdigest()[:15], 16)


#: the loop's arguments after ``ns`` (:func:`loop`), in order: the arrays, then the scalars packed in two
#: arrays (``fa`` float64 :data:`LOOP_FLOATS`, ``ia`` int64 :data:`LOOP_INTS`: numba's dispatch costs
#: ~0.5 µs per argument, more than the pack), the band plan's gather / permutation arrays and the outputs
LOOP_ARGS = ("ns", "gd", "x", "F", "p", "held", "idx6", "rf", "dp", "fa", "ia", "src", "dst", "perm", "rows",
             "xs", "Fs")
#: the scalars of ``fa``, in order
LOOP_FLOATS = ("Lc", "floor", "pf", "pm", "tol", "lb0", "bound6n", "res", "alpha", "num", "cap", "tcap", "path")
#: the flags / sizes of ``ia``, in order (flags 0 / 1)
LOOP_INTS = ("converged_c", "has_lb0", "max_it", "it0", "conv", "size", "two", "band", "kl", "ku", "ldab",
             "identity", "diag_row", "keep")
#: the loop's returns: (ints int64 :data:`OUT_INTS`, floats :data:`OUT_FLOATS`, x, F, total, r, rf,
#: K_last, comp)
OUT_INTS = ("kind", "it", "n_incr", "solved", "finite", "info")
OUT_FLOATS = ("sf", "sm", "num", "res", "alpha", "move", "path", "lo", "hi")


def _make_loop(stamp):
    """The loop (the Python function to compile), closed over the stamp (its only free variable: the
    compiled callees are this module's globals, set by :func:`_build`)."""

    def plain_loop(gd, x, F, p, held, idx6, rf, dp, fa, ia, src, dst, perm, rows, xs, Fs):  # pragma: no cover - compiled
        # (the packed scalars: LOOP_FLOATS, LOOP_INTS)
        Lc, floor, pf, pm, tol, lb0, bound6n = fa[0], fa[1], fa[2], fa[3], fa[4], fa[5], fa[6]
        res, alpha, num, cap, tcap, path = fa[7], fa[8], fa[9], fa[10], fa[11], fa[12]
        converged_c, has_lb0, max_it, it0, conv = ia[0] != 0, ia[1] != 0, ia[2], ia[3], ia[4] != 0
        size, two, band, kl, ku, ldab = ia[5], ia[6] != 0, ia[7] != 0, ia[8], ia[9], ia[10]
        identity, diag_row, keep = ia[11] != 0, ia[12], ia[13] != 0
        res_rows = rows[0]
        alpha_rows = rows[1]
        keep_frames = keep and Fs.shape[0] > 0
        key = stamp   # noqa: F841 - (the cache key)
        # the passes' flag as a run-time boolean, not a literal: one compilation of the group passes
        # for both requests, the signature their Python callers compile (and cache) too
        want_k = max_it >= 0
        want_f = not want_k

        def groups(data, xg, Fg, want_tangent, tot, pk, out):  # pragma: no cover - compiled
            """Every group's assembly pass in the plan's order (the scatter sums follow it), on the flat
            group data ``data`` of :func:`group_data`: each group's arrays are contiguous slices of them."""
            order, rod_tab, rod_i, rod_f, memo, ax_tab, ax_i, ax_f, ax_slack = data
            ri = 0
            ai = 0
            for k in range(order.shape[0]):
                if order[k] == 1:
                    m = rod_tab[ri, 0]
                    P = rod_tab[ri, 1]
                    o = rod_tab[ri, 2]
                    q = rod_tab[ri, 3]
                    w = rod_tab[ri, 4]
                    ri += 1
                    _ROD_PASS(xg, Fg, rod_i[o:o + m], rod_i[o + m:o + 2 * m], rod_f[q:q + m],
                              rod_f[q + m:q + 4 * m].reshape(3, m), rod_f[q + 4 * m:q + 7 * m].reshape(3, m),
                              rod_f[q + 7 * m:q + 10 * m].reshape(3, m), rod_f[q + 10 * m:q + 13 * m].reshape(3, m),
                              want_tangent, rod_i[o + 2 * m:o + 14 * m].reshape(12, m), tot, pk,
                              rod_i[o + 14 * m:o + 14 * m + P], rod_i[o + 14 * m + P:o + 14 * m + P + P * m].reshape(P, m),
                              out, memo[w:w + 42 * m + 1])
                else:
                    m = ax_tab[ai, 0]
                    P = ax_tab[ai, 1]
                    o = ax_tab[ai, 2]
                    q = ax_tab[ai, 3]
                    slack = ax_slack[ai]
                    ai += 1
                    _AXIAL_PASS(xg, ax_i[o:o + m], ax_i[o + m:o + 2 * m], ax_i[o + 2 * m:o + 3 * m], ax_f[q:q + m],
                                ax_f[q + m:q + 2 * m], ax_f[q + 2 * m:q + 3 * m], slack, want_tangent,
                                ax_i[o + 3 * m:o + 15 * m].reshape(12, m), tot, pk, ax_i[o + 15 * m:o + 15 * m + P],
                                ax_i[o + 15 * m + P:o + 15 * m + P + P * m].reshape(P, m), out)

        n = x.shape[1]
        nf = idx6.shape[0]
        nrhs = 2 if two else 1
        K_last = np.empty(0)
        comp = np.empty(0)
        total = np.empty(0)
        r = np.empty((6, n))
        sf = 0.0
        sm = 0.0
        move = 0.0
        n_incr = 0
        solved = False
        lo = 0.0
        hi = 0.0
        finite = True
        info = 0
        kind = NO_CONVERGENCE
        trans = np.empty(1, np.uint8)
        trans[0] = 78   # "N"
        dims = np.empty(6, np.int32)   # n, nrhs, lda / ldab, ldb, kl, ku ... and info
        info_a = np.zeros(1, np.int32)
        it = it0
        while True:
            if it > 0 and not (has_lb0 and num < 1e60 and bound6n * num <= 1e12 * lb0):
                kind = HANDOFF   # (the merit test: the Python loop takes over)
                break
            res_rows[it - it0] = res
            alpha_rows[it - it0] = alpha
            if keep:   # (the iterates for the caller's ``record``, the first one's copy too; frames if asked)
                j = it - it0
                for i in range(3):
                    for c in range(n):
                        xs[j, i, c] = x[i, c]
                if keep_frames and j > 0:
                    for i in range(3):
                        for c in range(n):
                            for d in range(3):
                                Fs[j, i, d, c] = F[i, d, c]
            if not math.isfinite(res):
                kind = NONFINITE_RESIDUAL
                break
            if conv and converged_c:
                kind = CONVERGED
                break
            if it == max_it:
                kind = NO_CONVERGENCE
                break
            Kf = np.zeros(size)
            groups(gd, x, F, want_k, total, total, Kf)
            b = np.empty(nf * nrhs)
            if not band:
                finite, lu, piv, info, singular, lo, hi = _LU_FACTOR(Kf.reshape(nf, nf))
                if not finite or singular:
                    kind = SINGULAR
                    break
                for k in range(nf):
                    b[k] = rf[k]
                if two:
                    for k in range(nf):
                        b[nf + k] = dp[k]
                piv1 = np.empty(nf, np.int32)
                for k in range(nf):
                    piv1[k] = piv[k] + 1
                dims[0] = nf
                dims[1] = nrhs
                info_a[0] = 0
                _GETRS(trans.ctypes, dims[0:].ctypes, dims[1:].ctypes, lu.ctypes, dims[0:].ctypes, piv1.ctypes,
                      b.ctypes, dims[0:].ctypes, info_a.ctypes)
                info = int(info_a[0])
                if info != 0:
                    kind = SOLVE_ERROR
                    break
            else:
                ab = np.zeros(ldab * nf)
                for k in range(src.shape[0]):
                    ab[dst[k]] = Kf[src[k]]
                for k in range(ab.shape[0]):
                    if not math.isfinite(ab[k]):
                        finite = False
                        break
                if not finite:
                    kind = SINGULAR
                    break
                pivb = np.zeros(nf, np.int32)
                dims[0] = nf
                dims[1] = nrhs
                dims[2] = ldab
                dims[3] = nf
                dims[4] = kl
                dims[5] = ku
                info_a[0] = 0
                _GBTRF(dims[0:].ctypes, dims[0:].ctypes, dims[4:].ctypes, dims[5:].ctypes, ab.ctypes,
                      dims[2:].ctypes, pivb.ctypes, info_a.ctypes)
                if info_a[0] < 0:
                    info = int(info_a[0])
                    kind = SOLVE_ERROR
                    break
                # the pivot test of band_factor: np.min / np.max of |U_ii| (NaN propagates: no test)
                lo = abs(ab[diag_row])
                hi = lo
                nan = lo != lo
                for j in range(1, nf):
                    a = abs(ab[diag_row + j * ldab])
                    if a != a:
                        nan = True
                    elif a < lo:
                        lo = a
                    elif a > hi:
                        hi = a
                if nan:
                    lo = math.nan
                    hi = math.nan
                elif nf and lo <= 1e-13 * hi:
                    kind = SINGULAR
                    break
                if identity:
                    for k in range(nf):
                        b[k] = rf[k]
                    if two:
                        for k in range(nf):
                            b[nf + k] = dp[k]
                else:
                    for k in range(nf):
                        b[k] = rf[perm[k]]
                    if two:
                        for k in range(nf):
                            b[nf + k] = dp[perm[k]]
                info_a[0] = 0
                _GBTRS(trans.ctypes, dims[0:].ctypes, dims[4:].ctypes, dims[5:].ctypes, dims[1:].ctypes, ab.ctypes,
                      dims[2:].ctypes, pivb.ctypes, b.ctypes, dims[3:].ctypes, info_a.ctypes)
                info = int(info_a[0])
                if info != 0:
                    kind = SOLVE_ERROR
                    break
                if not identity:
                    bp = np.empty(nf * nrhs)
                    for c in range(nrhs):
                        for k in range(nf):
                            bp[c * nf + perm[k]] = b[c * nf + k]
                    b = bp
            solved = True
            if two:
                comp = b[nf:2 * nf].copy()
            D = np.empty((6, n))
            xn = np.empty((3, n))
            ok, alpha_n, dqmax = _INCREMENT(b[0:nf], idx6, x, cap, tcap, D, xn)
            if not ok:
                kind = NONFINITE_INCREMENT
                break
            alpha = alpha_n
            n_incr += 1
            K_last = Kf
            v = np.empty((3, n))
            for i in range(3):
                for j in range(n):
                    v[i, j] = D[3 + i, j] if alpha == 1.0 else alpha * D[3 + i, j]
            Fn = np.empty((3, 3, n))
            _ROTATE(v, F, Fn)
            total = np.zeros(6 * n)
            peak = np.zeros(4)
            groups(gd, xn, Fn, want_f, total, peak, total)
            # scale = (max(p0, p2), max(p1, p3)) as Python's max
            sf = peak[0]
            if peak[2] > sf:
                sf = peak[2]
            sm = peak[1]
            if peak[3] > sm:
                sm = peak[3]
            r = np.empty((6, n))
            rf = np.empty(nf)
            num = _RESIDUAL(p, 1.0, total.reshape(6, n), held, idx6, Lc, r, rf)
            # newton._relative(num, 1.0, (pf, pm), (sf, sm), Lc, floor)
            s = pf
            if sf > s:
                s = sf
            q = pm / Lc
            if q > s:
                s = q
            q = sm / Lc
            if q > s:
                s = q
            if s == 0.0:
                res = 0.0 if num <= floor else math.inf
                conv = res <= tol
            else:
                res = num / s
                conv = num <= floor or res <= tol
            x = xn
            F = Fn
            move = alpha * dqmax
            path = path + move
            it += 1
        oi = np.empty(6, np.int64)
        oi[0] = kind
        oi[1] = it
        oi[2] = n_incr
        oi[3] = 1 if solved else 0
        oi[4] = 1 if finite else 0
        oi[5] = info
        of = np.empty(9)
        of[0] = sf
        of[1] = sm
        of[2] = num
        of[3] = res
        of[4] = alpha
        of[5] = move
        of[6] = path
        of[7] = lo
        of[8] = hi
        return oi, of, x, F, total, r, rf, K_last, comp

    return plain_loop


def _build():
    import llvmlite.binding as llvm
    import numba
    from numba import types
    from numba.extending import get_cython_function_address

    from bendact_cli.mechanics import _kinematics_kernel as _kk
    from bendact_cli.mechanics.elements import _axial_kernel as _ak
    from bendact_cli.mechanics.elements import _rod_kernel as _rk
    from bendact_cli.mechanics.solvers import _newton_kernel as _nk

    rod, axial, kk, nk = _rk.assembly(), _ak.assembly(), _kk.kernels(), _nk.kernels()
    if rod is None or axial is None or kk is None or nk is None:
        raise RuntimeError("a compiled kernel did not build")
    ip = types.CPointer(types.intc)
    dp = types.CPointer(types.float64)
    cp = types.CPointer(types.uint8)
    for name in ("dgetrs", "dgbtrf", "dgbtrs"):
        llvm.add_symbol("bendact_" + name, get_cython_function_address("scipy.linalg.cython_lapack", name))
    g = globals()
    g.update(_ROD_PASS=rod.assemble, _AXIAL_PASS=axial.assemble, _ROTATE=kk.rotate, _RESIDUAL=nk.residual,
             _INCREMENT=nk.increment, _LU_FACTOR=nk.lu_factor,
             _GETRS=types.ExternalFunction("bendact_dgetrs", types.void(cp, ip, ip, dp, ip, ip, dp, ip, ip)),
             _GBTRF=types.ExternalFunction("bendact_dgbtrf", types.void(ip, ip, ip, ip, dp, ip, ip, ip)),
             _GBTRS=types.ExternalFunction("bendact_dgbtrs", types.void(cp, ip, ip, ip, ip, dp, ip, ip, dp, ip, ip)))
    jit = numba.njit(cache=True, fastmath=False, nogil=True)
    return SimpleNamespace(loop=jit(_make_loop(dependency_stamp())))


# the compiled callees of the loop (set by :func:`_build`; globals, so that only the stamp is a closure
# value: numba's cache key pickles the closure)
_ROD_PASS = _AXIAL_PASS = _ROTATE = _RESIDUAL = _INCREMENT = _LU_FACTOR = None
_GETRS = _GBTRF = _GBTRS = None


#: the compiled loop, or None (numba missing, ``BENDACT_NO_NUMBA=1``, or the build failed)
kernels = LazyKernel(_build)


def loop(ns, *args):
    """Run the compiled loop of ``ns`` (:data:`kernels`): see :func:`_make_loop` for the arguments."""
    return ns.loop(*args)


# ----------------------------------------------------------------------------- the groups' data
#: placeholders of the loop's unused array arguments (no band plan, no second right-hand side)
NO_I64 = np.zeros(0, np.int64)
NO_F64 = np.zeros(0)
_ROD_SHAPES = ("m", "3m", "3m", "3m", "3m")


def _flat(v, dtype, shape):
    """v ravelled as ``dtype`` when it has the shape ``shape``, else None."""
    a = np.asarray(v)
    if a.shape != shape or not (np.issubdtype(a.dtype, np.integer) if dtype is np.int64 else a.dtype.kind in "fiu"):
        return None
    return np.ascontiguousarray(a, dtype=dtype).ravel()


def _build_data(plan, maps, kinds, rod_kind, items):
    order, rod_tab, rod_i, rod_f, ax_tab, ax_i, ax_f, ax_slack = [], [], [], [], [], [], [], []
    oi = of = ai_ = af = 0
    for (g, _, a, b, idx, _, _), (pairs, kpos), (kind, args), w in zip(plan.items, maps, items, plan.memo_offsets):
        m, P = a.size, pairs.size
        ints = [np.asarray(a, np.int64), np.asarray(b, np.int64), np.asarray(idx, np.int64).ravel(),
                np.asarray(pairs, np.int64), np.asarray(kpos, np.int64).ravel()]
        if kind == rod_kind:
            fl = [_flat(v, np.float64, (m,) if sh == "m" else (3, m)) for v, sh in zip(args, _ROD_SHAPES)]
            if len(args) != 5 or any(v is None for v in fl):
                return None
            rod_tab.append((m, P, oi, of, int(w)))
            rod_i += ints
            rod_f += fl
            oi += 14 * m + P + P * m
            of += 13 * m
            order.append(1)
        else:
            mode, EA, L0, T, slack = args
            fl = [_flat(v, np.float64, (m,)) for v in (EA, L0, T)]
            md = _flat(mode, np.int64, (m,))
            if md is None or any(v is None for v in fl):
                return None
            ax_tab.append((m, P, ai_, af, 0))
            ax_i += ints[:2] + [md] + ints[2:]
            ax_f += fl
            ax_slack.append(float(slack))
            ai_ += 15 * m + P + P * m
            af += 3 * m
            order.append(2)

    def cat(parts, dtype):
        return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)

    def tab(rows):
        return np.array(rows, np.int64).reshape(-1, 5)

    return (np.array(order, np.int64), tab(rod_tab), cat(rod_i, np.int64), cat(rod_f, np.float64), plan.memo,
            tab(ax_tab), cat(ax_i, np.int64), cat(ax_f, np.float64), np.array(ax_slack, np.float64))


def group_data(plan, maps, kinds, rod_kind):
    """(gd, [(ref, args, memo view)] of the rods): the loop's group data for an assembly plan
    (``_assembly_kernel.Plan``) with the tangent positions ``maps`` [(pairs, kpos)] (``kinds``:
    ``_assembly_kernel._KINDS``) — gd = (order (groups,) int64 1 rod / 2 axial, rod table (rods, 5)
    int64 (m, P, offset into the ints, into the floats, into the plan's memo), rod ints (a, b, idx,
    pairs, kpos per rod), rod floats (L0, K0, Γ0, C_Γ, C_K), the plan's memo buffer, axial table,
    axial ints (a, b, mode, idx, pairs, kpos), axial floats (EA, L0, T), slack fractions) — one
    argument type for every structure, so one compilation. None when a group has no compiled pass
    (a ParametricGroup, another class) or arguments of other shapes. Kept on the plan while the
    groups' reference arrays and the maps are the same objects (rod groups that are all frozen dataclasses:
    their arrays, the groups' own attributes, are those of the build, not compared again)."""
    hit = plan.__dict__.get("_plain_data")
    if hit is not None and hit[3] and hit[0] is maps and hit[4] is kinds:
        # groups that are frozen dataclasses of the classes of the build: their reference arrays are the
        # same objects as at the build (nothing to compare)
        return hit[2]
    items = []
    for g, wrapped, *_ in plan.items:
        kind = None if wrapped else kinds.get(type(g))
        if kind is None:
            return None
        items.append((kind[0], kind[1](g)))
    if hit is not None and hit[0] is maps and len(hit[1]) == len(items) and all(
            k == k0 and all(map(_is, a, a0)) for (k, a), (k0, a0) in zip(items, hit[1])):
        return hit[2]
    gd = _build_data(plan, maps, kinds, rod_kind, items)
    out = None if gd is None else (gd, [(it[6], args, it[5]) for it, (k, args) in zip(plan.items, items)
                                       if k == rod_kind])
    # (rods only: their pass's arrays are the group's own attributes; an axial group's are derived per call)
    frozen = all(k == rod_kind and getattr(getattr(type(it[0]), "__dataclass_params__", None), "frozen", False)
                 for it, (k, _) in zip(plan.items, items))
    plan._plain_data = (maps, items, out, frozen and kinds is not None, kinds)
    return out


# ----------------------------------------------------------------------------- curve lengths
def _chord_sums(X, firsts, counts, out):  # pragma: no cover - compiled
    """out (k,) = Σ over the chains (node ``firsts[g]`` .. ``firsts[g] + counts[g]``) of Σ_e |x_{e+1} - x_e|
    for each of the k states X (k, 3, n): ``newton._curve_lengths``' numbers — the squares summed as
    einsum sums them on the chain's (m, k, 3) layout, (x² + z²) + y²; the chords summed in element order
    (np.add.reduce over the elements, the outer axis of einsum's (m, k) result: sequential, no pairwise
    blocks); the chains added in order."""
    k = X.shape[0]
    for j in range(k):
        for g in range(counts.shape[0]):
            f = firsts[g]
            s = 0.0
            for e in range(counts[g]):
                d0 = X[j, 0, f + e + 1] - X[j, 0, f + e]
                d1 = X[j, 1, f + e + 1] - X[j, 1, f + e]
                d2 = X[j, 2, f + e + 1] - X[j, 2, f + e]
                s += math.sqrt((d0 * d0 + d2 * d2) + d1 * d1)
            out[j] = s if g == 0 else out[j] + s


def _build_chords():
    import numba

    return SimpleNamespace(chord_sums=numba.njit(cache=True, fastmath=False, nogil=True)(_chord_sums))


#: the compiled curve lengths of chains of rod elements, or None (numba missing or off)
chord_kernels = LazyKernel(_build_chords)
