"""Figures of ``bendact archgen``: elevation (Figs. 32-37), force polygon (Fig. 31), elasticas (Fig. 28)."""

from __future__ import annotations

import numpy as np

from bendact_cli.mechanics import elastica as el
from bendact_cli.plots.common import new_figure


#: the view around the structure: margin on each side as a fraction of the structure's extent
STRUCTURE_MARGIN = 0.08


def _structure_box(design):
    """(x0, x1, y0, y1) of the rod samples, rod nodes and cable nodes: the structure itself."""
    xs = np.concatenate([design.samples["x"], design.rod_nodes[0], design.cable_nodes[0]])
    ys = np.concatenate([design.samples["y"], design.rod_nodes[1], design.cable_nodes[1]])
    return float(xs.min()), float(xs.max()), float(ys.min()), float(ys.max())


def elevation(design, title: str = "", unit: str = "m"):
    """Rod (elastica sections), cables, deviators and the notional cable lines (Figs. 32-37).

    The view is the structure's box (plus STRUCTURE_MARGIN): the notional elasticas and ideal
    inflexions (construction lines, which reach far beyond the arch) are drawn thin and light and
    clipped at the border, so the structure fills the plot."""
    fig, ax = new_figure(7.5, 3.6, layout="constrained")
    sm = design.samples
    n = design.n_sections
    colors = ["tab:blue", "tab:cyan"]
    for i in range(n):
        m = sm["section"] == i
        ax.plot(sm["x"][m], sm["y"][m], color=colors[i % 2], lw=2.4, solid_capstyle="round", zorder=3,
                label="rod (elastica sections)" if i == 0 else None)
    cn = design.cable_nodes
    ax.plot(cn[0], cn[1], color="tab:red", lw=1.2, marker="o", ms=3, zorder=3, label="cables")
    rn = design.rod_nodes
    for j in range(n - 1):
        kind = "strut" if design.deviator_force[j] < 0 else "tie"
        ax.plot([rn[0, j + 1], cn[0, j + 1]], [rn[1, j + 1], cn[1, j + 1]], color="k", zorder=3,
                lw=1.0, ls="-" if kind == "strut" else "--", label="deviators" if j == 0 else None)
    ax.plot(rn[0], rn[1], "ko", ms=3.5, zorder=4)
    # notional full elasticas (Fig. 26): each section's half-waves between ideal inflexions, whose
    # inflexions lie on the section's cable line -- construction lines, light and behind the structure
    light = dict(alpha=0.45, zorder=1, clip_on=True)
    for i in range(n):
        a0 = np.floor((design.omega_start[i] + np.pi / 2) / np.pi) * np.pi - np.pi / 2
        a1 = np.ceil((design.omega_end[i] - np.pi / 2) / np.pi) * np.pi + np.pi / 2
        w = np.linspace(a0, a1, 200)
        lc = design.critical_length[i]
        xl, yl = el.coordinates(w, design.k[i], lc)
        x0, y0 = el.coordinates(design.omega_start[i], design.k[i], lc)
        c, s_ = np.cos(design.cable_angle[i]), np.sin(design.cable_angle[i])
        gx = rn[0, i] + c * (xl - x0) - s_ * (yl - y0)
        gy = rn[1, i] + s_ * (xl - x0) + c * (yl - y0)
        ax.plot(gx, gy, color="0.6", lw=0.5, ls="--", label="notional elasticas (construction)" if i == 0 else None,
                **light)
        # the ideal inflexions (first and last) and the cable line through them
        ax.plot(gx[[0, -1]], gy[[0, -1]], color="tab:red", lw=0.4, ls=":", **light)
        ax.plot(gx[[0, -1]], gy[[0, -1]], "o", mfc="none", mec="tab:red", ms=3, lw=0.4,
                label="ideal inflexions" if i == 0 else None, **light)
    x0, x1, y0, y1 = _structure_box(design)
    pad = STRUCTURE_MARGIN * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"y [{unit}]")
    ax.set_title(title or f"tied arch, n = {n}: span {design.span:.4g}, rise/span {design.rise_to_span:.4g}")
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", fontsize=7, ncol=5, frameon=False)
    return fig


def _force_text(value: float, unit: str) -> str:
    """A force in kN when the design is physical (``unit`` "N"), else in the model's units."""
    return f"{value / 1e3:.4g} kN" if unit == "N" else f"{value:.4g}"


def force_polygon(design, title: str = "", unit: str = "model units"):
    """Force polygon (Fig. 31): rays T^i d_i from the pole; their tips joined by the deviator forces.

    ``unit``: "N" for a scaled (physical) design, shown in kN; otherwise the forces are in the model's
    units (T0 as given, non-dimensional by default).  Labels are set off the lines: each cable label
    beside its ray (staggered along the rays, which fan out from one point), each deviator label
    outside the polygon."""
    fig, ax = new_figure(5.6, 4.6)
    d = np.stack([np.cos(design.cable_angle), np.sin(design.cable_angle)])
    tips = design.T * d
    shown = "kN" if unit == "N" else unit
    scale = 1e-3 if unit == "N" else 1.0
    tips_s = tips * scale
    n = design.n_sections
    for i in range(n):
        ax.annotate("", xy=tips_s[:, i], xytext=(0, 0),
                    arrowprops=dict(arrowstyle="-|>", color="tab:red", lw=1.0))
        frac = 0.5 + 0.25 * (i / max(n - 1, 1))           # staggered, far out: the rays fan apart
        normal = np.array([-d[1, i], d[0, i]])             # counter-clockwise side of the ray
        ang = design.cable_angle
        others = np.delete(ang, i)
        gap_ccw = np.min(np.mod(others - ang[i], 2 * np.pi), initial=np.pi)
        gap_cw = np.min(np.mod(ang[i] - others, 2 * np.pi), initial=np.pi)
        if gap_cw > gap_ccw:
            normal = -normal                               # the label goes where the rays leave room
        ax.annotate(f"T{i} = {_force_text(design.T[i], unit)}", frac * tips_s[:, i],
                    xytext=tuple(7 * normal), textcoords="offset points", color="tab:red", fontsize=7,
                    # the text extends where its ray moves away from it (left of a rising ray above it)
                    ha="left" if (normal[1] >= 0) == (d[1, i] < 0) else "right",
                    va="bottom" if normal[1] >= 0 else "top")
    for j in range(n - 1):
        a, b = tips_s[:, j], tips_s[:, j + 1]
        ax.plot([a[0], b[0]], [a[1], b[1]], color="k", lw=1.6)
        mid = 0.5 * (a + b)
        out = mid / (np.linalg.norm(mid) or 1.0)          # away from the pole: outside the polygon
        ax.annotate(f"Q{j + 1} = {_force_text(design.Q[j], unit)}", mid, xytext=tuple(8 * out),
                    textcoords="offset points", fontsize=7, ha="left" if out[0] >= 0 else "right",
                    va="center")
    ax.plot(0, 0, "ko", ms=3)
    ax.margins(0.25)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"force x [{shown}]")
    ax.set_ylabel(f"force y [{shown}]")
    ax.set_title(title or "force polygon (cables from the pole, deviators between the rays)")
    fig.tight_layout()
    return fig


def elastica_family(design=None, title: str = ""):
    """Elasticas in non-dimensional coordinates for theta0 = j pi/20, j = 2..18 (Fig. 28);
    the design's sections, if given, drawn on top over their own omega ranges."""
    fig, ax = new_figure(6.4, 4.2)
    om = np.linspace(-np.pi / 2, np.pi / 2, 200)
    for j in range(2, 19):
        k = el.inflexion_parameter(j * np.pi / 20)
        _, xi, eta = el.dimensionless_coordinates(om, k)
        ax.plot(xi, eta, color="0.55", lw=0.7)
        top = np.argmax(eta)
        if j % 2 == 0:
            ax.text(xi[top], eta[top], f"{9 * j}°", fontsize=6, color="0.4", ha="center", va="bottom")
    if design is not None:
        for i in range(design.n_sections):
            w = np.linspace(design.omega_start[i], design.omega_end[i], 100)
            _, xi, eta = el.dimensionless_coordinates(w, design.k[i])
            ax.plot(xi, eta, lw=2.0, label=f"section {i}: k = {design.k[i]:.4f}")
        ax.legend(fontsize=7, frameon=False, loc="upper right")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("ξ = x / lc")
    ax.set_ylabel("η = y / lc")
    ax.set_title(title or "inflexional elasticas, θ0 = jπ/20 (j = 2..18)")
    return fig
