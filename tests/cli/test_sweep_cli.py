"""`bendact sweep` end to end: outputs, --workers, --resume, bad input (exit 2), all points failed (exit 3)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app

runner = CliRunner()

SMALL = """
name: small
base:
  kind: analytical
  fixed: {shape_factor: 0.33, E: 30 GPa, fu: 400 MPa}
parameters:
  - {name: inflexion_angle, start: 1 deg, stop: 20 deg, num: 9}
  - {name: rod_slenderness, values: [0.5, 1.0, 2.0]}
record: [utilisation, axial_share]
limits:
  utilisation: {max: 1.0}
figures:
  - {file: lines.png, kind: lines, x: inflexion_angle, y: utilisation, family: rod_slenderness, x_unit: deg}
  - {file: map.png, kind: contour, x: rod_slenderness, y: inflexion_angle, z: utilisation, levels: [0.3, 1, 3]}
"""


def _write(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def _run(*args):
    return runner.invoke(app, ["sweep", *map(str, args)])


def test_success_writes_grid_result_and_figures(tmp_path):
    spec = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    res = _run(spec, "--out", out)
    assert res.exit_code == 0, res.output
    assert {p.name for p in out.iterdir()} == {"grid.csv", "result.json", "lines.png", "map.png", "report.md",
                                               "report.html"}
    lines = (out / "grid.csv").read_text().splitlines()
    assert lines[0] == "point,inflexion_angle [rad],rod_slenderness [-],utilisation [-],axial_share [-],feasible,status,message"
    assert len(lines) == 1 + 27
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "ok" and doc["summary"]["n_points"] == 27 and doc["summary"]["n_failed"] == 0
    assert 0 < doc["summary"]["n_feasible"] < 27
    assert doc["summary"]["utilisation_max"]["unit"] == "-"


def test_workers_do_not_change_the_table(tmp_path):
    spec = _write(tmp_path, SMALL.replace("name: small", "name: small\nchunk_size: 4"))
    assert _run(spec, "--out", tmp_path / "a", "--no-figures").exit_code == 0
    assert _run(spec, "--out", tmp_path / "b", "--no-figures", "--workers", "2").exit_code == 0
    assert (tmp_path / "a" / "grid.csv").read_text() == (tmp_path / "b" / "grid.csv").read_text()


def test_resume_skips_points_already_in_grid(tmp_path):
    spec = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert _run(spec, "--out", out, "--no-figures").exit_code == 0
    first = (out / "grid.csv").read_text()
    # extend the grid: the old 27 points are resumed, the 9 new ones computed
    spec2 = _write(tmp_path, SMALL.replace("[0.5, 1.0, 2.0]", "[0.5, 1.0, 2.0, 3.0]"))
    res = _run(spec2, "--out", out, "--no-figures", "--resume")
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "result.json").read_text())
    assert doc["summary"]["n_resumed"] == 27 and doc["summary"]["n_points"] == 36
    old_rows = {tuple(r.split(",")[1:3]): r.split(",")[3:] for r in first.splitlines()[1:]}
    for row in (out / "grid.csv").read_text().splitlines()[1:]:
        key = tuple(row.split(",")[1:3])
        if key in old_rows:
            assert row.split(",")[3:] == old_rows[key]


def test_resume_from_checkpoint_of_an_interrupted_run(tmp_path):
    from bendact_cli.cli.sweep import CHECKPOINT, _Checkpoint, _spec_hash
    from bendact_cli.design.sweep import run_sweep
    from bendact_cli.spec.sweep import load_sweep_spec, resolve_sweep

    spec_path = _write(tmp_path, SMALL)
    spec, lines, _ = load_sweep_spec(spec_path)
    problem = resolve_sweep(spec, lines, spec_path)
    out = tmp_path / "out"
    ck = _Checkpoint(out / CHECKPOINT, _spec_hash(spec, None), problem)
    done = []

    def progress(d, t, idx, chunk):
        if not done:  # only the first chunk reaches the checkpoint, then the run "dies"
            ck.add(idx[:10], type(chunk)({q: v[:10] for q, v in chunk.values.items()}, chunk.status[:10],
                                          chunk.message[:10]))
            done.append(1)

    run_sweep(problem, progress=progress)
    ck.close()
    res = _run(spec_path, "--out", out, "--no-figures", "--resume")
    assert res.exit_code == 0, res.output
    assert json.loads((out / "result.json").read_text())["summary"]["n_resumed"] == 10
    assert not (out / CHECKPOINT).exists()


def test_resume_refuses_a_changed_base_case(tmp_path):
    spec = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert _run(spec, "--out", out, "--no-figures").exit_code == 0
    spec2 = _write(tmp_path, SMALL.replace("shape_factor: 0.33", "shape_factor: 0.25"))
    res = _run(spec2, "--out", out, "--no-figures", "--resume")
    assert res.exit_code == 2 and "base case changed" in res.output


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("name: inflexion_angle,", "name: inflexion_angel,", "parameters[0].name (line 7): unknown parameter 'inflexion_angel'"),
        ("values: [0.5, 1.0, 2.0]", "values: []", "parameters[1].values (line 8): 'values' is empty"),
        ("values: [0.5, 1.0, 2.0]", "values: [0.5, 2.0, 1.0]", "strictly monotonic"),
        ("start: 1 deg, stop: 20 deg, num: 9", "start: 1 deg, stop: 1 deg, num: 9", "empty range"),
        ("start: 1 deg", "start: 1 m", "expected an angle"),
        ("{max: 1.0}", "{max: 1 MPa}", "limits.utilisation.max (line 11)"),
        ("record: [utilisation, axial_share]", "record: [utilisation, stress]", "unknown quantity 'stress'"),
        ("family: rod_slenderness, x_unit", "family: shape_factor, x_unit", "figures[0].family"),
        ("kind: analytical", "kind: shell", "base.kind"),
        ("num: 9", "num: 0", "parameters[0].num"),
        ("fixed: {shape_factor: 0.33,", "fixed: {shape_factr: 0.33,", "base.fixed.shape_factr"),
    ],
)
def test_bad_input_exits_2_with_the_key(tmp_path, old, new, message):
    assert old in SMALL
    spec = _write(tmp_path, SMALL.replace(old, new))
    res = _run(spec, "--out", tmp_path / "out")
    assert res.exit_code == 2, res.output
    assert message in " ".join(res.output.split()), res.output
    assert "Traceback" not in res.output
    assert not (tmp_path / "out").exists() or not (tmp_path / "out" / "result.json").exists()


def test_large_grid_needs_yes(tmp_path):
    spec = _write(tmp_path, """
        base: {kind: analytical}
        parameters:
          - {name: inflexion_angle, start: 0.01, stop: 1, num: 101}
          - {name: rod_slenderness, start: 0.2, stop: 3, num: 101}
          - {name: shape_factor, start: 0.25, stop: 0.5, num: 101}
        record: [utilisation]
    """)
    res = _run(spec, "--out", tmp_path / "out")
    assert res.exit_code == 2 and "--yes" in res.output


def test_missing_spec_file_exits_2(tmp_path):
    res = _run(tmp_path / "nope.yaml")
    assert res.exit_code == 2 and "not found" in res.output


def test_bad_workers_exits_2(tmp_path):
    res = _run(_write(tmp_path, SMALL), "--workers", "0", "--out", tmp_path / "o")
    assert res.exit_code == 2 and "--workers" in res.output


def test_all_points_failed_exits_3_and_still_writes_the_grid(tmp_path):
    spec = _write(tmp_path, SMALL.replace("start: 1 deg, stop: 20 deg", "start: 200 deg, stop: 210 deg"))
    out = tmp_path / "out"
    res = _run(spec, "--out", out, "--no-figures")
    assert res.exit_code == 3, res.output
    grid = (out / "grid.csv").read_text()
    assert "infeasible" in grid and "inflexion_angle" in grid


VERIFY = """
name: vs
base:
  kind: verify
  spec: {base}
  fixed: {{loads.sls_patterns: [symmetric]}}
parameters:
  - {{name: activation.T0, values: [2.475 kN, 11.678 kN]}}
record: [force_ratio, rise_to_span_achieved, checks_passed]
figures:
  - {{file: t.png, kind: lines, x: activation.T0, y: force_ratio, x_unit: kN}}
"""
CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def test_verify_kind_sweeps_dotted_paths_of_a_verify_spec(tmp_path):
    """Table 24 rows 1 and 3 through the verify engine: T0 -> f/a = 0.016 and 0.080 (printed values)."""
    spec = _write(tmp_path, VERIFY.format(base=CONFIGS / "verify_table24.yaml"))
    out = tmp_path / "out"
    res = _run(spec, "--out", out)
    assert res.exit_code == 0, res.output
    rows = [r.split(",") for r in (out / "grid.csv").read_text().splitlines()]
    assert rows[0][:3] == ["point", "activation.T0 [N]", "force_ratio [-]"]
    assert [float(r[1]) for r in rows[1:]] == [2475.0, 11678.0]
    assert [float(r[3]) for r in rows[1:]] == pytest.approx([0.016, 0.080], abs=0.002)
    assert (out / "t.png").exists()


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("name: activation.T0,", "name: activation.T00,", "parameters[0].name (line 8): unknown or invalid parameter path 'activation.T00'"),
        ("name: activation.T0,", "name: \"deviators.lengths[7]\",", "item [7] does not exist"),
        ("kind: verify", "kind: tied_arch", "base.spec"),
    ],
)
def test_verify_kind_bad_paths_exit_2(tmp_path, old, new, message):
    spec = _write(tmp_path, VERIFY.format(base=CONFIGS / "verify_table24.yaml").replace(old, new))
    res = _run(spec, "--out", tmp_path / "out")
    assert res.exit_code == 2, res.output
    assert message in " ".join(res.output.split()), res.output


def test_verify_kind_needs_a_base_spec(tmp_path):
    spec = _write(tmp_path, "base: {kind: verify}\nparameters: [{name: activation.T0, values: [1]}]\n")
    res = _run(spec, "--out", tmp_path / "out")
    assert res.exit_code == 2 and "needs 'spec'" in res.output


def test_archgen_kind_reproduces_table16_forces(tmp_path):
    """Dotted paths into configs/archgen_table16.yaml; at its own values (theta0 = 40 deg, alpha1 = 105 deg)
    Table 16 prints T1 = 0.9659, Q1 = -0.2588 (T0 = 1); the force polygon does not depend on theta0."""
    spec = _write(tmp_path, f"""
        base: {{kind: archgen, spec: {CONFIGS / 'archgen_table16.yaml'}}}
        parameters:
          - {{name: theta_inflexion0, values: [35 deg, 40 deg, 50 deg]}}
        record: [T1, Q1, rise_to_span]
    """)
    out = tmp_path / "out"
    res = _run(spec, "--out", out)
    assert res.exit_code == 0, res.output
    rows = [r.split(",") for r in (out / "grid.csv").read_text().splitlines()[1:]]
    assert all(abs(float(r[2]) - 0.9659) < 1e-4 and abs(float(r[3]) + 0.2588) < 1e-4 for r in rows)
    f_a = [float(r[4]) for r in rows]
    assert f_a == sorted(f_a)  # more curvature, more rise


def test_archgen_kind_unknown_path_exits_2(tmp_path):
    spec = _write(tmp_path, f"""
        base: {{kind: archgen, spec: {CONFIGS / 'archgen_table16.yaml'}}}
        parameters:
          - {{name: theta_inflexion, values: [35 deg]}}
    """)
    res = _run(spec, "--out", tmp_path / "out")
    assert res.exit_code == 2 and "unknown or invalid parameter path 'theta_inflexion'" in " ".join(res.output.split())


def test_progress_bar_on_a_terminal(tmp_path, monkeypatch):
    import bendact_cli.cli.sweep as cli_sweep

    monkeypatch.setattr(cli_sweep, "is_interactive", lambda: True)
    res = _run(_write(tmp_path, SMALL), "--out", tmp_path / "out", "--no-figures")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / "grid.csv").exists()


@pytest.mark.slow
def test_large_grid_runs_with_yes(tmp_path):  # ~12 s: writing a 1e6-row grid.csv
    spec = _write(tmp_path, """
        base: {kind: analytical, fixed: {rod_slenderness: 1.0}}
        parameters:
          - {name: inflexion_angle, start: 0.01, stop: 1, num: 1001}
          - {name: shape_factor, start: 0.25, stop: 0.5, num: 1000}
        record: [elastica_modulus]
    """)
    res = _run(spec, "--out", tmp_path / "out", "--yes", "--no-figures")
    assert res.exit_code == 0, res.output
    assert "1001000 points" in res.output


def test_figures_with_select_panels_and_several_quantities(tmp_path):
    spec = _write(tmp_path, """
        base: {kind: analytical, fixed: {fu_over_E: 0.0133}}
        parameters:
          - {name: inflexion_angle, start: 0.01, stop: 0.3, num: 6}
          - {name: rod_slenderness, values: [1, 2, 3]}
          - {name: shape_factor, values: [0.25, 0.33]}
        record: [utilisation, axial_term, bending_term]
        limits: {utilisation: {max: 1}}
        figures:
          - {file: a.png, kind: lines, x: inflexion_angle, y: [axial_term, bending_term], family: rod_slenderness,
             select: {shape_factor: 0.33}, x_unit: deg, log_y: true}
          - {file: b.png, kind: contour, x: rod_slenderness, y: inflexion_angle, z: utilisation, panels: shape_factor}
          - {file: c.png, kind: lines, x: inflexion_angle, y: utilisation, family: rod_slenderness}
    """)
    res = _run(spec, "--out", tmp_path / "out")
    # c.png leaves shape_factor free: a clear error naming the figure, exit 2, nothing written
    assert res.exit_code == 2 and "figures[2]" in res.output and "shape_factor" in res.output
    assert not (tmp_path / "out").exists()
    spec.write_text(spec.read_text().replace("  - {file: c.png, kind: lines, x: inflexion_angle, y: utilisation, "
                                             "family: rod_slenderness}\n", ""))
    res = _run(spec, "--out", tmp_path / "out")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / "a.png").exists() and (tmp_path / "out" / "b.png").exists()


# --------------------------------------------------------------------------- hostile input (issue 10)


def _checkpoint_run(tmp_path, base_spec_text=None):
    """An interrupted run of SMALL: its checkpoint holds the first 10 points."""
    from bendact_cli.cli.sweep import CHECKPOINT, _Checkpoint, _spec_hash
    from bendact_cli.design.sweep import run_sweep
    from bendact_cli.spec.sweep import load_sweep_spec, resolve_sweep

    spec_path = _write(tmp_path, SMALL)
    spec, lines, _ = load_sweep_spec(spec_path)
    problem = resolve_sweep(spec, lines, spec_path)
    out = tmp_path / "out"
    ck = _Checkpoint(out / CHECKPOINT, _spec_hash(spec, None), problem)
    done = []

    def progress(d, t, idx, chunk):
        if not done:
            ck.add(idx[:10], type(chunk)({q: v[:10] for q, v in chunk.values.items()}, chunk.status[:10],
                                          chunk.message[:10]))
            done.append(1)

    run_sweep(problem, progress=progress)
    ck.close()
    return spec_path, out, out / CHECKPOINT


def test_resume_refuses_a_checkpoint_of_another_base_case(tmp_path):
    spec_path, out, ckpt = _checkpoint_run(tmp_path)
    other = _write(tmp_path, SMALL.replace("shape_factor: 0.33", "shape_factor: 0.25"), "other.yaml")
    res = _run(other, "--out", out, "--no-figures", "--resume")
    assert res.exit_code == 2 and "--resume" in res.output and "another base case" in res.output, res.output


@pytest.mark.parametrize("damage", ["binary", "header", "middle_line", "params"])
def test_resume_refuses_a_damaged_checkpoint(tmp_path, damage):
    spec_path, out, ckpt = _checkpoint_run(tmp_path)
    lines = ckpt.read_text().splitlines()
    if damage == "binary":
        ckpt.write_bytes(bytes(range(256)))
    elif damage == "header":
        ckpt.write_text("{not json\n" + "\n".join(lines[1:]) + "\n")
    elif damage == "middle_line":
        ckpt.write_text("\n".join(lines[:3] + ['{"params": [1.0'] + lines[3:]) + "\n")
    else:
        ckpt.write_text("\n".join(lines[:2] + [lines[2].replace('"params": [', '"params": [7.0, ')] + lines[3:]) + "\n")
    res = _run(spec_path, "--out", out, "--no-figures", "--resume")
    assert res.exit_code == 2 and "--resume" in res.output, res.output
    assert "Traceback" not in res.output


def test_resume_tolerates_a_last_line_cut_by_the_interruption(tmp_path):
    spec_path, out, ckpt = _checkpoint_run(tmp_path)
    text = ckpt.read_text()
    ckpt.write_text(text[: len(text) - 25])  # the last record cut in the middle
    res = _run(spec_path, "--out", out, "--no-figures", "--resume")
    assert res.exit_code == 0, res.output
    assert json.loads((out / "result.json").read_text())["summary"]["n_resumed"] == 9


def test_resume_refuses_a_grid_without_its_result(tmp_path):
    spec = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert _run(spec, "--out", out, "--no-figures").exit_code == 0
    (out / "result.json").unlink()
    res = _run(spec, "--out", out, "--no-figures", "--resume")
    # refused by the output-folder check already (a folder without result.json is no bendact run) ...
    assert res.exit_code == 2 and "not a bendact run" in res.output, res.output
    # ... and by the resume reader itself
    from bendact_cli.cli.sweep import _read_known
    from bendact_cli.errors import SpecError
    from bendact_cli.spec.sweep import load_sweep_spec, resolve_sweep

    spec_model, lines, _ = load_sweep_spec(spec)
    with pytest.raises(SpecError, match="no result.json"):
        _read_known(out, resolve_sweep(spec_model, lines, spec), "any")


def test_resume_refuses_a_base_spec_that_changed(tmp_path):
    """kind verify/archgen: the base spec's content is part of the hash (a 5 m rod never reuses
    the 4 m rod's points)."""
    root = Path(__file__).resolve().parents[2] / "configs"
    base = (root / "archgen_table16.yaml").read_text()
    (tmp_path / "archgen_table16.yaml").write_text(base)
    spec = tmp_path / "sweep.yaml"
    spec.write_text((root / "sweep_archgen_table16.yaml").read_text())
    out = tmp_path / "out"
    assert _run(spec, "--out", out, "--no-figures").exit_code == 0
    (tmp_path / "archgen_table16.yaml").write_text(base + "\n# edited\ndescription: changed\n"
                                                   if "description" not in base else base.replace("description:", "description: changed"))
    res = _run(spec, "--out", out, "--no-figures", "--resume")
    assert res.exit_code == 2 and "base case changed" in res.output, res.output


def test_workers_beyond_the_cpus_are_capped_with_a_note(tmp_path):
    from bendact_cli.design.sweep import cpu_count

    spec = _write(tmp_path, SMALL)
    res = _run(spec, "--out", tmp_path / "o", "--no-figures", "--workers", "1000")
    assert res.exit_code == 0, res.output
    assert "--workers 1000 capped to" in res.output
    assert json.loads((tmp_path / "o" / "result.json").read_text())["workers"] <= cpu_count()


def test_a_rerun_leaves_no_figure_of_the_previous_run(tmp_path):
    spec = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert _run(spec, "--out", out).exit_code == 0
    assert (out / "map.png").exists()
    assert _run(spec, "--out", out, "--no-figures").exit_code == 0
    assert {p.name for p in out.iterdir()} == {"grid.csv", "result.json", "report.md", "report.html"}


@pytest.mark.parametrize("old, new, key", [
    ("file: lines.png", "file: ../lines.png", "figures[0].file"),
    ("file: lines.png", "file: /tmp/lines.png", "figures[0].file"),
    ("file: map.png", "file: lines.png", "figures[1].file"),
    ("levels: [0.3, 1, 3]", "levels: [0.3, 1, 3], level_format: '{:d}'", "figures[1].level_format"),
    ("levels: [0.3, 1, 3]", "levels: [0.3, 1, 3], shade: [{limits: [utilisation], color: nocolour}]",
     "figures[1].shade[0].color"),
    ("num: 9", "num: 10000000000", "parameters[0].num"),
    ("num: 9", "num: 2000000", "parameters"),
])
def test_bad_figures_and_grids_are_refused_before_the_grid(tmp_path, old, new, key):
    spec = _write(tmp_path, SMALL.replace(old, new))
    res = _run(spec, "--out", tmp_path / "o")
    assert res.exit_code == 2 and f"error: {key} (line" in res.output, res.output
    assert not (tmp_path / "o").exists() and not (tmp_path.parent / "lines.png").exists()
