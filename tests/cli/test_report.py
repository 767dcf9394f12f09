"""The run report (io/report.py): report.md and report.html of every command (issue #11)."""

from __future__ import annotations

import base64
import json
import re

import pytest

from bendact_cli.io.report import Report, engineering, report_html, report_markdown
from tests.cli.conftest import RUNS

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("command", list(RUNS))
def test_every_command_writes_a_report_with_methods_inputs_results_and_its_figures(command, command_runs):
    out = command_runs[command]
    md = (out / "report.md").read_text()
    page = (out / "report.html").read_text()
    doc = json.loads((out / "result.json").read_text())
    assert md.startswith(f"# bendact {command}: ")
    for heading in ("## Methods", "## Inputs", "## Results", "## Figures"):
        assert heading in md, heading
    assert "thesis ch." in md and "thesis ch." in page          # each method names its source
    assert f"Status: **{doc['status']}**" in md
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs, "the run wrote no figure"
    # markdown links every figure by its relative name; html embeds the very bytes of each
    assert sorted(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)) == pngs
    embedded = re.findall(r'<img src="data:image/png;base64,([^"]+)" alt="([^"]+)"', page)
    assert sorted(name for _, name in embedded) == pngs
    for data, name in embedded:
        raw = base64.b64decode(data)
        assert raw.startswith(PNG_MAGIC) and raw == (out / name).read_bytes(), name
    assert 'src="fig' not in page                               # nothing left to a side file


def test_verify_report_has_every_check_with_its_margin_and_inputs_in_engineering_units(command_runs):
    out = command_runs["verify"]
    md = (out / "report.md").read_text()
    checks = json.loads((out / "checks.json").read_text())["checks"]
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and ln.rstrip().endswith(("| pass |", "| FAIL |"))]
    assert len(rows) == len(checks)
    for row, ch in zip(rows, checks):
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[0] == (ch["stage"] or "-")
        assert cells[1] == ch["name"].split(":")[0].replace("_", " ")
        assert cells[5] == f"{100 * ch['margin']:+.1f} %"
        assert cells[6] == ("pass" if ch["passed"] else "FAIL")
    n_fail = sum(not c["passed"] for c in checks)
    assert f"{len(checks) - n_fail} of {len(checks)} checks pass, {n_fail} fail" in md
    # the Table 24 spec: E = 30 GPa, fu = 500 MPa, T0 = 11.678 kN, d = 10 mm, q_k = 5 kN/m^2 (SI in the echo)
    for text in ("| rod.material.E | 30 GPa |", "| rod.material.fu | 500 MPa |", "| activation.T0 | 11.678 kN |",
                 "| cables.diameter | 10 mm |", "| loads.q_k | 5 kN/m^2 |", "| deviators.lengths | [300, 400, 300] mm |"):
        assert text in md, text
    page = (out / "report.html").read_text()
    assert page.count('<td class="fail">FAIL</td>') == n_fail
    assert page.count('<td class="pass">pass</td>') == len(checks) - n_fail


def test_prototype_report_checks_are_the_utilisations_of_checks_csv(command_runs):
    import csv

    out = command_runs["prototype"]
    md = (out / "report.md").read_text()
    table = list(csv.DictReader((out / "checks.csv").open()))
    rod_rows = [ln for ln in md.splitlines() if "| rod stress / fud |" in ln]
    assert len(rod_rows) == len(table)
    for row, ref in zip(rod_rows, table):
        cells = [c.strip() for c in row.strip("|").split("|")]
        u = float(ref["rod_utilisation_fud"])
        assert cells[0] == ref["stage"] and cells[3] == f"{u:.4g}" and cells[5] == f"{100 * (1 - u):+.1f} %"


def test_engineering_units():
    assert engineering(11678.0, "N") == "11.678 kN"
    assert engineering(23.72e3, "N m^2") == "23.72 kN m^2"
    assert engineering(-2500.0, "N m") == "-2.5 kN m"
    assert engineering(30e9, "Pa") == "30 GPa"            # moduli
    assert engineering(400e6, "Pa") == "400 MPa"          # strengths
    assert engineering(5e3, "Pa") == "5 kN/m^2"           # loads
    assert engineering(0.0095, "m") == "9.5 mm" and engineering(4.0, "m") == "4 m"
    assert engineering(1.021e-3, "m^2") == "1021 mm^2"
    assert engineering(7.907e-7, "m^4") == "79.07 cm^4"
    assert engineering(0.5235987755982988, "rad") == "30 deg"
    assert engineering([0.3, 0.4], "m") == "[300, 400] mm"
    assert engineering(list(range(20)), "m") == "[0, 1, 2, ... (20 values)] m"
    assert engineering(True, None) == "true" and engineering(None, "m") == "-"
    assert engineering(float("nan"), "N") == "-" and engineering("chs", None) == "chs"


def test_report_text_is_escaped():
    rep = Report("verify", "a|b <x>", "ok", inputs=[("name", "1 | 2", None)], results=[("<script>", 1.0, "-")],
                 figures=["f.png"])
    md = report_markdown(rep)
    assert "| name | 1 \\| 2 |" in md
    page = report_html(rep, {"f.png": PNG_MAGIC})
    assert "<script>" not in page and "&lt;script&gt;" in page
    assert "data:image/png;base64," + base64.b64encode(PNG_MAGIC).decode() in page


def test_report_is_committed_with_the_run(tmp_path, monkeypatch):
    """A commit interrupted while writing the report leaves the previous run whole (report included):
    the report is staged and committed with the other outputs, not written beside them."""
    from typer.testing import CliRunner

    from bendact_cli.cli.app import app
    from bendact_cli.io import writers
    from tests.conftest import CONFIGS

    runner = CliRunner()
    out = tmp_path / "out"
    spec = CONFIGS / "archgen_table12.yaml"
    assert runner.invoke(app, ["archgen", str(spec), "-o", str(out), "-q", "--no-figures"]).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert "report.md" in before and "report.html" in before

    def hook(step):
        if step == "write:report.html":
            raise KeyboardInterrupt

    monkeypatch.setattr(writers, "_COMMIT_HOOK", hook)
    result = runner.invoke(app, ["archgen", str(spec), "-o", str(out), "-q"])
    assert result.exit_code == 130
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
