"""Every key of every command's result.json is documented in the README (issue #11: undocumented echo
keys such as ``cables.type``, ``loads.self_weight_factor_sls``); the documented table cannot drift."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tests.cli.conftest import RUNS

README = Path(__file__).resolve().parents[2] / "README.md"
#: keys every command writes (the paragraph before the table)
COMMON = ("command", "bendact_version", "created", "python", "status", "message", "spec_path", "spec", "summary",
          "timings_s", "warnings")


def _readme_table() -> dict[str, tuple[list[str], list[str]]]:
    """command -> (documented extra top-level keys, documented summary keys) from the README table."""
    text = README.read_text(encoding="utf-8")
    start = text.index("**result.json keys.**")
    table = {}
    for line in text[start:].splitlines():
        m = re.match(r"^\| `(\w+)` \|(.*)\|(.*)\|\s*$", line)
        if m:
            table[m.group(1)] = (re.findall(r"`([^`]+)`", m.group(2)), re.findall(r"`([^`]+)`", m.group(3)))
        elif table and not line.startswith("|"):
            break
    return table


def _pattern(names: list[str]) -> re.Pattern:
    """A regex matching any documented name; ``<x>`` stands for a name of the run."""
    parts = [re.escape(n).replace(r"\<", "<").replace(r"\>", ">") for n in names]
    parts = [re.sub(r"<[^>]+>", r"[\\w.]+", p) for p in parts]
    return re.compile("^(?:" + "|".join(parts) + ")$")


def _section(command: str) -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index(f"\n## bendact {command}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else None]


def _echo_keys(value, found=None) -> set[str]:
    found = set() if found is None else found
    if isinstance(value, dict):
        for k, v in value.items():
            found.add(str(k))
            _echo_keys(v, found)
    elif isinstance(value, list):
        for v in value:
            _echo_keys(v, found)
    return found


def test_the_readme_documents_every_command():
    assert set(_readme_table()) == set(RUNS)


@pytest.mark.parametrize("command", list(RUNS))
def test_every_result_json_key_is_documented(command, command_runs):
    doc = json.loads((command_runs[command] / "result.json").read_text())
    top, summary = _readme_table()[command]
    undocumented_top = sorted(k for k in doc if k not in COMMON and k not in top)
    assert not undocumented_top, f"{command}: result.json keys missing from the README table: {undocumented_top}"
    pattern = _pattern(summary)
    undocumented = sorted(k for k in doc["summary"] if not pattern.match(k))
    assert not undocumented, f"{command}: summary keys missing from the README table: {undocumented}"


@pytest.mark.parametrize("command", list(RUNS))
def test_every_spec_echo_key_is_named_in_the_command_section(command, command_runs):
    """The spec echo holds the spec's keys with their defaults: each must be a key the command's README
    section names (a default nobody can find, or a key nothing reads, is what this catches)."""
    doc = json.loads((command_runs[command] / "result.json").read_text())
    section = _section(command)
    if command in ("sweep", "optimize"):  # their base case may be a verify / archgen spec, inline
        section += _section("verify") + _section("archgen")
    missing = sorted(k for k in _echo_keys(doc["spec"]) if not re.search(rf"\b{re.escape(k)}\b", section))
    assert not missing, f"{command}: spec keys echoed in result.json but not in the README section: {missing}"


def test_the_pattern_is_strict():
    """The check can fail: an unlisted name, or a placeholder standing in for a fixed part, does not match."""
    p = _pattern(["deflection_<case>_<point>", "T0"])
    assert p.match("deflection_sls_symmetric_midspan") and p.match("T0")
    assert not p.match("T0_extra") and not p.match("deflection") and not p.match("checks_total")


def test_checks_passed_is_the_all_pass_flag_and_the_counts_have_their_own_names(command_runs):
    """One meaning per name (issue #11): ``checks_passed`` was a count in verify and a 0/1 flag in sweeps."""
    out = command_runs["verify"]
    summary = json.loads((out / "result.json").read_text())["summary"]
    checks = json.loads((out / "checks.json").read_text())["checks"]
    assert summary["checks_passed"] is False                    # 5 of the 16 Table 24 checks fail
    assert summary["n_checks"] == len(checks) == 16
    assert summary["n_checks_failed"] == sum(not c["passed"] for c in checks) == 5
    assert "checks_total" not in summary
