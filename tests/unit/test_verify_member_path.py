"""build_verify_problem's member path (cli/sweep.py): a verify spec equal to one validated before but for
the members (rod.section, deviators.lengths, cables.diameter / slenderness_ratio) and the activation
block is converted from that
template. It must give exactly the problem of the full validation + conversion (compared as pickled
bytes: every float bit, every field, the dict orders), fall back to the full path for anything else,
and report a bad member with the same key and message as the full path."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

from bendact_cli.cli import sweep as sw
from bendact_cli.cli import verify as cv
from bendact_cli.errors import BendactError
from bendact_cli.spec.loading import validate_data
from bendact_cli.spec.verify import VerifySpec

CH6 = {
    "name": "ch6_base",
    "rod": {"length": "4 m", "section": {"shape": "chs", "De": 0.08, "Di": 0.05},
            "material": {"E": "30 GPa", "fu": "400 MPa", "G": "3 GPa", "density": "1900 kg/m^3"}},
    "deviators": {"positions": ["1 m", "2 m", "3 m"], "lengths": [0.3, 0.45, 0.3]},
    "cables": {"E": "110 GPa", "fu": "1570 MPa", "diameter": 0.006},
    "activation": {"rise_to_span": 0.06, "perpendicular": True},
    "loads": {"sls_patterns": ["symmetric", "half_span"], "uls_patterns": ["symmetric"]},
    "checks": {"deflection_ratio": 1200, "utilisation_at": "midspan"},
}


def _variant(**changes):
    data = copy.deepcopy(CH6)
    for path, value in changes.items():
        *head, last = path.split("__")
        d = data
        for k in head:
            d = d.setdefault(k, {})
        if value is _DROP:
            d.pop(last, None)
        else:
            d[last] = value
    return data


_DROP = object()

# bases of other kinds: self weight, dynamics / cable loss / stability (they read the section and rope),
# rigid deviators, five deviators (asymmetric lengths change the inner force count), cable slenderness
# instead of a diameter, other loads, criteria and solver settings
BASES = {
    "ch6": CH6,
    "self_weight_dynamics": _variant(rod__self_weight=True, dynamics={"modes": 3}, buckling=True,
                                     cable_loss={"case": "uls_symmetric", "cables": [0]},
                                     stability={"imperfection": {"amplitude": "L/300"}}),
    "rigid_deviators": _variant(deviators__joint="rigid", deviators__EI="2 kN m^2", mesh={"elements_per_segment": 4}),
    "five_deviators": _variant(rod__length="6 m", deviators__positions=[1.0, 2.0, 3.0, 4.0, 5.0],
                               deviators__lengths=[0.2, 0.3, 0.4, 0.3, 0.2], activation={"rise_to_span": 0.05}),
    "asymmetric_positions": _variant(deviators__positions=[0.9, 2.0, 3.0]),
    "cable_slenderness": _variant(cables__diameter=_DROP, cables__slenderness_ratio=7.26,
                                  cables__fill_factor=0.6),
    "given_forces": _variant(activation={"T0": "2 kN", "inner_forces": ["1.5 kN"], "perpendicular": False},
                             loads={"q_k": "4 kPa", "extra_cases": [{"name": "point", "kind": "sls",
                                                                     "point_loads": [{"force": "1 kN", "at": "2 m"}]}]},
                             checks={"deflection_reference": "span", "material_factor": 1.5},
                             solver={"tol": 1e-9}),
}


def _members(rng, n):
    """Random member blocks: CHS by De and Di (or t), deviator lengths (symmetric or not), cable diameter."""
    De = float(rng.uniform(0.03, 0.12))
    section = {"shape": "chs", "De": De}
    if rng.random() < 0.8:
        section["Di"] = float(De * rng.uniform(0.0, 0.85))
    else:
        section["t"] = float(De * rng.uniform(0.05, 0.45))
    h = rng.uniform(0.1, 0.8, n)
    if rng.random() < 0.7:
        h = 0.5 * (h + h[::-1])
    return section, [float(v) for v in h], float(rng.uniform(0.003, 0.015))


def _with_members(base, section, lengths, d, rng=None):
    data = copy.deepcopy(base)
    data["rod"]["section"] = section
    data["deviators"]["lengths"] = lengths
    if "diameter" in data["cables"]:
        data["cables"]["diameter"] = d
    if rng is not None:   # another activation target / force (the critical-length trials of the optimiser)
        act = data["activation"]
        if "T0" in act:
            act["T0"] = float(rng.uniform(500.0, 5e3))
        if "rise_to_span" in act:
            act["rise_to_span"] = float(rng.uniform(0.03, 0.09))
    return data


_PROBLEM_FROM_SPEC = cv.problem_from_spec   # (the full_builds fixture counts the builder's calls only)


def _full(data):
    return _PROBLEM_FROM_SPEC(validate_data(data, VerifySpec, source="base verify spec"), None)


def _outcome(build, data):
    """("ok", pickled problem) or ("error", type, key, one-line message) of a builder."""
    try:
        return ("ok", pickle.dumps(build(data)))
    except BendactError as exc:
        return ("error", type(exc).__name__, exc.key, exc.one_line())


@pytest.fixture(autouse=True)
def _no_templates():
    sw._TEMPLATES.clear()
    yield
    sw._TEMPLATES.clear()


@pytest.fixture
def full_builds(monkeypatch):
    """Count of the full conversions (problem_from_spec calls) of build_verify_problem."""
    calls = []
    real = cv.problem_from_spec

    def counting(spec, spec_path=None):
        calls.append(spec)
        return real(spec, spec_path)

    monkeypatch.setattr(cv, "problem_from_spec", counting)
    return calls


@pytest.mark.parametrize("name", sorted(BASES))
def test_member_path_is_the_full_conversion(name, full_builds):
    base = BASES[name]
    rng = np.random.default_rng(len(name))
    n = len(base["deviators"]["lengths"])
    sw.build_verify_problem(base)   # the template
    outcomes = []
    for _ in range(40):
        data = _with_members(base, *_members(rng, n), rng=rng if rng.random() < 0.5 else None)
        got = _outcome(sw.build_verify_problem, data)
        assert got == _outcome(_full, data)
        outcomes.append(got[0])
    # (given_forces: one inner force, refused for an asymmetric layout, by the full path: the same error)
    assert outcomes.count("ok") >= 20
    # the template's full conversion, then the member path for every good spec (a refused one: full path)
    assert len(full_builds) == 1 + outcomes.count("error")


def test_the_member_path_is_taken_and_the_template_is_not_changed(full_builds):
    rng = np.random.default_rng(1)
    first = _with_members(CH6, *_members(rng, 3))
    p1 = sw.build_verify_problem(first)
    for _ in range(10):
        sw.build_verify_problem(_with_members(CH6, *_members(rng, 3)))
    assert len(full_builds) == 1
    assert pickle.dumps(sw.build_verify_problem(first)) == pickle.dumps(p1)   # the same problem again
    assert len(full_builds) == 1


@pytest.mark.parametrize("path, value", [
    ("loads__q_k", "6 kPa"), ("checks__deflection_ratio", 500), ("rod__material__E", "31 GPa"),
    ("rod__length", "4.1 m"), ("deviators__positions", ["1.1 m", "2 m", "2.9 m"]), ("buckling", False),
    ("mesh", {"elements_per_segment": 6}), ("solver", {"tol": 1e-7}), ("cables__E", "105 GPa"), ("name", "other"),
    ("rod__self_weight", True), ("deviators__joint", "rigid"), ("checks__deflection_ratio", 1200.0),
])
def test_any_other_key_takes_the_full_path(path, value, full_builds):
    """The template is keyed by everything but the members: a change anywhere else (even 1200 -> 1200.0,
    equal but of another type) is a full validation and conversion, with its own result."""
    rng = np.random.default_rng(2)
    members = _members(rng, 3)
    sw.build_verify_problem(_with_members(CH6, *members))
    changed = _with_members(_variant(**{path: value}), *members)
    got = sw.build_verify_problem(changed)
    assert len(full_builds) == 2
    assert pickle.dumps(got) == pickle.dumps(_full(changed))


def test_a_bool_is_not_served_the_template_of_the_equal_int():
    """1 == True in Python, but a quantity refuses a boolean: the key tells them apart."""
    sw.build_verify_problem(_variant(loads__q_k=1))
    with pytest.raises(BendactError) as exc:
        sw.build_verify_problem(_variant(loads__q_k=True))
    assert exc.value.key == "loads.q_k" and "boolean" in exc.value.message


BAD_MEMBERS = [
    ("rod__section", {"shape": "chs", "De": 0.08, "Di": 0.08}),          # Di = De: DesignError of sections.chs
    ("rod__section", {"shape": "chs", "De": 0.08, "Di": 0.09}),
    ("rod__section", {"shape": "chs", "De": -0.08, "Di": 0.01}),         # pydantic: positive length
    ("rod__section", {"shape": "chs", "De": math.nan, "Di": 0.01}),
    ("rod__section", {"shape": "chs", "De": 0.08}),                      # neither Di nor t
    ("rod__section", {"shape": "chs", "De": 0.08, "Di": 0.01, "t": 0.01}),
    ("rod__section", {"shape": "chs", "De": "8 cm", "Di": "no unit"}),
    ("rod__section", {"shape": "chs", "De": 0.08, "Di": 0.01, "colour": "red"}),
    ("rod__section", "chs"),
    ("deviators__lengths", [0.3, -0.45, 0.3]),
    ("deviators__lengths", [0.3, 0.45]),                                # count != positions
    ("deviators__lengths", [0.3, math.inf, 0.3]),
    ("deviators__lengths", []),
    ("cables__diameter", 0.0),
    ("cables__diameter", None),
    ("cables__diameter", True),
    ("cables__slenderness_ratio", 7.0),                                  # with a diameter: one of them
    ("activation", None),
    ("activation", {"perpendicular": True}),                             # neither T0 nor rise_to_span
    ("activation", {"T0": "-1 kN"}),
    ("activation", {"T0": 1e3, "perpendicular": False}),                  # no inner forces, no targets
    ("activation", {"T0": 1e3, "inner_forces": [1e3, 1e3]}),              # 2 forces for 3 deviators
    ("activation", {"rise_to_span": 0.06, "colour": "red"}),
]


@pytest.mark.parametrize("path, value", BAD_MEMBERS)
def test_a_bad_member_is_reported_as_by_the_full_path(path, value):
    sw.build_verify_problem(CH6)   # the template of the good spec
    data = _variant(**{path: value})
    with pytest.raises(BendactError) as full:
        _full(data)
    with pytest.raises(BendactError) as got:
        sw.build_verify_problem(data)
    assert type(got.value) is type(full.value)
    assert (got.value.key, got.value.one_line()) == (full.value.key, full.value.one_line())


def test_other_sections_and_added_members_take_the_full_path(full_builds):
    """A section other than a CHS by De (here by slenderness) is converted by the full path; a base with
    added members (their EA / breaking force default to the rope's) is never a template."""
    slender = _variant(rod__section={"shape": "chs_slenderness", "rod_slenderness": 1.9, "Di_over_De": 0.7})
    sw.build_verify_problem(CH6)
    assert pickle.dumps(sw.build_verify_problem(slender)) == pickle.dumps(_full(slender))
    braced = _variant(added_members=[{"kind": "cable", "start": {"tip": 0}, "end": {"tip": 2}}])
    sw.build_verify_problem(braced)
    again = _variant(added_members=[{"kind": "cable", "start": {"tip": 0}, "end": {"tip": 2}}],
                     cables__diameter=0.008)
    assert pickle.dumps(sw.build_verify_problem(again)) == pickle.dumps(_full(again))
    assert len(full_builds) == 4


def test_the_spec_path_is_part_of_the_key_and_the_templates_are_bounded(full_builds):
    """Another spec file (relative paths in it mean other files) is another template; at most
    _MAX_TEMPLATES are kept (the oldest goes), each still serving only its own specs."""
    rng = np.random.default_rng(4)
    sw.build_verify_problem(CH6, spec_path="a/spec.yaml")
    sw.build_verify_problem(CH6, spec_path="b/spec.yaml")
    assert len(full_builds) == 2
    for k in range(sw._MAX_TEMPLATES + 3):
        sw.build_verify_problem(_variant(loads__q_k=1000.0 + k))
    assert len(sw._TEMPLATES) == sw._MAX_TEMPLATES
    data = _with_members(_variant(loads__q_k=1000.0 + sw._MAX_TEMPLATES + 2), *_members(rng, 3))
    n = len(full_builds)
    assert pickle.dumps(sw.build_verify_problem(data)) == pickle.dumps(_full(data))
    assert len(full_builds) == n   # the newest template served it
    data = _with_members(CH6, *_members(rng, 3))
    sw.build_verify_problem(data, spec_path="a/spec.yaml")   # evicted: the full path again
    assert len(full_builds) == n + 1
