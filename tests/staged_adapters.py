"""Adapters that express today's two analysis paths on the staged engine (tests and benchmarks).

``tied_arch_stages(params, load_cases)``: the planar tied arch of :mod:`bendact_cli.design.tied_arch`
as a 3D :class:`~bendact_cli.mechanics.structure.Structure` (held in its plane) and a stage list:
activation (jacks + perpendicular-deviator targets), the rise-to-span stage, locking + added members,
one stage per load case from the erected state. ``formfind_stages(problem)``: the stages of
:func:`bendact_cli.design.formfind.run_formfind` (supports moved / rotated, loads replaced, joints).

They are the blueprint of the migration (design/tied_arch.py and design/formfind.py generating
structures and stages for the engine); until then they live with the tests that use them. The tests
run with ``--import-mode=importlib`` (this folder is not on sys.path): load the module by its path
(``importlib.util.spec_from_file_location``).
"""

from __future__ import annotations

import numpy as np

from bendact_cli.mechanics.solvers.bordered import Combination, Perpendicular, RiseToSpan
from bendact_cli.mechanics.stages import AddMember, Jack, Stage, Support, Target, Unknown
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


def formfind_stages(problem, method=None, settings=None, joint_rule=False):
    """(structure, stages, layouts, gidx) reproducing ``run_formfind(problem)``'s stages: targets moved /
    rotated per stage, loads replaced, joints as the engine's RigidLink (formfind's stiffness rule).
    ``method`` / ``settings``: override the problem's solver (e.g. Newton on a DR problem);
    ``joint_rule``: joint stiffnesses from the builder's own rule (stiffness_factor x the stiffest
    adjacent element) instead of copying formfind's."""
    from bendact_cli.design import formfind as ff
    from bendact_cli.mechanics.stages import Stage as _Stage

    model, layouts, targets, gidx = ff.build_model(problem)
    b = StructureBuilder()
    b.add_nodes(model.positions, model.frames)
    for g, L in zip(model.groups, layouts):
        b.rod(L.name, g.nodes, g.section, rest_length=g.rest_length, rest_curvature=g.rest_curvature,
              rest_strain=g.rest_strain)
    if problem.joints:
        jg = model.groups[len(layouts)]
        rigid = jg.k_r > 0
        factors = np.array([j.stiffness_factor for j in problem.joints])
        for kind, sel in (("rigid", rigid), ("pinned", ~rigid)):
            if not np.any(sel):
                continue
            if joint_rule:
                for f in np.unique(factors[sel]):
                    sub = sel & (factors == f)
                    b.joints(f"joints_{kind}_{f:g}", jg.nodes[:, sub], kind=kind, stiffness_factor=float(f))
            else:
                b.joints(f"joints_{kind}", jg.nodes[:, sel], kind=kind, k_t=jg.k_t[sel], k_r=jg.k_r[sel])
    for g, (pos, frame) in targets.items():
        hold = np.asarray(model.fixed[:, g], bool)
        rows = [d for d, h in zip(("ux", "uy", "uz", "wx", "wy", "wz"), hold) if h]
        b.hold(g, rows)
    s = b.build()
    method = method or problem.solver.method
    settings = dict(problem.solver.settings if settings is None else settings)
    by_name = {r.name: r for r in problem.rods}
    P_weight = ff._self_weight(problem, layouts, model.n_nodes)
    loads = tuple(problem.loads)
    stages = []
    tg = {g: [np.asarray(p_, float), f] for g, (p_, f) in targets.items()}
    for si, stage in enumerate(problem.stages or (ff.StageInput("main"),)):
        for k, mo in enumerate(stage.motions):
            g = gidx(mo.rod, mo.node, f"stages[{si}].motions[{k}]")
            pos, frame = tg[g]
            if mo.frame is not None:
                base = frame if mo.frame_base == "current" else model.frames[:, :, g]
                frame = mo.frame.resolve(base, by_name[mo.rod].a2_direction, "motion")
            if mo.move is not None:
                pos = pos + np.asarray(mo.move, float)
            if mo.position is not None:
                pos = np.asarray(mo.position, float)
            tg[g] = [pos, frame]
        if stage.loads is not None:
            loads = tuple(stage.loads)
        P = ff._nodal_loads(loads, model.n_nodes, gidx) + P_weight
        sups = []
        for g, (pos, frame) in tg.items():
            rows = tuple(d for d, h in zip(("ux", "uy", "uz", "wx", "wy", "wz"), model.fixed[:, g]) if h)
            sups.append(Support(g, rows, position=pos if any(r in rows for r in ("ux", "uy", "uz")) else None,
                                frame=frame))
        if method == "newton":
            opts = {k: v for k, v in settings.items() if k in ("tol", "max_iterations")}
            ls = stage.load_steps if stage.load_steps is not None else settings.get("load_steps", 1)
            opts["initial_step"] = 1.0 / ls if isinstance(ls, (int, np.integer)) else float(ls[0])
            opts["max_step"] = opts["initial_step"]
            opts.setdefault("max_rotation", 1.0)
            stages.append(_Stage(stage.name, supports=tuple(sups), loads=P, options=opts, solver="newton"))
        else:
            stages.append(_Stage(stage.name, supports=tuple(sups), loads=P, options=settings, solver="dr"))
    return s, stages, layouts, gidx
