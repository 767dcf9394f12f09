"""Figures of ``bendact sweep``: line families and contour maps with labelled levels and shaded
feasible regions.  Input: a :class:`bendact_cli.design.sweep.SweepResult` and a figure spec."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from bendact_cli.errors import SpecError
from bendact_cli.plots.common import new_figure
from bendact_cli.spec.units import parse_quantity

LINESTYLES = ["-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1))]
SHADE_COLORS = ["tab:green", "tab:blue", "tab:orange", "tab:red", "tab:purple"]

PRETTY = {
    "inflexion_angle": "inflexion angle θ0",
    "rod_slenderness": "rod slenderness λ̄",
    "shape_factor": "shape factor Ψ",
    "fu_over_E": "fu / E",
    "utilisation": "utilisation ratio",
    "utilisation_midspan": "utilisation ratio (midspan)",
    "axial_share": "share of the axial term",
    "min_rod_slenderness": "minimum rod slenderness λ̄",
    "rise_to_span": "rise-to-span f/a",
    "cable_to_rod_slenderness": "λ̄c / λ̄",
    "cable_slenderness": "cable slenderness λ̄c",
    "hq_over_hm": "hq / hm",
    "force_ratio": "T1 / T0",
    "deviator_quarter_over_T0": "quarter deviator force / T0",
    "deviator_midspan_over_T0": "midspan deviator force / T0",
    "span_over_deflection": "L / v",
    "activation_stress_ratio": "activation stress σ / fu",
    "stiffness_increase": "stiffness increase ΔK",
    "uls_utilisation": "ULS utilisation",
    "cable_force_outer": "outer cable force T0",
}


def _label_axes(ax, fig, xlabel: str, ylabel: str) -> None:
    """Axis labels and the log scales a figure spec asks for."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if fig.log_x:
        ax.set_xscale("log")
    if fig.log_y:
        ax.set_yscale("log")


def _dimension(result, name: str) -> str | None:
    ev = result.problem.evaluator
    info = ev.parameter_info(name)
    if info is not None:
        return info.dimension
    q = ev.quantities.get(name)
    return q.dimension if q is not None else None


def _unit_of(result, name: str) -> str:
    ev = result.problem.evaluator
    info = ev.parameter_info(name)
    if info is not None:
        return info.unit
    return ev.quantities[name].unit


def _display(result, name: str, unit: str | None, key: str) -> tuple[float, str]:
    """(divisor, label) for showing ``name`` in ``unit`` (None = SI)."""
    label = PRETTY.get(name, name.replace("_", " "))
    if unit is None:
        si = _unit_of(result, name)
        return 1.0, label if si == "-" else f"{label} [{si}]"
    dim = _dimension(result, name) or "dimensionless"
    try:
        factor = parse_quantity(f"1 {unit}", dim)
    except ValueError as exc:
        raise SpecError(f"cannot show '{name}' in '{unit}': {exc}", key=key) from None
    return factor, f"{label} [{unit}]"


def _column(result, name: str) -> np.ndarray:
    return result.parameters[name] if name in result.parameters else result.values[name]


def _selection(fig, result, select: Mapping[str, float], free: set[str], key: str) -> np.ndarray:
    """Mask of the points shown: selected parameters at the grid value nearest to the requested one;
    every other grid parameter not in ``free`` must then take a single value."""
    mask = np.ones(result.status.size, dtype=bool)
    for name, value in select.items():
        grid = result.problem.axis(name).values
        nearest = grid[np.argmin(np.abs(grid - value))]
        mask &= result.parameters[name] == nearest
    for a in result.problem.axes:
        if a.name in free or a.name in select:
            continue
        if np.unique(result.parameters[a.name][mask]).size > 1:
            raise SpecError(
                f"grid parameter '{a.name}' has several values in this figure: add it to 'select', "
                f"'family', 'style' or 'panels'",
                key=key,
            )
    return mask


def _fmt(value: float, name: str, result) -> str:
    dim = _dimension(result, name)
    if dim == "angle":
        return f"{np.degrees(value):.3g}°"
    return f"{value:.4g}"


def _panels(fig, result, mask):
    if fig.panels is None:
        return [(None, mask)]
    values = np.unique(result.parameters[fig.panels][mask])
    return [(v, mask & (result.parameters[fig.panels] == v)) for v in values]


def draw_lines(fig, result, select: Mapping[str, float], key: str):
    free = {fig.x, fig.family, fig.style, fig.panels} - {None}
    mask = _selection(fig, result, select, free, key)
    panels = _panels(fig, result, mask)
    figure, axes = new_figure(6.4 * min(len(panels), 2), 4.2 * ((len(panels) + 1) // 2), nrows=(len(panels) + 1) // 2,
                              ncols=min(len(panels), 2), squeeze=False)
    xdiv, xlabel = _display(result, fig.x, fig.x_unit, key + ".x_unit")
    ys = fig.y if isinstance(fig.y, list) else [fig.y]
    ydiv, ylabel = _display(result, ys[0], fig.y_unit, key + ".y_unit")
    if len(ys) > 1:
        ylabel = ylabel.replace(PRETTY.get(ys[0], ys[0].replace("_", " ")), ", ".join(
            PRETTY.get(y, y.replace("_", " ")) for y in ys))
    limit = result.problem.limits.get(ys[0]) if len(ys) == 1 else None
    for ax, (pval, pmask) in zip(axes.flat, panels):
        fam_vals = np.unique(result.parameters[fig.family][pmask]) if fig.family else [None]
        sty_vals = np.unique(result.parameters[fig.style][pmask]) if fig.style else [None]
        if len(ys) > 1:
            sty_vals = ys
        cmap = __import__("matplotlib").colormaps["viridis"]
        for fi, fv in enumerate(fam_vals):
            for si, sv in enumerate(sty_vals):
                m = pmask.copy()
                if fv is not None:
                    m &= result.parameters[fig.family] == fv
                if sv is not None and len(ys) == 1:
                    m &= result.parameters[fig.style] == sv
                x = result.parameters[fig.x][m]
                y = _column(result, sv if len(ys) > 1 else ys[0])[m]
                order = np.argsort(x)
                parts = []
                if len(ys) > 1:
                    parts.append(PRETTY.get(sv, sv.replace("_", " ")))
                if fv is not None:
                    parts.append(f"{PRETTY.get(fig.family, fig.family).split()[-1]} = {_fmt(fv, fig.family, result)}")
                if sv is not None and len(ys) == 1:
                    parts.append(f"{PRETTY.get(fig.style, fig.style).split()[-1]} = {_fmt(sv, fig.style, result)}")
                color = cmap(fi / max(len(fam_vals) - 1, 1) * 0.9) if fv is not None else None
                ax.plot(x[order] / xdiv, y[order] / ydiv, color=color, linestyle=LINESTYLES[si % len(LINESTYLES)],
                        label=", ".join(parts) or None)
                failed = result.status[m] != "ok"
                if np.any(failed):
                    ax.plot(x[failed] / xdiv, np.zeros(np.sum(failed)), "x", color="tab:red", ms=4)
        if limit is not None:
            for bound in (limit.min, limit.max):
                if bound is not None:
                    ax.axhline(bound / ydiv, color="k", linestyle="--", linewidth=0.9, label=limit.describe())
        _label_axes(ax, fig, xlabel, ylabel)
        if pval is not None:
            ax.set_title(f"{PRETTY.get(fig.panels, fig.panels)} = {_fmt(pval, fig.panels, result)}")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, ncol=2 if len(fam_vals) * len(sty_vals) > 6 else 1)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    if fig.title:
        figure.suptitle(fig.title)
    figure.tight_layout()
    return figure


def draw_contour(fig, result, select: Mapping[str, float], key: str):
    free = {fig.x, fig.y, fig.panels} - {None}
    mask = _selection(fig, result, select, free, key)
    panels = _panels(fig, result, mask)
    ncols = min(len(panels), 2)
    nrows = (len(panels) + 1) // 2
    figure, axes = new_figure(6.0 * ncols, 4.6 * nrows, nrows=nrows, ncols=ncols, squeeze=False)
    xdiv, xlabel = _display(result, fig.x, fig.x_unit, key + ".x_unit")
    ydiv, ylabel = _display(result, fig.y, fig.y_unit, key + ".y_unit")
    shades = fig.shade
    if shades is None and result.problem.limits:
        shades = [type("S", (), {"limits": list(result.problem.limits), "label": "feasible", "color": None})()]
    xs = result.problem.axis(fig.x).values
    ys = result.problem.axis(fig.y).values
    for ax, (pval, pmask) in zip(axes.flat, panels):
        # (len(ys), len(xs)) arrays from the selected points
        ix = np.searchsorted(np.sort(xs), result.parameters[fig.x][pmask])
        iy = np.searchsorted(np.sort(ys), result.parameters[fig.y][pmask])
        X, Y = np.meshgrid(np.sort(xs) / xdiv, np.sort(ys) / ydiv)

        def grid_of(values):
            g = np.full((ys.size, xs.size), np.nan)
            g[iy, ix] = values[pmask]
            return g

        handles = []
        import matplotlib.patches as mpatches

        for si, shade in enumerate(shades or []):
            margin = grid_of(result.limit_margin(shade.limits))
            color = shade.color or SHADE_COLORS[si % len(SHADE_COLORS)]
            finite = margin[np.isfinite(margin)]
            if finite.size and finite.max() >= 0:
                top = max(finite.max(), 0.0) * 1.01 + 1e-12
                masked = np.ma.masked_invalid(np.clip(margin, None, top))
                ax.contourf(X, Y, masked, levels=[0.0, top], colors=[color], alpha=0.25)
                if finite.min() < 0:
                    ax.contour(X, Y, masked, levels=[0.0], colors=[color], linewidths=1.2)
            handles.append(mpatches.Patch(color=color, alpha=0.35, label=shade.label or " & ".join(shade.limits)))
        if fig.z is not None:
            zdiv, zlabel = _display(result, fig.z, fig.z_unit, key + ".z_unit")
            Z = grid_of(result.values[fig.z]) / zdiv
            if np.any(np.isfinite(Z)):
                levels = fig.levels
                finite = Z[np.isfinite(Z)]
                if levels is not None:
                    levels = sorted(lv for lv in levels if finite.min() <= lv <= finite.max()) or None
                cs = ax.contour(X, Y, np.ma.masked_invalid(Z), levels=levels if levels else 8, colors="k",
                                linewidths=0.9)
                ax.clabel(cs, inline=True, fontsize=7, fmt=lambda v: fig.level_format.format(v))
            ax.set_title(zlabel if pval is None else f"{zlabel}, {PRETTY.get(fig.panels, fig.panels)} = "
                         f"{_fmt(pval, fig.panels, result)}", fontsize=9)
        elif pval is not None:
            ax.set_title(f"{PRETTY.get(fig.panels, fig.panels)} = {_fmt(pval, fig.panels, result)}", fontsize=9)
        failed = grid_of((result.status != "ok").astype(float))
        if np.any(failed == 1):
            ax.plot(X[failed == 1], Y[failed == 1], "x", color="tab:red", ms=3, label="failed point")
            handles.append(ax.lines[-1])
        _label_axes(ax, fig, xlabel, ylabel)
        if handles:
            ax.legend(handles=handles, fontsize=7, loc="best")
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    if fig.title:
        figure.suptitle(fig.title)
    figure.tight_layout()
    return figure


def check_figure(fig, problem, select: Mapping[str, float] | None = None, key: str = "figures") -> None:
    """Raise SpecError before the sweep runs if the figure leaves a grid parameter undetermined
    (the same rule as when drawing) or asks for a display unit of the wrong dimension."""
    select = select or {}
    free = {fig.x, fig.family, fig.style, fig.panels} - {None}
    if fig.kind == "contour":
        free |= {fig.y}
    for a in problem.axes:
        if a.name not in free and a.name not in select and a.values.size > 1:
            raise SpecError(f"grid parameter '{a.name}' has several values in this figure: add it to 'select', "
                            f"'family', 'style' or 'panels'", key=key)
    probe = type("Probe", (), {"problem": problem})()
    for field in ("x", "y", "z"):
        name = getattr(fig, field)
        unit = getattr(fig, f"{field}_unit")
        if name is not None and unit is not None:
            _display(probe, name[0] if isinstance(name, list) else name, unit, f"{key}.{field}_unit")


def draw_figure(fig, result, select: Mapping[str, float] | None = None, key: str = "figures"):
    """The matplotlib figure for one figure spec (``kind`` lines or contour)."""
    select = select or {}
    if fig.kind == "lines":
        return draw_lines(fig, result, select, key)
    return draw_contour(fig, result, select, key)


def summary_rows(result) -> list[dict[str, Any]]:  # pragma: no cover - convenience for reports
    return [{"status": s, "count": int(np.sum(result.status == s))} for s in np.unique(result.status)]
