"""The tied-arch sweep's ``uls_utilisation_imperfect`` (issue #15, Fig. 53 with imperfections): each ULS case
re-run on the arch built with its first buckling mode scaled to ``imperfection_over_length`` x L.

A zero imperfection re-runs the perfect case by another route (linear buckling, imperfect_model with a null
shift, the engine's load-controlled Newton) and must give ``uls_utilisation``; a slender rod at a low rise
(λ̄ = 2.5, f/a = 0.05: αcr of the half-span case smallest) is the most sensitive point measured (+8 % at L/300),
growing with the amplitude."""

import pytest

from bendact_cli.design.sweep import TiedArchEvaluator

POINT = dict(rod_length=4.0, hm=0.4, hq_over_hm=0.75, rod_Di_over_De=0.9, cable_to_rod_slenderness=15,
             rod_slenderness=2.5, rise_to_span=0.05, uls_half_span=1, elements_per_segment=4)
REC = ["uls_utilisation", "uls_utilisation_imperfect"]


def test_zero_imperfection_reproduces_the_perfect_uls_utilisation():
    r = TiedArchEvaluator().evaluate_point({**POINT, "imperfection_over_length": 0.0}, REC)
    assert r["uls_utilisation_imperfect"] == pytest.approx(r["uls_utilisation"], rel=1e-7)


@pytest.mark.slow
def test_imperfection_raises_the_utilisation_of_a_slender_rod_with_the_amplitude():
    ev = TiedArchEvaluator()
    u = {a: ev.evaluate_point({**POINT, "imperfection_over_length": a}, REC) for a in (1 / 1000, 1 / 300)}
    perfect = u[1 / 300]["uls_utilisation"]
    assert perfect < u[1 / 1000]["uls_utilisation_imperfect"] < u[1 / 300]["uls_utilisation_imperfect"]
    assert u[1 / 300]["uls_utilisation_imperfect"] / perfect - 1 > 0.02
