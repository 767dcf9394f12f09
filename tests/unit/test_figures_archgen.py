"""Figures of ``bendact archgen`` (issue 11): the structure fills the elevation (the construction lines
used to reach about 70 % of the view), and the force-polygon labels sit off the arrows and show the
forces in kN for a physical (scaled) design.  Every shipped archgen config (n = 3..5, direct,
symmetric and constrained, scaled and not)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pytest
import yaml

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bendact_cli.cli.sweep import build_archgen_problem  # noqa: E402
from bendact_cli.design.archgen import generate_arch  # noqa: E402
from bendact_cli.plots import archgen as pa  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
STEMS = sorted(p.stem for p in CONFIGS.glob("archgen_table*.yaml"))


@pytest.fixture(scope="module", params=STEMS)
def design(request):
    data = yaml.safe_load((CONFIGS / f"{request.param}.yaml").read_text())
    problem, scale, pps = build_archgen_problem(data)
    d = generate_arch(problem, points_per_segment=pps, scale=scale)
    physical = bool(data.get("scale")) and any(k in data["scale"] for k in ("EI", "T0"))
    yield d, physical
    plt.close("all")


def test_structure_fills_the_elevation_and_construction_lines_are_light(design):
    d, _ = design
    fig = pa.elevation(d, "elevation")
    ax = fig.axes[0]
    fig.canvas.draw()
    xs = np.concatenate([d.samples["x"], d.cable_nodes[0]])
    ys = np.concatenate([d.samples["y"], d.cable_nodes[1]])
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    # the structure spans >= 80 % of the view in x (was about 70 %: the notional elasticas set the limits)
    assert (xs.max() - xs.min()) / (x1 - x0) >= 0.8
    assert x0 <= xs.min() and xs.max() <= x1 and y0 <= ys.min() and ys.max() <= y1   # all of it in view
    light = [ln for ln in ax.get_lines() if ln.get_zorder() < 2]
    assert light, "the construction lines are drawn"
    for ln in light:
        assert ln.get_alpha() is not None and ln.get_alpha() < 1 and ln.get_linewidth() <= 0.6 and ln.get_clip_on()
    heavy = [ln for ln in ax.get_lines() if ln.get_zorder() >= 2]
    assert min(ln.get_linewidth() for ln in heavy) >= 1.0


def _segments(ax, d, scale):
    tips = d.T * np.stack([np.cos(d.cable_angle), np.sin(d.cable_angle)]) * scale
    segs = [(np.zeros(2), tips[:, i]) for i in range(d.n_sections)]
    segs += [(tips[:, j], tips[:, j + 1]) for j in range(d.n_sections - 1)]
    t = np.linspace(0.0, 1.0, 400)[:, None]
    return [ax.transData.transform(a + t * (b - a)) for a, b in segs]


def test_force_polygon_labels_sit_off_the_lines_and_carry_units(design):
    d, physical = design
    unit = "N" if physical else "model units"
    fig = pa.force_polygon(d, "force polygon", unit=unit)
    ax = fig.axes[0]
    fig.canvas.draw()
    texts = [t for t in ax.texts if t.get_text()]
    assert len(texts) == 2 * d.n_sections - 1
    renderer = fig.canvas.get_renderer()
    for pts in _segments(ax, d, 1e-3 if physical else 1.0):
        for t in texts:
            b = t.get_window_extent(renderer).expanded(0.98, 0.9)
            inside = (pts[:, 0] > b.x0) & (pts[:, 0] < b.x1) & (pts[:, 1] > b.y0) & (pts[:, 1] < b.y1)
            assert not inside.any(), f"label {t.get_text()!r} lies on a line"
    t0 = next(t.get_text() for t in texts if t.get_text().startswith("T0 = "))
    if physical:
        assert t0 == f"T0 = {d.T[0] / 1e3:.4g} kN" and ax.get_xlabel() == "force x [kN]"
    else:
        assert t0 == f"T0 = {d.T[0]:.4g}" and ax.get_xlabel() == "force x [model units]"
        assert "[N]" not in ax.get_xlabel() + ax.get_ylabel()


def test_at_least_one_shipped_design_is_physical():
    assert any("EI" in (yaml.safe_load((CONFIGS / f"{s}.yaml").read_text()).get("scale") or {}) for s in STEMS)
