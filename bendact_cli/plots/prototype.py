"""Figures of ``bendact prototype``: the erection stages in 3D (Fig. 81 a-e) and the deflected shapes
of the load cases with the load positions (app. A, Figs. 114-132)."""

from __future__ import annotations

import numpy as np

from bendact_cli.plots.common import plt, STYLE  # noqa: F401 - Agg backend set there

_COLORS = {"rod": "0.2", "strut": "tab:red", "cable": "tab:blue", "joint": "0.5"}
_SHOWN = ("a", "b", "c_pull", "d", "e")


def _draw(ax, state, scale_x=None):
    x = state.x
    for mname, ms in state.members.items():
        if mname.startswith("virtual"):
            color, lw, ls = "tab:green", 0.8, ":"
        else:
            color, lw, ls = _COLORS.get(ms.kind, "k"), 2.0 if ms.kind == "rod" else 1.0, "-"
        a, b = ms.nodes
        keep = np.ones(a.size, bool)
        if mname.startswith("virtual"):   # far anchors: draw the first 0.3 m only
            d = x[:, b] - x[:, a]
            pts_b = x[:, a] + 0.3 * d / np.linalg.norm(d, axis=0)
        else:
            pts_b = x[:, b]
        for k in np.flatnonzero(keep):
            # plot z (transverse) as depth, x along, y up
            ax.plot([x[0, a[k]], pts_b[0, k]], [x[2, a[k]], pts_b[2, k]], [x[1, a[k]], pts_b[1, k]],
                    color=color, lw=lw, ls=ls)


def erection_stages(fb, res):
    """3D views of the erection stages a-e (Fig. 81)."""
    states = [st for st in res.states if st.name in _SHOWN]
    with plt.rc_context(STYLE):
        fig = plt.figure(figsize=(3.2 * max(len(states), 1), 3.4))
        for i, st in enumerate(states):
            ax = fig.add_subplot(1, len(states), i + 1, projection="3d")
            _draw(ax, st)
            ax.set_title(f"({st.name})")
            ax.set_xlim(0, fb.params.rod_length)
            ax.set_ylim(-1.2, 1.2)
            ax.set_zlim(-0.8, 0.4)
            ax.set_box_aspect((fb.params.rod_length, 2.4, 1.2))
            ax.set_xlabel("x [m]")
            ax.set_ylabel("z [m]")
            ax.view_init(elev=20, azim=-60)
        fig.suptitle("Erection of the footbridge (Fig. 81): rods grey, struts red, cables blue, virtual green")
    return fig


def deflected_shapes(fb, res):
    """Vertical deflections of both rods along x for every load case (from the erected state; the
    sandbag cases from the pallets state), with the loaded joints marked."""
    done = {st.name: st for st in res.states}
    from bendact_cli.design.prototype import ERECTION_STAGES

    cases = [n for n in done if n not in ERECTION_STAGES]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(cases), 1, figsize=(6.4, 1.9 * max(len(cases), 1)), sharex=True, squeeze=False)
        for ax, name in zip(axes[:, 0], cases):
            ref = done["pallets" if name not in ("self_weight", "pallets") and "pallets" in done else "erected"]
            st = done[name]
            for side, ls in (("left", "-"), ("right", "--")):
                r = fb.rod[side]
                ax.plot(st.x[0, r], 1e3 * (st.x[1, r] - ref.x[1, r]), ls, label=f"rod {side}")
            P = st.loads[1] - ref.loads[1]
            loaded = np.flatnonzero(P < -1e-9)
            ax.plot(ref.x[0, loaded], np.zeros(loaded.size), "v", color="tab:orange", ms=5, label="loads")
            ax.set_ylabel("v [mm]")
            ax.set_title(name, fontsize=9)
        axes[0, 0].legend(fontsize=7, ncol=3)
        axes[-1, 0].set_xlabel("x [m]")
        fig.tight_layout()
    return fig


def section_forces(fb, res):
    """Section forces N, My, Mz along both rods after activation (b), after erection (e) and in every
    load case (app. A, Figs. 96-131): one column per quantity, one line per stage / case."""
    from bendact_cli.design.prototype import ERECTION_STAGES, rod_section_forces

    done = {st.name: st for st in res.states}
    names = [n for n in ("b", "e") if n in done] + [n for n in done if n not in ERECTION_STAGES]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), sharex=True)
        for name in names:
            for side, ls in (("left", "-"), ("right", ":")):
                xs, N, My, Mz = rod_section_forces(fb, done[name], side)
                for ax, v in zip(axes, (N, My, Mz)):
                    ax.plot(xs, v / 1e3, ls, label=name if side == "left" else None)
        for ax, q in zip(axes, ("N [kN]", "My [kN m] (vertical plane)", "Mz [kN m] (lateral)")):
            ax.set_title(q, fontsize=9)
            ax.set_xlabel("x [m]")
        axes[0].legend(fontsize=7)
        fig.suptitle("Rod section forces (left rod solid, right rod dotted): app. A")
        fig.tight_layout()
    return fig


# app. A's member-force panels, by member role (the rods' section forces are in section_forces)
AXIAL_PANELS = (("deviator", "Deviators (Figs. 96, 100, 110, 116, 122, 128)"),
                ("cable", "Main cables (Figs. 99, 103, 113, 119, 125, 131)"),
                ("strut", "Struts, links and braces (Figs. 104-108)"),
                ("diagonal", "Diagonal cables"))
AXIAL_STAGES = ("b", "c", "d", "e")


def member_axial_forces(fb, res):
    """Axial forces N [kN] (tension +) of the deviators, main cables, struts / links / braces and
    diagonal cables after the erection stages b, c, d, e and in every load case (app. A's member
    force diagrams as grouped bars): one panel per member role, one bar per element (labelled
    ``member[element]`` as in stages.csv) and per stage / case (legend); a member not yet built at a
    stage has no bar there. Roles from :func:`bendact_cli.design.fabrication.member_role`."""
    from bendact_cli.design.fabrication import member_role, real_members
    from bendact_cli.design.prototype import ERECTION_STAGES

    done = {st.name: st for st in res.states}
    names = [n for n in AXIAL_STAGES if n in done] + [n for n in done if n not in ERECTION_STAGES]
    last = done[names[-1]] if names else res.states[-1]
    # the elements of each role, from the most complete state shown
    elems = {role: [] for role, _ in AXIAL_PANELS}
    for m in real_members(last):
        role = member_role(m.name, m.kind)
        role = "strut" if role == "brace" else role
        if role in elems:
            elems[role] += [(m.name, k) for k in range(m.n_elements)]
    panels = [(role, title) for role, title in AXIAL_PANELS if elems[role]]
    colors = plt.get_cmap("tab10")
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(panels), 1, figsize=(12, 2.6 * max(len(panels), 1)), squeeze=False)
        for ax, (role, title) in zip(axes[:, 0], panels):
            items = elems[role]
            pos = np.arange(len(items))
            w = 0.8 / max(len(names), 1)
            for i, name in enumerate(names):
                st = done[name]
                f = np.array([st.members[m].axial_force[k] if m in st.members else np.nan for m, k in items])
                ok = np.isfinite(f)
                ax.bar(pos[ok] + (i - 0.5 * (len(names) - 1)) * w, f[ok] / 1e3, width=w, color=colors(i % 10),
                       label=name)
            ax.axhline(0.0, color="0.3", lw=0.6)
            ax.set_xticks(pos, [f"{m}[{k}]" for m, k in items], rotation=90, fontsize=6)
            ax.set_ylabel("N [kN]")
            ax.set_title(title, fontsize=9)
        axes[0, 0].legend(fontsize=7, ncol=min(len(names), 9), loc="upper left", bbox_to_anchor=(0.0, 1.35))
        fig.suptitle("Member axial forces per erection stage and load case (tension +): app. A", y=1.0)
        fig.tight_layout()
    return fig
