"""Figures of ``bendact archgen``: elevation (Figs. 32-37), force polygon (Fig. 31), elasticas (Fig. 28)."""

from __future__ import annotations

import numpy as np

from bendact_cli.mechanics import elastica as el
from bendact_cli.plots.common import new_figure


def elevation(design, title: str = "", unit: str = "m"):
    """Rod (elastica sections), cables, deviators and the notional cable lines (Figs. 32-37)."""
    fig, ax = new_figure(7.5, 3.6)
    sm = design.samples
    n = design.n_sections
    colors = ["tab:blue", "tab:cyan"]
    for i in range(n):
        m = sm["section"] == i
        ax.plot(sm["x"][m], sm["y"][m], color=colors[i % 2], lw=2.4, solid_capstyle="round",
                label="rod (elastica sections)" if i == 0 else None)
    cn = design.cable_nodes
    ax.plot(cn[0], cn[1], color="tab:red", lw=1.2, marker="o", ms=3, label="cables")
    rn = design.rod_nodes
    for j in range(n - 1):
        kind = "strut" if design.deviator_force[j] < 0 else "tie"
        ax.plot([rn[0, j + 1], cn[0, j + 1]], [rn[1, j + 1], cn[1, j + 1]], color="k",
                lw=1.0, ls="-" if kind == "strut" else "--", label="deviators" if j == 0 else None)
    ax.plot(rn[0], rn[1], "ko", ms=3.5)
    # notional full elasticas (Fig. 26): each section's half-waves between ideal inflexions, whose
    # inflexions lie on the section's cable line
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
        ax.plot(gx, gy, color="0.6", lw=0.6, ls="--", zorder=0,
                label="notional elasticas" if i == 0 else None)
        # the ideal inflexions (first and last) and the cable line through them
        ax.plot(gx[[0, -1]], gy[[0, -1]], color="tab:red", lw=0.5, ls=":", alpha=0.8)
        ax.plot(gx[[0, -1]], gy[[0, -1]], "o", mfc="none", mec="tab:red", ms=3,
                label="ideal inflexions" if i == 0 else None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"y [{unit}]")
    ax.set_title(title or f"tied arch, n = {n}: span {design.span:.4g}, rise/span {design.rise_to_span:.4g}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=7, ncol=5, frameon=False)
    return fig


def force_polygon(design, title: str = ""):
    """Force polygon (Fig. 31): rays T^i d_i from the pole; their tips joined by the deviator forces."""
    fig, ax = new_figure(4.8, 4.4)
    d = np.stack([np.cos(design.cable_angle), np.sin(design.cable_angle)])
    tips = design.T * d
    for i in range(design.n_sections):
        ax.annotate("", xy=tips[:, i], xytext=(0, 0),
                    arrowprops=dict(arrowstyle="-|>", color="tab:red", lw=1.0))
        ax.text(*(0.55 * tips[:, i]), f"T{i}={design.T[i]:.4g}", color="tab:red", fontsize=7)
    for j in range(design.n_sections - 1):
        a, b = tips[:, j], tips[:, j + 1]
        ax.plot([a[0], b[0]], [a[1], b[1]], color="k", lw=1.6)
        mid = 0.5 * (a + b)
        ax.text(mid[0], mid[1], f" Q{j + 1}={design.Q[j]:.4g}", fontsize=7)
    ax.plot(0, 0, "ko", ms=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("force x [N]")
    ax.set_ylabel("force y [N]")
    ax.set_title(title or "force polygon (cables from the pole, deviators between the rays)")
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
