"""Unit tests of the formfind spec (bendact_cli/spec/formfind.py) and the model-building part of
bendact_cli/design/formfind.py (geometry, sections, frames, supports, closed-form references)."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from bendact_cli.cli.formfind import problem_from_spec
from bendact_cli.design import formfind as ff
from bendact_cli.errors import DesignError, SpecError
from bendact_cli.spec.formfind import ArcGeometry, FormfindSpec
from bendact_cli.spec.loading import load_spec, validate_data

CONFIGS = sorted((Path(__file__).resolve().parents[2] / "configs").glob("formfind_*.yaml"))

BASE = {
    "rods": [{
        "n_elements": 4,
        "length": "10.725 m",
        "geometry": {"straight": {"start": [0, 0, 0], "end": ["10 m", 0, 0]}},
        "initial_frames": "interpolate",
        "section": {"A": "1 cm^2", "AQ2": "0.8333 cm^2", "AQ3": "0.8333 cm^2", "J": "0.4621 cm^4",
                    "I2": "0.0208 cm^4", "I3": "0.3333 cm^4", "E": "1e4 MPa", "E_over_G": 2.5},
    }],
    "supports": [{"at": "start", "frame": {"tangent_angle": "30 deg"}},
                 {"at": "rod.end", "frame": {"tangent_angle": "-30 deg"}}],
}


def spec_with(**changes):
    d = copy.deepcopy(BASE)
    for path, value in changes.items():
        node = d
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        if value is DELETE:
            del node[last]
        else:
            node[int(last) if last.isdigit() else last] = value
    return d


DELETE = object()


def message(d) -> str:
    with pytest.raises(SpecError) as info:
        validate_data(d, FormfindSpec)
    return info.value.one_line()


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_formfind_config_validates_and_builds(path):
    spec = load_spec(path, FormfindSpec)
    problem = problem_from_spec(spec)
    model, layouts, targets, _ = ff.build_model(problem)
    assert model.n_nodes == sum(r.n_elements + 1 for r in spec.rods)


def test_units_are_converted_to_si():
    spec = validate_data(BASE, FormfindSpec)
    sec = spec.rods[0].section
    assert sec.I2 == pytest.approx(0.0208e-8)
    assert sec.E == pytest.approx(1e10)
    assert sec.shear_modulus == pytest.approx(4e9)
    assert spec.rods[0].length == pytest.approx(10.725)


def test_unknown_key_is_rejected_with_the_allowed_keys():
    text = message(spec_with(rods__0__sectoin={"A": 1}))
    assert "rods[0].sectoin" in text and "unknown key" in text and "section" in text


def test_unknown_solver_setting_is_rejected():
    text = message(spec_with(solver={"method": "dr", "dr": {"max_step": 10}}))
    assert "solver.dr.max_step" in text and "max_steps" in text


def test_dr_mass_kind_and_its_options():
    ok = validate_data(spec_with(solver={"method": "dr", "dr": {"mass": "lumped", "beta": 10}}), FormfindSpec)
    assert ok.solver.dr.mass == "lumped" and ok.solver.dr.beta == 10
    assert validate_data(spec_with(solver={"method": "dr"}), FormfindSpec).solver.dr.mass == "stiffness"
    text = message(spec_with(solver={"method": "dr", "dr": {"mass": "stiffness", "beta": 10}}))
    assert "solver.dr" in text and "beta" in text and "not used" in text
    text = message(spec_with(solver={"method": "dr", "dr": {"mass": "consistent"}}))
    assert "solver.dr.mass" in text and "stiffness" in text


def test_dr_step_limit_and_stagnation_window_default_by_mass_kind():
    from bendact_cli.mechanics.solvers.dynamic_relaxation import DEFAULT_MAX_STEPS

    spec = validate_data(spec_with(solver={"method": "dr"}), FormfindSpec)
    assert spec.solver.dr.max_steps is None and spec.solver.dr.stall_resets is None
    settings = problem_from_spec(spec).solver.settings
    assert settings["max_steps"] is None and settings["stall_resets"] == "auto"   # solve_dr's per-mass defaults
    assert DEFAULT_MAX_STEPS == {"stiffness": 5000, "lumped": 200_000}          # as the README states
    off = validate_data(spec_with(solver={"method": "dr", "dr": {"stall_resets": "off", "max_steps": 50}}),
                        FormfindSpec)
    assert problem_from_spec(off).solver.settings["stall_resets"] is None
    assert problem_from_spec(off).solver.settings["max_steps"] == 50
    assert "solver.dr.stall_resets" in message(spec_with(solver={"method": "dr", "dr": {"stall_resets": 0}}))


def test_up_direction_must_be_a_non_zero_vector():
    assert validate_data(spec_with(up=[0, 0, 1]), FormfindSpec).up == (0.0, 0.0, 1.0)
    assert "up" in message(spec_with(up=[0, 0, 0]))


def test_wrong_unit_dimension_is_rejected():
    text = message(spec_with(rods__0__length="10 kN"))
    assert "rods[0].length" in text and "length" in text


@pytest.mark.parametrize("key,value", [("E", "-1e4 MPa"), ("I2", 0), ("AQ3", "-1 cm^2")])
def test_non_positive_stiffness_is_rejected(key, value):
    text = message(spec_with(**{f"rods__0__section__{key}": value}))
    assert f"rods[0].section.{key}" in text and "greater than 0" in text


def test_non_positive_length_is_rejected():
    assert "rods[0].length" in message(spec_with(rods__0__length="-2 m"))


def test_section_shape_and_explicit_properties_are_exclusive():
    d = spec_with(rods__0__section__shape="rectangle", rods__0__section__b="2 cm", rods__0__section__h="5 mm")
    assert "either a 'shape' or explicit" in message(d)


def test_material_needs_exactly_one_of_G_and_E_over_G():
    assert "exactly one of 'G' and 'E_over_G'" in message(spec_with(rods__0__section__G="4 GPa"))


def test_rectangle_section_matches_thesis_table2():
    """Table 2: a 2 cm x 0.5 cm rectangle bent about its weak axis: I2 = 0.0208 cm^4, I3 = 0.3333 cm^4,
    AQ = 5/6 A = 0.8333 cm^2 (J from the Saint-Venant series; the thesis's 0.4621 cm^4 is not a
    rectangle's torsion constant, so the configs give Table 2 explicitly)."""
    p = ff.section_properties("rectangle", 1e10, 4e9, b=0.02, h=0.005)
    assert p.I2 == pytest.approx(0.0208e-8, rel=2e-3)
    assert p.I3 == pytest.approx(0.3333e-8, rel=1e-4)
    assert p.AQ3 == pytest.approx(0.8333e-4, rel=1e-4)


def test_unknown_rod_and_odd_mid_references_are_rejected():
    d = spec_with(supports__0__at="beam.start")
    assert "unknown rod 'beam'" in message(d)
    d = spec_with(loads=[{"at": "rod.mid", "force": [0, "1 N", 0]}], rods__0__n_elements=5)
    assert "odd number of elements" in message(d)


def test_frame_matrix_must_be_a_rotation():
    d = spec_with(supports__0__frame={"matrix": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]})
    assert "reflection" in message(d)
    d = spec_with(supports__0__frame={"matrix": [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]})
    assert "not a rotation" in message(d)


def test_motion_needs_a_held_rotation():
    d = spec_with(supports__0__rotation="free", supports__0__frame=DELETE,
                  stages=[{"name": "s", "motions": [{"at": "start", "rotate": [{"axis": "z", "angle": 0.1}]}]}])
    assert "does not hold the rotation" in message(d)


def test_arc_length_form_solves_the_sweep():
    """The arc of length 10 pi/3 over a 10 m chord is the circle of radius 10 m: sweep -60 deg (cw)."""
    a = ArcGeometry(start=(0, 0, 0), end=(10, 0, 0), length=10 * math.pi / 3, turn="cw")
    assert a.signed_sweep() == pytest.approx(-math.pi / 3, rel=1e-10)
    x, F = ff.arc_geometry(a.start, a.signed_sweep(), 6, end=a.end)
    assert x[:, -1] == pytest.approx([10, 0, 0], abs=1e-12)
    assert math.degrees(math.atan2(F[1, 0, 0], F[0, 0, 0])) == pytest.approx(30.0, abs=1e-10)
    assert np.max(np.linalg.norm(x - np.array([[5.0], [-10 * math.cos(math.pi / 6)], [0]]), axis=0)) == \
        pytest.approx(10.0, abs=1e-12)


def test_bathe_bolourchi_arc_geometry():
    """Sec. 3.6.2: the 45 deg bend of radius 100 in starting at the origin tangent to y ends at
    (100 - 100 cos 45, 100 sin 45, 0) in."""
    x, F = ff.arc_geometry((0, 0, 0), -math.pi / 4, 8, tangent=(0, 1, 0), radius=100.0)
    assert x[:, -1] == pytest.approx([100 - 100 / math.sqrt(2), 100 / math.sqrt(2), 0], abs=1e-10)
    assert F[:, 0, 0] == pytest.approx([0, 1, 0], abs=1e-12)


def test_polyline_rest_shape_is_stress_free():
    """A twisted, non-planar polyline as rest shape: Gamma0 and K0 from its frames leave no force."""
    pts = [(0, 0, 0), (1, 0.2, 0.1), (2, 0.1, 0.5), (2.5, -0.4, 0.9)]
    x, F = ff.polyline_geometry(pts, 6)
    sec = ff.SectionProperties(1e-4, 8e-5, 8e-5, 4e-9, 2e-10, 3e-9, 1e10, 4e9)
    rod = ff.rod_input("r", x, F, sec, rest="initial")
    problem = ff.FormfindProblem(rods=(rod,), supports=(ff.SupportInput("r", 0, (True,) * 6),),
                                 stages=(), solver=ff.SolverInput("newton", {}))
    model, *_ = ff.build_model(problem)
    assert np.max(np.abs(model.internal_forces(model.positions, model.frames))) < 1e-9


def test_curved_rest_shape_is_stress_free():
    """rest='initial' sets the chord lengths and K0 of the initial arc: zero residual at the start."""
    x, F = ff.arc_geometry((0, 0, 0), -math.pi / 4, 8, tangent=(0, 1, 0), radius=2.54)
    sec = ff.SectionProperties(6.45e-4, 6.45e-4, 6.45e-4, 7e-8, 3.5e-8, 3.5e-8, 6.9e10, 3.45e10)
    rod = ff.rod_input("bend", x, F, sec, rest="initial", a2_direction=(0, 0, 1))
    problem = ff.FormfindProblem(rods=(rod,), supports=(ff.SupportInput("bend", 0, (True,) * 6),),
                                 stages=(), solver=ff.SolverInput("newton", {}))
    model, *_ = ff.build_model(problem)
    assert np.max(np.abs(model.internal_forces(model.positions, model.frames))) < 1e-6
    dphi = math.pi / 4 / 8                       # K0 = relative rotation / chord length
    assert rod.rest_curvature[1] == pytest.approx(np.full(8, -dphi / (2 * 2.54 * math.sin(dphi / 2))), rel=1e-9)


def test_rotation_free_pinned_rod_is_a_mechanism():
    """Both ends pinned with free rotations: the rod can spin about its chord (x axis)."""
    d = spec_with(supports__0__rotation="free", supports__1__rotation="free",
                  supports__0__frame=DELETE, supports__1__frame=DELETE, rods__0__initial_frames="geometry")
    problem = problem_from_spec(validate_data(d, FormfindSpec))
    with pytest.raises(DesignError) as info:
        ff.build_model(problem)
    assert "rigid-body motion" in info.value.message and "(1, 0, 0)" in info.value.message
    # holding the rotations about x and y (planar pin) removes the mechanism
    d["supports"][0]["rotation"] = ["wx", "wy"]
    d["supports"][1]["rotation"] = ["wx", "wy"]
    ff.build_model(problem_from_spec(validate_data(d, FormfindSpec)))


def test_interpolated_initial_frames_run_between_the_end_targets():
    problem = problem_from_spec(validate_data(BASE, FormfindSpec))
    model, *_ = ff.build_model(problem)
    angles = np.degrees(np.arctan2(model.frames[1, 0], model.frames[0, 0]))
    assert angles == pytest.approx(np.linspace(30, -30, 5), abs=1e-10)


def test_rotation_about_director_uses_the_current_frame():
    base = np.eye(3)
    t = ff.FrameTarget("rotations", rotations=((np.array([0.0, 0, 1]), math.pi / 2), (0, math.pi / 6)))
    R = t.resolve(base, (0, 0, 1), "x")
    assert R[:, 0] == pytest.approx([0, 1, 0], abs=1e-12)           # tangent turned to +y
    assert R[:, 2] == pytest.approx([math.sin(math.pi / 6), 0, math.cos(math.pi / 6)], abs=1e-12)  # z about y


def test_elastica_reference_closed_form():
    """Inflexional elastica, L/chord = 1.0725: end angle 30.0 deg (thesis 3.6.1: L0 = 10.725 m for
    30 deg ends), curve of the given length through both supports."""
    r = ff.elastica_reference(10.0, 10.725, 401)
    assert math.degrees(r["end_angle"]) == pytest.approx(30.0, abs=0.01)
    assert np.sum(np.hypot(np.diff(r["x"]), np.diff(r["y"]))) == pytest.approx(10.725, rel=1e-5)
    assert (r["x"][-1], r["y"][-1]) == pytest.approx((10.0, 0.0), abs=1e-9)
    assert r["y"].max() == pytest.approx(r["height"], rel=1e-9)


def test_circle_reference_closed_form():
    r = ff.circle_reference(10.0, 10 * math.pi / 3)
    assert r["radius"] == pytest.approx(10.0, rel=1e-10)
    assert r["height"] == pytest.approx(10 * (1 - math.cos(math.pi / 6)), rel=1e-10)


def test_newton_stage_ramps_only_the_load_change():
    """Bathe-Bolourchi bend (sec. 3.6.2) loaded 300 lb in stage 1 and 600 lb in stage 2 reaches the
    tip of the single-stage 600 lb analysis: stage 2 starts from the 300 lb equilibrium."""
    import yaml

    data = yaml.safe_load((CONFIGS[0].parent / "formfind_bathe_bolourchi.yaml").read_text())
    one = ff.run_formfind(problem_from_spec(validate_data(data, FormfindSpec)))
    data["stages"] = [{"name": "half", "load_steps": 1, "loads": [{"at": "bend.end", "force": [0, 0, "300 lb"]}]},
                      {"name": "full", "load_steps": 2, "loads": [{"at": "bend.end", "force": [0, 0, "600 lb"]}]}]
    del data["loads"]
    two = ff.run_formfind(problem_from_spec(validate_data(data, FormfindSpec)))
    assert two.x[:, -1] == pytest.approx(one.x[:, -1], abs=1e-8)
    assert two.reactions[2, 0] == pytest.approx(-600 * 4.4482216152605, rel=1e-8)
    assert [o.name for o in two.stages] == ["half", "full"]


#: Gauss-point vs closed-form shear strain of the 10-element elastica: the discrete shear follows
#: the chord-wise element forces, so a few per cent of the peak at 10 elements
SHEAR_STRAIN_REL_TOL = 0.1


def test_shear_factor_ratio_of_the_shear_test_is_eq49():
    """Eq. 49: alpha_shear_test / alpha_elastica = 163.5 with alpha = 12 E I2 / (G AQ3 L0^2)."""
    shear = problem_from_spec(load_spec(CONFIGS[0].parent / "formfind_shear.yaml", FormfindSpec)).rods[0]
    elas = problem_from_spec(load_spec(CONFIGS[0].parent / "formfind_elastica.yaml", FormfindSpec)).rods[0]
    ratio = shear.section.shear_factor(shear.target_length) / elas.section.shear_factor(elas.target_length)
    assert ratio == pytest.approx(163.5, abs=0.1)


def test_elastica_shear_strain_follows_the_thrust():
    """Sec. 3.6.1 by Newton: transverse shear strain Gamma3 = P sin(theta) / (G AQ3) of the elastica."""
    spec = load_spec(CONFIGS[0].parent / "formfind_elastica_newton.yaml", FormfindSpec)
    s = ff.run_formfind(problem_from_spec(spec)).summary
    assert s["shear_strain_max_abs_error"][0] < SHEAR_STRAIN_REL_TOL * s["theory_max_shear_strain"][0]


def _run(d):
    return ff.run_formfind(problem_from_spec(validate_data(d, FormfindSpec)))


def test_cantilever_rolled_into_a_circle_by_an_end_moment():
    """M = 2 pi EI / L rolls a straight cantilever into a full circle: the tip returns to the clamp
    (exact at the nodes for this element). Named circular section, moment about a2 = z."""
    E, D, L = 1e10, 0.02, 2.0
    EI = E * math.pi * D**4 / 64
    d = {"rods": [{"name": "c", "n_elements": 16, "geometry": {"straight": {"start": [0, 0, 0], "end": [L, 0, 0]}},
                   "section": {"shape": "circle", "D": D, "E": E, "E_over_G": 2.5}}],
         "supports": [{"at": "c.start"}],
         "loads": [{"at": "c.end", "moment": [0, 0, 2 * math.pi * EI / L]}],
         "solver": {"method": "newton", "newton": {"load_steps": 4, "tol": 1e-11}}}
    r = _run(d)
    assert np.linalg.norm(r.x[:, -1]) < 1e-6 * L
    assert r.elements["K2"] == pytest.approx(np.full(16, 2 * math.pi / L), rel=1e-6)
    assert r.summary["max_frame_orthonormality_error"][0] < 1e-12


def test_two_rods_stages_with_moves_and_absolute_frames():
    """Two independent rods in one spec; stage motions by `move`, `position` and a `rotation_vector`
    frame; partial translation holds; the rods do not interact."""
    sec = {"shape": "rectangle", "b": "20 mm", "h": "5 mm", "E": "10 GPa", "G": "4 GPa"}
    rod = lambda name, y: {"name": name, "n_elements": 8, "length": "1.05 m", "section": sec,  # noqa: E731
                           "geometry": {"arc": {"start": [0, y, 0], "end": [1, y, 0], "length": "1.05 m",
                                                "turn": "cw"}}}
    d = {"rods": [rod("a", 0.0), rod("b", 1.0)],
         "supports": [{"at": "a.start"}, {"at": "a.end", "translation": ["ux", "uy", "uz"]},
                      {"at": "b.start"}, {"at": "b.end"}],
         "stages": [{"name": "push", "load_steps": 4, "motions": [
                        {"at": "a.end", "move": ["-0.1 m", 0, 0]},
                        {"at": "b.end", "position": ["0.9 m", "1 m", 0]},
                        {"at": "b.end", "frame": {"rotation_vector": [0, 0, 0]}}]}],
         "solver": {"method": "newton", "newton": {"tol": 1e-10}}}
    r = _run(d)
    a_end = r.x[:, 8]
    b_end = r.x[:, 17]
    assert a_end == pytest.approx([0.9, 0.0, 0.0], abs=1e-12)
    assert b_end == pytest.approx([0.9, 1.0, 0.0], abs=1e-12)
    assert r.frames[:, :, 17] == pytest.approx(np.eye(3), abs=1e-12)
    assert r.summary["a.midspan_height"][0] > 0 and r.summary["b.midspan_height"][0] > 0


#: lumped self-weight on 20 elements and the (small) geometric nonlinearity of a 0.2 % L deflection
SELF_WEIGHT_REL_TOL = 5e-3


def test_self_weight_of_a_cantilever():
    """gravity: a cantilever under its own weight w = rho A g deflects w L^4 / (8 EI) at the tip
    (Euler-Bernoulli; shear deformation negligible here) and the clamp carries the whole weight."""
    E, D, L, rho, g = 2e11, 0.05, 1.0, 7850.0, 9.81
    d = {"rods": [{"name": "c", "n_elements": 20, "geometry": {"straight": {"start": [0, 0, 0], "end": [L, 0, 0]}},
                   "a2_direction": [0, 1, 0],
                   "section": {"shape": "circle", "D": D, "E": E, "E_over_G": 2.6, "density": rho}}],
         "supports": [{"at": "c.start"}], "gravity": [0, 0, -g],
         "solver": {"method": "newton", "newton": {"tol": 1e-11}}}
    r = _run(d)
    A, I = math.pi * D**2 / 4, math.pi * D**4 / 64  # noqa: E741
    w = rho * A * g
    assert -r.x[2, -1] == pytest.approx(w * L**4 / (8 * E * I), rel=SELF_WEIGHT_REL_TOL)
    assert r.reactions[2, 0] == pytest.approx(w * L, rel=1e-10)


def test_gravity_needs_densities():
    d = copy.deepcopy(BASE)
    d["gravity"] = [0, "-9.81 m/s^2", 0]
    assert "density is needed" in message(d)


#: linear theory of the L-frame vs the geometrically exact solution at a 0.1 % deflection, plus
#: the penalty joint's compliance (1e-3 of an element's) and the elements' shear compliance
L_FRAME_REL_TOL = 5e-3


def test_rigid_kink_joint_l_frame_against_linear_theory():
    """Two rods meeting at a 90 deg rigid joint (an L-frame), clamped at one end, tip force F out of
    plane: delta = 2 F L^3 / (3 EI) + F L^3 / (GJ) (bending of both legs + torsion of the first)."""
    E, G, D, L, F = 2e11, 8e10, 0.05, 1.0, 100.0
    sec = {"shape": "circle", "D": D, "E": E, "G": G}
    d = {"rods": [{"name": "a", "n_elements": 8, "geometry": {"straight": {"start": [0, 0, 0], "end": [L, 0, 0]}},
                   "section": sec},
                  {"name": "b", "n_elements": 8, "geometry": {"straight": {"start": [L, 0, 0], "end": [L, L, 0]}},
                   "section": sec}],
         "supports": [{"at": "a.start"}], "joints": [{"between": ["a.end", "b.start"]}],
         "loads": [{"at": "b.end", "force": [0, 0, F]}],
         "solver": {"method": "newton", "newton": {"tol": 1e-11}}}
    r = _run(d)
    I = math.pi * D**4 / 64  # noqa: E741
    J = 2 * I
    assert r.x[2, -1] == pytest.approx(2 * F * L**3 / (3 * E * I) + F * L**3 / (G * J), rel=L_FRAME_REL_TOL)
    assert r.reactions[2, 0] == pytest.approx(-F, rel=1e-9)
    # a pinned joint turns the L-frame into a mechanism about the joint: rejected by Newton
    d["joints"][0]["kind"] = "pinned"
    with pytest.raises(DesignError) as info:
        _run(d)
    assert "mechanism" in info.value.message and "node b." in info.value.message


def test_joint_nodes_must_coincide():
    d = copy.deepcopy(BASE)
    d["rods"].append({**copy.deepcopy(BASE["rods"][0]), "name": "b", "initial_frames": "geometry",
                      "geometry": {"straight": {"start": [0, 1, 0], "end": [10, 1, 0]}}})
    d["supports"] = [{"at": "rod.start"}, {"at": "rod.end"}, {"at": "b.end"}]
    d["joints"] = [{"between": ["rod.start", "b.start"]}]
    with pytest.raises(DesignError) as info:
        ff.build_model(problem_from_spec(validate_data(d, FormfindSpec)))
    assert "1 m apart" in info.value.message


def _mutations():
    from hypothesis import strategies as st

    values = st.one_of(st.none(), st.booleans(), st.integers(-3, 30), st.floats(-1e3, 1e3, allow_nan=False),
                       st.sampled_from(["", "1 m", "-2 cm^2", "30 deg", "x", "rod.mid", "start", "free",
                                        "fixed", [1, 0, 0], [0, 0, 0], ["wx"], {"a": 1}]))
    paths = st.sampled_from([
        ("rods", 0, "n_elements"), ("rods", 0, "length"), ("rods", 0, "section", "I2"),
        ("rods", 0, "section", "E_over_G"), ("rods", 0, "geometry"), ("rods", 0, "a2_direction"),
        ("rods", 0, "initial_frames"), ("rods", 0, "rest_shape"), ("supports", 0, "at"),
        ("supports", 0, "rotation"), ("supports", 1, "translation"), ("supports", 1, "frame"),
        ("supports", 0, "position"), ("solver",), ("loads",), ("stages",), ("theory",), ("joints",)])
    return st.lists(st.tuples(paths, values), min_size=1, max_size=3)


def test_any_mutated_spec_gives_a_result_or_a_one_line_input_error():
    """Fuzzing: a mutated spec either builds a model or fails with SpecError / DesignError
    (exit 2), never with another exception (which would be a traceback / exit 4)."""
    from hypothesis import HealthCheck, given, settings

    @settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(_mutations())
    def check(mutations):
        d = copy.deepcopy(BASE)
        for path, value in mutations:
            node = d
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = value
        try:
            spec = validate_data(d, FormfindSpec)
            ff.build_model(problem_from_spec(spec))
        except (SpecError, DesignError) as exc:
            assert "\n" not in exc.one_line()

    check()
