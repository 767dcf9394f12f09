"""Thesis chapter 3, section 3.6: numerical tests of the Reissner-Simo rod model, through the library.

References are independent of the code: closed-form elastica (elliptic integrals), the circle, the
published Bathe-Bolourchi results (Simo & Vu-Quoc 1986, Bathe & Bolourchi 1979), the implicit-method
column of Table 5, and the alpha ratio of eq. 49 from the section properties of Tables 2 and 6.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import ellipe, ellipj, ellipk

from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, arc_rod, planar_arc_through, straight_rod
from bendact_cli.mechanics.solvers.dynamic_relaxation import solve_dr
from bendact_cli.mechanics.solvers.newton import solve_newton

CM2, CM4 = 1e-4, 1e-8

# ----------------------------------------------------------------------------- 3.6.1 set-up
E361 = 1.0e10                      # E = 1e4 MPa
G361 = E361 / 2.5                  # E/G = 2.5
SECTION_T2 = BeamSection.from_properties(E361, G361, 1.0 * CM2, 0.8333 * CM2, 0.8333 * CM2,
                                         0.4621 * CM4, 0.0208 * CM4, 0.3333 * CM4)   # Table 2
SECTION_T6 = BeamSection.from_properties(E361, G361, 1.0 * CM2, 0.5 * CM2, 0.5 * CM2,
                                         0.0137 * CM4, 2.0416 * CM4, 0.0416 * CM4)   # Table 6
CHORD = 10.0
END_ANGLE = np.radians(30.0)
K_MOD = np.sin(END_ANGLE / 2)      # inflexional elastica with inflexions at the ends: k = sin(15 deg)
KK, EE = ellipk(K_MOD ** 2), ellipe(K_MOD ** 2)
L_ELASTICA = CHORD * KK / (2 * EE - KK)      # 10.72464 m; the thesis rounds it to 10.725 m
H_ELASTICA = L_ELASTICA * K_MOD / KK         # midspan height of the elastica [m]
R_CIRCLE = 10.0
H_CIRCLE = R_CIRCLE * (1 - np.cos(END_ANGLE))

# tolerances
THESIS_HEIGHT_ERROR = 5e-4   # 0.05 %: the thesis's figure at 10 elements. Our element reaches it at
#                              40 elements: with Γd = 0 the chords (not the arc) have length L0, which
#                              makes the 10-element elastica 0.61 % too high; the error is O(h^2).
TEN_ELEMENT_HEIGHT_ERROR = 1e-2  # what the 10-element mesh must at least achieve (measured 0.61 %)
RATE_BOUNDS = (1.8, 2.2)         # observed order of convergence of the midspan height


def clamped_arc_model(n, L0, section=SECTION_T2, free_rotations=False, init="arc"):
    """Section 3.6.1: ends at (0,0) and (10,0), clamped with tangents at +-30 deg (or pinned).

    Planar (x-y) model, a2 = ez: bending about the weak axis (EI2, GA3). ``init="arc"`` starts from
    the circular arc through the ends (for Newton); ``"straight"`` from the straight rod with frames
    spherically interpolated between the end frames (the thesis's DR start)."""
    FA = rot.tangent_angle_frame(END_ANGLE)
    FB = rot.tangent_angle_frame(-END_ANGLE)
    if init == "arc":
        x, F = planar_arc_through((0, 0, 0), (CHORD, 0, 0), END_ANGLE, n)
    else:
        x, _ = straight_rod((0, 0, 0), (CHORD, 0, 0), n)
        F = rot.interpolate_frames(FA, FB, np.linspace(0, 1, n + 1))
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, section, L0 / n))
    if free_rotations:
        b.hold([0, n], "translations")
    else:
        b.hold(0, "all", frame=FA)
        b.hold(n, "all", frame=FB)
    return b.build().planar()


def midspan_height(res, n):
    return res.x[1, n // 2]


@pytest.fixture(scope="module")
def elastica_meshes():
    out = {}
    for n in (10, 20, 40):
        m = clamped_arc_model(n, L_ELASTICA)
        res = solve_newton(m)
        assert res.success, res.message
        out[n] = (m, res)
    return out


def test_361_elastica_midspan_height_converges_to_closed_form(elastica_meshes):
    """Fig. 16 / section 3.6.1: midspan height of the clamped 30 deg elastica vs the closed form
    h = k L / K(k). Second-order convergence; the thesis's 0.05 % is reached at 40 elements."""
    err = {n: abs(midspan_height(r, n) - H_ELASTICA) / H_ELASTICA for n, (_, r) in elastica_meshes.items()}
    rate = np.log2(err[10] / err[20]), np.log2(err[20] / err[40])
    assert RATE_BOUNDS[0] < min(rate) and max(rate) < RATE_BOUNDS[1], (err, rate)
    assert err[40] < THESIS_HEIGHT_ERROR
    assert err[10] < TEN_ELEMENT_HEIGHT_ERROR


def test_361_thesis_rounded_length_changes_height_by_less_than_thesis_error():
    """L0 = 10.725 m (the thesis's rounding of 10.72464 m) at 40 elements: still within 0.1 % of
    the closed form (0.05 % discretisation + 0.03 % from the rounding)."""
    res = solve_newton(clamped_arc_model(40, 10.725))
    assert abs(midspan_height(res, 40) - H_ELASTICA) / H_ELASTICA < 2 * THESIS_HEIGHT_ERROR


GAUSS_CURVATURE_TOL = {10: 0.04, 40: 3e-3}   # of the peak curvature; measured 3.2 % and 0.23 % (O(h^2))


@pytest.mark.parametrize("n", [10, 40])
def test_361_elastica_gauss_point_curvatures(elastica_meshes, n):
    """Fig. 17: curvatures at the Gauss points vs kappa(s) = 2 k lam cn(lam (s - L/2)), lam = 2K/L;
    element 1 and 10 have small but non-zero curvature (Gauss points are not the end nodes)."""
    m, res = elastica_meshes[n]
    g = m.groups[0]
    kappa = np.abs(g.section_resultants(*m.element_states(res.x, res.frames, g))["curvature"][1])
    s = (np.arange(n) + 0.5) * L_ELASTICA / n
    lam = 2 * KK / L_ELASTICA
    exact = 2 * K_MOD * lam * np.abs(ellipj(lam * (s - L_ELASTICA / 2), K_MOD ** 2)[1])
    assert np.abs(kappa - exact).max() < GAUSS_CURVATURE_TOL[n] * exact.max()
    assert 0 < kappa[0] < 0.2 * exact.max()


CIRCLE_TOL = 1.5e-2        # L0 = 10.47 m: kappa -1.1 % .. +0.75 %, midspan height 0.38 % high (measured)
DISCRETE_CIRCLE_TOL = 1e-9 # the inscribed polygon is an exact equilibrium of the element


def test_361_circle():
    """L0 = 10.47 m with the same end frames gives (nearly) the circle R = 10 m, kappa = 0.1 1/m
    (Fig. 17; thesis: 0.04 % height error). The circle is exact for this element when L0 is the
    length of the 10-chord polygon inscribed in it, 20 R sin(3 deg) = 10.467 m (the arc is
    10.472 m): then every Gauss-point curvature is Θ/L0 and every node lies on the circle."""
    n = 10
    for L0, tol in ((10.47, CIRCLE_TOL), (2 * n * R_CIRCLE * np.sin(END_ANGLE / n), DISCRETE_CIRCLE_TOL)):
        m = clamped_arc_model(n, L0)
        res = solve_newton(m, tol=1e-12)
        assert res.success
        g = m.groups[0]
        kappa = g.section_resultants(*m.element_states(res.x, res.frames, g))["curvature"][1]
        exact = (2 * END_ANGLE / n) / (L0 / n) if tol == DISCRETE_CIRCLE_TOL else 1 / R_CIRCLE
        assert np.allclose(np.abs(kappa), exact, rtol=tol), (L0, kappa)
        assert abs(midspan_height(res, n) - H_CIRCLE) / H_CIRCLE < tol
    centre = np.array([CHORD / 2, -R_CIRCLE * np.cos(END_ANGLE), 0.0])
    assert np.allclose(np.linalg.norm(res.x - centre[:, None], axis=0), R_CIRCLE, rtol=1e-9)


END_ANGLE_TOL_DEG = 0.1


def test_361_free_rotations_give_the_elastica_end_angle():
    """Rotations free at both ends, L0 = 10.725 m: the end angle is 30 deg (thesis: 30.05 deg)."""
    n = 40
    m = clamped_arc_model(n, 10.725, free_rotations=True)
    res = solve_newton(m)
    assert res.success
    t = res.frames[:, 0, 0]
    angle = np.degrees(np.arctan2(t[1], t[0]))
    assert abs(angle - 30.0) < END_ANGLE_TOL_DEG, angle


DR_NEWTON_AGREEMENT = 1e-4   # m; DR stops at relative residual 1e-6


@pytest.mark.parametrize("mass", ["stiffness", "lumped"])
def test_361_dr_reaches_the_newton_elastica(elastica_meshes, mass):
    """Dynamic relaxation (kinetic damping) on the same 10-element mesh reaches the Newton
    equilibrium, with the coupled and the thesis's lumped masses; the kinetic energy vanishes at
    the end; frames stay orthonormal."""
    m, ref = elastica_meshes[10]
    res = solve_dr(m, mass=mass)
    assert res.success, res.message
    assert np.abs(res.x - ref.x).max() < DR_NEWTON_AGREEMENT
    assert rot.is_rotation(res.frames, tol=1e-12)
    ke = res.history["kinetic_translational"][-1] + res.history["kinetic_rotational"][-1]
    assert ke < 1e-10 * res.history["kinetic_translational"].max()
    assert abs(res.history["curve_length"][-1] - L_ELASTICA) < 1e-3


THESIS_DR_STEPS_ELASTICA = 1780     # Fig. 19 (dt = 1e-4 s, viscous damping)


@pytest.mark.parametrize("mass", ["stiffness", pytest.param("lumped", marks=pytest.mark.slow)])
def test_361_dr_from_the_straight_rod_as_in_the_thesis(elastica_meshes, mass):
    """Fig. 19: DR from the straight rod with spherically interpolated frames. Lumped masses:
    beta = 10 (eq. 40b, the default) keeps the first violent steps on the upward branch (with
    beta = 1 the rod snaps to an inverted equilibrium). The coupled mass gets there in at least
    10x fewer steps than the thesis (the issue's aim; deterministic step count, not a timing)."""
    m, ref = elastica_meshes[10]
    res = solve_dr(clamped_arc_model(10, L_ELASTICA, init="straight"), mass=mass)
    assert res.success
    if mass == "stiffness":
        assert res.iterations * 10 <= THESIS_DR_STEPS_ELASTICA, res.iterations
    assert np.abs(res.x - ref.x).max() < DR_NEWTON_AGREEMENT


# ----------------------------------------------------------------------------- 3.6.2
SECTION_T3 = BeamSection.from_properties(1.0e7, 0.5e7, 1.0, 1.0, 1.0, 1 / 6, 1 / 12, 1 / 12)  # Table 3 (in, lb)
TIP_SIMO_VU_QUOC = np.array([15.79, 47.23, 53.37])   # 8 elements, load 600 lb (Simo & Vu-Quoc 1986)
TIP_FINE = np.array([15.57, 47.07, 53.58])           # converged values quoted in the literature
TIP_TOL = 0.3                                        # in; as in the issue


def bathe_model(n):
    """45 deg bend of radius 100 in from the origin, tangent to y, in the x-y plane, centre (100,0,0);
    clamped at the origin; stress-free reference (K0 from the arc); tip load along +z."""
    x, F = arc_rod((100.0, 0, 0), 100.0, np.pi, 0.75 * np.pi, n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.array([np.arange(n), np.arange(1, n + 1)]), SECTION_T3, x, F))
    b.hold(0, "all")
    b.add_load(n, force=(0.0, 0.0, 600.0))
    return b.build()


@pytest.fixture(scope="module")
def bathe8():
    m = bathe_model(8)
    res = solve_newton(m, load_steps=(300 / 600, 450 / 600, 1.0))
    assert res.success, res.message
    return m, res


def test_362_bathe_bolourchi_newton_8_elements(bathe8):
    """Table 3 / Fig. 20: tip position under 600 lb, loads 300/450/600, within 0.3 in of Simo &
    Vu-Quoc's 8-element result."""
    m, res = bathe8
    assert np.all(np.abs(res.x[:, -1] - TIP_SIMO_VU_QUOC) < TIP_TOL), res.x[:, -1]
    assert len(res.snapshots) == 3
    assert rot.is_rotation(res.frames, tol=1e-12)


FINE_TIP_TOL = 0.3


def test_362_bathe_bolourchi_fine_mesh():
    """A 32-element mesh moves the tip towards the converged literature values."""
    m = bathe_model(32)
    res = solve_newton(m, load_steps=(0.5, 0.75, 1.0))
    assert res.success
    assert np.all(np.abs(res.x[:, -1] - TIP_FINE) < FINE_TIP_TOL), res.x[:, -1]


DR_BATHE_AGREEMENT = 1e-3   # in (coordinates ~50 in); DR stops at relative residual 1e-6


def test_362_dr_formfinding_with_prescribed_end_frames_reproduces_newton(bathe8):
    """Fig. 22: the load analysis turned into form-finding: DR from the unloaded bend with the
    tip position and frame of the Newton solution prescribed reproduces the Newton nodes."""
    m, ref = bathe8
    fixed = m.fixed.copy()
    fixed[:, -1] = True
    mf = (m.with_loads(np.zeros_like(m.nodal_loads)).with_fixed(fixed)
          .with_prescribed(positions={8: ref.x[:, -1]}, frames={8: ref.frames[:, :, -1]}))
    res = solve_dr(mf, mass="lumped", snapshot_steps=(0, 100))   # the thesis's nodal masses (Fig. 21)
    assert res.success, res.message
    assert np.abs(res.x - ref.x).max() < DR_BATHE_AGREEMENT
    coupled = solve_dr(mf, mass="stiffness")
    assert coupled.success, coupled.message
    assert np.abs(coupled.x - ref.x).max() < DR_BATHE_AGREEMENT
    assert [s for s, _ in res.snapshots] == [0, 100]
    ke = res.history["kinetic_translational"] + res.history["kinetic_rotational"]
    assert ke[-1] < 1e-6 * ke.max()            # Fig. 21: kinetic energies vanish


def test_362_rigidly_rotated_problem_gives_rotated_solution(bathe8):
    m, ref = bathe8
    Q = rot.expm_so3(np.array([0.3, 1.1, -0.6]))
    b = ModelBuilder()
    x, F = arc_rod((100.0, 0, 0), 100.0, np.pi, 0.75 * np.pi, 8)
    b.add_nodes(Q @ x, np.einsum("ij,jkn->ikn", Q, F))
    xq, Fq = Q @ x, np.einsum("ij,jkn->ikn", Q, F)
    b.add_group(BeamGEM.stress_free(np.array([np.arange(8), np.arange(1, 9)]), SECTION_T3, xq, Fq))
    b.hold(0, "all")
    b.add_load(8, force=Q @ np.array([0.0, 0.0, 600.0]))
    res = solve_newton(b.build(), load_steps=(0.5, 0.75, 1.0))
    assert np.allclose(res.x, Q @ ref.x, atol=1e-7)


# ----------------------------------------------------------------------------- 3.6.3
SECTION_T4 = BeamSection.from_properties(E361, G361, 2400 * CM2, 2000 * CM2, 2000 * CM2,
                                         91.147 * CM4, 32 * CM4, 72 * CM4)   # Table 4
TABLE5_IM = {8: (0.3796, -0.0357), 16: (0.3795, -0.0343), 20: (0.3795, -0.0341)}
# Our Newton gives dy/L = 0.3862 / 0.3827 / 0.3823 for 8 / 16 / 20 elements (converging to about
# 0.3817, 0.6 % above the I.M. column's 0.3795; the F.F. column is 0.3876 / 0.3862 / 0.3861) and
# dz/L = -0.0173 / -0.0170 / -0.0170, about half of the printed -0.0357..-0.0341. The twist is
# modelled as both end frames rotated +30 deg about their own tangents (opposite senses give dz = 0
# by symmetry); the thesis does not define the sense or which principal axis bends in the plane
# (a2 = ez here, the weak axis I2, as in 3.6.1), so the dz column is not reproduced.
TABLE5_DY_TOL = 0.02   # relative; measured 1.7 % (8 el.) and 0.7 % (20 el.)


def bending_torsion_model(n):
    """Section 3.6.3: 10 m rod, ends 4.56 m apart, end tangents rotated 90 deg (vertical)."""
    xs, Fs = straight_rod((0, 0, 0), (10.0, 0, 0), n)
    x, F = planar_arc_through((0, 0, 0), (10.0, 0, 0), np.radians(10.0), n)   # upward imperfection
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, SECTION_T4, 10.0 / n))
    b.hold(0, "all", frame=rot.rotation_about_axis((0, 0, 1), np.pi / 2) @ Fs[:, :, 0])
    b.hold(n, "all", position=(4.56, 0, 0), frame=rot.rotation_about_axis((0, 0, 1), -np.pi / 2) @ Fs[:, :, -1])
    return b.build()


def twisted(model, bent, n, angle=np.radians(30.0)):
    FA, FB = bent.frames[:, :, 0], bent.frames[:, :, -1]
    return model.with_prescribed(frames={0: rot.rotation_about_axis(FA[:, 0], angle) @ FA,
                                         n: rot.rotation_about_axis(FB[:, 0], angle) @ FB})


@pytest.fixture(scope="module")
def bending_torsion():
    out = {}
    for n in (8, 16, 20):
        m = bending_torsion_model(n)
        bent = solve_newton(m, load_steps=8)
        assert bent.success, bent.message
        m2 = twisted(m, bent, n)
        res = solve_newton(m2, x0=bent.x, frames0=bent.frames, load_steps=4)
        assert res.success, res.message
        out[n] = (m2, bent, res)
    return out


def test_363_bending_and_torsion_table5(bending_torsion):
    """Table 5: relative deflections of the midspan node P. dy/L within 2 % of the implicit-method
    column and converging with the mesh; dz/L negative and converging (see the note above)."""
    dy = {n: r.x[1, n // 2] / 10.0 for n, (_, _, r) in bending_torsion.items()}
    dz = {n: r.x[2, n // 2] / 10.0 for n, (_, _, r) in bending_torsion.items()}
    for n, (dy_im, dz_im) in TABLE5_IM.items():
        assert abs(dy[n] - dy_im) / dy_im < TABLE5_DY_TOL, (n, dy[n])
        assert dz[n] < 0
    assert dy[8] > dy[16] > dy[20] > TABLE5_IM[20][0]           # monotone towards the I.M. value
    assert abs(dz[16] - dz[20]) < abs(dz[8] - dz[16])
    for _, _, r in bending_torsion.values():
        assert rot.is_rotation(r.frames, tol=1e-12)
        assert r.residual < 1e-8


TABLE5_ISSUE_TOL = 5e-3   # issue #3: Newton within 0.5 % of the implicit-method column


@pytest.mark.xfail(strict=True, reason="Table 5 not reproduced to 0.5 %: dy/L 0.3860 vs 0.3796 (8 el.), "
                                       "dz/L -0.0173 vs -0.0357; the printed dy is below the closed-form "
                                       "planar elastica and |dz| <= 0.030 for any twist (tests below)")
@pytest.mark.parametrize("n", sorted(TABLE5_IM))
def test_363_table5_to_the_issue_tolerance(bending_torsion, n):
    """The issue's acceptance criterion for Table 5, kept visible: a strict xfail that starts failing
    (and must then be promoted to a plain test) as soon as a reading of the set-up reproduces it."""
    r = bending_torsion[n][2]
    dy_im, dz_im = TABLE5_IM[n]
    print(f"Table 5, {n} el.: dy/L {r.x[1, n // 2] / 10:.4f} (I.M. {dy_im}), dz/L {r.x[2, n // 2] / 10:.4f} (I.M. {dz_im})")
    assert r.x[1, n // 2] / 10.0 == pytest.approx(dy_im, rel=TABLE5_ISSUE_TOL)
    assert r.x[2, n // 2] / 10.0 == pytest.approx(dz_im, rel=TABLE5_ISSUE_TOL)


PLANAR_TOL = 2e-4        # on h/L; Richardson extrapolation of O(h^2) results at 20 / 40 elements
TWIST_DY_CHANGE = 1e-3   # measured: the 30 deg twist changes dy/L by 1e-4 .. 3e-4


def planar_elastica_height_over_length(length=10.0, chord=4.56):
    """Closed form (independent of the FE model) of the bend-only state of 3.6.3: the inextensible
    planar elastica clamped with vertical end tangents over the chord, by shooting on
    θ'' = -λ² sin θ, x' = cos θ, y' = sin θ from the support (θ = π/2) to midspan (θ = 0,
    x = chord/2). Returns the midspan height / L."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import fsolve

    def end(p):
        lam2, kappa0 = p
        sol = solve_ivp(lambda s, u: [u[1], -lam2 * np.sin(u[0]), np.cos(u[0]), np.sin(u[0])],
                        [0.0, length / 2], [np.pi / 2, kappa0, 0.0, 0.0], rtol=1e-12, atol=1e-12)
        return sol.y[:, -1]

    p = fsolve(lambda p: [end(p)[0], end(p)[2] - chord / 2], [0.138, 0.0], xtol=1e-13)
    theta, _, x, y = end(p)
    assert abs(theta) < 1e-9 and abs(x - chord / 2) < 1e-9
    return y / length


def test_363_bent_state_is_the_planar_elastica_and_the_twist_hardly_moves_p(bending_torsion):
    """Why Table 5's I.M. dy column is out of reach (helper investigation, session 2): the bent
    state is a planar elastica that depends on the geometry only (E, A, AQ drop out of a
    displacement-controlled, nearly inextensible problem); our bend-only results converge at
    O(h²) to its closed form h/L = 0.3816, and the 30° twist moves P vertically by less than
    1e-3 L. The printed, mesh-converged I.M. value 0.3795 is 0.55 % below the closed form (and the
    F.F. column 0.3861 1.2 % above it), so no correct implementation of this set-up meets the
    issue's 0.5 % on dy."""
    closed = planar_elastica_height_over_length()
    assert closed == pytest.approx(0.3816, abs=1e-4)
    h = {}
    for n in (20, 40):
        m = bending_torsion_model(n)
        r = solve_newton(m, load_steps=8)
        assert r.success, r.message
        h[n] = r.x[1, n // 2] / 10.0
    richardson = (4 * h[40] - h[20]) / 3
    assert richardson == pytest.approx(closed, abs=PLANAR_TOL)
    assert h[20] > h[40] > closed                                  # from above, as the polygon error
    for n, (_, bent, twist) in bending_torsion.items():
        assert abs(twist.x[1, n // 2] - bent.x[1, n // 2]) / 10.0 < TWIST_DY_CHANGE
    assert TABLE5_IM[20][0] < closed * (1 - TABLE5_ISSUE_TOL)      # the contradiction, stated


DZ_BOUND = 0.031   # |dz_P/L| over all twist angles, 8 elements (measured max 0.0298 at ~65 deg)


def test_363_out_of_plane_deflection_is_bounded_for_any_twist_angle(bending_torsion):
    """dz_P comes only from the section's anisotropy (I2 = I3 gives dz = 0 exactly): over twist
    angles 15..90 deg (same sense at both ends, our reading) |dz_P/L| stays below 0.031 at 8
    elements, under the printed I.M. 0.0357 — Table 4's ratios EI3/EI2 = 2.25, GJ/EI2 = 1.14 cannot
    produce the printed value at 30 deg."""
    m2, bent, _ = bending_torsion[8]
    m = bending_torsion_model(8)
    dz = []
    for deg in (15, 30, 45, 60, 65, 75, 90):
        r = solve_newton(twisted(m, bent, 8, np.radians(deg)), x0=bent.x, frames0=bent.frames, load_steps=6)
        assert r.success, (deg, r.message)
        dz.append(r.x[2, 4] / 10.0)
    assert max(abs(v) for v in dz) < DZ_BOUND, dz
    assert max(abs(v) for v in dz) > 0.5 * DZ_BOUND               # the bound is attained, not vacuous


THESIS_DR_STEPS_TWIST = 100_000     # section 3.6.3, "approximately 100.000 steps"


@pytest.mark.parametrize("mass", ["stiffness", pytest.param("lumped", marks=pytest.mark.slow)])
def test_363_dr_agrees_with_newton(bending_torsion, mass):
    """The twist stage by DR from the bent state reaches the Newton solution (8 elements). Very
    stiff axially (EA L^2 / EI ~ 1e6 per element): with lumped masses ~3e4 explicit steps (the
    thesis: ~1e5); the coupled mass needs at least 100x fewer than the thesis."""
    m2, bent, ref = bending_torsion[8]
    res = solve_dr(m2, x0=bent.x, frames0=bent.frames, max_steps=400_000, mass=mass)
    assert res.success, res.message
    if mass == "stiffness":
        assert res.iterations * 100 <= THESIS_DR_STEPS_TWIST, res.iterations
    assert np.abs(res.x - ref.x).max() < 1e-3


# ----------------------------------------------------------------------------- 3.6.4
ALPHA_RATIO = 163.5          # eq. 49
ALPHA_TOL = 0.1              # the printed ratio is rounded to 0.1
SHEAR_STRAIN_RATIO_TOL = 0.05


def alpha(section, L0):
    """alpha = 12 E I2 / (G AQ3 L0^2) = 12 EI2 / (GA3 L0^2)."""
    return 12 * section.EI2 / (section.GA3 * L0 ** 2)


def test_364_shear_deformability_alpha_ratio_and_shear_strains():
    """Eq. 49 and Fig. 24: the Table 6 section has alpha 163.5 times that of Table 2; on the same
    elastica (L0 = 10.725 m, chord 10 m) its transverse shear strains are larger by about that
    ratio (same bending moments and shear forces, 163.5 x softer in shear relative to bending)."""
    ratio = alpha(SECTION_T6, 10.725) / alpha(SECTION_T2, 10.725)
    assert abs(ratio - ALPHA_RATIO) < ALPHA_TOL
    shear = {}
    start = None
    for name, sec in (("elastica", SECTION_T2), ("shear", SECTION_T6)):
        m = clamped_arc_model(20, 10.725, section=sec)
        res = solve_newton(m) if start is None else solve_newton(m, x0=start.x, frames0=start.frames)
        start = res     # the shear case starts from the elastica (from the arc Newton finds another branch)
        assert res.success
        assert abs(midspan_height(res, 20) - H_ELASTICA) / H_ELASTICA < 0.01
        g = m.groups[0]
        shear[name] = np.abs(g.section_resultants(*m.element_states(res.x, res.frames, g))["strain"][2]).max()
    assert shear["shear"] > 100 * shear["elastica"]
    assert abs(shear["shear"] / shear["elastica"] / ratio - 1) < SHEAR_STRAIN_RATIO_TOL
