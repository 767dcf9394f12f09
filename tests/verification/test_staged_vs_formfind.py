"""The staged engine reproduces ``run_formfind`` (design/formfind.py, its own stage loop) on the
section 3.6 configs and the cross-arch example.

The configs go through the CLI's ``problem_from_spec``; tests/staged_adapters.py turns the
FormfindProblem into a Structure (the rods, formfind's penalty joints as the engine's RigidLink) and
one Stage per formfind stage (held nodes moved / rotated to the stage's targets, loads replaced).
Newton configs run on the engine's bordered Newton (no unknowns: plain Newton with the same
residual measure, tangent and stepping as solve_newton) and must land on the same state to
TOL_NEWTON of the structure size. DR configs are also re-solved by the engine's Newton (a second
method) and agree to the DR tolerance; the engine's DR stages give DR's state.
"""

import importlib.util
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bendact_cli.cli.formfind import problem_from_spec
from bendact_cli.design.formfind import run_formfind
from bendact_cli.errors import DesignError
from bendact_cli.mechanics.stages import run_stages
from bendact_cli.spec.formfind import FormfindSpec
from bendact_cli.spec.loading import load_spec

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("staged_adapters", ROOT / "tests" / "staged_adapters.py")
adapters = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(adapters)

TOL_NEWTON = 1e-10   # both Newton runs converge to 1e-10 relative residual on the same equations
TOL_DR = 1e-7        # DR stops at residual_tol 1e-8 (1e-6 for some configs): states within ~1e-8 of the size
TOL_EQ = 1e-7


def problem(stem):
    spec = load_spec(ROOT / "configs" / f"{stem}.yaml", FormfindSpec)
    return problem_from_spec(spec, ROOT / "configs")


def size(x):
    return float(np.max(np.ptp(x, axis=1)))


def check_equilibrium(res):
    for st in res.states:
        assert st.equilibrium_error() < TOL_EQ, st.name


@pytest.mark.parametrize("stem", ["formfind_example_cross_arch", "formfind_bending_torsion_newton",
                                  "formfind_elastica_newton", "formfind_bathe_bolourchi"])
def test_engine_newton_reproduces_formfind_newton(stem):
    prob = problem(stem)
    assert prob.solver.method == "newton"
    ref = run_formfind(prob)
    s, stages, layouts, _ = adapters.formfind_stages(prob)
    res = run_stages(s, stages)
    assert ref.success and res.success, res.message
    assert [st.name for st in res.states] == [o.name for o in ref.stages]
    L = size(ref.x)
    assert np.abs(res.final.x - ref.x).max() < TOL_NEWTON * L
    assert np.abs(res.final.frames - ref.frames).max() < 1e-9
    assert np.abs(res.final.reactions - ref.reactions).max() < 1e-6 * np.abs(ref.reactions).max()
    check_equilibrium(res)


def test_staged_bending_then_twist_by_dr_and_by_newton():
    """Thesis 3.6.3 (Table 5): stage 'bend' then 'twist' by DR in formfind; the engine's DR stages give
    the same state, and the engine's Newton (4 path steps per stage) finds it independently."""
    prob = problem("formfind_bending_torsion")
    assert prob.solver.method == "dr" and len(prob.stages) == 2
    ref = run_formfind(prob)
    L = size(ref.x)
    s, stages, _, _ = adapters.formfind_stages(prob)
    dr = run_stages(s, stages)
    assert dr.success and np.abs(dr.final.x - ref.x).max() < TOL_NEWTON * L
    s, stages, _, _ = adapters.formfind_stages(prob, method="newton", settings={"load_steps": 4, "tol": 1e-10})
    nw = run_stages(s, stages)
    assert nw.success, nw.message
    assert np.abs(nw.final.x - ref.x).max() < TOL_DR * L
    # the intermediate (bent) stage too: its DR twin from formfind's first stage alone
    ref_bend = run_formfind(replace(prob, stages=prob.stages[:1]))
    assert np.abs(nw.state("bend").x - ref_bend.x).max() < TOL_DR * L
    check_equilibrium(nw)


def test_free_rotation_elastica_by_dr_and_by_newton():
    prob = problem("formfind_elastica_free_rotation")
    ref = run_formfind(prob)
    s, stages, _, _ = adapters.formfind_stages(prob, method="newton", settings={"load_steps": 4, "tol": 1e-10})
    res = run_stages(s, stages)
    assert res.success
    assert np.abs(res.final.x - ref.x).max() < TOL_DR * size(ref.x)


def test_cross_arch_joints():
    """The cross-arch example's rigid crown joint: the builder's own joint stiffness rule
    (stiffness_factor x the stiffest adjacent element) equals formfind's, and so do the states.
    Made pinned, the crown joint leaves a mechanism: both name it (a crown node, a rotation)."""
    prob = problem("formfind_example_cross_arch")
    ref = run_formfind(prob)
    s, stages, _, _ = adapters.formfind_stages(prob, joint_rule=True)
    jg = ref.model.groups[-1]
    link = s.member(f"joints_rigid_{prob.joints[0].stiffness_factor:g}").group
    assert np.allclose(link.k_t, jg.k_t, rtol=1e-14) and np.allclose(link.k_r, jg.k_r, rtol=1e-14)
    res = run_stages(s, stages)
    assert res.success, res.message
    assert np.abs(res.final.x - ref.x).max() < TOL_NEWTON * size(ref.x)

    pinned = replace(prob, joints=tuple(replace(j, kind="pinned") for j in prob.joints))
    with pytest.raises(DesignError, match="mechanism") as ff_exc:
        run_formfind(pinned)
    s, stages, layouts, _ = adapters.formfind_stages(pinned, joint_rule=True)
    names = [f"{L.name}.{k}" for L in layouts for k in range(len(L.nodes))]
    s = replace(s, node_names=tuple(names))
    with pytest.raises(DesignError, match="mechanism") as exc:
        run_stages(s, stages)
    assert exc.value.key == "stages[0]"
    # the free spin of the pinned crown: either crown node may carry the largest part of the mode
    import re
    for msg in (str(exc.value), str(ff_exc.value)):
        assert re.search(r"node [ab]\.8 w[xyz]", msg), msg


@pytest.mark.parametrize("stem", ["formfind_circle", "formfind_shear", "formfind_elastica_free_rotation",
                                  "formfind_bending_torsion",
                                  # lumped-mass DR runs of 20 s and 100 s
                                  pytest.param("formfind_bathe_bolourchi_ff", marks=pytest.mark.slow),
                                  pytest.param("formfind_elastica", marks=pytest.mark.slow)])
def test_engine_dr_stages_give_formfinds_dr_state(stem):
    """DR configs run as DR stages of the engine: the stage translation (held nodes' targets resolved
    per stage, loads replaced) gives formfind's own model, so solve_dr lands on the same state."""
    prob = problem(stem)
    assert prob.solver.method == "dr"
    ref = run_formfind(prob)
    s, stages, _, _ = adapters.formfind_stages(prob)
    res = run_stages(s, stages)
    assert res.success, res.message
    assert all(st.solver == "dr" for st in res.states)
    assert np.abs(res.final.x - ref.x).max() < TOL_NEWTON * size(ref.x)
    # reactions come from stiff axial strains: 1e-10 of the size in positions is ~1e-8 in forces
    assert np.abs(res.final.reactions - ref.reactions).max() <= 1e-8 * max(np.abs(ref.reactions).max(), 1.0)
