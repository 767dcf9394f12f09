"""Limit-state checks of a tied arch (thesis sections 5.2, 5.4.3-5.4.5, 6.2-6.5).

Every check is a :class:`Check` with value, limit, margin and pass/fail:

============================  ======================================================  ==============
name                          value                                                   limit (default)
============================  ======================================================  ==============
``material_suitability``      fu [MPa] / E [GPa] of the rod (Lienhard, eq. 1)         >= 2.5
``deck_gradient``             rise-to-span f/a after activation (the thesis equates   <= 0.06
                              the deck gradient with f/a, sections 6.2, 7.2.1)
``rod_activation``            max N/Nu + M/Mu after activation (eqs. 87, 95)          <= 0.3
``cable_activation_min``      min cable force / breaking force after activation       >= 0.10
``cable_sls_max:<case>``      max cable force / breaking force under an SLS case      <= 0.70
``cable_slack:<case>``        number of slack cables under an SLS case                <= 0
``rod_uls:<case>``            max N/Nu + M/Mu under a ULS case (eq. 98)               <= 1.0
``cable_uls:<case>``          max cable force / breaking force under a ULS case       <  1.0
``deflection:<case>:<pt>``    vertical deflection [m] at midspan / quarters under an  <= L / 1200
                              SLS case, from the activated state
============================  ======================================================  ==============

Rod strength: ``Nu = fd A``, ``Mu = fd W`` with the design strength ``fd = fu / gamma_m``
(``material_factor`` gamma_m = 1 in chapters 5-6, 3 in chapter 7), no buckling reduction (eq. 87).

Where the rod is checked (peak section forces): the bending moment of a tied arch peaks at the
deviator nodes (and supports, point loads), between the Gauss points of the one-point GEM element
where ``ArchState.M`` is read. The utilisation is therefore evaluated at both ends of every element,
from the section forces recovered from the element end forces (``ArchState.N_ends``, ``M_ends``: the
internal end moments m_i, m_j, statically exact; see ``tied_arch._element_end_section_forces``), and
at the Gauss points; both sides of a node count (N jumps at a deviator, M at a rigid joint). Inside an
element M is linear and N constant, so the largest of these values is the peak along the rod. At
the default mesh (8 elements per deviator spacing) it is within 0.5 % of the mesh-converged peak over
Table 24 and 4-10 m, 3-7 deviator arches (tests/unit/test_tied_arch.py); the Gauss-point maximum was
3-8.5 % low. ``utilisation_at="max"`` checks the peak along the rod (conservative),
``utilisation_at="midspan"`` the midspan cross-section only (as the thesis does in chapter 6; the
midspan is a mesh node, the worse of its two sides is taken). The deflection limit is a spec value:
EN 1990 A2 leaves it to the national annex (the thesis uses L/1200 in ch. 6 and L/500 in ch. 5).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["Check", "CheckCriteria", "rod_utilisation", "rod_section_utilisation", "rod_utilisation_at",
           "run_checks", "all_passed"]


@dataclass(frozen=True)
class CheckCriteria:
    """Limits of the checks (dimensionless unless stated); thesis defaults."""

    activation_limit: float = 0.3
    material_factor: float = 1.0
    cable_min_activation: float = 0.10
    cable_max_sls: float = 0.70
    cable_max_uls: float = 1.0
    rod_max_uls: float = 1.0
    deflection_ratio: float = 1200.0            # limit = reference length / ratio
    deflection_reference: str = "rod_length"    # "rod_length" (developed L) or "span"
    fu_over_E_min: float = 2.5                  # fu in MPa over E in GPa
    max_gradient: float = 0.06
    utilisation_at: str = "max"                 # "max" or "midspan"


@dataclass(frozen=True)
class Check:
    """One check: ``value`` compared with ``limit``; ``sense`` "max" (value <= limit) or "min"
    (value >= limit) or "lt" (value < limit). ``margin`` = relative reserve (>= 0 passes)."""

    name: str
    description: str
    value: float
    limit: float
    sense: str
    unit: str
    passed: bool
    margin: float
    stage: str = ""
    location: str = ""

    def as_dict(self) -> dict:
        return asdict(self)


def _check(name, description, value, limit, sense, unit="-", stage="", location="") -> Check:
    value = float(value)
    limit = float(limit)
    slack = 1e-9 * abs(limit)  # round-off allowance (a target met exactly, e.g. f/a = 0.06, passes)
    if sense == "min":
        passed = value >= limit - slack
        margin = (value - limit) / abs(limit) if limit else value
    elif sense == "lt":
        passed = value < limit
        margin = (limit - value) / abs(limit) if limit else -value
    else:
        passed = value <= limit + slack
        margin = (limit - value) / abs(limit) if limit else -value
    if not math.isfinite(value):      # (value is a float: np.isfinite's answer, without its ufunc call)
        passed = False
    return Check(name, description, value, limit, sense, unit, bool(passed), float(margin), stage, location)


def rod_utilisation(N, M, A: float, W: float, fd: float) -> np.ndarray:
    """N/Nu + M/Mu (eq. 87/98) with Nu = fd A, Mu = fd W; N [N], M [N m] arrays -> array."""
    return np.abs(np.asarray(N)) / (fd * A) + np.abs(np.asarray(M)) / (fd * W)


def rod_section_utilisation(state, A: float, W: float, fd: float):
    """N/Nu + M/Mu at every point where the rod's section forces are known: both ends of every element
    (from the element end forces) and its Gauss point.

    state: an ArchState; A [m^2], W [m^3], fd [Pa] (fd = 1 gives the stress |N|/A + |M|/W in Pa).
    Returns (s (3 n_el,) reference arc length [m], u (3 n_el,)), ordered along the rod: for element e
    its first end, its Gauss point, its second end (a node appears twice, once per side).
    """
    s_nodes = np.asarray(state.node_s, float)
    s = np.vstack([s_nodes[:-1], state.rod_s, s_nodes[1:]])
    N = np.vstack([state.N_ends[0], state.N, state.N_ends[1]])
    M = np.vstack([state.M_ends[0], state.M, state.M_ends[1]])
    return s.T.ravel(), rod_utilisation(N, M, A, W, fd).T.ravel()


def rod_utilisation_at(state, A: float, W: float, fd: float, at: str = "max"):
    """Rod utilisation N/Nu + M/Mu of an ArchState: the peak along the rod (``at="max"``) or at the
    midspan cross-section (``at="midspan"``: the worse side of the midspan node, linear interpolation
    of the element end values if no node is there). Returns (utilisation, s [m] where it is)."""
    if at == "midspan":
        return _midspan_utilisation(state, _midspan_section(state.node_s), A, W, fd)
    s, u = rod_section_utilisation(state, A, W, fd)
    k = int(u.argmax())
    return float(u[k]), float(s[k])


def _midspan_section(node_s):
    """(midspan s [m], elements touching the midspan cross-section (k,), where in them (k,) in [0, 1]) of
    the rod node arc lengths ``node_s`` (n_el + 1,) [m]: the same for every state of an arch."""
    s_nodes = np.asarray(node_s, float)
    mid = 0.5 * (s_nodes[0] + s_nodes[-1])
    a, b = s_nodes[:-1], s_nodes[1:]
    e = ((a <= mid + 1e-9 * mid) & (b >= mid - 1e-9 * mid)).nonzero()[0]  # elements touching the section
    t = np.clip((mid - a[e]) / (b[e] - a[e]), 0.0, 1.0)
    return mid, e, t


def _midspan_utilisation(state, section, A, W, fd):
    # (the end values of the elements at midspan only: not the whole rod's utilisation)
    mid, e, t = section
    N = (1 - t) * state.N_ends[0, e] + t * state.N_ends[1, e]
    M = (1 - t) * state.M_ends[0, e] + t * state.M_ends[1, e]
    return float(rod_utilisation(N, M, A, W, fd).max()), float(mid)


def run_checks(result, *, rod_A: float, rod_W: float, rod_E: float, rod_fu: float, cable_breaking_force,
               criteria: CheckCriteria = CheckCriteria(), case_kinds: dict | None = None,
               rod_length: float | None = None) -> list[Check]:
    """All checks of a converged :class:`~bendact_cli.design.tied_arch.TiedArchResult`.

    rod_A [m^2], rod_W [m^3], rod_E, rod_fu [Pa]; cable_breaking_force [N] scalar or (n+1,);
    case_kinds {case name: "sls" | "uls" | other} (default: from the case-name prefix).
    """
    c = criteria
    fd = rod_fu / c.material_factor
    Fb = np.asarray(cable_breaking_force, float)
    if Fb.ndim:  # (a scalar divides every cable force as its broadcast array would, without the view)
        Fb = np.broadcast_to(Fb, result.activation.cable_forces.shape)
    midspan = {}

    def utilisation_at(state):
        """rod_utilisation_at, with the midspan section found once per arch (every state has its node_s)."""
        if c.utilisation_at != "midspan":
            return rod_utilisation_at(state, rod_A, rod_W, fd, c.utilisation_at)
        node_s = np.asarray(state.node_s, float)
        key = node_s.tobytes()
        if key not in midspan:
            midspan[key] = _midspan_section(node_s)
        return _midspan_utilisation(state, midspan[key], rod_A, rod_W, fd)

    checks = [
        _check("material_suitability", "rod fu [MPa] / E [GPa] (Lienhard, eq. 1)", (rod_fu / 1e6) / (rod_E / 1e9),
               c.fu_over_E_min, "min", "MPa/GPa"),
        _check("deck_gradient", "rise-to-span f/a after activation (deck gradient)", result.activation.rise_to_span,
               c.max_gradient, "max", "-", "activation"),
    ]
    u, s_at = utilisation_at(result.activation)
    checks.append(_check("rod_activation", f"rod N/Nu + M/Mu after activation (fd = fu/{c.material_factor:g})", u,
                         c.activation_limit, "max", "-", "activation", f"s = {s_at:.3f} m"))
    cu = result.activation.cable_forces / Fb
    k = int(cu.argmin())
    checks.append(_check("cable_activation_min", "min cable force / breaking force after activation", cu[k],
                         c.cable_min_activation, "min", "-", "activation", f"cable {k}"))
    L = rod_length if rod_length is not None else float(result.arch.rod_s[-1] - result.arch.rod_s[0])
    ref = L if c.deflection_reference == "rod_length" else result.activation.span
    dlim = ref / c.deflection_ratio
    kinds = case_kinds or {}
    for name, st in result.cases.items():
        kind = kinds.get(name, name.split("_")[0])
        cu = st.cable_forces / Fb
        kc = int(cu.argmax())
        if kind == "sls":
            checks.append(_check(f"cable_sls_max:{name}", "max cable force / breaking force (SLS)", cu[kc],
                                 c.cable_max_sls, "max", "-", name, f"cable {kc}"))
            n_slack = int(np.asarray(st.cable_slack).sum())
            checks.append(_check(f"cable_slack:{name}", "number of slack cables (SLS)", n_slack, 0, "max", "-", name))
            for pt, w in result.deflections.get(name, {}).items():
                checks.append(_check(f"deflection:{name}:{pt}",
                                     f"vertical deflection at {pt.replace('_', ' ')} (limit {c.deflection_reference}"
                                     f"/{c.deflection_ratio:g})", abs(w), dlim, "max", "m", name, pt))
        elif kind == "uls":
            u, s_at = utilisation_at(st)
            checks.append(_check(f"rod_uls:{name}", "rod N/Nu + M/Mu (ULS, eq. 98)", u, c.rod_max_uls, "max", "-",
                                 name, f"s = {s_at:.3f} m"))
            checks.append(_check(f"cable_uls:{name}", "max cable force / breaking force (ULS)", cu[kc],
                                 c.cable_max_uls, "lt", "-", name, f"cable {kc}"))
        checks += _added_member_checks(result, st, name, kind, c)
    return checks


def _added_member_checks(result, state, case: str, kind: str, c: CheckCriteria) -> list[Check]:
    """Checks of the members added after activation in one load case, for the members whose
    resistance is given: cables (force / breaking force, SLS <= cable_max_sls, ULS < cable_max_uls,
    as the deviator cables) and struts (ULS compression / compression_resistance and tension /
    tension_resistance <= 1). The governing member of each kind is reported (location = its name).
    Slack added cables are not a failure (a bracing cable in a cross pair may go slack)."""
    members = result.arch.params.added_members
    if not members or state.added_forces is None or kind not in ("sls", "uls"):
        return []
    N = np.asarray(state.added_forces, float)
    names = [m.name for m in members]
    is_cable = np.array([m.kind == "cable" for m in members])
    out = []

    def ratio(force, resistance):
        """force / resistance where the resistance is given (NaN: not checked)."""
        return np.divide(np.maximum(force, 0.0), resistance, out=np.full(N.shape, np.nan),
                         where=np.isfinite(resistance))

    def governing(util, mask, check_name, description, limit, sense):
        if np.any(mask):
            k = int(np.argmax(np.where(mask, util, -np.inf)))
            out.append(_check(f"{check_name}:{case}", description, util[k], limit, sense, "-", case, names[k]))

    Fb = np.array([m.breaking_force for m in members], float)
    cable_util, checked = ratio(N, Fb), is_cable & np.isfinite(Fb)
    if kind == "sls":
        governing(cable_util, checked, "added_cable_sls", "max added-cable force / breaking force (SLS)",
                  c.cable_max_sls, "max")
        return out
    governing(cable_util, checked, "added_cable_uls", "max added-cable force / breaking force (ULS)",
              c.cable_max_uls, "lt")
    Nc = np.array([m.compression_resistance for m in members], float)
    Nt = np.array([m.tension_resistance for m in members], float)
    governing(ratio(-N, Nc), ~is_cable & np.isfinite(Nc), "added_strut_compression_uls",
              "max strut compression / compression resistance (ULS)", 1.0, "max")
    governing(ratio(N, Nt), ~is_cable & np.isfinite(Nt), "added_strut_tension_uls",
              "max strut tension / tension resistance (ULS)", 1.0, "max")
    return out


def all_passed(checks) -> bool:
    return all(ch.passed for ch in checks)
