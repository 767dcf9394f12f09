"""The dense / band LU inside the compiled plain Newton loop (``_plain_kernel``): CPU time of one
factorisation and one solve as the loop does them (dense: ``_newton_kernel.lu_factor`` = the finiteness
test, the Fortran copy, dgetrf and the pivot test, then dgetrs; band: the zeroed band buffer, the gather,
the finiteness test, dgbtrf, the pivot scan, dgbtrs), over sizes nf and half-bandwidths b, best of many.
The figures behind ``banded.LOOP_*`` (the choice of the compiled loop, ``banded.choose_compiled``).

    python benchmarks/bench_plain_lu.py [--repeat N] [--no-record]

Prints the table and replaces the "## LU inside the compiled Newton loop" section of benchmarks/RESULTS.md
(unless ``--no-record``).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

from bendact_cli.mechanics.solvers import _plain_kernel as _pk  # noqa: E402
from bendact_cli.mechanics.solvers import banded  # noqa: E402


def _make(reps):
    import numba

    ns = _pk.kernels()
    if ns is None:
        raise SystemExit("numba is off or missing")
    LU, GETRS, GBTRF, GBTRS = _pk._LU_FACTOR, _pk._GETRS, _pk._GBTRF, _pk._GBTRS

    @numba.njit(cache=False)
    def dense(K, rf, reps):
        nf = K.shape[0]
        trans = np.empty(1, np.uint8)
        trans[0] = 78
        dims = np.empty(6, np.int32)
        info_a = np.zeros(1, np.int32)
        s = 0.0
        for _ in range(reps):
            finite, lu, piv, info, singular, lo, hi = LU(K)
            b = np.empty(nf)
            for k in range(nf):
                b[k] = rf[k]
            piv1 = np.empty(nf, np.int32)
            for k in range(nf):
                piv1[k] = piv[k] + 1
            dims[0] = nf
            dims[1] = 1
            GETRS(trans.ctypes, dims[0:].ctypes, dims[1:].ctypes, lu.ctypes, dims[0:].ctypes, piv1.ctypes,
                  b.ctypes, dims[0:].ctypes, info_a.ctypes)
            s += b[0]
        return s

    @numba.njit(cache=False)
    def band(Kflat, rf, src, dst, kl, ku, ldab, diag_row, reps):
        nf = rf.shape[0]
        trans = np.empty(1, np.uint8)
        trans[0] = 78
        dims = np.empty(6, np.int32)
        info_a = np.zeros(1, np.int32)
        s = 0.0
        for _ in range(reps):
            ab = np.zeros(ldab * nf)
            for k in range(src.shape[0]):
                ab[dst[k]] = Kflat[src[k]]
            finite = True
            for k in range(ab.shape[0]):
                if not math.isfinite(ab[k]):
                    finite = False
                    break
            pivb = np.zeros(nf, np.int32)
            dims[0] = nf
            dims[1] = 1
            dims[2] = ldab
            dims[3] = nf
            dims[4] = kl
            dims[5] = ku
            GBTRF(dims[0:].ctypes, dims[0:].ctypes, dims[4:].ctypes, dims[5:].ctypes, ab.ctypes,
                  dims[2:].ctypes, pivb.ctypes, info_a.ctypes)
            lo = abs(ab[diag_row])
            hi = lo
            for j in range(1, nf):
                a = abs(ab[diag_row + j * ldab])
                if a < lo:
                    lo = a
                elif a > hi:
                    hi = a
            b = np.empty(nf)
            for k in range(nf):
                b[k] = rf[k]
            GBTRS(trans.ctypes, dims[0:].ctypes, dims[4:].ctypes, dims[5:].ctypes, dims[1:].ctypes, ab.ctypes,
                  dims[2:].ctypes, pivb.ctypes, b.ctypes, dims[3:].ctypes, info_a.ctypes)
            s += b[0] + lo + hi + finite
        return s

    return dense, band


def measure(nf, b, repeat, reps=200):
    dense, band = _make(reps)
    rng = np.random.default_rng(nf * 100 + b)
    i, j = np.indices((nf, nf))
    mask = np.abs(i - j) <= b
    K = np.where(mask, rng.standard_normal((nf, nf)), 0.0)
    K = K + K.T + 4.0 * b * np.eye(nf)
    rows, cols = np.nonzero(mask.T)   # (CSC order: by column)
    plan = banded.BandPlan(nf, cols, rows)
    rf = rng.standard_normal(nf)
    args = (K.ravel(), rf, np.ascontiguousarray(plan.src, np.int64), np.ascontiguousarray(plan.dst, np.int64),
            int(plan.kl), int(plan.ku), int(plan.ldab), int(plan.diag_row))
    dense(K, rf, 1)
    band(*args, 1)
    td = tb = math.inf
    for _ in range(repeat):   # (interleaved, best CPU time)
        t0 = time.process_time()
        dense(K, rf, reps)
        td = min(td, (time.process_time() - t0) / reps * 1e6)
        t0 = time.process_time()
        band(*args, reps)
        tb = min(tb, (time.process_time() - t0) / reps * 1e6)
    return td, tb, plan


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--no-record", action="store_true")
    a = ap.parse_args()
    table = ["| nf | b | dense [µs] | band [µs] | model dense | model band | choose_compiled |", "|---|---|---|---|---|---|---|"]
    print(f"{'nf':>5} {'b':>3} {'dense µs':>9} {'band µs':>9} {'model d':>8} {'model b':>8}  choice")
    for b in (2, 5, 11, 17, 26):
        for nf in (12, 18, 27, 36, 54, 80, 110, 150):
            if b >= nf:
                continue
            td, tb, plan = measure(nf, b, a.repeat)
            md = banded.estimated_cost("loop_dense", nf, plan.nnz, nrhs=1)
            mb = banded.estimated_cost("loop_banded", nf, plan.nnz, plan.kl, plan.ku, nrhs=1)
            print(f"{nf:5d} {b:3d} {td:9.2f} {tb:9.2f} {md:8.2f} {mb:8.2f}  "
                  f"{'band' if tb < td else 'dense'} / model {'band' if mb < md else 'dense'}"
                  f" / choose_compiled {banded.choose_compiled(plan)}", flush=True)
            table.append(f"| {nf} | {b} | {td:.2f} | {tb:.2f} | {md:.2f} | {mb:.2f} | {banded.choose_compiled(plan)} |")
    if not a.no_record:
        from _results import record_section

        record_section("LU inside the compiled Newton loop", "\n".join(
            ["## LU inside the compiled Newton loop", "",
             f"benchmarks/bench_plain_lu.py: one factorisation + one solve as _plain_kernel.loop does them, CPU "
             f"time best of {a.repeat} x 200 calls; the model is banded.estimated_cost('loop_dense' / "
             "'loop_banded'), the choice banded.choose_compiled (band only where >= 20 % cheaper).", ""] + table))


if __name__ == "__main__":
    main()
