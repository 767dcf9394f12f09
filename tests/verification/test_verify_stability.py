"""``verify``'s ``stability`` option (issue #15): arc-length paths of the load cases on the structure built
with a buckling-mode imperfection (EN 1993-1-1 5.3.2(11)), the limit load factor in the checks.

Second methods: the engine's load-controlled Newton with its stability watch on the same imperfect
structure (it stops at the limit point, bisected to 1e-3), the staged engine's perfect ULS state (the
arc-length path of the perfect structure, corrected to λ = 1, gives the same rod utilisation), and the
engine's own bifurcation of the perfect arch (14.35 x ULS, test_buckling_imperfections.py)."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from tests.conftest import config_with_changes

runner = CliRunner()
CONFIGS = Path(__file__).resolve().parents[2] / "configs"
#: the arc-length limit (parabola through three states) vs the watched load-controlled engine
#: (bisection to 1e-3): measured 6e-6 / 7.5e-6 (L/1000, L/300) on the Table 24 arch
LIMIT_RTOL = 3e-3


def _problem(**stability):
    from bendact_cli.cli.verify import problem_from_spec
    from bendact_cli.spec.loading import load_spec
    from bendact_cli.spec.verify import VerifySpec

    import yaml

    data = yaml.safe_load((CONFIGS / "verify_table24.yaml").read_text())
    data["loads"]["sls_patterns"] = []
    data["mesh"]["elements_per_segment"] = 6
    if stability:
        data["stability"] = stability
    spec = VerifySpec.model_validate(data)
    return problem_from_spec(spec, CONFIGS / "verify_table24.yaml")


def _checks(outcome):
    return {c.name: c for c in outcome.checks}


@pytest.mark.parametrize("amplitude", ["L/300", pytest.param("L/1000", marks=pytest.mark.slow)])
def test_imperfect_limit_load_factor_matches_the_watched_load_control(amplitude):
    from bendact_cli.design.dynamics import stability_path
    from bendact_cli.design.loads import nodal_loads
    from bendact_cli.design.verify import run_verify
    from bendact_cli.mechanics.solvers.newton import solve_newton

    pb = _problem(max_load_factor=20, imperfection={"mode": 1, "amplitude": amplitude})
    out = run_verify(pb)
    sp = out.dynamics["stability"]["uls_symmetric"]
    assert sp.kind == "limit point"
    ch = _checks(out)
    assert ch["limit_load_factor:uls_symmetric"].value == sp.limit_load_factor and ch[
        "limit_load_factor:uls_symmetric"].passed
    # second method: load control with the stability watch on the same imperfect structure
    r = out.result
    case = pb.load_cases[0]
    loads = nodal_loads(case, r.arch.rod_nodes, r.arch.rod_s, r.arch.model.n_nodes, 0.0)
    big = 20.0
    lc = solve_newton(sp.model.with_loads(big * loads), *sp.start, load_steps=40)
    assert lc.status == 2 and "limit point" in lc.message, lc.message
    assert sp.limit_load_factor == pytest.approx(big * lc.load_factor, rel=LIMIT_RTOL)
    # below the perfect bifurcation (14.64 on this mesh), lower for the larger imperfection
    assert sp.limit_load_factor < 14.35
    assert (sp.limit_load_factor < 13.7) == (amplitude == "L/300")   # measured 13.34 / 14.00 (6 el/segment)
    # the imperfect ULS state is in the checks, near the perfect one (αcr ~ 15: small second-order effect)
    u_imp, u = ch["rod_uls_imperfect:uls_symmetric"].value, ch["rod_uls:uls_symmetric"].value
    assert u_imp == pytest.approx(u, rel=0.05)
    # the path is the table's
    tab = out.tables["path_uls_symmetric.csv"]
    np.testing.assert_array_equal(tab["load_factor [-]"], sp.path.lam)
    assert np.all(tab["negative_eigenvalues"][:-2] == 0)


def test_perfect_path_reproduces_the_engine_state_and_stops_at_the_bifurcation():
    from bendact_cli.design.verify import run_verify

    out = run_verify(_problem(max_load_factor=20))
    sp = out.dynamics["stability"]["uls_symmetric"]
    ch = _checks(out)
    # λ = 1 on the arc-length path (corrected by Newton) = the staged engine's ULS state
    assert ch["rod_uls_imperfect:uls_symmetric"].value == pytest.approx(ch["rod_uls:uls_symmetric"].value, rel=1e-7)
    # the symmetric path of the perfect arch bifurcates (antisymmetric mode; the engine's load control with its
    # watch finds it, bisected to 1e-3): the last stable state of the path is at most one step below it
    from bendact_cli.design.loads import nodal_loads
    from bendact_cli.mechanics.solvers.newton import solve_newton

    r = out.result
    loads = nodal_loads(_problem().load_cases[0], r.arch.rod_nodes, r.arch.rod_s, r.arch.model.n_nodes, 0.0)
    lc = solve_newton(r.arch.model.with_loads(20.0 * loads), r.activation.x, r.activation.frames, load_steps=40)
    assert lc.status == 2 and "bifurcation" in lc.message, lc.message
    bif = 20.0 * lc.load_factor
    assert sp.kind == "bifurcation"
    step = np.diff(sp.path.lam).max()
    assert bif - step - 0.02 * bif < sp.limit_load_factor <= bif * (1 + 2e-3)


def test_no_stability_option_leaves_the_outputs_unchanged():
    from bendact_cli.design.verify import run_verify

    a = run_verify(_problem())
    assert not any(n.startswith(("limit_load_factor", "rod_uls_imperfect")) for n in _checks(a))
    assert not any(k.startswith(("path_", "stability")) for k in a.tables)
    assert a.dynamics is None


def test_cli_writes_paths_table_figure_and_summary(tmp_path):
    spec = config_with_changes(tmp_path, "verify_table24.yaml", **{
        "mesh.elements_per_segment": 4, "loads.sls_patterns": ["half_span"],
        "stability": {"max_load_factor": 8, "cases": "all", "imperfection": {"amplitude": "13.3 mm"}}})
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(spec), "-o", str(out)])
    assert r.exit_code == 1, r.output      # Table 24 fails its deck-gradient and activation checks anyway
    doc = json.loads((out / "result.json").read_text())
    lim = doc["summary"]["limit_load_factor"]
    assert set(lim) == {"sls_half_span", "uls_symmetric"}
    assert doc["summary"]["limit_kind"]["uls_symmetric"] == "none up to max_load_factor"
    checks = {c["name"]: c for c in json.loads((out / "checks.json").read_text())["checks"]}
    assert checks["limit_load_factor:uls_symmetric"]["value"] >= 8 and checks["limit_load_factor:uls_symmetric"]["passed"]
    with open(out / "path_uls_symmetric.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[0]["load_factor [-]"]) == 0.0 and float(rows[-1]["load_factor [-]"]) >= 8
    with open(out / "stability.csv", newline="") as fh:
        st = {row["case"]: row for row in csv.DictReader(fh)}
    assert float(st["uls_symmetric"]["imperfection_amplitude [m]"]) == pytest.approx(0.0133)
    assert (out / "stability_paths.png").stat().st_size > 1000


@pytest.mark.parametrize("block, key", [({"imperfection": {"amplitude": "L/0"}}, "stability.imperfection.amplitude"),
                                         ({"imperfection": {"amplitude": "3 kN"}}, "stability.imperfection.amplitude"),
                                         ({"max_load_factor": 0.5}, "stability.max_load_factor"),
                                         ({"path_following": "riks"}, "stability.path_following")])
def test_bad_stability_block_exit_2_names_key(tmp_path, block, key):
    spec = config_with_changes(tmp_path, "verify_table24.yaml", stability=block)
    r = runner.invoke(app, ["verify", str(spec), "-o", str(tmp_path / "o")])
    assert r.exit_code == 2 and key in r.output, r.output
    assert not (tmp_path / "o").exists()
