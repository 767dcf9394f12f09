"""`bendact verify` end to end: every exit code (0 pass, 1 a check fails, 2 bad input, 3 no convergence)."""

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from tests.conftest import config_with_changes

runner = CliRunner()
CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _spec(tmp_path, base="verify_section55.yaml", **changes):
    return config_with_changes(tmp_path, base, **changes)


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


# ------------------------------------------------------------------------------------------ archgen -> verify
# Issue #9 / #11: with a design_json the rod's EI and length come from the design unless the spec sets them,
# and a spec whose rod cannot hold the design's shape is refused (exit 2) instead of silently analysing
# another arch (CHS 200 x 10 against a design for another EI gave f/a 0.013 instead of the design's).
ARCHGEN_DESIGNS = ("archgen_table19.yaml", "archgen_table13.yaml", "archgen_table16.yaml")
SCALE = {"critical_length": "4 m", "EI": "23.72 kN m^2"}  # the scale of Table 19 (thesis section 4.5)


@pytest.fixture(scope="module")
def archgen_designs(tmp_path_factory):
    """{config: (design.json path, document)}: each shipped config through ``bendact archgen`` once."""
    tmp = tmp_path_factory.mktemp("archgen")
    return {config: _archgen_design(tmp, config) for config in ARCHGEN_DESIGNS}


def _archgen_design(tmp_path, config):
    """Run ``bendact archgen`` on a shipped config (scaled to lc_0 = 4 m, EI = 23.72 kN m^2 where the
    config is in model units; no figures) and return (design.json path, design document)."""
    data = yaml.safe_load((CONFIGS / config).read_text())
    data.setdefault("scale", SCALE)
    data["output"] = {"figures": False}
    cfg = tmp_path / f"ag_{config}"
    cfg.write_text(yaml.safe_dump(data))
    out = tmp_path / f"ag_{Path(config).stem}"
    r = runner.invoke(app, ["archgen", str(cfg), "-o", str(out)])
    assert r.exit_code == 0, r.output
    path = out / "design.json"
    return path, json.loads(path.read_text())


def _verify_design(tmp_path, design, section, name, **extra):
    spec = {"design_json": str(design), "rod": {"section": section, "material": {"E": "30 GPa", "fu": "500 MPa",
                                                                                  "G": "3 GPa"}},
            "cables": {"diameter": "10 mm"}, **extra}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / name
    r = runner.invoke(app, ["verify", str(path), "-o", str(out), "--no-figures", "-q"])
    doc = json.loads((out / "result.json").read_text()) if (out / "result.json").exists() else None
    return r, doc, out


@pytest.mark.parametrize("config", ARCHGEN_DESIGNS)
def test_design_json_gives_EI_and_rod_length(tmp_path, archgen_designs, config):
    """No rod.length, a CHS by t_over_R only: L and EI are the design's, and the activated arch reproduces
    the design's shape (departure < 0.5 % of L, half the default tolerance; measured 0.21 / 0.37 / 0.24 %, mostly
    the GFRP shear flexibility G = 3 GPa that archgen's elastica ignores; f/a within 0.003)."""
    design, doc_d = archgen_designs[config]
    r, doc, _ = _verify_design(tmp_path, design, {"shape": "chs", "t_over_R": 0.1}, "matched")
    assert r.exit_code in (0, 1), r.output
    s = doc["summary"]
    EI_design = doc_d["sections"][0]["EI"]
    assert s["rod_EI"]["value"] == pytest.approx(EI_design, rel=1e-9)
    assert s["design_EI"]["value"] == pytest.approx(EI_design, rel=1e-12)
    assert doc["spec"]["rod"]["length"] is None  # not copied by hand
    assert s["design_shape_departure"]["value"] < 0.005
    assert s["rise_to_span"]["value"] == pytest.approx(doc_d["geometry"]["rise_to_span"], abs=3e-3)
    assert "warnings" not in s


@pytest.mark.parametrize("config", ARCHGEN_DESIGNS)
def test_design_json_with_a_rod_of_another_EI_is_refused(tmp_path, archgen_designs, config):
    """A CHS 200 x 10 (EI = 810 kN m^2) against designs for EI = 23.72 kN m^2: the activation with the design's
    forces gives another, much flatter arch; refused with exit 2, naming design_json and both EIs, nothing written."""
    design, _ = archgen_designs[config]
    r, doc, out = _verify_design(tmp_path, design, {"shape": "chs", "De": "200 mm", "t": "10 mm"}, "chs200")
    assert r.exit_code == 2, r.output
    text = " ".join(r.output.split())
    assert "design_json" in text and "departs from the design_json shape" in text
    assert "23.72 kN m^2" in text and "rod.section" in text
    assert not out.exists()


def test_design_shape_tolerance_both_sides(tmp_path, archgen_designs):
    """A rod 10 % stiffer than the design: the departure D of the activated shape is measured once (a loose
    tolerance), then the same spec passes with design_shape_tolerance = 1.1 D (with a loud warning naming the
    EI mismatch) and is refused with 0.9 D; a rod 30 % stiffer is refused by the default tolerance (1 % of L)."""
    design, _ = archgen_designs[ARCHGEN_DESIGNS[0]]
    stiffer = {"shape": "chs", "t_over_R": 0.1, "EI": "26.092 kN m^2"}
    r, doc, _ = _verify_design(tmp_path, design, stiffer, "loose", design_shape_tolerance=0.5)
    assert r.exit_code in (0, 1), r.output
    D = doc["summary"]["design_shape_departure"]["value"]
    assert 0.005 < D < 0.05
    r_in, doc_in, _ = _verify_design(tmp_path, design, stiffer, "inside", design_shape_tolerance=1.1 * D)
    assert r_in.exit_code in (0, 1), r_in.output
    assert "warning" in r_in.output and "not the design's" in " ".join(r_in.output.split())
    assert doc_in["summary"]["warnings"]
    r_out, _, out = _verify_design(tmp_path, design, stiffer, "outside", design_shape_tolerance=0.9 * D)
    assert r_out.exit_code == 2, r_out.output
    assert not out.exists()
    much_stiffer = {**stiffer, "EI": "30.836 kN m^2"}
    r_def, _, _ = _verify_design(tmp_path, design, much_stiffer, "default")
    assert r_def.exit_code == 2, r_def.output


def test_rod_length_and_EI_needed_without_design_json(tmp_path):
    """Without a design_json, rod.length and a sized section stay required (exit 2 naming the key)."""
    r = runner.invoke(app, ["verify", str(_spec(tmp_path, **{"rod.length": None})), "-o", str(tmp_path / "o1")])
    assert r.exit_code == 2 and "rod.length" in r.output
    r = runner.invoke(app, ["verify", str(_spec(tmp_path, **{"rod.section": {"shape": "chs", "t_over_R": 0.1}})),
                            "-o", str(tmp_path / "o2")])
    assert r.exit_code == 2 and "EI" in r.output


def test_design_json_rod_length_mismatch_is_refused(tmp_path, archgen_designs):
    design, doc_d = archgen_designs[ARCHGEN_DESIGNS[0]]
    r, _, _ = _verify_design(tmp_path, design, {"shape": "chs", "t_over_R": 0.1}, "len",
                             **{"rod": {"length": 1.01 * doc_d["geometry"]["rod_length"],
                                        "section": {"shape": "chs", "t_over_R": 0.1}}})
    assert r.exit_code == 2 and "rod.length" in r.output


def _console_text(checks, width=80):
    import io

    from rich.console import Console

    from bendact_cli.cli.verify import checks_table

    buffer = io.StringIO()
    Console(file=buffer, width=width, force_terminal=False, color_system=None).print(checks_table(checks))
    return buffer.getvalue()


def test_checks_table_reads_in_an_80_column_terminal(tmp_path, monkeypatch):
    """Issue #11: the table cropped every number at 80 columns ("0.52…", "<= 12.26…"). Every row of the
    Table 24 arch (and of an arch with added members, whose checks are located by member name) shows its
    whole value, limit and margin within 80 columns, no ellipsis."""
    import io

    from rich.console import Console

    from bendact_cli.cli import verify as cli_verify
    from bendact_cli.cli.verify import check_rows

    buffer = io.StringIO()
    monkeypatch.setattr(cli_verify, "console", Console(file=buffer, width=80, color_system=None))
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(Path(__file__).resolve().parents[2] / "configs" / "verify_table24.yaml"),
                            "-o", str(out), "--no-figures"])
    assert r.exit_code == 1, r.output
    text = buffer.getvalue()
    assert "…" not in text and max(len(ln) for ln in text.splitlines()) <= 80
    checks = json.loads((out / "checks.json").read_text())["checks"]

    class Check:  # the check record the table is made from (checks.json holds every field)
        def __init__(self, d):
            self.__dict__.update(d)

    objs = [Check(c) for c in checks]
    rows = [row for _, group in check_rows(objs) for row in group]
    assert len(rows) == len(checks) == 16
    lines = text.splitlines()
    for name, at, value, limit, margin, passed in rows:   # each row whole on one line
        assert any(value in ln and limit in ln and margin in ln and (at in ln) and
                   ("pass" if passed else "FAIL") in ln for ln in lines), (name, value, limit, margin)
    # a long location (a member name) folds inside its column instead of pushing the numbers out
    long = Check({**checks[-1], "location": "diagonal_brace_left_quarter_long_name", "value": 123456.789,
                  "limit": 1e6, "margin": 7.1})
    text = _console_text([long])
    assert "…" not in text and max(len(ln) for ln in text.splitlines()) <= 80
    assert "1.235e+05" in text and "< 1e+06" in text and "+710.0 %" in text
