"""Adapters that express the tied-arch analysis path on the staged engine (tests and benchmarks).

``tied_arch_stages(params, load_cases)``: the planar tied arch of :mod:`bendact_cli.design.tied_arch`
as a 3D :class:`~bendact_cli.mechanics.structure.Structure` (held in its plane) and a stage list:
activation (jacks + perpendicular-deviator targets), the rise-to-span stage, locking + added members,
one stage per load case from the erected state. (formfind's half moved into design/formfind.py:
``build_structure`` + ``formfind_stages``, run by ``run_formfind`` on the engine.)

It is the blueprint of the migration (design/tied_arch.py generating structures and stages for the
engine); until then it lives with the tests that use it. The tests
run with ``--import-mode=importlib`` (this folder is not on sys.path): load the module by its path
(``importlib.util.spec_from_file_location``).
"""

from __future__ import annotations

import numpy as np

from bendact_cli.mechanics.solvers.bordered import Combination, Perpendicular, RiseToSpan
from bendact_cli.mechanics.stages import AddMember, Jack, Stage, Target, Unknown
from bendact_cli.mechanics.structure import StructureBuilder

# the activation controls of analyse_tied_arch's NewtonOptions defaults
ARCH_OPTIONS = {"tol": 1e-10, "target_tol": 1e-11, "initial_step": 1.0, "min_step": 1.0 / 256, "growth": 2.0,
                "max_iterations": 25}


def _initial_T0(p) -> float:
    """tied_arch's starting T0 for a rise-to-span target (same formula: a shallow f/a <= 0.03)."""
    return min(float(p.rise_to_span), 0.03) * float(p.EI) / (0.0096 * p.rod_length ** 2)


def tied_arch_structure(p):
    """(structure, arch) for TiedArchParams ``p``; ``arch`` = design.tied_arch.build_tied_arch(p) (the
    mesh and node numbering the design module generates; its Model is not used)."""
    from bendact_cli.design.tied_arch import build_tied_arch

    am = build_tied_arch(p)
    n = p.n_deviators
    forces = np.asarray(p.cable_forces, float).copy()
    if p.rise_to_span is not None and not forces[0] > 0:
        forces[0] = _initial_T0(p)
        forces[1:] = np.where(forces[1:] > 0, forces[1:], forces[0])
    b = StructureBuilder()
    ns = am.rod_s.size
    rod = b.add_nodes(np.vstack([am.rod_s, np.zeros(ns), np.zeros(ns)]), names=[f"rod.{k}" for k in range(ns)])
    h = np.asarray(p.deviator_lengths, float)
    tips = b.add_nodes(np.vstack([np.asarray(p.deviator_positions, float), -h, np.zeros(n)]),
                       names=[f"tip.{k}" for k in range(n)])
    assert np.array_equal(rod, am.rod_nodes) and np.array_equal(tips, am.tip_nodes)
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]), am.beam.section)
    dev_nodes = np.vstack([am.deviator_rod_nodes, tips])
    if p.deviator_joint == "rigid":
        b.rod("deviators", dev_nodes, am.deviators.section)
    else:
        b.struts("deviators", dev_nodes, am.deviators.EA)
    cab = am.cables
    # jacks at zero force: the activation stage ramps them up (like analyse_tied_arch's force path)
    b.cables("cables", cab.nodes, cab.EA, force=0.0, breaking_force=cab.breaking_force)
    for (kind, _), node in zip(p.supports, am.support_nodes):
        b.hold(int(node), ["ux", "uy"] if kind == "pin" else ["uy"])
    return b.build().planar(), am, forces


def initial_state(p, am, s):
    """(x, frames) of ``p.initial_shape`` = (s, x, y, theta, tips) on the arch's nodes (the rod polyline
    interpolated by arc length, scaled to the rod length; frames turned by theta about z)."""
    from bendact_cli.mechanics import rotations as rot

    sd, xs, ys, th, tips = (np.asarray(v, float) for v in p.initial_shape)
    x0, F0 = s.positions.copy(), s.frames.copy()
    scale = am.rod_s[-1] / sd[-1]
    sr = am.rod_s / scale
    x0[0, am.rod_nodes] = np.interp(sr, sd, xs) * scale
    x0[1, am.rod_nodes] = np.interp(sr, sd, ys) * scale
    ang = np.interp(sr, sd, th)
    z = np.zeros_like(ang)
    F0[:, :, am.rod_nodes] = rot.expm_so3(np.vstack([z, z, ang]))
    x0[:2, am.tip_nodes] = tips * scale
    return x0, F0


def _family(am, k):
    return np.flatnonzero(am.cable_family == k)


def _perpendicular_targets(p, am):
    n = p.n_deviators
    perp = [Perpendicular(int(am.deviator_rod_nodes[k]), int(am.tip_nodes[k])) for k in range(n)]
    if p.per_cable:
        return [Target(perp[k], 0.0) for k in range(n)]
    return [Target(Combination(((perp[k], 0.5), (perp[n - 1 - k], -0.5))), 0.0) for k in range(n // 2)]


def tied_arch_stages(p, load_cases=(), options=None):
    """(structure, stages, arch): the stages that reproduce ``analyse_tied_arch(p, load_cases)``.

    Stage names: "activation", "rise_to_span" (with a target), "erected" (cables locked, added members
    inserted stress free), then one stage per load case named after it (each from "erected")."""
    from bendact_cli.design.loads import nodal_loads

    opts = dict(ARCH_OPTIONS if options is None else options)
    s, am, forces = tied_arch_structure(p)
    nf = forces.size
    unknown_fams = list(range(1, nf)) if (p.perpendicular and nf > 1) else []
    targets = _perpendicular_targets(p, am) if unknown_fams else []
    init = None
    act_opts = opts
    if p.initial_shape is not None:   # a designed shape: solved at full force from it (tied_arch's rule)
        init = initial_state(p, am, s)
        act_opts = {**opts, "initial_step": 1.0}
    stages = [Stage("activation", jack=tuple(Jack("cables", forces[k], _family(am, k)) for k in range(nf)),
                    targets=tuple(targets),
                    unknowns=tuple(Unknown("cables", "force", _family(am, k), guess=forces[k]) for k in unknown_fams),
                    options=act_opts, initial_state=init)]
    if p.rise_to_span is not None:
        rts = RiseToSpan(int(am.rod_nodes[0]), int(am.rod_nodes[-1]), int(am.mid_node))
        stages.append(Stage("rise_to_span", targets=(Target(rts, float(p.rise_to_span)),) + tuple(targets),
                            unknowns=tuple(Unknown("cables", "force", _family(am, k)) for k in [0] + unknown_fams),
                            options={**opts, "max_target_step": 0.06}))
    add = []
    if p.added_members:
        from bendact_cli.design.tied_arch import insert_members

        am_ins = insert_members(am)   # only for the node numbers of the added members' ends
        for gi, ids in ((am_ins.added_strut_index, am_ins.added_strut_ids),
                        (am_ins.added_cable_index, am_ins.added_cable_ids)):
            if gi is None:
                continue
            g = am_ins.model.groups[gi]
            for j, i in enumerate(ids):
                m = p.added_members[i]
                add.append(AddMember(m.name or f"added_{i}", m.kind, g.nodes[:, [j]], EA=m.EA,
                                     breaking_force=m.breaking_force))
    stages.append(Stage("erected", lock=("cables",), add=tuple(add), options=opts))
    for case in load_cases:
        loads = nodal_loads(case, am.rod_nodes, am.rod_s, s.n_nodes, p.rod_mass_per_length)
        lost = [int(c) for c in getattr(case, "removed_cables", ())]
        removed = (("cables", lost),) if lost else ()
        stages.append(Stage(case.name, loads=loads, remove=removed, start_from="erected", options=opts))
    return s, stages, am
