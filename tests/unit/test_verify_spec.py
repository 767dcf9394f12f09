"""Unit tests of the verify spec and its conversion into the engine problem (spec/verify.py, cli/verify.py)."""

import numpy as np
import pytest

from bendact_cli.cli.verify import problem_from_spec
from bendact_cli.errors import SpecError
from bendact_cli.spec.loading import validate_data
from bendact_cli.spec.verify import VerifySpec


def spec(**over):
    d = {"rod": {"length": "4 m", "section": {"shape": "chs", "EI": "23.72 kN m^2", "t_over_R": 0.1},
                 "material": {"E": "30 GPa", "fu": "500 MPa"}},
         "deviators": {"positions": ["1 m", "2 m", "3 m"], "lengths": ["0.3 m", "0.4 m", "0.3 m"]},
         "cables": {"diameter": "10 mm"}, "activation": {"T0": "11.678 kN"}}
    for k, v in over.items():
        node = d
        keys = k.split(".")
        for kk in keys[:-1]:
            node = node.setdefault(kk, {})
        node[keys[-1]] = v
    return validate_data(d, VerifySpec)


def test_chs_from_EI_and_wall_ratio():
    p = problem_from_spec(spec())
    assert p.params.EI == pytest.approx(23.72e3, rel=1e-12)
    De, Di = p.rod_section.dims["De"], p.rod_section.dims["Di"]
    assert (De - Di) / 2 == pytest.approx(0.1 * De / 2, rel=1e-12)
    assert p.params.cable_forces == (11678.0, 11678.0)  # T1 guess = T0 (perpendicular)
    assert [c.name for c in p.load_cases] == ["sls_symmetric", "sls_half_span", "uls_symmetric"]
    q = p.load_cases[0].line_loads[0].intensity
    assert q == pytest.approx(0.4 * 5e3 * 0.4, rel=1e-12)  # 0.4 q_k on 10 % of 4 m
    assert p.load_cases[2].line_loads[0].intensity == pytest.approx(1.35 * 5e3 * 0.4, rel=1e-12)


def test_slenderness_defined_members_table28d():
    s = spec(**{"rod.section": {"shape": "chs_slenderness", "rod_slenderness": 1.891, "Di_over_De": 0.695},
                "rod.material": {"E": "30 GPa", "fu": "400 MPa"}, "cables": {"slenderness_ratio": 7.26}})
    p = problem_from_spec(s)
    assert p.info["rod_slenderness"][0] == pytest.approx(1.891, rel=1e-12)
    assert p.info["cable_slenderness"][0] == pytest.approx(1.891 * 7.26, rel=1e-12)
    assert p.cable.d == pytest.approx(0.0087, abs=1e-4)


@pytest.mark.parametrize("over, key", [
    ({"rod.section": {"shape": "chs", "De": "80 mm"}}, "rod.section"),
    ({"cables": {"diameter": "10 mm", "slenderness_ratio": 5}}, "cables"),
    ({"activation": {"perpendicular": True}}, "activation"),
    ({"deviators.lengths": ["0.3 m"]}, "deviators"),
    ({"loads.q_k": "5 m"}, "loads.q_k"),
    ({"checks.utilisation_at": "ends"}, "checks.utilisation_at"),
])
def test_bad_specs_name_the_key(over, key):
    with pytest.raises(SpecError) as e:
        spec(**over)
    assert (e.value.key or "").startswith(key)


def test_inner_forces_needed_without_targets():
    with pytest.raises(SpecError, match="inner_forces"):
        problem_from_spec(spec(**{"activation": {"T0": "5 kN", "perpendicular": False}}))
    p = problem_from_spec(spec(**{"activation": {"T0": "5 kN", "perpendicular": False, "inner_forces": ["4 kN"]}}))
    assert p.params.cable_forces == (5000.0, 4000.0) and not p.params.perpendicular
    assert np.isfinite(p.params.cable_breaking_force)


def test_supports_in_spec():
    p = problem_from_spec(spec(supports=[{"kind": "pin", "at": "1 m"}, {"kind": "roller", "tip": 2}]))
    assert p.params.supports == (("pin", 1.0), ("roller", "tip:2"))
    assert problem_from_spec(spec()).params.supports == (("pin", 0.0), ("roller", 4.0))
    with pytest.raises(SpecError):
        spec(supports=[{"kind": "pin"}])


def test_asymmetric_layout_uses_per_cable_guesses():
    s = spec(**{"deviators": {"positions": ["0.9 m", "2 m", "3.2 m"], "lengths": ["0.3 m", "0.4 m", "0.25 m"]}})
    p = problem_from_spec(s)
    assert p.params.per_cable and len(p.params.cable_forces) == 4
    with pytest.raises(SpecError, match="inner_forces"):
        problem_from_spec(spec(**{"deviators": {"positions": ["0.9 m", "2 m", "3.2 m"],
                                                "lengths": ["0.3 m", "0.4 m", "0.25 m"]},
                                  "activation": {"T0": "5 kN", "inner_forces": ["5 kN"]}}))


def test_added_members_spec_to_engine():
    """added_members: ends by arc length / tip / support become the engine references; a cable takes the rope EA."""
    p = problem_from_spec(spec(added_members=[
        {"name": "tie", "start": {"tip": 0}, "end": {"tip": 2}, "EA": "100 MN"},
        {"kind": "cable", "start": {"support": 1}, "end": {"at": "2 m"}}]))
    tie, brace = p.params.added_members
    assert (tie.start, tie.end, tie.EA, tie.kind) == ("tip:0", "tip:2", 1e8, "strut")
    assert (brace.start, brace.end, brace.name) == ("support:1", 2.0, "cable_1")
    assert brace.EA == pytest.approx(p.cable.EA, rel=1e-12)


def test_added_member_resistances_to_engine():
    """Cables take the rope breaking force unless given; struts take the resistances given (NaN: unchecked)."""
    p = problem_from_spec(spec(added_members=[
        {"name": "tie", "start": {"tip": 0}, "end": {"tip": 2}, "EA": "100 MN", "compression_resistance": "50 kN"},
        {"kind": "cable", "start": {"support": 1}, "end": {"at": "2 m"}},
        {"kind": "cable", "start": {"support": 0}, "end": {"at": "2 m"}, "breaking_force": "20 kN"}]))
    tie, brace, brace2 = p.params.added_members
    assert tie.compression_resistance == 5e4 and np.isnan(tie.tension_resistance) and np.isnan(tie.breaking_force)
    assert brace.breaking_force == pytest.approx(p.params.cable_breaking_force, rel=1e-12)
    assert brace2.breaking_force == 2e4


@pytest.mark.parametrize("member, fragment", [
    ({"start": {"tip": 0}, "end": {"tip": 1}, "EA": 1e7, "breaking_force": "10 kN"}, "breaking_force is for cables"),
    ({"kind": "cable", "start": {"tip": 0}, "end": {"tip": 1}, "tension_resistance": "10 kN"}, "are for struts"),
    ({"start": {"tip": 0}, "end": {"tip": 1}, "EA": 1e7, "compression_resistance": "-1 kN"}, "compression_resistance"),
])
def test_added_member_resistance_of_the_wrong_kind_is_rejected(member, fragment):
    with pytest.raises(SpecError) as e:
        problem_from_spec(spec(added_members=[member]))
    assert "added_members[0]" in e.value.one_line() and fragment in e.value.one_line()


@pytest.mark.parametrize("member, key", [
    ({"start": {"tip": 0}, "end": {"tip": 3}, "EA": 1e7}, "added_members[0].end.tip"),        # 3 deviators
    ({"start": {"support": 2}, "end": {"tip": 0}, "EA": 1e7}, "added_members[0].start.support"),
    ({"start": {"at": "5 m"}, "end": {"tip": 0}, "EA": 1e7}, "added_members[0].start.at"),     # off the 4 m rod
    ({"start": {"tip": 0}, "end": {"tip": 1}}, "added_members[0].EA"),                          # strut without EA
])
def test_added_member_bad_reference_names_the_key(member, key):
    with pytest.raises(SpecError) as e:
        problem_from_spec(spec(added_members=[member]))
    assert e.value.key == key


def test_added_member_end_needs_exactly_one_place():
    with pytest.raises(SpecError) as e:
        spec(added_members=[{"start": {"tip": 0, "at": "1 m"}, "end": {"tip": 1}, "EA": 1e7}])
    assert "added_members" in e.value.one_line()


def test_EI_and_length_may_be_left_to_a_design_json(tmp_path):
    """Issue #9 / #11: a CHS by t_over_R alone (or stiffnesses without EI) and no rod.length are allowed with a
    design_json only; the plain design document gives rod_length, EI and the geometry; a design whose
    sections disagree on EI is refused (the verify rod has one section)."""
    import json

    from bendact_cli.spec.verify import RodSection

    assert RodSection(shape="chs", t_over_R=0.1).EI_from_design
    assert RodSection(shape="stiffness", EA=1e7).EI_from_design
    assert not RodSection(shape="chs", De=0.2, t=0.01).EI_from_design
    assert not RodSection(shape="chs", EI=1e4, t_over_R=0.1).EI_from_design
    for over in ({"rod.length": None}, {"rod.section": {"shape": "chs", "t_over_R": 0.1}}):
        with pytest.raises(SpecError):
            spec(**over)
    doc = {"rod_length": 4.0, "EI": 23.72e3, "deviator_positions": [1.0, 2.0, 3.0],
           "deviator_lengths": [0.3, 0.4, 0.3], "cable_forces": [11678.0, 11540.0]}
    (tmp_path / "d.json").write_text(json.dumps(doc))
    s = spec(**{"design_json": "d.json", "rod.length": None, "rod.section": {"shape": "chs", "t_over_R": 0.1}})
    p = problem_from_spec(s, tmp_path / "spec.yaml")
    assert p.params.rod_length == 4.0 and p.params.EI == pytest.approx(23.72e3, rel=1e-12)
    assert p.design_shape is None  # the spec sets deviators and activation: no shape to compare with
    doc["EI"] = [23.72e3, 30e3]
    (tmp_path / "d.json").write_text(json.dumps(doc))
    with pytest.raises(SpecError) as e:
        problem_from_spec(s, tmp_path / "spec.yaml")
    assert e.value.key == "design_json" and "different EI" in e.value.message
