"""Linear buckling of the tied arch's load cases against the static engine's nonlinear critical point.

Independent reference: the stability watch of the load-case Newton (mechanics/solvers/stability.py)
brackets the load factor where the tangent of the *nonlinear* path stops being positive definite (the
antisymmetric bifurcation of a symmetrically loaded arch). The linear buckling multiplier of the same
case (mechanics/buckling.py, stress-linearised at the loaded state) must predict it: a linear
prebuckling assumption lands slightly above the nonlinear value (the path softens as it approaches
it; measured +4.1 % on the Table 24 arch, 74.69 vs 71.75 kN/m² x 1.35), and the mode is antisymmetric.
The estimate is also nearly independent of the load level it is taken at (the linear extrapolation of
the stresses holds), unlike the two-tangent form, which this test would reject.
"""

import numpy as np
import pytest

from bendact_cli.design.loads import eurocode_cases
from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch
from bendact_cli.mechanics.buckling import linear_buckling

#: LBA / nonlinear critical load: above 1 (linear prebuckling), within this band
BAND = (1.0, 1.08)


def arch(**kw):
    d = dict(rod_length=4.0, EI=23.72e3, EA=3.06e7, GA=5.9e6, deviator_positions=(1.0, 2.0, 3.0),
             deviator_lengths=(0.3, 0.4, 0.3), cable_EA=8.6e6, cable_forces=(11678.0, 11678.0), elements_per_segment=6)
    d.update(kw)
    return TiedArchParams(**d)


@pytest.mark.parametrize("kw", [dict(), dict(rod_length=6.0, deviator_positions=(1.5, 3.0, 4.5),
                                             deviator_lengths=(0.45, 0.6, 0.45), cable_forces=(7000.0, 7000.0)),
                                dict(EI=40e3, cable_forces=(16000.0, 16000.0))])
def test_alpha_cr_predicts_the_nonlinear_bifurcation(kw):
    p = arch(**kw)
    L = p.rod_length
    alphas = []
    for q in (2e3, 8e3):
        r = analyse_tied_arch(p, eurocode_cases(L, q_k=q, sls_patterns=(), uls_patterns=("symmetric",)))
        assert r.success, r.message
        st, act = r.cases["uls_symmetric"], r.activation
        b = linear_buckling(r.arch.model, (act.x, act.frames), (st.x, st.frames), n_modes=1)
        alphas.append(b.alpha_cr * q)
        uy = b.shapes[1, r.arch.rod_nodes, 0]
        np.testing.assert_allclose(uy, -uy[::-1], atol=1e-6)          # antisymmetric sway
    # the nonlinear critical point: a load 1.4 x beyond the estimate, stopped by the stability watch
    big = 1.4 * alphas[0]
    rn = analyse_tied_arch(p, eurocode_cases(L, q_k=big, sls_patterns=(), uls_patterns=("symmetric",)))
    assert rn.status == 3 and "bifurcation" in rn.message, rn.message
    q_nonlinear = rn.load_factor_reached * big
    ratio = np.array(alphas) / q_nonlinear
    assert np.all((ratio > BAND[0]) & (ratio < BAND[1])), (alphas, q_nonlinear)
    assert abs(alphas[1] / alphas[0] - 1.0) < 0.01
