"""Spec of ``bendact sweep``: a base case, a grid of parameters, recorded quantities, limits, figures.

Example (configs/sweep_fig38.yaml)::

    name: fig38
    base:
      kind: analytical                 # analytical | tied_arch
      fixed: {shape_factor: 0.33, E: 30 GPa, fu: 400 MPa}
    parameters:
      - {name: inflexion_angle, start: 0.5 deg, stop: 90 deg, num: 60}
      - {name: rod_slenderness, values: [0.5, 1, 1.5, 2, 2.5, 3]}
    record: [utilisation, axial_share]
    limits:
      utilisation: {max: 0.3}
    figures:
      - {file: fig38_utilisation_vs_inflexion.png, kind: lines, x: inflexion_angle,
         y: utilisation, family: rod_slenderness, x_unit: deg}

The structure is validated here (pydantic); the values of parameters and limits are converted to
SI in :func:`resolve_sweep`, which knows each parameter's dimension from the evaluator of the base
kind and raises :class:`SpecError` naming the key and YAML line (unknown parameter, empty or
non-monotonic range, limit with the wrong unit).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, Optional, Union

import numpy as np
from pydantic import Field, field_validator, model_validator

from bendact_cli.errors import BendactError, SpecError
from bendact_cli.spec.common import SpecModel
from bendact_cli.spec.loading import Loc, read_yaml, spec_error_at, validate_data
from bendact_cli.spec.units import DIMENSIONS, UnitError, parse_quantity

Scalar = Union[float, int, str]

#: Points of one grid axis and of the whole grid that no run may have, even with ``--yes``
#: (checked on the spec, before any array is allocated; 1e6 points need ``--yes``).
MAX_AXIS_POINTS = 10_000_000
MAX_GRID_POINTS = 100_000_000


class BaseCase(SpecModel):
    """The case evaluated at each grid point."""

    kind: Literal["analytical", "tied_arch", "verify", "archgen"]
    quantity: Literal["semiwave_utilisation"] = "semiwave_utilisation"
    """analytical only: the closed form evaluated (eqs. 88-95)."""
    fixed: dict[str, Any] = Field(default_factory=dict)
    """Values of evaluator parameters held constant (same names as grid parameters); for kind 'verify'
    dotted paths set in the base spec as written (any YAML value, units as in a verify spec)."""
    spec: Optional[str] = None
    """verify: path of the base verify spec (relative to the sweep spec); parameters are dotted paths into it."""

    @model_validator(mode="after")
    def _spec_for_verify(self):
        if self.kind in ("verify", "archgen") and self.spec is None:
            raise ValueError(f"kind '{self.kind}' needs 'spec': the path of the base {self.kind} spec")
        return self


class ParameterSpec(SpecModel):
    """One grid axis: explicit ``values`` or a ``start``/``stop``/``num`` range (``scale`` linear or log)."""

    name: str
    values: Optional[list[Scalar]] = Field(default=None, max_length=MAX_AXIS_POINTS)
    start: Optional[Scalar] = None
    stop: Optional[Scalar] = None
    num: Optional[int] = Field(default=None, ge=1, le=MAX_AXIS_POINTS)
    scale: Literal["linear", "log"] = "linear"

    @model_validator(mode="after")
    def _one_form(self):
        has_range = any(v is not None for v in (self.start, self.stop, self.num))
        if self.values is not None and has_range:
            raise ValueError("give either 'values' or 'start'/'stop'/'num', not both")
        if self.values is None and not has_range:
            raise ValueError("give 'values' (a list) or a range 'start'/'stop'/'num'")
        if has_range and (self.start is None or self.stop is None or self.num is None):
            raise ValueError("a range needs 'start', 'stop' and 'num'")
        if self.values is not None and self.scale != "linear":
            raise ValueError("'scale' applies to ranges only")
        return self


class LimitSpec(SpecModel):
    """Admissible interval of a recorded quantity (in its unit, e.g. "20 mm" for a deflection)."""

    min: Optional[Scalar] = None
    max: Optional[Scalar] = None
    label: Optional[str] = None

    @model_validator(mode="after")
    def _some_bound(self):
        if self.min is None and self.max is None:
            raise ValueError("a limit needs 'min', 'max' or both")
        return self


class ShadeSpec(SpecModel):
    """A feasible region drawn on a contour map: where every listed limit holds."""

    limits: list[str]
    label: Optional[str] = None
    color: Optional[str] = None

    @field_validator("color")
    @classmethod
    def _colour(cls, v: str | None) -> str | None:
        if v is not None:
            from matplotlib.colors import is_color_like  # only when a colour is given

            if not is_color_like(v):
                raise ValueError(f"{v!r} is not a colour; write a name ('tab:green', 'red') or '#RRGGBB'")
        return v


class FigureSpec(SpecModel):
    """A figure: ``lines`` (y vs x, one line per value of ``family`` / ``style``) or ``contour`` (z over x, y)."""

    file: str
    kind: Literal["lines", "contour"]
    x: str
    y: Union[str, list[str]]
    """lines: one quantity, or a list of quantities drawn with different line styles."""
    z: Optional[str] = None
    family: Optional[str] = None
    style: Optional[str] = None
    panels: Optional[str] = None
    levels: Optional[list[float]] = None
    level_format: str = "{:g}"
    select: dict[str, Scalar] = Field(default_factory=dict)
    shade: Optional[list[ShadeSpec]] = None
    x_unit: Optional[str] = None
    y_unit: Optional[str] = None
    z_unit: Optional[str] = None
    title: Optional[str] = None
    log_x: bool = False
    log_y: bool = False

    @model_validator(mode="after")
    def _kind_fields(self):
        if self.kind == "contour" and self.z is None and not self.shade:
            raise ValueError("a contour figure needs 'z' or 'shade'")
        return self

    @field_validator("file")
    @classmethod
    def _plain_png(cls, v: str) -> str:
        if not v.endswith(".png"):
            raise ValueError("figure files are PNG: 'file' must end with .png")
        if "/" in v or "\\" in v or v.startswith(".") or v != v.strip() or any(ord(c) < 32 for c in v):
            raise ValueError(f"must be a plain file name inside the output folder, got {v!r}")
        return v

    @field_validator("level_format")
    @classmethod
    def _format_works(cls, v: str) -> str:
        try:
            text = v.format(0.25)
        except (ValueError, IndexError, KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"cannot format a level value with {v!r} ({exc}); write e.g. '{{:g}}' or "
                             "'{:.2f}'") from None
        if not isinstance(text, str) or len(text) > 100:
            raise ValueError(f"{v!r} gives labels longer than 100 characters")
        return v


class SweepSpec(SpecModel):
    name: Optional[str] = None
    description: Optional[str] = None
    base: BaseCase
    parameters: list[ParameterSpec] = Field(min_length=1)
    record: Optional[list[str]] = None
    limits: dict[str, LimitSpec] = Field(default_factory=dict)
    figures: list[FigureSpec] = Field(default_factory=list)
    chunk_size: Optional[int] = Field(default=None, ge=1, le=MAX_GRID_POINTS)
    """Points per task sent to a worker (default: chosen by the evaluator). Never changes results."""

    @model_validator(mode="after")
    def _figures_and_size(self):
        seen: dict[str, int] = {}
        for i, fig in enumerate(self.figures):
            if fig.file in seen:
                raise ValueError(f"figures[{i}].file: '{fig.file}' is also the file of figures[{seen[fig.file]}]")
            seen[fig.file] = i
        if grid_points(self) > MAX_GRID_POINTS:
            raise ValueError(f"parameters: the grid has {grid_points(self):,} points, more than the limit of "
                             f"{MAX_GRID_POINTS:,}")
        return self


def grid_points(spec: SweepSpec) -> int:
    """Number of grid points the spec asks for (product of the axis sizes), without building the axes."""
    n = 1
    for p in spec.parameters:
        n *= len(p.values) if p.values is not None else int(p.num or 1)
    return n


# --------------------------------------------------------------------------- resolution to SI


_fail = spec_error_at


def parse_any_quantity(value: Any) -> tuple[float, str | None]:
    """SI value of a number or a string with any known unit; returns (value, dimension or None)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value), None
    for dimension in DIMENSIONS:
        try:
            return parse_quantity(value, dimension), dimension
        except UnitError:
            continue
    raise UnitError(f"cannot read {value!r} as a number or a quantity with a known unit")


def _to_si(value: Any, dimension: str | None) -> float:
    if dimension is None:
        return parse_any_quantity(value)[0]
    return parse_quantity(value, dimension)


def resolve_values(p: ParameterSpec, dimension: str | None) -> np.ndarray:
    """The SI values of one grid axis; raises ValueError (empty / non-monotonic / bad log range)."""
    if p.values is not None:
        values = np.array([_to_si(v, dimension) for v in p.values], dtype=float)
        if values.size == 0:
            raise ValueError("'values' is empty")
        if values.size > 1:
            d = np.diff(values)
            if not (np.all(d > 0) or np.all(d < 0)):
                raise ValueError("'values' must be strictly monotonic (increasing or decreasing), without repeats")
        return values
    start, stop = _to_si(p.start, dimension), _to_si(p.stop, dimension)
    if p.num > 1 and start == stop:
        raise ValueError("empty range: 'start' equals 'stop' with num > 1")
    if p.scale == "log":
        if start <= 0 or stop <= 0:
            raise ValueError("a log range needs start > 0 and stop > 0")
        return np.geomspace(start, stop, p.num)
    return np.linspace(start, stop, p.num)


def load_sweep_spec(path: str | Path) -> tuple[SweepSpec, dict[Loc, int], Any]:
    """Read and structurally validate a sweep spec; returns (spec, line map, raw data)."""
    from bendact_cli.spec.loading import remember_lines

    data, lines = read_yaml(path)
    remember_lines(lines)
    if data is None:
        raise SpecError(f"spec file {path} is empty")
    spec = validate_data(data, SweepSpec, lines, source=f"spec file {path}")
    return spec, lines, data


def read_base_spec(base_path: Path, lines: dict[Loc, int]) -> dict:
    """Read the base spec named by ``base.spec`` (bounded, as every spec); errors name ``base.spec``
    and its line, the problem's line in the base spec in the message."""
    from bendact_cli.spec.loading import line_of

    data, _ = read_yaml(base_path, key="base.spec", line=line_of("base.spec", lines), what="base spec")
    if not isinstance(data, dict):
        raise _fail(f"{base_path} is not a spec (a YAML mapping of keys to values)", ("base", "spec"), lines)
    return data


def resolve_sweep(spec: SweepSpec, lines: dict[Loc, int], spec_path: str | Path | None = None):
    """Turn a validated spec into a :class:`bendact_cli.design.sweep.SweepProblem` (all values SI).

    Raises SpecError naming the key for unknown parameters / quantities, bad ranges and limits
    whose unit does not match the quantity.
    """
    from bendact_cli.design import sweep as engine

    base_data = None
    base_path = None
    if spec.base.spec is not None:
        base_path = Path(spec.base.spec)
        if spec_path is not None and not base_path.is_absolute():
            base_path = Path(spec_path).parent / base_path
        base_data = read_base_spec(base_path, lines)
    if spec.base.kind in ("verify", "archgen"):
        import bendact_cli.cli.sweep  # noqa: F401  (registers the spec-path evaluators with their builders)

        for name, value in spec.base.fixed.items():
            try:
                base_data = engine.set_path(base_data, name, value)
            except (KeyError, ValueError) as exc:
                raise _fail(str(exc).strip("'\""), ("base", "fixed", name), lines) from None
    try:
        evaluator = engine.make_evaluator(spec.base.kind, base_data=base_data,
                                          base_path=None if base_path is None else str(base_path))
    except SpecError as exc:
        raise _fail(exc.message, ("base",) + ((exc.key.split(".")[-1],) if exc.key else ()), lines) from None
    check_path = getattr(evaluator, "check_path", None)
    build = getattr(evaluator, "build_problem", None)
    if build is not None and spec.base.kind in ("verify", "archgen"):
        # the base spec, then each base.fixed value, must give a valid spec before any grid value is
        # tried: an error is blamed on base.spec or on the fixed key that broke it
        data, loc = read_base_spec(base_path, lines), ("base", "spec")
        for name in [None, *spec.base.fixed]:
            if name is not None:
                data, loc = engine.set_path(data, name, spec.base.fixed[name]), ("base", "fixed", name)
            try:
                build(data)
            except SpecError as exc:
                raise _fail(f"the base spec {'' if name is None else 'with this value '}is invalid: "
                            f"{exc.one_line()}", loc, lines) from None
            except BendactError:
                pass  # structurally valid, infeasible as it stands: the grid values decide

    fixed: dict[str, float] = {}
    for name, value in (spec.base.fixed.items() if spec.base.kind not in ("verify", "archgen") else ()):
        loc = ("base", "fixed", name)
        info = evaluator.parameter_info(name)
        if info is None:
            raise _fail(f"unknown parameter '{name}'; known: {', '.join(evaluator.parameter_names())}", loc, lines)
        try:
            fixed[name] = _to_si(value, info.dimension)
        except UnitError as exc:
            raise _fail(str(exc), loc, lines) from None
        if check_path is not None:
            try:
                check_path(name, fixed[name])
            except SpecError as exc:
                raise _fail(exc.message, loc, lines) from None

    axes: list[engine.GridAxis] = []
    seen: set[str] = set()
    for i, p in enumerate(spec.parameters):
        loc = ("parameters", i)
        info = evaluator.parameter_info(p.name)
        if info is None:
            raise _fail(
                f"unknown parameter '{p.name}'; known: {', '.join(evaluator.parameter_names())}"
                + ("" if spec.base.kind == "analytical" else " or a dotted path into the base spec"),
                loc + ("name",),
                lines,
            )
        if p.name in seen or p.name in fixed:
            raise _fail(f"parameter '{p.name}' is given twice (grid axis or base.fixed)", loc + ("name",), lines)
        seen.add(p.name)
        for field in ("start", "stop"):  # a bad end of a range is blamed on that end
            if getattr(p, field) is not None:
                try:
                    _to_si(getattr(p, field), info.dimension)
                except (UnitError, ValueError) as exc:
                    raise _fail(str(exc), loc + (field,), lines) from None
        for j, v in enumerate(p.values or []):
            try:
                _to_si(v, info.dimension)
            except (UnitError, ValueError) as exc:
                raise _fail(str(exc), loc + ("values", j), lines) from None
        try:
            values = resolve_values(p, info.dimension)
        except (UnitError, ValueError) as exc:
            raise _fail(str(exc), loc + ("values" if p.values is not None else "start",), lines) from None
        if info.dimension is None:  # a dotted path: the dimension is that of the values written
            first = p.values[0] if p.values else p.start
            dim = parse_any_quantity(first)[1] if first is not None else None
            if dim is not None and hasattr(evaluator, "_known"):
                info = type(info)(info.name, dim, DIMENSIONS[dim][1], info.description)
                evaluator._known[p.name] = info
        if check_path is not None:
            try:
                check_path(p.name, float(values[0]))
            except SpecError as exc:
                raise _fail(exc.message, loc + ("name",), lines) from None
        axes.append(engine.GridAxis(name=p.name, values=values, unit=info.unit))

    available = evaluator.quantity_names()
    record = list(spec.record) if spec.record is not None else list(available)
    for j, q in enumerate(record):
        if q not in available:
            raise _fail(f"unknown quantity '{q}'; recordable: {', '.join(available)}", ("record", j), lines)

    limits: dict[str, engine.Limit] = {}
    for q, lim in spec.limits.items():
        loc = ("limits", q)
        if q not in available:
            raise _fail(f"unknown quantity '{q}'; recordable: {', '.join(available)}", loc, lines)
        if q not in record:
            record.append(q)
        dim = evaluator.quantities[q].dimension
        bounds = []
        for side in ("min", "max"):
            value = getattr(lim, side)
            if value is None:
                bounds.append(None)
                continue
            try:
                bounds.append(parse_quantity(value, dim))
            except UnitError as exc:
                raise _fail(f"{exc} (the unit of '{q}' is {evaluator.quantities[q].unit})", loc + (side,), lines) from None
        if bounds[0] is not None and bounds[1] is not None and bounds[0] > bounds[1]:
            raise _fail("'min' is larger than 'max'", loc, lines)
        limits[q] = engine.Limit(quantity=q, min=bounds[0], max=bounds[1], label=lim.label)

    grid_names = [a.name for a in axes]
    known = set(grid_names) | set(record)
    for f_index, fig in enumerate(spec.figures):
        loc = ("figures", f_index)
        if fig.kind == "contour" and not isinstance(fig.y, str):
            raise _fail("a contour figure takes one grid parameter as 'y'", loc + ("y",), lines)
        if isinstance(fig.y, list) and fig.style is not None:
            raise _fail("with several 'y' quantities the line style shows the quantity: drop 'style'",
                        loc + ("style",), lines)
        for field in ("x", "y", "family", "style", "panels"):
            value = getattr(fig, field)
            for name in (value if isinstance(value, list) else [value]):
                if name is not None and name not in (grid_names if field != "y" else known):
                    allowed = grid_names if field != "y" else sorted(known)
                    raise _fail(f"'{name}' is not a grid parameter{'' if field != 'y' else ' or recorded quantity'}; "
                                f"allowed: {', '.join(allowed)}", loc + (field,), lines)
        if fig.z is not None and fig.z not in record:
            raise _fail(f"'{fig.z}' is not a recorded quantity; recorded: {', '.join(record)}", loc + ("z",), lines)
        for name in fig.select:
            if name not in grid_names:
                raise _fail(f"'{name}' is not a grid parameter", loc + ("select", name), lines)
        for s_index, shade in enumerate(fig.shade or []):
            for lname in shade.limits:
                if lname not in limits:
                    raise _fail(f"'{lname}' is not a key of 'limits'", loc + ("shade", s_index, "limits"), lines)

    return engine.SweepProblem(
        evaluator=evaluator,
        axes=tuple(axes),
        fixed=fixed,
        record=tuple(record),
        limits=limits,
        chunk_size=spec.chunk_size,
    )


def resolve_select(fig: FigureSpec, problem) -> dict[str, float]:
    """SI values of a figure's ``select`` (grid parameters held at a value)."""
    out = {}
    for name, value in fig.select.items():
        info = problem.evaluator.parameter_info(name)
        out[name] = _to_si(value, info.dimension if info else None)
    return out
