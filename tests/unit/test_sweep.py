"""Sweep engine (design/sweep.py): grid order, ranges, evaluation, determinism, failures, resume."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from bendact_cli.design import sweep as sw
from bendact_cli.design import utilisation as ut
from bendact_cli.errors import ConvergenceError, DesignError, SpecError
from bendact_cli.io.writers import csv_text
from bendact_cli.spec.sweep import ParameterSpec, resolve_values


def _problem(theta=(0.05, 0.1, 0.2), lam=(0.5, 1.0, 2.0, 3.0), chunk_size=None, limits=None, **fixed):
    fixed = {"shape_factor": 0.33, "fu_over_E": 400 / 30e3, **fixed}
    return sw.SweepProblem(
        evaluator=sw.AnalyticalEvaluator(),
        axes=(sw.GridAxis("inflexion_angle", np.asarray(theta, float), "rad"),
              sw.GridAxis("rod_slenderness", np.asarray(lam, float), "-")),
        fixed=fixed,
        record=("utilisation", "axial_share", "min_rod_slenderness"),
        limits=limits or {},
        chunk_size=chunk_size,
    )


# ---------------------------------------------------------------- ranges


def test_ranges_lists_linear_log_and_units():
    assert resolve_values(ParameterSpec(name="a", values=[3, 2, 1]), "dimensionless").tolist() == [3, 2, 1]
    np.testing.assert_allclose(resolve_values(ParameterSpec(name="a", start=0.2, stop=2.5, num=20), None),
                               np.linspace(0.2, 2.5, 20))
    np.testing.assert_allclose(resolve_values(ParameterSpec(name="a", start=1e-3, stop=1, num=4, scale="log"), None),
                               [1e-3, 1e-2, 1e-1, 1])
    np.testing.assert_allclose(resolve_values(ParameterSpec(name="a", values=["10 deg", "20 deg"]), "angle"),
                               np.radians([10, 20]))
    assert resolve_values(ParameterSpec(name="a", start=1, stop=1, num=1), None).tolist() == [1.0]


@pytest.mark.parametrize(
    "p, dim, match",
    [
        (ParameterSpec(name="a", values=[]), None, "empty"),
        (ParameterSpec(name="a", values=[1, 3, 2]), None, "monotonic"),
        (ParameterSpec(name="a", values=[1, 1]), None, "monotonic"),
        (ParameterSpec(name="a", start=0, stop=1, num=3, scale="log"), None, "log"),
        (ParameterSpec(name="a", start=2, stop=2, num=3), None, "empty range"),
        (ParameterSpec(name="a", values=["3 m"]), "angle", "expected an angle"),
    ],
)
def test_bad_ranges(p, dim, match):
    with pytest.raises(ValueError, match=match):
        resolve_values(p, dim)


def test_parameter_spec_forms_are_exclusive():
    with pytest.raises(ValueError):
        ParameterSpec(name="a", values=[1], start=0, stop=1, num=2)
    with pytest.raises(ValueError):
        ParameterSpec(name="a", start=0, num=2)
    with pytest.raises(ValueError):
        ParameterSpec(name="a")


# ---------------------------------------------------------------- evaluation


def test_grid_is_c_ordered_and_values_match_closed_form():
    problem = _problem()
    res = sw.run_sweep(problem)
    assert problem.shape == (3, 4) and res.status.size == 12
    theta = res.gridded("inflexion_angle")
    lam = res.gridded("rod_slenderness")
    assert np.all(theta[:, 0] == [0.05, 0.1, 0.2]) and np.all(lam[0] == [0.5, 1.0, 2.0, 3.0])
    expected = ut.semiwave_utilisation(theta, lam, 0.33, 400 / 30e3).total
    np.testing.assert_array_equal(res.gridded("utilisation"), expected)
    assert res.success and res.n_failed == 0
    np.testing.assert_allclose(res.gridded("min_rod_slenderness")[:, 0],
                               ut.min_rod_slenderness(theta[:, 0], 0.33, 400 / 30e3))


def test_results_identical_for_any_number_of_workers_and_chunking_is_worker_independent():
    theta = np.linspace(0.01, 1.0, 37)
    lam = np.linspace(0.3, 3.0, 11)
    one = sw.run_sweep(_problem(theta, lam, chunk_size=13), workers=1)
    two = sw.run_sweep(_problem(theta, lam, chunk_size=13), workers=2)
    for q in one.values:
        np.testing.assert_array_equal(one.values[q], two.values[q])
    np.testing.assert_array_equal(one.status, two.status)


def test_failed_points_are_recorded_and_do_not_stop_the_sweep():
    # theta0 = 3.5 rad > pi is not an inflexional elastica: that row fails, the others are computed
    res = sw.run_sweep(_problem(theta=(0.1, 3.5, 0.3), chunk_size=5), workers=1)
    status = res.gridded("utilisation")  # noqa: F841 (shape check below)
    failed = res.status.reshape(res.problem.shape)
    assert np.all(failed[1] == sw.STATUS_INFEASIBLE)
    assert np.all(failed[[0, 2]] == sw.STATUS_OK)
    assert "inflexion_angle" in res.message.reshape(3, 4)[1, 0]
    assert np.all(np.isnan(res.gridded("utilisation")[1]))
    assert res.n_failed == 4 and not res.success


class _FlakyEvaluator(sw.Evaluator):
    """Point-wise evaluator failing in the three ways an engine can."""

    kind = "test"
    parameters = {"x": sw.ParameterInfo("x", "dimensionless", "-")}
    quantities = {"y": sw.QuantityInfo("y", "dimensionless", "-")}

    def evaluate_point(self, point, record):
        x = point["x"]
        if x == 1:
            raise ConvergenceError("no convergence after 50 iterations")
        if x == 2:
            raise DesignError("no feasible activation", key="T1")
        if x == 3:
            raise ZeroDivisionError("division by zero")
        return {"y": x**2}


def test_statuses_of_failures():
    problem = sw.SweepProblem(_FlakyEvaluator(), (sw.GridAxis("x", np.arange(5.0)),), record=("y",))
    res = sw.run_sweep(problem)
    assert res.status.tolist() == ["ok", "not_converged", "infeasible", "error", "ok"]
    assert res.message[2] == "T1: no feasible activation"
    assert res.values["y"][4] == 16 and np.isnan(res.values["y"][1])


def test_resume_skips_known_points_and_reproduces_the_table():
    problem = _problem(chunk_size=4)
    full = sw.run_sweep(problem)
    text = csv_text(full.columns())
    rows = list(csv.reader(io.StringIO(text)))
    header, body = rows[0], rows[1:7]  # pretend the first 6 points were done
    columns = {h: [r[j] for r in body] for j, h in enumerate(header)}
    known = sw.known_from_columns(problem, columns)
    calls = []
    resumed = sw.run_sweep(problem, known=known, progress=lambda d, t, idx, c: calls.append(idx.copy()))
    assert np.sum(~resumed.evaluated) == 6
    assert np.concatenate(calls).tolist() == list(range(6, 12))
    for q in full.values:
        np.testing.assert_allclose(resumed.values[q], full.values[q], rtol=1e-9)


def test_resume_requires_matching_columns():
    problem = _problem()
    with pytest.raises(DesignError, match="rerun without --resume"):
        sw.known_from_columns(problem, {"inflexion_angle [deg]": ["1"], "status": ["ok"]})


def test_large_grid_needs_confirmation():
    axes = tuple(sw.GridAxis(n, np.linspace(0.1, 1, 101)) for n in ("inflexion_angle", "rod_slenderness",
                                                                     "shape_factor"))
    problem = sw.SweepProblem(sw.AnalyticalEvaluator(), axes, record=("utilisation",))
    assert problem.n_points > sw.MAX_POINTS_WITHOUT_CONFIRMATION
    with pytest.raises(DesignError, match="--yes"):
        sw.run_sweep(problem)


def test_limits_and_feasible_mask():
    lim = sw.Limit("utilisation", max=1.0)
    res = sw.run_sweep(_problem(limits={"utilisation": lim}))
    np.testing.assert_array_equal(res.feasible, res.values["utilisation"] <= 1.0)
    assert 0 < res.feasible.sum() < res.feasible.size
    assert sw.Limit("q", min=1.0).holds(np.array([np.nan, 0.5, 2.0])).tolist() == [False, False, True]


def test_columns_carry_units_and_status():
    res = sw.run_sweep(_problem(limits={"utilisation": sw.Limit("utilisation", max=0.3)}))
    cols = res.columns()
    assert list(cols)[:3] == ["point", "inflexion_angle [rad]", "rod_slenderness [-]"]
    assert "utilisation [-]" in cols and "feasible" in cols and list(cols)[-2:] == ["status", "message"]


def test_analytical_validation_of_inputs():
    ev = sw.AnalyticalEvaluator()
    with pytest.raises(SpecError, match="inflexion_angle"):
        ev.validate({"rod_slenderness"}, ["utilisation"])
    with pytest.raises(SpecError, match="rod_slenderness"):
        ev.validate({"inflexion_angle"}, ["utilisation"])
    ev.validate({"inflexion_angle"}, ["min_rod_slenderness"])  # eq. 95 needs no slenderness
    with pytest.raises(SpecError, match="not both"):
        ev.validate({"inflexion_angle", "rod_slenderness", "fu_over_E", "E", "fu"}, ["utilisation"])


def test_material_given_as_E_and_fu_equals_ratio():
    a = sw.run_sweep(_problem())
    b = sw.run_sweep(sw.SweepProblem(a.problem.evaluator, a.problem.axes,
                                     {"shape_factor": 0.33, "E": 30e9, "fu": 400e6}, a.problem.record))
    np.testing.assert_allclose(a.values["utilisation"], b.values["utilisation"], rtol=1e-14)


def test_dotted_paths():
    assert sw.parse_path("deviators.lengths[1]") == ["deviators", "lengths", 1]
    base = {"a": {"b": [1, 2]}, "c": 3}
    out = sw.set_path(base, "a.b[1]", 5.0)
    assert out == {"a": {"b": [1, 5.0]}, "c": 3} and base["a"]["b"][1] == 2  # a copy
    assert sw.set_path(base, "d.e", 1.0)["d"] == {"e": 1.0}
    with pytest.raises(KeyError):
        sw.set_path(base, "a.b[4]", 1.0)
    with pytest.raises(ValueError):
        sw.parse_path("a..b")


def test_tied_arch_point_with_an_unstable_uls_case_keeps_its_activation_values():
    """lambda = 3, f/a = 0.15 on the 4 m arch of section 5.4: the ULS load reaches a critical point before
    100 %: status not_converged, the activation quantities are still recorded. (ULS factor 1.25: at the
    default 1.35 the f/a = 0.05 point also passes its antisymmetric bifurcation, at 0.948 of the load, and
    the stability monitor rightly stops it too; the engine used to report the unstable symmetric state.)"""
    fixed = dict(rod_length=4.0, hm=0.4, hq_over_hm=0.75, rod_Di_over_De=0.9, rod_E=30e9, rod_fu=500e6,
                 cable_to_rod_slenderness=15, rod_slenderness=3.0, uls_factor=1.25)
    problem = sw.SweepProblem(sw.TiedArchEvaluator(), (sw.GridAxis("rise_to_span", np.array([0.05, 0.15])),), fixed,
                              ("uls_utilisation", "activation_stress_ratio"))
    res = sw.run_sweep(problem)
    assert res.status.tolist() == [sw.STATUS_OK, sw.STATUS_NOT_CONVERGED]
    assert "uls_symmetric" in res.message[1]
    assert np.isnan(res.values["uls_utilisation"][1]) and res.values["activation_stress_ratio"][1] > 0


def test_tied_arch_members_follow_eqs_91_97():
    """The scalability mapping: CHS De/Di from lambda (eq. 91) and the cable diameter from lambda_c (eq. 97)."""
    ev = sw.TiedArchEvaluator()
    m = ev.members({"rod_length": 12.0, "rod_slenderness": 1.891, "rod_Di_over_De": 0.684, "rod_E": 30e9,
                    "rod_fu": 400e6, "cable_slenderness": 13.728, "rise_to_span": 0.06})
    # thesis section 6.5: CHS 190 x 30 mm and a 26 mm cable for a 12 m rod (s = 3 m)
    assert m["De"] == pytest.approx(0.1925, abs=5e-4) and m["d"] == pytest.approx(0.0261, abs=2e-4)
    lam = m["s"] / np.pi * np.sqrt(m["A"] / m["I"]) * np.sqrt(m["fu"] / m["E"])
    assert lam == pytest.approx(1.891, rel=1e-12)


def test_tied_arch_shape_factor_and_material_ratio_parameters():
    ev = sw.TiedArchEvaluator()
    base = {"rod_slenderness": 1.2, "rise_to_span": 0.05, "cable_to_rod_slenderness": 10}
    a = ev.members({**base, "rod_Di_over_De": 0.9, "rod_fu": 500e6})
    b = ev.members({**base, "shape_factor": (1 + 0.9**2) / 4, "fu_over_E": 500e6 / 30e9})
    for key in ("De", "Di", "A", "I", "d", "fu"):
        assert a[key] == pytest.approx(b[key], rel=1e-12)
    with pytest.raises(DesignError, match="Psi"):
        ev.members({**base, "shape_factor": 0.6})
    with pytest.raises(SpecError, match="not both"):
        ev.validate({"rod_slenderness", "rise_to_span", "cable_diameter", "shape_factor", "rod_Di_over_De"}, [])
    with pytest.raises(SpecError, match="exactly one cable size"):
        ev.validate({"rod_slenderness", "rise_to_span"}, [])
