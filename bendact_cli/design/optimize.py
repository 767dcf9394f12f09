"""Genetic-algorithm design of bending-active tied arches (thesis ch. 6) and a Pareto front beside it.

Pure engine (no files, no printing).  Following pymoo's shape, three things are kept apart:

* the **problem** -- :class:`DesignProblem`: the genes (bounds), how a genome becomes a ``verify``
  spec (derived parameters through the sweep's mapping, or dotted spec paths), the analysis of one
  design (``design.verify.run_verify``: activation + EN 1991-2 load cases + checks), the fitness
  (eqs. 100-101) and, for NSGA-II, objectives and constraints;
* the **algorithm** -- :class:`ThesisGA` (section 6.3: Sobol initial population, proportional
  selection on 1 - fitness, one-point crossover, mutation of one random gene, elitism of the best)
  or pymoo's NSGA-II (:func:`run_nsga2`);
* the **termination** -- :class:`Termination` (best unimproved for ``stall_generations`` or
  ``max_generations`` reached).

Determinism.  Generation g draws from its own ``numpy.random.Generator`` built from
``SeedSequence(seed, spawn_key=(g,))``, and the analysis of a genome is deterministic (one BLAS
thread), so the same seed gives the same run bit for bit for any number of workers, and a run
resumed from the checkpoint of generation g continues exactly as the uninterrupted one.
Evaluations go through :class:`PopulationEvaluator`: genomes not yet in its cache are evaluated in
chunks of fixed size (in-process or in a process pool) and the records are put back by index, so
no genome is analysed twice (elites, duplicates of crossover).

Fitness (our definition; the thesis draws Fa..Fd in Fig. 59 only).  Every F is in [0, 1], 0 best:

* ``Fa(R) = (1 - R)^2`` for the rod utilisation at ULS ``0 <= R <= 1`` (a rod used near but below
  its resistance is best), ``Fa = 1`` for ``R > 1`` (the rod fails);
* ``Fb(C_FF, C_SLS) = min(1, ((c_min - C_FF)+ / c_min)^2 + ((C_SLS - c_max)+ / (1 - c_max))^2)``:
  zero inside the cable window (at least ``c_min`` = 10 % of the breaking force after activation,
  at most ``c_max`` = 70 % at SLS), growing quadratically outside;
* ``Fc(D) = min(1, (D - 1)+)`` per non-dimensional deflection ``D = |w| / (L / 1200)`` (zero up to
  the limit, 1 at twice the limit); ``Fc(D_SLS)`` = the weighted mean over Dq,sym, Dm,sym, Dq,asym,
  Dm,asym (eq. 101; Dq the larger of the two quarter points);
* ``Fd(W) = clip((W - W_min) / (W_max - W_min), 0, 1)`` with W the weight of rod and cables
  (activated cable lengths) and W_min, W_max the lightest and heaviest corner of the gene box
  (flat-layout cable lengths);
* ``fitness = sum w_i F_i / sum w_i`` with the weights of eq. 100 (0.4, 0.1, 0.25, 0.25).

A failed individual (infeasible geometry or target, a Newton solve that does not converge, a
numerical error) gets the **penalty fitness 1** (the worst possible score: its selection
probability ``1 - fitness`` is zero), its status and message are recorded, and the run goes on.
"""

from __future__ import annotations

import copy
import itertools
import math
import pickle
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from bendact_cli.design.sweep import (TiedArchEvaluator, parse_path, set_blas_threads, set_path,
                                      set_path_in_place)
from bendact_cli.errors import EXIT_NOT_CONVERGED, BendactError, DesignError, SpecError

__all__ = [
    "Gene", "DERIVED_GENES", "FitnessSettings", "ActivationRule", "DesignProblem", "PopulationEvaluator",
    "ThesisGA", "Termination", "GAState", "run_thesis_ga", "run_nsga2", "fa", "fb", "fc", "fd",
    "weighted_fitness", "sobol_population", "selection_probabilities", "select_parents",
    "one_point_crossover", "mutate", "generation_rng", "PENALTY_FITNESS", "RECORD_FIELDS",
]

PENALTY_FITNESS = 1.0

STATUS_OK = "ok"
STATUS_INFEASIBLE = "infeasible"
STATUS_NOT_CONVERGED = "not_converged"
STATUS_ERROR = "error"

# derived genes (thesis Table 26) -> dimension; mapped to members by the sweep's tied-arch mapping
DERIVED_GENES = {
    "hm": "length",                       # midspan deviator length [m]
    "hq_over_hm": "dimensionless",        # quarter / midspan deviator length
    "De": "length",                       # rod CHS outer diameter [m] (or rod_slenderness)
    "rod_slenderness": "dimensionless",   # lambda_bar (eq. 91) of the segment s = L/4
    "Di_over_De": "dimensionless",        # CHS inner / outer diameter
    "cable_to_rod_slenderness": "dimensionless",   # lambda_c / lambda_bar (eq. 97)
}

# every numeric field of an evaluation record (units in RECORD_UNITS)
RECORD_FIELDS = (
    "hm", "hq", "De", "Di", "d", "rod_slenderness", "Di_over_De", "cable_to_rod_slenderness",
    "T0", "rise_to_span", "rod_activation", "cable_activation_min", "cable_activation_max", "cable_sls_max",
    "rod_uls", "cable_uls", "Dq_sym", "Dm_sym", "Dq_asym", "Dm_asym", "deflection_limit", "deflection_max_ratio",
    "weight", "Fa", "Fb", "Fc", "Fd", "fitness", "checks_passed",
)
RECORD_UNITS = {"hm": "m", "hq": "m", "De": "m", "Di": "m", "d": "m", "T0": "N", "Dq_sym": "m", "Dm_sym": "m",
                "Dq_asym": "m", "Dm_asym": "m", "deflection_limit": "m", "weight": "kg"}


# ====================================================================== fitness functions
def fa(R) -> np.ndarray:
    """Fa of the rod ULS utilisation R (array): (1 - R)^2 on [0, 1], 1 above 1 (and for NaN)."""
    R = np.asarray(R, float)
    out = np.where(R <= 1.0, (1.0 - np.clip(R, 0.0, 1.0)) ** 2, 1.0)
    return np.where(np.isfinite(R), out, 1.0)


def fb(C_ff, C_sls, c_min: float = 0.10, c_max: float = 0.70) -> np.ndarray:
    """Fb of the cable utilisations after activation (smallest, C_ff) and at SLS (largest, C_sls)."""
    C_ff, C_sls = np.asarray(C_ff, float), np.asarray(C_sls, float)
    low = np.maximum(c_min - C_ff, 0.0) / c_min
    high = np.maximum(C_sls - c_max, 0.0) / (1.0 - c_max)
    out = np.minimum(1.0, low**2 + high**2)
    return np.where(np.isfinite(C_ff) & np.isfinite(C_sls), out, 1.0)


def fc(D) -> np.ndarray:
    """Fc of a non-dimensional deflection D = |w| / limit: 0 up to 1, then linear to 1 at D = 2."""
    D = np.asarray(D, float)
    return np.where(np.isfinite(D), np.clip(D - 1.0, 0.0, 1.0), 1.0)


def fd(W, W_min: float, W_max: float) -> np.ndarray:
    """Fd of the weight W [kg]: (W - W_min) / (W_max - W_min) clipped to [0, 1]."""
    W = np.asarray(W, float)
    span = W_max - W_min
    out = np.clip((W - W_min) / span, 0.0, 1.0) if span > 0 else np.clip(W / W_max, 0.0, 1.0)
    return np.where(np.isfinite(W), out, 1.0)


@dataclass(frozen=True)
class FitnessSettings:
    """Weights of eq. 100 (``R_ULS``, ``C_FF_SLS``, ``D_SLS``, ``W``) and eq. 101 (``Dq_sym``, ``Dm_sym``,
    ``Dq_asym``, ``Dm_asym``), the cable window and the weight range [kg] of Fd."""

    weights: Mapping[str, float] = field(default_factory=lambda: {"R_ULS": 0.4, "C_FF_SLS": 0.1, "D_SLS": 0.25,
                                                                  "W": 0.25})
    deflection_weights: Mapping[str, float] = field(default_factory=lambda: {"Dq_sym": 0.25, "Dm_sym": 0.25,
                                                                             "Dq_asym": 0.25, "Dm_asym": 0.25})
    cable_min_activation: float = 0.10
    cable_max_sls: float = 0.70
    weight_min: float = 0.0
    weight_max: float = 1.0

    def __post_init__(self):
        for name, w in (("weights", self.weights), ("deflection_weights", self.deflection_weights)):
            if any(not np.isfinite(v) or v < 0 for v in w.values()) or not sum(w.values()) > 0:
                raise SpecError("weights must be >= 0 and sum to a positive value", key=f"objective.{name}")


# Scalar forms of fa..fd for one record (weighted_fitness): the same operations as the array forms,
# bit for bit (np.clip = minimum(maximum(x, lo), hi), np.maximum(a, b) = a if a >= b else b and x ** 2 =
# x * x for finite x, as NumPy computes them), without a dozen ufunc calls on 0-d arrays per record.
def _clip01(x: float) -> float:
    x = x if x >= 0.0 else 0.0
    return x if x <= 1.0 else 1.0


def _fa1(R: float) -> float:
    if not math.isfinite(R) or not R <= 1.0:
        return 1.0
    t = 1.0 - _clip01(R)
    return t * t


def _fb1(C_ff: float, C_sls: float, c_min: float, c_max: float) -> float:
    if not (math.isfinite(C_ff) and math.isfinite(C_sls)):
        return 1.0
    d_low, d_high = c_min - C_ff, C_sls - c_max
    low = (d_low if d_low >= 0.0 else 0.0) / c_min
    high = (d_high if d_high >= 0.0 else 0.0) / (1.0 - c_max)
    v = low * low + high * high
    return 1.0 if 1.0 <= v else v


def _fc1(D: float) -> float:
    return _clip01(D - 1.0) if math.isfinite(D) else 1.0


def _fd1(W: float, W_min: float, W_max: float) -> float:
    if not math.isfinite(W):
        return 1.0
    span = W_max - W_min
    return _clip01((W - W_min) / span) if span > 0 else _clip01(W / W_max)


def weighted_fitness(rec: Mapping[str, float], s: FitnessSettings) -> dict[str, float]:
    """Fa..Fd and the fitness (eqs. 100-101) of one evaluation record (see :data:`RECORD_FIELDS`)."""
    lim = rec["deflection_limit"]
    dw = {k: v for k, v in s.deflection_weights.items() if v > 0 and math.isfinite(rec.get(k, math.nan))}
    if dw:
        Fc = float(sum(w * _fc1(float(rec[k] / lim)) for k, w in dw.items()) / sum(dw.values()))
    else:
        Fc = 1.0
    F = {"Fa": _fa1(float(rec["rod_uls"])),
         "Fb": _fb1(float(rec["cable_activation_min"]), float(rec["cable_sls_max"]), float(s.cable_min_activation),
                    float(s.cable_max_sls)),
         "Fc": Fc,
         "Fd": _fd1(float(rec["weight"]), float(s.weight_min), float(s.weight_max))}
    key = {"R_ULS": "Fa", "C_FF_SLS": "Fb", "D_SLS": "Fc", "W": "Fd"}
    total = sum(s.weights.values())
    F["fitness"] = float(sum(w * F[key[k]] for k, w in s.weights.items()) / total)
    return F


# ====================================================================== genes and the problem
_SCALARS = (str, int, float, bool, type(None))


def _copy_tree(data):
    """``copy.deepcopy`` of a spec as read from YAML (dicts, lists, scalars), a few times faster; any other
    object, or a container reached twice (a YAML alias: deepcopy keeps it shared), takes deepcopy itself."""
    seen = set()

    def walk(v):
        if isinstance(v, _SCALARS):
            return v
        t = type(v)
        if t is not dict and t is not list:
            raise _NotATree
        if id(v) in seen:
            raise _NotATree
        seen.add(id(v))
        if t is dict:
            return {k: walk(w) for k, w in v.items()}
        return [walk(w) for w in v]

    try:
        return walk(data)
    except _NotATree:
        return copy.deepcopy(data)


class _NotATree(Exception):
    pass


@dataclass(frozen=True)
class Gene:
    """One gene: ``name`` a derived parameter (:data:`DERIVED_GENES`) or a dotted path into the base
    verify spec; bounds ``lower < upper`` in SI."""

    name: str
    lower: float
    upper: float

    @property
    def derived(self) -> bool:
        return self.name in DERIVED_GENES


@dataclass(frozen=True)
class ActivationRule:
    """How every individual is activated.

    ``kind="rise_to_span"``: T0 solved exactly for ``target`` f/a (deviators perpendicular);
    ``kind="critical_lengths"`` (thesis 6.2): trial forces ``T0 = force_factor EI / lc^2`` for the critical
    lengths ``lc`` [m] (``force_factor`` pi^2: lc = pi sqrt(EI / T0), the elastica's critical length),
    deviators perpendicular, the one whose f/a is closest to ``target`` kept."""

    kind: str = "rise_to_span"
    target: float = 0.06
    critical_lengths: tuple = (1.0, 2.0, 3.0, 4.0)
    force_factor: float = math.pi**2


@dataclass(frozen=True)
class DesignProblem:
    """The optimisation problem (picklable: sent to the workers).

    base_data: the base verify spec (a dict as read from YAML); build_problem(data) -> VerifyProblem
    (validates and converts a verify spec dict, raising SpecError / DesignError; module-level function
    or partial); genes; fixed: derived parameters held constant; rod_density, steel_density [kg/m^3]
    (rod and cable weight);
    material: rod_E, rod_fu, cable_E, cable_fu [Pa], rod_length [m] of the base spec.
    """

    base_data: dict
    build_problem: Callable[[dict], Any]
    genes: tuple
    fixed: Mapping[str, float] = field(default_factory=dict)
    activation: ActivationRule = ActivationRule()
    fitness: FitnessSettings = FitnessSettings()
    rod_density: float = 1900.0
    material: Mapping[str, float] = field(default_factory=dict)
    steel_density: float = 7850.0

    @property
    def n_genes(self) -> int:
        return len(self.genes)

    @property
    def lower(self) -> np.ndarray:
        return np.array([g.lower for g in self.genes], float)

    @property
    def upper(self) -> np.ndarray:
        return np.array([g.upper for g in self.genes], float)

    @property
    def gene_names(self) -> list[str]:
        return [g.name for g in self.genes]

    # -- genome -> spec
    def derived_values(self, genome) -> dict[str, float]:
        """The derived parameters of a genome (genes and fixed values)."""
        out = dict(self.fixed)
        for g, v in zip(self.genes, genome):
            if g.derived:
                out[g.name] = float(v)
        return out

    def members(self, genome) -> dict[str, float]:
        """Members of a genome from the derived parameters (the sweep's tied-arch mapping, thesis
        4.2.3 / 5.4.1): hm, hq, De, Di, d [m] and lambda_bar; empty without derived parameters."""
        dv = self.derived_values(genome)
        if not dv:
            return {}
        m = self.material
        L = m["rod_length"]
        s = L / 4.0
        rho = dv["Di_over_De"]
        if "rod_slenderness" in dv:
            lam = dv["rod_slenderness"]
        else:  # eq. 91 inverted for a CHS: I/A = De^2 (1 + rho^2) / 16
            lam = 4.0 * s * math.sqrt(m["rod_fu"] / m["rod_E"]) / (math.pi * dv["De"] * math.sqrt(1.0 + rho * rho))
        point = {"rod_length": L, "hm": dv["hm"], "hq_over_hm": dv["hq_over_hm"], "rod_slenderness": lam,
                 "rod_Di_over_De": rho, "rod_E": m["rod_E"], "rod_fu": m["rod_fu"], "cable_E": m["cable_E"],
                 "cable_fu": m["cable_fu"], "cable_to_rod_slenderness": dv["cable_to_rod_slenderness"]}
        mem = TiedArchEvaluator().members(point)
        return {"hm": mem["hm"], "hq": mem["hq"], "De": mem["De"], "Di": mem["Di"], "d": mem["d"],
                "rod_slenderness": lam, "Di_over_De": rho,
                "cable_to_rod_slenderness": dv["cable_to_rod_slenderness"]}

    def spec_data(self, genome, activation: Mapping[str, Any] | None = None, members: dict | None = None) -> dict:
        """The verify spec (dict, SI numbers) of a genome: dotted-path genes set, derived parameters
        written as members (deviators.lengths [hq, hm, hq], rod.section {chs, De, Di},
        cables.diameter), the activation rule applied (``activation`` overrides the block).
        ``members``: :meth:`members` of the genome if the caller has them already."""
        data = _copy_tree(self.base_data)
        act = dict(data.get("activation") or {})
        if activation is not None:
            act = dict(activation)
        elif self.activation.kind == "rise_to_span":
            act["rise_to_span"] = self.activation.target
            act.setdefault("perpendicular", True)
        data["activation"] = act
        # (data is this call's deep copy: the paths are set in it, not in a deep copy per path)
        for g, v in zip(self.genes, genome):  # after the rule: a gene activation.* wins
            if not g.derived:
                set_path_in_place(data, g.name, float(v))
        mem = self.members(genome) if members is None else members
        if mem:
            set_path_in_place(data, "deviators.lengths", [mem["hq"], mem["hm"], mem["hq"]])
            set_path_in_place(data, "rod.section", {"shape": "chs", "De": mem["De"], "Di": mem["Di"]})
            cables = dict(data.get("cables") or {})
            cables.pop("slenderness_ratio", None)
            cables["diameter"] = mem["d"]
            data["cables"] = cables
        return data

    # -- one design
    def evaluate(self, genome) -> dict[str, Any]:
        """Analyse one genome: record of :data:`RECORD_FIELDS` + ``status``, ``message``. Never raises
        for a failed design (penalty fitness, see the module docstring)."""
        rec: dict[str, Any] = {k: float("nan") for k in RECORD_FIELDS}
        rec.update(status=STATUS_OK, message="")
        try:
            mem = self.members(genome)
            rec.update(mem)
            rec.update(self._analyse(genome, rec, mem))
        except BendactError as exc:
            rec.update(status=STATUS_INFEASIBLE, message=exc.one_line())
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            rec.update(status=STATUS_ERROR, message=f"{type(exc).__name__}: {exc}")
        if rec["status"] == STATUS_OK:
            rec.update(weighted_fitness(rec, self.fitness))
        else:
            rec.update(Fa=1.0, Fb=1.0, Fc=1.0, Fd=1.0, fitness=PENALTY_FITNESS)
        return rec

    def chosen_activation(self, genome) -> dict | None:
        """The activation block of the thesis rule (critical lengths): the trial T0 whose f/a is closest
        to the target; None for the exact rule. Raises DesignError if no trial converges."""
        if self.activation.kind != "critical_lengths":
            return None
        from bendact_cli.design.verify import run_verify

        trial = self.spec_data(genome, activation={"T0": 1.0, "perpendicular": True})
        trial["loads"] = {**(trial.get("loads") or {}), "sls_patterns": [], "uls_patterns": [], "extra_cases": []}
        EI = self.build_problem(trial).params.EI
        best = None
        # smallest force first: f/a grows with T0, so once a trial overshoots the target the larger forces
        # (the slow, often non-converging ones) cannot be closer and are skipped
        for lc in sorted(self.activation.critical_lengths, reverse=True):
            T0 = self.activation.force_factor * EI / lc**2
            trial["activation"] = {"T0": T0, "perpendicular": True}
            out = run_verify(self.build_problem(trial), tables=False)
            if out.result.activation is None:
                continue
            err = abs(out.result.rise_to_span - self.activation.target)
            if best is None or err < best[0]:
                best = (err, T0)
            if out.result.rise_to_span > self.activation.target:
                break
        if best is None:
            raise DesignError("no critical-length activation converged", key="activation.critical_lengths")
        return {"T0": best[1], "perpendicular": True}

    def _analyse(self, genome, rec, members: dict | None = None) -> dict[str, Any]:
        from bendact_cli.design.verify import run_verify

        problem = self.build_problem(self.spec_data(genome, self.chosen_activation(genome), members))
        outcome = run_verify(problem, tables=False)   # the record reads the result and the checks only
        res = outcome.result
        out: dict[str, Any] = {}
        info = problem.info
        for k in ("De", "Di"):
            if not math.isfinite(rec.get(k, math.nan)):
                out[k] = float(info[f"rod_{k}"][0])
        p = problem.params
        n = p.n_deviators
        out.update(d=float(problem.cable.d), hm=float(p.deviator_lengths[n // 2]),
                   hq=float(p.deviator_lengths[0]), rod_slenderness=float(info["rod_slenderness"][0]))
        if outcome.status == "failed":
            return {**out, "status": STATUS_INFEASIBLE, "message": outcome.message}
        if outcome.status == "not_converged" or not outcome.checks:
            return {**out, "status": STATUS_NOT_CONVERGED, "message": outcome.message}
        by = {c.name: c for c in outcome.checks}
        # the values of the per-case checks by kind, in the checks' order (max() of them as before: with
        # a NaN the order decides), in one pass over the checks
        kinds = {"cable_sls_max": [], "rod_uls": [], "cable_uls": []}
        for name, c in by.items():
            group = kinds.get(name.partition(":")[0]) if ":" in name else None
            if group is not None:
                group.append(c.value)

        def worst(kind):
            v = kinds[kind]
            return max(v) if v else float("nan")

        act = res.activation
        breaking = np.asarray(p.cable_breaking_force, float)
        cu = act.cable_forces / breaking
        nodes = res.arch.cables.nodes
        chord = act.x[:, nodes[1]] - act.x[:, nodes[0]]
        # np.linalg.norm(chord, axis=0) as it computes it (sqrt of the add.reduce of the squares), without
        # its argument handling (~20 us)
        cable_length = float(np.sqrt(np.add.reduce(chord * chord, axis=0)).sum())
        weight = (problem.rod_section.A * p.rod_length * self.rod_density
                  + self.steel_density * problem.cable.area * cable_length)
        crit = problem.criteria
        ref = p.rod_length if crit.deflection_reference == "rod_length" else res.span
        lim = ref / crit.deflection_ratio

        def defl(case, stations):
            d = res.deflections.get(case)
            return max(abs(d[s]) for s in stations) if d else float("nan")

        q = ("quarter_left", "quarter_right")
        out.update(T0=res.cable_force_outer, rise_to_span=res.rise_to_span, rod_activation=by["rod_activation"].value,
                   cable_activation_min=float(cu.min()), cable_activation_max=float(cu.max()),
                   cable_sls_max=worst("cable_sls_max"), rod_uls=worst("rod_uls"), cable_uls=worst("cable_uls"),
                   Dq_sym=defl("sls_symmetric", q), Dm_sym=defl("sls_symmetric", ("midspan",)),
                   Dq_asym=defl("sls_half_span", q), Dm_asym=defl("sls_half_span", ("midspan",)),
                   deflection_limit=lim, weight=float(weight),
                   checks_passed=float(all(c.passed for c in outcome.checks)))
        dmax = [out[k] for k in ("Dq_sym", "Dm_sym", "Dq_asym", "Dm_asym") if math.isfinite(out[k])]
        out["deflection_max_ratio"] = max(dmax) / lim if dmax else float("nan")
        return out

    # -- weight range of Fd
    def corner_weights(self) -> tuple[float, float]:
        """Lightest and heaviest rod + cable weight [kg] over the corners of the gene box (flat-layout
        cable lengths: end -> tips -> end); raises SpecError if a corner is not a valid spec."""
        weights = []
        for corner in itertools.product(*[(g.lower, g.upper) for g in self.genes]):
            data = self.spec_data(np.array(corner), activation={"T0": 1.0, "perpendicular": True})
            try:
                pr = self.build_problem(data)
            except BendactError as exc:
                raise SpecError(f"the gene box corner {list(corner)} is not a valid design: {exc.one_line()}",
                                key="genes") from None
            p = pr.params
            xs = np.concatenate([[0.0], np.asarray(p.deviator_positions, float), [p.rod_length]])
            ys = np.concatenate([[0.0], -np.asarray(p.deviator_lengths, float), [0.0]])
            length = float(np.sum(np.hypot(np.diff(xs), np.diff(ys))))
            weights.append(pr.rod_section.A * p.rod_length * self.rod_density
                           + self.steel_density * pr.cable.area * length)
        return float(min(weights)), float(max(weights))

    # -- NSGA-II view
    def objectives(self, rec) -> np.ndarray:
        """(3,) objectives to minimise: weight / W_max, max SLS deflection / limit, rod activation utilisation."""
        if rec["status"] != STATUS_OK:
            return np.array([2.0, 10.0, 10.0])  # penalty: dominated by every analysed design
        return np.array([rec["weight"] / self.fitness.weight_max, rec["deflection_max_ratio"], rec["rod_activation"]])

    def constraints(self, rec, criteria: Mapping[str, float]) -> np.ndarray:
        """(5,) constraints g <= 0: R_ULS <= 1, cable window (C_FF >= c_min, C_SLS <= c_max),
        deflection <= limit, f/a reached (|f/a - target| <= 1e-3)."""
        if rec["status"] != STATUS_OK:
            return np.full(5, 10.0)
        f = self.fitness
        g = np.array([rec["rod_uls"] - 1.0, f.cable_min_activation - rec["cable_activation_min"],
                      rec["cable_sls_max"] - f.cable_max_sls, rec["deflection_max_ratio"] - 1.0,
                      abs(rec["rise_to_span"] - self.activation.target) - criteria.get("rise_to_span_tol", 1e-3)])
        return np.where(np.isfinite(g), g, 10.0)


def check_genes(problem: DesignProblem) -> None:
    """Raise SpecError naming the key for bad genes: bounds, unknown paths, incomplete derived sets."""
    seen = set()
    for i, g in enumerate(problem.genes):
        key = f"genes[{i}]"
        if g.name in seen:
            raise SpecError(f"gene '{g.name}' is given twice", key=f"{key}.name")
        seen.add(g.name)
        if not (np.isfinite(g.lower) and np.isfinite(g.upper) and g.lower < g.upper):
            raise SpecError(f"bounds need lower < upper, got [{g.lower:g}, {g.upper:g}]", key=f"{key}.bounds")
        if not g.derived:
            try:
                parse_path(g.name)
                data = set_path(problem.base_data, g.name, float(g.lower))
            except (KeyError, ValueError) as exc:
                raise SpecError(f"'{g.name}' is neither a derived parameter ({', '.join(DERIVED_GENES)}) nor a "
                                f"path of the base spec: {str(exc).strip(chr(39))}", key=f"{key}.name") from None
            try:
                problem.build_problem(data)
            except SpecError as exc:
                raise SpecError(f"gene path '{g.name}' does not exist in a verify spec or takes no number: "
                                f"{exc.one_line()}", key=f"{key}.name") from None
            except BendactError:
                pass  # a valid path, infeasible at this value: fine, a status of the individual
    dv = set(problem.fixed) | {g.name for g in problem.genes if g.derived}
    if dv:
        size = {"De", "rod_slenderness"} & dv
        need = {"hm", "hq_over_hm", "Di_over_De", "cable_to_rod_slenderness"} - dv
        if len(size) != 1 or need:
            raise SpecError("derived parameters go together: hm, hq_over_hm, Di_over_De, cable_to_rod_slenderness "
                            "and one of De | rod_slenderness (as genes or in 'fixed')"
                            + (f"; missing {', '.join(sorted(need))}" if need else "")
                            + ("; give De or rod_slenderness, not both" if len(size) > 1 else ""), key="genes")
        m = problem.material
        L = m["rod_length"]
        pos = problem.base_data.get("deviators", {}).get("positions") if isinstance(problem.base_data, dict) else None
        if m.get("deviator_positions") is not None:
            pos = m["deviator_positions"]
        if pos is None or len(pos) != 3 or not np.allclose(pos, [L / 4, L / 2, 3 * L / 4], rtol=0, atol=1e-9 * L):
            raise SpecError("derived genes need three equally spaced deviators at L/4, L/2, 3L/4 in the base spec",
                            key="base.deviators.positions")


# ====================================================================== evaluation with cache and pool
def _worker_init() -> None:
    from bendact_cli.parallel import single_blas_thread

    single_blas_thread()


def _evaluate_chunk(problem: DesignProblem, genomes: np.ndarray) -> tuple[list, float]:
    t0 = time.perf_counter()
    out = [problem.evaluate(g) for g in genomes]
    return out, time.perf_counter() - t0


class WorkerLost(BendactError):
    """A worker process of the evaluation pool died (killed, out of memory) in the middle of a run."""

    exit_code = EXIT_NOT_CONVERGED


def _claim_and_evaluate(problem, genomes: np.ndarray, claim) -> tuple[list, float]:
    """Evaluate the rows of ``genomes`` that this process claims from the shared ``claim`` counter
    (one at a time, until none is left): ([(index, record)], summed wall time [s])."""
    out, busy = [], 0.0
    n = len(genomes)
    while True:
        with claim.get_lock():
            i = claim.value
            claim.value = i + 1
        if i >= n:
            return out, busy
        t0 = time.perf_counter()
        out.append((i, problem.evaluate(genomes[i])))
        busy += time.perf_counter() - t0


def _pool_worker(conn, inherited, problem: DesignProblem, claim, warm_up=None) -> None:
    """Loop of one pool process: ``(batch, genomes)`` in, the rows it claimed evaluated, then
    ``(batch, True, ([(index, record)], wall))`` out (or ``(batch, False, exception)``); ``None`` (or the
    parent gone: end of file) ends it. ``warm_up``: a genome evaluated first and forgotten (the imports
    and compiled kernels loaded while the parent makes the initial population)."""
    for c in inherited:   # the parent ends of the other workers' pipes (a fork copies them): closed, so
        c.close()         # that each worker sees end of file when the parent goes
    _worker_init()
    try:
        if warm_up is not None:
            try:
                problem.evaluate(warm_up)
            except Exception:  # noqa: BLE001 - only a warm-up: the real genomes report their own errors
                pass
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                return
            if msg is None:
                return
            batch, genomes = msg
            try:
                reply = (batch, True, _claim_and_evaluate(problem, genomes, claim))
            except Exception as exc:  # noqa: BLE001 - a bug: handed to the parent, which raises it
                reply = (batch, False, exc)
            try:
                try:
                    conn.send(reply)
                except (pickle.PicklingError, TypeError, AttributeError):   # an exception pickle cannot carry
                    conn.send((batch, False, RuntimeError(f"{type(reply[2]).__name__}: {reply[2]}")))
            except OSError:   # the parent is gone
                return
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group: the parent reports it
        return
    finally:
        conn.close()


class _EvaluationPool:
    """Local worker processes for :class:`PopulationEvaluator`, started once per run.

    Each process receives the problem once, at start, and per batch (a generation's new genomes,
    (m, n_genes)) one message; the workers then claim the rows one at a time from a shared counter,
    without asking this process (whose answer on a loaded machine came late: each round trip left a
    worker idle for the time this process took to be scheduled, ~100 worker-ms a generation under load),
    and each sends one reply when none is left: the records it made, by index. A generation waits at
    most for one genome of the slowest worker (its last); which worker analyses which genome never
    changes a record. One pipe per worker, no executor threads in this process."""

    def __init__(self, problem: DesignProblem, workers: int, warm_up=None):
        import multiprocessing

        ctx = multiprocessing.get_context()
        self._claim = ctx.Value("q", 0)
        self._batch = 0
        self._broken = False
        self._conns, self._procs = [], []
        try:
            for _ in range(int(workers)):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_pool_worker,
                                   args=(child, list(self._conns) + [parent], problem, self._claim, warm_up),
                                   name="bendact-optimize-worker", daemon=True)
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
        except BaseException:
            self.close()
            raise

    def evaluate(self, genomes: np.ndarray) -> tuple[list, float]:
        """(``[problem.evaluate(g) for g in genomes]``, summed wall time of the analyses [s]) over the workers."""
        from multiprocessing.connection import wait

        if self._broken:
            raise RuntimeError("the evaluation pool was left in the middle of a batch")
        genomes = np.asarray(genomes, float)
        self._batch += 1
        self._broken = True   # until every worker has answered (then none touches the counter)
        with self._claim.get_lock():
            self._claim.value = 0
        for conn in self._conns:
            conn.send((self._batch, genomes))
        out: list = [None] * len(genomes)
        wall = 0.0
        waiting = set(self._conns)
        while waiting:
            for conn in wait(list(waiting)):
                try:
                    batch, ok, value = conn.recv()
                except (EOFError, OSError):
                    raise WorkerLost(f"an optimiser worker process died (during a batch of {len(genomes)} genomes); "
                                     "rerun with --resume to continue from the last generation",
                                     key="--workers") from None
                if batch != self._batch:
                    raise RuntimeError(f"optimiser worker answered batch {batch} during batch {self._batch}")
                if not ok:
                    raise value
                waiting.discard(conn)
                recs, busy = value
                wall += busy
                for i, rec in recs:
                    out[i] = rec
        self._broken = False
        return out, wall

    def close(self) -> None:
        for conn in self._conns:
            try:
                conn.send(None)
            except (OSError, ValueError):
                pass
        for proc in self._procs:
            proc.join(timeout=5.0)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5.0)
        for conn in self._conns:
            conn.close()
        self._conns, self._procs = [], []


def genome_key(genome) -> tuple:
    """Cache key: the exact float64 values."""
    return tuple(float(v) for v in np.asarray(genome, float))


class PopulationEvaluator:
    """Evaluates genomes through a cache (no genome is analysed twice): in process for ``workers=1`` (in
    chunks of ``chunk_size``), else by a process pool kept for the whole run (local: the workers claim
    the genomes one at a time; a cluster: chunks of ``chunk_size``); results by index.

    ``cache``: genome_key -> record; ``n_analysed``: genomes analysed by this evaluator;
    ``analysis_time``: summed wall time of the analyses [s] (over the workers)."""

    def __init__(self, problem: DesignProblem, workers: int = 1, chunk_size: int = 2, cache: dict | None = None,
                 compute=None):
        from bendact_cli.parallel import Compute

        if compute is None:
            if workers < 1:
                raise SpecError(f"workers must be >= 1, got {workers}", key="--workers")
            compute = Compute(workers=int(workers))
        self.problem, self.compute, self.chunk_size = problem, compute, int(chunk_size)
        self.workers = compute.workers
        self.cache: dict = dict(cache or {})
        self.n_analysed = 0
        self.analysis_time = 0.0
        self._runner = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        if self._runner is not None:
            self._runner.close()
            self._runner = None

    def _remote(self) -> bool:
        return self.compute.distributed or self.compute.workers > 1

    def start(self, warm_up=None) -> None:
        """Start the worker processes now (else at the first batch that needs them), each first
        evaluating ``warm_up`` (a genome, (n_genes,)) and forgetting it: their start-up (imports, the
        compiled kernels loaded, ~0.5 s of CPU each) then runs while this process makes the initial
        population (scipy.stats' import, ~0.6 s). Nothing for ``workers=1`` or a cluster."""
        if self._runner is None and not self.compute.distributed and self.compute.workers > 1:
            self._runner = _EvaluationPool(self.problem, self.compute.workers,
                                           None if warm_up is None else np.asarray(warm_up, float))

    def _bounds(self, n: int) -> list[tuple[int, int]]:
        """(start, stop) of the chunks of n genomes, ``chunk_size`` each (in process and on a cluster; the
        local pool's workers claim the genomes one at a time). Which genome goes in which chunk never
        changes a record."""
        k = max(1, self.chunk_size)
        return [(i, min(i + k, n)) for i in range(0, n, k)]

    def evaluate(self, genomes: np.ndarray) -> tuple[list[dict], list[dict]]:
        """Records of the rows of ``genomes`` (m, n_genes), and the new records (in first-seen order).
        A non-finite gene is refused (DesignError, key ``genome``): NaN equals no key of the cache."""
        bad = ~np.isfinite(np.asarray(genomes, float))
        if bad.any():
            row, col = (int(v) for v in np.argwhere(bad)[0])
            raise DesignError(f"genome {row} has a non-finite gene {col} ({np.asarray(genomes, float)[row, col]}): "
                              "genes must be finite numbers", key="genome")
        keys = [genome_key(g) for g in genomes]
        todo = []
        seen = set()
        for k in keys:
            if k not in self.cache and k not in seen:
                seen.add(k)
                todo.append(k)
        new = []
        if todo:
            arr = np.array(todo, float)
            chunks = [arr[i:j] for i, j in self._bounds(len(arr))]
            if not self._remote() or (len(chunks) == 1 and self.compute.workers > 1 and self._runner is None
                                      and not self.compute.distributed):
                # in process (also a first batch of one chunk: not worth starting the pool for it)
                prev = []
                try:
                    prev = set_blas_threads(1)
                except Exception:  # noqa: BLE001
                    pass
                try:
                    results = [_evaluate_chunk(self.problem, c) for c in chunks]
                finally:
                    _restore(prev)
            else:
                if self._runner is None:  # started once per run, kept for every generation
                    if self.compute.distributed:
                        from bendact_cli.parallel import Runner

                        self._runner = Runner(self.compute, initializer=_worker_init).__enter__()
                    else:
                        self._runner = _EvaluationPool(self.problem, self.compute.workers)
                # in chunk order: results by index
                if isinstance(self._runner, _EvaluationPool):
                    chunks = [arr]
                    results = [self._runner.evaluate(arr)]
                else:
                    results = self._runner.ordered(_evaluate_chunk, [(self.problem, c) for c in chunks])
            for (recs, wall), c in zip(results, chunks):
                self.analysis_time += wall
                for g, rec in zip(c, recs):
                    rec = {**rec, "genome": [float(v) for v in g]}
                    self.cache[genome_key(g)] = rec
                    new.append(rec)
            self.n_analysed += len(todo)
        return [self.cache[k] for k in keys], new


def _restore(previous):
    if not previous:
        return
    try:
        from bendact_cli.design.sweep import _restore_blas_threads

        _restore_blas_threads(previous)
    except Exception:  # noqa: BLE001
        pass


# ====================================================================== GA operators (thesis 6.3)
def generation_rng(seed: int, generation: int) -> np.random.Generator:
    """The Generator of one generation: independent streams from one seed (resume-safe)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(generation),)))


def sobol_population(n: int, lower, upper, rng: np.random.Generator) -> np.ndarray:
    """(n, n_genes) scrambled Sobol points scaled to the bounds (thesis 6.4: Sobol initial population)."""
    from scipy.stats import qmc

    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    sampler = qmc.Sobol(d=lower.size, scramble=True, seed=rng)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # n not a power of 2: balance properties not needed here
        u = sampler.random(n)
    return qmc.scale(u, lower, upper) if lower.size else u


def selection_probabilities(fitness) -> np.ndarray:
    """Proportional selection on 1 - fitness (thesis 6.3.2): p_i = (1 - f_i) / sum_j (1 - f_j); fitness
    is clipped to [0, 1]; uniform if every individual has fitness 1."""
    good = 1.0 - np.clip(np.asarray(fitness, float), 0.0, 1.0)
    total = good.sum()
    if not total > 0:
        return np.full(good.size, 1.0 / good.size)
    return good / total


def select_parents(rng: np.random.Generator, probabilities, n_pairs: int) -> np.ndarray:
    """(n_pairs, 2) parent indices drawn with replacement (the best may breed several times)."""
    return rng.choice(len(probabilities), size=(n_pairs, 2), replace=True, p=probabilities)


def one_point_crossover(rng: np.random.Generator, a, b) -> tuple[np.ndarray, np.ndarray]:
    """Cut both parents at one random point c in 1..n-1 and swap the tails: (a[:c] + b[c:], b[:c] + a[c:])."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size < 2:
        return a.copy(), b.copy()
    c = int(rng.integers(1, a.size))
    return np.concatenate([a[:c], b[c:]]), np.concatenate([b[:c], a[c:]])


def mutate(rng: np.random.Generator, genome, lower, upper, probability: float) -> np.ndarray:
    """With ``probability``, one randomly chosen gene is re-drawn uniformly within its bounds."""
    g = np.array(genome, float)
    if rng.random() < probability:
        k = int(rng.integers(g.size))
        g[k] = rng.uniform(lower[k], upper[k])
    return g


@dataclass(frozen=True)
class ThesisGA:
    """The thesis GA (section 6.3): population ``pop_size`` (25), ``mutation_probability`` (0.4),
    ``elitism`` best individuals carried over unaltered (1)."""

    pop_size: int = 25
    mutation_probability: float = 0.4
    elitism: int = 1

    def __post_init__(self):
        if self.pop_size < 2:
            raise SpecError(f"population must be >= 2, got {self.pop_size}", key="algorithm.population")
        if not 0.0 <= self.mutation_probability <= 1.0:
            raise SpecError("mutation probability must be in [0, 1]", key="algorithm.mutation_probability")
        if not 0 <= self.elitism < self.pop_size:
            raise SpecError("elitism must be in [0, population)", key="algorithm.elitism")

    def initial_population(self, rng, lower, upper) -> np.ndarray:
        return sobol_population(self.pop_size, lower, upper, rng)

    def next_population(self, rng, genomes: np.ndarray, fitness: np.ndarray, lower, upper) -> np.ndarray:
        """Elites (lowest fitness, first index on ties) + children of proportional selection, one-point
        crossover and mutation."""
        order = np.argsort(fitness, kind="stable")
        elites = [genomes[i].copy() for i in order[: self.elitism]]
        n_children = self.pop_size - self.elitism
        pairs = select_parents(rng, selection_probabilities(fitness), (n_children + 1) // 2)
        children = []
        for i, j in pairs:
            for child in one_point_crossover(rng, genomes[i], genomes[j]):
                children.append(mutate(rng, child, lower, upper, self.mutation_probability))
        return np.array(elites + children[:n_children])


@dataclass(frozen=True)
class Termination:
    """Stop when the best fitness has not improved for ``stall_generations`` consecutive generations
    (status "converged") or after ``max_generations`` generations (status "max_generations")."""

    max_generations: int = 500
    stall_generations: int = 100

    def __post_init__(self):
        if self.max_generations < 1:
            raise SpecError("max_generations must be >= 1", key="algorithm.max_generations")
        if self.stall_generations < 1:
            raise SpecError("stall_generations must be >= 1", key="algorithm.stall_generations")

    def status(self, n_generations: int, stall: int) -> str | None:
        if stall >= self.stall_generations:
            return "converged"
        if n_generations >= self.max_generations:
            return "max_generations"
        return None


@dataclass
class GAState:
    """Everything needed to continue a run: per generation the genomes (pop, n) and their records;
    best fitness per generation; ``stall`` generations since the last improvement; ``status``."""

    populations: list = field(default_factory=list)
    records: list = field(default_factory=list)
    best_history: list = field(default_factory=list)
    stall: int = 0
    status: str | None = None

    @property
    def n_generations(self) -> int:
        return len(self.populations)

    def best(self) -> tuple[int, int, dict]:
        """(generation, index, record) of the best individual so far (first on ties)."""
        best = None
        for gi, recs in enumerate(self.records):
            for i, r in enumerate(recs):
                if best is None or r["fitness"] < best[2]["fitness"]:
                    best = (gi, i, r)
        return best


def run_thesis_ga(problem: DesignProblem, algorithm: ThesisGA, termination: Termination, seed: int,
                  evaluator: PopulationEvaluator, state: GAState | None = None,
                  on_generation: Callable[[GAState, list], None] | None = None) -> GAState:
    """Run (or continue, from ``state``) the thesis GA until the termination says stop.

    ``on_generation(state, new_records)`` is called after every generation (checkpoint, progress)."""
    state = state or GAState()
    lower, upper = problem.lower, problem.upper
    while state.status is None:
        g = state.n_generations
        rng = generation_rng(seed, g)
        if g == 0:
            genomes = algorithm.initial_population(rng, lower, upper)
        else:
            prev = state.populations[-1]
            fit = np.array([r["fitness"] for r in state.records[-1]])
            genomes = algorithm.next_population(rng, prev, fit, lower, upper)
        recs, new = evaluator.evaluate(genomes)
        best = float(min(r["fitness"] for r in recs))
        if state.best_history and not best < state.best_history[-1]:
            state.stall += 1  # unimproved (with elitism the best never gets worse)
            best = min(best, state.best_history[-1])
        else:
            state.stall = 0
        state.best_history.append(best)
        state.populations.append(np.asarray(genomes, float))
        state.records.append(recs)
        state.status = termination.status(state.n_generations, state.stall)
        if on_generation is not None:
            on_generation(state, new)
    return state


# ====================================================================== NSGA-II (pymoo)
def run_nsga2(problem: DesignProblem, evaluator: PopulationEvaluator, pop_size: int, max_generations: int,
              seed: int, algorithm_state: Any = None, criteria: Mapping[str, float] | None = None,
              on_generation: Callable[[Any, list, list], None] | None = None):
    """pymoo's NSGA-II on (weight, max deflection / limit, rod activation utilisation) with the
    constraints of :meth:`DesignProblem.constraints`, by ask / tell with our evaluator (cache, pool).

    ``algorithm_state``: a pymoo algorithm object of an interrupted run (unpickled checkpoint);
    ``on_generation(algorithm, genomes, records)`` after every generation. Returns (algorithm, history)
    with history the list of (genomes, records) per generation of this call."""
    from pymoo.algorithms.moo.nsga2 import NSGA2

    crit = dict(criteria or {})
    algo = algorithm_state
    if algo is None:
        algo = NSGA2(pop_size=pop_size, seed=int(seed), eliminate_duplicates=True)
        algo.setup(_bounds_problem(problem.n_genes, problem.lower, problem.upper),
                   termination=("n_gen", int(max_generations)), verbose=False)
    history = []
    while algo.has_next():
        pop = algo.ask()
        X = pop.get("X")
        recs, new = evaluator.evaluate(X)
        F = np.array([problem.objectives(r) for r in recs])
        G = np.array([problem.constraints(r, crit) for r in recs])
        pop.set("F", F, "G", G)
        algo.tell(infills=pop)
        history.append((np.asarray(X, float), recs))
        if on_generation is not None:
            on_generation(algo, np.asarray(X, float), recs)
    return algo, history


def _make_bounds_class():
    from pymoo.core.problem import Problem

    class _NSGABounds(Problem):
        """A pymoo Problem that only carries the sizes and bounds (the evaluation is ours, by ask / tell)."""

        def __init__(self, n_var, xl, xu):
            super().__init__(n_var=n_var, n_obj=3, n_ieq_constr=5, xl=np.asarray(xl, float),
                             xu=np.asarray(xu, float))

    _NSGABounds.__qualname__ = "_NSGABounds"
    _NSGABounds.__module__ = __name__
    return _NSGABounds


def __getattr__(name):
    # pymoo (0.6 s to import) is loaded only for nsga2; the module attribute is created on first use,
    # also when pickle looks it up to restore a checkpointed algorithm (PEP 562)
    if name == "_NSGABounds":
        cls = _make_bounds_class()
        globals()[name] = cls
        return cls
    raise AttributeError(name)


def _bounds_problem(n_var, xl, xu):
    import sys

    return getattr(sys.modules[__name__], "_NSGABounds")(n_var, xl, xu)


def hypervolume(F: np.ndarray, ref_point=(1.0, 1.0, 1.0)) -> float:
    """Hypervolume (pymoo) of objective vectors F (m, 3) w.r.t. ``ref_point``; points beyond it add nothing."""
    from pymoo.indicators.hv import HV

    F = np.asarray(F, float)
    if F.size == 0:
        return 0.0
    return float(HV(ref_point=np.asarray(ref_point, float))(F))


def non_dominated(F: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of F (m, k) (pymoo's non-dominated sorting)."""
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    if len(F) == 0:
        return np.zeros(0, int)
    return np.asarray(NonDominatedSorting().do(np.asarray(F, float), only_non_dominated_front=True), int)
