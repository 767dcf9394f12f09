"""Figures of ``bendact verify`` (thesis Figs. 42-44, 46, 65-72)."""

from __future__ import annotations

from bendact_cli.plots.common import new_figure

__all__ = ["activated_shape", "section_forces", "deflected_shapes"]


def _draw_arch(ax, am, x, style, label=None, alpha=1.0):
    rod = am.rod_nodes
    ax.plot(x[0, rod], x[1, rod], style, color="C0", lw=2, label=label, alpha=alpha)
    for r, t in zip(am.deviator_rod_nodes, am.tip_nodes):
        ax.plot(x[0, [r, t]], x[1, [r, t]], color="0.3", lw=1.5, alpha=alpha)
    cn = am.cables.nodes
    for a, b in zip(cn[0], cn[1]):
        ax.plot(x[0, [a, b]], x[1, [a, b]], color="C3", lw=1, alpha=alpha)


def activated_shape(result, title=""):
    """Flat and activated configurations (rod, deviators, cables), cable and deviator forces."""
    am = result.arch
    fig, ax = new_figure(7.0, 3.2)
    flat = result.flat_positions
    if flat is not None:
        _draw_arch(ax, am, flat, "--", "flat", 0.4)
    st = result.activation
    _draw_arch(ax, am, st.x, "-", "activated")
    cn = am.cables.nodes
    for k, (a, b) in enumerate(zip(cn[0], cn[1])):
        m = 0.5 * (st.x[:, a] + st.x[:, b])
        ax.annotate(f"{st.cable_forces[k] / 1e3:.3g} kN", m[:2], fontsize=7, color="C3", ha="center", va="top")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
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


def deflected_shapes(result, scale=None):
    """Vertical deflection along the rod (from the activated state) for every load case (Figs. 65-66)."""
    am = result.arch
    fig, ax = new_figure(7.0, 3.5)
    x0 = result.activation.x
    for name, st in result.cases.items():
        if st.x.shape[1] == x0.shape[1]:
            w = x0[1, am.rod_nodes] - st.x[1, am.rod_nodes]
        else:
            w = x0[1, am.rod_nodes] - st.x[1]
        ax.plot(am.rod_s, w * 1e3, label=name)
    ax.invert_yaxis()
    ax.set_xlabel("s [m]")
    ax.set_ylabel("deflection [mm] (down)")
    ax.legend(fontsize=7)
    ax.set_title("vertical deflections from the activated state")
    return fig
