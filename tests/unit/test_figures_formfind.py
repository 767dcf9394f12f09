"""Figures and structural summary of ``bendact formfind`` (issue 11): one title per figure saying what
it shows, the thesis figure only for the thesis case, a figure only where it has content, 3D views of
3D structures, one length unit throughout, a bending-moment diagram, and support reactions and the
peak stress in the summary.  Read through matplotlib's objects; the numbers are checked against
statics (reactions balance the loads, the moment diagram is r x F of a tip load) and an independent
section computation (CHS stress).

Cases (shipped configs, run in-process): the Bathe-Bolourchi bend (Newton, inch units, 3D, thesis
3.6.2), the bent-and-twisted rod (Newton, 3D, 3.6.3), the elastica (DR on 6 elements, planar,
3.6.1), the cross arch (Newton, two rods, self-weight, no thesis case)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pytest
import yaml

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bendact_cli.cli.formfind import problem_from_spec, structural_summary  # noqa: E402
from bendact_cli.design.formfind import run_formfind  # noqa: E402
from bendact_cli.plots import formfind as pf  # noqa: E402
from bendact_cli.spec.formfind import FormfindSpec  # noqa: E402
from bendact_cli.spec.loading import validate_data  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
LBF = 4.4482216152605


def _run(stem: str, change=None):
    data = yaml.safe_load((CONFIGS / f"{stem}.yaml").read_text())
    if change is not None:
        change(data)
    spec = validate_data(data, FormfindSpec, source=stem)
    result = run_formfind(problem_from_spec(spec, CONFIGS))
    ref = None if spec.reference is None else {"points": spec.reference.points, "label": spec.reference.label}
    return spec, result, ref


def _small_dr_elastica(data):
    data["rods"][0]["n_elements"] = 6
    data["solver"] = {"method": "dr", "dr": {"max_steps": 20000}}


CASES = {
    "bathe": ("formfind_bathe_bolourchi", None),
    "twist": ("formfind_bending_torsion_newton", None),
    "elastica_dr": ("formfind_elastica_newton", _small_dr_elastica),
    "cross_arch": ("formfind_example_cross_arch", None),
}


@pytest.fixture(scope="module")
def runs():
    return {k: _run(*v) for k, v in CASES.items()}


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def figures_of(run):
    spec, result, ref = run
    return pf.all_figures(result, ref, spec.report_length_unit, title=spec.title)


def _title(fig):
    return fig.axes[0].get_title()


def test_one_title_per_figure_and_thesis_numbers_only_for_the_thesis_case(runs):
    """Every case wrote the same set titled 'cf. Fig. 16-24': now each figure's title says what it is,
    titles differ within a run, and a thesis figure is named (title and file) only for its own case."""
    expected = {  # case -> files that name a thesis figure
        "bathe": set(),
        "twist": {"fig23_geometry.png"},
        "elastica_dr": {"fig16_geometry.png", "fig17_curvature.png", "fig18_length_history.png",
                        "fig19_shapes.png"},
        "cross_arch": set(),
    }
    for case, run in runs.items():
        figs = figures_of(run)
        titles = [_title(f) for f in figs.values()]
        assert len(set(titles)) == len(titles), (case, titles)
        assert all(t and "Fig. 16-24" not in t for t in titles)
        thesis = {name for name in figs if name.startswith("fig")}
        assert thesis == expected[case], (case, sorted(figs))
        for name, fig in figs.items():
            if name in thesis:
                assert f"(cf. thesis Fig. {int(name[3:5])})" in _title(fig)
            else:
                assert "thesis" not in _title(fig)
    assert pf.thesis_section("Elastica by Newton, clamped at +-30 deg, L0 = 10.725 m (thesis 3.6.1)") == "3.6.1"
    assert pf.thesis_section("Bending-active cross arch: two GFRP tubes joined at the crown") is None


def test_a_figure_only_where_it_has_content(runs):
    """No coordinate figure without a reference (Fig. 22 was drawn against nothing); no DR figures
    (length history, shapes, kinetic energies) for a Newton run; the shear-strain figure only for the
    thesis shear case or visible shear strains."""
    for case, run in runs.items():
        spec, result, _ = run
        figs = figures_of(run)
        assert not any("coordinates" in n for n in figs)                 # no reference in these specs
        dr = spec.solver.method == "dr"
        for kind in ("length_history", "shapes", "kinetic_energy"):
            assert any(kind in n for n in figs) == dr, (case, kind)
        el = result.elements
        gmax = np.max(np.abs(np.concatenate([el["Gamma2"], el["Gamma3"]])))
        assert any("shear" in n for n in figs) == (gmax > pf.SHEAR_STRAIN_SHOWN), case
        assert "bending_moments.png" in figs and "geometry" in "".join(figs) and "curvature" in "".join(figs)
    # with a reference (the 3.6.2 form-finding case), the coordinates are Fig. 22
    spec, result, _ = runs["bathe"]
    ref = {"points": result.x.T.tolist(), "label": "implicit method"}
    figs = pf.all_figures(result, ref, "in", title="Bathe-Bolourchi bend by form-finding (thesis 3.6.2, Fig 22)")
    fig = figs["fig22_coordinates.png"]
    assert "implicit method" in " ".join(t.get_text() for t in fig.axes[0].get_legend().get_texts())


def test_3d_structures_get_3d_views(runs):
    for case in ("bathe", "twist", "cross_arch"):
        spec, result, _ = runs[case]
        figs = figures_of(runs[case])
        geo = next(f for n, f in figs.items() if "geometry" in n)
        assert geo.axes[0].name == "3d", case
        assert "3D view" in _title(geo)
        # the shapes figure of a 3D run is 3D too (it drew the x-y projection)
        assert pf.shapes(result, spec.report_length_unit).axes[0].name == "3d"
    spec, result, _ = runs["elastica_dr"]
    geo = figures_of(runs["elastica_dr"])["fig16_geometry.png"]
    assert geo.axes[0].name != "3d" and geo.axes[0].get_xlabel() == "x [m]"


def test_curve_length_history_has_no_empty_negative_half(runs):
    spec, result, _ = runs["elastica_dr"]
    fig = figures_of(runs["elastica_dr"])["fig18_length_history.png"]
    ax = fig.axes[0]
    assert ax.get_xlim()[0] >= 0.0
    # a long run (symmetric-log step axis) starts at step 0 too
    long = type("R", (), {"history": {"step": np.arange(5000.0), "curve_length": 10 + np.exp(-np.arange(5000.0))},
                          "summary": {"target_length": (10.0, "m"), "solver": ("dr", "")}})()
    ax = pf.length_history(long).axes[0]
    assert ax.get_xscale() == "symlog" and ax.get_xlim()[0] >= 0.0


def _lengths_in_labels(fig):
    labels = []
    for ax in fig.axes:
        labels += [ax.get_xlabel(), ax.get_ylabel()] + ([ax.get_zlabel()] if ax.name == "3d" else [])
        if ax.get_legend() is not None:
            labels += [t.get_text() for t in ax.get_legend().get_texts()]
    labels += [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    return " ".join(labels)


def test_inch_case_uses_inches_throughout(runs):
    """The inch case mixed m and in (curvatures in 1/m, arc length and curve length in m)."""
    spec, result, _ = runs["bathe"]
    assert spec.report_length_unit == "in"
    for name, fig in figures_of(runs["bathe"]).items():
        text = _lengths_in_labels(fig)
        assert "[m]" not in text and "1/m" not in text and "N m" not in text, (name, text)
    curv = figures_of(runs["bathe"])["curvature.png"].axes[0]
    assert curv.get_xlabel() == "arc length s [in]" and curv.get_ylabel() == "curvature [1/in]"
    x = curv.get_lines()[0].get_xdata()
    np.testing.assert_allclose(x, result.elements["s"][result.elements["rod"] == "bend"] / 0.0254)


def test_bending_moment_diagram_is_the_statics_of_the_tip_load(runs):
    """Bathe-Bolourchi cantilever: the section moment at a Gauss point is (x_tip - x_gauss) x F (the
    tip load alone acts beyond it); the diagram's M2, M3 (and T) components give its magnitude."""
    spec, result, _ = runs["bathe"]
    fig = pf.bending_moments(result, "in")
    ax = fig.axes[0]
    assert ax.get_ylabel() == "moment [lbf in]" and "Bending moments" in _title(fig)
    lines = {ln.get_label().split()[1]: ln for ln in ax.get_lines() if ln.get_label().startswith("bend")}
    assert {"M2", "M3"} <= set(lines)
    to_si = 0.0254 * LBF
    comps = [lines[c].get_ydata() * to_si for c in ("M2", "M3", "T") if c in lines]
    shown = np.sqrt(sum(c**2 for c in comps))
    x = result.x
    gauss = 0.5 * (x[:, :-1] + x[:, 1:])
    F = np.array([0.0, 0.0, 600 * LBF])
    statics = np.linalg.norm(np.cross((x[:, -1:] - gauss).T, F), axis=1)
    if "T" not in lines:   # the torque is drawn only when it is not negligible
        shown = np.hypot(shown, result.elements["T"])
    np.testing.assert_allclose(shown, statics, rtol=2e-2)


def test_summary_reactions_balance_the_loads(runs):
    # Bathe-Bolourchi: one clamp, tip load 600 lb along z
    spec, result, _ = runs["bathe"]
    s = structural_summary(spec, result)
    F = np.array([0.0, 0.0, 600 * LBF])
    np.testing.assert_allclose(s["supports[0]_reaction_force"][0], -F, atol=1e-6 * 600 * LBF)
    M = -np.cross(result.x[:, -1], F)            # the clamp at the origin holds the moment of the load
    np.testing.assert_allclose(s["supports[0]_reaction_moment"][0], M, atol=1e-6 * np.linalg.norm(M))
    assert "peak_stress" not in s                # a section given by its properties: no fibre distance
    # cross arch: four pinned feet carry the 200 N crown load and the self-weight of two 4 m CHS 40 x 3
    spec, result, _ = runs["cross_arch"]
    s = structural_summary(spec, result)
    area = np.pi / 4 * (0.040**2 - 0.034**2)
    weight = 2 * 4.0 * area * 1900 * 9.81
    # 1e-5: the weight from the rest length; the curve length differs from it by the axial strain
    np.testing.assert_allclose(s["reaction_force_sum"][0], [0.0, 0.0, 200.0 + weight], atol=1e-5 * weight)
    assert s["reaction_force_sum"][1] == "N"
    assert sum(k.endswith("_reaction_force") for k in s) == 4


def test_summary_peak_stress_of_a_tube(runs):
    """CHS 40 x 3: peak |N|/A + |M| R/I over the Gauss points, with I from the tube's diameters."""
    spec, result, _ = runs["cross_arch"]
    s = structural_summary(spec, result)
    el = result.elements
    A = np.pi / 4 * (0.040**2 - 0.034**2)
    I = np.pi / 64 * (0.040**4 - 0.034**4)  # noqa: E741
    sigma = np.abs(el["N"]) / A + np.hypot(el["M2"], el["M3"]) * 0.020 / I
    assert s["peak_stress"][0] == pytest.approx(sigma.max(), rel=1e-12) and s["peak_stress"][1] == "Pa"
    assert s["peak_strain"][0] == pytest.approx(sigma.max() / 25e9, rel=1e-12)
    i = int(np.argmax(sigma))
    assert s["peak_stress_rod"][0] == el["rod"][i] and s["peak_stress_s"][0] == pytest.approx(el["s"][i])
    M = np.hypot(el["M2"], el["M3"])
    assert s["peak_moment"][0] == pytest.approx(M.max())
