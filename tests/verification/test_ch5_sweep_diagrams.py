"""Thesis section 5.2 (eqs. 88-95, Figs. 38-41): the analytical design diagrams, from the shipped
configs (configs/sweep_fig38..41.yaml, sweep_eq95_min_slenderness.yaml) through the sweep engine.

The thesis prints these as figures only; the tests assert the statements of its text and the
closed-form identities, and print the numbers read off our diagrams.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from bendact_cli.design import utilisation as ut
from bendact_cli.design.sweep import run_sweep
from bendact_cli.spec.sweep import load_sweep_spec, resolve_sweep

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
RTOL_IDENTITY = 1e-12  # eq. 94 vs eq. 93 at omega = 0; eq. 95 equality


def _d(keys, values):
    return {round(float(k), 4): round(float(v), 3) for k, v in zip(keys, values)}


def _run(name):
    path = CONFIGS / f"sweep_{name}.yaml"
    spec, lines, _ = load_sweep_spec(path)
    return run_sweep(resolve_sweep(spec, lines, path))


def test_fig38_lower_slenderness_higher_utilisation_and_eq94_equals_eq93():
    """Fig. 38 (Psi = 0.33, E = 30 GPa, fu = 400 MPa): 'low values of the rod slenderness lead to higher
    utilisation ratios'; the crown value of eq. 93 is eq. 94."""
    res = _run("fig38")
    assert res.success
    u = res.gridded("utilisation")  # (theta0, lambda)
    assert np.all(np.diff(u, axis=1) < 0)
    assert np.all(np.diff(u, axis=0) > 0)
    theta = res.gridded("inflexion_angle")
    lam = res.gridded("rod_slenderness")
    np.testing.assert_allclose(u, ut.midspan_utilisation(theta, lam, 0.33, 400 / 30e3), rtol=RTOL_IDENTITY)
    # theta0 -> 0 tends to the Euler (pure axial) term 1/lambda^2
    np.testing.assert_allclose(res.gridded("axial_term")[0], 1 / lam[0] ** 2, rtol=1e-4)
    i = np.argmin(np.abs(theta[:, 0] - 0.1))
    print("\nFig. 38, theta0 = %.3f rad: U(lambda) = %s" % (theta[i, 0], _d(lam[0], u[i])))


def test_fig39_higher_shape_factor_lower_utilisation():
    """Fig. 39: 'high shape factors are more advantageous for keeping self-stresses low'."""
    res = _run("fig39")
    u = res.gridded("utilisation")  # (theta0, Psi, lambda)
    assert np.all(np.diff(u, axis=1) < 0)


def test_fig40_axial_share_in_unit_interval_and_decreasing_with_curvature():
    """Fig. 40: 'for low values of the cross-section rotation at the inflexion, the effect of axial forces is
    the most limiting; as the curvature of the rod increases, bending plays a more prominent part';
    'low values of rod slenderness lead to higher utilisation ratios due to axial forces'; at theta0 = 0.1
    'the effect of axial forces is low but cannot be fully neglected'."""
    res = _run("fig40")
    share = res.gridded("axial_share")  # (theta0, lambda)
    assert np.all((share >= 0) & (share <= 1))
    assert np.all(np.diff(share, axis=0) < 0)  # config range theta0 <= 1.5 rad < 1.985 rad (max of k/K)
    assert np.all(np.diff(share, axis=1) < 0)
    assert np.all(share[0] > 0.9)  # theta0 = 0.001: axial most limiting
    theta = res.gridded("inflexion_angle")[:, 0]
    lam = res.problem.axis("rod_slenderness").values
    at01 = np.array([np.interp(0.1, theta, share[:, j]) for j in range(lam.size)])
    print("\nFig. 40, axial share at theta0 = 0.1 rad:", _d(lam, at01))
    sel = (lam >= 1.0) & (lam <= 2.5)  # the practical slenderness range (Figs. 48, 79)
    # 'low' read as: bending dominates (share < 1/2); 'not negligible': more than 10 % of the utilisation
    assert np.all((at01[sel] > 0.10) & (at01[sel] < 0.5))


def test_fig41_higher_fu_over_E_lower_utilisation():
    """Fig. 41: 'the use of materials with a high ratio fu/E allows to keep activation stresses low'."""
    res = _run("fig41")
    u = res.gridded("utilisation")  # (theta0, fu/E, lambda)
    assert np.all(np.diff(u, axis=1) < 0)


def test_eq95_min_slenderness_satisfies_the_equality():
    """Eq. 95: lambda_min makes the crown utilisation exactly 0.3 (to 1e-12)."""
    res = _run("eq95_min_slenderness")
    lam = res.gridded("min_rod_slenderness")  # (theta0, Psi)
    theta = res.gridded("inflexion_angle")
    psi = res.gridded("shape_factor")
    np.testing.assert_allclose(ut.midspan_utilisation(theta, lam, psi, 400 / 30e3), 0.3, rtol=RTOL_IDENTITY)
    assert np.all(np.diff(lam, axis=0) > 0) and np.all(np.diff(lam, axis=1) < 0)
    i = np.argmin(np.abs(theta[:, 0] - 0.1))
    print("\nEq. 95 at theta0 = %.3f rad: lambda_min(Psi) =" % theta[i, 0], _d(psi[0], lam[i]))


@pytest.mark.parametrize(
    "name, figure",
    [
        ("fig38", "fig38_utilisation_vs_inflexion.png"),
        ("fig39", "fig39_utilisation_shape_factor.png"),
        ("fig40", "fig40_axial_share.png"),
        ("fig41", "fig41_utilisation_fu_over_E.png"),
        ("eq95_min_slenderness", "eq95_min_slenderness_vs_inflexion.png"),
    ],
)
def test_configs_write_the_thesis_named_figures(tmp_path, name, figure):
    res = CliRunner().invoke(app, ["sweep", str(CONFIGS / f"sweep_{name}.yaml"), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / figure).stat().st_size > 10_000


# =============================================================================== section 5.4 (numerical)
import yaml  # noqa: E402

from bendact_cli.design import sweep as sw  # noqa: E402

TABLES = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "thesis_tables.yaml"
if not TABLES.exists():  # the checkout may live elsewhere than /work/main
    TABLES = Path("/work/shared/reference/thesis_tables.yaml")

# Table 24 is a SOFiSTiK FE result found by trial and error on T1; our model is the planar
# Reissner-Simo rod with 8 elements per segment, pinned rigid struts and EI = 23.777 kN m^2
# (lambda = 1.476 rounds the thesis's 23.72): force ratios agree to the printed 3 digits.
TOL_T1_T0 = 0.004  # absolute, on T1/T0 (printed with 3 decimals)
TOL_T0_REL = 0.02  # relative, on T0 (rounded EI, FE model of the thesis)
TOL_SPAN = 0.01  # m, on the span a
TOL_SCALING = 1e-5  # exact similarity up to the Newton tolerance

SECTION54 = dict(rod_length=4.0, hm=0.4, hq_over_hm=0.75, rod_Di_over_De=0.9, rod_E=30e9, rod_fu=500e6,
                 cable_E=110e9, cable_fu=1570e6)


def _tied(axes, record, **fixed):
    problem = sw.SweepProblem(sw.TiedArchEvaluator(), tuple(sw.GridAxis(n, np.asarray(v, float)) for n, v in axes),
                              {**SECTION54, **fixed}, tuple(record))
    return sw.run_sweep(problem)


def test_fig47_force_ratio_against_table24():
    """Fig. 47 / Table 24: T1/T0, T0 and the span a at the six printed rise-to-span ratios."""
    table = yaml.safe_load(TABLES.read_text())["chapter5_efficiency"]["table24_activation"]
    res = _tied([("rise_to_span", table["f_over_a"])], ["force_ratio", "cable_force_outer", "span"],
                rod_slenderness=1.476, cable_to_rod_slenderness=15)
    assert res.success, res.message
    print("\nTable 24 vs ours: f/a, T1/T0 (thesis, ours), T0 kN (thesis, ours), a m (thesis, ours)")
    for i, fa in enumerate(table["f_over_a"]):
        print(f"  {fa:.4f}  {table['T1_over_T0'][i]:.3f} {res.values['force_ratio'][i]:.4f}   "
              f"{table['T0_kN'][i]:7.3f} {res.values['cable_force_outer'][i] / 1e3:7.3f}   "
              f"{table['a_m'][i]:.3f} {res.values['span'][i]:.4f}")
    np.testing.assert_allclose(res.values["force_ratio"], table["T1_over_T0"], atol=TOL_T1_T0)
    np.testing.assert_allclose(res.values["cable_force_outer"] / 1e3, table["T0_kN"], rtol=TOL_T0_REL)
    np.testing.assert_allclose(res.values["span"], table["a_m"], atol=TOL_SPAN)


def test_scalability_of_the_nondimensional_results():
    """Sections 4.2.3 / 5.4.1: with lambda, f/a and the proportions fixed, a 10 m arch is the 4 m arch scaled:
    same T1/T0 and activation stress ratio, T0 L^2 / EI unchanged."""
    rec = ["force_ratio", "activation_stress_ratio", "cable_force_outer", "rod_EI"]
    small = _tied([("rise_to_span", [0.05, 0.12])], rec, rod_slenderness=1.2, cable_to_rod_slenderness=10)
    big = _tied([("rise_to_span", [0.05, 0.12])], rec, rod_slenderness=1.2, cable_to_rod_slenderness=10,
                rod_length=10.0, hm=1.0)
    for q in ("force_ratio", "activation_stress_ratio"):
        np.testing.assert_allclose(big.values[q], small.values[q], rtol=TOL_SCALING)
    np.testing.assert_allclose(big.values["cable_force_outer"] * 10**2 / big.values["rod_EI"],
                               small.values["cable_force_outer"] * 4**2 / small.values["rod_EI"], rtol=TOL_SCALING)


def test_fig48_small_grid_trends():
    """Fig. 48 (3 x 3 version of the 20 x 40 grid): the activation stress grows with f/a and falls with the
    rod slenderness, so the diagram gives the minimum slenderness for a prescribed stress level."""
    res = _tied([("rod_slenderness", [0.5, 1.5, 2.5]), ("rise_to_span", [0.02, 0.1, 0.18])],
                ["activation_stress_ratio"], cable_to_rod_slenderness=15)
    s = res.gridded("activation_stress_ratio")
    print("\nFig. 48 activation stress ratio (rows lambda 0.5/1.5/2.5, cols f/a 0.02/0.10/0.18):\n", np.round(s, 3))
    assert res.success and np.all(np.diff(s, axis=0) < 0) and np.all(np.diff(s, axis=1) > 0)


def test_section544_sls_examples():
    """Section 5.4.4: at f/a = 0.10 and v = L/500, (b) lambda = 1.15 with lambda_c/lambda = 15 -- reproduced
    (crossing within TOL_LAMBDA_SLS); (a) lambda = 2 with lambda_c/lambda = 5 is NOT reproduced: our arch with
    the thick cables of lambda_c = 10 (d = 12 mm) is far stiffer (L/v ~ 1200 at lambda = 2), so we only check
    what the thesis says of (a): its cable stress after activation is below 10 % of fus."""
    TOL_LAMBDA_SLS = 0.15
    lam = np.linspace(0.8, 2.4, 17)
    res = _tied([("cable_to_rod_slenderness", [5, 15]), ("rod_slenderness", lam)],
                ["span_over_deflection", "cable_stress_ratio_activation_min"], rise_to_span=0.10)
    lv = res.gridded("span_over_deflection")
    assert np.all(np.diff(lv, axis=1) < 0)  # 'higher rod slenderness leads to larger deflections'
    assert np.all(lv[0] > lv[1])  # thicker cables (lower ratio) are stiffer
    lam_b = float(np.interp(-500.0, -lv[1], lam))
    lam_a = float(np.interp(-500.0, -lv[0], lam)) if lv[0].min() < 500 else float("nan")
    cable_a = float(np.interp(2.0, lam, res.gridded("cable_stress_ratio_activation_min")[0]))
    print(f"\nSection 5.4.4, L/500 at f/a = 0.10: ratio 15 -> lambda = {lam_b:.3f} (thesis 1.15); "
          f"ratio 5 -> L/v(lambda=2) = {np.interp(2.0, lam, lv[0]):.0f} (thesis 500), lambda at L/500 = {lam_a} "
          f"(> 2.4: outside the grid); cable stress at (a) = {cable_a:.3f} fus (thesis: below 10 %)")
    assert abs(lam_b - 1.15) < TOL_LAMBDA_SLS
    assert cable_a < 0.10


def test_fig48_point_whose_start_force_ends_on_the_unloaded_midspan_deviator(monkeypatch):
    """Fig. 48 grid point 737 (lambda = 2.379, f/a = 0.09282): the sweep's start force T_guess ends the
    force-controlled activation stage where the midspan deviator is unloaded between the collinear inner
    jacks -- its tip slides horizontally at zero stiffness, a singular tangent (smallest eigenvalue / max
    stiffness ~1e-14): the former ramp of the jacks to T_guess failed there (the only one of 800 points).
    Since the one-stage activation (both targets at full force from the sine start, T0 unknown) no path
    ends on that point. The point converges to the equilibrium its neighbours predict -- sigma ~ 1/lambda
    at fixed f/a (quadratic in 1/lambda through lambda = 2.137, 2.258, 2.5), cubic in f/a through the four
    neighbours -- and to the state reached by another route: the former two stages from the shallow start
    (jacks ramped to the T0 of f/a = 0.03, then the rise-to-span stage)."""
    from dataclasses import replace

    from bendact_cli.design.checks import rod_utilisation_at
    from bendact_cli.design.tied_arch import analyse_tied_arch

    lam, fa = np.linspace(0.2, 2.5, 20)[16:20], np.linspace(0.01, 0.2, 40)[15:20]
    res = _tied([("rod_slenderness", lam), ("rise_to_span", fa)], ["activation_stress_ratio", "force_ratio"],
                cable_to_rod_slenderness=15)
    assert res.success, res.message
    s = res.gridded("activation_stress_ratio")   # (lambda, f/a)
    j, i = 2, 2                                  # the point: lambda[2] = 2.379, f/a[2] = 0.09282
    others = [0, 1, 3]
    by_lambda = np.polyval(np.polyfit(1.0 / lam[others], s[others, j], 2), 1.0 / lam[i])
    by_rise = np.polyval(np.polyfit(fa[[0, 1, 3, 4]], s[i, [0, 1, 3, 4]], 3), fa[j])
    print(f"\nFig. 48 point 737: sigma/fu = {s[i, j]:.9f}; from the lambda neighbours {by_lambda:.9f}, "
          f"from the f/a neighbours {by_rise:.9f}")
    assert abs(by_lambda / s[i, j] - 1.0) < 1e-5
    assert abs(by_rise / s[i, j] - 1.0) < 1e-5
    # second route: the former two stages from the engine's shallow start (no start force given)
    import bendact_cli.design.tied_arch as ta

    monkeypatch.setattr(ta, "_one_stage_activation", lambda p: False)
    ev = sw.TiedArchEvaluator()
    point = {**SECTION54, "rod_slenderness": float(lam[i]), "rise_to_span": float(fa[j]),
             "cable_to_rod_slenderness": 15.0}
    mem = ev.members(point)
    params = replace(ev._params(mem, {**ev.DEFAULTS, **point}, float(fa[j]), mem["d"]), cable_forces=(0.0, 0.0))
    other = analyse_tied_arch(params, ())
    assert other.success, other.message
    sigma = rod_utilisation_at(other.activation, mem["A"], mem["W"], mem["fu"], "midspan")[0]
    assert abs(sigma / s[i, j] - 1.0) < 1e-6
    assert abs(other.cable_force_ratio / res.gridded("force_ratio")[i, j] - 1.0) < 1e-6


@pytest.mark.slow
def test_fig48_full_grid_from_config():
    """Fig. 48 on the thesis grid (20 x 40 = 800 points): every point converges and the 0.3 level exists."""
    res = _run("fig48")
    assert res.success
    s = res.gridded("activation_stress_ratio")
    assert s.min() < 0.3 < s.max()
    assert np.all(np.diff(s, axis=1) > 0)


@pytest.mark.slow
def test_fig51_53_regions():
    """Fig. 51: 'higher cable-rod slenderness ratios allow to select large slenderness rods ... lower ratios lead to
    oversized rod cross-sections'; Fig. 53: 'low values of the slenderness mean that activation is consuming a large
    part of the strength, and therefore the admissible region becomes also more limited'.
    Documented deviation: the thesis's 'larger values of the rise-to-span ratio correspond to a slenderness of 1.6'
    (instability of slender rods) is not reproduced: in our model the ULS case converges over the whole grid and
    the admissible f/a keeps growing up to lambda = 2.5 (printed).  The model is planar (out-of-plane buckling,
    the likely mode of a slender rod, is held) and symmetric under the symmetric load (no imperfection)."""
    res = _run("fig51_53")
    assert res.n_ok == res.status.size
    lam = res.problem.axis("rod_slenderness").values
    fa = res.problem.axis("rise_to_span").values
    cable_ok = res.limit_mask(["cable_stress_ratio_activation_min", "cable_stress_ratio_sls_max"]).reshape(res.problem.shape)
    lam_max = [lam[cable_ok[c].any(axis=1)].max() for c in range(2)]
    print(f"\nFig. 51: largest lambda with 10-70 % cable stress: ratio 5 -> {lam_max[0]:.2f}, ratio 15 -> {lam_max[1]:.2f}")
    assert lam_max[1] > lam_max[0]
    uls = res.gridded("uls_utilisation")  # (ratio, lambda, f/a)
    ok = np.nan_to_num(uls, nan=np.inf) <= 1.0
    fa_max = np.array([[fa[ok[c, j]].max() if ok[c, j].any() else 0.0 for j in range(lam.size)] for c in range(2)])
    print("Fig. 53: largest admissible f/a per lambda (ratio 15):", {round(float(a), 2): round(float(b), 3) for a, b in zip(lam, fa_max[1])},
          "(thesis: maximum at lambda = 1.6)")
    low = lam <= 1.6
    assert np.all(np.diff(fa_max[:, low], axis=1) >= 0)


@pytest.mark.slow
def test_fig54_member_sizes_of_the_section55_example():
    """Fig. 54 / section 5.5: 10 m rod, hm = 1 m, f/a <= 5 %, L/500, ratio 15 -> 'the maximum rod slenderness should
    be in the range of 1'; members CHS 190 x 9.5 mm and a 20 mm wire rope.  Eq. 91 with s = 2.5 m gives De = 305 mm
    at lambda = 1 (the thesis's 190 mm corresponds to lambda = 1.61), while its 20 mm cable is lambda_c = 15 at
    lambda = 1: we print our sizes next to the thesis's."""
    d54 = _run("fig54")
    feasible = d54.feasible.reshape(d54.problem.shape)[1]  # ratio 15
    lam54 = d54.problem.axis("rod_slenderness").values
    lam_ok = lam54[feasible.any(axis=1)]
    print("\nFig. 54: feasible lambda with ratio 15:", lam_ok)
    assert lam_ok.size > 0
    from bendact_cli.mechanics import sections as sec

    lam_max = float(lam_ok.max())
    chs = sec.chs_from_slenderness(lam_max, 0.9, 2.5, 500e6, 30e9)
    d = sec.cable_diameter_from_slenderness(15 * lam_max, 2.5, 1570e6, 110e9)
    print(f"  lambda_max = {lam_max:.3f}: CHS {chs.dims['De'] * 1e3:.0f} x {(chs.dims['De'] - chs.dims['Di']) * 500:.1f} mm, "
          f"cable d = {d * 1e3:.1f} mm (thesis: lambda ~ 1, CHS 190 x 9.5, d = 20 mm)")
    assert 0.7 <= lam_max <= 1.6


@pytest.mark.slow
def test_fig53_with_the_half_span_uls_pattern_has_an_interior_optimum():
    """Fig. 53 variant (configs/sweep_fig53_half_span.yaml): with the half-span ULS pattern as well, slender rods
    bend more and the stiffest ones snap through (lambda = 3, f/a >= 0.14), so the largest admissible f/a is
    reached at an intermediate slenderness, as the thesis describes (thesis: lambda = 1.6; ours printed)."""
    res = _run("fig53_half_span")
    lam = res.problem.axis("rod_slenderness").values
    fa = res.problem.axis("rise_to_span").values
    ok = res.feasible.reshape(res.problem.shape)
    fa_max = np.array([fa[ok[j]].max() if ok[j].any() else 0.0 for j in range(lam.size)])
    best = lam[np.argmax(fa_max)]
    print(f"\nFig. 53 (symmetric + half-span ULS): largest admissible f/a {fa_max.max():.3f} at lambda = {best:.2f} "
          f"(thesis 1.6); at lambda = 3: {fa_max[-1]:.3f}")
    assert lam[0] < best < lam[-1]
    assert fa_max[-1] < fa_max.max()
