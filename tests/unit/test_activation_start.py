"""The one-stage activation to a rise-to-span target from the sine start (design/tied_arch.py
``_sine_start`` / ``_one_stage_activation``): the same equilibrium as the former two stages from the flat
rod ("activation" by the jack ramp, then "rise_to_span"), in fewer Newton iterations, on a family of arches."""

from dataclasses import replace

import numpy as np
import pytest

from bendact_cli.design import tied_arch as ta
from bendact_cli.design.tied_arch import TiedArchParams, build_tied_arch, tied_arch_stages
from bendact_cli.mechanics.solvers.bordered import Perpendicular, RiseToSpan
from bendact_cli.mechanics.stages import run_stages

ROD = dict(EI=23.72e3, EA=3.06e7, GA=5.9e6, cable_EA=8.6e6)


def arch(L=4.0, n=3, h_mid=0.4, fa=0.06, eps=4, **kw):
    """Equally spaced deviators, lengths rising to h_mid at midspan, stiffness scaled with L^2."""
    s = L * np.arange(1, n + 1) / (n + 1)
    h = h_mid * (0.55 + 0.45 * (1 - ((s - L / 2) / (L / 2)) ** 2))
    d = dict(ROD, EI=ROD["EI"] * (L / 4.0) ** 2, rod_length=L, deviator_positions=tuple(s), deviator_lengths=tuple(h),
             cable_forces=(0.0,) * ((n + 2) // 2), rise_to_span=fa, elements_per_segment=eps)
    d.update(kw)
    return TiedArchParams(**d)


FAMILY = {
    "L4_n3": arch(),
    "L4_n3_shallow_fine": arch(fa=0.03, eps=8),
    "L4_n2": arch(n=2, fa=0.05),
    "L6_n5": arch(6.0, 5, 0.5, fa=0.05, eps=3),
    "L5_n4_rigid": arch(5.0, 4, 0.45, fa=0.05, eps=3, deviator_joint="rigid"),
    "L4_n3_fa020": arch(fa=0.2, eps=3),                       # the former stages: 3 steps of f/a
    "L5_n4_rigid_fa015": arch(5.0, 4, 0.45, fa=0.15, eps=3, deviator_joint="rigid"),
    "L4_per_cable": TiedArchParams(rod_length=4.0, deviator_positions=(0.9, 2.1, 3.2), deviator_lengths=(0.28, 0.42, 0.3),
                                   cable_forces=(0.0,) * 4, elements_per_segment=4, rise_to_span=0.06, **ROD),
}


def run(p, one_stage=True, monkeypatch=None):
    if not one_stage:
        monkeypatch.setattr(ta, "_one_stage_activation", lambda p: False)
    s, stages, am = tied_arch_stages(p)
    res = run_stages(s, stages)
    if not one_stage:
        monkeypatch.undo()
    assert res.success, res.message
    return res, am


@pytest.mark.parametrize("key", sorted(FAMILY))
def test_one_stage_reaches_the_two_stage_equilibrium_in_fewer_iterations(key, monkeypatch):
    p = FAMILY[key]
    new, am = run(p)
    old, _ = run(p, False, monkeypatch)
    assert [st.name for st in new.states] == ["activation", "erected"]
    assert [st.name for st in old.states] == ["activation", "rise_to_span", "erected"]
    a_new, a_old = new.state("activation"), old.state("rise_to_span")
    L = p.rod_length
    # the same state (Newton tolerance: far below 1e-9 of the span) and the same jack forces
    assert np.abs(a_new.x - a_old.x).max() < 1e-9 * L
    assert np.abs(new.state("erected").x - old.state("erected").x).max() < 1e-9 * L
    T_new = a_new.structure.member("cables").group.prescribed_force
    T_old = a_old.structure.member("cables").group.prescribed_force
    assert np.abs(T_new - T_old).max() < 1e-8 * T_old.max()
    # the targets hold (independent of either run's bookkeeping)
    x, F = a_new.x, a_new.frames
    assert RiseToSpan(int(am.rod_nodes[0]), int(am.rod_nodes[-1]), int(am.mid_node)).value(x, F) == \
        pytest.approx(p.rise_to_span, abs=1e-10)
    cos = [Perpendicular(int(r), int(t)).value(x, F) for r, t in zip(am.deviator_rod_nodes, am.tip_nodes)]
    assert np.abs(cos).max() < 1e-9
    # fewer iterations than the two stages together (10-13 on this family at f/a <= 0.06, 20-110 above; one
    # stage 3-6)
    its_old = old.state("activation").iterations + old.state("rise_to_span").iterations
    assert a_new.iterations <= 6 and 2 * a_new.iterations < its_old


@pytest.mark.parametrize("kw", [dict(), dict(deviator_joint="rigid"), dict(fa=0.03, L=6.0, n=5)])
def test_sine_start_geometry(kw):
    """The start: target f/a, rod ends on the chord, rod length kept, deviators perpendicular at their
    lengths, frames along the tangent (a rigid deviator's tip turned with its rod node)."""
    fa = kw.pop("fa", 0.06)
    L, n = kw.pop("L", 4.0), kw.pop("n", 3)
    p = arch(L, n, fa=fa, eps=8, **kw)
    am = build_tied_arch(p)
    x, F = ta._sine_start(am)
    rod = am.rod_nodes
    assert x[1, rod[0]] == 0.0 and x[0, rod[0]] == 0.0 and abs(x[1, rod[-1]]) < 1e-15 * L
    assert RiseToSpan(int(rod[0]), int(rod[-1]), int(am.mid_node)).value(x, F) == pytest.approx(fa, rel=1e-12)
    chords = np.linalg.norm(np.diff(x[:, rod], axis=1), axis=0)
    assert np.sum(chords) == pytest.approx(L, rel=1e-4)          # polygon of an arc of length L (inscribed)
    assert np.all(chords <= np.diff(am.rod_s) * (1 + 1e-6))
    for r, t, h in zip(am.deviator_rod_nodes, am.tip_nodes, p.deviator_lengths):
        assert abs(Perpendicular(int(r), int(t)).value(x, F)) < 1e-12
        assert np.linalg.norm(x[:, t] - x[:, r]) == pytest.approx(h, rel=1e-12)
    # frames: a1 along the rod (chord direction to within the segment's turning)
    a1 = F[:, 0, rod[1:-1]]
    tang = x[:, rod[2:]] - x[:, rod[:-2]]
    tang /= np.linalg.norm(tang, axis=0)
    assert np.abs(np.einsum("in,in->n", a1, tang) - 1.0).max() < 1e-3
    if p.deviator_joint == "rigid":
        assert np.allclose(F[:, :, am.tip_nodes], F[:, :, am.deviator_rod_nodes])


@pytest.mark.parametrize("change", [dict(rise_to_span=0.35), dict(supports=(("pin", 0.0), ("pin", 4.0))),
                                    dict(rise_to_span=None, cable_forces=(8000.0, 8000.0))])
def test_other_activations_keep_their_stages(change):
    """f/a above 0.3 (not checked), other supports (the sine would move a held coordinate)
    and given forces keep the former stages."""
    p = replace(FAMILY["L4_n3"], **change)
    names = [st.name for st in ta.activation_stages(build_tied_arch(p))]
    assert names == (["activation"] if p.rise_to_span is None else ["activation", "rise_to_span"])
