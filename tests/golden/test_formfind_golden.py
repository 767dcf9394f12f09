"""Golden values of the formfind thesis configs (section 3.6).

``formfind_golden.json`` keeps, per config, summary values of ``result.json`` with their absolute
tolerance.  A refactor that moves one of these numbers by more than its tolerance fails here.
The values are outputs of this code, not thesis numbers (those are checked in
tests/verification/); tolerances are a few orders above the solver tolerances so that a
change of solver path (step count, damping) does not trip them, but a change of the discrete
equilibrium does.

Regenerate after an intended change (and say why in the commit):
``.venv/bin/python tests/golden/test_formfind_golden.py --update``
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).with_name("formfind_golden.json")

#: which summary values are kept, with the absolute tolerance of each (SI units)
KEPT = {
    "formfind_bathe_bolourchi": {"end_node_position": 1e-6, "mid_node_position": 1e-6, "strain_energy": 1e-4},
    "formfind_elastica_newton": {"midspan_height": 1e-7, "curvature_max_abs_error": 1e-7,
                                 "mid_node_position": 1e-7},
    "formfind_bending_torsion_newton": {"mid_offset_over_length": 1e-6, "strain_energy": 1e-3},
    "formfind_elastica": {"midspan_height": 2e-5, "mid_node_position": 2e-5, "end_angle_to_chord": 1e-3},
    "formfind_circle": {"midspan_height": 2e-5, "mid_node_position": 2e-5},
    "formfind_elastica_free_rotation": {"midspan_height": 2e-4, "end_angle_to_chord": 1e-2},
    "formfind_shear": {"midspan_height": 2e-5, "max_abs_shear_strain": 1e-7},
    "formfind_bathe_bolourchi_ff": {"mid_node_position": 1e-5, "end_node_position": 1e-9},
    "formfind_bending_torsion": {"mid_offset_over_length": 2e-5},
}
#: DR configs that take more than a few seconds: run only with -m slow
SLOW = {"formfind_elastica"}   # the thesis's lumped masses (Figs 17-19); the others use the coupled mass


def run_config(stem: str) -> dict:
    from bendact_cli.cli.formfind import problem_from_spec
    from bendact_cli.design.formfind import run_formfind
    from bendact_cli.spec.formfind import FormfindSpec
    from bendact_cli.spec.loading import load_spec

    spec = load_spec(ROOT / "configs" / f"{stem}.yaml", FormfindSpec)
    return run_formfind(problem_from_spec(spec)).summary


def _golden() -> dict:
    return json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}


def _cases():
    golden = _golden()
    for stem in KEPT:
        marks = [pytest.mark.slow] if stem in SLOW else []
        if stem not in golden:
            marks.append(pytest.mark.skip(reason=f"no golden values stored for {stem}"))
        yield pytest.param(stem, marks=marks, id=stem)


@pytest.mark.parametrize("stem", list(_cases()))
def test_formfind_golden(stem):
    stored = _golden()[stem]
    summary = run_config(stem)
    assert summary["converged"][0] is True
    for key, entry in stored.items():
        got = np.asarray(summary[key][0], float)
        assert got == pytest.approx(np.asarray(entry["value"], float), abs=entry["atol"]), key


def update(stems=None) -> None:
    golden = _golden()
    for stem, keys in KEPT.items():
        if stems and stem not in stems:
            continue
        summary = run_config(stem)
        golden[stem] = {k: {"value": np.asarray(summary[k][0], float).tolist(), "unit": summary[k][1],
                            "atol": tol} for k, tol in keys.items()}
        values = ", ".join(f"{k}={golden[stem][k]['value']}" for k in keys)
        print(f"{stem}: {values}")
    GOLDEN.write_text(json.dumps(golden, indent=2) + "\n")


if __name__ == "__main__":
    if "--update" in sys.argv:
        update([a for a in sys.argv[1:] if not a.startswith("--")])
