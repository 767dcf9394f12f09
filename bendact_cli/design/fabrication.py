"""Fabrication data of the ch. 7 footbridge (thesis 7.4), read from a converged stage state of
:mod:`bendact_cli.design.prototype` (normally ``erected``). Pure: no files, no printing.

* :func:`joint_angles` — the angle between every pair of members meeting at a joint (rod tangent vs
  deviator, deviator vs cable, strut vs rod, ...), in degrees;
* :func:`joint_schedule` — the custom steel joints (every node where a strut or a cable ends), their
  level (on the rod / at cable level), the members they connect and an assumed mass each;
* :func:`cut_length_check` — every member's unstressed cut length recomputed independently of the
  engine's stored rest lengths, from the installed geometry and the forces only;
* :func:`drawing_data` — what the DXF drawing shows (members by role, sections at the deviators,
  dimensions), for :mod:`bendact_cli.io.dxf`.

Coordinates as in :mod:`bendact_cli.design.prototype`: x along the span, y up, z transverse.
Member labels are ``member[element]`` as in ``stages.csv`` / ``cut_list.csv`` (``deviators_left[1]``);
a rod is one piece, labelled by its name (``rod_left``).
"""

from __future__ import annotations

import numpy as np

from bendact_cli.mechanics.sections import chs

__all__ = ["member_role", "real_members", "joint_angles", "joint_schedule", "cut_length_check",
           "drawing_data", "ROLES"]

# member roles: a layer of the drawing each (deviators are struts, told apart by their function)
ROLES = ("rod", "deviator", "strut", "brace", "cable", "diagonal")


def member_role(name: str, kind: str) -> str:
    """Role of a member set from its name and kind: rod, deviator, strut (horizontal struts, cable
    level links, extra struts), brace, cable (main cables, extra cables) or diagonal."""
    if kind == "rod":
        return "rod"
    if name.startswith("deviators"):
        return "deviator"
    if name in ("braces", "deck_braces", "end_braces"):  # the brace sets of design/prototype.py
        return "brace"
    if name == "diagonals":
        return "diagonal"
    return "strut" if kind == "strut" else "cable"


def real_members(state):
    """The built members of ``state`` (virtual cables and empty sets left out), in structure order."""
    return [m for m in state.structure.members if not m.name.startswith("virtual") and m.n_elements]


def _rod_nodes(fb) -> dict:
    """{node index: (side, position k along the rod)} of both rods."""
    out = {}
    for side in ("left", "right"):
        for k, i in enumerate(np.asarray(fb.rod[side])):
            out[int(i)] = (side, k)
    return out


def _rays(fb, state):
    """Member directions leaving each joint: arrays node (r,), member (r,), element (r,), far label
    (r,), unit direction (3, r). Struts and cables: the chord from the joint to the element's other
    end; rods: one ray per rod at a joint, along the rod's tangent towards the next node (x = L),
    the tangent being the mean of the unit chords of the two adjacent elements (second-order
    accurate on the discrete rod), and at a rod end the end element's chord into the rod."""
    x = state.x
    names = state.structure.node_names
    node, member, element, far, vec = [], [], [], [], []
    joints = set()
    for m in real_members(state):
        if m.kind == "rod":
            continue
        a, b = m.nodes
        k = np.arange(a.size)
        for near, other in ((a, b), (b, a)):
            d = x[:, other] - x[:, near]
            node += list(near)
            member += [m.name] * a.size
            element += list(k)
            far += [names[i] for i in other]
            vec.append(d / np.linalg.norm(d, axis=0))
        joints.update(int(i) for i in np.concatenate([a, b]))
    rods = _rod_nodes(fb)
    on_rod = sorted(j for j in joints if j in rods)
    for j in on_rod:
        side, k = rods[j]
        r = np.asarray(fb.rod[side])
        n = r.size - 1
        chords = []
        if k > 0:
            chords.append(x[:, r[k]] - x[:, r[k - 1]])
        if k < n:
            chords.append(x[:, r[k + 1]] - x[:, r[k]])
        t = sum(c / np.linalg.norm(c) for c in chords)
        t /= np.linalg.norm(t)
        toward = r[k + 1] if k < n else r[k - 1]
        if k == n:
            t = -t                                     # at x = L the rod leaves the joint towards x = 0
        node.append(j), member.append(f"rod_{side}"), element.append(min(k, n - 1))
        far.append(f"{names[toward]} (tangent)")
        vec.append(t[:, None])
    return (np.asarray(node, int), np.asarray(member, object), np.asarray(element, int),
            np.asarray(far, object), np.hstack(vec) if vec else np.zeros((3, 0)))


def joint_angles(fb, state) -> dict:
    """Angles between every pair of members meeting at a joint of ``state``.

    Returns columns {node, level ("rod" | "cable"), member_a, element_a, towards_a, member_b,
    element_b, towards_b, angle_deg}, one row per pair of member directions leaving the node
    (see :func:`_rays`); the angle in [0, 180] deg from atan2(|a x b|, a . b) (accurate also near 0
    and 180 deg). A rod is one direction per joint, its tangent towards x = L (the angle to the
    tangent towards x = 0 is 180 deg minus it).
    """
    node, member, element, far, v = _rays(fb, state)
    names = state.structure.node_names
    rods = _rod_nodes(fb)
    order = np.lexsort((element, member, node))
    node, member, element, far, v = node[order], member[order], element[order], far[order], v[:, order]
    cols = {k: [] for k in ("node", "level", "member_a", "element_a", "towards_a", "member_b", "element_b",
                            "towards_b", "angle_deg")}
    starts = np.flatnonzero(np.r_[True, node[1:] != node[:-1]])
    for s, e in zip(starts, np.r_[starts[1:], node.size]):
        i, j = np.triu_indices(e - s, 1)
        i, j = i + s, j + s
        a, b = v[:, i], v[:, j]
        ang = np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b, axis=0), axis=0), np.einsum("in,in->n", a, b)))
        nd = int(node[s])
        cols["node"] += [names[nd]] * i.size
        cols["level"] += ["rod" if nd in rods else "cable"] * i.size
        for suffix, idx in (("a", i), ("b", j)):
            cols[f"member_{suffix}"] += list(member[idx])
            cols[f"element_{suffix}"] += [int(k) for k in element[idx]]
            cols[f"towards_{suffix}"] += list(far[idx])
        cols["angle_deg"] += [float(t) for t in ang]
    return cols


def joint_schedule(fb, state, mass_rod_level: float, mass_cable_level: float) -> dict:
    """The custom steel joints of ``state``: every node where a strut or a cable ends.

    Returns columns {joint (node label), level ("rod": on a rod, incl. its ends; "cable": a cable-level
    node), members (the member labels it connects, space separated), n_members, out_of_plane_deg (the
    largest angle of a member out of the best-fit plane of all members at the joint: whether one flat
    gusset plate can connect them, thesis 7.4.1 "the different parts of the main cables are not
    contained in a single plane"), mass [kg]} with the
    mass ``mass_rod_level`` / ``mass_cable_level`` [kg] per joint (an assumption: the thesis gives no
    joint masses)."""
    node, member, element, _, v = _rays(fb, state)
    names = state.structure.node_names
    rods = _rod_nodes(fb)
    cols = {k: [] for k in ("joint", "level", "members", "n_members", "out_of_plane_deg", "mass")}
    for nd in np.unique(node):
        sel = node == nd
        labels = [m if m.startswith("rod_") else f"{m}[{k}]" for m, k in zip(member[sel], element[sel])]
        level = "rod" if int(nd) in rods else "cable"
        cols["joint"].append(names[int(nd)]), cols["level"].append(level)
        cols["members"].append(" ".join(labels)), cols["n_members"].append(len(labels))
        cols["out_of_plane_deg"].append(_out_of_plane(v[:, sel]))
        cols["mass"].append(float(mass_rod_level if level == "rod" else mass_cable_level))
    return cols


def _out_of_plane(d) -> float:
    """Largest angle [deg] of the unit directions d (3, k) out of the plane through the joint that
    fits them best (normal: the direction of least extent, the last right singular vector): 0 when
    every member lies in one plane (one flat gusset plate can take them all); 0 for k <= 2."""
    if d.shape[1] <= 2:
        return 0.0
    n = np.linalg.svd(d.T)[2][-1]
    return float(np.degrees(np.arcsin(np.clip(np.abs(n @ d).max(), 0.0, 1.0))))


def cut_length_check(fb, state) -> dict:
    """Each member's cut length recomputed from the installed state only (not from the engine's
    stored rest lengths): struts L / (1 + N/EA) and taut cables L / (1 + T/EA) with EA from the
    spec's materials (engineering strain, as the truss and cable elements); a slack cable's rest
    length is not determined by the state (only bounded: >= its installed length), reported NaN;
    rods the sum over elements of chord / |Gamma + e1|, Gamma = (N1/EA, V2/GA2, V3/GA3) the
    Reissner-Simo strains of the Gauss-point forces (a straight, unstrained reference).

    Returns columns {member, element (0 for a whole rod), installed_length [m], force [N],
    independent_cut_length [m], slack (bool)} in the order of the cut list."""
    from bendact_cli.mechanics.elements.truss import chord

    p = fb.params
    rod_sec = chs(p.rod_D, t=p.rod_t)
    EA_strut = p.strut_E * chs(p.strut_D, t=p.strut_t).A
    EA_cable = p.cable_E * p.cable_area
    CG = np.array([p.rod_E * rod_sec.A, p.rod_G * rod_sec.A_shear, p.rod_G * rod_sec.A_shear])[:, None]
    x = state.x
    cols = {k: [] for k in ("member", "element", "installed_length", "force", "independent_cut_length", "slack")}
    for m in real_members(state):
        ms = state.members[m.name]
        Lc, _ = chord(x[:, m.nodes[0]], x[:, m.nodes[1]])
        if m.kind == "rod":
            gamma = ms.section_forces[:3] / CG
            gamma[0] += 1.0
            L0 = np.array([np.sum(Lc / np.linalg.norm(gamma, axis=0))])
            Li, N, slack = np.array([np.sum(Lc)]), np.array([ms.axial_force[ms.axial_force.size // 2]]), [False]
        else:
            N = np.asarray(ms.axial_force, float)
            EA = EA_strut if m.kind == "strut" else EA_cable
            slack = (N <= 0.0) if m.kind == "cable" else np.zeros(N.size, bool)
            L0 = np.where(slack, np.nan, Lc / (1.0 + N / EA))
            Li = Lc
        cols["member"] += [m.name] * L0.size
        cols["element"] += list(range(L0.size))
        cols["installed_length"] += list(map(float, Li))
        cols["force"] += list(map(float, N))
        cols["independent_cut_length"] += list(map(float, L0))
        cols["slack"] += [bool(s) for s in slack]
    return cols


def _cells(fb):
    """{section name: (x of the rod joints, node indices)} of the transverse cells at the deviators:
    both rods' deviator nodes and the deviator tips of that line."""
    out = {}
    for k, name in enumerate(("q1", "mid", "q3")):
        nodes = [int(fb.dev_rod["left"][k]), int(fb.dev_rod["right"][k]), int(fb.tips["left"][k]),
                 int(fb.tips["right"][k])]
        out[name] = sorted(set(nodes))
    return out


def drawing_data(fb, state) -> dict:
    """What the fabrication drawing shows, from ``state`` (normally ``erected``):

    ``nodes`` {label: (3,) position [m]}; ``members`` list of {label, member, role, kind, nodes:
    (label_a, label_b), or for a rod ``polyline``: the rod's node labels in order}; ``joints``: the node
    labels of the joints; ``sections`` {name: node labels of the transverse cell at that deviator line}
    (q1, mid, q3); ``dimensions`` list of {view, a, b, axis ("x" | "y" | "z"), label} between two
    nodes along a global axis (the span, the widths at the ends, quarters and midspan, the
    midspan deviator's vertical projection)."""
    names = state.structure.node_names
    x = state.x
    members = []
    joints = set()
    for m in real_members(state):
        role = member_role(m.name, m.kind)
        if m.kind == "rod":
            r = np.r_[m.nodes[0], m.nodes[1, -1]]
            members.append({"label": m.name, "member": m.name, "role": role, "kind": m.kind,
                            "polyline": [names[i] for i in r]})
            continue
        for k in range(m.n_elements):
            a, b = int(m.nodes[0, k]), int(m.nodes[1, k])
            joints.update((a, b))
            members.append({"label": f"{m.name}[{k}]", "member": m.name, "role": role, "kind": m.kind,
                            "nodes": (names[a], names[b])})
    used = set(joints)
    for m in members:
        if "polyline" in m:
            used.update(names.index(n) for n in m["polyline"])
    L, R = fb.rod["left"], fb.rod["right"]
    dl, dr = fb.dev_rod["left"], fb.dev_rod["right"]
    nm = lambda i: names[int(i)]  # noqa: E731
    dims = [
        {"view": "plan", "a": nm(L[0]), "b": nm(L[-1]), "axis": "x", "label": "span"},
        {"view": "plan", "a": nm(L[0]), "b": nm(R[0]), "axis": "z", "label": "width at x = 0"},
        {"view": "plan", "a": nm(dl[0]), "b": nm(dr[0]), "axis": "z", "label": "width at q1"},
        {"view": "plan", "a": nm(dl[1]), "b": nm(dr[1]), "axis": "z", "label": "width at midspan"},
        {"view": "plan", "a": nm(dl[2]), "b": nm(dr[2]), "axis": "z", "label": "width at q3"},
        {"view": "plan", "a": nm(L[-1]), "b": nm(R[-1]), "axis": "z", "label": "width at x = L"},
        {"view": "elevation", "a": nm(R[0]), "b": nm(R[-1]), "axis": "x", "label": "span"},
        {"view": "elevation", "a": nm(fb.mid_tip), "b": nm(dr[1]), "axis": "y",
         "label": "midspan deviator, vertical projection"},
        {"view": "section_mid", "a": nm(dl[1]), "b": nm(dr[1]), "axis": "z", "label": "width at midspan"},
        {"view": "section_mid", "a": nm(fb.mid_tip), "b": nm(dr[1]), "axis": "y",
         "label": "midspan deviator, vertical projection"},
    ]
    for k, sec in ((0, "section_q1"), (2, "section_q3")):
        dims.append({"view": sec, "a": nm(dl[k]), "b": nm(dr[k]), "axis": "z", "label": "width at rod level"})
        dims.append({"view": sec, "a": nm(fb.tips["right"][k]), "b": nm(dr[k]), "axis": "y",
                     "label": "quarter deviator, vertical projection"})
    return {"nodes": {names[i]: x[:, i].copy() for i in sorted(used)},
            "members": members,
            "joints": [names[i] for i in sorted(joints)],
            "sections": {k: [names[i] for i in v] for k, v in _cells(fb).items()},
            "section_x": {k: float(np.mean(x[0, v])) for k, v in _cells(fb).items()},
            "dimensions": dims}
