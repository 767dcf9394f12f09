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
