"""Figures of ``bendact formfind``, named after the thesis figures they mirror (ch. 3).

Each function takes the :class:`~bendact_cli.design.formfind.FormfindResult` (duck-typed: only
its arrays are read) and returns a matplotlib figure; :func:`all_figures` returns
``{file name: figure}`` for the figures that apply to a run.
"""

from __future__ import annotations

import numpy as np

from bendact_cli.plots.common import new_figure

_LENGTH_SCALE = {"m": 1.0, "mm": 1e3, "cm": 1e2, "in": 1 / 0.0254, "ft": 1 / 0.3048}


def _plane_basis(x: np.ndarray):
    """Two in-plane unit vectors of the best-fit plane of the points x (3, n) and whether the
    points are planar; global x-y when the points lie in a z = const plane."""
    if np.ptp(x[2]) <= 1e-9 * max(np.ptp(x[0]), np.ptp(x[1]), 1e-12):
        return np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), True, ("x", "y")
    if np.ptp(x[1]) <= 1e-9 * max(np.ptp(x[0]), np.ptp(x[2]), 1e-12):
        return np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), True, ("x", "z")
    return None, None, False, None


def fig16_geometry(result, unit: str = "m"):
    """Equilibrium geometry (thesis Fig. 16): nodes, element chords and, where defined, the
    closed-form curve; a 3D view for non-planar results."""
    sc = _LENGTH_SCALE[unit]
    x = result.x
    e1, e2, planar, names = _plane_basis(np.concatenate([result.x, result.snapshots[0][1]], axis=1))
    if planar:
        fig, ax = new_figure(6.4, 3.6)
        for L in result.layouts:
            xr = x[:, L.nodes]
            ax.plot(xr.T @ e1 * sc, xr.T @ e2 * sc, "o-", ms=3, lw=1.2, label=f"{L.name}: form-finding")
        x0 = result.snapshots[0][1]
        for L in result.layouts:
            xr = x0[:, L.nodes]
            ax.plot(xr.T @ e1 * sc, xr.T @ e2 * sc, ":", color="0.6", lw=1, label="initial" if L is result.layouts[0] else None)
        if result.theory is not None:
            c = result.theory["curve"]
            ax.plot(c.T @ e1 * sc, c.T @ e2 * sc, "--", color="k", lw=1, label=f"theory ({result.theory['kind']})")
        ax.set_xlabel(f"{names[0]} [{unit}]")
        ax.set_ylabel(f"{names[1]} [{unit}]")
        ax.set_aspect("equal", adjustable="datalim")
    else:
        import matplotlib.pyplot as plt

        from bendact_cli.plots.common import STYLE

        with plt.rc_context(STYLE):
            fig = plt.figure(figsize=(6.4, 4.8))
            ax = fig.add_subplot(projection="3d")
        for L in result.layouts:
            xr = x[:, L.nodes] * sc
            ax.plot(xr[0], xr[1], xr[2], "o-", ms=3, lw=1.2, label=f"{L.name}: form-finding")
            F = result.frames[:, :, L.nodes]
            span = float(np.max(np.ptp(x, axis=1))) * sc * 0.08
            ax.quiver(xr[0], xr[1], xr[2], F[0, 1] * span, F[1, 1] * span, F[2, 1] * span, color="tab:red",
                      lw=0.8, label="a2 director" if L is result.layouts[0] else None)
        lo, hi = x.min(axis=1) * sc, x.max(axis=1) * sc
        half = 0.5 * float(np.max(hi - lo)) * 1.05
        mid = 0.5 * (lo + hi)
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel(f"x [{unit}]")
        ax.set_ylabel(f"y [{unit}]")
        ax.set_zlabel(f"z [{unit}]")
    ax.legend(fontsize=7)
    ax.set_title("Equilibrium geometry (cf. thesis Fig. 16)")
    return fig


def fig17_curvature(result):
    """Gauss-point curvatures against arc length, with the closed form where defined (Fig. 17)."""
    el = result.elements
    fig, ax = new_figure(6.4, 3.6)
    for L in result.layouts:
        sel = el["rod"] == L.name
        for comp, mk in (("K2", "o"), ("K3", "s")):
            k = el[comp][sel]
            if np.max(np.abs(k)) > 1e-12 or comp == "K2":
                ax.plot(el["s"][sel], k, mk, ms=4, label=f"{L.name} {comp} (Gauss points)")
        if np.max(np.abs(el["K1"][sel])) > 1e-12:
            ax.plot(el["s"][sel], el["K1"][sel], "^", ms=4, label=f"{L.name} K1 (twist)")
    if result.theory is not None:
        t = result.theory
        ax.plot(t["s"], t["kappa"], "-", color="k", lw=1, label=f"theory ({t['kind']})")
    lo, hi = ax.get_ylim()
    ax.set_ylim(min(lo, 0.0), max(hi, 0.0))      # zero in view, as in the thesis figure
    ax.set_xlabel("arc length s [m]")
    ax.set_ylabel("curvature [1/m]")
    ax.legend(fontsize=7)
    ax.set_title("Curvatures at the Gauss points (cf. thesis Fig. 17)")
    return fig


def fig18_length_history(result):
    """Curve length against the step (Fig. 18)."""
    h = result.history
    fig, ax = new_figure(6.4, 3.4)
    if "curve_length" in h:
        ax.plot(h["step"], h["curve_length"], "-", lw=1.2, label="curve length")
    target = result.summary.get("target_length", (None,))[0]
    if target is not None:
        ax.axhline(target, color="k", ls="--", lw=0.8, label=f"target L0 = {target:.5g} m")
    if len(h.get("step", [])) and np.nanmax(h["step"]) > 1000:
        ax.set_xscale("symlog", linthresh=10)      # the length grows in the first steps
    ax.set_xlabel("step" if result.summary.get("solver", ("dr",))[0] == "dr" else "iteration")
    ax.set_ylabel("curve length [m]")
    ax.legend(fontsize=7)
    ax.set_title("Curve length during form-finding (cf. thesis Fig. 18)")
    return fig


def fig19_shapes(result, unit: str = "m", max_shapes: int = 5):
    """Shapes at several steps with their curve lengths (Fig. 19)."""
    sc = _LENGTH_SCALE[unit]
    snaps = list(result.snapshots)
    final_step = int(result.history["step"][-1]) if len(result.history.get("step", [])) else 0
    if not snaps or snaps[-1][0] != final_step:
        snaps.append((final_step, result.x))
    if len(snaps) > max_shapes:
        idx = np.unique(np.round(np.linspace(0, len(snaps) - 1, max_shapes)).astype(int))
        snaps = [snaps[i] for i in idx]
    allx = np.concatenate([s[1] for s in snaps], axis=1)
    e1, e2, planar, names = _plane_basis(allx)
    if not planar:
        e1, e2, names = np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), ("x", "y")
    fig, ax = new_figure(6.4, 3.6)
    cmap = __import__("matplotlib").colormaps["viridis"]
    for k, (step, xs) in enumerate(snaps):
        length = sum(float(np.sum(np.linalg.norm(np.diff(xs[:, L.nodes], axis=1), axis=0))) for L in result.layouts)
        col = cmap(k / max(len(snaps) - 1, 1))
        for j, L in enumerate(result.layouts):
            xr = xs[:, L.nodes]
            ax.plot(xr.T @ e1 * sc, xr.T @ e2 * sc, "o-", ms=2, lw=1, color=col,
                    label=f"step {step}; L = {length * sc:.4g} {unit}" if j == 0 else None)
    ax.set_xlabel(f"{names[0]} [{unit}]")
    ax.set_ylabel(f"{names[1]} [{unit}]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7)
    ax.set_title("Form-finding process (cf. thesis Fig. 19)")
    return fig


def fig21_kinetic_energy(result):
    """Translational and rotational kinetic energies against the step (Fig. 21)."""
    h = result.history
    fig, ax = new_figure(6.4, 3.4)
    for key, label in (("kinetic_translational", "translational"), ("kinetic_rotational", "rotational")):
        if key in h:
            v = np.where(h[key] > 0, h[key], np.nan)
            ax.semilogy(h["step"], v, lw=1, label=label)
    ax.set_xlabel("step")
    ax.set_ylabel("kinetic energy [J]")
    ax.legend(fontsize=7)
    ax.set_title("Kinetic energies (cf. thesis Fig. 21)")
    return fig


def fig22_coordinates(result, reference=None, unit: str = "m"):
    """Nodal X, Y, Z against the node number, with an optional reference set (Fig. 22).

    ``reference``: dict with ``points`` (k, 3) [m] and ``label``.
    """
    sc = _LENGTH_SCALE[unit]
    fig, ax = new_figure(6.4, 3.6)
    x = result.x
    n = np.arange(x.shape[1])
    colours = ("tab:blue", "tab:orange", "tab:green")
    for i, c in enumerate("XYZ"):
        ax.plot(n, x[i] * sc, "o-", ms=4, lw=1, color=colours[i], label=f"{c} (form-finding)")
    if reference is not None:
        p = np.asarray(reference["points"], float)
        for i, c in enumerate("XYZ"):
            ax.plot(np.arange(len(p)), p[:, i] * sc, "x--", ms=6, lw=0.8, color=colours[i],
                    label=f"{c} ({reference.get('label', 'reference')})")
    ax.set_xlabel("node")
    ax.set_ylabel(f"coordinate [{unit}]")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("Nodal coordinates (cf. thesis Fig. 22)")
    return fig


def fig24_shear_strains(result):
    """Transverse shear strains Gamma2, Gamma3 at the Gauss points (Fig. 24)."""
    el = result.elements
    fig, ax = new_figure(6.4, 3.4)
    for L in result.layouts:
        sel = el["rod"] == L.name
        ax.plot(el["s"][sel], el["Gamma3"][sel], "o-", ms=3, lw=1, label=f"{L.name} Gamma3 (shear along a3)")
        ax.plot(el["s"][sel], el["Gamma2"][sel], "s-", ms=3, lw=1, label=f"{L.name} Gamma2 (shear along a2)")
    t = result.theory
    if t is not None and "shear_strain" in t:
        ax.plot(t["s"], t["shear_strain"], "-", color="k", lw=1,
                label=f"theory {t['shear_component']} = P sin(theta) / (G AQ)")
    ax.set_xlabel("arc length s [m]")
    ax.set_ylabel("shear strain [-]")
    ax.legend(fontsize=7)
    ax.set_title("Transverse shear strains (cf. thesis Fig. 24)")
    return fig


def all_figures(result, reference=None, unit: str = "m") -> dict:
    """The figures that apply to the run, keyed by file name."""
    figs = {
        "fig16_geometry.png": fig16_geometry(result, unit),
        "fig17_curvature.png": fig17_curvature(result),
        "fig22_coordinates.png": fig22_coordinates(result, reference, unit),
        "fig24_shear_strains.png": fig24_shear_strains(result),
    }
    h = result.history
    if len(h.get("step", [])) and "curve_length" in h:
        figs["fig18_length_history.png"] = fig18_length_history(result)
    if len(result.snapshots) > 1 or result.summary.get("solver", ("",))[0] == "dr":
        figs["fig19_shapes.png"] = fig19_shapes(result, unit)
    if "kinetic_translational" in h and np.any(np.isfinite(h["kinetic_translational"])):
        figs["fig21_kinetic_energy.png"] = fig21_kinetic_energy(result)
    return figs
