"""Newton with bordered unknowns and adaptive path stepping (the staged engine's solver).

Unknowns: the free nodal DoFs q (translations and spatial spins, as in
:mod:`~bendact_cli.mechanics.solvers.newton`) and m scalar parameters μ (jack forces, cable
unstressed lengths, ...), with the equations

    r(q, μ; t) = p(t) - f_int(q, μ; t) = 0        (equilibrium, free DoFs)
    c_k(q) - c̄_k(t) = 0,  k = 1..m               (targets: rise-to-span, perpendicular deviator, distance)

solved by Newton on the bordered system ``[[K, S], [G, 0]] [Δq; Δμ] = [r; -(c - c̄)]`` with
K = ∂f_int/∂q (the core's :func:`~.newton.assemble_tangent` on the same :class:`~.newton._Pattern`),
S = ∂f_int/∂μ (central differences of the parametric groups' end forces) and G = ∂c/∂q (central
differences over the few DoFs a target depends on, or the target's own ``gradient``). With m = 0
this is plain Newton on exactly the equations of ``solve_newton``; the residual measure is the same
(:func:`relative_residual`: max out-of-balance force, moments over the mean element length, relative
to max(|p|, max element end force), with the rounding floor of ``newton.roundoff_floor``).

Path: everything that changes along a stage is a function of one parameter t in [0, 1] — loads
``p(t) = p0 + t (p1 - p0)``, held DoFs moved from the start state to their targets (positions
linearly, frames through the log of the relative rotation), parametric groups (jack forces, rest
lengths) through ``path.set_parameters(t, μ)``, and the target values ``c̄(t) = c̄0 + t (c̄1 - c̄0)``.
Stepping is adaptive: a failed step is halved (down to ``min_step``), a step that converged in few
iterations lets the next one grow by ``growth`` (up to ``max_step``); each step starts from the secant
extrapolation of the last two converged states (without unknowns and parametric groups: or from the last
converged state, when its residual norm is the smaller; ``predictor``). With unknowns, a converged step whose unknowns moved
by more than a factor 2 from the prediction is taken for a jump to another branch of equilibria and
retried with a smaller step.

Fast path: the plain Newton steps of a path without unknowns and parametric groups (no line search;
unguarded or under the watch's trust-region guard), on a dense tangent (dense or band LU) whose groups
all have compiled assembly passes, run in ``plain_newton``: the general loop's lines on the compiled
passes called directly (no per-iterate dispatch through Model.internal_forces, assemble_tangent,
lu_dense, ...), the same numbers, iterates, histories and returns (``PLAIN_NEWTON = False`` turns it
off; tests/unit/test_plain_newton.py compares both). Its iterations run in one compiled call per step
(:mod:`._plain_kernel`: forces, residual tests, tangent, dense or band LU, increment, rotation), all but
a watched step's first (its guard's) and the one on the watch's start tangent, which stay in Python, as
do the iterations after the loop hands over (a divergence test the max norms cannot settle).
Everything else runs the general loop.

Hook: ``on_step(info: StepInfo)`` is called after every converged step (t, state, unknowns, the
model and the tangent pattern), e.g. for a limit-point monitor (tangent inertia); returning a string
stops the path with status 2 and that message (the state of the last converged step is returned).
"""

from __future__ import annotations

import math
import time
from operator import is_ as _is
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import _assembly_kernel as _asm
from bendact_cli.mechanics import _kinematics_kernel as _kk
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.solvers import newton as _newton
from bendact_cli.mechanics.solvers import stability as stab
from bendact_cli.mechanics.solvers import banded
from bendact_cli.mechanics.solvers.banded import band_factor, block_elimination_pays
from bendact_cli.mechanics.solvers.newton import _Singular as _SingularN
from bendact_cli.mechanics.solvers.newton import _GETRF, _GETRS, _method, check_pivots
from bendact_cli.mechanics.solvers.newton import _solve as _solve_dense_or_sparse
from bendact_cli.mechanics.solvers import _bordered_kernel as _bk
from bendact_cli.mechanics.solvers import _newton_kernel as _nk
from bendact_cli.mechanics.solvers import _plain_kernel as _pk
from bendact_cli.mechanics.solvers.newton import (FD_STEP, _measure, _measure_free, _merit, _Pattern,
                                                  assemble_tangent, lu_dense, lu_solve_dense,
                                                  element_tangent_fd, roundoff_floor)
from bendact_cli.mechanics.solvers.result import SolverResult
from bendact_cli.mechanics.solvers.newton import load_maxima as _load_maxima

__all__ = ["BorderedPath", "BorderedResult", "StepInfo", "solve_path", "relative_residual",
           "RiseToSpan", "Perpendicular", "Distance", "Combination", "ParametricGroup", "ActiveDofTangent",
           "with_active_dof_tangents"]


# ====================================================================== targets
class _Target:
    """A scalar function of the state of a few nodes (``nodes``) with an optional analytic
    ``gradient``; subclasses implement ``value(x (3, n), frames (3, 3, n)) -> float``."""

    nodes: tuple = ()

    def value(self, x, frames) -> float:  # pragma: no cover - interface
        raise NotImplementedError


@dataclass(frozen=True)
class RiseToSpan(_Target):
    """(x_crown - (x_a + x_b)/2)·up / ((x_b - x_a)·span_axis) [-]: rise over span of an arch with ends
    ``a``, ``b`` and crown node ``crown``; axes (3,) unit vectors (default span x, up y)."""

    a: int
    b: int
    crown: int
    span_axis: tuple = (1.0, 0.0, 0.0)
    up: tuple = (0.0, 1.0, 0.0)

    def __post_init__(self):
        # the axes as float tuples once (a frozen dataclass: they never change; not a field, so equality,
        # hashing and the repr stay the fields')
        object.__setattr__(self, "_eu", (_axis(self.span_axis), _axis(self.up)))

    @property
    def nodes(self):
        return (self.a, self.b, self.crown)

    def _span_rise(self, x):
        """(span, rise) [m] in scalars: the numbers of the 3-vector expressions ((x_b - x_a)·e,
        (x_c - (x_a + x_b)/2)·u), at a tenth of their cost per Newton iterate."""
        e, u = self._eu
        xa, xb, xc = x[:, self.a].tolist(), x[:, self.b].tolist(), x[:, self.crown].tolist()
        span = (xb[0] - xa[0]) * e[0] + (xb[1] - xa[1]) * e[1] + (xb[2] - xa[2]) * e[2]
        rise = ((xc[0] - 0.5 * (xa[0] + xb[0])) * u[0] + (xc[1] - 0.5 * (xa[1] + xb[1])) * u[1]
                + (xc[2] - 0.5 * (xa[2] + xb[2])) * u[2])
        return span, rise

    def value(self, x, frames) -> float:
        span, rise = self._span_rise(x)
        return rise / span

    def _span(self, x) -> float:
        e = self._eu[0]
        xa, xb = x[:, self.a].tolist(), x[:, self.b].tolist()
        return (xb[0] - xa[0]) * e[0] + (xb[1] - xa[1]) * e[1] + (xb[2] - xa[2]) * e[2]

    def gradient(self, x, frames):
        """∂c/∂(u, w) (6, n): d(f/a) = df / a - f da / a²."""
        g = np.zeros((6, x.shape[1]))
        for i, v in self.entries(x, frames):
            g.flat[i] += v
        return g

    def entries(self, x, frames, w: float = 1.0):
        """The non-zero entries of w ∂c/∂(u, w) as ((flat index into (6, n), value), ...) in the order
        they are summed (crown, a, b): the numbers of ``w * gradient`` entry by entry (span and value
        from one read of the three nodes: those of ``_span`` and ``value``)."""
        e, u = self._eu
        span, rise = self._span_rise(x)
        c = rise / span
        n = x.shape[1]
        crown, a, b = self.crown, self.a, self.b
        out = [(crown, u[0] / span), (n + crown, u[1] / span), (2 * n + crown, u[2] / span)]
        for d in range(3):
            out.append((d * n + a, -0.5 * u[d] / span + c * e[d] / span))
        for d in range(3):
            out.append((d * n + b, -0.5 * u[d] / span - c * e[d] / span))
        if w != 1.0:
            out = [(i, w * v) for i, v in out]
        return out


def _axis(v) -> tuple:
    """(3,) floats of an axis given as a tuple or array (np.asarray(v, float)'s numbers)."""
    return tuple(float(c) for c in v)


@dataclass(frozen=True)
class Perpendicular(_Target):
    """cos of the angle between the director ``director`` (0: a1, the rod tangent) of node ``rod_node``
    and the chord rod_node -> ``tip`` [-] (0 = perpendicular)."""

    rod_node: int
    tip: int
    director: int = 0

    @property
    def nodes(self):
        return (self.rod_node, self.tip)

    def value(self, x, frames) -> float:
        # d·a / |d| in scalars (the numbers of the 3-vector expression; |d| as np.linalg.norm)
        xt, xr = x[:, self.tip].tolist(), x[:, self.rod_node].tolist()
        a = frames[:, self.director, self.rod_node].tolist()
        d0, d1, d2 = xt[0] - xr[0], xt[1] - xr[1], xt[2] - xr[2]
        return (d0 * a[0] + d1 * a[1] + d2 * a[2]) / math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)

    def entries(self, x, frames, w: float = 1.0):
        """The non-zero entries of w ∂c/∂(u, w) as ((flat index into (6, n), value, sign), ...) in the
        order ``add_gradient`` sums them (tip +, rod node -, rod node spins +): its numbers in scalars."""
        xt, xr = x[:, self.tip].tolist(), x[:, self.rod_node].tolist()
        a = frames[:, self.director, self.rod_node].tolist()
        d = (xt[0] - xr[0], xt[1] - xr[1], xt[2] - xr[2])
        ell = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        e = (d[0] / ell, d[1] / ell, d[2] / ell)
        ea = e[0] * a[0] + e[1] * a[1] + e[2] * a[2]
        gt = [w * ((a[k] - e[k] * ea) / ell) for k in range(3)]
        n = x.shape[1]
        tip, rod = self.tip, self.rod_node
        return [(tip, gt[0], 1.0), (n + tip, gt[1], 1.0), (2 * n + tip, gt[2], 1.0),
                (rod, gt[0], -1.0), (n + rod, gt[1], -1.0), (2 * n + rod, gt[2], -1.0),
                (3 * n + rod, w * (a[1] * e[2] - a[2] * e[1]), 1.0),
                (4 * n + rod, w * (a[2] * e[0] - a[0] * e[2]), 1.0),
                (5 * n + rod, w * (a[0] * e[1] - a[1] * e[0]), 1.0)]

    def gradient(self, x, frames):
        """∂c/∂(u, w) (6, n): tip / rod node translations (a - e (e·a)) / ℓ with opposite signs; the
        spin w of the rod node turns the director, δa = w × a, so ∂c/∂w = a × e."""
        d = x[:, self.tip] - x[:, self.rod_node]
        ell = math.sqrt(d @ d)
        e = d / ell
        a = frames[:, self.director, self.rod_node]
        gt = (a - e * (e @ a)) / ell
        g = np.zeros((6, x.shape[1]))
        g[:3, self.tip] += gt
        g[:3, self.rod_node] -= gt
        # a × e written out (np.cross of two 3-vectors costs ~20 µs of axis handling)
        g[3, self.rod_node] += a[1] * e[2] - a[2] * e[1]
        g[4, self.rod_node] += a[2] * e[0] - a[0] * e[2]
        g[5, self.rod_node] += a[0] * e[1] - a[1] * e[0]
        return g

    def add_gradient(self, g, x, frames, w: float = 1.0):
        """g (6, n) += w ∂c/∂(u, w) in place (the numbers of ``w * gradient``; no (6, n) temporaries:
        a Combination's terms and the bordered solver's G are filled this way at every iteration)."""
        d = x[:, self.tip] - x[:, self.rod_node]
        ell = math.sqrt(d @ d)
        e = d / ell
        a = frames[:, self.director, self.rod_node]
        gt = w * ((a - e * (e @ a)) / ell)
        g[:3, self.tip] += gt
        g[:3, self.rod_node] -= gt
        g[3, self.rod_node] += w * (a[1] * e[2] - a[2] * e[1])
        g[4, self.rod_node] += w * (a[2] * e[0] - a[0] * e[2])
        g[5, self.rod_node] += w * (a[0] * e[1] - a[1] * e[0])


@dataclass(frozen=True)
class Distance(_Target):
    """|x_b - x_a| [m], or its component along ``axis`` (3,) when given."""

    a: int
    b: int
    axis: tuple | None = None

    @property
    def nodes(self):
        return (self.a, self.b)

    def value(self, x, frames) -> float:
        d = x[:, self.b] - x[:, self.a]
        return float(np.linalg.norm(d)) if self.axis is None else float(d @ np.asarray(self.axis, float))

    def gradient(self, x, frames):
        d = x[:, self.b] - x[:, self.a]
        e = d / np.linalg.norm(d) if self.axis is None else np.asarray(self.axis, float)
        g = np.zeros((6, x.shape[1]))
        g[:3, self.b] += e
        g[:3, self.a] -= e
        return g


@dataclass(frozen=True)
class Combination(_Target):
    """Σ w_k c_k of other targets (e.g. the mean cosine of a mirror pair of deviators)."""

    terms: tuple  # ((target, weight), ...)

    def __post_init__(self):
        # (whether every term is a Perpendicular: _scalar_entries' test, once; not a field)
        object.__setattr__(self, "_all_perpendicular", all(isinstance(t, Perpendicular) for t, _ in self.terms))

    @property
    def nodes(self):
        out = []
        for t, _ in self.terms:
            out += [k for k in t.nodes if k not in out]
        return tuple(out)

    def value(self, x, frames) -> float:
        # (sum()'s additions in order from the int 0, without the generator)
        s = 0
        for t, w in self.terms:
            s = s + w * t.value(x, frames)
        return float(s)

    def gradient(self, x, frames):
        return sum(w * _gradient6(t, x, frames) for t, w in self.terms)

    def add_gradient(self, g, x, frames):
        """g (6, n) += ∂c/∂(u, w) in place, term by term in order (Perpendicular terms without
        temporaries): the numbers of ``gradient``."""
        for t, w in self.terms:
            if isinstance(t, Perpendicular):
                t.add_gradient(g, x, frames, w)
            else:
                g += w * _gradient6(t, x, frames)


# ====================================================================== parametric groups
class ParametricGroup:
    """An element group whose data depend on the path parameter and the unknowns (jack forces,
    rest lengths): it delegates to ``current``, which ``update(group)`` replaces between Newton
    iterations (one Model and one tangent pattern serve the whole path)."""

    def __init__(self, group):
        self.current = group

    def update(self, group):
        self.current = group

    def __getattr__(self, item):  # name, nodes, uses_rotations, end_forces, tangent, batch_tiling, ...
        return getattr(self.__dict__["current"], item)


class ActiveDofTangent:
    """A group without an analytic tangent, given one: the core's central-difference tangent
    (``newton.element_tangent_fd``) over only the element DoFs ``active`` that are free somewhere (a
    planar model holds uz, wx, wy everywhere: 6 of the 12 columns, half the kernel work). The held
    columns are zero, and the tangent pattern drops them anyway. Delegates everything else."""

    def __init__(self, group, active):
        self.group = group
        self.active = np.asarray(active, int)

    def tangent(self, xa, xb, Ra, Rb):
        return element_tangent_fd(self.group, xa, xb, Ra, Rb, step=FD_STEP, active=self.active)

    def __getattr__(self, item):
        return getattr(self.__dict__["group"], item)


def with_active_dof_tangents(model):
    """Copy of ``model`` whose groups without an analytic tangent and with element DoFs held at every
    element (planar models) are wrapped in :class:`ActiveDofTangent`."""
    free6 = model.free_dofs()
    groups = []
    changed = False
    for g in model.groups:
        nodes = np.asarray(g.nodes, int)
        if hasattr(g, "tangent") or nodes.shape[1] == 0:
            groups.append(g)
            continue
        active = np.flatnonzero(np.concatenate([free6[:, nodes[0]].any(axis=1), free6[:, nodes[1]].any(axis=1)]))
        if active.size == 12:
            groups.append(g)
        else:
            groups.append(ActiveDofTangent(g, active))
            changed = True
    return model.with_groups(groups) if changed else model


# ====================================================================== path and result
@dataclass
class BorderedPath:
    """One stage's path, see the module docstring.

    model: the Model (held DoFs; prescribed positions / frames = the targets at t = 1; groups may
        be :class:`ParametricGroup` s updated by ``set_parameters``);
    loads_start, loads_end: (6, n) [N, N m] nodal loads at t = 0 and t = 1;
    set_parameters(t, mu): updates the parametric groups (None: nothing depends on t, μ);
    parametric: indices of ``model.groups`` that ``set_parameters`` changes (for S = ∂f_int/∂μ);
    targets: (m,) target objects (``value(x, F)``, ``nodes``); target_start / target_end (m,) values;
    unknowns_start (m,) values of μ at t = 0; unknowns_guess (m,) their guess at t = 1 (the first
    step's predictor interpolates between the two); unknowns_scale (m,) magnitudes (FD steps);
    sensitivity(t, mu, x, F) -> (6, n, m): analytic ∂f_int/∂μ (default: central differences).
    """

    model: object
    loads_start: np.ndarray
    loads_end: np.ndarray
    set_parameters: Callable | None = None
    parametric: tuple = ()
    targets: tuple = ()
    target_start: np.ndarray = field(default_factory=lambda: np.zeros(0))
    target_end: np.ndarray = field(default_factory=lambda: np.zeros(0))
    unknowns_start: np.ndarray = field(default_factory=lambda: np.zeros(0))
    unknowns_guess: np.ndarray | None = None
    unknowns_scale: np.ndarray | None = None
    sensitivity: Callable | None = None

    @property
    def m(self) -> int:
        return len(self.targets)


@dataclass
class StepInfo:
    """Passed to ``on_step`` after every converged step."""

    t: float
    x: np.ndarray
    frames: np.ndarray
    unknowns: np.ndarray
    iterations: int
    model: object
    pattern: object


@dataclass
class BorderedResult(SolverResult):
    """SolverResult plus the bordered unknowns ``unknowns`` (m,), the path parameter reached
    ``load_factor`` (t), the number of converged ``steps`` and the target values ``targets`` (m,)."""

    unknowns: np.ndarray = field(default_factory=lambda: np.zeros(0))
    steps: int = 0
    targets: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: n₋ + n₀ of the tangent K (free DoFs, no border) at each converged step (stability != "off")
    negative_eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    #: the critical point that stopped a watched load path (status 2), else None
    critical: stab.CriticalPoint | None = None
    #: path parameter t of each snapshot (one per converged step)
    snapshot_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: why the last step failed ("" on success) and the path parameter t it aimed at
    failure: str = ""
    failed_at: float = float("nan")
    #: (6, n) [N, N m] the assembled internal forces at the returned state (read-only; the reactions'
    #: and solve_newton's)
    internal_forces: np.ndarray | None = None


# ====================================================================== kernels
def relative_residual(model, x, F, loads, free6, Lc, floor, tol):
    """Relative residual (the measure of ``solve_newton``, :func:`.newton._measure`) and the residual
    (6, n) at (x, F) under ``loads`` (6, n): max(|r_f|, |r_m| / Lc) / max(|p_f|, |p_m| / Lc, max element
    end force, max end moment / Lc); an out-of-balance force below ``floor`` [N] counts as converged
    (the value returned is the residual reached, and it passes any test ``res <= tol``)."""
    return _measure(model, x, F, loads, 1.0, free6, Lc, floor)


def _group_forces(model, gi, x, F):
    """Assembled internal forces (6 n,) of group ``gi`` alone."""
    g = model.groups[gi]
    nodes = np.asarray(g.nodes, int)
    n = model.n_nodes
    dof = np.arange(6)[:, None]
    idx = np.concatenate([dof * n + nodes[0][None, :], dof * n + nodes[1][None, :]], axis=0)
    f = g.end_forces(*model.element_states(x, F, g))
    return np.bincount(idx.ravel(), weights=f.ravel(), minlength=6 * n)


def _sensitivity(path, t, mu, x, F, pat, scale):
    """S (nf, m) = ∂f_int/∂μ: the path's analytic ``sensitivity`` or central differences of the
    parametric groups."""
    m = mu.size
    if path.sensitivity is not None:
        S6 = np.asarray(path.sensitivity(t, mu, x, F), float).reshape(6, -1, m)
        return pat.reduce_columns(S6)
    S = np.zeros((pat.nf, m))
    for k in range(m):
        h = 1e-6 * max(abs(mu[k]), scale[k])
        cols = []
        for sgn in (1.0, -1.0):
            mk = mu.copy()
            mk[k] += sgn * h
            path.set_parameters(t, mk)
            cols.append(sum(_group_forces(path.model, gi, x, F) for gi in path.parametric))
        S[:, k] = pat.reduce(((cols[0] - cols[1]) / (2.0 * h)).reshape(6, -1))
    path.set_parameters(t, mu)
    return S


def _gradient6(tg, x, F, Lc=1.0):
    """∂c/∂(u, w) (6, n) of a target: its ``gradient`` if it has one, else central differences over
    the 6 DoFs of each of its nodes (translations step 1e-6 Lc, spins 1e-6 rad)."""
    if hasattr(tg, "gradient"):
        return np.asarray(tg.gradient(x, F), float)
    g6 = np.zeros((6, x.shape[1]))
    xs, Fs = x.copy(), F.copy()
    for node in tg.nodes:
        for d in range(6):
            h = 1e-6 * Lc if d < 3 else 1e-6
            vals = []
            for sgn in (1.0, -1.0):
                if d < 3:
                    xs[d, node] = x[d, node] + sgn * h
                else:
                    Fs[:, :, node] = rot.expm_so3(np.eye(3)[:, d - 3] * sgn * h) @ F[:, :, node]
                vals.append(tg.value(xs, Fs))
            xs[:, node], Fs[:, :, node] = x[:, node], F[:, :, node]
            g6[d, node] = (vals[0] - vals[1]) / (2.0 * h)
    return g6


def _target_gradients(targets, x, F, pat, Lc, free_pos=None):
    """G (m, nf) over the free DoFs (held DoFs dropped): the transpose of an (nf, m) array.

    ``free_pos`` (6 n,) int: the free-DoF index of each nodal DoF (flat (6, n) order), -1 where held
    (made here when None). Rise-to-span and perpendicularity targets (also in combinations) add their
    few entries one by one in scalars, in the order and with the operations of their (6, n) gradients
    (the same numbers; no (6, n, m) array and no gather per Newton iterate); other targets go through
    their (6, n) gradient."""
    if not targets:
        return np.zeros((0, pat.nf))
    if free_pos is None:
        free_pos = _free_positions(pat)
    Gt = np.zeros((pat.nf, len(targets)))
    for k, tg in enumerate(targets):
        acc = _scalar_entries(tg, x, F)
        if acc is None:
            G6 = (np.zeros((6, x.shape[1])) if isinstance(tg, Combination) else None)
            if G6 is not None:
                tg.add_gradient(G6, x, F)
            else:
                G6 = _gradient6(tg, x, F, Lc)
            Gt[:, k] = pat.reduce(G6)
            continue
        col = Gt[:, k]
        for i, v in acc.items():
            j = free_pos[i]
            if j >= 0:
                col[j] = v
    return Gt.T


def _scalar_entries(tg, x, F):
    """{flat (6, n) index: value} of ∂c/∂(u, w) summed in scalars (from 0, in the order of the (6, n)
    gradient's updates), or None for a target without scalar entries."""
    acc: dict = {}
    if isinstance(tg, Perpendicular):
        terms = ((tg, 1.0),)
    elif isinstance(tg, RiseToSpan):
        for i, v in tg.entries(x, F):
            acc[i] = acc.get(i, 0.0) + v
        return acc
    elif isinstance(tg, Combination) and tg._all_perpendicular:
        terms = tg.terms
    else:
        return None
    for t, w in terms:
        for i, v, sgn in t.entries(x, F, w):
            acc[i] = acc.get(i, 0.0) + v if sgn > 0 else acc.get(i, 0.0) - v
    return acc


def _target_program(targets, n: int):
    """The data of the compiled pass of the targets' values and gradients (``_bordered_kernel``'s
    ``targets``: kind (m,), ipar (m, 3), fpar (m, 6), tstart (m + 1,), tint (T, 3), tw (T,)), or None:
    numba missing or off, or a target of another kind than :class:`RiseToSpan`, :class:`Perpendicular`
    and a :class:`Combination` of Perpendicular terms (exactly these classes: a subclass may define
    other numbers), a node outside 0..n - 1, a director outside 0..2 or a weight that is no real
    number."""
    if not targets or _bk.kernels() is None:
        return None
    m = len(targets)
    kind = np.zeros(m, np.int64)
    ipar = np.zeros((m, 3), np.int64)
    fpar = np.zeros((m, 6))
    tstart, tint, tw = [0], [], []

    def node(v):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or not 0 <= v < n:
            raise ValueError
        return int(v)

    def perpendicular(t, w):
        if type(t) is not Perpendicular or isinstance(w, (bool, np.bool_)) \
                or not isinstance(w, (int, float, np.integer, np.floating)):
            raise ValueError
        d = t.director
        if isinstance(d, (bool, np.bool_)) or not isinstance(d, (int, np.integer)) or not 0 <= d <= 2:
            raise ValueError
        tint.append((node(t.rod_node), node(t.tip), int(d)))
        tw.append(float(w))

    try:
        for k, tg in enumerate(targets):
            if type(tg) is RiseToSpan:
                kind[k] = _bk.RISE_TO_SPAN
                ipar[k] = (node(tg.a), node(tg.b), node(tg.crown))
                fpar[k] = tg._eu[0] + tg._eu[1]
            elif type(tg) is Perpendicular:
                kind[k] = _bk.PERPENDICULAR
                perpendicular(tg, 1.0)
            elif type(tg) is Combination and tg.terms:
                kind[k] = _bk.COMBINATION
                for t, w in tg.terms:
                    perpendicular(t, w)
            else:
                return None
            tstart.append(len(tint))
    except (ValueError, TypeError):
        return None
    return (kind, ipar, fpar, np.array(tstart, np.int64), np.array(tint, np.int64).reshape(-1, 3),
            np.array(tw, float))


def _free_positions(pat) -> np.ndarray:
    """(6 n,) int: free-DoF index of each nodal DoF (flat (6, n) order), -1 at held DoFs."""
    pos = np.full(6 * pat.n, -1, np.int64)
    pos[pat.idx6] = np.arange(pat.nf)
    return pos


#: one exception for a singular tangent, bordered or not (the core's)
_Singular = _SingularN


def _solve_bordered(K, S, G, r, c, dense, work=None):
    """Solve [[K, S], [G, 0]] [dq; dmu] = [r; -c] (dense LU, band LU or SuperLU); S, G None: no border.

    ``dense``: True (dense LU), False (SuperLU) or the tangent's pattern (its ``solver``). The border
    is equilibrated (unit-force sensitivities ~ 1, cosine gradients ~ 1/m against stiffnesses
    ~ EA/L): the unknowns' columns and the targets' rows are scaled to the tangent's size. ``work``: a
    dict kept by the caller, in which the dense bordered matrix (nf + m, nf + m) is allocated once and
    filled and factorised in place (Fortran layout: getrf without a copy) at every call.

    Band LU with m > 0 (a dense K only where :func:`.banded.block_elimination_pays` or
    ``LINEAR_SOLVER = "banded"``, else the dense LU of the whole bordered matrix as before): block elimination — K [y Z] = [r S] with K's band LU, the Schur complement
    G Z (m, m) by dense LU, dmu = (G Z)⁻¹ (G y + c), dq = y - Z dmu, then one step of iterative
    refinement on the whole bordered system with the same factors; the zero-pivot test runs on each
    LU (K's pivots against its largest, the Schur complement's against the size of |G| |Z|). A K
    singular or nearly so (pivot ratio below ``BLOCK_PIVOT_RATIO``) while the bordered matrix is
    regular (the unknowns hold a mode of K) is solved as the whole bordered matrix instead, by dense
    LU or SuperLU (the block elimination would lose accuracy there)."""
    m = 0 if S is None else S.shape[1]
    nf = r.size
    method = _method(dense)
    is_dense = not sp.issparse(K)
    if method == "banded" and m and is_dense and _newton.LINEAR_SOLVER != "banded":
        # (the estimate kept in ``work`` for the path's plan and m: one per path, not per iterate)
        key = (dense.band_plan, m)
        pays = None if work is None else work.get("pays")
        if pays is None or pays[0] is not key[0] or pays[1] != m:
            pays = (key[0], m, block_elimination_pays(key[0], m))
            if work is not None:
                work["pays"] = pays
        if not pays[2]:
            method = "dense"   # (a small dense K: the dense LU of the whole bordered matrix is cheaper)
    scaled = False
    if method == "banded" and m:
        plan = dense.band_plan
        kern = _bk.kernels()
        if kern is not None and (is_dense or (K.format == "csc" and K.nnz == plan.nnz and plan._same_layout(K))):
            # the equilibration and the block elimination in one compiled call (the same steps and
            # tests; round-off of its sequential products): the whole bordered LU only for a K
            # singular or nearly so, with the equilibrated border it returns
            outcome, lo, hi, sol, S, G, c, alpha = kern.block_solve(
                K.reshape(-1) if is_dense else K.data, is_dense, plan.src, plan.dst, plan.perm, plan.identity,
                plan.kl, plan.ku, plan.ldab, np.ascontiguousarray(S, dtype=float),
                np.ascontiguousarray(G, dtype=float), np.ascontiguousarray(r, dtype=float),
                np.ascontiguousarray(c, dtype=float), BLOCK_PIVOT_RATIO)
            if outcome == _bk.SOLVED:
                return sol
            if outcome == _bk.NONFINITE:
                raise _Singular("non-finite tangent")
            if outcome == _bk.SCHUR_SINGULAR:
                raise _Singular(f"zero pivot (min/max pivot {lo / hi if hi else 0.0:.1e})")
            method = "dense" if is_dense else "sparse"
            scaled = True
    if m and not scaled:
        kmax = float(np.abs(K).max()) if is_dense else float(abs(K).max())
        alpha = kmax / np.maximum(np.abs(S).max(axis=0), 1e-300)
        beta = kmax / np.maximum(np.abs(G).max(axis=1), 1e-300)
        S, G, c = S * alpha[None, :], G * beta[:, None], c * beta
    if method == "banded":
        if m == 0:
            return band_factor(K, dense.band_plan, _Singular).solve(r)
        sol = _block_elimination(K, dense.band_plan, S, G, r, c)
        if sol is None:
            method = "dense" if is_dense else "sparse"
    if method == "dense":
        rhs = np.empty(nf + m)
        rhs[:nf] = r
        rhs[nf:] = -c
        if m == 0:
            sol = lu_solve_dense(*lu_dense(K), rhs)
        else:
            # the bordered matrix in LAPACK's (Fortran) layout, allocated once per path and factorised
            # in place (getrf of the same entries: the same factors as lu_dense's copy)
            J = None if work is None else work.get("J")
            if J is None or J.shape[0] != nf + m:
                J = np.empty((nf + m, nf + m), order="F")
                if work is not None:
                    work["J"] = J
            J[:nf, :nf] = K
            J[:nf, nf:] = S
            J[nf:, :nf] = G
            J[nf:, nf:] = 0.0
            sol = lu_solve_dense(*_lu_in_place(J), rhs)
    elif method == "sparse":
        J = K if m == 0 else sp.bmat([[K, sp.csc_matrix(S)], [sp.csc_matrix(G), None]], format="csc")
        try:
            lu = spla.splu(J.tocsc())
        except RuntimeError as exc:
            raise _Singular(str(exc)) from None
        check_pivots(lu.U.diagonal())
        sol = lu.solve(np.concatenate([r, -c]))
    if m:
        sol[nf:] *= alpha
    return sol


#: the block elimination of a bordered band solve needs K well away from singular: below this ratio of
#: its smallest to largest band-LU pivot the whole bordered matrix is factorised instead
BLOCK_PIVOT_RATIO = 1e-9


def _block_elimination(K, plan, S, G, r, c):
    """[dq; dmu] (nf + m,) of the (equilibrated) bordered system by block elimination on K's band LU,
    or None when K is singular or nearly so (pivot ratio <= BLOCK_PIVOT_RATIO: the caller factorises the
    whole bordered matrix). Raises _Singular on a zero pivot of the bordered system (over the pivots
    of K's LU, or of the Schur complement's against |G| |Z|)."""
    try:
        lu = band_factor(K, plan, _Singular)
    except _Singular as exc:
        if "non-finite" in str(exc):
            raise
        return None
    dK = np.abs(lu.diagonal)
    if dK.min() <= BLOCK_PIVOT_RATIO * dK.max():
        return None
    nf, m = r.size, S.shape[1]
    rhs = np.empty((nf, m + 1))
    rhs[:, 0] = r
    rhs[:, 1:] = S
    Y = lu.solve(rhs)
    y, Z = Y[:, 0], Y[:, 1:]
    H = G @ Z
    if not np.isfinite(H).all():
        raise _Singular("non-finite tangent")
    hlu, hpiv = _getrf_plain(H)
    # the Schur complement's pivots against the size of the products they are summed from (H's scale
    # is K⁻¹'s times the border's, no measure of K's pivots): a zero pivot there is a border that does
    # not reach K's range (an unknown that moves nothing the targets measure)
    lo, hi = float(np.abs(hlu.diagonal()).min()), float((np.abs(G) @ np.abs(Z)).max())
    if not lo > 1e-13 * hi:
        raise _Singular(f"zero pivot (min/max pivot {lo / hi if hi else 0.0:.1e})")
    dmu = lu_solve_dense(hlu, hpiv, G @ y + c)
    dq = y - Z @ dmu
    # one step of iterative refinement on the whole bordered system with the same factors: where K is
    # ill-conditioned along the modes the border controls (an activation's jack and its geometric
    # mode), y and Z dmu are large and cancel in dq, and the targets' rows G dq = -c would hold only to
    # eps |y| (1e-9 of a cosine target against the bordered LU's 1e-11)
    res_k = r - K @ dq - S @ dmu
    res_g = -c - G @ dq
    e = lu.solve(res_k)
    f = lu_solve_dense(hlu, hpiv, G @ e - res_g)
    sol = np.empty(nf + m)
    sol[:nf] = dq + (e - Z @ f)
    sol[nf:] = dmu + f
    return sol


def _lu_in_place(J):
    """LU (lu, piv) of a Fortran-ordered square J (its storage overwritten) by getrf, with the tests of
    :func:`.newton.lu_dense`: _Singular on non-finite entries or a pivot below 1e-13 of the largest."""
    # (one sum instead of the elementwise test: NaN or inf make it non-finite; the exact test only then)
    if not math.isfinite(float(J.sum())) and not np.isfinite(J).all():
        raise _Singular("non-finite tangent")
    lu, piv, info = _GETRF(J, overwrite_a=1)
    if info < 0:  # pragma: no cover - an argument error of the wrapper
        raise ValueError(f"illegal value in argument {-info} of getrf")
    check_pivots(lu.diagonal())
    return lu, piv


def _getrf_plain(H):
    """LAPACK getrf of a small dense matrix (m, m), no pivot test: (lu, piv)."""
    lu, piv, info = _GETRF(H)
    if info < 0:  # pragma: no cover - an argument error of the wrapper
        raise ValueError(f"illegal value in argument {-info} of getrf")
    return lu, piv


# ====================================================================== solver
#: the fast path of plain Newton steps (``solve_path``'s ``plain_newton``: the same numbers without the
#: wrappers' dispatch); False runs every step through the general loop (tests compare the two)
PLAIN_NEWTON = True

#: the start of the latest watched dense path: (key, (f_int, scale), K_start, its negative/zero count,
#: its LU) — the load cases of a staged analysis start from one state (see :func:`_watch_start_key`)
_WATCH_START = [None]

#: certify's jump test Δf·Δu skips the log of the frames when no load increment acts on a spin (the same
#: ratio: tests/unit/test_watch_costs.py compares both); False takes it always
SKIP_IDLE_SPINS = True


def _watch_start_key(model, free6, x, F):
    """Key of a watched path's start: its element groups (the objects, when all are frozen dataclasses —
    their data never change in place; anything else: None, nothing kept), the node count, the free DoFs
    and the start state (x, F) as bytes. Equal keys give the same internal forces and tangent."""
    for g in model.groups:
        params = getattr(type(g), "__dataclass_params__", None)
        if params is None or not params.frozen:
            return None
    return (tuple(model.groups), model.n_nodes, free6.tobytes(), x.tobytes(), F.tobytes())


def _held_indices(model, held6, fh):
    """(flat indices into (3, n) of the held translations ``held6[:3]`` (C order), whether there are any,
    node indices of the prescribed frame nodes ``fh`` (n,) bool), kept in the model's cache for these
    arrays (the model's own, read-only: its supports and targets never change)."""
    cache = getattr(model, "_cache", None)
    kept = None if cache is None else cache.get("held_indices")
    if kept is not None and kept[0] is held6 and kept[1] is fh:
        return kept[2]
    # (np.flatnonzero's numbers without its wrappers)
    idx = held6[:3].reshape(-1).nonzero()[0]
    out = (idx, bool(idx.size), fh.reshape(-1).nonzero()[0])
    if cache is not None and not held6.flags.writeable and not fh.flags.writeable:
        cache["held_indices"] = (held6, fh, out)
    return out


def _frozen_groups(model) -> bool:
    """Every element group of ``model`` is a frozen dataclass (its data never change in place; kept in
    the model's cache: its groups never change)."""
    cache = model._cache
    frozen = cache.get("frozen_groups")
    if frozen is None:
        frozen = True
        for g in model.groups:
            params = getattr(type(g), "__dataclass_params__", None)
            if params is None or not params.frozen:
                frozen = False
                break
        cache["frozen_groups"] = frozen
    return frozen


def _same_key(a, b) -> bool:
    return (len(a[0]) == len(b[0]) and all(g is h for g, h in zip(a[0], b[0]))
            and a[1] == b[1] and a[2] == b[2] and a[3] == b[3] and a[4] == b[4])


def _prescribed_frame_nodes(model) -> np.ndarray:
    """(n,) bool: the nodes whose frame the model prescribes (all three rotations held by the user, a
    finite target frame), kept in the model's cache (its supports and targets never change)."""
    cache = getattr(model, "_cache", None)
    fh = None if cache is None else cache.get("prescribed_frame_nodes")
    if fh is None:
        fh = model.frame_held_nodes()
        if fh.any():
            fh = fh & np.all(np.isfinite(model.prescribed_frames), axis=(0, 1))
        if cache is not None:
            fh = fh.view()
            fh.flags.writeable = False
            cache["prescribed_frame_nodes"] = fh
    return fh


def _abs_max(c) -> float:
    """float(np.abs(c).max()) of a short vector c (m,), m >= 1 (the targets' errors at an iterate), in
    scalars (the maximum is exact in any order); a NaN entry: NumPy's number."""
    a = [abs(v) for v in c.tolist()]
    top = max(a)
    for v in a:
        if v != v:
            return float(np.abs(c).max())
    return top


def _held_motion(x_travel, frame_motion, Lc: float) -> bool:
    """:func:`.stability.prescribed_motion` of a path whose held translations travel by ``x_travel``
    (k,) [m] (x_target - x_start at the held translations, in C order) and whose held frames turn by
    ``frame_motion`` (3, k'): the same test on the same differences without the (3, n) temporaries."""
    return bool((np.abs(x_travel) > 1e-12 * max(Lc, 1e-300)).any() or (np.abs(frame_motion) > 1e-12).any())


#: a large first correction of a watched step is accepted when the stiffness along it, D·K D, stays above
#: this fraction of its value at the step's base at the quarter points of the correction
DIRECTIONAL = 0.1


class _SingularStart(Exception):
    pass


def solve_path(path: BorderedPath, x0, frames0, *, tol: float = 1e-9, target_tol: float = 1e-10,
               max_iterations: int = 25, initial_step: float = 1.0, min_step: float = 1.0 / 256,
               max_step: float = 1.0, growth: float = 2.0, easy_iterations: int = 6,
               max_rotation: float = 0.3, line_search: bool = True, branch_guard: bool = True,
               on_step: Callable[[StepInfo], str | None] | None = None, stability: str = "auto",
               critical_rtol: float = 1e-3, levels: Sequence[float] | None = None, extrapolate: bool = True,
               max_translation: float = 5.0, record: Callable | None = None,
               singular_start: str = "halve", record_energy: bool = False,
               predictor: str = "best") -> BorderedResult:
    """Follow ``path`` from t = 0 (state x0 (3, n), frames0 (3, 3, n)) to t = 1.

    tol: relative residual (see :func:`relative_residual`); target_tol: |c - c̄| of every target;
    max_iterations per step; initial_step / min_step / max_step / growth: step control in t;
    easy_iterations: a step converged in at most this many iterations lets the next one grow;
    max_rotation [rad]: cap of the nodal spin increment per iteration (the whole increment is scaled);
    line_search: retry a failed step with Crisfield's line search (as solve_newton) before halving it;
    branch_guard: reject steps whose unknowns jumped (see the module docstring); on_step: hook.
    record_energy: also record the curve length [m] and the strain energy [J] of every iterate in the
        history (``curve_length``, ``strain_energy``: solve_newton's columns; one kernel call more).
    stability: "auto" watches a *load-controlled* path — no unknowns, no parametric groups (jacks,
        shortening), no prescribed motion of held DoFs, loads that change, conservative moments — as
        ``solve_newton`` does (module :mod:`.stability`): the converged state of every step must keep
        the tangent inertia of the path start and pass the branch-jump test, the first Newton correction
        of a step stays in the trust region or keeps a positive stiffness along itself, D·K D >
        ``DIRECTIONAL`` x its value at the base, at the quarter points of its straight segment (else the
        step is halved), and a refused step (or one
        halved below ``min_step``, when the lowest stiffness has nearly vanished) is bisected to
        ``critical_rtol``: the path stops with status 2, ``critical`` set and a message naming the kind
        (limit point / bifurcation) and the load factor t; the stable part is returned. Other paths
        (activation by jacks and targets, prescribed motions) are only reported
        (``negative_eigenvalues`` per converged step). "stop" watches any path without unknowns,
        "report" only records, "off" skips both.
    levels: increasing values of t in (0, 1], the last 1, that steps must land on (solve_newton's load
        steps); each is first tried as one step from the level before (``max_step`` still applies);
        default (1.0,).
    extrapolate: each step starts from the secant extrapolation of the last two converged states.
    predictor: "best" (default) — on a path without unknowns and parametric groups, each step starts
        from the secant extrapolation or from the last converged state (both with the held DoFs at t),
        whichever has the smaller out-of-balance norm (forces, moments / Lc); from the last converged
        state the first Newton correction is the tangent predictor K⁻¹Δp. The secant overshoots where
        the path bends sharply (after a first load step from rest of a stiffening structure: the
        Bathe-Bolourchi bend takes 29 instead of 38 iterations). A heuristic: on a slender rod the
        secant's small axial error gives a large residual that Newton removes at once, so a near-linear
        path may take an iteration more (benchmarks/RESULTS.md, "Newton vs OpenSees"). "secant": always
        the secant (the behaviour before).
    max_translation: cap of the nodal translation increment per iteration [x the mean element length].
    record(x, F) -> dict of scalars: extra history columns, evaluated at every iterate. A ``record`` with
        a list attribute ``states`` declares that it only appends x to that list and returns no columns:
        the compiled loop's iterates are then appended as blocks (k, 3, n) instead (solve_newton's).
    singular_start: "halve" (default: a singular tangent is a failed step, halved like any other) or
        "stop" (a singular tangent at the very first iterate of the path ends it at once, status 2, with
        "mechanism" in the message: solve_newton's report of supports that leave a mechanism).

    Returns a :class:`BorderedResult` (status 0 converged, 2 singular / stopped by the hook / critical
    point, 3 step cut below ``min_step``); on failure the state is that of the last converged step, and
    ``failure`` / ``failed_at`` say why and at which t the last step failed.
    """
    if stability not in ("auto", "stop", "report", "off"):
        raise DesignError(f"stability must be auto, stop, report or off (got {stability!r})", key="stability")
    if predictor not in ("best", "secant"):
        raise DesignError(f"predictor must be best or secant (got {predictor!r})", key="predictor")
    t0 = time.perf_counter()
    model = path.model
    m = path.m
    x_start = np.array(x0, float, copy=True)
    F_start = np.array(frames0, float, copy=True)
    held6 = model.held_dofs()
    free6 = model.free_dofs()   # (read-only, kept by the model: ~held6)
    pat = _Pattern.of(model, free6)   # (kept on the model for its next solves)
    Lc = model.characteristic_length()
    x_target = model.target_positions(x_start)
    fh = _prescribed_frame_nodes(model)
    # the held translations and the prescribed frame nodes as flat / node indices (kept per model: the
    # numbers of the boolean masks' gathers and assignments, in their order, at a fraction of the cost)
    held_t_idx, moves_held, fh_idx = _held_indices(model, held6, fh)
    if fh_idx.size:   # (most paths prescribe no frame: no log of an empty batch, ~20 µs)
        # (kept on the model for the start frames it was taken at, as bytes: a model solved again from
        # the same state; its prescribed frames never change)
        F_fh = F_start.take(fh_idx, axis=2)
        kept = model._cache.get("frame_travel") if hasattr(model, "_cache") else None
        if kept is not None and kept[0] == F_fh.tobytes():
            v_frames, frames_at = kept[1], kept[2]
        else:
            v_frames = rot.logm_so3(np.einsum("ikn,jkn->ijn", model.prescribed_frames[:, :, fh], F_fh))
            v_frames.flags.writeable = False   # (only read: shared with the model's next solves)
            frames_at = {}   # t -> the prescribed frames at t (read-only; impose's, for the next solves too)
            if hasattr(model, "_cache"):
                model._cache["frame_travel"] = (F_fh.tobytes(), v_frames, frames_at)
    else:
        F_fh = None
        v_frames = np.zeros((3, 0))
        frames_at = None
    floor = roundoff_floor(model, x_target)
    mu0 = np.asarray(path.unknowns_start, float).reshape(m)
    mu_guess1 = mu0 if path.unknowns_guess is None else np.asarray(path.unknowns_guess, float).reshape(m)
    # (the FD steps' scales of the unknowns: none without unknowns)
    mu_scale = (np.maximum(np.abs(mu_guess1), 1e-300) if path.unknowns_scale is None and m
                else mu0 if path.unknowns_scale is None else np.asarray(path.unknowns_scale, float))
    if m:
        c0 = np.asarray(path.target_start, float).reshape(m)
        c1 = np.asarray(path.target_end, float).reshape(m)
    else:   # (only target_error reads them, and only with targets)
        c0 = c1 = None
    if path.set_parameters is None:
        def set_par(t, mu):
            pass
    else:
        def set_par(t, mu):
            # (t, μ) kept as the key of the internal forces memo: the parametric groups' state
            par_at[0] = (float(t), tuple((mu if type(mu) is np.ndarray and mu.dtype == np.float64
                                          else np.asarray(mu, float)).tolist()))
            path.set_parameters(t, mu)
    if levels is None:
        marks = [1.0]
    else:
        marks = [float(v) for v in levels]
        if not marks or any(b <= a for a, b in zip([0.0] + marks[:-1], marks)) or abs(marks[-1] - 1.0) > 1e-12:
            raise DesignError("levels must increase in (0, 1] and end at 1", key="levels")
        marks[-1] = 1.0
    # the history: one row (step, load_factor, residual_norm, target_error, line_search_alpha) per iterate,
    # made into columns at the end; ``negative_marks`` (row, count) fills negative_eigenvalues (NaN
    # elsewhere); ``hist`` holds the columns of ``record``
    rows = []
    rows_append = rows.append
    negative_marks = []
    hist = {}
    recording = stability != "off" and pat.nf > 0
    if record_energy:  # solve_newton's columns (formfind's figures): one kernel call more per iterate
        extra_record = record

        def record(x, F):
            out = {"curve_length": model.curve_length(x), "strain_energy": model.strain_energy(x, F)}
            return out if extra_record is None else {**out, **extra_record(x, F)}
    snapshots = []
    hooked = [None, None, None]   # the state the hook saw last: x, F and a copy of F
    snapshot_t = []
    it_total = 0
    # impose_prescribed's numbers with what is constant along the path taken once: the held translations'
    # start and travel, whether frames are prescribed and their start frames
    x_held0 = x_start.take(held_t_idx)                      # (x_start[held6[:3]])
    x_travel = x_target.take(held_t_idx) - x_held0          # ((x_target - x_start)[held6[:3]])
    F_held0 = F_fh   # (F_start[:, :, fh], None without prescribed frames)
    # ---- the stability watch (on the shared helpers of the stability module)
    loads_start = path.loads_start
    dloads = path.loads_end - loads_start                   # load per unit t (6, n)
    dp = pat.reduce(dloads)                                 # ... on the free DoFs
    # (the predicates in the order of their cost, each evaluated only when it can still decide: a
    # path with unknowns or parameters, or with the watch off, pays for none of the array tests; loads
    # that start from zero have no moments to judge)
    watch = (stability == "stop" and m == 0 and pat.nf > 0) or (
        stability == "auto" and m == 0 and path.set_parameters is None and pat.nf > 0
        and np.count_nonzero(dp) > 0   # (np.any(dp != 0.0): NaN counts, -0.0 does not)
        # (stability.prescribed_motion's test on the held translations' travel taken above: the same
        # differences, in the boolean mask's order)
        and not _held_motion(x_travel, v_frames, Lc)
        and (not np.count_nonzero(loads_start[3:]) or stab.conservative_moments(loads_start, free6))
        and (not np.count_nonzero(path.loads_end[3:]) or stab.conservative_moments(path.loads_end, free6)))
    # (the trust region of a watched step's first correction; only the watch's guards use it)
    if watch:   # (np.linalg.norm(np.ptp(x_start, axis=1)): the same numbers without the wrappers)
        box = x_start.max(axis=1) - x_start.min(axis=1)
        extent = math.sqrt(float(box.dot(box))) or Lc
    else:
        extent = Lc
    counts = []
    n_stable = comp_start = K_start = None


    def impose(t, x, F, own=False):
        """(x, F) copies with the held DoFs at the path parameter t (impose_prescribed); ``own``: x, F
        are the caller's new arrays (a predictor's), changed in place instead."""
        if not own:
            x = x.copy()
            F = F.copy()
        if moves_held:
            x.put(held_t_idx, x_held0 + t * x_travel)   # (x[held6[:3]] = ...)
        if F_held0 is not None:
            Ft = frames_at.get(t)
            if Ft is None:
                Ft = rot.rotate_frames(t * v_frames, F_held0)
                Ft.flags.writeable = False
                if len(frames_at) < 16:   # (the levels of a path and its steps' ends: a few values of t)
                    frames_at[t] = Ft
            F[:, :, fh_idx] = Ft
        return x, F

    loads_memo = [None, None]   # the latest t and its loads (new arrays nobody changes in place)

    def load_maxima(p):
        """newton.load_maxima of the loads p (6, n), kept in the model's cache for the bytes of the latest
        loads measured (a model solved again meets the same loads at the same t: the same numbers)."""
        if kept_maxima is None or p.size > 60000:
            return _load_maxima(p)
        key = p.tobytes()
        hit = kept_maxima.get("load_maxima")
        if hit is not None and hit[0] == key:
            return hit[1]
        out = _load_maxima(p)
        kept_maxima["load_maxima"] = (key, out)
        return out

    kept_maxima = getattr(model, "_cache", None)

    def loads_at(t):
        if loads_memo[0] == t:
            return loads_memo[1]
        p = loads_start + t * dloads
        loads_memo[:] = [t, p]
        return p

    no_targets = np.zeros(0)

    def target_error(t, x, F, gradients=False, _targets=tuple(path.targets), _dc=c1 - c0 if m else None,
                     _prog=_target_program(path.targets, model.n_nodes) if m else None):
        """c - c̄(t) (m,) at (x, F); ``gradients``: (that, Gt (nf, m) the targets' gradients or None).
        With the compiled pass (``_prog``): values and gradients in one call, the numbers of the
        targets' ``value`` and of :func:`_target_gradients` at the same state (_dc: the targets'
        travel taken once, the numbers of c1 - c0 at every iterate)."""
        if m == 0:
            return np.zeros(0)
        if _prog is not None and gradients and x.dtype == np.float64 and F.dtype == np.float64:
            v, Gt = _bk.kernels().targets(x, F, *_prog, free_pos, pat.nf)
            return v - (c0 + t * _dc), Gt
        c = np.array([tg.value(x, F) for tg in _targets]) - (c0 + t * _dc)
        return (c, None) if gradients else c

    # the internal forces of the latest measured state: the watch's start and the first iterate of the
    # step from it are the same state under other loads, and the reactions at the end are those of the
    # last converged iterate (a state the same arrays and parameters (t, μ) as measured: the same forces)
    forces_of = [None, None, None, None]   # x, F, (t, μ) of the parameters, (f_int, scale)
    par_at = [None]                        # (t, μ) of the latest set_parameters

    def internal_forces(x, F, compare=False):
        """(f_int (6, n), scale) at (x, F): the memo's when x, F are its arrays (``compare``: or equal
        to them, the first measure of a path) under the same parameters."""
        x0, F0, key0, out = forces_of
        # (``compare``: the same bits — an equal state with a zero of the other sign is measured afresh)
        if out is not None and key0 == par_at[0] and (
                (x0 is x and F0 is F) or (compare and x0.shape == x.shape and F0.shape == F.shape
                                          and x0.tobytes() == x.tobytes() and F0.tobytes() == F.tobytes())):
            return out
        if compare and kept_start is not None:
            # a path's first state as measured by the model's latest path: the same groups (frozen
            # dataclasses, no parameters), the same bits, the same forces
            key = (x.tobytes(), F.tobytes())
            hit = kept_start.get("start_forces")
            if hit is not None and hit[0] == key:
                out = hit[1]
            else:
                out = model.internal_forces(x, F, return_scale=True)
                kept_start["start_forces"] = (key, out)
        else:
            out = model.internal_forces(x, F, return_scale=True)
        forces_of[:] = [x, F, par_at[0], out]
        return out

    # (the model's cache for the forces of a path's first state: only for groups whose data never change)
    kept_start = model._cache if (path.set_parameters is None and hasattr(model, "_cache")
                                  and _frozen_groups(model)) else None

    idx6 = pat.idx6
    free_pos = _free_positions(pat) if m else None   # (the targets' gradients' scatter)

    def measure(x, F, p, load_max=None, compare=False):
        """(relative_residual, r (6, n), r on the free DoFs (nf,), out-of-balance measure [N]); the load
        maxima of a Newton step computed once for its iterates."""
        return _measure_free(model, x, F, p, held6, idx6, Lc, floor,
                             load_maxima(p) if load_max is None else load_max, internal_forces(x, F, compare))

    work = {}   # the bordered matrix, allocated once per path
    start_tangent = []   # (x, F, K, LU) at the start of a watched path (dense): the first iterate's
    tcap = max_translation * Lc   # the translation cap of an iteration [m]
    # the divergence test merit(r) > 1e12 max(merit(r_0), floor) (merit: the 2-norm, moments / Lc) is
    # settled by the max norms num when they can: num <= merit <= sqrt(6 n) num (computed: within a factor
    # 2 either side, where no square under- or overflows); else the merits are taken
    bound6n = 2.0 * math.sqrt(6.0 * model.n_nodes)
    bounds_hold = 1e-60 <= Lc <= 1e60

    def put_record(x, F):
        for k, v in record(x, F).items():
            hist.setdefault(k, []).append(v)

    # a ``record`` with a list ``states`` (solve_newton's without energies) only appends each iterate's
    # positions to it and returns no columns: the compiled loop's iterates go to it as one block (k, 3, n)
    states = getattr(record, "states", None)

    def newton(t, xs, Fs, mu, use_ls=False, cap=max_rotation, guard=None, first_of_path=False, start=None):
        """Newton at t from (xs, Fs, mu). ``guard(it, K, x, F, D) -> str | None`` (watched steps): called
        with each tangent, iterate and increment (6, n); a string ends the step (not converged, that
        failure). ``start``: (x, F, res, r, r_f, num) of (xs, Fs) imposed at t and measured (no
        parameters). Returns (converged, x, F, mu, iterations, residual, failure)."""
        nonlocal it_total
        mu = mu.copy()
        p = loads_at(t)
        p_max = load_maxima(p)
        if start is not None:
            x, F, res, r, rf, num = start
        else:
            x, F = impose(t, xs, Fs)
            set_par(t, mu)
            res, r, rf, num = measure(x, F, p, p_max, compare=first_of_path)
        r0, merit0 = r, None   # (merit0 = max(merit(r0), floor), taken when the bound cannot decide)
        lb0 = max(0.5 * num, floor) if bounds_hold and 1e-60 < num < 1e60 else None
        alpha = 0.0
        last.update(K=None, comp=None, move=0.0, path=0.0)
        # (a start already converged — m = 0 on the fast path, so no target error — returns at the first
        # iterate of the loop below with the fast path's row and record: its set-up is not paid for)
        if (guard is None or guard is leap_guard) and not use_ls and plain[0] is not False \
                and not (res <= tol and 0.0 <= target_tol):
            lean = plain[0] if plain[0] is not None else plain_kernels()
            if lean is not None and F.flags.c_contiguous and x.flags.c_contiguous:
                return plain_newton(lean, t, x, F, mu, res, r, rf, num, p, p_max, cap, first_of_path, lb0, guard)
        for it in range(max_iterations + 1):
            if m:
                # (the targets' gradients at this iterate with their values, when compiled)
                c, Gt = target_error(t, x, F, True)
                cn = _abs_max(c)
            else:
                c, cn = no_targets, 0.0
            rows_append((it_total, t, res, cn, alpha))
            if record is not None:
                put_record(x, F)
            if not math.isfinite(res):
                return False, x, F, mu, it, res, "diverged (non-finite residual)"
            if it and not (lb0 is not None and num < 1e60 and bound6n * num <= 1e12 * lb0):
                if merit0 is None:
                    merit0 = max(_merit(r0, Lc), floor)
                if _merit(r, Lc) > 1e12 * merit0:   # (at it = 0, merit <= merit0)
                    return False, x, F, mu, it, res, "diverged"
            if res <= tol and cn <= target_tol:
                return True, x, F, mu, it, res, ""
            if it == max_iterations:
                break
            lu = None
            if it == 0 and first_of_path and start_tangent and np.array_equal(x, start_tangent[0]) \
                    and np.array_equal(F, start_tangent[1]):
                K, lu = start_tangent[2], start_tangent[3]   # the watch's start: its tangent and LU
            else:
                K = assemble_tangent(model, x, F, pat)
            S = _sensitivity(path, t, mu, x, F, pat, mu_scale) if m else None
            G = (_target_gradients(path.targets, x, F, pat, Lc, free_pos) if Gt is None else Gt.T) if m else None
            try:
                if guard is leap_guard:
                    # a watched step (m = 0): K⁻¹Δp as a second right-hand side, for the certification
                    rhs = np.empty((pat.nf, 2), order="F")   # (LAPACK's layout: no transposed copy)
                    rhs[:, 0] = rf
                    rhs[:, 1] = dp
                    both = _solve_dense_or_sparse(K, rhs, pat) if lu is None else lu_solve_dense(*lu, rhs)
                    sol, last["comp"] = both[:, 0], both[:, 1]
                else:
                    sol = _solve_bordered(K, S, G, rf, c, pat, work)
            except _Singular as exc:
                if first_of_path and it == 0 and not use_ls and singular_start == "stop":
                    raise _SingularStart(f"singular tangent at the start ({exc}): the supports leave a "
                                         "rigid-body mechanism") from None
                return False, x, F, mu, it, res, f"singular tangent ({exc}): a mechanism or a slack cable system"
            # the nodal increment D (6, n), the step factor of the caps and the trial positions in one pass
            finite, D, alpha, dqmax, xn = _nk.increment(sol, idx6, x, cap, tcap)
            if not finite:
                return False, x, F, mu, it, res, "singular tangent (non-finite increment)"
            it_total += 1
            last["K"] = K
            if guard is not None:
                why = guard(it, K, x, F, D)
                if why:
                    return False, x, F, mu, it, res, why
            # Crisfield's line search on s(α) = Δq·r(q + αΔ) (retry mode): accept when |s(α)| <= |s(0)|/2,
            # otherwise regula falsi / bounded extrapolation, at most 4 trials; the last trial is taken
            if use_ls:
                dq = sol[:pat.nf]
                s0 = float(dq @ rf)
                a_lo, s_lo = 0.0, s0
            for trial in range(4 if use_ls else 1):
                if trial:
                    xn = x + alpha * D[:3]
                # (α = 1: the increment as it is, the same numbers as 1.0 x D)
                Fn = rot.rotate_frames(D[3:] if alpha == 1.0 else alpha * D[3:], F)
                # (α = 1: the increment as it is, the same numbers as 1.0 x it)
                mun = (mu + (sol[pat.nf:] if alpha == 1.0 else alpha * sol[pat.nf:])) if m else mu
                set_par(t, mun)
                res_n, r_n, rf_n, num_n = measure(xn, Fn, p, p_max)
                if not use_ls or res_n <= tol or not math.isfinite(res_n) or s0 == 0.0:
                    break
                s_n = float(dq @ rf_n)
                if abs(s_n) <= 0.5 * abs(s0):
                    break
                if s_n < 0.0 or s_n * s_lo < 0:
                    a_new = a_lo + (alpha - a_lo) * s_lo / (s_lo - s_n)
                else:
                    a_new = alpha * min(2.0, s0 / max(s0 - s_n, 1e-30)) if s_n < s0 else 0.5 * alpha
                    a_lo, s_lo = alpha, s_n
                a_new = float(np.clip(a_new, 0.1 * alpha, max(alpha, 1.0)))
                if abs(a_new - alpha) < 0.05 * alpha:
                    break
                alpha = a_new
            x, F, mu, res, r, rf, num = xn, Fn, mun, res_n, r_n, rf_n, num_n
            last["move"] = alpha * dqmax
            last["path"] += last["move"]
        return False, x, F, mu, max_iterations, res, (f"no convergence in {max_iterations} iterations "
                                                      f"(relative residual {res:.2e})")

    # ---- the plain Newton iteration without dispatch (the fast path of ``newton``): a path without
    # unknowns, parameters or watch, a dense tangent (dense or band LU), every group with a compiled pass — the
    # compiled passes the general loop reaches through its wrappers (Model.internal_forces,
    # assemble_tangent, lu_dense / lu_solve_dense, _newton_kernel.increment, rotations.rotate_frames),
    # called directly on the same arrays: the same numbers, iterates and history rows
    plain = [False if (not PLAIN_NEWTON or m or path.set_parameters is not None or not pat.dense or pat.nf == 0
                       or model.n_nodes < 2) else None]

    def plain_kernels():
        """(assembly passes, Newton loops, rotation loops, plan, tangent positions, size, held (6, n)) or
        None (and the fast path off for this path): numba missing or off, a banded or sparse solver,
        a group without a compiled pass (a ParametricGroup, a duck-typed group)."""
        ka, kn, kr = _asm.kernels(), _nk.kernels(), _kk.kernels()
        solver = _method(pat)
        if ka is None or kn is None or kr is None or solver not in ("dense", "banded"):
            plain[0] = False
            return None
        plan = model._assembly_plan()
        whole = _pk.kernels()
        # the compiled loop's own factorisation: the dense / band choice by the costs inside the loop
        # (banded.choose_compiled; the pattern's choice, by the Python wrappers' costs, stays for the
        # Python iterations), unless LINEAR_SOLVER asks for one or banded.COMPILED_CHOICE is off
        loop_solver = solver
        if whole is not None and solver == "dense" and _newton.LINEAR_SOLVER == "auto" and banded.COMPILED_CHOICE:
            loop_solver = banded.choose_compiled(pat.band_plan)
        # (kept on the pattern for the model's next solves: the same tuple while every input of it is the
        # same object — the kernels, the solver choices, the model's assembly plan and tangent maps, the
        # held DoFs; the groups' reference arrays are checked by group_data at each step)
        maps = pat.__dict__.get("_assembly_maps")
        key = (ka, kn, kr, whole, solver, loop_solver, plan, maps, held6)
        kept = pat.__dict__.get("_plain_lean")
        if kept is not None and len(kept[0]) == len(key) and all(map(_is, kept[0], key)):
            plain[0] = kept[1]
            return kept[1]
        lean = _plain_lean(ka, kn, kr, whole, solver, loop_solver, plan)
        # (the maps as they are after the build: a new maps object is a new key, built once more)
        pat._plain_lean = ((ka, kn, kr, whole, solver, loop_solver, plan, pat.__dict__.get("_assembly_maps"),
                            held6), lean)
        plain[0] = False if lean is None else lean
        return lean

    def _plain_lean(ka, kn, kr, whole, solver, loop_solver, plan):
        """plain_kernels' tuple (or None) built afresh."""
        if not plan.items or any(w or type(g) not in _asm._KINDS for g, w, *_ in plan.items):
            return None
        maps = pat.__dict__.get("_assembly_maps")
        if maps is None or maps[0] is not plan.topology:
            maps = (plan.topology, plan.topology.tangent_maps(pat.free_idx, pat.nf, pat.dense))
            pat._assembly_maps = maps
        positions, size, layout = maps[1]
        if layout is not None:
            return None
        band = pat.band_plan if solver == "banded" else None
        # the whole loop in one compiled call (``_plain_kernel``), with the band plan's arrays, or None
        if whole is not None:
            # (the band plan's flags / sizes, LOOP_INTS band .. diag_row, and its gather / permutation arrays;
            # the loop's own choice, ``loop_solver``)
            lb = pat.band_plan if loop_solver == "banded" else None
            if lb is None:
                bandargs = ((0, 0, 0, 1, 1, 0), (_pk.NO_I64, _pk.NO_I64, _pk.NO_I64))
            else:
                bandargs = ((1, int(lb.kl), int(lb.ku), int(lb.ldab), int(bool(lb.identity)), int(lb.diag_row)),
                            (np.ascontiguousarray(lb.src, np.int64), np.ascontiguousarray(lb.dst, np.int64),
                             np.ascontiguousarray(lb.perm, np.int64)))
            whole = (whole, bandargs)
        return (ka, kn, kr, plan, positions, size, np.ascontiguousarray(held6), band, whole)

    def plain_newton(lean, t, x, F, mu, res, r, rf, num, p, p_max, cap, first_of_path, lb0, guard):
        """``newton``'s iterations (no guard or the watch's ``leap_guard``, no line search) from the
        measured start (x, F): its returns, rows, memo and ``last`` updates, line by line on the
        compiled passes — the iterations in one call of the compiled loop (``_plain_kernel``, when it
        built) except a watched step's first (the guard's: it acts at iteration 0 only) and the first
        on the watch's start tangent; ``record`` is called for each iterate after the loop, in order."""
        nonlocal it_total
        ka, kn, kr, plan, positions, size, held, band, whole = lean
        if whole is not None and x.flags.writeable and F.flags.writeable:
            data = _pk.group_data(plan, pat._assembly_maps[1][0], _asm._KINDS, _asm.ROD)
            if data is None:   # pragma: no cover - plain_kernels checked the groups
                whole = None
        else:
            whole = None
        def bind():
            # the passes of the iterations run here (bound when the first of them starts)
            passes = _asm.bound_passes(ka, plan, pat._assembly_maps[1][0])
            if passes is None:   # pragma: no cover - plain_kernels checked the groups
                return (lambda x, F, total, peak: _asm.forces(ka, plan, x, F, total, peak),
                        lambda x, F, out: _asm.tangent(ka, plan, x, F, positions, out, _newton._group_tangent))
            return passes

        forces = tangent = None
        nf, n = pat.nf, model.n_nodes
        fLc = float(Lc)
        converged_c = 0.0 <= target_tol
        r0, merit0, alpha = r, None, 0.0
        it = 0
        while True:
            if whole is not None and (it or (guard is None and not (first_of_path and start_tangent))):
                # the iterations from ``it`` in one compiled call (a watched step's first iteration, the
                # only one its guard acts on, and that of the watch's start tangent stay below)
                ns, (band_ints, band_arrays) = whole
                gd, refs = data
                rows_out = np.empty((2, max_iterations + 1 - it))   # (the rows' residuals and α)
                keep = record is not None   # (the iterates kept for ``record``, called after the loop)
                xs = np.empty((max_iterations + 1 - it if keep else 0, 3, n))
                # (the frames only for a ``record`` that reads them: not for one keeping the positions)
                Fs = np.empty((xs.shape[0] if states is None else 0, 3, 3, n))
                x_in, F_in = x, F
                two = guard is not None
                fa = np.array((fLc, floor, p_max[0], p_max[1], tol, 0.0 if lb0 is None else lb0, bound6n, res,
                               alpha, num, cap, tcap, last["path"]), float)
                ia = np.array((converged_c, lb0 is not None, max_iterations, it, res <= tol, size, two)
                              + band_ints + (keep,), np.int64)
                plan.lock.acquire()   # (the rod passes' state memos: one pass at a time per Model)
                try:
                    for ref, args, ws in refs:   # (bound_passes' check of the rod state memo)
                        prev = ref[0]
                        if prev is None or not all(map(_is, args, prev)):
                            ws[-1] = 0.0
                    oi, of, xw, Fw, total, rw, rfw, K_last, comp = _pk.loop(
                        ns, gd, x, F, p, held, idx6, rf, dp if two else _pk.NO_F64, fa, ia, *band_arrays, rows_out,
                        xs, Fs)
                    kind, it_end, n_incr, solved, finite, info = oi.tolist()
                    if n_incr:
                        for ref, args, _ in refs:
                            ref[0] = args
                finally:
                    plan.lock.release()
                sf, sm, num_w, _, alpha_w, move, path_w, lo, hi = of.tolist()
                n_rows = it_end - it + (0 if kind == _pk.HANDOFF else 1)
                res_rows, alpha_rows = rows_out[:, :n_rows].tolist()
                rows.extend(zip(range(it_total, it_total + n_rows), [t] * n_rows, res_rows, [0.0] * n_rows,
                                alpha_rows))
                if keep:   # (record is a function of the iterate: called for each, in order)
                    if states is not None:   # (a record that only keeps the positions: all at once, as one
                        if n_rows:           # block, the first iterate's copy included)
                            states.append(xs[:n_rows])
                    else:
                        for j in range(n_rows):
                            put_record(x_in, F_in) if j == 0 else put_record(xs[j], Fs[j])
                if solved and guard is not None:
                    last["comp"] = comp
                if n_incr:
                    it_total += n_incr
                    x, F, alpha = xw, Fw, alpha_w
                    last["K"] = K_last.reshape(nf, nf)
                    last["move"] = move
                    last["path"] = path_w
                    forces_of[:] = [x, F, par_at[0], (total.reshape(6, n), (sf, sm))]
                    r, rf, num = rw, rfw, num_w
                    res = _newton._relative(num, 1.0, p_max, forces_of[3][1], Lc, floor)
                it = it_end
                if kind == _pk.CONVERGED:
                    return True, x, F, mu, it, res, ""
                if kind == _pk.NONFINITE_RESIDUAL:
                    return False, x, F, mu, it, res, "diverged (non-finite residual)"
                if kind == _pk.NONFINITE_INCREMENT:
                    return False, x, F, mu, it, res, "singular tangent (non-finite increment)"
                if kind == _pk.SINGULAR:
                    if not finite:
                        why = "non-finite tangent"
                    elif not band_ints[0]:   # (the loop's dense LU)
                        why = f"zero pivot (min/max pivot {lo / hi if hi else math.nan:.1e})"
                    else:   # (band_factor's message: NumPy's division)
                        with np.errstate(divide="ignore", invalid="ignore"):
                            why = f"zero pivot (min/max pivot {np.float64(lo) / np.float64(hi):.1e})"
                    if first_of_path and it == 0 and singular_start == "stop":
                        raise _SingularStart(f"singular tangent at the start ({why}): the supports leave a "
                                             "rigid-body mechanism") from None
                    return False, x, F, mu, it, res, f"singular tangent ({why}): a mechanism or a slack cable system"
                if kind == _pk.SOLVE_ERROR:  # pragma: no cover - an argument error of LAPACK
                    raise ValueError(f"illegal value in argument {-info} of a LAPACK solve")
                if kind == _pk.NO_CONVERGENCE:
                    break
                whole = None   # (HANDOFF: the merit test; this step's remaining iterations in Python)
            if forces is None:
                forces, tangent = bind()
            rows_append((it_total, t, res, 0.0, alpha))
            if record is not None:
                put_record(x, F)
            if not math.isfinite(res):
                return False, x, F, mu, it, res, "diverged (non-finite residual)"
            if it and not (lb0 is not None and num < 1e60 and bound6n * num <= 1e12 * lb0):
                if merit0 is None:
                    merit0 = max(_merit(r0, Lc), floor)
                if _merit(r, Lc) > 1e12 * merit0:
                    return False, x, F, mu, it, res, "diverged"
            if res <= tol and converged_c:
                return True, x, F, mu, it, res, ""
            if it == max_iterations:
                break
            if guard is not None:
                # a watched step: K⁻¹Δp as a second right-hand side (LAPACK's layout), for the certification
                rhs = np.empty((nf, 2), order="F")
                rhs[:, 0] = rf
                rhs[:, 1] = dp
            else:
                rhs = rf
            lu = None
            if it == 0 and first_of_path and start_tangent and np.array_equal(x, start_tangent[0]) \
                    and np.array_equal(F, start_tangent[1]):
                K = start_tangent[2]   # the watch's start: its tangent and LU
                sol, why = lu_solve_dense(*start_tangent[3], rhs), ""
            else:
                out = np.zeros(size)
                tangent(x, F, out)
                K = out.reshape(nf, nf)
                if band is None:   # (lu_dense's compiled getrf, lu_solve_dense's getrs)
                    finite, lu, piv, info, singular, lo, hi = kn.lu_factor(K)
                    why = ("non-finite tangent" if not finite else
                           f"zero pivot (min/max pivot {lo / hi if hi else math.nan:.1e})" if singular else "")
                else:              # (_solve_bordered's / _solve's band LU)
                    try:
                        sol = band_factor(K, band, _Singular).solve(rhs)
                        why = ""
                    except _Singular as exc:
                        why = str(exc)
            if why:
                if first_of_path and it == 0 and singular_start == "stop":
                    raise _SingularStart(f"singular tangent at the start ({why}): the supports leave a "
                                         "rigid-body mechanism") from None
                return False, x, F, mu, it, res, f"singular tangent ({why}): a mechanism or a slack cable system"
            if lu is not None:
                sol, info = _GETRS(lu, piv, rhs)
                if info != 0:  # pragma: no cover - an argument error of the wrapper
                    raise ValueError(f"illegal value in argument {-info} of getrs")
            if guard is not None:
                sol, last["comp"] = sol[:, 0], sol[:, 1]
            D = np.empty((6, n))
            xn = np.empty((3, n))
            ok, alpha, dqmax = kn.increment(np.ascontiguousarray(sol), idx6, x, float(cap), float(tcap), D, xn)
            if not ok:
                return False, x, F, mu, it, res, "singular tangent (non-finite increment)"
            it_total += 1
            last["K"] = K
            if guard is not None:
                why = guard(it, K, x, F, D)
                if why:
                    return False, x, F, mu, it, res, why
            Fn = np.empty(F.shape)
            kr.rotate(D[3:] if alpha == 1.0 else alpha * D[3:], F, Fn)
            total = np.zeros(6 * n)
            peak = np.zeros(4)
            forces(xn, Fn, total, peak)
            p0, p1, p2, p3 = peak.tolist()
            f_int = total.reshape(6, n)
            forces_of[:] = [xn, Fn, par_at[0], (f_int, (max(p0, p2), max(p1, p3)))]
            r = np.empty((6, n))
            rf = np.empty(nf)
            num = kn.residual(p, 1.0, f_int, held, idx6, fLc, r, rf)
            res = _newton._relative(num, 1.0, p_max, forces_of[3][1], Lc, floor)
            x, F = xn, Fn
            last["move"] = alpha * dqmax
            last["path"] += last["move"]
            it += 1
        return False, x, F, mu, max_iterations, res, (f"no convergence in {max_iterations} iterations "
                                                      f"(relative residual {res:.2e})")

    def count(K):
        # eigenvalues of K on or left of zero (the symmetric part's inertia when that settles it): the
        # rod element's tangent keeps a skew part at equilibrium (stability.critical_count)
        return stab.critical_count(K)

    last = {"K": None, "comp": None, "move": 0.0, "path": 0.0}   # the latest tangent of a Newton step

    def converged_tangent(x, F):
        """Tangent at a converged state: that of the step's last iterate when its correction was small
        (<= 1e-3 of the step's total: quadratic convergence, the same matrix to ~1e-6 and the same
        inertia away from a critical point), else assembled there."""
        if last["K"] is not None and last["move"] <= 1e-3 * last["path"]:
            return last["K"], True
        return assemble_tangent(model, x, F, pat), False

    def leap_guard(it, K, x, F, D):
        # trust region of the watch: the first correction of a step may not leap over a snap-through
        # onto a far branch (stability module, test iv)
        if it == 0 and stab.leaps(D, extent):
            # a snap-through between the branches has negative stiffness along the leap: D·K D < 0
            # somewhere on the straight segment of the correction; a large correction on a stable
            # path (a flexible structure stiffening under load) keeps D·K D > 0 along it
            dq = pat.reduce(D)
            k0 = float(dq @ (K @ dq))
            for s in (0.25, 0.5, 0.75, 1.0):
                xs = x + s * D[:3]
                Fs = rot.rotate_frames(s * D[3:], F)
                Ks = assemble_tangent(model, xs, Fs, pat)
                ks = float(dq @ (Ks @ dq))
                if not ks > DIRECTIONAL * k0:
                    return "the first Newton correction is too large to certify the step (halved)"
        return None

    def strict_guard(it, K, x, F, D):
        # bisection steps are small and start on the stable side: an iterate past the stable region
        # means the target lies beyond the critical point
        if count(K) != n_stable:
            return "an iterate left the stable region (refused)"
        if it == 0 and stab.leaps(D, extent):
            return "the first Newton correction is too large to certify the step (halved)"
        return None

    def certify(t_from, comp_from, t, x, F):
        """Judge a converged watched step from t_from: (reason it is refused or "", K⁻¹Δp at (x, F))."""
        K, reused = converged_tangent(x, F)
        n_end = count(K)
        try:
            comp = last["comp"] if reused and last["comp"] is not None else \
                _solve_bordered(K, None, None, dp, np.zeros(0), pat)
        except _Singular:
            return f"the tangent at t = {t:.5g} is singular", None
        if n_end != n_stable:
            return (f"the tangent's inertia changed ({n_end} negative/zero eigenvalues, "
                    f"{n_stable} on the stable path)"), comp
        if n_stable == 0 and comp_from is not None:
            if spin_work:
                du = pat.reduce(np.vstack([x - x_done_of[0], rot.logm_so3(np.einsum("ijn,kjn->ikn", F, x_done_of[1]))]))
            else:
                # no load increment on a spin: Δf·Δu takes no rotation, whose entries meet zeros of Δf
                # (finite, converged frames: ±0 terms, the same sum), so the frames' log is not taken
                # (pat.reduce of that (6, n) array with zero spins, gathered from the positions' difference
                # alone: the same entries; the free translations' places taken once per path)
                if not free_translations:
                    sel = idx6 < 3 * model.n_nodes
                    free_translations[:] = [sel, idx6[sel]]
                du = np.zeros(pat.nf)
                du[free_translations[0]] = (x - x_done_of[0]).take(free_translations[1])
            dlam = t - t_from
            ratio = stab.jump_ratio(dlam * dp, du, dlam * comp_from, dlam * comp,
                                    None if comp_start is None else dlam * comp_start)
            if not (-1e-6 < ratio <= stab.JUMP_RATIO):
                return (f"the step jumped to another branch (conjugate displacement {ratio:.3g} times its "
                        "linear prediction)"), comp
        return "", comp

    x_done_of = [x_start, F_start]   # base state of the step being certified
    free_translations = []   # (certify's: which free DoFs are translations, their flat (3, n) indices)
    # the predictor of a step: the secant, or the last converged state when its residual is smaller
    # (paths without unknowns and parameters)
    choose = predictor == "best" and m == 0 and path.set_parameters is None

    def advance(t_from, state_from, t_to):
        """One certified step of the critical-point bisection (no predictor)."""
        xf, Ff, cf = state_from
        for use_ls in (False, True) if line_search else (False,):
            ok, x, F, _, _, _, why = newton(t_to, xf, Ff, mu0, use_ls, min(max_rotation, 1.0) if use_ls
                                            else max_rotation, strict_guard)
            if ok or "refused" in why:
                break
        if not ok:
            return False, None
        x_done_of[:] = [xf, Ff]
        why, comp = certify(t_from, cf, t_to, x, F)
        return (not why), ((x, F, comp) if not why else None)

    if watch:
        # load increments on spins: certify's Δf·Δu takes the rotations
        spin_work = not SKIP_IDLE_SPINS or np.count_nonzero(dloads[3:]) > 0   # (any(): NaN counts, -0.0 not)
        x_i, F_i = impose(0.0, x_start, F_start)
        # the load cases of a staged analysis start from one state on the same element groups: the
        # start's internal forces, tangent, inertia and LU of the latest watched path are reused
        key = _watch_start_key(model, free6, x_i, F_i) if pat.dense else None
        kept = _WATCH_START[0]   # (one read: the slot may be replaced meanwhile by another thread)
        if key is None or kept is None or not _same_key(kept[0], key):
            kept = None
        else:
            forces_of[:] = [x_i, F_i, None, kept[1]]   # (no parameters on a watched path)
        res0 = measure(x_i, F_i, loads_at(0.0))[0]
        if res0 <= max(100.0 * tol, 1e-6):   # the start is on the path: its tangent is the reference
            if kept is not None:
                K_start, n_stable, lu_start = kept[2], kept[3], kept[4]
                comp_start = lu_solve_dense(*lu_start, dp)
                start_tangent[:] = [x_i, F_i, K_start, lu_start]
            else:
                K_start = assemble_tangent(model, x_i, F_i, pat)
                n_stable = count(K_start)
                try:
                    if pat.dense:
                        # (the LU kept: the first iterate of the first step is this state, m = 0 and no
                        # parametric groups on a watched path, so its tangent is K_start)
                        lu_start = lu_dense(K_start, pat)
                        comp_start = lu_solve_dense(*lu_start, dp)
                        start_tangent[:] = [x_i, F_i, K_start, lu_start]
                        if key is not None and forces_of[0] is x_i:
                            _WATCH_START[0] = (key, forces_of[3], K_start, n_stable, lu_start)
                    else:
                        comp_start = _solve_dense_or_sparse(K_start, dp, pat)
                except _SingularN:
                    comp_start = None
    comp_done = comp_start
    critical = None

    t_done, x_done, F_done, mu_done = 0.0, x_start, F_start, mu0
    prev = None
    mark = 0                                   # index of the next level to land on
    retry = []                                 # (levels) the targets of the failed steps, to retry in turn
    climb = False                              # the last step converged
    dt = min(initial_step, max_step, marks[0])
    steps = 0
    res = np.nan
    status, message, failure, t_failed = 0, "", "", np.nan
    while t_done < 1.0 - 1e-14:
        while marks[mark] <= t_done * (1.0 + 1e-14) and mark + 1 < len(marks):
            mark += 1   # (a bisection that moved on may have reached a level)
        t = min(marks[mark], t_done + dt)
        if marks[mark] - t < 1e-12 * max(1.0, dt):
            t = marks[mark]
        while retry and retry[-1] <= t_done * (1.0 + 1e-14):
            retry.pop()
        if retry and climb:   # (levels) after a cut, the steps climb back to the targets that failed
            t = retry[-1]
        start = None
        if prev is not None and extrapolate:
            s = (t - t_done) / (t_done - prev[0])
            xs = x_done + s * (x_done - prev[1])
            w = rot.logm_so3(np.einsum("ijn,kjn->ikn", F_done, prev[2]))
            Fs = rot.rotate_frames(s * w, F_done)
            mu_pred = mu_done + s * (mu_done - prev[3]) if m else mu_done
            if choose:
                # the secant is a poor predictor where the path bends sharply (the second load step of
                # a stiffening cantilever after a first one from rest): it is kept only when its
                # out-of-balance norm is below that of the last converged state (whose first Newton
                # correction is the tangent predictor K⁻¹Δp when only the loads change); the measured
                # start goes to Newton
                pt = loads_at(t)
                pt_max = load_maxima(pt)
                # (the last converged state first: with the held DoFs where they were, it is the memo's
                # state, the last iterate of the step before — its internal forces are not recomputed;
                # not after a hook, which may have changed that state in place)
                last_s = impose(t, x_done, F_done)
                last_m = measure(*last_s, pt, pt_max, compare=on_step is None)
                # (xs, Fs: new arrays, not used after this; in C order, as the copies would be)
                sec = impose(t, xs, Fs, own=xs.flags.c_contiguous and Fs.flags.c_contiguous)
                sec_m = measure(*sec, pt, pt_max)
                if _merit(last_m[1], Lc) < _merit(sec_m[1], Lc):
                    xs, Fs, start = x_done, F_done, last_s + last_m
                else:
                    start = sec + sec_m
        elif prev is not None:
            xs, Fs, mu_pred = x_done, F_done, mu_done
        else:
            xs, Fs = x_done, F_done
            mu_pred = mu0 + t * (mu_guess1 - mu0) if m else mu0   # (newton copies it)
        # plain Newton first; on failure the same step with a line search and a 1 rad spin cap, then
        # the step is halved
        try:
            for use_ls in (False, True) if line_search else (False,):
                ok, x, F, mu, its, res, failure = newton(t, xs, Fs, mu_pred, use_ls,
                                                         min(max_rotation, 1.0) if use_ls else max_rotation,
                                                         leap_guard if watch and n_stable is not None else None,
                                                         first_of_path=steps == 0 and t_done == 0.0,
                                                         start=start)
                if ok or "halved)" in failure:   # (a step outside the trust region is halved at once)
                    break
        except _SingularStart as exc:
            status, message, failure, t_failed = 2, str(exc), str(exc), t
            res = measure(*impose(0.0, x_start, F_start), loads_at(0.0))[0]
            break
        refused = ""
        if ok and watch:
            if n_stable is None:   # a start off equilibrium: the first converged state is the reference
                K_start = assemble_tangent(model, x, F, pat)
                n_stable = count(K_start)
                try:
                    comp = comp_start = _solve_dense_or_sparse(K_start, dp, pat)
                except _SingularN:
                    comp = None
            else:
                x_done_of[:] = [x_done, F_done]
                refused, comp = certify(t_done, comp_done, t, x, F)
            if refused:
                ok = False
                failure = refused
        if ok and branch_guard and m and prev is not None:
            big = np.abs(mu_pred) > 1e-9 * np.abs(mu_pred).max(initial=0.0)
            if np.any(np.abs(mu[big] / mu_pred[big] - 1.0) > 1.0):
                ok, failure = False, "the unknowns jumped to another branch of equilibria"
        if ok:
            climb = True
            prev = (t_done, x_done, F_done, mu_done)
            t_done, x_done, F_done, mu_done = t, x, F, mu
            if watch:
                comp_done = comp
                counts.append(n_stable)
            elif recording:
                counts.append(count(converged_tangent(x, F)[0]))
            if recording:
                negative_marks.append((len(rows) - 1, counts[-1]))
            steps += 1
            snapshots.append((it_total, x.copy()))
            snapshot_t.append(t)
            if its <= easy_iterations:
                dt = min(dt * growth, max_step)
            if t == marks[mark] and mark + 1 < len(marks):
                # a level reached: the next level is first tried in one step (solve_newton's load steps)
                mark += 1
                dt = min(max_step, marks[mark] - t_done)
            if on_step is not None:
                hooked[:] = [x, F, F.copy()]   # (x's copy: the snapshot)
                stop = on_step(StepInfo(t, x, F, mu.copy(), its, model, pat))
                if stop:
                    status, message = 2, str(stop)
                    break
            continue
        t_failed = t
        climb = False
        if levels is not None and not (retry and retry[-1] == t):
            retry.append(t)
        if watch and n_stable is not None and (refused or (0.5 * (t - t_done) < min_step and t_done > 0.0)):
            # bracket and bisect the critical point between t_done and t
            cp, t_r, st = stab.locate_critical_point(advance, t_done, (x_done, F_done, comp_done), t,
                                                     rtol=critical_rtol)
            if cp is None:   # the step was only too large for Newton: go on from t_r without predictor
                (x_done, F_done, comp_done), t_done, prev = st, t_r, None
                continue
            x_done, F_done, comp_done = cp.state
            t_done = cp.lower
            stab.classify_bracket(cp, K_start, assemble_tangent(model, x_done, F_done, pat), dp,
                                  pat.reduce(stab.dof_scale(model.n_nodes, Lc)), rtol=critical_rtol,
                                  negative=n_stable)
            res = measure(x_done, F_done, loads_at(t_done))[0]
            if refused or abs(cp.stiffness_ratio) < stab.NEAR_CRITICAL:
                cp.state = None
                critical = cp
                status, message = 2, stab.critical_message(cp, refused)
                break
        dt = 0.5 * (t - t_done)
        if dt < min_step * (1.0 - 1e-12):
            status = 3
            message = (f"{failure}; step cut below {min_step:g} of the path at t = {t_done:.4g} "
                       "(limit point or mechanism?)")
            break
    set_par(t_done, mu_done)
    if status == 0:
        message = f"converged: relative residual {res:.2e} in {it_total} iterations, {steps} steps"
    lam_loads = loads_at(t_done)
    # (from the memo: the last converged iterate's forces; afresh when a hook saw the state and changed
    # its arrays in place — compared with the copies taken before the hook's last call)
    untouched = on_step is None or (
        hooked[0] is x_done and hooked[1] is F_done and np.array_equal(snapshots[-1][1], x_done)
        and np.array_equal(hooked[2], F_done))
    f_done = internal_forces(x_done, F_done)[0] if untouched else model.internal_forces(x_done, F_done)
    reactions = f_done - lam_loads
    np.putmask(reactions, free6, 0.0)   # (reactions[free6] = 0.0)
    f_done = f_done.view()
    f_done.flags.writeable = False   # (the memo's array: the watch start keeps it)
    tv = np.array([tg.value(x_done, F_done) for tg in path.targets]) if m else np.zeros(0)
    return BorderedResult(x=x_done, frames=F_done, success=status == 0, status=status, message=message,
                          iterations=it_total, history=_history(rows, negative_marks, stability != "off", hist),
                          reactions=reactions, snapshots=snapshots, load_factor=t_done, residual=res,
                          solver="bordered_newton", wall_time=time.perf_counter() - t0, unknowns=mu_done,
                          steps=steps, targets=tv, negative_eigenvalues=np.asarray(counts, int),
                          critical=critical, snapshot_t=np.asarray(snapshot_t),
                          failure="" if status == 0 else failure, failed_at=t_failed, internal_forces=f_done)


_COLUMNS = ("step", "load_factor", "residual_norm", "target_error", "line_search_alpha")


def _history(rows, negative_marks, negative: bool, extra: dict) -> dict:
    """The history columns (arrays, one entry per iterate) of the rows (step, load_factor, residual_norm,
    target_error, line_search_alpha), ``negative_eigenvalues`` (when ``negative``: NaN but at the rows of
    ``negative_marks`` (row, count)) and the ``extra`` columns (lists) of ``record``."""
    n_rows = len(rows)
    if n_rows:
        # (one conversion of the rows, column by column: contiguous columns; the step numbers, ints, are
        # exact in floats and go back to int64, np.asarray's type of a column of ints)
        cols = np.array(list(zip(*rows)), float)
        out = {"step": cols[0].astype(np.int64), "load_factor": cols[1], "residual_norm": cols[2],
               "target_error": cols[3], "line_search_alpha": cols[4]}
    else:
        out = {k: np.asarray([]) for k in _COLUMNS}
    if negative:
        if n_rows:
            neg = np.empty(n_rows)
            neg.fill(np.nan)   # (np.full's numbers)
            for i, c in negative_marks:
                neg[i] = c
        else:
            neg = np.asarray([])
        out["negative_eigenvalues"] = neg
    for k, v in extra.items():
        out[k] = np.asarray(v)
    return out
