"""Compiled finite-rotation and model kernels (issue #14: per-iteration overhead) beside their NumPy
paths, measured interleaved in one run.

Run: ``.venv/bin/python benchmarks/bench_kinematics.py`` — prints the tables and replaces the
"## kinematics kernel" section of benchmarks/RESULTS.md.

* time per call of the rotation kernels (``expm_so3``, ``rotate_frames`` against the
  ``einsum(expm_so3)`` product the Newton loop forms, ``logm_so3``, ``log_and_half``,
  ``quaternion_from_matrix``, ``is_rotation``) on random rotations, and of the model methods of a
  Newton iterate (``curve_length``, ``internal_forces(return_scale=True)``, ``strain_energy``) on a
  curved rod, for 10, 40, 1000 and 10 000 entries: the NumPy path (the compiled kinematics loops
  switched off; the rod element kernel stays on) and the compiled one, A and B alternating
  ``ROUNDS`` times, CPU time (``time.process_time``: the machine is shared), best round;
* the section 3.6.1 elastica Newton (10 elements) both ways.

Both paths give bitwise equal numbers (tests/unit/test_kinematics_kernel.py); this script checks it
again on every case it times.
"""

from __future__ import annotations

import contextlib
import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "verification"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _results import record_section  # noqa: E402
from test_ch3_formfinding import L_ELASTICA, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics import _kinematics_kernel as _kk  # noqa: E402
from bendact_cli.mechanics import rotations as rot  # noqa: E402
from bendact_cli.mechanics.elements.beam_gem import BeamGEM  # noqa: E402
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, arc_rod  # noqa: E402
from bendact_cli.mechanics.solvers.newton import solve_newton  # noqa: E402

SIZES = (10, 40, 1000, 10000)
ROUNDS = 5
MIN_CPU = 0.02          # [s] of CPU time per timed batch of calls


@contextlib.contextmanager
def kinematics(compiled: bool):
    """The compiled kinematics loops on (True) or off (False: the NumPy path) inside."""
    original = _kk.kernels
    if not compiled:
        _kk.kernels = lambda: None
    try:
        yield
    finally:
        _kk.kernels = original


def cpu_per_call(fn, reps: int) -> float:
    t = time.process_time()
    for _ in range(reps):
        fn()
    return (time.process_time() - t) / reps


def ab(fn):
    """(NumPy path, compiled) best CPU time per call [s] over ROUNDS interleaved rounds, and whether
    the results are bitwise equal."""
    with kinematics(False):
        ref = fn()
    with kinematics(True):
        new = fn()
    same = _equal(ref, new)
    # calls per batch: enough for MIN_CPU on the slower path
    with kinematics(False):
        one = cpu_per_call(fn, 3)
    reps = max(3, int(MIN_CPU / max(one, 1e-7)))
    best = [np.inf, np.inf]
    for _ in range(ROUNDS):
        for k, flag in enumerate((False, True)):
            with kinematics(flag):
                best[k] = min(best[k], cpu_per_call(fn, reps))
    return best[0], best[1], same


def _equal(a, b) -> bool:
    if isinstance(a, tuple):
        return all(_equal(x, y) for x, y in zip(a, b))
    return bool(np.array_equal(np.asarray(a), np.asarray(b)))


def random_rotations(rng, n):
    v = rng.normal(size=(3, n))
    v *= rng.uniform(0.0, np.pi, n) / np.linalg.norm(v, axis=0)
    return v, rot.expm_so3(v)


def curved_rod(n):
    """A quarter circle of n rod elements (radius 10 m), clamped at one end, in a deformed state."""
    x, F = arc_rod((0, 0, 0), 10.0, 0.0, np.pi / 2, n)
    section = BeamSection.from_properties(2.1e11, 8.1e10, 1e-3, 8e-4, 8e-4, 2e-7, 1e-7, 1e-7)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, section, 10.0 * np.pi / 2 / n))
    b.hold(0, "all")
    m = b.build()
    rng = np.random.default_rng(1)
    xs = x + 1e-2 * rng.normal(size=x.shape)
    Fs = rot.rotate_frames(1e-2 * rng.normal(size=(3, n + 1)), F)
    return m, xs, Fs


def elastica_solve():
    return solve_newton(clamped_arc_model(10, L_ELASTICA))


def main():
    rng = np.random.default_rng(0)
    rows = []
    for n in SIZES:
        v, R = random_rotations(rng, n)
        w, F = random_rotations(rng, n)
        m, xs, Fs = curved_rod(n)
        cases = [
            ("expm_so3", lambda: rot.expm_so3(v)),
            ("einsum(expm_so3(w), F) (the loop's update now)",
             lambda: np.einsum("ijn,jkn->ikn", rot.expm_so3(w), F)),
            ("rotate_frames(w, F)", lambda: rot.rotate_frames(w, F)),
            ("logm_so3", lambda: rot.logm_so3(R)),
            ("log_and_half", lambda: rot.log_and_half(R)),
            ("quaternion_from_matrix", lambda: rot.quaternion_from_matrix(R)),
            ("is_rotation (every Model copy)", lambda: rot.is_rotation(R)),
            ("Model.curve_length", lambda: m.curve_length(xs)),
            ("Model.internal_forces(return_scale)", lambda: m.internal_forces(xs, Fs, return_scale=True)),
            ("Model.strain_energy", lambda: m.strain_energy(xs, Fs)),
        ]
        for name, fn in cases:
            a, b, same = ab(fn)
            rows.append((name, n, a, b, same))
            print(f"{name:48s} n={n:6d}  numpy {a * 1e6:9.2f} us  compiled {b * 1e6:9.2f} us  "
                  f"x{a / b:5.1f}  bitwise {same}", flush=True)
    # the 10-element elastica Newton both ways
    best = [np.inf, np.inf]
    with kinematics(False):
        r_np = elastica_solve()
    with kinematics(True):
        r_c = elastica_solve()
    same = bool(np.array_equal(r_np.x, r_c.x) and np.array_equal(r_np.frames, r_c.frames))
    for _ in range(ROUNDS):
        for k, flag in enumerate((False, True)):
            with kinematics(flag):
                best[k] = min(best[k], cpu_per_call(elastica_solve, 20))
    print(f"elastica 10 el. solve_newton: numpy {best[0] * 1e3:.3f} ms, compiled {best[1] * 1e3:.3f} ms, "
          f"{r_c.iterations} iterations, bitwise equal states {same}")

    lines = [
        "## kinematics kernel (bench_kinematics.py)",
        "",
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, Python "
        f"{platform.python_version()}, numpy {np.__version__}, load average "
        f"{os.getloadavg()[0]:.1f} at the end (shared machine). CPU time per call (process_time), best of "
        f"{ROUNDS} interleaved rounds; NumPy path = the compiled kinematics loops switched off (the rod "
        "element kernel stays compiled in both columns). 'bitwise' = both paths gave identical arrays.",
        "",
        "| kernel | n | NumPy [us] | compiled [us] | speed-up | bitwise |",
        "|---|---|---|---|---|---|",
    ]
    for name, n, a, b, same_ in rows:
        lines.append(f"| {name} | {n} | {a * 1e6:.2f} | {b * 1e6:.2f} | {a / b:.1f} | {'yes' if same_ else 'NO'} |")
    lines += [
        "",
        f"Section 3.6.1 elastica, 10 elements, solve_newton ({r_c.iterations} iterations, model set-up "
        f"included): NumPy path {best[0] * 1e3:.3f} ms, compiled {best[1] * 1e3:.3f} ms; final states "
        f"bitwise equal: {'yes' if same else 'NO'}.",
    ]
    path = record_section("kinematics kernel", "\n".join(lines))
    print(f"recorded in {path}")


if __name__ == "__main__":
    main()
