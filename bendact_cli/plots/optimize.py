"""Figures of ``bendact optimize`` (thesis Figs. 60-64) and the NSGA-II Pareto front."""

from __future__ import annotations

import numpy as np

from bendact_cli.plots.common import new_figure

__all__ = ["population_panels", "fitness_evolution", "utilisation_evolution", "arch_generations", "pareto_panels"]

_LABELS = {"hm": "hm [m]", "hq_over_hm": "hq/hm", "De": "De [m]", "rod_slenderness": "rod slenderness",
           "Di_over_De": "Di/De", "cable_to_rod_slenderness": "cable / rod slenderness"}
# the panels of Fig. 60: (a) deviators, (b) rod section, (c) rod vs cable
_THESIS_PANELS = [("hm", "hq_over_hm"), ("De", "Di_over_De"), ("rod_slenderness", "Di_over_De"),
                  ("De", "cable_to_rod_slenderness"), ("rod_slenderness", "cable_to_rod_slenderness")]


def _pairs(names):
    pairs = []
    for a, b in _THESIS_PANELS:
        if a in names and b in names and not any(b == q and (a in ("De", "rod_slenderness")) and p in
                                                  ("De", "rod_slenderness") for p, q in pairs):
            pairs.append((a, b))
    if not pairs:
        pairs = [(names[i], names[i + 1]) for i in range(0, max(len(names) - 1, 1), 2)] if len(names) > 1 else []
    return pairs[:3] or [(names[0], names[0])]


def population_panels(names, genomes, best=None, title=""):
    """Scatter panels of gene pairs (Fig. 60 a-c / Fig. 61); ``best`` index drawn in red."""
    genomes = np.asarray(genomes, float)
    pairs = _pairs(list(names))
    fig, axes = new_figure(3.3 * len(pairs), 3.2, 1, len(pairs), squeeze=False)
    for ax, (a, b) in zip(axes[0], pairs):
        i, j = names.index(a), names.index(b)
        ax.scatter(genomes[:, i], genomes[:, j], s=14, color="C0", alpha=0.7, label="population")
        if best is not None:
            ax.scatter(genomes[best, i], genomes[best, j], s=40, color="red", zorder=3, label="best")
        ax.set_xlabel(_LABELS.get(a, a))
        ax.set_ylabel(_LABELS.get(b, b))
    if best is not None:
        axes[0][0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fitness_evolution(records):
    """Best and mean fitness of the analysed individuals per generation (Fig. 62)."""
    gens = np.arange(1, len(records) + 1)
    fit = [np.array([r["fitness"] for r in recs]) for recs in records]
    best = np.minimum.accumulate([f.min() for f in fit])
    ok = [np.array([r["status"] == "ok" for r in recs]) for recs in records]
    mean = [f[m].mean() if m.any() else np.nan for f, m in zip(fit, ok)]
    fig, ax = new_figure(6.4, 3.6)
    ax.plot(gens, best, "-", color="C3", label="best")
    ax.plot(gens, mean, "-", color="C0", alpha=0.6, label="mean of the analysed designs")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    ax.set_yscale("log")
    ax.legend()
    ax.set_title("evolution of the fitness (Fig. 62)")
    return fig


def utilisation_evolution(records):
    """Rod and cable utilisations of the best individual of each generation after activation (FF) and at
    ULS (Fig. 63)."""
    gens = np.arange(1, len(records) + 1)
    rows = []
    for recs in records:
        i = int(np.argmin([r["fitness"] for r in recs]))
        rows.append(recs[i])
    fig, ax = new_figure(6.4, 3.6)
    for key, label, style in (("rod_activation", "rod FF", "-"), ("cable_activation_min", "cable FF", "--"),
                              ("rod_uls", "rod ULS", "-"), ("cable_uls", "cable ULS", "--")):
        ax.plot(gens, [r.get(key, np.nan) for r in rows], style, label=label)
    ax.set_xlabel("generation")
    ax.set_ylabel("utilisation ratio")
    ax.legend(fontsize=8)
    ax.set_title("utilisations of the best design after activation (FF) and at ULS (Fig. 63)")
    return fig


def arch_generations(shapes):
    """The activated arch of the best design at chosen generations (Fig. 64): [(generation, fitness,
    TiedArchResult)]."""
    n = len(shapes)
    fig, axes = new_figure(6.4, 1.9 * n, n, 1, squeeze=False, sharex=True)
    for ax, (g, f, res) in zip(axes[:, 0], shapes):
        am, x = res.arch, res.activation.x
        rod = am.rod_nodes
        ax.plot(x[0, rod], x[1, rod], color="C0", lw=2)
        for r, t in zip(am.deviator_rod_nodes, am.tip_nodes):
            ax.plot(x[0, [r, t]], x[1, [r, t]], color="0.3", lw=1.5)
        cn = am.cables.nodes
        for a, b in zip(cn[0], cn[1]):
            ax.plot(x[0, [a, b]], x[1, [a, b]], color="C3", lw=1)
        ax.set_aspect("equal")
        ax.set_title(f"generation {g}: fitness {f:.4g}, f/a = {res.activation.rise_to_span:.3g}", fontsize=8)
    axes[-1, 0].set_xlabel("x [m]")
    fig.tight_layout()
    return fig


def pareto_panels(F, feasible, front, weighted):
    """Pairwise panels of the objectives (weight / W_max, max deflection / limit, rod activation
    utilisation) of the last population: feasible designs, the non-dominated front and the design of
    the best weighted fitness (eq. 100)."""
    names = ["weight / W_max", "max SLS deflection / limit", "rod activation utilisation"]
    pairs = [(0, 1), (0, 2), (1, 2)]
    fig, axes = new_figure(10.0, 3.3, 1, 3, squeeze=False)
    F = np.asarray(F, float)
    for ax, (i, j) in zip(axes[0], pairs):
        if feasible.size:
            ax.scatter(F[feasible, i], F[feasible, j], s=10, color="0.6", label="feasible")
        if front.size:
            ax.scatter(F[front, i], F[front, j], s=18, color="C0", label="non-dominated")
        ax.scatter(F[weighted, i], F[weighted, j], marker="*", s=120, color="red", zorder=3,
                   label="best weighted fitness")
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
    axes[0][0].legend(fontsize=7)
    fig.suptitle("NSGA-II: last population")
    fig.tight_layout()
    return fig
