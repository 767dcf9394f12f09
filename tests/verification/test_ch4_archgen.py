"""Thesis chapter 4: tied arches from elastica segments — Tables 12, 13, 16, 19, 20, 21.

Reference values: ``shared/reference/thesis_tables.yaml`` (chapter4_archgen), read here so that
the printed numbers are not retyped.  T0 = 1 and EI_i = 1/pi^2 unless stated.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from bendact_cli.design.archgen import ArchParameters, ArchProblem, generate_arch

REF_PATH = Path("/work/shared/reference/thesis_tables.yaml")
if not REF_PATH.exists():  # pragma: no cover - copy next to the repo when /work/shared is absent
    REF_PATH = Path(__file__).resolve().parents[2] / "shared" / "reference" / "thesis_tables.yaml"

# Tables 12, 13, 16 come from the direct method (no search): printed to 4 decimals, and the
# thesis's own arithmetic agrees with the equations to ~3e-4 (reference note); 1e-3 covers both.
TABLE_TOL = 1e-3
# Tables 19-21 were found by a heuristic search (Galapagos) whose printed values are not
# self-consistent (e.g. Table 19: theta11 - theta01 = -0.2678 while eq. 72 requires
# phi1 = -0.2618, and Q1 differs from the Q1 that the same alpha1, phi1 give in Table 16 by
# 6e-3).  The exact roots are compared with the printed values at 1e-2 (absolute for angles, k
# and force ratios; relative for EI), and with the exact values recorded in the reference notes.
HEURISTIC_TOL = 1e-2
NOTE_TOL = 1e-4           # the reference notes quote the exact roots to 4 decimals
RESIDUAL_TOL = 1e-12      # every constraint at the root (relative residuals)

DEG = np.pi / 180
EI = 1 / np.pi**2
K0 = np.sin(20 * DEG)


@pytest.fixture(scope="module")
def ref():
    with open(REF_PATH) as fh:
        return yaml.safe_load(fh)["chapter4_archgen"]


def _table12_params(theta23_deg):
    return ArchParameters(phi=np.array([-15, -7.5, -7.5, -15]) * DEG,
                          alpha=np.array([-70, -95, 275, -60]) * DEG,
                          theta_prev=np.array([30, 10, theta23_deg, -15]) * DEG, k0=K0, EI=np.full(5, EI))


def test_table12_generic_n5_direct_method(ref):
    """Table 12 (direct method, n = 5), reproduced with theta^2_3 = -2.5 deg (reference note)."""
    r = ref["table12_generic_n5"]["computed"]
    d = generate_arch(_table12_params(-2.5))
    assert d.T == pytest.approx(r["T"], abs=TABLE_TOL)
    assert d.Q == pytest.approx(r["Q"], abs=TABLE_TOL)
    assert d.theta_next == pytest.approx(r["theta_ii_rad"], abs=TABLE_TOL)
    assert d.k == pytest.approx(r["k"], abs=TABLE_TOL)


def test_table12_printed_theta23_does_not_reproduce_k3(ref):
    """With the printed theta^2_3 = -5 deg, theta^3_3 = -0.2182 and k3 differ from Table 12."""
    r = ref["table12_generic_n5"]["computed"]
    d = generate_arch(_table12_params(-5.0))
    assert abs(d.theta_next[2] - r["theta_ii_rad"][2]) > 10 * TABLE_TOL
    assert abs(d.k[3] - r["k"][3]) > 5 * TABLE_TOL


def test_table13_perpendicular_deviators_n5(ref):
    """Table 13: the generic case with perpendicular deviators (eq. 73 computes alpha)."""
    r = ref["table13_perpendicular_n5"]["computed"]
    prob = ArchProblem(5, "none", dict(phi=np.array([-15, -7.5, -7.5, -15]) * DEG,
                                       theta_prev=np.array([30, 10, -5, -15]) * DEG, k0=K0, EI=[EI]),
                       constraints=(("perpendicular_deviators", None),))
    d = generate_arch(prob)
    assert d.alpha == pytest.approx(r["alpha_rad"], abs=TABLE_TOL)
    assert d.T == pytest.approx(r["T"], abs=TABLE_TOL)
    assert d.Q == pytest.approx(r["Q"], abs=TABLE_TOL)
    assert d.theta_next == pytest.approx(r["theta_ii_rad"], abs=TABLE_TOL)
    assert d.k == pytest.approx(r["k"], abs=TABLE_TOL)


def test_table16_symmetric_even_n4(ref):
    """Table 16: symmetric arch, n = 4 (eqs. 74-75): alpha2, theta^1_2 from symmetry."""
    r = ref["table16_symmetric_n4"]["computed"]
    prob = ArchProblem(4, "even", dict(phi=np.array([-15, -7.5]) * DEG, alpha=[105 * DEG],
                                       theta_prev=[30 * DEG], k0=K0, EI=[EI, EI]))
    d = generate_arch(prob)
    assert d.T[1] == pytest.approx(r["T1"], abs=TABLE_TOL)
    assert d.Q[:2] == pytest.approx([r["Q1"], r["Q2"]], abs=TABLE_TOL)
    assert d.alpha[1] == pytest.approx(r["alpha2_rad"], abs=TABLE_TOL)
    assert d.theta_next[0] == pytest.approx(r["theta11_rad"], abs=TABLE_TOL)
    assert d.theta_prev[1] == pytest.approx(r["theta12_rad"], abs=TABLE_TOL)
    assert d.k[1] == pytest.approx(r["k1"], abs=TABLE_TOL)
    # symmetry: mirrored quantities
    assert d.k == pytest.approx(d.k[::-1], abs=1e-14)
    assert d.T == pytest.approx(d.T[::-1], abs=1e-14)
    assert d.rod_nodes[0] == pytest.approx(d.span - d.rod_nodes[0][::-1], abs=1e-12)
    assert d.rod_nodes[1] == pytest.approx(d.rod_nodes[1][::-1], abs=1e-12)


def _residuals_at_machine_precision(d):
    assert d.success and d.solver["max_residual"] < RESIDUAL_TOL
    for name, res in d.solver["residuals"].items():
        assert np.max(np.abs(res)) < RESIDUAL_TOL, name


def _example1(**kw):
    return ArchProblem(4, "even", dict(phi=np.array([-15, -7.5]) * DEG, alpha=[105 * DEG],
                                       theta_prev=[np.nan], k0=K0, EI=[EI]),
                       constraints=(("equal_stiffness", None), ("equal_section_lengths", None)), **kw)


@pytest.mark.parametrize("kw", [{}, {"brackets": {"theta_prev[0]": (20 * DEG, 39.9 * DEG)}}],
                         ids=["hybr", "brentq"])
def test_table19_example1_equal_lengths_exact_root(ref, kw):
    """Table 19 (example 1): symmetric n = 4, equal EI and equal section lengths (eqs. 79-85)."""
    r = ref["table19_example1_equal_lengths_n4"]["computed"]
    d = generate_arch(_example1(**kw))
    _residuals_at_machine_precision(d)
    assert np.ptp(d.section_length) < RESIDUAL_TOL * d.section_length[0]
    assert np.ptp(d.EI) == 0
    theta01, theta11, k1 = d.theta_prev[0], d.theta_next[0], d.k[1]
    # exact root as recorded in the reference note
    assert theta01 == pytest.approx(0.5866, abs=NOTE_TOL)
    assert theta11 == pytest.approx(0.3248, abs=NOTE_TOL)
    assert k1 == pytest.approx(0.2464, abs=NOTE_TOL)
    assert d.Q[0] == pytest.approx(-0.2588, abs=NOTE_TOL)           # as in Table 16
    # printed (heuristic) values
    assert theta01 == pytest.approx(r["theta01_rad"], abs=HEURISTIC_TOL)
    assert theta11 == pytest.approx(r["theta11_rad"], abs=HEURISTIC_TOL)
    assert k1 == pytest.approx(r["k1"], abs=HEURISTIC_TOL)
    assert d.T[1] == pytest.approx(r["T1"], abs=TABLE_TOL)
    assert d.Q[:2] == pytest.approx([r["Q1"], r["Q2"]], abs=HEURISTIC_TOL)
    assert d.alpha[1] == pytest.approx(r["alpha2_rad"], abs=TABLE_TOL)
    assert d.theta_prev[1] == pytest.approx(r["theta12_rad"], abs=TABLE_TOL)


def test_table20_example2_equal_lengths_perpendicular_exact_root(ref):
    """Table 20 (example 2): example 1 plus perpendicular deviators; alpha1 is solved for."""
    r = ref["table20_example2_equal_lengths_perpendicular_n4"]["computed"]
    prob = ArchProblem(4, "even", dict(phi=np.array([-15, -7.5]) * DEG, theta_prev=[np.nan], k0=K0, EI=[EI]),
                       constraints=(("perpendicular_deviators", None), ("equal_stiffness", None),
                                    ("equal_section_lengths", None)))
    d = generate_arch(prob)
    _residuals_at_machine_precision(d)
    assert d.alpha[0] == pytest.approx(d.theta_prev[0] - np.pi / 2, abs=1e-15)    # eq. 73
    # exact root (reference note)
    assert d.alpha[0] == pytest.approx(-0.9854, abs=NOTE_TOL)
    assert d.T[1] == pytest.approx(0.8791, abs=NOTE_TOL)
    assert d.k[1] == pytest.approx(0.2536, abs=NOTE_TOL)
    # printed (heuristic) values
    for ours, key in ((d.T[1], "T1"), (d.Q[0], "Q1"), (d.alpha[1], "alpha2_rad"), (d.alpha[0], "alpha1_rad"),
                      (d.theta_prev[0], "theta01_rad"), (d.theta_next[0], "theta11_rad"),
                      (d.theta_prev[1], "theta12_rad"), (d.k[1], "k1")):
        assert ours == pytest.approx(r[key], abs=HEURISTIC_TOL), key
    # printed Q2 = -0.1460 contradicts eq. 71b: reproduce what the equation gives
    q2 = d.T[1] * np.sin(d.phi[1]) / np.sin(np.pi - d.alpha[1] - d.phi[1])
    assert d.Q[1] == pytest.approx(q2, rel=1e-14)
    assert d.Q[1] == pytest.approx(-0.115, abs=1e-3)
    assert abs(d.Q[1] - r["Q2"]) > 0.02


def test_table21_example3_equal_projected_spacing_exact_root(ref):
    """Table 21 (example 3): symmetric n = 5, perpendicular deviators (alpha prescribed, eq. 73
    gives theta), equal projected joint spacing (eq. 86); EI1, EI2 are solved for."""
    r = ref["table21_example3_n5_perpendicular_equal_projected_spacing"]["computed"]
    prob = ArchProblem(5, "odd", dict(phi=np.array([-15, -7.5]) * DEG, alpha=np.array([-60, -80]) * DEG,
                                      k0=K0, EI=[EI, np.nan, np.nan]),
                       constraints=(("perpendicular_deviators", None), ("equal_projected_spacing", None)))
    d = generate_arch(prob)
    _residuals_at_machine_precision(d)
    dx = np.diff(d.rod_nodes[0])
    assert np.ptp(dx) < RESIDUAL_TOL * dx[0]                           # eq. 86a and 86b
    for ours, key in ((d.T[1], "T1"), (d.T[2], "T2"), (d.Q[0], "Q1"), (d.Q[1], "Q2"),
                      (d.theta_prev[0], "theta01_rad"), (d.theta_next[0], "theta11_rad"),
                      (d.theta_prev[1], "theta12_rad"), (d.theta_next[1], "theta22_rad"),
                      (d.k[1], "k1"), (d.k[2], "k2")):
        assert ours == pytest.approx(r[key], abs=HEURISTIC_TOL), key
    # printed EI1, EI2 are absolute values with EI0 = 1/pi^2 (k1, k2 are only reproduced so)
    assert d.EI[1] == pytest.approx(r["EI1"], rel=HEURISTIC_TOL)
    assert d.EI[2] == pytest.approx(r["EI2"], rel=HEURISTIC_TOL)


# ---------------------------------------------------------------------------------------------
# Independent check: every archgen design is an equilibrium of a straight Reissner-Simo rod
# ---------------------------------------------------------------------------------------------

FE_SHAPE_TOL = 3e-5   # max nodal distance / span at 41 points per section (h^2 convergence, below)


def _fe_shape_error(design):
    """Rod of stress-free straight elements through the archgen samples, loaded by the cable forces at
    its ends and the deviator forces at the joints (dead loads), pinned at A, roller at B, solved by
    the core's Newton solver; returns max |x_FE - x_archgen| / span."""
    from bendact_cli.mechanics.elements.beam_gem import BeamGEM
    from bendact_cli.mechanics.model import BeamSection, ModelBuilder, rod_from_points
    from bendact_cli.mechanics.solvers.newton import solve_newton

    sm = design.samples
    sec_id = sm["section"]
    first = np.r_[True, sec_id[1:] != sec_id[:-1]]
    keep = ~first
    keep[0] = True                                    # joints appear twice in the samples: keep one
    x = np.stack([sm["x"][keep], sm["y"][keep], np.zeros(keep.sum())])
    s = sm["s"][keep]
    x, F = rod_from_points(x)
    el_section = sec_id[keep][1:]                     # element k ends at kept sample k+1
    EI_el = design.EI[el_section]
    big = 1e6 * design.T0                             # practically inextensible, shear-rigid
    sec = BeamSection(EA=big, GA2=big, GA3=big, GJ=EI_el, EI2=EI_el, EI3=EI_el)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, len(s) - 1, sec, np.diff(s)))
    dirs = np.stack([np.cos(design.cable_angle), np.sin(design.cable_angle)])
    n = design.n_sections
    per = np.bincount(el_section, minlength=n)
    joints = np.concatenate([[0], np.cumsum(per)])
    b.add_load(0, force=(*(design.T[0] * dirs[:, 0]), 0.0))
    b.add_load(joints[-1], force=(*(-design.T[-1] * dirs[:, -1]), 0.0))
    for j in range(n - 1):
        D = design.T[j] * dirs[:, j] - design.T[j + 1] * dirs[:, j + 1]
        b.add_load(joints[j + 1], force=(*(-D), 0.0))
    b.hold(0, ["ux", "uy", "uz", "wx", "wy"])
    b.hold(joints[-1], ["uy", "uz", "wx", "wy"])
    model = b.build()
    res = solve_newton(model, load_steps=1, tol=1e-10)
    assert res.success, res.message
    return float(np.max(np.linalg.norm(res.x - model.positions, axis=0))) / design.span


@pytest.mark.parametrize("case", ["table12", "table21"])
def test_archgen_designs_are_equilibria_of_the_geometrically_exact_rod(case):
    """Closed form (ch. 4) vs the FE rod model of ch. 3: the arch shape under its cable and deviator
    forces converges to the archgen shape as h^2 (Table 12: equal EI; Table 21: EI per section)."""
    from bendact_cli.design.archgen import Scale

    if case == "table12":
        params = ArchParameters(phi=np.array([-15, -7.5, -7.5, -15]) * DEG,
                                alpha=np.array([-70, -95, 275, -60]) * DEG,
                                theta_prev=np.array([30, 10, -2.5, -15]) * DEG, k0=K0, EI=np.full(5, EI))
    else:
        params = ArchProblem(5, "odd", dict(phi=np.array([-15, -7.5]) * DEG, alpha=np.array([-60, -80]) * DEG,
                                            k0=K0, EI=[EI, np.nan, np.nan]),
                             constraints=(("perpendicular_deviators", None), ("equal_projected_spacing", None)))
    scale = Scale("critical_length", 4.0, "EI", 23.72e3)
    errors = [_fe_shape_error(generate_arch(params, m, scale)) for m in (21, 41)]
    assert errors[1] < FE_SHAPE_TOL
    assert errors[0] / errors[1] > 3.0                  # second-order convergence (ideal 4)
