"""Figures of the modal and buckling analyses: mode shapes drawn over the structure (no animation)."""

from __future__ import annotations

import numpy as np

from bendact_cli.plots.common import new_figure

__all__ = ["mode_shapes", "buckling_shapes", "draw_structure", "load_paths"]


def _segments(model):
    """(2, m) node pairs of every element of every group, and their group names (m,)."""
    pairs, names = [], []
    for g in model.groups:
        nodes = np.asarray(g.nodes, int)
        pairs.append(nodes)
        names += [g.name] * nodes.shape[1]
    return (np.concatenate(pairs, axis=1) if pairs else np.zeros((2, 0), int)), names


def draw_structure(ax, model, x, axes, color="C0", lw=1.0):
    """Every element of the model as a line between its nodes (one LineCollection), in the view ``axes``."""
    from matplotlib.collections import LineCollection

    pairs, _ = _segments(model)
    a, b = axes
    seg = np.stack([np.stack([x[a, pairs[0]], x[b, pairs[0]]], axis=-1),
                    np.stack([x[a, pairs[1]], x[b, pairs[1]]], axis=-1)], axis=1)     # (m, 2, 2)
    ax.add_collection(LineCollection(seg, colors=color, linewidths=lw))
    ax.autoscale_view()


def _scaled(model, x, u, fraction=0.12):
    """x + u scaled so that the largest displacement of an element node is ``fraction`` of the size of the
    structure drawn (nodes attached to no element, e.g. far anchors of removed cables, do not count)."""
    pairs, _ = _segments(model)
    used = np.unique(pairs) if pairs.size else np.arange(x.shape[1])
    size = float(np.max(np.ptp(x[:, used], axis=1)))
    peak = float(np.max(np.abs(u[:, used])))
    return x + (fraction * size / peak if peak > 0 else 0.0) * u


def mode_shapes(model, x, modes, n: int = 6, span_axis: int = 0, vertical_axis: int = 1):
    """The first ``n`` modes (ModalResult) drawn over the state x (3, n_nodes): grey the structure, colour the
    mode shape scaled to 12 % of the structure's size; title: frequency and label. Elevation (span, vertical)
    view, plan (span, lateral) for lateral modes of a 3D structure."""
    k = min(n, modes.n_modes)
    cols = 2 if k > 1 else 1
    rows = int(np.ceil(k / cols))
    fig, axs = new_figure(7.0, 2.3 * rows, nrows=rows, ncols=cols, squeeze=False)
    lateral_axis = 3 - span_axis - vertical_axis
    three_d = np.ptp(x[lateral_axis]) > 1e-9 * max(float(np.max(np.ptp(x, axis=1))), 1e-300)
    names = "xyz"
    for j in range(rows * cols):
        ax = axs[j // cols][j % cols]
        if j >= k:
            ax.axis("off")
            continue
        lateral = three_d and modes.labels and modes.labels[j] == "lateral"
        axes = (span_axis, lateral_axis if lateral else vertical_axis)
        draw_structure(ax, model, x, axes, color="0.75", lw=1)
        draw_structure(ax, model, _scaled(model, x, modes.shapes[:3, :, j]), axes, color="C0", lw=1.3)
        label = modes.labels[j] if modes.labels else ""
        f = modes.frequency[j]
        ax.set_title(f"mode {j + 1}: {f:.4g} Hz {label}" if np.isfinite(f) else f"mode {j + 1}: unstable (ω² < 0)",
                     fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{names[axes[0]]} [m]")
        ax.set_ylabel(f"{names[axes[1]]} [m]")
    fig.tight_layout()
    return fig


def buckling_shapes(model, states: dict, buckling: dict):
    """First buckling mode of every load case (``buckling`` {case: BucklingResult}, ``states`` {case: state
    with .x}) over the loaded state, with αcr in the title."""
    names = [c for c in buckling if buckling[c].phi.shape[1]]
    k = max(1, len(names))
    cols = 2 if k > 1 else 1
    rows = int(np.ceil(k / cols))
    fig, axs = new_figure(7.0, 2.3 * rows, nrows=rows, ncols=cols, squeeze=False)
    for j in range(rows * cols):
        ax = axs[j // cols][j % cols]
        if j >= len(names):
            ax.axis("off")
            continue
        c = names[j]
        x = states[c].x
        axes = (0, 1)
        draw_structure(ax, model, x, axes, color="0.75", lw=1)
        draw_structure(ax, model, _scaled(model, x, buckling[c].shapes[:3, :, 0]), axes, color="C3", lw=1.3)
        ax.set_title(f"{c}: αcr = {buckling[c].alpha_cr:.4g}", fontsize=8)
        ax.set_aspect("equal")
    fig.tight_layout()
    return fig


def load_paths(paths: dict, stations: dict):
    """Load-displacement curves of the arc-length paths (``paths`` {case: StabilityPath}): load factor
    against the midspan and quarter deflections (positive downward), the limit load factor marked, the
    λ = 1 level dashed; unstable parts of the path (negative eigenvalues beyond the start's) dotted."""
    fig, axs = new_figure(7.0, 3.2, ncols=2, squeeze=False)
    for j, (case, sp) in enumerate(paths.items()):
        lam = sp.path.lam
        neg = np.array([p.negative for p in sp.path.points])
        for ax, station in zip(axs[0], ("midspan", "quarter_left")):
            w = 1e3 * -sp.path.displacement(int(stations[station]), 1)
            stable = neg == neg[0]
            ax.plot(np.where(stable, w, np.nan), np.where(stable, lam, np.nan), color=f"C{j}", lw=1.3,
                    label=f"{case} ({'mode %d, %.3g mm' % (sp.mode, 1e3 * sp.amplitude) if sp.mode else 'perfect'})")
            ax.plot(np.where(~stable, w, np.nan), np.where(~stable, lam, np.nan), color=f"C{j}", lw=1.0, ls=":")
            if sp.kind not in ("limit point", "bifurcation"):
                continue
            k = int(np.argmin(np.abs(lam - sp.limit_load_factor)))
            ax.plot([w[k]], [sp.limit_load_factor], "o", color=f"C{j}", ms=4)
            ax.annotate(f"{sp.limit_load_factor:.3g} ({sp.kind})", (w[k], sp.limit_load_factor), fontsize=7,
                        xytext=(4, -10), textcoords="offset points")
    for ax, station in zip(axs[0], ("midspan", "quarter (left)")):
        ax.axhline(1.0, color="0.5", ls="--", lw=0.8)
        ax.set_xlabel(f"{station} deflection [mm] (down +)")
        ax.set_ylabel("load factor λ [-]")
        ax.grid(alpha=0.3)
    axs[0][0].legend(fontsize=7, loc="best")
    fig.suptitle("load-displacement paths (arc length)", fontsize=9)
    fig.tight_layout()
    return fig
