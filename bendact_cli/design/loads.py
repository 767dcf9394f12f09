"""Load models for tied arches (EN 1991-2 / EN 1990 A2 as used in thesis sections 5.4.3, 6.2).

Pedestrian load on a footbridge deck carried by the rod:

* characteristic ``q_k = 5 kN/m^2`` on a loaded width of 10 % of the developed rod length
  (``loaded_width_fraction``), i.e. a line load ``q_k * 0.1 L`` [N/m] per developed length of rod;
* SLS frequent value ``0.4 q_k`` (``sls_factor``), ULS ``1.35 q_k`` (``uls_factor``);
* patterns: ``symmetric`` (whole span), ``half_span`` (first half of the rod, s in [0, L/2]).

All factors are parameters with the thesis values as defaults. Loads are vertical (-y), dead
(non-follower) loads. A uniform line load over [s1, s2] is turned into consistent nodal forces
with the linear shape functions of the rod elements over the *developed* (reference, arc-length)
element lengths (the tributary developed length of each node); point loads go to the rod node
nearest to their arc-length position. Self-weight: ``g * mass_per_length`` per developed length,
with ``self_weight_factor`` (the thesis neglects it: default 0).

Pure engine: returns arrays, no files.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendact_cli.errors import DesignError

__all__ = ["LineLoad", "PointLoad", "LoadCaseDef", "nodal_loads", "eurocode_cases", "GRAVITY"]

GRAVITY = 9.81  # m/s^2


@dataclass(frozen=True)
class LineLoad:
    """Uniform vertical load ``intensity`` [N/m of developed rod length] (downward positive) over
    the arc-length interval [s_start, s_end] [m] of the rod."""

    intensity: float
    s_start: float
    s_end: float


@dataclass(frozen=True)
class PointLoad:
    """Vertical point load ``force`` [N] (downward positive) at arc length ``s`` [m] of the rod."""

    force: float
    s: float


@dataclass(frozen=True)
class LoadCaseDef:
    """A load case definition: a name, a limit-state ``kind`` ("sls" | "uls" | "other"), a pattern
    tag, line and point loads and a self-weight factor (applied to the rod mass per length);
    ``removed_cables``: cable indices removed in this stage (members removed between stages)."""

    name: str
    kind: str = "sls"
    pattern: str = ""
    line_loads: tuple = field(default_factory=tuple)
    point_loads: tuple = field(default_factory=tuple)
    self_weight_factor: float = 0.0
    description: str = ""
    removed_cables: tuple = ()


def _line_load_nodal(s_nodes: np.ndarray, q: float, s1: float, s2: float) -> np.ndarray:
    """Consistent nodal forces (n_rod,) [N] of a uniform load q over [s1, s2] on a polyline with
    node arc-lengths s_nodes (linear shape functions, exact integration over the covered part)."""
    a = s_nodes[:-1]
    b = s_nodes[1:]
    lo = np.clip(s1, a, b)
    hi = np.clip(s2, a, b)
    Le = b - a
    # integrals of N_j = (s - a)/Le and N_i = 1 - N_j over [lo, hi]
    int_nj = ((hi - a) ** 2 - (lo - a) ** 2) / (2.0 * Le)
    int_ni = (hi - lo) - int_nj
    out = np.zeros(s_nodes.size)
    out[:-1] += q * int_ni
    out[1:] += q * int_nj
    return out


_NODAL = {}         # (case, rod mesh, n_nodes, mass) -> nodal loads (6, n) (read only), see nodal_loads
_NODAL_SIZE = 64


def nodal_loads(case: LoadCaseDef, rod_nodes: np.ndarray, rod_s: np.ndarray, n_nodes: int,
                rod_mass_per_length: float = 0.0) -> np.ndarray:
    """Nodal loads (6, n_nodes) [N] of a load case on a rod with nodes ``rod_nodes`` (n_rod,) at
    arc lengths ``rod_s`` (n_rod,) [m]; downward loads become -y forces.

    Kept per (case, mesh): an optimiser or a sweep puts the same cases on the same rod mesh in every
    analysis (a new array is returned each time; cases with unhashable parts are computed anew)."""
    nodes, s = np.asarray(rod_nodes), np.asarray(rod_s)
    try:
        key = (case, nodes.dtype.str, nodes.shape, nodes.tobytes(), s.dtype.str, s.shape, s.tobytes(), int(n_nodes),
               float(rod_mass_per_length))
        hit = _NODAL.get(key)
    except TypeError:                           # e.g. a case holding lists
        key = hit = None
    if hit is None:
        hit = _nodal_loads(case, rod_nodes, rod_s, n_nodes, rod_mass_per_length)
        if key is not None:
            if len(_NODAL) >= _NODAL_SIZE:
                _NODAL.pop(next(iter(_NODAL), None), None)
            hit.flags.writeable = False
            _NODAL[key] = hit
    return hit.copy()


def _nodal_loads(case: LoadCaseDef, rod_nodes: np.ndarray, rod_s: np.ndarray, n_nodes: int,
                 rod_mass_per_length: float = 0.0) -> np.ndarray:
    """:func:`nodal_loads`, computed."""
    L = float(rod_s[-1] - rod_s[0])
    fy = np.zeros(rod_s.size)
    for ll in case.line_loads:
        if not (rod_s[0] - 1e-9 * L <= ll.s_start < ll.s_end <= rod_s[-1] + 1e-9 * L):
            raise DesignError(f"line load interval [{ll.s_start:g}, {ll.s_end:g}] m must lie on the rod "
                              f"[0, {L:g}] m with s_start < s_end", key=f"load_cases.{case.name}")
        fy += _line_load_nodal(rod_s, float(ll.intensity), float(ll.s_start), float(ll.s_end))
    for pl in case.point_loads:
        if not (rod_s[0] - 1e-9 * L <= pl.s <= rod_s[-1] + 1e-9 * L):
            raise DesignError(f"point load position {pl.s:g} m is not on the rod [0, {L:g}] m",
                              key=f"load_cases.{case.name}")
        fy[int(np.argmin(np.abs(rod_s - pl.s)))] += float(pl.force)
    if case.self_weight_factor:
        fy += _line_load_nodal(rod_s, case.self_weight_factor * GRAVITY * rod_mass_per_length, rod_s[0], rod_s[-1])
    out = np.zeros((6, n_nodes))
    out[1, rod_nodes] = -fy
    return out


def eurocode_cases(rod_length: float, q_k: float = 5.0e3, loaded_width_fraction: float = 0.1,
                   sls_factor: float = 0.4, uls_factor: float = 1.35,
                   sls_patterns=("symmetric", "half_span"), uls_patterns=("symmetric",),
                   self_weight_factor_sls: float = 0.0, self_weight_factor_uls: float = 0.0) -> list[LoadCaseDef]:
    """The thesis load cases: SLS frequent (sls_factor q_k) and ULS (uls_factor q_k) on a loaded
    width ``loaded_width_fraction * rod_length``, for the given patterns.

    q_k [N/m^2]; returns LoadCaseDef named "sls_<pattern>" / "uls_<pattern>"."""
    L = float(rod_length)
    width = loaded_width_fraction * L
    spans = {"symmetric": (0.0, L), "half_span": (0.0, 0.5 * L)}
    cases = []
    for kind, factor, pats, swf in (("sls", sls_factor, sls_patterns, self_weight_factor_sls),
                                    ("uls", uls_factor, uls_patterns, self_weight_factor_uls)):
        for pat in pats:
            if pat not in spans:
                raise DesignError(f"unknown load pattern {pat!r}; allowed: {', '.join(spans)}", key="loads.patterns")
            s1, s2 = spans[pat]
            q = factor * q_k * width
            cases.append(LoadCaseDef(
                name=f"{kind}_{pat}", kind=kind, pattern=pat,
                line_loads=(LineLoad(q, s1, s2),), self_weight_factor=swf,
                description=f"{factor:g} x {q_k / 1e3:g} kN/m2 on {width:g} m width over s = {s1:g}..{s2:g} m "
                            f"({q / 1e3:.4g} kN/m)"))
    return cases
