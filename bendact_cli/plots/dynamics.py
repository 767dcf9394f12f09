"""Figures of the modal and buckling analyses: mode shapes drawn over the structure (no animation)."""

from __future__ import annotations

import numpy as np

from bendact_cli.plots.common import new_figure

__all__ = ["mode_shapes", "buckling_shapes", "draw_structure"]


def _segments(model):
    """(2, m) node pairs of every element of every group, and their group names (m,)."""
    pairs, names = [], []
    for g in model.groups:
        nodes = np.asarray(g.nodes, int)
        pairs.append(nodes)
        names += [g.name] * nodes.shape[1]
    return (np.concatenate(pairs, axis=1) if pairs else np.zeros((2, 0), int)), names


def _plane_axes(x):
    """The two global axes with the largest extent (the view plane of a planar or near-planar structure)."""
    ext = np.ptp(x, axis=1)
    a, b = np.sort(np.argsort(ext)[-2:])
    return int(a), int(b)


def draw_structure(ax, model, x, axes, **kw):
    pairs, names = _segments(model)
    a, b = axes
    for k in range(pairs.shape[1]):
        i, j = pairs[:, k]
        ax.plot(x[a, [i, j]], x[b, [i, j]], **kw)


def _scaled(x, u, fraction=0.12):
    size = float(np.max(np.ptp(x, axis=1)))
    peak = float(np.max(np.abs(u)))
    return x + (fraction * size / peak if peak > 0 else 0.0) * u


def mode_shapes(model, x, modes, n: int = 6):
    """The first ``n`` modes (ModalResult) drawn over the state x (3, n_nodes): grey the structure, colour the
    mode shape scaled to 12 % of the structure's size; title: frequency and label."""
    k = min(n, modes.n_modes)
    cols = 2 if k > 1 else 1
    rows = int(np.ceil(k / cols))
    fig, axs = new_figure(7.0, 2.3 * rows, nrows=rows, ncols=cols, squeeze=False)
    axes = _plane_axes(x)
    names = "xyz"
    for j in range(rows * cols):
        ax = axs[j // cols][j % cols]
        if j >= k:
            ax.axis("off")
            continue
        draw_structure(ax, model, x, axes, color="0.75", lw=1)
        draw_structure(ax, model, _scaled(x, modes.shapes[:3, :, j]), axes, color="C0", lw=1.3)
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
        axes = _plane_axes(x)
        draw_structure(ax, model, x, axes, color="0.75", lw=1)
        draw_structure(ax, model, _scaled(x, buckling[c].shapes[:3, :, 0]), axes, color="C3", lw=1.3)
        ax.set_title(f"{c}: αcr = {buckling[c].alpha_cr:.4g}", fontsize=8)
        ax.set_aspect("equal")
    fig.tight_layout()
    return fig
