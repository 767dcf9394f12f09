"""Figures of ``bendact sweep``: line families and contour maps with labelled levels and shaded
feasible regions.  Input: a :class:`bendact_cli.design.sweep.SweepResult` and a figure spec."""

from __future__ import annotations

from typing import Any, Mapping

import re

import matplotlib
import numpy as np

from bendact_cli.errors import SpecError
from bendact_cli.plots.common import new_figure
from bendact_cli.spec.units import parse_quantity

LINESTYLES = ["-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1))]
SHADE_COLORS = ["tab:green", "tab:blue", "tab:orange", "tab:red", "tab:purple"]

#: readable names of sweep parameters and quantities: name -> (axis label, legend symbol).  A name not
#: in the table is shown in full (never cut to its last word); units are added from the quantity's
#: dimension, so the labels here carry none.
LABELS: dict[str, tuple[str, str]] = {
    # analytical parameters (eqs. 88-95)
    "inflexion_angle": ("inflexion angle θ0", "θ0"),
    "rod_slenderness": ("rod slenderness λ̄", "λ̄"),
    "shape_factor": ("shape factor Ψ", "Ψ"),
    "fu_over_E": ("material ratio fu/E", "fu/E"),
    "E": ("Young's modulus E", "E"),
    "fu": ("strength fu", "fu"),
    "omega": ("section ω of the semi-wave", "ω"),
    "utilisation_limit": ("admissible activation utilisation", "utilisation limit"),
    # tied-arch parameters
    "rod_length": ("rod length L", "L"),
    "hm": ("midspan deviator length hm", "hm"),
    "hm_over_rod_length": ("midspan deviator length / rod length hm/L", "hm/L"),
    "hq_over_hm": ("deviator length ratio hq/hm", "hq/hm"),
    "rod_Di_over_De": ("rod diameter ratio Di/De", "Di/De"),
    "rod_E": ("rod Young's modulus E", "E"),
    "rod_fu": ("rod strength fu", "fu"),
    "rod_G": ("rod shear modulus G", "G"),
    "rise_to_span": ("rise-to-span f/a", "f/a"),
    "cable_E": ("cable Young's modulus Ec", "Ec"),
    "cable_fu": ("cable strength fus", "fus"),
    "cable_slenderness": ("cable slenderness λ̄c", "λ̄c"),
    "cable_to_rod_slenderness": ("cable-to-rod slenderness λ̄c/λ̄", "λ̄c/λ̄"),
    "cable_diameter": ("cable diameter d", "d"),
    "cable_activation_stress_ratio": ("cable stress after activation σc/fus", "σc/fus"),
    "q_k": ("pedestrian load qk", "qk"),
    "loaded_width_fraction": ("loaded width / L", "b/L"),
    "sls_factor": ("frequent SLS load factor", "ψ1"),
    "uls_factor": ("ULS load factor", "γQ"),
    "uls_half_span": ("half-span ULS pattern (1 = on)", "half-span ULS"),
    "elements_per_segment": ("rod elements per deviator spacing", "elements"),
    "flat_rise_to_span": ("f/a of the flat reference", "f/a flat"),
    # dotted paths of verify / archgen base specs
    "activation.T0": ("outer cable force T0", "T0"),
    "activation.rise_to_span": ("rise-to-span f/a", "f/a"),
    "cables.diameter": ("cable diameter d", "d"),
    "rod.section.De": ("rod outer diameter De", "De"),
    "rod.section.t": ("rod wall thickness t", "t"),
    "theta_inflexion0": ("inflexion angle θ0 of section 0", "θ0"),
    # analytical quantities
    "utilisation": ("utilisation ratio (eq. 93)", "utilisation"),
    "utilisation_midspan": ("utilisation ratio at midspan (eq. 94)", "utilisation"),
    "axial_term": ("axial term |N|/(fu A)", "axial"),
    "bending_term": ("bending term |M|/(fu W)", "bending"),
    "axial_share": ("share of the axial term in the utilisation", "axial share"),
    "min_rod_slenderness": ("minimum rod slenderness λ̄ (eq. 95)", "λ̄min"),
    "elastica_modulus": ("elastica modulus k", "k"),
    "semiwave_length_ratio": ("semi-wave length l/lc", "l/lc"),
    # tied-arch and verify quantities
    "force_ratio": ("cable force ratio T1/T0", "T1/T0"),
    "cable_force_outer": ("outer cable force T0", "T0"),
    "cable_force_inner": ("inner cable force T1", "T1"),
    "span": ("span a", "a"),
    "rise": ("rise f", "f"),
    "rise_to_span_achieved": ("rise-to-span f/a reached", "f/a"),
    "rod_De": ("rod outer diameter De", "De"),
    "rod_Di": ("rod inner diameter Di", "Di"),
    "rod_EI": ("rod bending stiffness EI", "EI"),
    "cable_diameter_used": ("cable diameter d", "d"),
    "cable_slenderness_used": ("cable slenderness λ̄c", "λ̄c"),
    "activation_stress_midspan": ("activation stress at midspan σ", "σ"),
    "activation_stress_ratio": ("activation stress at midspan σ/fu", "σ/fu"),
    "activation_stress_ratio_max": ("largest activation stress σ/fu", "σmax/fu"),
    "deviator_force_ratio": ("deviator force ratio quarter/midspan", "Dq/Dm"),
    "deviator_quarter_over_T0": ("quarter deviator compression / T0", "Dq/T0"),
    "deviator_midspan_over_T0": ("midspan deviator compression / T0", "Dm/T0"),
    "cable_stress_ratio_activation_min": ("smallest cable stress after activation σc/fus", "σc,min/fus"),
    "cable_stress_ratio_activation_max": ("largest cable stress after activation σc/fus", "σc,max/fus"),
    "deflection_sls_midspan": ("midspan deflection under the frequent load v", "v"),
    "deflection_sls_max": ("largest deflection under the frequent load v", "vmax"),
    "span_over_deflection": ("span-to-deflection ratio L/v (frequent load)", "L/v"),
    "cable_stress_ratio_sls_max": ("largest cable stress under SLS σc/fus", "σc,SLS/fus"),
    "stiffness_sls": ("SLS stiffness F/vmax", "K"),
    "stiffness_increase": ("stiffness increase ΔK over the flat rod", "ΔK"),
    "uls_utilisation": ("ULS utilisation of the rod", "ULS utilisation"),
    "rod_activation_utilisation": ("rod utilisation after activation", "rod activation"),
    "cable_activation_min": ("smallest cable activation check value", "cable activation"),
    "rod_uls_max": ("largest rod ULS utilisation", "rod ULS"),
    "cable_sls_max": ("largest cable SLS check value", "cable SLS"),
    "deflection_max": ("largest checked deflection v", "v"),
    "min_check_margin": ("smallest check margin", "margin"),
    "n_checks_failed": ("number of failed checks", "failed checks"),
    "checks_passed": ("all checks pass (1) or not (0)", "checks pass"),
    # archgen quantities
    "cable_sag": ("cable sag", "sag"),
    "T0": ("outer cable force T0", "T0"),
    "T1": ("second cable force T1", "T1"),
    "Q1": ("first deviator force Q1", "Q1"),
    "k0": ("elastica modulus k0 of section 0", "k0"),
    "k1": ("elastica modulus k1 of section 1", "k1"),
    "max_moment": ("largest bending moment |M|", "|M|max"),
    "deviator_force_max": ("largest deviator force", "|D|max"),
}

#: indexed entries of archgen specs: base name -> (label, symbol); "alpha[0]" -> "deviator direction α0"
_INDEXED = {"alpha": ("deviator direction α", "α"), "phi": ("angle between cables φ", "φ"),
            "EI": ("flexural stiffness EI", "EI"), "theta_prev": ("rod-cable angle θ", "θ"),
            "deviators.lengths": ("deviator length h", "h")}

#: display units of legend values and limits without an explicit unit (SI otherwise unreadable: 0.006 m)
_NICE_UNITS = {"angle": ("deg", "°"), "force": ("kN", "kN"), "stress": ("MPa", "MPa"), "moment": ("kN m", "kN m"),
               "flexural_stiffness": ("kN m^2", "kN m²"), "force_per_length": ("kN/m", "kN/m")}


def label_of(name: str) -> tuple[str, str]:
    """(axis label, legend symbol) of a parameter or quantity, without unit; the full name if unknown."""
    if name in LABELS:
        return LABELS[name]
    m = re.fullmatch(r"(.+)\[(\d+)\]", name)
    if m and m.group(1) in _INDEXED:
        text, sym = _INDEXED[m.group(1)]
        return f"{text}{m.group(2)}", f"{sym}{m.group(2)}"
    return name.replace("_", " "), name


def _label_axes(ax, fig, xlabel: str, ylabel: str) -> None:
    """Axis labels and the log scales a figure spec asks for."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if fig.log_x:
        ax.set_xscale("log")
    if fig.log_y:
        ax.set_yscale("log")


def _info(result, name: str):
    """ParameterInfo or QuantityInfo of ``name``: a grid axis or fixed value is a parameter, a recorded
    quantity is a quantity (a spec-path evaluator takes any dotted word for a parameter path, so the
    quantities must be looked up first unless the name is a grid axis)."""
    problem = result.problem
    ev = problem.evaluator
    if name in getattr(problem, "names", ()) or name in getattr(problem, "fixed", {}):
        return ev.parameter_info(name)
    if name in ev.quantities:
        return ev.quantities[name]
    return ev.parameter_info(name)


def _dimension(result, name: str) -> str | None:
    info = _info(result, name)
    return None if info is None else info.dimension


def _unit_of(result, name: str) -> str:
    info = _info(result, name)
    return "-" if info is None else info.unit


def _display(result, name: str, unit: str | None, key: str) -> tuple[float, str]:
    """(divisor, label) for showing ``name`` in ``unit`` (None = SI)."""
    label = label_of(name)[0]
    if unit is None:
        si = _unit_of(result, name)
        return 1.0, label if si == "-" else f"{label} [{si}]"
    dim = _dimension(result, name) or "dimensionless"
    try:
        factor = parse_quantity(f"1 {unit}", dim)
    except ValueError as exc:
        raise SpecError(f"cannot show '{name}' in '{unit}': {exc}", key=key) from None
    return factor, f"{label} [{unit}]"


def _nice_unit(dim: str | None, values) -> tuple[float, str]:
    """(divisor, unit text) to show values of dimension ``dim`` readably (mm below 1 m, kN, MPa, deg)."""
    if dim == "length":
        big = np.nanmax(np.abs(np.asarray(values, float))) if np.size(values) else 1.0
        return (1.0, "m") if big >= 1.0 else (1e-3, "mm")
    if dim == "stress":
        big = np.nanmax(np.abs(np.asarray(values, float))) if np.size(values) else 1.0
        return (1e9, "GPa") if big >= 1e9 else (1e6, "MPa")
    if dim in _NICE_UNITS:
        unit, text = _NICE_UNITS[dim]
        return parse_quantity(f"1 {unit}", dim), text
    return 1.0, ""


def _value_text(result, name: str, value: float, values=None) -> str:
    """``value`` of ``name`` with its unit, e.g. '6 mm', '30°', '0.0025'."""
    div, unit = _nice_unit(_dimension(result, name), values if values is not None else [value])
    if unit == "°":
        return f"{value / div:.4g}°"
    return f"{value / div:.4g}" + (f" {unit}" if unit else "")


def _legend_entry(result, name: str, value: float, values=None) -> str:
    """'fu/E = 0.0025', 'd = 6 mm', 'λ̄c/λ̄ = 15' for a family / style / panel value."""
    return f"{label_of(name)[1]} = {_value_text(result, name, value, values)}"


def limit_label(result, lim) -> str:
    """Readable label of a limit: the spec's ``label``, else 'largest cable SLS check value <= 0.7'."""
    if lim.label:
        return lim.label
    name = label_of(lim.quantity)[0]
    sides = [v for v in (lim.min, lim.max) if v is not None]
    texts = [_value_text(result, lim.quantity, v, sides) for v in sides]
    if lim.min is not None and lim.max is not None:
        return f"{texts[0]} ≤ {name} ≤ {texts[1]}"
    return f"{name} {'≥' if lim.min is not None else '≤'} {texts[0]}"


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


def _panels(fig, result, mask):
    if fig.panels is None:
        return [(None, mask)]
    values = np.unique(result.parameters[fig.panels][mask])
    return [(v, mask & (result.parameters[fig.panels] == v)) for v in values]


def _title(fig, name: str | None, default: str) -> str:
    """The spec's title, else what the figure shows prefixed by the sweep's name."""
    if fig.title:
        return fig.title
    return f"{name}: {default}" if name else default


def _figure_legend(figure, axes, extra=()) -> None:
    """One legend for the whole figure, outside the axes (right), so that it never covers data; the
    entries of every panel, each label once."""
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith("_") and lab not in labels:
                handles.append(h)
                labels.append(lab)
    for h in extra:
        if h.get_label() not in labels:
            handles.append(h)
            labels.append(h.get_label())
    if handles:
        figure.legend(handles, labels, loc="outside right upper", fontsize=7,
                      ncol=2 if len(handles) > 14 else 1)


def _failed_markers(ax, x, label="failed point"):
    """Failed points as red crosses on the x axis (at the bottom of the axes, whatever the y scale),
    not clipped at the border."""
    import matplotlib.transforms as mtransforms

    return ax.plot(x, np.zeros(np.size(x)), "x", color="tab:red", ms=5, mew=1.2, clip_on=False, zorder=5,
                   transform=mtransforms.blended_transform_factory(ax.transData, ax.transAxes), label=label)[0]


def draw_lines(fig, result, select: Mapping[str, float], key: str, name: str | None = None):
    free = {fig.x, fig.family, fig.style, fig.panels} - {None}
    mask = _selection(fig, result, select, free, key)
    panels = _panels(fig, result, mask)
    ncols, nrows = min(len(panels), 2), (len(panels) + 1) // 2
    figure, axes = new_figure(6.4 * ncols + 1.6, 4.2 * nrows, nrows=nrows, ncols=ncols, squeeze=False,
                              layout="constrained")
    xdiv, xlabel = _display(result, fig.x, fig.x_unit, key + ".x_unit")
    ys = fig.y if isinstance(fig.y, list) else [fig.y]
    ydiv, ylabel = _display(result, ys[0], fig.y_unit, key + ".y_unit")
    if len(ys) > 1:
        ylabel = ylabel.replace(label_of(ys[0])[0], ", ".join(label_of(y)[0] for y in ys))
    limit = result.problem.limits.get(ys[0]) if len(ys) == 1 else None
    cmap = matplotlib.colormaps["viridis"]
    all_fam = np.unique(result.parameters[fig.family][mask]) if fig.family else None
    all_sty = np.unique(result.parameters[fig.style][mask]) if fig.style else None
    for ax, (pval, pmask) in zip(axes.flat, panels):
        fam_vals = np.unique(result.parameters[fig.family][pmask]) if fig.family else [None]
        sty_vals = np.unique(result.parameters[fig.style][pmask]) if fig.style else [None]
        if len(ys) > 1:
            sty_vals = ys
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
                    parts.append(label_of(sv)[0])
                if fv is not None:
                    parts.append(_legend_entry(result, fig.family, fv, all_fam))
                if sv is not None and len(ys) == 1:
                    parts.append(_legend_entry(result, fig.style, sv, all_sty))
                ci = int(np.searchsorted(all_fam, fv)) if fv is not None else 0
                color = cmap(ci / max(len(all_fam) - 1, 1) * 0.9) if fv is not None else None
                ax.plot(x[order] / xdiv, y[order] / ydiv, color=color, linestyle=LINESTYLES[si % len(LINESTYLES)],
                        label=", ".join(parts) or None)        # a single line: the y label names it
                failed = result.status[m] != "ok"
                if np.any(failed):
                    _failed_markers(ax, x[failed] / xdiv)
        if limit is not None:
            for bound in (limit.min, limit.max):
                if bound is not None:
                    ax.axhline(bound / ydiv, color="k", linestyle="--", linewidth=0.9,
                               label=limit_label(result, limit))
        _label_axes(ax, fig, xlabel, ylabel)
        ax.margins(x=0.02)
        if pval is not None:
            ax.set_title(_legend_entry(result, fig.panels, pval), fontsize=9)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    _figure_legend(figure, list(axes.flat)[:len(panels)])
    figure.suptitle(_title(fig, name, f"{label_of(ys[0])[0] if len(ys) == 1 else ', '.join(label_of(y)[1] for y in ys)}"
                               f" vs {label_of(fig.x)[0]}"))
    return figure


#: hatches of the shaded regions (one per shade, in order): overlapping regions stay readable and each
#: region matches its legend entry (translucent fills would mix into colours of no entry)
HATCHES = ["///", "\\\\\\", "||", "--", "++", "xx", ".."]


def draw_contour(fig, result, select: Mapping[str, float], key: str, name: str | None = None):
    import matplotlib.patches as mpatches

    free = {fig.x, fig.y, fig.panels} - {None}
    mask = _selection(fig, result, select, free, key)
    panels = _panels(fig, result, mask)
    ncols = min(len(panels), 2)
    nrows = (len(panels) + 1) // 2
    figure, axes = new_figure(6.0 * ncols + 1.8, 4.6 * nrows, nrows=nrows, ncols=ncols, squeeze=False,
                              layout="constrained")
    xdiv, xlabel = _display(result, fig.x, fig.x_unit, key + ".x_unit")
    ydiv, ylabel = _display(result, fig.y, fig.y_unit, key + ".y_unit")
    shades = fig.shade
    if shades is None and result.problem.limits:
        shades = [type("S", (), {"limits": list(result.problem.limits), "label": "feasible (all limits)",
                                 "color": None})()]
    xs = result.problem.axis(fig.x).values
    ys = result.problem.axis(fig.y).values
    zlabel = None
    extra = []
    for si, shade in enumerate(shades or []):
        color = shade.color or SHADE_COLORS[si % len(SHADE_COLORS)]
        label = shade.label or " & ".join(limit_label(result, result.problem.limits[n]) for n in shade.limits)
        extra.append(mpatches.Patch(facecolor="none", edgecolor=color, hatch=HATCHES[si % len(HATCHES)],
                                    linewidth=1.4, label=label))
    failed_handle = None
    for ax, (pval, pmask) in zip(axes.flat, panels):
        # (len(ys), len(xs)) arrays from the selected points
        ix = np.searchsorted(np.sort(xs), result.parameters[fig.x][pmask])
        iy = np.searchsorted(np.sort(ys), result.parameters[fig.y][pmask])
        X, Y = np.meshgrid(np.sort(xs) / xdiv, np.sort(ys) / ydiv)

        def grid_of(values):
            g = np.full((ys.size, xs.size), np.nan)
            g[iy, ix] = values[pmask]
            return g

        for si, shade in enumerate(shades or []):
            margin = grid_of(result.limit_margin(shade.limits))
            color = shade.color or SHADE_COLORS[si % len(SHADE_COLORS)]
            finite = margin[np.isfinite(margin)]
            if finite.size and finite.max() >= 0:
                top = max(finite.max(), 0.0) * 1.01 + 1e-12
                masked = np.ma.masked_invalid(np.clip(margin, None, top))
                cs = ax.contourf(X, Y, masked, levels=[0.0, top], colors="none",
                                 hatches=[HATCHES[si % len(HATCHES)]])
                cs.set_edgecolor(color)         # the hatch colour
                cs.set_linewidth(0.0)
                if finite.min() < 0:            # the region's outline in its colour
                    ax.contour(X, Y, masked, levels=[0.0], colors=[color], linewidths=1.6)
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
        if pval is not None:
            ax.set_title(_legend_entry(result, fig.panels, pval), fontsize=9)
        failed = grid_of((result.status != "ok").astype(float))
        if np.any(failed == 1):
            failed_handle = ax.plot(X[failed == 1], Y[failed == 1], "x", color="tab:red", ms=4, clip_on=False,
                                    zorder=5, label="failed point")[0]
        _label_axes(ax, fig, xlabel, ylabel)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    if failed_handle is not None:
        extra.append(failed_handle)
    _figure_legend(figure, [], extra)
    default = ("contours of " + label_of(fig.z)[0] if fig.z is not None else "feasible regions") + \
        f" over {label_of(fig.x)[1]} and {label_of(fig.y)[1]}"
    title = _title(fig, name, default)
    if fig.z is not None and fig.title:
        title = f"{title}\ncontours: {zlabel}"
    figure.suptitle(title)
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


def draw_figure(fig, result, select: Mapping[str, float] | None = None, key: str = "figures",
                name: str | None = None):
    """The matplotlib figure for one figure spec (``kind`` lines or contour); ``name``: the sweep's name,
    in the title when the spec gives none."""
    select = select or {}
    if fig.kind == "lines":
        return draw_lines(fig, result, select, key, name)
    return draw_contour(fig, result, select, key, name)


def summary_rows(result) -> list[dict[str, Any]]:  # pragma: no cover - convenience for reports
    return [{"status": s, "count": int(np.sum(result.status == s))} for s in np.unique(result.status)]
