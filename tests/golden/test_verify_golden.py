"""Golden values of the verify thesis configs (configs/verify_*.yaml).

``verify_golden.json`` keeps, per config, key outputs (activation forces and shape, check values) with
an absolute tolerance. These are outputs of this code, not thesis numbers (those are checked in
tests/verification/test_ch5_tied_arch.py and test_ch6_optimum.py); the tolerances are well above the
Newton tolerance, so a change of the solution path does not trip them, but a change of the discrete
equilibrium, the loads or the checks does.

Regenerate after an intended change (and say why in the commit):
``.venv/bin/python tests/golden/test_verify_golden.py --update``
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).with_name("verify_golden.json")
CONFIGS = ("verify_table24", "verify_section55", "verify_table28d")
#: absolute tolerances (SI) per kind of value
ATOL = {"force": 1e-3, "ratio": 1e-7, "length": 1e-7, "check": 1e-6}


def run_config(stem: str) -> dict:
    from bendact_cli.cli.verify import problem_from_spec
    from bendact_cli.design.verify import run_verify
    from bendact_cli.spec.loading import load_spec
    from bendact_cli.spec.verify import VerifySpec

    path = ROOT / "configs" / f"{stem}.yaml"
    out = run_verify(problem_from_spec(load_spec(path, VerifySpec), path))
    r = out.result
    values = {"T0": (r.cable_force_outer, "force"), "T1_over_T0": (r.cable_force_ratio, "ratio"),
              "span": (r.span, "length"), "rise_to_span": (r.rise_to_span, "ratio"),
              "checks_failed": (float(sum(not c.passed for c in out.checks)), "check")}
    for c in out.checks:
        values[f"check:{c.name}"] = (c.value, "length" if c.unit == "m" else "check")
    return values


def _golden() -> dict:
    return json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}


@pytest.mark.parametrize("stem", CONFIGS)
def test_verify_golden(stem):
    stored = _golden().get(stem)
    if stored is None:
        pytest.skip(f"no golden values stored for {stem}")
    got = run_config(stem)
    assert set(got) == set(stored), "the set of outputs / checks changed"
    for key, entry in stored.items():
        assert got[key][0] == pytest.approx(entry["value"], abs=entry["atol"]), key


def update() -> None:
    golden = {}
    for stem in CONFIGS:
        golden[stem] = {k: {"value": float(v), "atol": ATOL[kind]} for k, (v, kind) in run_config(stem).items()}
    GOLDEN.write_text(json.dumps(golden, indent=1) + "\n")


if __name__ == "__main__":
    if "--update" in sys.argv:
        update()
        print(f"wrote {GOLDEN}")
