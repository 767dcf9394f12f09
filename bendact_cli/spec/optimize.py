"""Spec of ``bendact optimize``: a base verify spec, genes with bounds, activation rule, objective, algorithm.

Example (configs/optimize_ch6.yaml)::

    name: ch6
    seed: 1
    base: verify_ch6_base.yaml            # a verify spec: a path (relative to this file) or inline
    genes:
      - {name: hm, bounds: [L/15, L/5]}   # derived parameter (Table 26) or a dotted path of the base spec
      - {name: hq_over_hm, bounds: [0.3, 1.0]}
      - {name: De, bounds: [s/20, s/8]}
      - {name: Di_over_De, bounds: [0.2, 0.8]}
      - {name: cable_to_rod_slenderness, bounds: [5, 15]}
    activation: {rule: rise_to_span, rise_to_span: 0.06}
    objective: {weights: {R_ULS: 0.4, C_FF_SLS: 0.1, D_SLS: 0.25, W: 0.25}}
    algorithm: {kind: thesis_ga, population: 25, mutation_probability: 0.4, max_generations: 500}

Bounds are SI numbers, strings with units ("0.3 m") or, for length genes, fractions of the rod
length ``L`` or of the deviator spacing ``s`` ("L/15", "s/8", "0.2 L"). :func:`resolve_optimize`
converts everything to SI and raises :class:`SpecError` naming the key (and YAML line).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Literal, Optional, Union

from pydantic import Field

from bendact_cli.errors import BendactError, SpecError
from bendact_cli.spec.common import SpecModel
from bendact_cli.spec.loading import read_yaml, spec_error_at, validate_data
from bendact_cli.spec.units import UnitError, parse_quantity

Scalar = Union[float, int, str]


class GeneSpec(SpecModel):
    name: str
    """a derived parameter (hm, hq_over_hm, De, rod_slenderness, Di_over_De, cable_to_rod_slenderness) or a
    dotted path into the base verify spec (activation.rise_to_span, cables.diameter, ...)."""
    bounds: list[Scalar] = Field(min_length=2, max_length=2)


class ActivationSpec(SpecModel):
    rule: Literal["rise_to_span", "critical_lengths"] = "rise_to_span"
    """rise_to_span: T0 solved exactly for the target; critical_lengths: the thesis's four trial forces
    T0 = pi^2 EI / lc^2, the one closest to the target kept."""
    rise_to_span: float = Field(0.06, gt=0, lt=0.5)
    critical_lengths: list[Scalar] = Field(default_factory=lambda: ["1 m", "2 m", "3 m", "4 m"], min_length=1)
    force_factor: float = Field(9.869604401089358, gt=0)
    """T0 = force_factor EI / lc^2 (default pi^2: lc = pi sqrt(EI/T0), the elastica's critical length)"""


class ObjectiveSpec(SpecModel):
    weights: dict[Literal["R_ULS", "C_FF_SLS", "D_SLS", "W"], float] = Field(
        default_factory=lambda: {"R_ULS": 0.4, "C_FF_SLS": 0.1, "D_SLS": 0.25, "W": 0.25})
    deflection_weights: dict[Literal["Dq_sym", "Dm_sym", "Dq_asym", "Dm_asym"], float] = Field(
        default_factory=lambda: {"Dq_sym": 0.25, "Dm_sym": 0.25, "Dq_asym": 0.25, "Dm_asym": 0.25})
    cable_min_activation: float = Field(0.10, gt=0, lt=1)
    cable_max_sls: float = Field(0.70, gt=0, lt=1)
    steel_density: Optional[Scalar] = None
    """cable density (default 7850 kg/m^3, the rope's)"""


class AlgorithmSpec(SpecModel):
    kind: str = "thesis_ga"
    """thesis_ga | nsga2"""
    population: int = 25
    mutation_probability: float = 0.4
    elitism: int = 1
    max_generations: int = 500
    stall_generations: int = 100
    chunk_size: int = Field(2, ge=1)
    """genomes per task in process (--workers 1) and on a Dask cluster; the local pool's workers claim
    genomes one at a time instead (never changes results)"""
    rise_to_span_tol: float = Field(1e-3, gt=0)
    """nsga2: the f/a constraint |f/a - target| <= tol"""


class FiguresSpec(SpecModel):
    generations: list[int] = Field(default_factory=lambda: [1, 5, 150, 500])
    """Fig. 64: the best arch of these generations (1-based; those not reached are skipped, the last is added)"""


class OptimizeSpec(SpecModel):
    name: Optional[str] = None
    description: Optional[str] = None
    seed: int = 0
    base: Union[str, dict[str, Any]]
    genes: list[GeneSpec] = Field(min_length=1)
    fixed: dict[str, Scalar] = Field(default_factory=dict)
    """derived parameters held constant (same names as the derived genes)"""
    activation: ActivationSpec = ActivationSpec()
    objective: ObjectiveSpec = ObjectiveSpec()
    algorithm: AlgorithmSpec = AlgorithmSpec()
    figures: FiguresSpec = FiguresSpec()


ALGORITHMS = ("thesis_ga", "nsga2")
_FRACTION = re.compile(r"^\s*(?P<num>[0-9.eE+-]+)?\s*\*?\s*(?P<ref>L|s)\s*(?:/\s*(?P<den>[0-9.eE+-]+))?\s*$")


_fail = spec_error_at


def bound_value(value: Any, dimension: str | None, L: float, s: float) -> float:
    """SI value of a bound: number, quantity string, or (lengths) 'L/15', 's/8', '0.2 L'."""
    if isinstance(value, str):
        m = _FRACTION.match(value)
        if m:
            if dimension not in ("length", None):
                raise UnitError(f"'{value}': a fraction of L or s is a length, this gene is {dimension}")
            ref = L if m.group("ref") == "L" else s
            num = float(m.group("num")) if m.group("num") else 1.0
            den = float(m.group("den")) if m.group("den") else 1.0
            return num * ref / den
    if dimension is None:
        from bendact_cli.spec.sweep import parse_any_quantity

        return parse_any_quantity(value)[0]
    return parse_quantity(value, dimension)


def load_optimize_spec(path: Path):
    """(spec, line map, raw data, base verify data (dict), base path or None)."""
    data, lines = read_yaml(path)
    if data is None:
        raise SpecError(f"spec file {path} is empty")
    spec = validate_data(data, OptimizeSpec, lines, source=f"spec file {path}")
    if isinstance(spec.base, str):
        p = Path(spec.base)
        base_path = p if p.is_absolute() else path.parent / p
        if not base_path.exists():
            raise _fail(f"base verify spec {base_path} does not exist", ("base",), lines)
        base_data, _ = read_yaml(base_path)
        if not isinstance(base_data, dict):
            raise _fail(f"base verify spec {base_path} is not a mapping", ("base",), lines)
    else:
        base_path, base_data = None, dict(spec.base)
    return spec, lines, data, base_data, base_path


def resolve_optimize(spec: OptimizeSpec, lines: dict, base_data: dict, base_path: Path | None, build_problem):
    """The :class:`~bendact_cli.design.optimize.DesignProblem`, algorithm and termination of a spec (SI)."""
    from dataclasses import replace

    from bendact_cli.design import optimize as op
    from bendact_cli.spec.verify import VerifySpec

    if spec.algorithm.kind not in ALGORITHMS:
        raise _fail(f"unknown algorithm '{spec.algorithm.kind}'; known: {', '.join(ALGORITHMS)}",
                    ("algorithm", "kind"), lines)
    try:
        base = validate_data(base_data, VerifySpec, source="base verify spec")
    except SpecError as exc:
        raise SpecError(exc.message, key=f"base.{exc.key}" if exc.key else "base") from None
    L = base.rod.length
    pos = list(base.deviators.positions) if base.deviators is not None else None
    s = L / (len(pos) + 1) if pos else L / 4.0
    genes = []
    for i, g in enumerate(spec.genes):
        dim = op.DERIVED_GENES.get(g.name)
        vals = []
        for j, b in enumerate(g.bounds):
            try:
                vals.append(bound_value(b, dim, L, s))
            except (UnitError, ValueError) as exc:
                raise _fail(str(exc), ("genes", i, "bounds", j), lines) from None
        if not vals[0] < vals[1]:
            raise _fail(f"bounds need lower < upper, got {vals[0]:g} >= {vals[1]:g}", ("genes", i, "bounds"), lines)
        genes.append(op.Gene(g.name, vals[0], vals[1]))
    fixed = {}
    for name, v in spec.fixed.items():
        if name not in op.DERIVED_GENES:
            raise _fail(f"unknown derived parameter '{name}'; known: {', '.join(op.DERIVED_GENES)}", ("fixed", name),
                        lines)
        try:
            fixed[name] = bound_value(v, op.DERIVED_GENES[name], L, s)
        except (UnitError, ValueError) as exc:
            raise _fail(str(exc), ("fixed", name), lines) from None
    ob = spec.objective
    for key, w in (("weights", ob.weights), ("deflection_weights", ob.deflection_weights)):
        if any(v < 0 for v in w.values()) or not sum(w.values()) > 0:
            raise _fail("weights must be >= 0 and sum to a positive value", ("objective", key), lines)
    steel = 7850.0
    if ob.steel_density is not None:
        try:
            steel = parse_quantity(ob.steel_density, "density")
        except UnitError as exc:
            raise _fail(str(exc), ("objective", "steel_density"), lines) from None
    act = spec.activation
    try:
        lcs = tuple(parse_quantity(v, "length") for v in act.critical_lengths)
    except UnitError as exc:
        raise _fail(str(exc), ("activation", "critical_lengths"), lines) from None
    if any(v <= 0 for v in lcs):
        raise _fail("critical lengths must be positive", ("activation", "critical_lengths"), lines)
    rule = op.ActivationRule(act.rule, act.rise_to_span, lcs, act.force_factor)
    material = dict(rod_length=L, rod_E=base.rod.material.E, rod_fu=base.rod.material.fu, cable_E=base.cables.E,
                    cable_fu=base.cables.fu, deviator_positions=pos)
    a = spec.algorithm
    try:
        fitness = op.FitnessSettings(dict(ob.weights), dict(ob.deflection_weights), ob.cable_min_activation,
                                     ob.cable_max_sls)
        problem = op.DesignProblem(base_data, build_problem, tuple(genes), fixed, rule, fitness,
                                   base.rod.material.density, material, steel_density=steel)
        op.check_genes(problem)
        wmin, wmax = problem.corner_weights()
        problem = replace(problem, fitness=replace(fitness, weight_min=wmin, weight_max=wmax))
        algorithm = op.ThesisGA(a.population, a.mutation_probability, a.elitism) if a.kind == "thesis_ga" else None
        if a.kind == "nsga2" and a.population < 2:
            raise SpecError(f"population must be >= 2, got {a.population}", key="algorithm.population")
        termination = op.Termination(a.max_generations, a.stall_generations)
    except SpecError as exc:
        loc = tuple(int(p) if p.isdigit() else p for p in re.split(r"[.\[\]]+", exc.key or "") if p)
        raise _fail(exc.message, loc, lines) from None
    except BendactError as exc:
        raise SpecError(exc.message, key=exc.key or "base") from None
    return problem, algorithm, termination
