"""archgen spec (spec/archgen.py): parsing, unknown entries, guesses/brackets, validation messages."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bendact_cli.errors import SpecError
from bendact_cli.spec.archgen import ArchgenSpec, problem_from_spec
from bendact_cli.spec.loading import validate_data

BASE = dict(kind="archgen", n_sections=4, method="symmetric", theta_inflexion0="40 deg",
            phi=["-15 deg", "-7.5 deg"], alpha=["105 deg"], theta_prev=["30 deg"])


def spec(**kw):
    return validate_data({**BASE, **kw}, ArchgenSpec)


def test_units_and_defaults():
    s = spec()
    prob, scale, pps = problem_from_spec(s)
    assert prob.symmetry == "even" and scale is None and pps == 101
    assert prob.values["k0"] == pytest.approx(math.sin(math.radians(20)))
    assert prob.values["phi"] == pytest.approx(np.radians([-15, -7.5]))
    assert prob.values["EI"] == pytest.approx([1 / math.pi**2])
    assert prob.values["T0"] == 1.0


def test_unknown_entries_guesses_and_brackets():
    s = spec(method="constrained", symmetric=True, theta_prev=[{"guess": "30 deg", "bracket": ["20 deg", "39 deg"]}],
             EI=["23.72 kN m^2"], constraints=["equal_stiffness", "equal_section_lengths"],
             scale={"critical_length": "4 m", "EI": "23.72 kN m^2"})
    prob, scale, _ = problem_from_spec(s)
    assert np.isnan(prob.values["theta_prev"][0])
    assert prob.guesses["theta_prev[0]"] == pytest.approx(math.radians(30))
    assert prob.brackets["theta_prev[0]"] == pytest.approx((math.radians(20), math.radians(39)))
    assert prob.values["EI"][0] == pytest.approx(23720.0)
    assert scale.length_by == "critical_length" and scale.force_by == "EI"
    assert prob.scale_critical_length == pytest.approx(4.0)
    assert ("equal_section_lengths", None) in prob.constraints


def test_theta_inflexion0_unknown_guess_is_converted_to_k0():
    s = spec(method="constrained", symmetric=True, theta_inflexion0={"guess": "40 deg"},
             constraints=[{"rise_to_span": 0.1}])
    prob, _, _ = problem_from_spec(s)
    assert np.isnan(prob.values["k0"])
    assert prob.guesses["k0"] == pytest.approx(math.sin(math.radians(20)))
    assert prob.constraints == (("rise_to_span", 0.1),)


@pytest.mark.parametrize("kw,key,text", [
    (dict(theta_prev=["30 m"]), "theta_prev[0]", "expected an angle"),
    (dict(k0=0.3), None, "exactly one of k0 and theta_inflexion0"),
    (dict(method="direct", constraints=["equal_stiffness"]), None, "constraints are not used"),
    (dict(method="constrained"), None, "at least one constraint"),
    (dict(constraints=["equal_section_lengths"]), None, "only the constraint perpendicular_deviators"),
    (dict(constraints=["bogus"]), "constraints[0]", None),
    (dict(scale={"critical_length": "4 m", "span": "10 m"}), "scale", "either critical_length or span"),
    (dict(scale={"EI": "-3 kN m^2"}), "scale.EI", None),
    (dict(theta_prev=[{"guess": "30 deg", "bracket": ["39 deg", "20 deg"]}]), "theta_prev[0]", "lo < hi"),
    (dict(output={"elevation_figure": "../x.png"}), "output", "plain file names"),
    (dict(n_sections=1), "n_sections", None),
])
def test_invalid_specs_name_the_key(kw, key, text):
    with pytest.raises(SpecError) as exc:
        spec(**kw)
    if key is not None:
        assert exc.value.key is not None and exc.value.key.startswith(key)
    if text is not None:
        assert text in exc.value.message
