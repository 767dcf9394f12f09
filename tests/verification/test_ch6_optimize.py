"""Thesis ch. 6 (genetic-algorithm design): the GA on analytic functions of five variables, the fitness
of the Table 28 d design against an independent `verify` run, the section 6.4 scaling rule, and (slow)
the GA's best on the ch. 6 problem against an exhaustive grid of its two dominant genes."""

from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from bendact_cli.design import optimize as op

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

# --------------------------------------------------------------- analytic test functions (fitness in [0, 1])
X_SPHERE = np.array([0.3, -0.6, 0.1, 0.75, -0.2])
ST_MIN = -2.903534  # Styblinski-Tang: minimum per variable; 2^5 local minima, the others at +2.7468


def _sphere(x):
    return float(np.sum((x - X_SPHERE) ** 2) / 20.0)  # on [-1, 1]^5


def _styblinski_tang(x):
    v = 0.5 * np.sum(x**4 - 16 * x**2 + 5 * x)
    return float((v + 39.16617 * 5) / (250 + 39.16617 * 5))  # on [-5, 5]^5, 0 at the global minimum


class _Analytic:
    def __init__(self, f, lo, hi):
        self.f, self.lower, self.upper = f, np.full(5, lo, float), np.full(5, hi, float)

    def evaluate(self, g):
        return {"fitness": self.f(np.asarray(g)), "status": "ok", "message": ""}


# budget: 300 generations of 25 (<= 7500 evaluations); tolerance: every variable within this share of its range
BUDGET_GENERATIONS = 300
TOL_SPHERE = 0.03  # seeds 0-4: 0.9-2.1 % (mutation re-draws genes uniformly: no fine local steps)
TOL_STYBLINSKI = 0.05  # multimodal: the point is to land in the global basin (the next minimum is 0.56 away)

CASES = [("sphere", _sphere, -1.0, 1.0, X_SPHERE, TOL_SPHERE),
         ("styblinski_tang", _styblinski_tang, -5.0, 5.0, np.full(5, ST_MIN), TOL_STYBLINSKI)]


def _ga_best(f, lo, hi, seed):
    prob = _Analytic(f, lo, hi)
    ev = op.PopulationEvaluator(prob)
    st = op.run_thesis_ga(prob, op.ThesisGA(25, 0.4), op.Termination(BUDGET_GENERATIONS, 100), seed, ev)
    g, i, rec = st.best()
    return st.populations[g][i], rec["fitness"], len(ev.cache)


@pytest.mark.parametrize("name, f, lo, hi, x_star, tol", CASES, ids=[c[0] for c in CASES])
def test_thesis_ga_finds_the_minimum_of_five_variable_functions(name, f, lo, hi, x_star, tol):
    x, fit, n_eval = _ga_best(f, lo, hi, seed=2)
    assert n_eval <= BUDGET_GENERATIONS * 25
    assert np.max(np.abs(x - x_star)) / (hi - lo) <= tol, (x, fit)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 3, 4])
@pytest.mark.parametrize("name, f, lo, hi, x_star, tol", CASES, ids=[c[0] for c in CASES])
def test_thesis_ga_analytic_functions_other_seeds(name, f, lo, hi, x_star, tol, seed):
    x, fit, _ = _ga_best(f, lo, hi, seed)
    assert np.max(np.abs(x - x_star)) / (hi - lo) <= tol, (x, fit)


# --------------------------------------------------------------- the ch. 6 problem
def _ch6_problem(**overrides):
    from bendact_cli.cli.sweep import build_verify_problem
    from bendact_cli.spec.optimize import load_optimize_spec, resolve_optimize

    path = CONFIGS / "optimize_ch6.yaml"
    spec, lines, raw, base_data, base_path = load_optimize_spec(path)
    if overrides:
        spec = spec.model_copy(update=overrides)
    return resolve_optimize(spec, lines, base_data, base_path, partial(build_verify_problem, spec_path=str(path)))


def _table28d_genome():
    """Table 28 d (hm/s, hq/hm, lambda_bar, Di/De, lambda_c/lambda_bar) as the config's genes (De for lambda_bar)."""
    lam, rho, s, fu_E = 1.891, 0.695, 1.0, 400 / 30000
    De = 4 * s * math.sqrt(fu_E) / (math.pi * lam * math.sqrt(1 + rho * rho))  # eq. 91 for a CHS
    return np.array([0.447, 0.697, De, rho, 7.26])


def test_table28d_fitness_agrees_with_an_independent_verify_run():
    """The record of the Table 28 d design equals `verify` on configs/verify_table28d.yaml (the same design
    written by hand: chs_slenderness section, cable ratio 7.26) and its fitness is eqs. 100-101 of those
    values; the thesis prints 0.0148 with its own Fa..Fd, ours gives 0.253 (deflections 1.2-1.9 x L/1200
    in our model; see the README)."""
    from bendact_cli.cli.verify import problem_from_spec
    from bendact_cli.design.verify import run_verify
    from bendact_cli.spec.loading import load_spec
    from bendact_cli.spec.verify import VerifySpec

    problem, _, _ = _ch6_problem()
    rec = problem.evaluate(_table28d_genome())
    assert rec["status"] == "ok"
    out = run_verify(problem_from_spec(load_spec(CONFIGS / "verify_table28d.yaml", VerifySpec)))
    checks = {c.name: c.value for c in out.checks}
    d = out.result.deflections
    rel = 1e-4  # two routes to the same members (De from eq. 91 vs chs_slenderness): Newton tolerance
    assert rec["rod_uls"] == pytest.approx(checks["rod_uls:uls_symmetric"], rel=rel)
    assert rec["rod_activation"] == pytest.approx(checks["rod_activation"], rel=rel)
    assert rec["cable_sls_max"] == pytest.approx(max(checks["cable_sls_max:sls_symmetric"],
                                                     checks["cable_sls_max:sls_half_span"]), rel=rel)
    assert rec["Dq_asym"] == pytest.approx(max(abs(d["sls_half_span"]["quarter_left"]),
                                               abs(d["sls_half_span"]["quarter_right"])), rel=rel)
    assert rec["Dm_sym"] == pytest.approx(d["sls_symmetric"]["midspan"], rel=rel)
    lim = 4.0 / 1200
    F = (0.4 * (1 - rec["rod_uls"]) ** 2 + 0.1 * ((0.10 - rec["cable_activation_min"]) / 0.10) ** 2
         + 0.25 * np.mean([min(1.0, max(0.0, rec[k] / lim - 1)) for k in ("Dq_sym", "Dm_sym", "Dq_asym", "Dm_asym")])
         + 0.25 * (rec["weight"] - problem.fitness.weight_min)
         / (problem.fitness.weight_max - problem.fitness.weight_min))
    assert rec["fitness"] == pytest.approx(F, rel=1e-12)
    assert rec["fitness"] == pytest.approx(0.253, abs=0.002)  # the number reported in the README
    # the weight: rod A L rho + cable area x activated cable length x 7850
    A = math.pi / 4 * (rec["De"] ** 2 - rec["Di"] ** 2)
    assert rec["weight"] == pytest.approx(A * 4.0 * 1900 + 7850 * math.pi / 4 * rec["d"] ** 2 * 4.19, rel=0.02)


def test_section_6_4_scaling_rule():
    """12 m rod with the non-dimensional optimum (lambda_bar = 1.891, lambda_c = 13.728): CHS 190 x 30 and a
    26 mm cable (thesis 6.4; Di/De = 130/190 = 0.684 for the printed tube); the scaled arch has the same
    f/a, force ratio, utilisations and deflection / L as the 4 m one (loads per developed length, width 10 % L)."""
    from dataclasses import replace

    problem, _, _ = _ch6_problem()
    rho = 130 / 190
    lam = 1.891
    genome4 = np.array([0.447, 0.697, 4 * 1.0 * math.sqrt(400 / 30000) / (math.pi * lam * math.sqrt(1 + rho**2)), rho,
                        13.728 / lam])
    mem4 = problem.members(genome4)
    p12 = replace(problem, material={**problem.material, "rod_length": 12.0, "deviator_positions": [3.0, 6.0, 9.0]})
    mem12 = p12.members(np.array([3 * 0.447, 0.697, 3 * genome4[2], rho, 13.728 / lam]))
    assert mem12["De"] == pytest.approx(0.190, abs=0.0025)          # printed CHS 190 (ours 192 mm)
    assert mem12["De"] - mem12["Di"] == pytest.approx(2 * 0.030, abs=0.002)   # 30 mm wall
    assert mem12["d"] == pytest.approx(0.026, abs=0.0005)           # printed 26 mm
    assert mem12["rod_slenderness"] == pytest.approx(lam, rel=1e-12)
    for k in ("De", "Di", "d", "hm", "hq"):
        assert mem12[k] == pytest.approx(3 * mem4[k], rel=1e-12)
    # the analysis scales: same shape and utilisations, deflections proportional to L
    base12 = dict(problem.base_data)
    base12["rod"] = {**base12["rod"], "length": 12.0}
    base12["deviators"] = {**base12["deviators"], "positions": [3.0, 6.0, 9.0]}
    p12 = replace(p12, base_data=base12)
    r4 = problem.evaluate(genome4)
    r12 = p12.evaluate(np.array([3 * 0.447, 0.697, 3 * genome4[2], rho, 13.728 / lam]))
    assert r4["status"] == r12["status"] == "ok"
    for k in ("rise_to_span", "rod_activation", "rod_uls", "cable_activation_min", "cable_uls"):
        assert r12[k] == pytest.approx(r4[k], rel=2e-4, abs=1e-6), k
    for k in ("Dq_sym", "Dm_sym", "Dq_asym", "Dm_asym"):
        assert r12[k] / 12.0 == pytest.approx(r4[k] / 4.0, rel=2e-4), k


@pytest.mark.slow
def test_ga_best_against_an_exhaustive_grid_of_the_two_dominant_genes():
    """A shortened GA run (population 25, 60 generations) on the ch. 6 problem, then a 13 x 13 grid of the
    two genes that dominate the fitness (hm and De) with the other three at the GA's values: no grid point
    is better than the GA's best by more than TOL."""
    TOL = 0.01
    problem, algorithm, _ = _ch6_problem()
    ev = op.PopulationEvaluator(problem, workers=2, chunk_size=2)
    try:
        st = op.run_thesis_ga(problem, algorithm, op.Termination(60, 100), 1, ev)
        g, i, best = st.best()
        x = st.populations[g][i]
        hm = np.linspace(problem.lower[0], problem.upper[0], 13)
        De = np.linspace(problem.lower[2], problem.upper[2], 13)
        grid = np.array([[a, x[1], b, x[3], x[4]] for a in hm for b in De])
        recs, _ = ev.evaluate(grid)
    finally:
        ev.close()
    fit = np.array([r["fitness"] for r in recs])
    assert best["fitness"] <= fit.min() + TOL, (best["fitness"], fit.min(), grid[np.argmin(fit)])


def test_critical_length_rule_keeps_the_trial_closest_to_the_target():
    """Thesis 6.2 replayed: trial forces T0 = c EI / lc^2, the one with f/a closest to 6 % kept. For the Table 28 d
    design with c = 1 and lc = 2, 3, 4 m the trials give f/a = 0.042, 0.018, 0.010 (f/a grows with T0): lc = 2 m
    is kept. (With c = pi^2, lc = pi sqrt(EI/T0), lc = 4 m already gives f/a = 0.112 and lc = 1 m does not converge:
    no trial is near 6 % for this design, see the README.)"""
    from bendact_cli.spec.optimize import ActivationSpec

    act = ActivationSpec(rule="critical_lengths", rise_to_span=0.06, critical_lengths=["3 m", "2 m", "4 m"],
                         force_factor=1.0)
    problem, _, _ = _ch6_problem(activation=act)
    g = _table28d_genome()
    rec = problem.evaluate(g)
    assert rec["status"] == "ok"
    EI = problem.build_problem(problem.spec_data(g)).params.EI
    assert rec["T0"] == pytest.approx(EI / 2.0**2, rel=1e-9)
    assert rec["rise_to_span"] == pytest.approx(0.0425, abs=0.001)


def test_a_dotted_path_gene_reaches_the_analysis():
    """A gene on a path of the base verify spec (activation.rise_to_span) overrides the activation rule's
    target: the design is activated to the gene's f/a, and best_verify-style spec data carries it."""
    from bendact_cli.spec.optimize import load_optimize_spec

    spec = load_optimize_spec(CONFIGS / "optimize_ch6.yaml")[0]
    genes = list(spec.genes) + [spec.genes[0].model_copy(update={"name": "activation.rise_to_span",
                                                                 "bounds": [0.04, 0.08]})]
    problem, _, _ = _ch6_problem(genes=genes)
    g = np.concatenate([_table28d_genome(), [0.045]])
    assert problem.spec_data(g)["activation"]["rise_to_span"] == 0.045
    rec = problem.evaluate(g)
    assert rec["status"] == "ok" and rec["rise_to_span"] == pytest.approx(0.045, abs=1e-9)
