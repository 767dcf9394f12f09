"""End-to-end tests of ``bendact formfind`` through typer's CliRunner: success, exit 2 for bad
specs (nothing written), exit 3 for non-convergence (history written)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from bendact_cli.cli.app import app

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
runner = CliRunner()

#: Simo & Vu-Quoc (1986), 8 elements: tip of the Bathe-Bolourchi bend under 600 lb [in]
BATHE_TIP_IN = (15.79, 47.23, 53.37)
#: the issue's tolerance on each tip coordinate [in]
BATHE_TIP_TOL_IN = 0.3


def invoke(*args):
    return runner.invoke(app, list(args), catch_exceptions=False)


def write_spec(tmp_path: Path, data: dict, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def bathe() -> dict:
    return yaml.safe_load((CONFIGS / "formfind_bathe_bolourchi.yaml").read_text())


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_bathe_bolourchi_newton_succeeds_and_writes_every_output(tmp_path):
    """Sec. 3.6.2, Table 3: Newton, 8 elements, 300/450/600 lb: tip within 0.3 in of (15.79, 47.23, 53.37)."""
    out = tmp_path / "out"
    result = invoke("formfind", str(CONFIGS / "formfind_bathe_bolourchi.yaml"), "--out", str(out))
    assert result.exit_code == 0, result.output
    for name in ("nodes.csv", "elements.csv", "history.csv", "result.json", "geometry.png",
                 "curvature.png", "bending_moments.png"):
        assert (out / name).is_file(), name
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "ok" and doc["summary"]["converged"] is True
    tip = [v / 0.0254 for v in doc["summary"]["end_node_position"]["value"]]
    assert tip == pytest.approx(BATHE_TIP_IN, abs=BATHE_TIP_TOL_IN)
    nodes = read_csv(out / "nodes.csv")
    assert len(nodes) == 9 and "x [m]" in nodes[0] and "a1x [-]" in nodes[0]
    elements = read_csv(out / "elements.csv")
    assert len(elements) == 8 and {"K2 [1/m]", "M2 [N m]", "V3 [N]", "Gamma1 [-]"} <= set(elements[0])
    history = read_csv(out / "history.csv")
    assert float(history[-1]["load_factor"]) == 1.0


def test_default_output_folder_is_outputs_formfind_stem(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = write_spec(tmp_path, bathe(), "bend.yaml")
    result = invoke("formfind", str(spec), "--no-figures", "--quiet")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "outputs" / "formfind" / "bend" / "result.json").is_file()
    assert not list((tmp_path / "outputs" / "formfind" / "bend").glob("*.png"))


@pytest.mark.parametrize("change,fragment", [
    (lambda d: d["rods"][0].update(n_elemnts=8), "unknown key"),
    (lambda d: d["rods"][0]["section"].update(E="1e7 lb"), "rods[0].section.E"),
    (lambda d: d["rods"][0]["section"].update(I2="-0.08 in^4"), "greater than 0"),
    (lambda d: d["solver"]["newton"].update(tolerance=1e-8), "solver.newton.tolerance"),
    (lambda d: d["supports"][0].update(at="arm.start"), "unknown rod 'arm'"),
    (lambda d: d["supports"][0].update(frame={"matrix": [[1, 0, 0], [0, 1, 0], [0, 0, 2]]}), "not a rotation"),
    (lambda d: d["rods"][0].update(length="0 m"), "rods[0].length"),
], ids=["unknown-key", "bad-unit", "negative-stiffness", "unknown-solver-option", "bad-reference",
        "frame-not-rotation", "zero-length"])
def test_bad_spec_exits_2_and_writes_nothing(tmp_path, change, fragment):
    data = bathe()
    change(data)
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out))
    assert result.exit_code == 2
    assert fragment in result.output
    assert "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert not out.exists()


def test_rigid_body_motion_exits_2(tmp_path):
    data = bathe()
    data["supports"][0]["rotation"] = "free"
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out))
    assert result.exit_code == 2
    assert "rigid-body motion" in result.output
    assert not out.exists()


def test_missing_spec_file_exits_2(tmp_path):
    result = invoke("formfind", str(tmp_path / "nope.yaml"))
    assert result.exit_code == 2 and "not found" in result.output


def test_newton_iteration_limit_exits_3_with_history(tmp_path):
    data = bathe()
    data["solver"]["newton"].update(max_iterations=1, adaptive=False)
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out))
    assert result.exit_code == 3
    assert "did not converge" in result.output and "last residual" in result.output
    assert (out / "history.csv").is_file()
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "not_converged" and doc["summary"]["converged"] is False


@pytest.mark.parametrize("mass", ["stiffness", pytest.param("lumped", marks=pytest.mark.slow)])
def test_dr_mass_kinds_reach_the_same_elastica(tmp_path, mass):
    """The thesis's 3.6.1 elastica (straight start) by DR with either mass kind, through the CLI."""
    data = yaml.safe_load((CONFIGS / "formfind_elastica.yaml").read_text())
    data["solver"]["dr"]["mass"] = mass
    if mass == "stiffness":
        del data["solver"]["dr"]["beta"]
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out), "--no-figures")
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "result.json").read_text())
    assert doc["summary"]["midspan_height_error_pct"]["value"] == pytest.approx(0.611, abs=0.002)


def test_dr_step_limit_exits_3_with_history_so_far(tmp_path):
    data = yaml.safe_load((CONFIGS / "formfind_elastica.yaml").read_text())
    data["solver"]["dr"]["max_steps"] = 7
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out))
    assert result.exit_code == 3
    assert "7 steps" in result.output and "last residual" in result.output
    history = read_csv(out / "history.csv")
    assert 1 <= len(history) <= 8
    assert "kinetic_translational [J]" in history[0]


def test_nodes_csv_of_a_run_is_a_valid_initial_geometry(tmp_path):
    """Chaining: the nodes.csv (positions and frames) of a run starts the next one; restarted from
    its own equilibrium Newton needs at most one iteration and stays put."""
    first = tmp_path / "first"
    assert invoke("formfind", str(CONFIGS / "formfind_elastica_newton.yaml"), "--out", str(first),
                  "--no-figures", "-q").exit_code == 0
    data = yaml.safe_load((CONFIGS / "formfind_elastica_newton.yaml").read_text())
    data["rods"][0]["geometry"] = {"nodes_csv": {"path": "first/nodes.csv"}}
    second = tmp_path / "second"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(second), "--no-figures", "-q")
    assert result.exit_code == 0, result.output
    a = json.loads((first / "result.json").read_text())["summary"]
    b = json.loads((second / "result.json").read_text())["summary"]
    assert b["iterations"]["value"] <= 1
    assert b["mid_node_position"]["value"] == pytest.approx(a["mid_node_position"]["value"], abs=1e-9)
    # a nodes.csv with another number of nodes is a bad input
    data["rods"][0]["n_elements"] = 12
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(tmp_path / "third"))
    assert result.exit_code == 2 and "has 11 nodes" in result.output
    assert not (tmp_path / "third").exists()


def test_dr_run_writes_the_dr_figures(tmp_path):
    """A short DR run (the 3.6.1 elastica on 6 elements from the L0 arc): exit 0, the DR figures
    (kinetic energies, shapes at several steps) and a history whose kinetic energy vanishes."""
    data = yaml.safe_load((CONFIGS / "formfind_elastica_newton.yaml").read_text())
    data["rods"][0]["n_elements"] = 6
    data["solver"] = {"method": "dr", "dr": {"max_steps": 20000}}
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out), "-q")
    assert result.exit_code == 0, result.output
    for name in ("fig19_shapes.png", "kinetic_energy.png", "fig18_length_history.png"):
        assert (out / name).is_file(), name
    history = read_csv(out / "history.csv")
    peak = max(float(r["kinetic_translational [J]"]) for r in history)
    assert float(history[-1]["kinetic_translational [J]"]) < 1e-9 * peak


# ---------------------------------------------------------------------------------------------
# issue 9: the reported rod, stagnation, progress, signed heights and branches
def gfrp_rod(n=20, geometry=None, **extra) -> dict:
    """The issue's 12 m GFRP CHS 60 x 5 rod pinned over a 10 m chord (no solver block: defaults)."""
    data = {"rods": [{"name": "rod", "n_elements": n, "length": "12 m",
                      "geometry": geometry or {"arc": {"start": [0, 0, 0], "end": ["10 m", 0, 0],
                                                       "length": "12 m", "turn": "cw"}},
                      "section": {"shape": "chs", "De": "60 mm", "t": "5 mm", "E": "30 GPa",
                                  "E_over_G": 2.6, "density": 1900}}],
            "supports": [{"at": "rod.start", "rotation": ["wx", "wy"]},
                         {"at": "rod.end", "rotation": ["wx", "wy"]}]}
    data.update(extra)
    return data


def test_reported_12m_rod_converges_with_the_default_solver(tmp_path):
    """Issue 9: 20 and 24 elements with a load and gravity stalled for 200 000 steps before the
    fix; now a few tens of steps, on the arch branch (positive height, +y up)."""
    for n in (20, 24):
        data = gfrp_rod(n, loads=[{"at": "rod.mid", "force": [0, "-500 N", 0]}], gravity=[0, -9.81, 0])
        out = tmp_path / f"out{n}"
        result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out), "--no-figures", "-q")
        assert result.exit_code == 0, result.output
        s = json.loads((out / "result.json").read_text())["summary"]
        assert s["steps"]["value"] < 100
        assert s["branch"] == "arch" and s["midspan_height"]["value"] > 2.5
        assert s["up_direction"]["value"] == pytest.approx([0, 1, 0])


def test_straight_start_hanging_under_gravity_reports_a_negative_height(tmp_path):
    """A straight start under gravity settles on the hanging equilibrium: the height is signed
    (opposite to gravity is up) and the branch says so; an explicit 'up' flips the sign."""
    straight = {"straight": {"start": [0, 0, 0], "end": ["10 m", 0, 0]}}
    out = tmp_path / "hang"
    result = invoke("formfind", str(write_spec(tmp_path, gfrp_rod(20, straight, gravity=[0, -9.81, 0]))),
                    "--out", str(out), "--no-figures")
    assert result.exit_code == 0, result.output
    assert "hanging" in result.output
    s = json.loads((out / "result.json").read_text())["summary"]
    assert s["branch"] == "hanging"
    assert s["midspan_height"]["value"] == pytest.approx(-s["midspan_distance_from_chord"]["value"])
    assert s["midspan_height"]["value"] < -2.5
    out2 = tmp_path / "hang_down_up"
    data = gfrp_rod(20, straight, gravity=[0, -9.81, 0], up=[0, -1, 0])
    assert invoke("formfind", str(write_spec(tmp_path, data, "up.yaml")), "--out", str(out2), "--no-figures",
                  "-q").exit_code == 0
    s2 = json.loads((out2 / "result.json").read_text())["summary"]
    assert s2["branch"] == "arch" and s2["midspan_height"]["value"] == pytest.approx(-s["midspan_height"]["value"])


def test_arc_bulging_down_is_the_hanging_branch_without_gravity(tmp_path):
    """No gravity: up is the rod's a2 direction (z) x the chord (+x) = +y; an arc turning
    counter-clockwise bulges to -y and stays there."""
    geometry = {"arc": {"start": [0, 0, 0], "end": ["10 m", 0, 0], "length": "12 m", "turn": "ccw"}}
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, gfrp_rod(20, geometry))), "--out", str(out), "--no-figures",
                    "-q")
    assert result.exit_code == 0, result.output
    s = json.loads((out / "result.json").read_text())["summary"]
    assert s["branch"] == "hanging" and s["midspan_height"]["value"] < -2.5


def test_progress_lines_off_a_terminal_and_none_with_quiet(tmp_path, monkeypatch):
    """Off a terminal DR prints a plain progress line (step, residual, kinetic energy) on stderr
    every BENDACT_PROGRESS_INTERVAL seconds (0 here: every step); --quiet prints nothing."""
    monkeypatch.setenv("BENDACT_PROGRESS_INTERVAL", "0")
    spec = write_spec(tmp_path, gfrp_rod(10))
    result = invoke("formfind", str(spec), "--out", str(tmp_path / "a"), "--no-figures")
    assert result.exit_code == 0, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.startswith("formfind ")]
    steps = json.loads((tmp_path / "a" / "result.json").read_text())["summary"]["steps"]["value"]
    assert len(lines) == steps
    assert "stage main: step 1, residual" in lines[0] and "kinetic energy" in lines[0] and lines[0].endswith(" J")
    assert f"step {steps}," in lines[-1]
    quiet = invoke("formfind", str(spec), "--out", str(tmp_path / "b"), "--no-figures", "--quiet")
    assert quiet.exit_code == 0 and quiet.output == ""
    monkeypatch.setenv("BENDACT_PROGRESS_INTERVAL", "soon")
    bad = invoke("formfind", str(spec), "--out", str(tmp_path / "c"), "--no-figures")
    assert bad.exit_code == 2 and "BENDACT_PROGRESS_INTERVAL" in bad.output


def tension_stiffened_cantilever() -> dict:
    """A cantilever pulled along its axis by 10 kN with a 50 N side load: the tension's geometric
    stiffness is ~900x the bending stiffness (P L^2 / EI), which the coupled (material) mass does
    not see, so DR makes no progress; Newton solves it (an equilibrium exists)."""
    return {"rods": [{"name": "rod", "n_elements": 8,
                      "geometry": {"straight": {"start": [0, 0, 0], "end": ["3 m", 0, 0]}},
                      "section": {"A": 1.0, "AQ2": 0.5, "AQ3": 0.5, "J": 8e-7, "I2": 1e-6, "I3": 1.5e-6,
                                  "E": "100 MPa", "E_over_G": 1.0}}],
            "supports": [{"at": "rod.start"}],
            "loads": [{"at": "rod.end", "force": ["10 kN", "50 N", 0]}]}


def test_stalled_dr_stops_early_with_exit_3_and_what_to_try(tmp_path):
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, tension_stiffened_cantilever())), "--out", str(out),
                    "--no-figures")
    assert result.exit_code == 3
    text = " ".join(result.output.split())
    assert "stalled" in text and "solver.method: newton" in text and "solver.dr.mass: lumped" in text
    history = read_csv(out / "history.csv")
    assert len(history) < 500            # far below the default max_steps (5000)
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "not_converged"
    data = tension_stiffened_cantilever()
    data["solver"] = {"method": "newton", "newton": {"load_steps": 4}}
    assert invoke("formfind", str(write_spec(tmp_path, data, "newton.yaml")), "--out", str(tmp_path / "nw"),
                  "--no-figures", "-q").exit_code == 0


def test_progress_on_a_terminal_shows_step_residual_and_energy(tmp_path, monkeypatch):
    """On a terminal the live status line carries the stage, step, residual and kinetic energy of DR,
    updated while the run goes (issue #11: a spinner alone said nothing)."""
    from bendact_cli.cli import formfind as cli_ff

    updates = []

    class Status:
        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def update(self, text):
            updates.append(text)

    monkeypatch.setattr(cli_ff, "is_interactive", lambda: True)
    monkeypatch.setattr(cli_ff.console, "status", lambda text: Status())
    live = cli_ff._live_progress
    monkeypatch.setattr(cli_ff, "_live_progress", lambda status, what: live(status, what, every=0.0))  # every step
    spec = write_spec(tmp_path, gfrp_rod(10))
    result = invoke("formfind", str(spec), "--out", str(tmp_path / "a"), "--no-figures")
    assert result.exit_code == 0, result.output
    steps = json.loads((tmp_path / "a" / "result.json").read_text())["summary"]["steps"]["value"]
    assert len(updates) == steps
    import re

    m = re.search(r"stage main: step (\d+), residual ([\d.e+-]+), kinetic energy ([\d.e+-]+) J$", updates[-1])
    assert m and int(m.group(1)) == steps and "form-finding with dr (10 elements" in updates[-1]
    assert result.stderr == ""                                   # the plain lines are for logs only
