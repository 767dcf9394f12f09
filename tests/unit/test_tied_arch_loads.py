"""Unit tests of design/loads.py: consistent nodal loads, Eurocode load cases (thesis 5.4.3, 6.2)."""

import numpy as np
import pytest

from bendact_cli.design.loads import LineLoad, LoadCaseDef, PointLoad, eurocode_cases, nodal_loads
from bendact_cli.errors import DesignError

S = np.array([0.0, 0.5, 1.0, 1.7, 2.0, 3.0, 4.0])
NODES = np.arange(S.size)


@pytest.mark.parametrize("s1, s2", [(0.0, 4.0), (0.0, 2.0), (0.3, 1.2), (1.1, 1.3)])
def test_line_load_resultant_and_moment(s1, s2):
    """Consistent nodal forces of a uniform load reproduce its resultant and its moment about s = 0."""
    q = 1234.0
    f = nodal_loads(LoadCaseDef("c", line_loads=(LineLoad(q, s1, s2),)), NODES, S, S.size)
    fy = -f[1]
    assert fy.sum() == pytest.approx(q * (s2 - s1), rel=1e-12)
    assert (fy * S).sum() == pytest.approx(q * (s2**2 - s1**2) / 2, rel=1e-12)
    assert np.all(f[[0, 2, 3, 4, 5]] == 0.0)


def test_point_load_goes_to_nearest_node():
    f = nodal_loads(LoadCaseDef("c", point_loads=(PointLoad(10.0, 1.65),)), NODES, S, S.size)
    assert f[1, 3] == -10.0 and np.count_nonzero(f) == 1


def test_self_weight():
    f = nodal_loads(LoadCaseDef("c", self_weight_factor=1.35), NODES, S, S.size, rod_mass_per_length=2.0)
    assert -f[1].sum() == pytest.approx(1.35 * 9.81 * 2.0 * 4.0, rel=1e-12)


def test_eurocode_cases_thesis_defaults():
    """q_k = 5 kN/m^2 on 10 % of the developed length; SLS frequent 0.4 q_k, ULS 1.35 q_k (sections 5.4.3, 6.2)."""
    cases = {c.name: c for c in eurocode_cases(4.0)}
    assert set(cases) == {"sls_symmetric", "sls_half_span", "uls_symmetric"}
    assert cases["sls_symmetric"].line_loads[0].intensity == pytest.approx(0.4 * 5e3 * 0.4)
    assert cases["uls_symmetric"].line_loads[0].intensity == pytest.approx(1.35 * 5e3 * 0.4)
    hs = cases["sls_half_span"].line_loads[0]
    assert (hs.s_start, hs.s_end) == (0.0, 2.0)
    with pytest.raises(DesignError):
        eurocode_cases(4.0, sls_patterns=("quarter",))


def test_load_off_the_rod_is_rejected():
    with pytest.raises(DesignError, match="must lie on the rod"):
        nodal_loads(LoadCaseDef("c", line_loads=(LineLoad(1.0, 3.0, 5.0),)), NODES, S, S.size)
