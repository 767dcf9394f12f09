"""Issue #15 bad input for the dynamics / cable-loss / stability options of `verify` and `prototype`: one
line naming the YAML key, exit 2, nothing written. "No mass" means a deck that carries none (the rod's density
and `dynamics.deck_mass` both 0): its modal analysis has no deck modes, so a comfort check would pass without
checking anything, and a cable-loss response would have no inertia on the rod."""

import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from tests.conftest import config_with_changes

runner = CliRunner()

VERIFY = {"mesh.elements_per_segment": 4, "loads.sls_patterns": ["symmetric"], "loads.uls_patterns": ["symmetric"]}
NO_DENSITY = {"rod.material.density": "0 kg/m^3"}


def _run(tmp_path, command, config, changes):
    spec = config_with_changes(tmp_path, config, **changes)
    out = tmp_path / "out"
    r = runner.invoke(app, [command, str(spec), "-o", str(out), "--no-figures"])
    return r, out


def _refused(r, out, key, *words):
    assert r.exit_code == 2, r.output
    assert key in r.output and "Traceback" not in r.output, r.output
    for w in words:
        assert w in r.output, r.output
    assert not out.exists()


@pytest.mark.parametrize("changes, key, words", [
    # no mass: density 0 everywhere and deck_mass 0; or the deck alone massless (the rope still has mass)
    ({**NO_DENSITY, "dynamics": {"deck_mass": "0 kg/m", "cable_mass": "0 kg/m"}}, "dynamics.deck_mass", ("no mass",)),
    ({**NO_DENSITY, "dynamics": {"deck_mass": "0 kg/m"}}, "dynamics.deck_mass", ("no mass",)),
    ({**NO_DENSITY, "cable_loss": {"case": "sls_symmetric", "cables": [0]}}, "rod.material.density", ("no mass",)),
    ({"dynamics": {"damping_ratio": 0.2}}, "dynamics.damping_ratio", ()),
    ({"dynamics": {"damping_ratio": -0.01}}, "dynamics.damping_ratio", ()),
    ({"cable_loss": {"case": "sls_symmetric", "damping_ratio": 0.3}}, "cable_loss.damping_ratio", ()),
    ({"cable_loss": {"case": "sls_symmetric", "cables": [4]}}, "cable_loss.cables", ("does not exist",)),
    ({"cable_loss": {"case": "uls_half_span"}}, "cable_loss.case", ("no load case",)),
    # an imperfection in a buckling mode the case does not have
    ({"stability": {"imperfection": {"mode": 20}}}, "stability.imperfection.mode", ("buckling mode",)),
])
def test_verify_bad_dynamics_input(tmp_path, changes, key, words):
    _refused(*_run(tmp_path, "verify", "verify_table24.yaml", {**VERIFY, **changes}), key, *words)


def test_verify_imperfection_of_a_case_without_buckling(tmp_path):
    """A load case whose load does not soften the arch (here none at all) has no buckling mode to shape an
    imperfection with."""
    changes = {"mesh.elements_per_segment": 4, "loads.sls_patterns": [], "loads.uls_patterns": [],
               "loads.extra_cases": [{"name": "empty", "kind": "uls"}], "stability": {"imperfection": {"mode": 1}}}
    _refused(*_run(tmp_path, "verify", "verify_table24.yaml", changes), "stability.imperfection.mode",
             "no buckling mode", "'empty'")


@pytest.mark.parametrize("changes, key, words", [
    ({**NO_DENSITY, "cables.density": "0 kg/m^3", "struts.density": "0 kg/m^3", "dynamics": {"deck_mass": "0 kg/m"}},
     "dynamics.deck_mass", ("no mass",)),
    ({**NO_DENSITY, "dynamics": {"deck_mass": "0 kg/m"}}, "dynamics.deck_mass", ("no mass",)),
    ({**NO_DENSITY, "cable_loss": {"cables": ["diagonals[2]"]}}, "rod.material.density", ("no mass",)),
    ({"dynamics": {"damping_ratio": 0.25}}, "dynamics.damping_ratio", ()),
    ({"cable_loss": {"damping_ratio": 0.5}}, "cable_loss.damping_ratio", ()),
    ({"cable_loss": {"case": "nope"}}, "cable_loss.case", ("no stage or load case",)),
    ({"cable_loss": {"cables": ["stays[0]"]}}, "cable_loss.cables[0]", ("not a cable",)),
])
def test_prototype_bad_dynamics_input(tmp_path, changes, key, words):
    _refused(*_run(tmp_path, "prototype", "prototype_ch7.yaml", changes), key, *words)
