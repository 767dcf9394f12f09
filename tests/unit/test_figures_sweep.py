"""Figures of ``bendact sweep`` (issue 11, Figures): read through matplotlib's objects (labels, legend
texts, titles, hatches, clipping, legend placement), never by comparing pixels.

Results are built from the shipped analytical configs (closed forms, fast) or assembled directly
from an evaluator and arrays (tied-arch and verify kinds: the figure code reads only the arrays).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pytest
import yaml

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bendact_cli.design import sweep as sw  # noqa: E402
from bendact_cli.plots import sweep as ps  # noqa: E402
from bendact_cli.spec.sweep import FigureSpec, load_sweep_spec, resolve_select, resolve_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def run_config(stem: str):
    path = CONFIGS / f"{stem}.yaml"
    spec, lines, _ = load_sweep_spec(path)
    problem = resolve_sweep(spec, lines, path)
    return spec, problem, sw.run_sweep(problem)


def draw_config(stem: str, index: int = 0):
    spec, problem, result = run_config(stem)
    fig = spec.figures[index]
    return ps.draw_figure(fig, result, resolve_select(fig, problem), name=spec.name), result


def fake_result(evaluator, axes: dict, values: dict, limits=None, status=None):
    """A SweepResult over the full grid of ``axes`` (name -> SI values); ``values``: quantity ->
    function of the parameter arrays."""
    grid = [sw.GridAxis(n, np.asarray(v, float)) for n, v in axes.items()]
    problem = sw.SweepProblem(evaluator, tuple(grid), {}, tuple(values), limits or {})
    mesh = np.meshgrid(*[a.values for a in grid], indexing="ij")
    params = {a.name: m.ravel() for a, m in zip(grid, mesh)}
    vals = {q: np.asarray(f(params), float) for q, f in values.items()}
    n = mesh[0].size
    st = np.full(n, "ok", dtype=object) if status is None else status(params)
    for q in vals:
        vals[q] = np.where(st == "ok", vals[q], np.nan)
    return sw.SweepResult(problem, params, vals, st, np.full(n, "", dtype=object), np.ones(n, bool), {})


def figure_legend_texts(figure) -> list[str]:
    texts = [t.get_text() for leg in figure.legends for t in leg.get_texts()]
    for ax in figure.axes:
        if ax.get_legend() is not None:
            texts += [t.get_text() for t in ax.get_legend().get_texts()]
    return texts


def data_points_under_legends(figure) -> int:
    """Number of drawn data points (lines' vertices, in display coordinates) inside a legend's box."""
    figure.canvas.draw()
    boxes = [leg.get_window_extent() for leg in figure.legends]
    boxes += [ax.get_legend().get_window_extent() for ax in figure.axes if ax.get_legend() is not None]
    count = 0
    for ax in figure.axes:
        for line in ax.get_lines():
            xy = line.get_transform().transform(np.column_stack(line.get_data()).astype(float))
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            for b in boxes:
                count += int(np.sum((xy[:, 0] > b.x0) & (xy[:, 0] < b.x1) & (xy[:, 1] > b.y0) & (xy[:, 1] < b.y1)))
    return count


# ------------------------------------------------------------------ readable names and units


def test_fig41_legend_names_the_material_ratio_not_its_last_word():
    """Fig. 41 read 'E = 0.0025' (the last word of 'fu / E'): the family is fu/E, one entry per value,
    panels titled by the rod slenderness."""
    figure, _ = draw_config("sweep_fig41")
    texts = figure_legend_texts(figure)
    assert texts == ["fu/E = 0.0025", "fu/E = 0.005", "fu/E = 0.01", "fu/E = 0.01333", "fu/E = 0.02"]
    titles = [ax.get_title() for ax in figure.axes if ax.get_visible()]
    assert titles == ["λ̄ = 0.5", "λ̄ = 1", "λ̄ = 2", "λ̄ = 3"]
    assert figure.axes[0].get_xlabel() == "inflexion angle θ0 [rad]"
    assert figure._suptitle.get_text().startswith("Fig. 41")
    assert data_points_under_legends(figure) == 0


@pytest.mark.parametrize("name, symbol", [
    ("hq_over_hm", "hq/hm"), ("cable_to_rod_slenderness", "λ̄c/λ̄"), ("fu_over_E", "fu/E"),
    ("rod_slenderness", "λ̄"), ("cables.diameter", "d"), ("alpha[0]", "α0"),
    ("some.unknown_path", "some.unknown_path"),
])
def test_every_family_parameter_has_its_own_symbol(name, symbol):
    """One readable label per parameter; an unknown one keeps its full name (never 'hm', 'λ̄')."""
    assert ps.label_of(name)[1] == symbol


def test_tied_arch_family_legends_with_units_and_full_symbols():
    """hq/hm and λ̄c/λ̄ families (Figs. 77, 54) and a dimensional family (rod length in m)."""
    ev = sw.TiedArchEvaluator()
    res = fake_result(ev, {"cable_to_rod_slenderness": [5, 15], "hq_over_hm": [0.6, 0.75, 0.9],
                           "rod_length": [4.0, 10.0]},
                      {"span_over_deflection": lambda p: 300 + 100 * p["hq_over_hm"] * p["cable_to_rod_slenderness"]})
    fig = FigureSpec(file="a.png", kind="lines", x="hq_over_hm", y="span_over_deflection",
                     family="cable_to_rod_slenderness", style="rod_length")
    figure = ps.draw_figure(fig, res, {}, name="fig77_78")
    texts = figure_legend_texts(figure)
    assert texts == ["λ̄c/λ̄ = 5, L = 4 m", "λ̄c/λ̄ = 5, L = 10 m", "λ̄c/λ̄ = 15, L = 4 m", "λ̄c/λ̄ = 15, L = 10 m"]
    ax = figure.axes[0]
    assert ax.get_xlabel() == "deviator length ratio hq/hm"
    assert ax.get_ylabel() == "span-to-deflection ratio L/v (frequent load)"
    # no spec title: the title says what the figure shows, with the sweep's name
    assert figure._suptitle.get_text() == ("fig77_78: span-to-deflection ratio L/v (frequent load) vs "
                                           "deviator length ratio hq/hm")


def verify_result():
    ev = sw.VerifySpecEvaluator(base_data={}, build_problem=None)
    for name, dim, unit in (("activation.T0", "force", "N"), ("cables.diameter", "length", "m")):
        ev._known[name] = sw.ParameterInfo(name, dim, unit)
    return fake_result(ev, {"cables.diameter": [0.006, 0.010], "activation.T0": [2475.0, 11678.0, 23629.0]},
                       {"deflection_max": lambda p: 1e-3 * (12 - p["activation.T0"] / 5e3) * 6e-3 / p["cables.diameter"],
                        "cable_activation_min": lambda p: 0.05 + p["activation.T0"] / 1e5},
                       limits={"cable_activation_min": sw.Limit("cable_activation_min", min=0.1)})


def test_verify_sweep_deflection_in_mm_is_accepted_converted_and_labelled():
    """deflection_max is a length: y_unit mm was rejected ('expected a dimensionless') and the unit
    was dropped from the label, because a spec-path evaluator takes any word for a path."""
    res = verify_result()
    fig = FigureSpec(file="d.png", kind="lines", x="activation.T0", x_unit="kN", y="deflection_max", y_unit="mm",
                     family="cables.diameter")
    ps.check_figure(fig, res.problem, {})              # the spec check accepts it
    figure = ps.draw_figure(fig, res, {}, name="verify_table24")
    ax = figure.axes[0]
    assert ax.get_ylabel() == "largest checked deflection v [mm]"
    assert ax.get_xlabel() == "outer cable force T0 [kN]"
    assert figure_legend_texts(figure) == ["d = 6 mm", "d = 10 mm"]
    x, y = ax.get_lines()[0].get_data()
    np.testing.assert_allclose(x, [2.475, 11.678, 23.629])
    np.testing.assert_allclose(y, 1e3 * res.values["deflection_max"][:3])
    # without a unit the SI unit is shown, not dropped
    fig_si = FigureSpec(file="e.png", kind="lines", x="activation.T0", y="deflection_max", family="cables.diameter")
    assert ps.draw_figure(fig_si, res, {}).axes[0].get_ylabel() == "largest checked deflection v [m]"
    # a wrong dimension is still refused, naming the key
    from bendact_cli.errors import SpecError
    bad = FigureSpec(file="f.png", kind="lines", x="activation.T0", y="deflection_max", y_unit="kN",
                     family="cables.diameter")
    with pytest.raises(SpecError, match="cannot show 'deflection_max' in 'kN'"):
        ps.check_figure(bad, res.problem, {}, key="figures[0]")


def test_limit_without_label_reads_as_words_not_as_a_raw_name():
    """'0.1 <= cable_activation_min' becomes 'smallest cable activation check value ≥ 0.1'."""
    res = verify_result()
    fig = FigureSpec(file="c.png", kind="lines", x="activation.T0", x_unit="kN", y="cable_activation_min",
                     family="cables.diameter")
    texts = figure_legend_texts(ps.draw_figure(fig, res, {}))
    assert "smallest cable activation check value ≥ 0.1" in texts
    assert not any("cable_activation_min" in t for t in texts)
    lim = sw.Limit("deflection_max", max=0.02)
    assert ps.limit_label(res, lim) == "largest checked deflection v ≤ 20 mm"
    assert ps.limit_label(res, sw.Limit("deflection_max", max=0.02, label="v <= 20 mm")) == "v <= 20 mm"


# ------------------------------------------------------------------ Fig. 40 sampling


def _max_turn_deg(line) -> float:
    """Largest change of direction between consecutive segments of a drawn line, in display space."""
    xy = line.get_transform().transform(np.column_stack(line.get_data()).astype(float))
    d = np.diff(xy, axis=0)
    ang = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    return float(np.max(np.abs(np.diff(ang))))


def test_fig40_has_no_sampling_kink_on_its_log_axis():
    """The grid was linear (step 0.01 rad) on a log x axis: the first decade was one straight segment
    and the curves turned by up to ~20° at 0.011 rad.  Log sampling: every turn is small."""
    figure, _ = draw_config("sweep_fig40")
    figure.canvas.draw()
    ax = figure.axes[0]
    assert ax.get_xscale() == "log"
    turns = [_max_turn_deg(line) for line in ax.get_lines() if line.get_label() != "failed point"]
    assert len(turns) == 6 and max(turns) < 3.0, turns


def test_shipped_log_axes_are_log_sampled():
    """Every shipped lines figure with a log x axis: no grid step covers more than 5 % of the decades
    shown (the cause of the Fig. 40 kink, for every config)."""
    checked = 0
    for path in sorted(CONFIGS.glob("sweep_*.yaml")):
        data = yaml.safe_load(path.read_text())
        for fig in data.get("figures", []):
            if not fig.get("log_x"):
                continue
            axis = next(p for p in data["parameters"] if p["name"] == fig["x"])
            values = (np.geomspace(axis["start"], axis["stop"], axis["num"]) if axis.get("scale") == "log"
                      else np.linspace(axis["start"], axis["stop"], axis["num"])) if "values" not in axis \
                else np.asarray(axis["values"], float)
            steps = np.diff(np.log10(values))
            assert steps.max() <= 0.05 * np.log10(values[-1] / values[0]), (path.name, fig["file"])
            checked += 1
    assert checked >= 1


# ------------------------------------------------------------------ legends, fills, failed points


def test_legends_do_not_cover_data_in_the_shipped_line_figures():
    for stem in ("sweep_fig38", "sweep_fig40", "sweep_eq95_min_slenderness"):
        figure, _ = draw_config(stem)
        assert figure.legends or any(ax.get_legend() for ax in figure.axes), stem
        assert data_points_under_legends(figure) == 0, stem
        plt.close(figure)


def fig54_like_result():
    """Four overlapping limit regions over (λ̄, f/a), two panels, a few failed points (the Fig. 54 layout)."""
    ev = sw.TiedArchEvaluator()
    limits = {
        "rise_to_span_achieved": sw.Limit("rise_to_span_achieved", max=0.05, label="f/a <= 5 %"),
        "span_over_deflection": sw.Limit("span_over_deflection", min=500),
        "cable_stress_ratio_activation_min": sw.Limit("cable_stress_ratio_activation_min", min=0.1),
        "cable_stress_ratio_sls_max": sw.Limit("cable_stress_ratio_sls_max", max=0.7),
        "uls_utilisation": sw.Limit("uls_utilisation", max=1.0),
    }
    return fake_result(
        ev, {"cable_to_rod_slenderness": [5, 15], "rod_slenderness": np.linspace(0.5, 2.5, 9),
             "rise_to_span": np.linspace(0.01, 0.08, 8)},
        {"rise_to_span_achieved": lambda p: p["rise_to_span"],
         "span_over_deflection": lambda p: 1500 / p["rod_slenderness"] * (1 + 5 * p["rise_to_span"]),
         "cable_stress_ratio_activation_min": lambda p: 0.05 + 2 * p["rise_to_span"],
         "cable_stress_ratio_sls_max": lambda p: 0.2 + 4 * p["rise_to_span"] + 0.01 * p["cable_to_rod_slenderness"],
         "uls_utilisation": lambda p: 0.4 * p["rod_slenderness"] + 3 * p["rise_to_span"]},
        limits=limits,
        status=lambda p: np.where((p["rod_slenderness"] == 2.5) & (p["rise_to_span"] >= 0.07), "not_converged",
                                  "ok").astype(object))


def test_fig54_regions_are_hatched_and_each_legend_entry_matches_its_region():
    """Overlapping translucent fills mixed into colours of no legend entry: every region is now drawn
    with its own hatch in its colour (no face colour), and its legend patch has that hatch and colour."""
    path = CONFIGS / "sweep_fig54.yaml"
    spec, _, _ = load_sweep_spec(path)
    fig = spec.figures[0]
    res = fig54_like_result()
    figure = ps.draw_figure(fig, res, {}, name=spec.name)
    legend = figure.legends[0]
    patches = legend.get_patches()
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels[:4] == [s.label for s in fig.shade] and labels[4] == "failed point"
    from matplotlib.colors import to_rgba
    for ax in [a for a in figure.axes if a.get_visible()]:
        fills = [c for c in ax.collections if any(getattr(c, "hatches", None) or [None])]
        assert len(fills) == 4
        for fill, patch, shade in zip(fills, patches, fig.shade):
            assert fill.hatches == [patch.get_hatch()]
            assert np.allclose(fill.get_edgecolor()[0], to_rgba(shade.color))           # hatch colour
            assert np.allclose(patch.get_edgecolor(), to_rgba(shade.color))
            assert fill.get_facecolor().size == 0 or np.all(fill.get_facecolor()[:, 3] == 0)  # no mixing fill
            assert patch.get_facecolor()[3] == 0
        assert len({f.hatches[0] for f in fills}) == 4
    # panels titled with the full parameter symbol
    assert [ax.get_title() for ax in figure.axes if ax.get_visible()] == ["λ̄c/λ̄ = 5", "λ̄c/λ̄ = 15"]
    assert data_points_under_legends(figure) == 0


def test_failed_point_markers_are_not_clipped_at_the_border():
    """Failed points lie on the grid border (λ̄ = 2.5 here, the x limit): drawn with clip_on=False."""
    res = fig54_like_result()
    fig = FigureSpec(file="m.png", kind="contour", x="rod_slenderness", y="rise_to_span", z="uls_utilisation",
                     panels="cable_to_rod_slenderness")
    figure = ps.draw_figure(fig, res, {})
    marks = [ln for ax in figure.axes for ln in ax.get_lines() if ln.get_label() == "failed point"]
    assert len(marks) == 2 and all(not m.get_clip_on() for m in marks)
    assert np.all(marks[0].get_xdata() == 2.5)
    # lines figures too: a failed point of a line family
    fig_l = FigureSpec(file="l.png", kind="lines", x="rod_slenderness", y="uls_utilisation",
                       family="rise_to_span", select={"cable_to_rod_slenderness": 5})
    figure = ps.draw_figure(fig_l, res, {"cable_to_rod_slenderness": 5.0})
    marks = [ln for ln in figure.axes[0].get_lines() if ln.get_label() == "failed point"]
    assert marks and all(not m.get_clip_on() for m in marks)
    assert "failed point" in figure_legend_texts(figure)
