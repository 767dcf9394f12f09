"""Parameter sweeps: evaluate a base case over a grid and collect one row per grid point.

Pure engine (no files, no printing).  The pieces:

* :class:`GridAxis` -- one parameter and its SI values; the grid is the Cartesian product of the
  axes in the order given, first axis slowest (C order): point ``i`` has the multi-index
  ``np.unravel_index(i, shape)``.
* an **evaluator** chosen by the base case kind: :class:`AnalyticalEvaluator` (the elastica
  semi-wave utilisation, eqs. 88-95, vectorised) or :class:`TiedArchEvaluator` (the nonlinear
  three-deviator tied arch of section 5.4 through ``design.verify``).  An evaluator lists the
  parameters it understands (with their dimension) and the quantities it can record (with units).
* :func:`run_sweep` -- splits the points to evaluate into fixed-size chunks (the split depends on
  the chunk size only, never on the number of workers), evaluates them in-process or in a
  ``ProcessPoolExecutor`` and reassembles the results by point index.  Every point is computed
  independently, so ``workers=N`` gives bit-for-bit the same table as ``workers=1``.  A point that
  fails (no convergence, infeasible geometry, invalid value) gets its status and message and NaN
  quantities; it never stops the sweep.  Points listed in ``known`` (a resumed ``grid.csv``) are
  not evaluated again.

Scalability (thesis sections 4.2.3 and 5.4.1) -- how the non-dimensional parameters become members
------------------------------------------------------------------------------------------------
The elastica shape depends only on the angles (k), its size on the critical length
``lc = pi sqrt(EI/P)``: a solution found for one rod is valid for any rod with the same
non-dimensional parameters, scaled.  The sweep therefore works with

* rod slenderness ``lambda = s/pi sqrt(A/I) sqrt(fu/E)`` (eq. 91) of the segment ``s`` between
  deviators.  For a circular hollow section with ``rho = Di/De``, ``I/A = De^2 (1 + rho^2) / 16`` so

      De = 4 s sqrt(fu/E) / (pi lambda sqrt(1 + rho^2)),   Di = rho De

  (``mechanics.sections.chs_from_slenderness``).  E.g. s = 3 m, fu = 400 MPa, E = 30 GPa, rho = 0.684,
  lambda = 1.891 gives De = 192 mm (thesis section 6.5: CHS 190 x 30).
* cable slenderness ``lambda_c = s/d sqrt(fus/Es)`` (eq. 97), or the ratio ``lambda_c/lambda``; the
  cable's equivalent diameter is ``d = s sqrt(fus/Es) / lambda_c``
  (``mechanics.sections.cable_diameter_from_slenderness``); s = 3 m, lambda_c = 13.728 gives 26 mm.
* shape ratios ``f/a`` (rise over span, reached by adjusting the outer cable force T0 with
  deviators kept perpendicular to the rod) and ``hq/hm``; ``Psi`` (eq. 90) and ``fu/E``.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from bendact_cli.design import utilisation as ut
from bendact_cli.errors import BendactError, DesignError, SpecError

MAX_POINTS_WITHOUT_CONFIRMATION = 1_000_000

STATUS_OK = "ok"
STATUS_NOT_CONVERGED = "not_converged"
STATUS_INFEASIBLE = "infeasible"
STATUS_ERROR = "error"

UNIT_OF_DIMENSION = {
    "dimensionless": "-",
    "angle": "rad",
    "length": "m",
    "force": "N",
    "stress": "Pa",
    "flexural_stiffness": "N m^2",
    "area": "m^2",
    "moment": "N m",
    "time": "s",
    "force_per_length": "N/m",
}


@dataclass(frozen=True)
class ParameterInfo:
    """A parameter an evaluator understands: name, dimension (key of units.DIMENSIONS) and SI unit."""

    name: str
    dimension: str | None
    unit: str
    description: str = ""


@dataclass(frozen=True)
class QuantityInfo:
    """A recordable quantity: name, dimension, SI unit (for CSV headers and limits)."""

    name: str
    dimension: str
    unit: str
    description: str = ""


def _p(name, dimension, description=""):
    return ParameterInfo(name, dimension, UNIT_OF_DIMENSION.get(dimension, "-") if dimension else "-", description)


def _q(name, dimension, description=""):
    return QuantityInfo(name, dimension, UNIT_OF_DIMENSION[dimension], description)


@dataclass(frozen=True)
class GridAxis:
    """One grid parameter: name, SI values (n,) and unit."""

    name: str
    values: np.ndarray
    unit: str = "-"


@dataclass(frozen=True)
class Limit:
    """Admissible interval ``min <= q <= max`` (SI, either side optional) of a recorded quantity."""

    quantity: str
    min: float | None = None
    max: float | None = None
    label: str | None = None

    def holds(self, values: np.ndarray) -> np.ndarray:
        """Boolean mask (NaN -> False)."""
        v = np.asarray(values, dtype=float)
        ok = np.isfinite(v)
        if self.min is not None:
            ok &= v >= self.min
        if self.max is not None:
            ok &= v <= self.max
        return ok

    def margin(self, values: np.ndarray) -> np.ndarray:
        """Relative margin (>= 0 where the limit holds, NaN where undefined): min over the given sides of
        ``(max - q) / |max|`` and ``(q - min) / |min|``.  Continuous in q, so a contour of the margin
        at 0 follows the limit line of a contour map."""
        v = np.asarray(values, dtype=float)
        out = np.full(v.shape, np.inf)
        if self.max is not None:
            out = np.minimum(out, (self.max - v) / (abs(self.max) or 1.0))
        if self.min is not None:
            out = np.minimum(out, (v - self.min) / (abs(self.min) or 1.0))
        return np.where(np.isfinite(v), out, np.nan)

    def describe(self) -> str:
        parts = []
        if self.min is not None:
            parts.append(f"{self.min:g} <=")
        parts.append(self.quantity)
        if self.max is not None:
            parts.append(f"<= {self.max:g}")
        return self.label or " ".join(parts)


@dataclass
class ChunkResult:
    """Results of a chunk of m points: quantities (name -> (m,)), status (m,) and messages (m,)."""

    values: dict[str, np.ndarray]
    status: np.ndarray
    message: np.ndarray
    wall_time: float = 0.0


# --------------------------------------------------------------------------- evaluators


class Evaluator:
    """Base class.  Subclasses define ``kind``, ``parameters``, ``quantities`` and :meth:`evaluate_point`
    (and may override :meth:`evaluate` with a vectorised version)."""

    kind = "base"
    parameters: Mapping[str, ParameterInfo] = {}
    quantities: Mapping[str, QuantityInfo] = {}
    default_chunk_size = 1

    def parameter_info(self, name: str) -> ParameterInfo | None:
        return self.parameters.get(name)

    def parameter_names(self) -> list[str]:
        return list(self.parameters)

    def quantity_names(self) -> list[str]:
        return list(self.quantities)

    def validate(self, names: set[str], record: Sequence[str]) -> None:
        """Raise SpecError if the given parameter names cannot define a point."""

    def evaluate_point(self, point: Mapping[str, float], record: Sequence[str]) -> dict[str, float]:
        raise NotImplementedError

    def evaluate(self, points: Mapping[str, np.ndarray], record: Sequence[str]) -> ChunkResult:
        """Evaluate m points (each entry of ``points`` is (m,)); one point at a time by default."""
        m = len(next(iter(points.values())))
        values = {q: np.full(m, np.nan) for q in record}
        status = np.full(m, STATUS_OK, dtype=object)
        message = np.full(m, "", dtype=object)
        for j in range(m):
            point = {name: float(v[j]) for name, v in points.items()}
            st, msg, res = _guarded(self.evaluate_point, point, record)
            status[j], message[j] = st, msg
            for q, v in res.items():
                if q in values:
                    values[q][j] = v
        return ChunkResult(values, status, message)


def _guarded(fn, point, record):
    """Call ``fn(point, record)``; map engine errors to (status, message, {}) instead of raising."""
    from bendact_cli.errors import ConvergenceError

    try:
        return STATUS_OK, "", fn(point, record)
    except ConvergenceError as exc:
        return STATUS_NOT_CONVERGED, exc.one_line(), {}
    except BendactError as exc:
        return STATUS_INFEASIBLE, exc.one_line(), {}
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        return STATUS_ERROR, f"{type(exc).__name__}: {exc}", {}


class AnalyticalEvaluator(Evaluator):
    """Semi-wave utilisation after activation (eqs. 88-95), vectorised over the chunk.

    Parameters: ``inflexion_angle`` theta0 [rad] (required), ``rod_slenderness`` (required for the
    utilisation quantities), ``shape_factor`` Psi (default 1/3, rectangle), the material as
    ``fu_over_E`` or ``E`` and ``fu`` [Pa] (default 400 MPa / 30 GPa, Fig. 38), ``omega`` (section,
    default 0 = crown) and ``utilisation_limit`` (default 0.3, eq. 95).
    """

    kind = "analytical"
    default_chunk_size = 4096
    parameters = {
        p.name: p
        for p in (
            _p("inflexion_angle", "angle", "tangent angle theta0 at the inflexion"),
            _p("rod_slenderness", "dimensionless", "lambda_bar, eq. 91"),
            _p("shape_factor", "dimensionless", "Psi = I / (A r^2), eq. 90"),
            _p("fu_over_E", "dimensionless", "fu / E"),
            _p("E", "stress", "Young's modulus of the rod"),
            _p("fu", "stress", "ultimate strength of the rod"),
            _p("omega", "angle", "Love's section parameter (0 = crown of the semi-wave)"),
            _p("utilisation_limit", "dimensionless", "admissible activation utilisation (eq. 95)"),
        )
    }
    quantities = {
        q.name: q
        for q in (
            _q("utilisation", "dimensionless", "eq. 93 at omega"),
            _q("utilisation_midspan", "dimensionless", "eq. 94"),
            _q("axial_term", "dimensionless", "|N| / (fu A)"),
            _q("bending_term", "dimensionless", "|M| / (fu W)"),
            _q("axial_share", "dimensionless", "axial term / utilisation (Fig. 40)"),
            _q("min_rod_slenderness", "dimensionless", "eq. 95 at utilisation_limit"),
            _q("elastica_modulus", "dimensionless", "k = sin(theta0/2)"),
            _q("semiwave_length_ratio", "dimensionless", "l / lc = 2 K(k) / pi"),
        )
    }
    _NEEDS_SLENDERNESS = {"utilisation", "utilisation_midspan", "axial_term", "bending_term", "axial_share"}

    def validate(self, names: set[str], record: Sequence[str]) -> None:
        if "inflexion_angle" not in names:
            raise SpecError("the analytical sweep needs 'inflexion_angle' (a grid axis or in base.fixed)", key="parameters")
        if "rod_slenderness" not in names and self._NEEDS_SLENDERNESS & set(record):
            raise SpecError(
                "recording the utilisation needs 'rod_slenderness' (a grid axis or in base.fixed)", key="parameters"
            )
        if "fu_over_E" in names and ({"E", "fu"} & names):
            raise SpecError("give the material as 'fu_over_E' or as 'E' and 'fu', not both", key="parameters")
        if ("E" in names) != ("fu" in names):
            raise SpecError("'E' and 'fu' go together (or use 'fu_over_E')", key="parameters")

    @staticmethod
    def _inputs(points: Mapping[str, np.ndarray]):
        theta0 = points["inflexion_angle"]
        m = theta0.shape
        lam = points.get("rod_slenderness", np.full(m, np.nan))
        psi = points.get("shape_factor", np.full(m, 1.0 / 3.0))
        if "fu_over_E" in points:
            ratio = points["fu_over_E"]
        elif "fu" in points:
            ratio = points["fu"] / points["E"]
        else:
            ratio = np.full(m, 400e6 / 30e9)
        omega = points.get("omega", np.zeros(m))
        limit = points.get("utilisation_limit", np.full(m, ut.DEFAULT_ACTIVATION_LIMIT))
        return theta0, lam, psi, ratio, omega, limit

    def _compute(self, points, record):
        theta0, lam, psi, ratio, omega, limit = self._inputs(points)
        out: dict[str, np.ndarray] = {}
        rec = set(record)
        if rec & self._NEEDS_SLENDERNESS:
            res = ut.semiwave_utilisation(theta0, lam, psi, ratio, omega)
            out.update(utilisation=res.total, axial_term=res.axial, bending_term=res.bending, axial_share=res.axial_share)
            out["utilisation_midspan"] = ut.midspan_utilisation(theta0, lam, psi, ratio)
        if "min_rod_slenderness" in rec:
            out["min_rod_slenderness"] = ut.min_rod_slenderness(theta0, psi, ratio, limit, omega)
        k = ut.elastica_modulus(theta0)
        out["elastica_modulus"] = k
        out["semiwave_length_ratio"] = ut.semiwave_length_ratio(k)
        return {q: np.asarray(out[q], dtype=float) for q in record}

    def evaluate_point(self, point, record):
        arrays = {name: np.array([v]) for name, v in point.items()}
        return {q: float(v[0]) for q, v in self._compute(arrays, record).items()}

    def evaluate(self, points, record):
        try:
            values = self._compute(points, record)
        except BendactError:  # some point is invalid: fall back to per-point status
            return super().evaluate(points, record)
        m = len(next(iter(points.values())))
        return ChunkResult(values, np.full(m, STATUS_OK, dtype=object), np.full(m, "", dtype=object))


_EVALUATORS: dict[str, Callable[..., Evaluator]] = {"analytical": lambda **kw: AnalyticalEvaluator()}


def register_evaluator(kind: str, factory: Callable[..., Evaluator]) -> None:
    """Add an evaluator kind (``factory(base_data=..., base_path=...)``)."""
    _EVALUATORS[kind] = factory


def make_evaluator(kind: str, base_data: Any = None, base_path: str | None = None) -> Evaluator:
    """The evaluator of a base case kind; raises SpecError if the kind is unavailable."""
    if kind == "tied_arch" and kind not in _EVALUATORS:
        try:
            from bendact_cli.design import sweep_tied_arch  # noqa: F401  (registers itself)
        except ImportError as exc:
            raise SpecError(f"the tied-arch evaluator is not available ({exc})", key="base.kind") from None
    if kind not in _EVALUATORS:
        raise SpecError(f"unknown base kind '{kind}'; known: {', '.join(sorted(_EVALUATORS))}", key="base.kind")
    return _EVALUATORS[kind](base_data=base_data, base_path=base_path)


# --------------------------------------------------------------------------- problem and run


@dataclass(frozen=True)
class SweepProblem:
    """A resolved sweep: evaluator, grid axes, fixed values, recorded quantities, limits (all SI)."""

    evaluator: Evaluator
    axes: tuple[GridAxis, ...]
    fixed: Mapping[str, float] = field(default_factory=dict)
    record: tuple[str, ...] = ()
    limits: Mapping[str, Limit] = field(default_factory=dict)
    chunk_size: int | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a.values) for a in self.axes)

    @property
    def n_points(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def names(self) -> list[str]:
        return [a.name for a in self.axes]

    def axis(self, name: str) -> GridAxis:
        for a in self.axes:
            if a.name == name:
                return a
        raise KeyError(name)

    def point_values(self, indices: np.ndarray) -> dict[str, np.ndarray]:
        """Parameter values (name -> (m,)) of the points with flat ``indices`` (m,)."""
        multi = np.unravel_index(np.asarray(indices, dtype=np.int64), self.shape)
        return {a.name: a.values[mi] for a, mi in zip(self.axes, multi)}

    def resolved_chunk_size(self) -> int:
        return int(self.chunk_size or self.evaluator.default_chunk_size)


@dataclass
class SweepResult:
    """One row per grid point (flat index order).

    parameters: name -> (n,) SI values; values: quantity -> (n,) (NaN where a point failed);
    status, message: (n,) str; feasible: (n,) bool (all limits hold; True everywhere without limits);
    evaluated: (n,) bool (False for points taken from a resumed grid).
    """

    problem: SweepProblem
    parameters: dict[str, np.ndarray]
    values: dict[str, np.ndarray]
    status: np.ndarray
    message: np.ndarray
    evaluated: np.ndarray
    timings: dict[str, float]

    @property
    def success(self) -> bool:
        return bool(np.all(self.status == STATUS_OK))

    @property
    def n_ok(self) -> int:
        return int(np.sum(self.status == STATUS_OK))

    @property
    def n_failed(self) -> int:
        return int(self.status.size - self.n_ok)

    @property
    def feasible(self) -> np.ndarray:
        ok = self.status == STATUS_OK
        for lim in self.problem.limits.values():
            ok = ok & lim.holds(self.values[lim.quantity])
        return ok

    def limit_mask(self, names: Sequence[str]) -> np.ndarray:
        ok = self.status == STATUS_OK
        for name in names:
            lim = self.problem.limits[name]
            ok = ok & lim.holds(self.values[lim.quantity])
        return ok

    def limit_margin(self, names: Sequence[str]) -> np.ndarray:
        """Combined relative margin of several limits (min over them; NaN at failed points)."""
        out = np.full(self.status.size, np.inf)
        for name in names:
            lim = self.problem.limits[name]
            out = np.minimum(out, lim.margin(self.values[lim.quantity]))
        return np.where(self.status == STATUS_OK, out, np.nan)

    def gridded(self, name: str) -> np.ndarray:
        """A parameter or quantity reshaped to the grid shape."""
        src = self.parameters.get(name)
        if src is None:
            src = self.values[name]
        return np.asarray(src).reshape(self.problem.shape)

    def columns(self) -> dict[str, np.ndarray]:
        """The long-format table: point, parameters and quantities with units in headers, status, message."""
        cols: dict[str, np.ndarray] = {"point": np.arange(self.status.size)}
        for a in self.problem.axes:
            cols[f"{a.name} [{a.unit}]"] = self.parameters[a.name]
        q_info = self.problem.evaluator.quantities
        for q in self.problem.record:
            cols[f"{q} [{q_info[q].unit}]"] = self.values[q]
        if self.problem.limits:
            cols["feasible"] = self.feasible
        cols["status"] = self.status
        cols["message"] = self.message
        return cols


def point_key(values: Sequence[float]) -> tuple[float, ...]:
    """Key identifying a grid point in a resumed table (values rounded to 9 significant digits,
    below the 10 digits written in grid.csv)."""
    return tuple(float(f"{float(v):.9g}") for v in values)


def _evaluate_chunk(evaluator: Evaluator, names, fixed, values_2d, record) -> ChunkResult:
    """Worker task: evaluate points given as rows of values_2d (m, n_axes)."""
    t0 = time.perf_counter()
    m = values_2d.shape[0]
    points = {name: values_2d[:, j] for j, name in enumerate(names)}
    for name, v in fixed.items():
        points[name] = np.full(m, v)
    result = evaluator.evaluate(points, record)
    result.wall_time = time.perf_counter() - t0
    return result


def _worker_init() -> None:
    # one BLAS thread per worker: N workers on N cores without oversubscription
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def run_sweep(
    problem: SweepProblem,
    *,
    workers: int = 1,
    known: Mapping[tuple[float, ...], tuple[dict[str, float], str, str]] | None = None,
    progress: Callable[[int, int, np.ndarray, ChunkResult], None] | None = None,
    allow_large: bool = False,
) -> SweepResult:
    """Evaluate every grid point of ``problem``.

    Parameters
    ----------
    workers: number of processes (1 = in-process).  Results do not depend on it.
    known: point_key(parameter values) -> (quantities, status, message) of points already computed
        (``--resume``); they are copied, not evaluated.
    progress: called in this process after each chunk as ``progress(done, total, indices, chunk)``
        (done/total count the points to evaluate, excluding known ones).
    allow_large: required for grids over 1e6 points.
    """
    if workers < 1:
        raise DesignError(f"workers must be >= 1, got {workers}", key="workers")
    n = problem.n_points
    if n > MAX_POINTS_WITHOUT_CONFIRMATION and not allow_large:
        raise DesignError(
            f"the grid has {n:,} points (> {MAX_POINTS_WITHOUT_CONFIRMATION:,}); confirm with --yes", key="parameters"
        )
    problem.evaluator.validate(set(problem.names) | set(problem.fixed), problem.record)
    t_start = time.perf_counter()
    names = problem.names
    all_idx = np.arange(n, dtype=np.int64)
    params = problem.point_values(all_idx)
    values = {q: np.full(n, np.nan) for q in problem.record}
    status = np.full(n, STATUS_OK, dtype=object)
    message = np.full(n, "", dtype=object)
    evaluated = np.ones(n, dtype=bool)

    if known:
        grid_2d = np.column_stack([params[name] for name in names])
        for i in range(n):
            hit = known.get(point_key(grid_2d[i]))
            if hit is not None:
                qv, st, msg = hit
                for q in problem.record:
                    values[q][i] = qv.get(q, np.nan)
                status[i], message[i] = st, msg
                evaluated[i] = False
        # a resumed point without one of the now-recorded quantities is recomputed
        for q in problem.record:
            missing = (~evaluated) & (status == STATUS_OK) & np.isnan(values[q])
            evaluated[missing] = True
    todo = all_idx[evaluated]
    size = problem.resolved_chunk_size()
    chunks = [todo[i : i + size] for i in range(0, todo.size, size)]
    t_eval = 0.0
    done = 0

    def store(idx: np.ndarray, res: ChunkResult) -> None:
        nonlocal t_eval, done
        for q in problem.record:
            values[q][idx] = res.values[q]
        status[idx] = res.status
        message[idx] = res.message
        t_eval += res.wall_time
        done += idx.size
        if progress is not None:
            progress(done, todo.size, idx, res)

    def args(idx):
        return (
            problem.evaluator,
            names,
            dict(problem.fixed),
            np.column_stack([params[name][idx] for name in names]),
            problem.record,
        )

    if workers == 1 or len(chunks) <= 1:
        for idx in chunks:
            store(idx, _evaluate_chunk(*args(idx)))
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=_worker_init) as pool:
            futures = {pool.submit(_evaluate_chunk, *args(idx)): c for c, idx in enumerate(chunks)}
            for fut in as_completed(futures):
                store(chunks[futures[fut]], fut.result())
    wall = time.perf_counter() - t_start
    timings = {"total": wall, "evaluation_cpu_sum": t_eval, "points_evaluated": float(todo.size)}
    return SweepResult(problem, params, values, status, message, evaluated, timings)


def known_from_columns(problem: SweepProblem, columns: Mapping[str, Sequence[str]]) -> dict:
    """Rebuild the ``known`` mapping of :func:`run_sweep` from a parsed grid.csv (header -> str values).

    Only headers ``name [unit]`` matching the problem's axes (same unit) and quantities are used;
    raises DesignError if the table lacks a grid parameter.
    """
    headers = {h.split(" [")[0]: h for h in columns}
    for a in problem.axes:
        h = headers.get(a.name)
        if h is None or h != f"{a.name} [{a.unit}]":
            raise DesignError(f"the existing grid.csv has no column '{a.name} [{a.unit}]'; rerun without --resume",
                              key="--resume")
    if "status" not in columns:
        raise DesignError("the existing grid.csv has no 'status' column; rerun without --resume", key="--resume")
    q_info = problem.evaluator.quantities
    n_rows = len(columns["status"])

    def num(s: str) -> float:
        return float(s) if s not in ("", None) else np.nan

    known = {}
    for r in range(n_rows):
        key = point_key([num(columns[headers[a.name]][r]) for a in problem.axes])
        qv = {}
        for q in problem.record:
            h = f"{q} [{q_info[q].unit}]"
            if h in columns:
                qv[q] = num(columns[h][r])
        known[key] = (qv, columns["status"][r], columns.get("message", [""] * n_rows)[r] or "")
    return known
