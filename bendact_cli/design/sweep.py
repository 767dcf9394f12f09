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
    blas_threads: int | None = None  # BLAS threads while evaluating in-process (None: leave as is)
    checkpoint = True  # worth checkpointing for --resume (False for cheap closed forms)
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
            if isinstance(res, tuple):  # (values, status, message): a partial result
                res, st, msg = res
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
    checkpoint = False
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
    if kind == "tied_arch":
        try:
            from bendact_cli.design import tied_arch  # noqa: F401
        except ImportError as exc:
            raise SpecError(f"the tied-arch engine is not available ({exc})", key="base.kind") from None
        if base_data is not None:
            raise SpecError("a tied_arch sweep takes its base case from 'base.fixed'; use kind 'verify' to sweep "
                            "a verify spec given in 'base.spec'", key="base.spec")
        return TiedArchEvaluator()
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


_BLAS_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
                 "openblas_set_num_threads")
_BLAS_GETTERS = ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads", "openblas_get_num_threads64_",
                 "openblas_get_num_threads")


def _openblas_libraries():
    """The OpenBLAS libraries bundled with numpy and scipy (ctypes handles; empty if none is found)."""
    import ctypes
    import glob

    import scipy

    libs = []
    for pkg in (np, scipy):
        libdir = os.path.join(os.path.dirname(os.path.dirname(pkg.__file__)), pkg.__name__ + ".libs")
        for path in sorted(glob.glob(os.path.join(libdir, "*openblas*.so*"))):
            try:
                libs.append(ctypes.CDLL(path))  # already loaded: the same library instance
            except OSError:
                continue
    return libs


def set_blas_threads(n: int | None) -> list[int]:
    """Set the number of OpenBLAS threads of numpy's and scipy's BLAS; returns the previous counts.

    The tied-arch kernels solve many small dense systems, for which BLAS threads only cost (on a
    shared 2-core machine a threaded BLAS made a sweep 2-8x slower).  ``n=None`` is a no-op."""
    import ctypes

    previous = []
    if n is None:
        return previous
    for lib in _openblas_libraries():
        get = next((getattr(lib, g) for g in _BLAS_GETTERS if hasattr(lib, g)), None)
        put = next((getattr(lib, g) for g in _BLAS_SETTERS if hasattr(lib, g)), None)
        if get is None or put is None:
            continue
        previous.append(int(get()))
        put(ctypes.c_int(int(n)))
    return previous


def _restore_blas_threads(previous: list[int]) -> None:
    import ctypes

    libs = [lib for lib in _openblas_libraries()
            if any(hasattr(lib, g) for g in _BLAS_GETTERS) and any(hasattr(lib, g) for g in _BLAS_SETTERS)]
    for lib, n in zip(libs, previous):
        put = next(getattr(lib, g) for g in _BLAS_SETTERS if hasattr(lib, g))
        put(ctypes.c_int(n))


def cpu_count() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def effective_workers(requested: int, n_chunks: int) -> int:
    """Worker processes actually started: ``requested`` capped by the CPU count and the number of
    chunks (more would only compete for the same cores, or idle)."""
    return max(1, min(int(requested), cpu_count(), max(int(n_chunks), 1)))


def _exit_with_parent(parent_pid: int) -> None:
    """Make this worker die with the process that started it (even a kill -9 of it).

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``; elsewhere (and as a second guard) a daemon thread
    that polls the parent's pid every second.  A parent already gone ends the worker at once."""
    import signal
    import threading

    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent_pid:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _worker_init(parent_pid: int | None = None) -> None:
    from bendact_cli.parallel import single_blas_thread

    if parent_pid is not None:
        _exit_with_parent(parent_pid)
    single_blas_thread()


def run_sweep(
    problem: SweepProblem,
    *,
    workers: int = 1,
    known: Mapping[tuple[float, ...], tuple[dict[str, float], str, str]] | None = None,
    progress: Callable[[int, int, np.ndarray, ChunkResult], None] | None = None,
    allow_large: bool = False,
    compute=None,
) -> SweepResult:
    """Evaluate every grid point of ``problem``.

    Parameters
    ----------
    workers: number of processes (1 = in-process).  Results do not depend on it.
    compute: a :class:`bendact_cli.parallel.Compute` (a Dask scheduler or local cluster, or a
        process pool); overrides ``workers``.  Results do not depend on it either: the chunks are the
        same and are put back by index.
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

    from bendact_cli.parallel import Compute, Runner

    if compute is None:
        compute = Compute(workers=effective_workers(workers, len(chunks)))
    elif not compute.distributed:
        compute = Compute(workers=effective_workers(compute.workers, len(chunks)))
    if not compute.distributed and (compute.workers == 1 or len(chunks) <= 1):
        try:
            previous = set_blas_threads(problem.evaluator.blas_threads)
        except Exception:  # noqa: BLE001 - a missing BLAS control only costs speed
            previous = []
        try:
            for idx in chunks:
                store(idx, _evaluate_chunk(*args(idx)))
        finally:
            _restore_blas_threads(previous)
    elif chunks:
        # chunks are submitted lazily, a few per worker ahead: the client never holds the whole grid's
        # arguments, and the finished chunks reach ``progress`` (the checkpoint) as they come
        with Runner(compute, initializer=_worker_init, initargs=(os.getpid(),)) as runner:
            tasks = ((c, args(idx)) for c, idx in enumerate(chunks))
            for c, res in runner.unordered(_evaluate_chunk, tasks, total=len(chunks)):
                store(chunks[c], res)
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


# --------------------------------------------------------------------------- tied-arch evaluator

_SLS_QUANTITIES = {"deflection_sls_midspan", "deflection_sls_max", "span_over_deflection", "cable_stress_ratio_sls_max",
                   "stiffness_sls", "stiffness_increase"}
_ULS_QUANTITIES = {"uls_utilisation", "uls_utilisation_imperfect"}


class TiedArchEvaluator(Evaluator):
    """The planar three-deviator bending-active tied arch of thesis section 5.4 / 7.2.4, analysed with
    the nonlinear engine ``design.tied_arch.analyse_tied_arch`` (activation with the deviators kept
    perpendicular to the rod and T0 solved for the target rise-to-span, then the EN 1991-2 load cases).

    Layout: rod of developed length ``rod_length`` with three equally spaced deviators (segment
    ``s = L/4``), midspan deviator ``hm`` (default 0.1 L) and quarter deviators ``hq = hq_over_hm hm``.
    Members from the non-dimensional parameters (see the module docstring): CHS from
    ``rod_slenderness`` and ``rod_Di_over_De`` (or ``shape_factor`` Psi = (1 + (Di/De)^2)/4), cables
    of equivalent diameter d from ``cable_slenderness``, ``cable_to_rod_slenderness``,
    ``cable_diameter`` or -- thesis section 7.2.4 -- ``cable_activation_stress_ratio`` (d chosen so
    that the largest cable stress after activation is that fraction of ``cable_fu``; the
    activation is computed twice).  Cable metallic area pi d^2 / 4 (as the thesis).

    Loads: ``sls_factor`` (0.4) and ``uls_factor`` (1.35) x ``q_k`` (5 kN/m^2) on a width of
    ``loaded_width_fraction`` (0.1) of the developed length, symmetric, over the whole rod (with
    ``uls_half_span = 1`` also on the first half for the ULS; the utilisation is the max of both).
    Stresses: ``|N|/A + |M|/W`` (rod, ratio to ``rod_fu``) at the peaks of the section forces (element ends,
    ``checks.rod_utilisation_at``); ULS utilisation ``max |N|/(fu A) + |M|/(fu W)``
    (eq. 87, no buckling reduction: instability shows as a non-converged ULS case -> NaN).
    Stiffness ``K = F / v_max`` (F total SLS load); ``stiffness_increase`` = K / K_flat - 1 with the
    flat reference = the same members activated to ``flat_rise_to_span`` (default 0.0005: a straight
    rod cannot be activated, the cables would have no geometric stiffness).
    """

    kind = "tied_arch"
    default_chunk_size = 4
    blas_threads = 1
    parameters = {
        p.name: p
        for p in (
            _p("rod_length", "length", "developed rod length L (default 4 m)"),
            _p("hm", "length", "midspan deviator length (default 0.1 L)"),
            _p("hm_over_rod_length", "dimensionless", "hm / L (alternative to hm)"),
            _p("hq_over_hm", "dimensionless", "quarter / midspan deviator length (default 0.75)"),
            _p("rod_slenderness", "dimensionless", "lambda_bar of the segment s = L/4 (eq. 91)"),
            _p("rod_Di_over_De", "dimensionless", "CHS Di/De (default 0.9: wall = 10 % of the radius)"),
            _p("shape_factor", "dimensionless", "Psi of the CHS (alternative to rod_Di_over_De)"),
            _p("rod_E", "stress", "rod Young's modulus (default 30 GPa)"),
            _p("rod_fu", "stress", "rod strength (default 500 MPa)"),
            _p("fu_over_E", "dimensionless", "rod fu / E (alternative to rod_fu)"),
            _p("rod_G", "stress", "rod shear modulus (default E / 10, pultruded GFRP; shear area A/2)"),
            _p("rise_to_span", "dimensionless", "target f / a after activation"),
            _p("cable_E", "stress", "cable modulus (default 110 GPa)"),
            _p("cable_fu", "stress", "cable strength (default 1570 MPa)"),
            _p("cable_slenderness", "dimensionless", "lambda_c = s/d sqrt(fus/Es) (eq. 97)"),
            _p("cable_to_rod_slenderness", "dimensionless", "lambda_c / lambda_bar"),
            _p("cable_diameter", "length", "cable equivalent diameter d"),
            _p("cable_activation_stress_ratio", "dimensionless", "size d for this cable stress ratio after activation"),
            _p("q_k", "pressure", "characteristic pedestrian load (default 5 kN/m^2)"),
            _p("loaded_width_fraction", "dimensionless", "loaded width / L (default 0.1)"),
            _p("sls_factor", "dimensionless", "frequent SLS factor (default 0.4)"),
            _p("uls_factor", "dimensionless", "ULS factor (default 1.35)"),
            _p("uls_half_span", "dimensionless", "1: add the half-span ULS pattern (default 0: symmetric only)"),
            _p("elements_per_segment", "dimensionless", "rod elements per deviator spacing (default 8)"),
            _p("imperfection_over_length", "dimensionless",
               "uls_utilisation_imperfect: peak of the first buckling mode imperfection / L (default 1/300)"),
            _p("flat_rise_to_span", "dimensionless", "f/a of the flat reference (default 0.0005)"),
        )
    }
    quantities = {
        q.name: q
        for q in (
            _q("cable_force_outer", "force", "T0 after activation"),
            _q("cable_force_inner", "force", "T1 after activation"),
            _q("force_ratio", "dimensionless", "T1 / T0 (Fig. 47)"),
            _q("span", "length", "a"),
            _q("rise", "length", "f"),
            _q("rise_to_span_achieved", "dimensionless", "f / a reached"),
            _q("rod_De", "length", "CHS outer diameter"),
            _q("rod_Di", "length", "CHS inner diameter"),
            _q("rod_EI", "flexural_stiffness", "EI"),
            _q("cable_diameter_used", "length", "cable equivalent diameter"),
            _q("cable_slenderness_used", "dimensionless", "lambda_c of the cable used"),
            _q("activation_stress_midspan", "stress", "|N|/A + |M|/W at midspan after activation"),
            _q("activation_stress_ratio", "dimensionless", "midspan activation stress / fu (Figs. 48, 79)"),
            _q("activation_stress_ratio_max", "dimensionless", "max over the rod of the activation stress / fu"),
            _q("deviator_compression_quarter", "force", "axial compression of a quarter deviator (Fig. 77)"),
            _q("deviator_compression_midspan", "force", "axial compression of the midspan deviator (Fig. 77)"),
            _q("deviator_force_ratio", "dimensionless", "quarter / midspan deviator force (Fig. 77)"),
            _q("deviator_quarter_over_T0", "dimensionless", "quarter deviator compression / T0 (Fig. 77)"),
            _q("deviator_midspan_over_T0", "dimensionless", "midspan deviator compression / T0 (Fig. 77)"),
            _q("cable_stress_ratio_activation_min", "dimensionless", "smallest cable stress / fus after activation"),
            _q("cable_stress_ratio_activation_max", "dimensionless", "largest cable stress / fus after activation"),
            _q("deflection_sls_midspan", "length", "midspan deflection under the frequent load"),
            _q("deflection_sls_max", "length", "largest deflection of quarter / midspan points (SLS)"),
            _q("span_over_deflection", "dimensionless", "L / v at midspan, L developed length (Figs. 52, 78)"),
            _q("cable_stress_ratio_sls_max", "dimensionless", "largest cable stress / fus under SLS (Fig. 51)"),
            _q("stiffness_sls", "force_per_length", "F / v_max under SLS"),
            _q("stiffness_increase", "dimensionless", "K / K_flat - 1 (Fig. 80)"),
            _q("uls_utilisation", "dimensionless", "max |N|/(fu A) + |M|/(fu W) under ULS (Fig. 53)"),
            _q("uls_utilisation_imperfect", "dimensionless",
               "uls_utilisation on the structure built with each ULS case's first buckling mode as imperfection"),
        )
    }
    _CABLE_SIZING = ("cable_slenderness", "cable_to_rod_slenderness", "cable_diameter", "cable_activation_stress_ratio")
    DEFAULTS = {
        "rod_length": 4.0,
        "hq_over_hm": 0.75,
        "rod_Di_over_De": 0.9,
        "rod_E": 30e9,
        "rod_fu": 500e6,
        "cable_E": 110e9,
        "cable_fu": 1570e6,
        "q_k": 5e3,
        "loaded_width_fraction": 0.1,
        "sls_factor": 0.4,
        "uls_factor": 1.35,
        "elements_per_segment": 8,
        "flat_rise_to_span": 5e-4,
    }

    def validate(self, names, record):
        for required in ("rod_slenderness", "rise_to_span"):
            if required not in names:
                raise SpecError(f"the tied_arch sweep needs '{required}' (a grid axis or in base.fixed)", key="parameters")
        sizing = [n for n in self._CABLE_SIZING if n in names]
        if len(sizing) != 1:
            raise SpecError("give exactly one cable size: " + " | ".join(self._CABLE_SIZING)
                            + (f" (got {', '.join(sizing)})" if sizing else ""), key="parameters")
        for a, b in (("hm", "hm_over_rod_length"), ("rod_Di_over_De", "shape_factor"), ("rod_fu", "fu_over_E")):
            if a in names and b in names:
                raise SpecError(f"give '{a}' or '{b}', not both", key="parameters")

    # -- members
    def members(self, point: Mapping[str, float]) -> dict[str, float]:
        """Physical members of a point: L, s, hm, hq, rod section (De, Di, A, I, W, E, G, fu), cable E, fu
        and, unless sized after activation, the cable diameter d (scalability mapping, module docstring)."""
        from bendact_cli.mechanics import sections as sec

        P = {**self.DEFAULTS, **point}
        L = P["rod_length"]
        s = L / 4.0
        hm = P.get("hm", P.get("hm_over_rod_length", 0.1) * L)
        rho = P["rod_Di_over_De"]
        if "shape_factor" in point:
            psi = point["shape_factor"]
            if not 0.25 <= psi < 0.5:
                raise DesignError(f"a CHS has 0.25 <= Psi < 0.5, got {psi:g}", key="shape_factor")
            rho = float(np.sqrt(4.0 * psi - 1.0))
        E = P["rod_E"]
        fu = P["fu_over_E"] * E if "fu_over_E" in point else P["rod_fu"]
        section = sec.chs_from_slenderness(P["rod_slenderness"], rho, s, fu, E)
        out = dict(L=L, s=s, hm=hm, hq=P["hq_over_hm"] * hm, De=section.dims["De"], Di=section.dims["Di"],
                   A=section.A, I=section.I, W=section.W, E=E, fu=fu, G=P.get("rod_G", E / 10.0),
                   cable_E=P["cable_E"], cable_fu=P["cable_fu"], d=np.nan)
        if "cable_diameter" in point:
            out["d"] = point["cable_diameter"]
        elif "cable_slenderness" in point:
            out["d"] = sec.cable_diameter_from_slenderness(point["cable_slenderness"], s, P["cable_fu"], P["cable_E"])
        elif "cable_to_rod_slenderness" in point:
            out["d"] = sec.cable_diameter_from_slenderness(point["cable_to_rod_slenderness"] * P["rod_slenderness"], s,
                                                           P["cable_fu"], P["cable_E"])
        return out

    def _params(self, mem, P, rise_to_span, d):
        from bendact_cli.design.tied_arch import TiedArchParams

        area_c = np.pi / 4.0 * d * d
        T_guess = mem["E"] * mem["I"] / mem["L"] ** 2 * rise_to_span * (105.9 - 98.0 * min(rise_to_span, 0.5))
        s = mem["s"]
        return TiedArchParams(
            rod_length=mem["L"], EI=mem["E"] * mem["I"], EA=mem["E"] * mem["A"], GA=mem["G"] * 0.5 * mem["A"],
            deviator_positions=(s, 2 * s, 3 * s), deviator_lengths=(mem["hq"], mem["hm"], mem["hq"]),
            cable_EA=mem["cable_E"] * area_c, cable_forces=(T_guess, T_guess),
            cable_breaking_force=mem["cable_fu"] * area_c, elements_per_segment=int(P["elements_per_segment"]),
            perpendicular=True, rise_to_span=rise_to_span,
        )

    def evaluate_point(self, point, record):
        from bendact_cli.design.loads import eurocode_cases
        from bendact_cli.design.checks import rod_utilisation_at
        from bendact_cli.design.tied_arch import STATUS_INFEASIBLE as ENGINE_INFEASIBLE
        from bendact_cli.design.tied_arch import analyse_tied_arch

        P = {**self.DEFAULTS, **point}
        rec = set(record)
        mem = self.members(point)
        fa = P["rise_to_span"]
        if not fa > 0:
            raise DesignError(f"rise_to_span must be > 0, got {fa:g}", key="rise_to_span")
        d = mem["d"]
        if "cable_activation_stress_ratio" in point:
            first = analyse_tied_arch(self._params(mem, P, fa, 1e-2), (), keep_states=False)
            if not first.success:
                return self._failed(first, {}, first.status if first.status else ENGINE_INFEASIBLE)
            t_max = float(np.max(first.activation.cable_forces))
            d = float(np.sqrt(4.0 * t_max / (np.pi * point["cable_activation_stress_ratio"] * mem["cable_fu"])))
        need_sls = bool(rec & _SLS_QUANTITIES)
        need_uls = bool(rec & _ULS_QUANTITIES)
        cases = eurocode_cases(mem["L"], q_k=P["q_k"], loaded_width_fraction=P["loaded_width_fraction"],
                               sls_factor=P["sls_factor"], uls_factor=P["uls_factor"],
                               sls_patterns=("symmetric",) if need_sls else (),
                               uls_patterns=(("symmetric",) + (("half_span",) if P.get("uls_half_span", 0) else ()))
                               if need_uls else ())
        imperfect = "uls_utilisation_imperfect" in rec
        res = analyse_tied_arch(self._params(mem, P, fa, d), cases, keep_states=imperfect)
        area_c = np.pi / 4.0 * d * d
        out = {"rod_De": mem["De"], "rod_Di": mem["Di"], "rod_EI": mem["E"] * mem["I"], "cable_diameter_used": d,
               "cable_slenderness_used": mem["s"] / d * np.sqrt(mem["cable_fu"] / mem["cable_E"])}
        act = res.activation
        if act is not None:
            # stresses |N|/A + |M|/W at the peaks of the section forces (element ends, see design.checks)
            sigma_mid = rod_utilisation_at(act, mem["A"], mem["W"], 1.0, "midspan")[0]
            sigma_max = rod_utilisation_at(act, mem["A"], mem["W"], 1.0, "max")[0]
            dev = -np.asarray(act.deviator_forces, float)  # compression positive
            cable_sigma = np.asarray(act.cable_forces, float) / area_c
            out.update(
                cable_force_outer=res.cable_force_outer, force_ratio=res.cable_force_ratio,
                cable_force_inner=float(res.family_forces[1]), span=act.span, rise=act.rise,
                rise_to_span_achieved=act.rise_to_span, activation_stress_midspan=sigma_mid,
                activation_stress_ratio=sigma_mid / mem["fu"],
                activation_stress_ratio_max=sigma_max / mem["fu"],
                deviator_compression_quarter=float(0.5 * (dev[0] + dev[2])), deviator_compression_midspan=float(dev[1]),
                deviator_force_ratio=float(0.5 * (dev[0] + dev[2]) / dev[1]),
                deviator_quarter_over_T0=float(0.5 * (dev[0] + dev[2])) / res.cable_force_outer,
                deviator_midspan_over_T0=float(dev[1]) / res.cable_force_outer,
                cable_stress_ratio_activation_min=float(np.min(cable_sigma)) / mem["cable_fu"],
                cable_stress_ratio_activation_max=float(np.max(cable_sigma)) / mem["cable_fu"],
            )
        sls = res.cases.get("sls_symmetric")
        if sls is not None:
            w = res.deflections["sls_symmetric"]
            v_max = max(w.values())
            load = float(sum(c.line_loads[0].intensity * (c.line_loads[0].s_end - c.line_loads[0].s_start)
                                for c in cases if c.name == "sls_symmetric"))
            out.update(deflection_sls_midspan=w["midspan"], deflection_sls_max=v_max,
                       span_over_deflection=mem["L"] / w["midspan"] if w["midspan"] > 0 else np.inf,
                       cable_stress_ratio_sls_max=float(np.max(sls.cable_forces)) / area_c / mem["cable_fu"],
                       stiffness_sls=load / v_max)
            if "stiffness_increase" in rec:
                flat = analyse_tied_arch(self._params(mem, P, P["flat_rise_to_span"], d),
                                         [c for c in cases if c.name == "sls_symmetric"], keep_states=False)
                if flat.success:
                    out["stiffness_increase"] = (load / v_max) / (load / max(flat.deflections["sls_symmetric"].values())) - 1.0
                else:
                    return self._failed(flat, out, flat.status, prefix="flat reference: ")
        uls_states = [st for name, st in res.cases.items() if name.startswith("uls_")]
        n_uls = sum(c.name.startswith("uls_") for c in cases)
        if uls_states and len(uls_states) == n_uls:  # the max over every ULS pattern
            out["uls_utilisation"] = max(rod_utilisation_at(st, mem["A"], mem["W"], mem["fu"], "max")[0]
                                         for st in uls_states)
        if not res.success:
            return self._failed(res, out, res.status)
        if imperfect and uls_states:
            fail = self._imperfect_uls(res, cases, mem, P, out)
            if fail:
                return out, STATUS_NOT_CONVERGED, fail
        return out

    @staticmethod
    def _imperfect_uls(res, cases, mem, P, out):
        """``uls_utilisation_imperfect``: every ULS case re-run on the arch built with its first buckling mode
        scaled to ``imperfection_over_length`` x L (design.dynamics.imperfect_case); a limit point below the
        ULS load fails the point (as a non-converged perfect ULS case does). Returns a message or None."""
        from bendact_cli.design.dynamics import imperfect_case, rod_utilisation_of_state
        from bendact_cli.design.loads import nodal_loads

        am, act = res.arch, res.activation
        amp = float(P.get("imperfection_over_length", 1.0 / 300.0)) * mem["L"]
        worst = 0.0
        for c in cases:
            if not c.name.startswith("uls_"):
                continue
            st = res.cases[c.name]
            loads = nodal_loads(c, am.rod_nodes, am.rod_s, am.model.n_nodes, 0.0)
            ok, msg, m, x, F, _, lf = imperfect_case(am.model, (act.x, act.frames), (st.x, st.frames), loads, 1, amp)
            if not ok:
                return f"{c.name} on the imperfect arch: {msg}"
            worst = max(worst, rod_utilisation_of_state(m, x, F, am.rod_s, mem["A"], mem["W"], mem["fu"])[0])
        out["uls_utilisation_imperfect"] = worst
        return None

    @staticmethod
    def _failed(res, values, status_code, prefix=""):
        """(values, status string, message) of a failed analysis (engine status 3 -> not_converged)."""
        from bendact_cli.design.tied_arch import STATUS_NOT_CONVERGED as ENGINE_NOT_CONVERGED

        status = STATUS_NOT_CONVERGED if status_code == ENGINE_NOT_CONVERGED else STATUS_INFEASIBLE
        return values, status, prefix + res.message


# --------------------------------------------------------------------------- dotted paths into a verify spec

import copy  # noqa: E402
import re  # noqa: E402

_PATH_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def parse_path(path: str) -> list:
    """``"deviators.lengths[1]"`` -> ``["deviators", "lengths", 1]``; raises ValueError if malformed."""
    keys: list = []
    for part in path.split("."):
        pos = 0
        if not part:
            raise ValueError(f"empty component in path '{path}'")
        while pos < len(part):
            m = _PATH_TOKEN.match(part, pos)
            if m is None or (pos > 0 and m.group(1)):
                raise ValueError(f"cannot read path '{path}' (use keys separated by '.' and [i] for list items)")
            keys.append(m.group(1) if m.group(1) else int(m.group(2)))
            pos = m.end()
    return keys


def set_path(data: Any, path: str, value: Any) -> Any:
    """A deep copy of ``data`` with ``value`` at the dotted ``path`` (missing mapping keys are created)."""
    out = copy.deepcopy(data)
    set_path_in_place(out, path, value)
    return out


def set_path_in_place(data: Any, path: str, value: Any) -> None:
    """:func:`set_path` on ``data`` itself (a copy the caller owns: no deep copy per path)."""
    keys = parse_path(path)
    node = data
    for i, key in enumerate(keys):
        last = i == len(keys) - 1
        if isinstance(key, int):
            if not isinstance(node, list) or key >= len(node):
                raise KeyError(f"'{path}': item [{key}] does not exist in the base spec")
            if last:
                node[key] = value
            else:
                node = node[key]
        else:
            if not isinstance(node, dict):
                raise KeyError(f"'{path}': '{key}' is not inside a mapping of the base spec")
            if last:
                node[key] = value
            else:
                node = node.setdefault(key, {})


class SpecPathEvaluator(Evaluator):
    """Base of the evaluators whose base case is a spec of another command: grid parameters are dotted
    paths into it.  ``build_problem(data)`` (injected, picklable module-level function) validates the
    modified spec dict and converts it, raising SpecError / DesignError."""

    kind = "spec"
    default_chunk_size = 2

    def __init__(self, base_data: dict, build_problem: Callable[[dict], Any]):
        self.base_data = base_data
        self.build_problem = build_problem
        self._known: dict[str, ParameterInfo] = {}

    def parameter_names(self) -> list[str]:
        return [f"<dotted path into the base {self.kind} spec>"]

    def parameter_info(self, name: str) -> ParameterInfo | None:
        if name in self._known:
            return self._known[name]
        try:
            parse_path(name)
        except ValueError:
            return None
        info = ParameterInfo(name, None, "-", "dotted path")
        self._known[name] = info
        return info

    def check_path(self, name: str, value: float) -> None:
        """Raise SpecError if setting ``name`` to ``value`` does not give a valid spec structure."""
        try:
            data = set_path(self.base_data, name, value)
        except (KeyError, ValueError) as exc:
            raise SpecError(str(exc).strip("'\""), key=name) from None
        try:
            self.build_problem(data)
        except SpecError as exc:
            raise SpecError(f"unknown or invalid parameter path '{name}': {exc.one_line()}", key=name) from None
        except BendactError:
            pass  # a structurally valid spec that is infeasible at this value: fine, a point status

    def point_data(self, point: Mapping[str, float]) -> dict:
        data = self.base_data
        for name, value in point.items():
            data = set_path(data, name, value)
        return data


class ArchgenSpecEvaluator(SpecPathEvaluator):
    """An ``archgen`` spec as the base case (closed-form elastica arches, thesis ch. 4): each point is the
    base spec with the dotted paths set (``phi[1]``, ``alpha[0]``, ``theta_inflexion0``, ``EI[1]``, ...),
    generated by ``design.archgen.generate_arch`` (direct or constrained)."""

    kind = "archgen"
    default_chunk_size = 16
    quantities = {
        q.name: q
        for q in (
            _q("span", "length", "a"),
            _q("rise", "length", "f"),
            _q("rise_to_span", "dimensionless", "f / a"),
            _q("rod_length", "length", "developed rod length"),
            _q("cable_sag", "length", "cable sag"),
            _q("T0", "force", "outer cable force"),
            _q("T1", "force", "force of the second cable"),
            _q("force_ratio", "dimensionless", "T1 / T0"),
            _q("Q1", "force", "first deviator force (eq. 71b)"),
            _q("k0", "dimensionless", "elastica modulus of section 0"),
            _q("k1", "dimensionless", "elastica modulus of section 1"),
            _q("max_moment", "moment", "max |M| along the rod"),
            _q("deviator_force_max", "force", "max |deviator axial force|"),
        )
    }

    def evaluate_point(self, point, record):
        from bendact_cli.design.archgen import generate_arch

        problem, scale, pps = self.build_problem(self.point_data(point))
        d = generate_arch(problem, points_per_segment=pps, scale=scale)
        out = {"span": d.span, "rise": d.rise, "rise_to_span": d.rise_to_span, "rod_length": d.rod_length,
               "cable_sag": d.cable_sag, "T0": float(d.T[0]), "k0": float(d.k[0]),
               "max_moment": float(np.max(np.abs(d.samples["M"]))),
               "deviator_force_max": float(np.max(np.abs(d.deviator_force))) if d.deviator_force.size else np.nan}
        if d.T.size > 1:
            out.update(T1=float(d.T[1]), force_ratio=float(d.T[1] / d.T[0]), k1=float(d.k[1]))
        if d.Q.size:
            out["Q1"] = float(d.Q[0])
        if not d.success:
            return out, STATUS_NOT_CONVERGED, d.message
        return out


class VerifySpecEvaluator(SpecPathEvaluator):
    """A ``verify`` spec as the base case: grid parameters are dotted paths into it
    (``activation.rise_to_span``, ``cables.diameter``, ``deviators.lengths[1]``, ``rod.section.De``);
    each point is the base spec with those values (SI) set, validated and analysed by ``design.verify``.

    ``build_problem(data) -> VerifyProblem`` is injected by the caller (it validates the spec dict and
    converts it, raising SpecError/DesignError); it must be a picklable module-level function.
    Quantities come from the analysis and the limit-state checks.
    """

    kind = "verify"
    default_chunk_size = 2
    blas_threads = 1

    quantities = {
        q.name: q
        for q in (
            _q("force_ratio", "dimensionless", "T1 / T0"),
            _q("cable_force_outer", "force", "T0 after activation"),
            _q("span", "length", "a"),
            _q("rise_to_span_achieved", "dimensionless", "f / a after activation"),
            _q("rod_slenderness", "dimensionless", "eq. 91 of the rod (segment length)"),
            _q("cable_slenderness", "dimensionless", "eq. 97 of the cable"),
            _q("rod_De", "length", "rod outer diameter"),
            _q("cable_diameter", "length", "cable diameter"),
            _q("rod_activation_utilisation", "dimensionless", "check rod_activation"),
            _q("cable_activation_min", "dimensionless", "check cable_activation_min"),
            _q("rod_uls_max", "dimensionless", "max of the rod_uls checks"),
            _q("cable_sls_max", "dimensionless", "max of the cable_sls_max checks"),
            _q("deflection_max", "length", "max of the deflection checks"),
            _q("min_check_margin", "dimensionless", "smallest relative margin of all checks"),
            _q("n_checks_failed", "dimensionless", "number of failed checks"),
            _q("checks_passed", "dimensionless", "1 if every check passes, else 0"),
        )
    }

    def evaluate_point(self, point, record):
        from bendact_cli.design.verify import run_verify

        problem = self.build_problem(self.point_data(point))
        outcome = run_verify(problem, tables=False)   # the point reads the result and the checks only
        res = outcome.result
        out: dict[str, float] = {}
        info = problem.info
        for q, key in (("rod_slenderness", "rod_slenderness"), ("cable_slenderness", "cable_slenderness"),
                       ("rod_De", "rod_De"), ("cable_diameter", "cable_diameter")):
            if key in info:
                out[q] = float(info[key][0])
        if res.activation is not None:
            out.update(force_ratio=res.cable_force_ratio, cable_force_outer=res.cable_force_outer, span=res.span,
                       rise_to_span_achieved=res.rise_to_span)
        if outcome.checks:
            by = {c.name: c for c in outcome.checks}

            def worst(prefix):
                vals = [c.value for n, c in by.items() if n.startswith(prefix)]
                return max(vals) if vals else np.nan

            out.update(rod_activation_utilisation=by["rod_activation"].value if "rod_activation" in by else np.nan,
                       cable_activation_min=by["cable_activation_min"].value if "cable_activation_min" in by else np.nan,
                       rod_uls_max=worst("rod_uls:"), cable_sls_max=worst("cable_sls_max:"),
                       deflection_max=worst("deflection:"),
                       min_check_margin=min(c.margin for c in outcome.checks),
                       n_checks_failed=float(sum(not c.passed for c in outcome.checks)),
                       checks_passed=float(all(c.passed for c in outcome.checks)))
        if outcome.status in ("not_converged",):
            return out, STATUS_NOT_CONVERGED, outcome.message
        if outcome.status == "failed":
            return out, STATUS_INFEASIBLE, outcome.message
        return out
