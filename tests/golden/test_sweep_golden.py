"""Golden values of the sweep configs (thesis Figs. 38-41, eq. 95, 47, 48, 51-54, 77-80).

``sweep_golden.json`` keeps, per config, the recorded quantities at a few grid points (the config's
base case and fixed values, the grid replaced by the points listed in CASES).  They are outputs of
this code (the thesis statements are checked in tests/verification/test_ch5_sweep_diagrams.py and
test_ch7_parametric.py).  Closed forms are held to 1e-12, tied-arch results (Newton tolerance 1e-8 on
the residual, continuation paths) to 1e-5 relative: a change of solver path passes, a change of
the discrete equilibrium does not.

Regenerate after an intended change (and say why in the commit):
``.venv/bin/python tests/golden/test_sweep_golden.py --update``
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).with_name("sweep_golden.json")
RTOL_CLOSED_FORM = 1e-12
RTOL_TIED_ARCH = 1e-5

# config stem -> grid points to keep (axis -> values; other axes of the config are dropped only if
# they are listed here)
CASES = {
    "sweep_fig38": {"inflexion_angle": [0.01, 0.1, 0.3], "rod_slenderness": [0.5, 2.0]},
    "sweep_fig40": {"inflexion_angle": [0.01, 1.0], "rod_slenderness": [1.0]},
    "sweep_eq95_min_slenderness": {"inflexion_angle": [0.05, 0.5], "shape_factor": [0.25, 0.5]},
    "sweep_fig47": {"rise_to_span": [0.02, 0.1, 0.18]},
    "sweep_fig48": {"rod_slenderness": [0.5, 2.0], "rise_to_span": [0.03, 0.15]},
    "sweep_fig51_53": {"cable_to_rod_slenderness": [5, 15], "rod_slenderness": [1.2], "rise_to_span": [0.08]},
    "sweep_fig77_78": {"rod_slenderness": [1.5], "hq_over_hm": [0.6, 0.75]},
    "sweep_fig80": {"rod_slenderness": [3.0], "rise_to_span": [0.06]},
}


def run_case(stem: str) -> dict:
    from bendact_cli.design import sweep as sw
    from bendact_cli.spec.sweep import load_sweep_spec, resolve_sweep

    path = ROOT / "configs" / f"{stem}.yaml"
    spec, lines, _ = load_sweep_spec(path)
    pb = resolve_sweep(spec, lines, path)
    axes = tuple(sw.GridAxis(a.name, np.asarray(CASES[stem][a.name], float), a.unit) for a in pb.axes)
    pb = sw.SweepProblem(pb.evaluator, axes, pb.fixed, pb.record, pb.limits, pb.chunk_size)
    res = sw.run_sweep(pb)
    return {"kind": pb.evaluator.kind, "status": res.status.tolist(),
            "values": {q: [None if not np.isfinite(v) else float(v) for v in res.values[q]] for q in pb.record}}


@pytest.fixture(scope="module")
def golden() -> dict:
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("stem", list(CASES))
def test_sweep_golden(stem, golden):
    got = run_case(stem)
    ref = golden[stem]
    assert got["status"] == ref["status"]
    rtol = RTOL_CLOSED_FORM if ref["kind"] == "analytical" else RTOL_TIED_ARCH
    for q, values in ref["values"].items():
        a = np.array([np.nan if v is None else v for v in got["values"][q]], float)
        b = np.array([np.nan if v is None else v for v in values], float)
        np.testing.assert_allclose(a, b, rtol=rtol, atol=1e-12 * np.nanmax(np.abs(b)) if np.any(np.isfinite(b)) else 0,
                                   equal_nan=True, err_msg=f"{stem}: {q}")


if __name__ == "__main__":
    if "--update" in sys.argv:
        GOLDEN.write_text(json.dumps({stem: run_case(stem) for stem in CASES}, indent=1) + "\n")
        print(f"wrote {GOLDEN}")
