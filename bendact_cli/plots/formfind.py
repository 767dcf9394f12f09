"""Figures of ``bendact formfind`` (thesis ch. 3).

Each function takes the :class:`~bendact_cli.design.formfind.FormfindResult` (duck-typed: only
its arrays are read) and returns a matplotlib figure titled with what it shows.
:func:`all_figures` returns ``{file name: figure}`` for the figures that have content in a run:

=====================  ==========================================================  =====================
figure                 written when                                                thesis figure
=====================  ==========================================================  =====================
geometry               always (a 3D view when the structure is not planar)          16 (3.6.1), 23 (3.6.3)
curvature              always                                                      17 (3.6.1)
bending_moments        always                                                      --
length_history         DR, and the curve length changes (form-finding to a length)  18 (3.6.1)
shapes                 DR with several distinct snapshots                           19 (3.6.1 elastica)
kinetic_energy         DR with a recorded kinetic energy                            21 (3.6.2)
coordinates            a ``reference`` point set is given                           22 (3.6.2)
shear_strains          the thesis shear case, or shear strains > SHEAR_STRAIN_SHOWN  24 (3.6.4)
=====================  ==========================================================  =====================

A file is named after the thesis figure (``fig17_curvature.png``) only when the run is the thesis
case of that figure: the spec's ``title`` names its section ("thesis 3.6.1"), see
:func:`thesis_section`; otherwise it is named by its content (``curvature.png``).  Every length in
every figure is in the spec's ``report_length_unit`` (curvatures in 1/unit, moments in force x unit,
forces in lbf for inch and foot units, N otherwise).
"""

from __future__ import annotations

import re

import numpy as np

from bendact_cli.plots.common import new_figure

_LENGTH_SCALE = {"m": 1.0, "mm": 1e3, "cm": 1e2, "in": 1 / 0.0254, "ft": 1 / 0.3048}
#: force unit shown with each length unit (US units with US forces) and its factor from N
_FORCE_UNIT = {"m": ("N", 1.0), "mm": ("N", 1.0), "cm": ("N", 1.0), "in": ("lbf", 1 / 4.4482216152605),
               "ft": ("lbf", 1 / 4.4482216152605)}

#: thesis section -> {figure kind: thesis figure number} (ch. 3, section 3.6)
THESIS_FIGURES = {
    "3.6.1": {"geometry": 16, "curvature": 17, "length_history": 18, "shapes": 19},
    "3.6.2": {"kinetic_energy": 21, "coordinates": 22},
    "3.6.3": {"geometry": 23},
    "3.6.4": {"shear_strains": 24},
}
#: what each thesis figure shows (for the titles)
THESIS_CAPTIONS = {16: "form-finding of the elastica and the circular beam", 17: "curvatures",
                   18: "evolution of the curve length", 19: "evolution of the form-finding of an elastica",
                   21: "kinetic energies of the Bathe-Bolourchi form-finding",
                   22: "coordinates X-Y-Z, form-finding vs implicit method",
                   23: "rod bent to vertical end tangents, then twisted 30°", 24: "shear deformations"}
#: a shear-strain figure is written without a shear theory when some |Γ| exceeds this [-]
SHEAR_STRAIN_SHOWN = 1e-3


def thesis_section(title: str) -> str | None:
    """The thesis section a spec's title names ("... (thesis 3.6.1)" -> "3.6.1"), or None."""
    m = re.search(r"thesis\s+(3\.6\.\d)", title or "")
    return m.group(1) if m else None


def _title(what: str, fig_no: int | None) -> str:
    return f"{what} (cf. thesis Fig. {fig_no})" if fig_no else what


def _plane_basis(x: np.ndarray):
    """Two in-plane unit vectors of the coordinate plane the points x (3, n) lie in and whether they
    are planar (x-y, x-z or y-z planes); (None, None, False, None) for a 3D point set."""
    ext = np.ptp(x, axis=1)
    big = max(float(ext.max()), 1e-12)
    for k, (i, j) in ((2, (0, 1)), (1, (0, 2)), (0, (1, 2))):
        if ext[k] <= 1e-9 * big:
            e1, e2 = np.eye(3)[i], np.eye(3)[j]
            return e1, e2, True, ("xyz"[i], "xyz"[j])
    return None, None, False, None


def _new_3d(width=6.4, height=5.0):
    import matplotlib.pyplot as plt

    from bendact_cli.plots.common import STYLE

    with plt.rc_context(STYLE):
        fig = plt.figure(figsize=(width, height))
        ax = fig.add_subplot(projection="3d")
    return fig, ax


def _legend(fig, ax) -> None:
    """In-axes legend for 2D views; below the axes for 3D views (where it would hide the structure)."""
    if ax.name == "3d":
        fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=7, frameon=False)
        fig.subplots_adjust(bottom=0.14)
    else:
        ax.legend(fontsize=7)


def _equal_3d(ax, pts: np.ndarray) -> None:
    """Equal scales on the three axes around the points pts (3, n)."""
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    half = 0.5 * float(np.max(hi - lo)) * 1.05 or 1.0
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))


def geometry(result, unit: str = "m", fig_no: int | None = None):
    """Equilibrium geometry: nodes and element chords of every rod, the initial geometry and, where
    defined, the closed-form curve; in the plane of a planar structure, a 3D view (with the a2
    directors) otherwise."""
    sc = _LENGTH_SCALE[unit]
    x = result.x
    x0 = result.snapshots[0][1] if result.snapshots else x
    e1, e2, planar, names = _plane_basis(np.concatenate([x, x0], axis=1))
    what = "Equilibrium geometry" + ("" if planar else " (3D view)")
    if planar:
        fig, ax = new_figure(6.4, 3.8)
        for L in result.layouts:
            xr = x[:, L.nodes]
            ax.plot(xr.T @ e1 * sc, xr.T @ e2 * sc, "o-", ms=3, lw=1.2, label=f"{L.name}: equilibrium")
        for L in result.layouts:
            xr = x0[:, L.nodes]
            ax.plot(xr.T @ e1 * sc, xr.T @ e2 * sc, ":", color="0.6", lw=1,
                    label="initial geometry" if L is result.layouts[0] else None)
        if result.theory is not None:
            c = result.theory["curve"]
            ax.plot(c.T @ e1 * sc, c.T @ e2 * sc, "--", color="k", lw=1, label=f"theory ({result.theory['kind']})")
        ax.set_xlabel(f"{names[0]} [{unit}]")
        ax.set_ylabel(f"{names[1]} [{unit}]")
        ax.set_aspect("equal", adjustable="datalim")
    else:
        fig, ax = _new_3d()
        span = float(np.max(np.ptp(x, axis=1))) * sc * 0.08
        for L in result.layouts:
            xr = x[:, L.nodes] * sc
            ax.plot(xr[0], xr[1], xr[2], "o-", ms=3, lw=1.2, label=f"{L.name}: equilibrium")
            F = result.frames[:, :, L.nodes]
            ax.quiver(xr[0], xr[1], xr[2], F[0, 1] * span, F[1, 1] * span, F[2, 1] * span, color="tab:red",
                      lw=0.8, label="a2 director" if L is result.layouts[0] else None)
        for L in result.layouts:
            xr = x0[:, L.nodes] * sc
            ax.plot(xr[0], xr[1], xr[2], ":", color="0.6", lw=1,
                    label="initial geometry" if L is result.layouts[0] else None)
        _equal_3d(ax, np.concatenate([x, x0], axis=1) * sc)
        ax.set_xlabel(f"x [{unit}]")
        ax.set_ylabel(f"y [{unit}]")
        ax.set_zlabel(f"z [{unit}]")
    _legend(fig, ax)
    ax.set_title(_title(what, fig_no))
    return fig


def curvature(result, unit: str = "m", fig_no: int | None = None):
    """Gauss-point curvatures against arc length, with the closed form where defined."""
    sc = _LENGTH_SCALE[unit]
    el = result.elements
    fig, ax = new_figure(6.4, 3.6)
    for L in result.layouts:
        sel = el["rod"] == L.name
        for comp, mk in (("K2", "o"), ("K3", "s")):
            k = el[comp][sel]
            if np.max(np.abs(k)) > 1e-12 or comp == "K2":
                ax.plot(el["s"][sel] * sc, k / sc, mk, ms=4, label=f"{L.name} {comp} (Gauss points)")
        if np.max(np.abs(el["K1"][sel])) > 1e-12:
            ax.plot(el["s"][sel] * sc, el["K1"][sel] / sc, "^", ms=4, label=f"{L.name} K1 (twist)")
    if result.theory is not None:
        t = result.theory
        ax.plot(t["s"] * sc, t["kappa"] / sc, "-", color="k", lw=1, label=f"theory ({t['kind']})")
    lo, hi = ax.get_ylim()
    ax.set_ylim(min(lo, 0.0), max(hi, 0.0))      # zero in view, as in the thesis figure
    ax.set_xlabel(f"arc length s [{unit}]")
    ax.set_ylabel(f"curvature [1/{unit}]")
    ax.legend(fontsize=7)
    ax.set_title(_title("Curvatures at the Gauss points", fig_no))
    return fig


def bending_moments(result, unit: str = "m"):
    """Bending moments M2, M3 (and the torque T where it is not zero) at the Gauss points along every
    rod: the bending-moment diagram of the equilibrium."""
    sc = _LENGTH_SCALE[unit]
    funit, fsc = _FORCE_UNIT[unit]
    msc = fsc * sc                                 # N m -> force unit x length unit
    el = result.elements
    fig, ax = new_figure(6.4, 3.6)
    for L in result.layouts:
        sel = el["rod"] == L.name
        s = el["s"][sel] * sc
        for comp, ls, what in (("M2", "-", "about a2"), ("M3", "--", "about a3"), ("T", ":", "torque")):
            v = el[comp][sel]
            if comp == "M2" or np.max(np.abs(v)) > 1e-9 * max(np.max(np.abs(el["M2"])), 1e-30):
                ax.plot(s, v * msc, ls, marker="o", ms=3, lw=1.2, label=f"{L.name} {comp} ({what})")
    ax.axhline(0.0, color="0.4", lw=0.6)
    ax.set_xlabel(f"arc length s [{unit}]")
    ax.set_ylabel(f"moment [{funit} {unit}]")
    ax.legend(fontsize=7)
    ax.set_title("Bending moments along the rod (Gauss points)")
    return fig


def length_history(result, unit: str = "m", fig_no: int | None = None):
    """Curve length against the step, with the target length; a linear step axis from 0 (a
    symmetric-log axis for long runs, whose first steps carry the change, without a negative half)."""
    sc = _LENGTH_SCALE[unit]
    h = result.history
    fig, ax = new_figure(6.4, 3.4)
    ax.plot(h["step"], h["curve_length"] * sc, "-", lw=1.2, label="curve length")
    target = result.summary.get("target_length", (None,))[0]
    if target is not None:
        ax.axhline(target * sc, color="k", ls="--", lw=0.8, label=f"target L0 = {target * sc:.5g} {unit}")
    if np.nanmax(h["step"]) > 1000:
        ax.set_xscale("symlog", linthresh=10)      # the length changes in the first steps
    ax.set_xlim(left=0)
    ax.set_xlabel("step" if result.summary.get("solver", ("dr",))[0] == "dr" else "iteration")
    ax.set_ylabel(f"curve length [{unit}]")
    ax.legend(fontsize=7)
    ax.set_title(_title("Curve length during form-finding", fig_no))
    return fig


def _snapshots(result, max_shapes: int):
    snaps = list(result.snapshots)
    final_step = int(result.history["step"][-1]) if len(result.history.get("step", [])) else 0
    if not snaps or snaps[-1][0] != final_step:
        snaps.append((final_step, result.x))
    if len(snaps) > max_shapes:
        idx = np.unique(np.round(np.linspace(0, len(snaps) - 1, max_shapes)).astype(int))
        snaps = [snaps[i] for i in idx]
    return snaps


def shapes(result, unit: str = "m", max_shapes: int = 5, fig_no: int | None = None):
    """Shapes at several steps with their curve lengths; in the plane of a planar run, else 3D."""
    sc = _LENGTH_SCALE[unit]
    snaps = _snapshots(result, max_shapes)
    allx = np.concatenate([s[1] for s in snaps], axis=1)
    e1, e2, planar, names = _plane_basis(allx)
    if planar:
        fig, ax = new_figure(6.4, 3.6)
    else:
        fig, ax = _new_3d()
    cmap = __import__("matplotlib").colormaps["viridis"]
    for k, (step, xs) in enumerate(snaps):
        length = sum(float(np.sum(np.linalg.norm(np.diff(xs[:, L.nodes], axis=1), axis=0))) for L in result.layouts)
        col = cmap(k / max(len(snaps) - 1, 1))
        for j, L in enumerate(result.layouts):
            xr = xs[:, L.nodes] * sc
            label = f"step {step}; L = {length * sc:.4g} {unit}" if j == 0 else None
            if planar:
                ax.plot(xr.T @ e1, xr.T @ e2, "o-", ms=2, lw=1, color=col, label=label)
            else:
                ax.plot(xr[0], xr[1], xr[2], "o-", ms=2, lw=1, color=col, label=label)
    if planar:
        ax.set_xlabel(f"{names[0]} [{unit}]")
        ax.set_ylabel(f"{names[1]} [{unit}]")
        ax.set_aspect("equal", adjustable="datalim")
    else:
        _equal_3d(ax, allx * sc)
        ax.set_xlabel(f"x [{unit}]")
        ax.set_ylabel(f"y [{unit}]")
        ax.set_zlabel(f"z [{unit}]")
    _legend(fig, ax)
    ax.set_title(_title("Shapes during form-finding", fig_no))
    return fig


def kinetic_energy(result, fig_no: int | None = None):
    """Translational and rotational kinetic energies against the step (log scale)."""
    h = result.history
    fig, ax = new_figure(6.4, 3.4)
    for key, label in (("kinetic_translational", "translational"), ("kinetic_rotational", "rotational")):
        if key in h:
            v = np.where(h[key] > 0, h[key], np.nan)
            ax.semilogy(h["step"], v, lw=1, label=label)
    ax.set_xlim(left=0)
    ax.set_xlabel("step")
    ax.set_ylabel("kinetic energy [J]")
    ax.legend(fontsize=7)
    ax.set_title(_title("Kinetic energies during dynamic relaxation", fig_no))
    return fig


def coordinates(result, reference, unit: str = "m", fig_no: int | None = None):
    """Nodal X, Y, Z against the node number with the reference set ``reference``: dict with
    ``points`` (k, 3) [m] and ``label``."""
    sc = _LENGTH_SCALE[unit]
    fig, ax = new_figure(6.4, 3.6)
    x = result.x
    n = np.arange(x.shape[1])
    colours = ("tab:blue", "tab:orange", "tab:green")
    for i, c in enumerate("XYZ"):
        ax.plot(n, x[i] * sc, "o-", ms=4, lw=1, color=colours[i], label=f"{c} (form-finding)")
    p = np.asarray(reference["points"], float)
    for i, c in enumerate("XYZ"):
        ax.plot(np.arange(len(p)), p[:, i] * sc, "x--", ms=6, lw=0.8, color=colours[i],
                label=f"{c} ({reference.get('label', 'reference')})")
    ax.set_xlabel("node")
    ax.set_ylabel(f"coordinate [{unit}]")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(_title("Nodal coordinates against the reference", fig_no))
    return fig


def shear_strains(result, unit: str = "m", fig_no: int | None = None):
    """Transverse shear strains Γ2, Γ3 at the Gauss points, with the closed form where defined."""
    sc = _LENGTH_SCALE[unit]
    el = result.elements
    fig, ax = new_figure(6.4, 3.4)
    for L in result.layouts:
        sel = el["rod"] == L.name
        g3, g2 = el["Gamma3"][sel], el["Gamma2"][sel]
        top = max(np.max(np.abs(g3)), np.max(np.abs(g2)), 1e-300)
        for g, mk, what in ((g3, "o-", "Γ3 (shear along a3)"), (g2, "s-", "Γ2 (shear along a2)")):
            if np.max(np.abs(g)) > 1e-9 * top:     # a component that vanishes (planar bending) is left out
                ax.plot(el["s"][sel] * sc, g, mk, ms=3, lw=1, label=f"{L.name} {what}")
    t = result.theory
    if t is not None and "shear_strain" in t:
        ax.plot(t["s"] * sc, t["shear_strain"], "-", color="k", lw=1,
                label=f"theory {t['shear_component']} = P sin(θ) / (G AQ)")
    ax.set_xlabel(f"arc length s [{unit}]")
    ax.set_ylabel("shear strain [-]")
    ax.legend(fontsize=7)
    ax.set_title(_title("Transverse shear strains", fig_no))
    return fig


def _name(kind: str, fig_no: int | None) -> str:
    return f"fig{fig_no}_{kind}.png" if fig_no else f"{kind}.png"


def all_figures(result, reference=None, unit: str = "m", title: str = "") -> dict:
    """The figures that have content in this run, keyed by file name (see the module docstring);
    ``title``: the spec's title (it names the thesis section of a thesis case)."""
    section = thesis_section(title)
    numbers = dict(THESIS_FIGURES.get(section, {}))
    if section == "3.6.1" and (result.theory is None or result.theory.get("kind") != "elastica"):
        numbers.pop("shapes", None)                # Fig. 19 is the elastica's
    figs = {}

    def add(kind, make):
        no = numbers.get(kind)
        figs[_name(kind, no)] = make(no)

    add("geometry", lambda no: geometry(result, unit, no))
    add("curvature", lambda no: curvature(result, unit, no))
    figs["bending_moments.png"] = bending_moments(result, unit)
    h = result.history
    solver = result.summary.get("solver", ("",))[0]
    if solver == "dr" and len(h.get("step", [])) > 1 and "curve_length" in h:
        cl = np.asarray(h["curve_length"], float)
        if np.ptp(cl[np.isfinite(cl)]) > 1e-9 * np.nanmax(np.abs(cl)):
            add("length_history", lambda no: length_history(result, unit, no))
    if solver == "dr" and len(_snapshots(result, 5)) > 1:
        add("shapes", lambda no: shapes(result, unit, fig_no=no))
    if "kinetic_translational" in h and np.any(np.asarray(h["kinetic_translational"], float) > 0):
        add("kinetic_energy", lambda no: kinetic_energy(result, no))
    if reference is not None:
        add("coordinates", lambda no: coordinates(result, reference, unit, no))
    el = result.elements
    gmax = float(np.max(np.abs(np.concatenate([el["Gamma2"], el["Gamma3"]])))) if len(el.get("Gamma2", [])) else 0.0
    if "shear_strains" in numbers or gmax > SHEAR_STRAIN_SHOWN:
        add("shear_strains", lambda no: shear_strains(result, unit, no))
    return figs
