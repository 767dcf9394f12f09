"""Figures of ``bendact verify`` (issue 11): the activated shape tells its members apart in a legend;
the SLS deflection figure draws the SLS cases only, with the spec's L/... limit and the sign convention
on the axis.  Read through matplotlib's objects, on two arches (4 m Table 24 row 3 at L/1200 and
L/300 about the span; the 10 m section 5.5 example at L/500)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pytest
import yaml

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bendact_cli.cli.sweep import build_verify_problem  # noqa: E402
from bendact_cli.design.verify import run_verify  # noqa: E402
from bendact_cli.plots import verify as pv  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def outcome_of(stem: str, **checks):
    data = yaml.safe_load((CONFIGS / f"{stem}.yaml").read_text())
    data.setdefault("checks", {}).update(checks)
    data.setdefault("loads", {})["uls_patterns"] = ["symmetric"]
    return run_verify(build_verify_problem(data, str(CONFIGS / f"{stem}.yaml")))


CASES = {  # id -> (config, checks overrides, expected limit [m], expected limit text)
    "table24_L1200": ("verify_table24", {}, 4.0 / 1200, "L/1200"),
    "table24_a300": ("verify_table24", {"deflection_ratio": 300, "deflection_reference": "span"}, None, "a/300"),
    "section55_L500": ("verify_section55", {}, 10.0 / 500, "L/500"),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    stem, checks, limit, text = CASES[request.param]
    out = outcome_of(stem, **checks)
    if limit is None:
        limit = out.result.span / 300
    yield out, limit, text
    plt.close("all")


def test_sls_deflection_figure_shows_sls_cases_only_with_the_spec_limit(case):
    outcome, limit, text = case
    r = outcome.result
    assert any(n.startswith("uls") for n in r.cases)            # there is a ULS case to leave out
    fig = pv.deflected_shapes(r, outcome.checks)
    ax = fig.axes[0]
    labels = [ln.get_label() for ln in ax.get_lines()]
    sls = [n for n in r.cases if n.startswith("sls")]
    assert [lab for lab in labels if not lab.startswith("_") and not lab.startswith("limit")] == \
        [n.replace("_", " ") for n in sls]
    assert not any("uls" in lab for lab in labels)
    limit_lines = [ln for ln in ax.get_lines() if np.allclose(np.abs(ln.get_ydata()), limit * 1e3)]
    assert len(limit_lines) == 2                                 # ± L/..., the check takes |v|
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"limit {text} = {limit * 1e3:.3g} mm" in legend
    # the scale is set by the SLS curves and the limit, not by the (larger) ULS deflections
    lo, hi = sorted(ax.get_ylim())
    w_shown = max(np.max(np.abs(ln.get_ydata())) for ln in ax.get_lines())   # SLS curves and the limit
    # (1e-12: matplotlib's 5 % margins put the limit at 1.1 x w_shown give or take one rounding)
    assert max(abs(lo), abs(hi)) <= 1.1 * w_shown * (1 + 1e-12)
    # the sign convention is on the axis, and the axis is inverted so that down is down
    assert "positive downward" in ax.get_ylabel() and ax.yaxis_inverted()
    # the curves are the checked deflections: the midspan value matches the deflection check
    mid = max(c.value for c in outcome.checks if c.name.endswith(":midspan") and c.name.startswith("deflection:sls_sym"))
    curve = next(ln for ln in ax.get_lines() if ln.get_label() == "sls symmetric")
    s = curve.get_xdata()
    assert np.interp(0.5 * (s[0] + s[-1]), s, curve.get_ydata()) == pytest.approx(mid * 1e3, rel=2e-2)


def test_activated_shape_legend_tells_flat_state_rod_deviators_and_cables_apart(case):
    outcome, _, _ = case
    fig = pv.activated_shape(outcome.result)
    legend = fig.legends[0]
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts == ["flat configuration (before activation)", "rod (activated)", "deviators (activated)",
                     "cables (activated), force in kN"]
    handles = legend.legend_handles
    colours = [tuple(np.round(matplotlib.colors.to_rgba(h.get_color()), 3)) for h in handles]
    assert len(set(colours)) == 4                                # four distinguishable entries
    assert handles[0].get_linestyle() != handles[2].get_linestyle()  # flat (dashed) vs deviators (solid)
    ax = fig.axes[0]
    n_dev = len(outcome.result.arch.deviator_rod_nodes)
    dev = [ln for ln in ax.get_lines() if ln.get_color() == pv.DEVIATOR_STYLE["color"]]
    assert len(dev) == n_dev
