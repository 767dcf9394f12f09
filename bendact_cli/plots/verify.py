"""Figures of ``bendact verify`` (thesis Figs. 42-44, 46, 65-72)."""

from __future__ import annotations

import re

from bendact_cli.plots.common import new_figure

__all__ = ["activated_shape", "section_forces", "deflected_shapes", "sls_case_names"]


#: member styles of the activated state (colour, width) and of the flat state before activation
ROD_STYLE = dict(color="C0", lw=2.2)
DEVIATOR_STYLE = dict(color="0.25", lw=1.5)
CABLE_STYLE = dict(color="C3", lw=1.1)
FLAT_STYLE = dict(color="0.6", lw=1.0, ls=(0, (4, 2)))


def _draw_arch(ax, am, x, styles, labels) -> None:
    """Rod, deviators and cables of the arch at positions x (3, n) [m]; ``styles``/``labels``: one per
    member kind (rod, deviators, cables), each label given once."""
    rod = am.rod_nodes
    ax.plot(x[0, rod], x[1, rod], label=labels[0], **styles[0])
    for j, (r, t) in enumerate(zip(am.deviator_rod_nodes, am.tip_nodes)):
        ax.plot(x[0, [r, t]], x[1, [r, t]], label=labels[1] if j == 0 else None, **styles[1])
    cn = am.cables.nodes
    for j, (a, b) in enumerate(zip(cn[0], cn[1])):
        ax.plot(x[0, [a, b]], x[1, [a, b]], label=labels[2] if j == 0 else None, **styles[2])


def activated_shape(result, title=""):
    """Flat and activated configurations (rod, deviators, cables) with the cable forces; a legend tells
    the members apart (activated: rod blue, deviators dark grey, cables red; the flat configuration
    before activation: light grey dashed, all members)."""
    am = result.arch
    fig, ax = new_figure(7.0, 3.4, layout="constrained")
    flat = result.flat_positions
    if flat is not None:
        _draw_arch(ax, am, flat, [FLAT_STYLE] * 3, ["flat configuration (before activation)", None, None])
    st = result.activation
    _draw_arch(ax, am, st.x, [ROD_STYLE, DEVIATOR_STYLE, CABLE_STYLE],
               ["rod (activated)", "deviators (activated)", "cables (activated), force in kN"])
    cn = am.cables.nodes
    for k, (a, b) in enumerate(zip(cn[0], cn[1])):
        m = 0.5 * (st.x[:, a] + st.x[:, b])
        ax.annotate(f"{st.cable_forces[k] / 1e3:.3g} kN", m[:2], xytext=(0, -4), textcoords="offset points",
                    fontsize=7, color="C3", ha="center", va="top")
    ax.set_aspect("equal", adjustable="datalim")   # the arch fills the width; y range follows
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.legend(*ax.get_legend_handles_labels(), fontsize=7, loc="outside lower center", ncol=2, frameon=False)
    ax.set_title(title or f"activated shape: a = {st.span:.4g} m, f/a = {st.rise_to_span:.4g}, "
                 f"T1/T0 = {result.cable_force_ratio:.4g}")
    return fig


def section_forces(states, title=""):
    """N, V, M along the rod for a list of ArchStates (Figs. 42-44, 67-72). M from the element end values
    (linear inside an element: the peaks at the deviators, as the checks read them); N and V at the Gauss
    points (the element's constant force in its mean frame: at the element ends the frame has turned by
    half the element's rotation, which with the lumped deck load draws an O(h) sawtooth; the end values
    are in rod_forces.csv)."""
    import numpy as np

    fig, axes = new_figure(7.0, 7.0, nrows=3, sharex=True)
    for st in states:
        line = axes[0].plot(st.rod_s, st.N / 1e3, label=st.name)[0]
        axes[1].plot(st.rod_s, st.V / 1e3, color=line.get_color())
        s = np.vstack([st.node_s[:-1], st.node_s[1:]]).T.ravel()  # both ends of every element
        axes[2].plot(s, st.M_ends.T.ravel() / 1e3, color=line.get_color())
    axes[0].set_ylabel("N [kN]")
    axes[1].set_ylabel("V [kN]")
    axes[2].set_ylabel("M [kN m]")
    axes[2].set_xlabel("s [m] (developed rod length)")
    axes[0].legend(fontsize=7)
    axes[0].set_title(title)
    return fig


def _sls_deflection_limit(checks):
    """(SLS case names, deflection limit [m], limit text) from the deflection checks
    (``deflection:<case>:<station>``, limit = reference length / ratio): the cases that are checked
    for deflection are the SLS ones."""
    cases, limit, text = [], None, ""
    for c in checks or ():
        if c.name.startswith("deflection:"):
            case = c.name.split(":")[1]
            if case not in cases:
                cases.append(case)
            limit = c.limit
            m = re.search(r"limit ([^)]*)\)", c.description)
            text = m.group(1).replace("rod_length", "L").replace("span", "a") if m else ""
    return cases, limit, text


def sls_case_names(result, checks=None) -> list[str]:
    """The load cases of ``result`` drawn in the SLS deflection figure (empty: no figure to write)."""
    sls = _sls_deflection_limit(checks)[0] or [n for n in result.cases if n.startswith("sls")]
    return [n for n in sls if n in result.cases]


def deflected_shapes(result, checks=None):
    """Vertical deflection along the rod from the activated state under the SLS load cases (Figs. 65-66),
    positive downward, with the limit of the deflection checks (reference length / ratio, ± since the
    check takes |v|).  ``checks``: the verify checks; the SLS cases are those with a deflection check
    (without checks: the cases whose name starts with 'sls').  ULS cases are not drawn: their larger
    deflections set the scale and are not checked against this limit."""
    am = result.arch
    fig, ax = new_figure(7.0, 3.6)
    x0 = result.activation.x
    _, limit, text = _sls_deflection_limit(checks)
    for name in sls_case_names(result, checks):
        st = result.cases[name]
        if st.x.shape[1] == x0.shape[1]:
            w = x0[1, am.rod_nodes] - st.x[1, am.rod_nodes]
        else:
            w = x0[1, am.rod_nodes] - st.x[1]
        ax.plot(am.rod_s, w * 1e3, label=name.replace("_", " "))
    if limit is not None:
        lab = f"limit {text} = {limit * 1e3:.3g} mm" if text else f"limit {limit * 1e3:.3g} mm"
        ax.axhline(limit * 1e3, color="k", ls="--", lw=0.9, label=lab)
        ax.axhline(-limit * 1e3, color="k", ls="--", lw=0.9)
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.invert_yaxis()               # downward deflections drawn downward
    ax.set_xlabel("s [m] (developed rod length)")
    ax.set_ylabel("v [mm] (positive downward)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("SLS vertical deflections from the activated state")
    fig.tight_layout()
    return fig
