"""`bendact verify` end to end: every exit code (0 pass, 1 a check fails, 2 bad input, 3 no convergence)."""

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from bendact_cli.cli.app import app

runner = CliRunner()
CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _spec(tmp_path, base="verify_section55.yaml", **changes):
    data = yaml.safe_load((CONFIGS / base).read_text())
    for dotted, value in changes.items():
        node = data
        keys = dotted.split(".")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = value
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_all_checks_pass_exit_0(tmp_path):
    spec = _spec(tmp_path, **{"checks.cable_min_activation": 0.05, "mesh.elements_per_segment": 4})
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(spec), "-o", str(out), "--no-figures"])
    assert r.exit_code == 0, r.output
    assert "all checks pass" in r.output
    for name in ("checks.json", "rod_forces.csv", "cables.csv", "deviators.csv", "deflections.csv", "result.json"):
        assert (out / name).exists(), name
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "ok"
    assert abs(doc["summary"]["rise_to_span"]["value"] - 0.05) < 1e-9
    checks = json.loads((out / "checks.json").read_text())["checks"]
    assert all(c["passed"] for c in checks) and len(checks) >= 10


def test_failing_check_exit_1_with_figures(tmp_path):
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(CONFIGS / "verify_table24.yaml"), "-o", str(out)])
    assert r.exit_code == 1, r.output
    assert "FAIL" in r.output
    assert (out / "fig46_activated_shape.png").exists()
    assert json.loads((out / "result.json").read_text())["status"] == "checks_failed"


def test_bad_spec_exit_2_names_key(tmp_path):
    spec = _spec(tmp_path, **{"rod.colour": "red"})
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(spec), "-o", str(out)])
    assert r.exit_code == 2
    assert "rod.colour" in r.output
    assert not out.exists()


def test_impossible_arch_exit_2_nothing_written(tmp_path):
    spec = _spec(tmp_path, **{"deviators.positions": ["2.5 m", "2.5 m", "7.5 m"]})
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(spec), "-o", str(out)])
    assert r.exit_code == 2
    assert "overlapping" in r.output and "deviators.positions" in r.output
    assert not out.exists()


def test_missing_spec_exit_2(tmp_path):
    r = runner.invoke(app, ["verify", str(tmp_path / "nope.yaml")])
    assert r.exit_code == 2


def test_not_converged_exit_3_writes_result(tmp_path):
    spec = _spec(tmp_path, **{"solver.max_iterations": 2, "solver.min_step": 0.5})
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(spec), "-o", str(out)])
    assert r.exit_code == 3, r.output
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "not_converged"


def test_archgen_design_json_as_input(tmp_path):
    """An archgen design.json (Table 13, perpendicular deviators, n = 5) gives the geometry and the cable
    forces; with the same EI the activated rod reproduces the closed-form design."""
    import numpy as np

    from bendact_cli.design import archgen as ag

    d = np.radians
    pa = ag.ArchParameters(phi=d([-15, -7.5, -7.5, -15]), alpha=[-1.0471976, -1.3962634, -1.6580628, -1.8325957],
                           theta_prev=d([30, 10, -5, -15]), k0=np.sin(d(20)), EI=np.full(5, 1 / np.pi**2), T0=1.0)
    design = ag.generate_arch(pa)
    (tmp_path / "design.json").write_text(json.dumps(ag.design_to_document(design)))
    spec = {"design_json": "design.json",
            "rod": {"length": float(design.rod_length),
                    "section": {"shape": "chs", "EI": float(1 / np.pi**2), "t_over_R": 0.1},
                    "material": {"E": "30 GPa", "fu": "500 MPa"}},
            "cables": {"diameter": "1 mm"}, "loads": {"q_k": "1 Pa"}, "mesh": {"elements_per_segment": 12}}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(path), "-o", str(out), "--no-figures"])
    assert r.exit_code in (0, 1), r.output
    doc = json.loads((out / "result.json").read_text())
    assert abs(doc["summary"]["span"]["value"] / design.span - 1) < 1e-3
    assert abs(doc["summary"]["rise_to_span"]["value"] - design.rise_to_span) < 1e-3


def test_added_member_unknown_node_exit_2_names_key(tmp_path):
    """A member added after activation must join existing nodes: tip 3 of a 3-deviator arch does not exist."""
    member = {"name": "brace", "kind": "cable", "start": {"tip": 0}, "end": {"tip": 3}}
    spec = _spec(tmp_path, added_members=[member])
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(spec), "-o", str(out)])
    assert r.exit_code == 2
    assert "added_members[0].end.tip" in r.output and "unknown node" in r.output
    assert not out.exists()


def test_added_members_are_reported(tmp_path):
    """Horizontal strut between the outer deviator tips and a diagonal brace, added after activation:
    zero force at insertion, forces per load case in added_members.csv."""
    members = [{"name": "tip_strut", "kind": "strut", "start": {"tip": 0}, "end": {"tip": 2}, "EA": "100 MN"},
               {"name": "brace", "kind": "cable", "start": {"support": 0}, "end": {"at": "5 m"}}]
    spec = _spec(tmp_path, added_members=members, **{"mesh.elements_per_segment": 4})
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(spec), "-o", str(out), "--no-figures", "-q"])
    assert r.exit_code in (0, 1), r.output
    text = (out / "added_members.csv").read_text().splitlines()
    assert text[0].startswith("stage,member,name,kind,force [N],slack")
    assert len(text) == 1 + 2 * 3  # two members x three Eurocode cases
    assert any(line.split(",")[2] == "tip_strut" and abs(float(line.split(",")[4])) > 1.0 for line in text[1:])


def test_added_members_get_limit_state_checks(tmp_path):
    """Given resistances, added members are checked: the strut's ULS utilisations are its forces in
    added_members.csv over the resistances; the brace cable's SLS / ULS ones use the rope's
    breaking force. A resistance below the force makes the check (and the run, exit 1) fail."""
    def run(tension_resistance, name):
        members = [{"name": "tip_strut", "kind": "strut", "start": {"tip": 0}, "end": {"tip": 2}, "EA": "100 MN",
                    "compression_resistance": "500 kN", "tension_resistance": tension_resistance},
                   {"name": "brace", "kind": "cable", "start": {"support": 0}, "end": {"at": "5 m"}}]
        out = tmp_path / name
        r = runner.invoke(app, ["verify", str(_spec(tmp_path, added_members=members,
                                                    **{"mesh.elements_per_segment": 4})),
                                "-o", str(out), "--no-figures", "-q"])
        checks = {c["name"]: c for c in json.loads((out / "checks.json").read_text())["checks"]}
        rows = [line.split(",") for line in (out / "added_members.csv").read_text().splitlines()[1:]]
        return r, checks, rows

    r, checks, rows = run("500 kN", "strong")
    assert r.exit_code in (0, 1), r.output
    strut_checks = [name for name in checks if name.startswith("added_strut_")]
    assert sorted(n.split(":")[0] for n in strut_checks) == ["added_strut_compression_uls", "added_strut_tension_uls"]
    force = {(row[0], row[2]): float(row[4]) for row in rows}
    for name in strut_checks:
        N = force[(name.split(":", 1)[1], "tip_strut")]
        expected = max(-N, 0.0) / 5e5 if "compression" in name else max(N, 0.0) / 5e5
        assert checks[name]["value"] == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert checks[name]["location"] == "tip_strut" and checks[name]["passed"]
    breaking = json.loads((tmp_path / "strong" / "result.json").read_text())["summary"]["cable_breaking_force"]["value"]
    for name in ("added_cable_sls:sls_half_span", "added_cable_uls:uls_symmetric"):
        assert checks[name]["value"] == pytest.approx(force[(name.split(":")[1], "brace")] / breaking, rel=1e-9)
    N_uls = force[("uls_symmetric", "tip_strut")]
    assert N_uls > 0                                   # the tip strut is a tie in this arch
    r2, checks2, _ = run(f"{0.5 * N_uls} N", "weak")
    assert r2.exit_code == 1
    weak = checks2["added_strut_tension_uls:uls_symmetric"]
    assert not weak["passed"] and weak["value"] == pytest.approx(2.0, rel=1e-6)
