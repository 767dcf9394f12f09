"""Mesh convergence of the ch. 7 footbridge's midspan section forces (Table 32 e, Table 35) and the
discretisation error of the shipped config (24 GEM elements per rod), by Richardson extrapolation
from 24 / 48 / 96 elements (``benchmarks/bench_prototype_mesh.py`` records the table).

Measured (2026-12-17): observed orders 1.93-1.99 (the element is second order); converged stage e
N / My / Mz = -1373.5 N / 686.7 / 261.9 N m; the 24-element errors -0.2 / +0.5 / +3.5 % (symmetric
test: -0.15 / +1.6 / +3.8 %)."""

from dataclasses import replace

import numpy as np
import pytest

from bendact_cli.design.prototype import PrototypeParams, build_footbridge, rod_midspan_forces, run_footbridge

pytestmark = pytest.mark.slow

MESHES = (24, 48, 96)
ORDER_RANGE = (1.7, 2.3)          # a second-order element in its asymptotic range
SHIPPED_ERROR = {"N": 0.005, "My": 0.02, "Mz": 0.05}   # bounds on the 24-element relative error
TWO_MESH_TOL = 2e-3               # p = 2 from 24 / 48 only, against the three-mesh estimate


@pytest.fixture(scope="module")
def forces():
    out = {}
    for n in MESHES:
        fb = build_footbridge(replace(PrototypeParams(), n_elements=n))
        res = run_footbridge(fb)
        assert res.success, res.message
        out[n] = {st: dict(zip(("N", "My", "Mz"), rod_midspan_forces(fb, res.state(st), "left")))
                  for st in ("e", "symmetric")}
    return out


@pytest.mark.parametrize("state", ["e", "symmetric"])
@pytest.mark.parametrize("q", ["N", "My", "Mz"])
def test_midspan_forces_converge_at_second_order_and_the_shipped_mesh_error_is_bounded(forces, state, q):
    f1, f2, f3 = (forces[n][state][q] for n in MESHES)
    d1, d2 = f1 - f2, f2 - f3
    assert d1 / d2 > 0                              # monotone: in the asymptotic range
    p = np.log2(d1 / d2)
    assert ORDER_RANGE[0] < p < ORDER_RANGE[1], p
    converged = f3 + (f3 - f2) / (2 ** p - 1)
    error = (f1 - converged) / abs(converged)
    assert abs(error) < SHIPPED_ERROR[q], error
    # the two-mesh estimate with the theoretical order agrees with the three-mesh one
    two_mesh = (4 * f2 - f1) / 3
    assert abs(two_mesh - converged) < TWO_MESH_TOL * abs(converged)
