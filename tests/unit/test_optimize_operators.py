"""Operators of the thesis GA (section 6.3), each on its own, and the fitness functions Fa..Fd (eqs. 100-101)."""

from __future__ import annotations

import numpy as np
import pytest

from bendact_cli.design import optimize as op
from bendact_cli.errors import SpecError

LOWER = np.array([0.0, -1.0, 10.0, 0.2, 5.0])
UPPER = np.array([1.0, 1.0, 20.0, 0.8, 15.0])


# ---------------------------------------------------------------- selection
def test_selection_probabilities_exact_on_a_small_population():
    p = op.selection_probabilities([0.2, 0.5, 0.9, 1.0])
    # 1 - f = 0.8, 0.5, 0.1, 0 -> / 1.4
    np.testing.assert_allclose(p, [0.8 / 1.4, 0.5 / 1.4, 0.1 / 1.4, 0.0], rtol=0, atol=1e-15)
    assert p.sum() == pytest.approx(1.0)


def test_selection_uniform_when_every_individual_failed():
    np.testing.assert_array_equal(op.selection_probabilities([1.0, 1.0, 1.0]), np.full(3, 1 / 3))


def test_selected_parent_frequencies_follow_the_probabilities():
    rng = np.random.default_rng(3)
    p = op.selection_probabilities([0.1, 0.4, 0.7, 0.95])
    pairs = op.select_parents(rng, p, 50_000)
    freq = np.bincount(pairs.ravel(), minlength=4) / pairs.size
    np.testing.assert_allclose(freq, p, atol=0.005)  # 100k draws: sigma < 0.0016


# ---------------------------------------------------------------- crossover
def test_one_point_crossover_swaps_tails_at_one_cut():
    rng = np.random.default_rng(0)
    a, b = np.arange(5.0), -np.arange(1.0, 6.0)
    cuts = set()
    for _ in range(200):
        c1, c2 = op.one_point_crossover(rng, a, b)
        c = int(np.argmax(c1 != a)) if np.any(c1 != a) else 5
        cuts.add(c)
        np.testing.assert_array_equal(c1, np.concatenate([a[:c], b[c:]]))
        np.testing.assert_array_equal(c2, np.concatenate([b[:c], a[c:]]))
        # genes are only exchanged, position by position
        np.testing.assert_array_equal(np.sort(np.stack([c1, c2]), axis=0), np.sort(np.stack([a, b]), axis=0))
    assert cuts == {1, 2, 3, 4}  # every inner cut point, never a plain copy


# ---------------------------------------------------------------- mutation
@pytest.mark.parametrize("probability", [0.0, 0.4, 1.0])
def test_mutation_rate_and_one_gene_within_bounds(probability):
    rng = np.random.default_rng(11)
    g = 0.5 * (LOWER + UPPER)
    n, mutated = 4000, 0
    genes_hit = np.zeros(5)
    for _ in range(n):
        m = op.mutate(rng, g, LOWER, UPPER, probability)
        changed = m != g
        assert changed.sum() <= 1
        assert np.all(m >= LOWER) and np.all(m <= UPPER)
        mutated += changed.any()
        genes_hit += changed
    assert mutated / n == pytest.approx(probability, abs=0.03)  # sigma = 0.0077 at p = 0.4
    if probability > 0:
        np.testing.assert_allclose(genes_hit / genes_hit.sum(), 0.2, atol=0.04)  # one gene chosen uniformly


# ---------------------------------------------------------------- Sobol initial population
def test_sobol_population_inside_bounds_and_spread():
    rng = op.generation_rng(5, 0)
    pop = op.sobol_population(64, LOWER, UPPER, rng)
    assert pop.shape == (64, 5)
    assert np.all(pop >= LOWER) and np.all(pop <= UPPER)
    # low discrepancy: every half of every gene range holds 32 +- 4 of the 64 points (random: +-4 at 1 sigma)
    u = (pop - LOWER) / (UPPER - LOWER)
    counts = (u < 0.5).sum(axis=0)
    assert np.all(np.abs(counts - 32) <= 2)


def test_generation_streams_are_reproducible_and_independent():
    a = op.generation_rng(1, 3).random(4)
    np.testing.assert_array_equal(a, op.generation_rng(1, 3).random(4))
    assert not np.array_equal(a, op.generation_rng(1, 4).random(4))
    assert not np.array_equal(a, op.generation_rng(2, 3).random(4))


# ---------------------------------------------------------------- elitism and the whole step
def test_next_population_keeps_the_best_unaltered():
    ga = op.ThesisGA(pop_size=10, mutation_probability=1.0)
    rng = np.random.default_rng(2)
    genomes = op.sobol_population(10, LOWER, UPPER, rng)
    fit = rng.random(10)
    nxt = ga.next_population(rng, genomes, fit, LOWER, UPPER)
    assert nxt.shape == genomes.shape
    np.testing.assert_array_equal(nxt[0], genomes[np.argmin(fit)])
    assert np.all(nxt >= LOWER) and np.all(nxt <= UPPER)


class _Quadratic:
    """A stand-in problem for run_thesis_ga: fitness = mean squared distance to a point (scaled to [0, 1))."""

    def __init__(self, target):
        self.target = np.asarray(target, float)
        self.lower, self.upper = LOWER, UPPER
        self.calls = 0

    def evaluate(self, g):
        self.calls += 1
        u = (np.asarray(g) - LOWER) / (UPPER - LOWER) - (self.target - LOWER) / (UPPER - LOWER)
        return {"fitness": float(np.mean(u * u)), "status": "ok", "message": ""}


def test_best_fitness_never_gets_worse_and_no_genome_is_evaluated_twice():
    prob = _Quadratic([0.3, 0.1, 12.0, 0.5, 9.0])
    ev = op.PopulationEvaluator(prob, workers=1, chunk_size=3)
    state = op.run_thesis_ga(prob, op.ThesisGA(8, 0.4), op.Termination(40, 100), 4, ev)
    best = [min(r["fitness"] for r in recs) for recs in state.records]
    assert all(b1 <= b0 for b0, b1 in zip(best, best[1:]))
    assert state.status == "max_generations" and state.n_generations == 40
    n_distinct = len({op.genome_key(g) for pop in state.populations for g in pop})
    assert prob.calls == n_distinct < 40 * 8  # elites and duplicates come from the cache


def test_stall_termination_status():
    t = op.Termination(max_generations=50, stall_generations=3)
    assert t.status(10, 2) is None
    assert t.status(10, 3) == "converged"
    assert t.status(50, 0) == "max_generations"


@pytest.mark.parametrize("kwargs, key", [({"pop_size": 1}, "algorithm.population"),
                                         ({"mutation_probability": 1.5}, "algorithm.mutation_probability"),
                                         ({"pop_size": 4, "elitism": 4}, "algorithm.elitism")])
def test_bad_algorithm_parameters_name_the_key(kwargs, key):
    with pytest.raises(SpecError) as exc:
        op.ThesisGA(**kwargs)
    assert exc.value.key == key


# ---------------------------------------------------------------- fitness functions (shapes)
def test_fa_best_just_below_one_worst_above():
    R = np.array([0.0, 0.5, 0.9, 0.99, 1.0, 1.0001, 2.0, np.nan])
    F = op.fa(R)
    np.testing.assert_allclose(F[:5], (1 - R[:5]) ** 2)
    assert np.all(np.diff(F[:5]) < 0)           # decreasing towards R = 1
    assert F[4] == 0.0 and np.all(F[5:] == 1.0)  # exceeding the resistance (or no result) is the worst


def test_fb_zero_inside_the_cable_window_and_growing_outside():
    assert op.fb(0.10, 0.70) == 0.0 and op.fb(0.3, 0.5) == 0.0
    low = op.fb(np.array([0.09, 0.07, 0.05, 0.0]), 0.5)
    np.testing.assert_allclose(low, [0.01, 0.09, 0.25, 1.0])
    high = op.fb(0.2, np.array([0.73, 0.85, 1.0, 1.3]))
    np.testing.assert_allclose(high, [0.01, 0.25, 1.0, 1.0])
    assert op.fb(0.05, 0.85) == pytest.approx(0.5)  # both sides add
    assert op.fb(np.nan, 0.5) == 1.0


def test_fc_zero_up_to_the_deflection_limit_then_linear():
    D = np.array([0.0, 0.5, 1.0, 1.25, 2.0, 5.0])
    np.testing.assert_allclose(op.fc(D), [0, 0, 0, 0.25, 1, 1])


def test_fd_linear_between_lightest_and_heaviest():
    np.testing.assert_allclose(op.fd([2.0, 4.0, 12.0, 1.0, 20.0], 2.0, 12.0), [0, 0.2, 1, 0, 1])


def test_weighted_fitness_eqs_100_101():
    rec = {"rod_uls": 0.9, "cable_activation_min": 0.05, "cable_sls_max": 0.5, "deflection_limit": 1.0,
           "Dq_sym": 0.5, "Dm_sym": 1.5, "Dq_asym": 2.5, "Dm_asym": 1.0, "weight": 7.0}
    s = op.FitnessSettings(weight_min=2.0, weight_max=12.0)
    F = op.weighted_fitness(rec, s)
    assert F["Fa"] == pytest.approx(0.01)
    assert F["Fb"] == pytest.approx(0.25)
    assert F["Fc"] == pytest.approx((0 + 0.5 + 1 + 0) / 4)
    assert F["Fd"] == pytest.approx(0.5)
    assert F["fitness"] == pytest.approx(0.4 * 0.01 + 0.1 * 0.25 + 0.25 * 0.375 + 0.25 * 0.5)
    # weights are normalised: doubling all of them changes nothing
    s2 = op.FitnessSettings({"R_ULS": 0.8, "C_FF_SLS": 0.2, "D_SLS": 0.5, "W": 0.5}, weight_min=2.0, weight_max=12.0)
    assert op.weighted_fitness(rec, s2)["fitness"] == pytest.approx(F["fitness"])
    with pytest.raises(SpecError):
        op.FitnessSettings({"R_ULS": 0.0, "C_FF_SLS": 0.0, "D_SLS": 0.0, "W": 0.0})


def test_scalar_fitness_terms_are_the_array_forms_bit_for_bit():
    # weighted_fitness uses scalar forms of fa..fd: the same floats as the vectorised ones on every
    # kind of value (inside / outside the ranges, the boundaries, signed zeros, NaN, inf)
    rng = np.random.default_rng(11)
    special = [0.0, -0.0, 1.0, 2.0, 0.1, 0.7, 1.0 + 1e-16, 1 - 1e-16, np.nan, np.inf, -np.inf, -1.0]
    xs = np.concatenate([rng.uniform(-0.5, 2.5, 400), special])
    ys = rng.permutation(xs)
    same = lambda a, b: (np.isnan(a) and np.isnan(b)) or (a == b and np.signbit(a) == np.signbit(b))  # noqa: E731
    for x, y in zip(xs, ys):
        assert same(op._fa1(float(x)), float(op.fa(x)))
        assert same(op._fb1(float(x), float(y), 0.1, 0.7), float(op.fb(x, y, 0.1, 0.7)))
        assert same(op._fc1(float(x)), float(op.fc(x)))
        assert same(op._fd1(float(x), 0.2, 1.7), float(op.fd(x, 0.2, 1.7)))
        assert same(op._fd1(float(x), 1.0, 1.0), float(op.fd(x, 1.0, 1.0)))


def test_spec_copy_is_deepcopy():
    import copy

    shared = [1.0, 2.0]
    for data in ({"a": {"b": [1, "2 m", None, True, 3.5]}, "b": []},
                 {"a": shared, "b": shared},             # a YAML alias: kept shared, as deepcopy does
                 {"a": (1, 2), "b": np.float64(2.0)}):    # other types: deepcopy
        out, ref = op._copy_tree(data), copy.deepcopy(data)
        assert out == ref and out is not data
        assert (out["a"] is out["b"]) == (ref["a"] is ref["b"])
    d = {"a": {"b": [1.0]}}
    out = op._copy_tree(d)
    out["a"]["b"][0] = 2.0
    assert d["a"]["b"][0] == 1.0
