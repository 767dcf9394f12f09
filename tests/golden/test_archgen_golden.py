"""Golden values of the archgen thesis configs (ch. 4, Tables 12-21).

``archgen_golden.json`` keeps, per config, key outputs of the generated design (span, rise,
rod length, k, T, Q, EI, section lengths, rod and cable node coordinates).  They are outputs of
this code (the thesis numbers are checked in tests/verification/test_ch4_archgen.py).  The
designs are closed form or exact roots, so the tolerance is tight: a refactor that moves any of
them by more than 1e-9 (relative to the value's scale) fails here.

Regenerate after an intended change (and say why in the commit):
``.venv/bin/python tests/golden/test_archgen_golden.py --update``
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).with_name("archgen_golden.json")
STEMS = [f"archgen_table{t}" for t in (12, 13, 16, 19, 20, 21)]
RTOL = 1e-9   # closed-form / root-finding results: only round-off may move them


def run_config(stem: str) -> dict:
    from bendact_cli.design.archgen import generate_arch
    from bendact_cli.spec.archgen import ArchgenSpec, problem_from_spec
    from bendact_cli.spec.loading import load_spec

    spec = load_spec(ROOT / "configs" / f"{stem}.yaml", ArchgenSpec)
    problem, scale, _ = problem_from_spec(spec)
    d = generate_arch(problem, points_per_segment=3, scale=scale)
    return {"span": d.span, "rise": d.rise, "rod_length": d.rod_length, "k": d.k.tolist(), "T": d.T.tolist(),
            "Q": d.Q.tolist(), "EI": d.EI.tolist(), "section_length": d.section_length.tolist(),
            "rod_nodes": d.rod_nodes.tolist(), "cable_nodes": d.cable_nodes.tolist()}


@pytest.mark.parametrize("stem", STEMS)
def test_archgen_golden(stem):
    golden = json.loads(GOLDEN.read_text())
    assert stem in golden, f"no golden values for {stem}: run this file with --update"
    now = run_config(stem)
    for key, ref in golden[stem].items():
        ref = np.asarray(ref, dtype=float)
        scale = max(float(np.max(np.abs(ref))), 1e-300)
        assert np.allclose(np.asarray(now[key], dtype=float), ref, rtol=0, atol=RTOL * scale), key


if __name__ == "__main__" and "--update" in sys.argv:
    sys.path.insert(0, str(ROOT))
    GOLDEN.write_text(json.dumps({stem: run_config(stem) for stem in STEMS}, indent=1) + "\n")
    print(f"wrote {GOLDEN}")
