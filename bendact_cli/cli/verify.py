"""``bendact verify SPEC``: nonlinear analysis and limit-state checks of a tied arch (thesis ch. 5-6).

Reads a verify spec (:mod:`bendact_cli.spec.verify`), converts it into a
:class:`~bendact_cli.design.verify.VerifyProblem`, runs activation + load cases + checks and writes
``checks.json``, ``rod_forces.csv``, ``cables.csv``, ``deviators.csv``, ``deflections.csv``,
``result.json`` and the figures into the output folder.

Exit codes: 0 every check passes; 1 a check fails; 2 bad spec / impossible arch (nothing written);
3 a solve did not converge (the tables of the converged stages and result.json are written).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Optional

import typer

from bendact_cli.cli.common import (LazyModule, console, figures_option, out_option, quiet_option, resolve_out_dir,
                                    run_command, spec_argument)
from bendact_cli.errors import DesignError, SpecError
from bendact_cli.io.writers import RunOutput, quantity, result_document

np = LazyModule("numpy")  # not imported by `bendact verify --help` (start-up, issue #14)


# ----------------------------------------------------------------------------------------------
# spec -> problem
# ----------------------------------------------------------------------------------------------
def _design_json(spec: VerifySpec, spec_path: Path | None) -> dict:
    """Geometry / forces from a design.json.

    * an ``archgen`` document (``format: bendact-archgen-design``): deviator positions = cumulative
      section lengths, deviator lengths from the joints, per-cable forces = section forces T, and
      the rod polyline + cable nodes as the start of the activation solve;
    * or a plain document {"rod_length", "deviator_positions", "deviator_lengths", "cable_forces"} (SI).
    """
    if spec.design_json is None:
        return {}
    path = Path(spec.design_json)
    if spec_path is not None and not path.is_absolute():
        path = spec_path.parent / path
    from bendact_cli.io.inputs import MAX_JSON_BYTES, read_input_text

    try:  # bounded, regular UTF-8 files only (not /dev/urandom)
        data = json.loads(read_input_text(path, limit=MAX_JSON_BYTES, what="design_json", key="design_json"))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise SpecError(f"cannot read design_json {path}: not JSON ({exc})", key="design_json") from None
    if isinstance(data, dict) and data.get("format") == "bendact-archgen-design":
        try:
            sections = data["sections"]
            joints = data["joints"]
            lengths = np.array([float(v["length"]) for v in sections])
            poly = data["rod_polyline"]
            cable_nodes = np.asarray(data["cable_nodes"], float)
            return {"rod_length": float(lengths.sum()),
                    "deviator_positions": np.cumsum(lengths)[:-1].tolist(),
                    "deviator_lengths": [float(j["deviator_length"]) for j in joints],
                    "cable_forces": [float(v["T"]) for v in sections],
                    "EI": [float(v["EI"]) for v in sections],
                    "initial_shape": (np.asarray(poly["s"], float), np.asarray(poly["x"], float),
                                      np.asarray(poly["y"], float), np.asarray(poly["theta"], float),
                                      cable_nodes[:, 1:-1]),
                    # the design's rod joints (ends + deviator nodes) and deviator tips, for the shape check
                    "design_shape": (np.asarray(data["rod_nodes"], float), cable_nodes[:, 1:-1])}
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise SpecError(f"design_json {path} is not a complete archgen design ({exc})", key="design_json") from None
    src = data.get("tied_arch", data) if isinstance(data, dict) else {}
    src = src if isinstance(src, dict) else {}
    missing = [k for k in ("deviator_positions", "deviator_lengths") if k not in src]
    if missing:
        raise SpecError(f"design_json {path} lacks {', '.join(missing)} (expected an archgen design or keys "
                        "rod_length, deviator_positions, deviator_lengths, cable_forces)", key="design_json")
    for name in ("rod_length", "deviator_positions", "deviator_lengths", "cable_forces"):  # numbers, SI
        if name in src:
            values = src[name] if isinstance(src[name], list) and name != "rod_length" else [src[name]]
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in values):
                raise SpecError(f"design_json {path}: '{name}' must hold finite numbers (SI)", key="design_json")
    return src


def problem_from_spec(spec: VerifySpec, spec_path: Path | None = None):
    """Convert a validated spec into a VerifyProblem (raises SpecError / DesignError)."""
    from bendact_cli.design.checks import CheckCriteria
    from bendact_cli.design.loads import LineLoad, LoadCaseDef, PointLoad, eurocode_cases
    from bendact_cli.design.tied_arch import AddedMember, NewtonOptions, TiedArchParams
    from bendact_cli.design.verify import VerifyProblem

    dj = _design_json(spec, spec_path)
    L = spec.rod.length
    if L is None:  # taken from the design (issue #11: not copied by hand)
        if "rod_length" not in dj:
            raise SpecError("give rod.length: the design_json has no rod length", key="rod.length")
        L = float(dj["rod_length"])
    if "rod_length" in dj and abs(float(dj["rod_length"]) - L) > 1e-6 * L:
        raise SpecError(f"rod.length {L:g} m differs from the design_json rod length {float(dj['rod_length']):g} m "
                        "(omit rod.length to take the design's)", key="rod.length")
    EI_design = _design_EI(dj)
    if spec.deviators is not None:
        s_dev = list(spec.deviators.positions)
        h_dev = list(spec.deviators.lengths)
    else:
        s_dev = [float(v) for v in dj["deviator_positions"]]
        h_dev = [float(v) for v in dj["deviator_lengths"]]
    n = len(s_dev)
    seg = float(np.mean(np.diff(np.concatenate([[0.0], np.asarray(s_dev, float), [L]]))))
    mat = spec.rod.material
    E, fu = mat.E, mat.fu
    act = spec.activation
    section, EI, EA, GA, lam_rod, d, rope, perpendicular, target, cable_forces = _members(
        spec, spec.rod.section, spec.cables, act, L, s_dev, h_dev, seg, EI_design, dj)
    supports = (tuple((sp.kind, f"tip:{sp.tip}" if sp.tip is not None else sp.at) for sp in spec.supports)
                if spec.supports else (("pin", 0.0), ("roller", L)))
    added = []
    for i, am in enumerate(spec.added_members):
        ends = []
        for end in ("start", "end"):
            e = getattr(am, end)
            key = f"added_members[{i}].{end}"
            if e.tip is not None and e.tip >= n:
                raise SpecError(f"unknown node: deviator tip {e.tip} (there are {n} deviators, 0..{n - 1})",
                                key=f"{key}.tip")
            if e.support is not None and e.support >= len(supports):
                raise SpecError(f"unknown node: support {e.support} (there are {len(supports)} supports, "
                                f"0..{len(supports) - 1})", key=f"{key}.support")
            if e.at is not None and not (0.0 <= e.at <= L):
                raise SpecError(f"s = {e.at:g} m is not on the rod [0, {L:g}] m", key=f"{key}.at")
            ends.append(f"tip:{e.tip}" if e.tip is not None else f"support:{e.support}" if e.support is not None
                        else float(e.at))
        if am.EA is None and am.kind == "strut":
            raise SpecError("a strut needs EA", key=f"added_members[{i}].EA")
        nan = float("nan")
        added.append(AddedMember(
            ends[0], ends[1], float(am.EA if am.EA is not None else rope.EA), am.kind, am.name or f"{am.kind}_{i}",
            breaking_force=(float(am.breaking_force if am.breaking_force is not None else rope.breaking_force)
                            if am.kind == "cable" else nan),
            compression_resistance=nan if am.compression_resistance is None else float(am.compression_resistance),
            tension_resistance=nan if am.tension_resistance is None else float(am.tension_resistance)))
    params = TiedArchParams(
        rod_length=L, EI=EI, EA=EA, GA=GA, deviator_positions=tuple(s_dev), deviator_lengths=tuple(h_dev),
        cable_EA=rope.EA, cable_forces=cable_forces, cable_breaking_force=rope.breaking_force,
        deviator_EA=spec.deviators.EA if spec.deviators else None,
        deviator_joint=spec.deviators.joint if spec.deviators else "pinned",
        deviator_EI=spec.deviators.EI if spec.deviators else None,
        elements_per_segment=spec.mesh.elements_per_segment, perpendicular=perpendicular, rise_to_span=target,
        rod_mass_per_length=mat.density * section.A if spec.rod.self_weight else 0.0,
        initial_shape=dj.get("initial_shape") if act is None else None,
        supports=supports, added_members=tuple(added))
    ld = spec.loads
    cases = eurocode_cases(L, ld.q_k, ld.loaded_width_fraction, ld.sls_factor, ld.uls_factor,
                           tuple(ld.sls_patterns), tuple(ld.uls_patterns),
                           ld.self_weight_factor_sls if spec.rod.self_weight else 0.0,
                           ld.self_weight_factor_uls if spec.rod.self_weight else 0.0)
    for k, ec in enumerate(ld.extra_cases):
        lls = tuple(LineLoad(x.q, x.start, x.end if x.end is not None else L) for x in ec.line_loads)
        pls = tuple(PointLoad(x.force, x.at) for x in ec.point_loads)
        cases.append(LoadCaseDef(ec.name, ec.kind, "extra", lls, pls, removed_cables=tuple(ec.removed_cables)))
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        raise SpecError("load case names must be unique", key="loads.extra_cases")
    ck = spec.checks
    criteria = CheckCriteria(ck.activation_limit, ck.material_factor, ck.cable_min_activation, ck.cable_max_sls,
                             ck.cable_max_uls, ck.rod_max_uls, ck.deflection_ratio, ck.deflection_reference,
                             ck.fu_over_E_min, ck.max_gradient, ck.utilisation_at)
    so = spec.solver
    options = NewtonOptions(tol=so.tol, max_iterations=so.max_iterations, initial_step=so.initial_step,
                            min_step=so.min_step)
    info = _member_info(section, EI, seg, lam_rod, d, rope)
    # the design's shape is what the activation must reproduce when its cable forces are used
    design_shape = dj.get("design_shape") if (act is None and spec.deviators is None) else None
    if EI_design is not None:
        info["design_EI"] = (EI_design, "N m^2")
    return VerifyProblem(params, tuple(cases), criteria, section, E, fu, rope, options, info,
                         design_shape=design_shape, design_shape_tolerance=spec.design_shape_tolerance,
                         design_EI=EI_design, dynamics=_dynamics_spec(spec, section, rope, L),
                         buckling=spec.buckling, stability=_stability_options(spec, L),
                         cable_loss=_cable_loss_options(spec, section, rope))


def _members(spec: VerifySpec, rs, cs, act, L: float, s_dev, h_dev, seg: float, EI_design, dj: dict):
    """The member-dependent part of :func:`problem_from_spec`: (section, EI [N m^2], EA [N], GA [N], rod
    slenderness, cable diameter d [m], rope, perpendicular, rise-to-span target, cable forces [N]) of the rod
    section ``rs``, the cables ``cs`` and the activation ``act`` (validated blocks of ``spec`` or of a spec
    equal to it but for them: the optimiser's member path, cli/sweep.py), for deviators at s_dev with lengths
    h_dev [m] on a rod of length L [m] with mean segment seg [m]. Raises SpecError / DesignError with the
    spec's keys."""
    from bendact_cli.design.tied_arch import _allclose
    from bendact_cli.mechanics import sections as sec

    n = len(s_dev)
    mat = spec.rod.material
    E, fu = mat.E, mat.fu
    G = mat.G if mat.G is not None else E / 2.6
    if rs.EI_from_design and EI_design is None:
        raise SpecError("the design_json gives no EI: give the section's size or EI", key="rod.section.EI")
    EI_given = EI_design if rs.EI_from_design else rs.EI
    try:
        if rs.shape == "chs":
            if rs.De is not None:
                section = sec.chs(rs.De, Di=rs.Di, t=rs.t)
            else:
                k = 1.0 - rs.t_over_R
                R = (EI_given / E / (np.pi / 4.0 * (1.0 - k**4))) ** 0.25
                section = sec.chs(2.0 * R, t=rs.t_over_R * R)
        elif rs.shape == "chs_slenderness":
            section = sec.chs_from_slenderness(rs.rod_slenderness, rs.Di_over_De, seg, fu, E)
        elif rs.shape == "rectangle":
            section = sec.rectangle(rs.b, rs.h)
        elif rs.shape == "solid_circle":
            section = sec.solid_circle(rs.D)
        else:
            if rs.EA is None:
                raise DesignError("a 'stiffness' section needs EA (and optionally GA)", key="rod.section.EA")
            section = sec.section_from_stiffness(EI_given, rs.EA, E)
    except DesignError as exc:
        raise DesignError(exc.message, key=f"rod.section.{exc.key or 'shape'}") from None
    EI = EI_given if (rs.shape == "stiffness") else E * section.I
    EA = rs.EA if (rs.shape == "stiffness") else E * section.A
    GA = rs.GA if rs.GA is not None else G * section.A_shear
    if rs.shape == "stiffness" and not np.isfinite(section.r):
        raise DesignError("a 'stiffness' section has no outer fibre distance: checks need a real section shape",
                          key="rod.section.shape")
    lam_rod = float(sec.rod_slenderness(seg, section.A, section.I, fu, E))
    d = cs.diameter if cs.diameter is not None else sec.cable_diameter_from_slenderness(
        cs.slenderness_ratio * lam_rod, seg, cs.fu, cs.E)
    try:
        rope = sec.WireRope(d=d, E=cs.E, fu=cs.fu, fill_factor=cs.fill_factor, spinning_factor=cs.spinning_factor)
    except DesignError as exc:
        raise DesignError(exc.message, key=f"cables.{exc.key}") from None
    nf = (n + 2) // 2
    if act is None:
        forces = [float(v) for v in dj.get("cable_forces", [])]
        if not forces:
            raise SpecError("design_json has no cable_forces and the spec no activation block", key="activation")
        fam = forces[:nf] if len(forces) in (nf, n + 1) else forces
        perpendicular, target = False, None
        cable_forces = tuple(forces if len(forces) == n + 1 else fam)
    else:
        perpendicular, target = act.perpendicular, act.rise_to_span
        T0 = act.T0 if act.T0 is not None else 0.0
        inner = act.inner_forces
        sv, hv = np.asarray(s_dev, float), np.asarray(h_dev, float)
        symmetric = _allclose(sv, L - sv[::-1], 0.0, 1e-9 * L) and _allclose(hv, hv[::-1], 1e-12, 0.0)   # np.allclose
        if inner is None:
            if not perpendicular and target is None and nf > 1:
                raise SpecError("without perpendicular or rise_to_span targets give inner_forces (T1, ...)",
                                key="activation.inner_forces")
            inner = [T0] * ((nf - 1) if symmetric else n)  # guesses: per family, or per cable if asymmetric
        if len(inner) not in (nf - 1, n) or (len(inner) == nf - 1 and not symmetric and nf - 1 != n):
            raise SpecError(f"{n} deviators: give {nf - 1} inner_forces (symmetric families T1, ...) or {n} "
                            "(one per cable after the first; needed for an asymmetric layout)",
                            key="activation.inner_forces")
        cable_forces = tuple([T0] + list(inner))
    return section, EI, EA, GA, lam_rod, d, rope, perpendicular, target, cable_forces


def _member_info(section, EI: float, seg: float, lam_rod: float, d: float, rope) -> dict:
    """The problem's ``info`` (name -> (value, unit)) of the members :func:`_members` gives."""
    return {"rod_De": (section.dims.get("De", float("nan")), "m"), "rod_Di": (section.dims.get("Di", float("nan")), "m"),
            "rod_A": (section.A, "m^2"), "rod_I": (section.I, "m^4"), "rod_EI": (EI, "N m^2"),
            "shape_factor": (section.psi, "-"), "segment_length": (seg, "m"),
            "rod_slenderness": (lam_rod, "-"), "cable_diameter": (d, "m"),
            "cable_slenderness": (rope.slenderness(seg), "-"), "cable_breaking_force": (rope.breaking_force, "N")}


def _dynamics_spec(spec: VerifySpec, section, rope, L):
    """The ``dynamics`` block as a design.dynamics.DynamicsSpec (None without one): rod mass = material
    density x A, cables the rope's mass per length unless ``cable_mass``, deck width default
    ``loads.loaded_width_fraction`` x L (the width the static pedestrian load acts on)."""
    d = spec.dynamics
    if d is None:
        return None
    from bendact_cli.design.dynamics import DynamicsSpec

    line_mass = {"rod": spec.rod.material.density * section.A,
                 "cables": d.cable_mass if d.cable_mass is not None else rope.mass_per_length,
                 "deviators": d.deviator_mass}
    width = d.deck_width if d.deck_width is not None else spec.loads.loaded_width_fraction * L
    return DynamicsSpec(modes=d.modes, mass=d.mass, deck_mass=d.deck_mass, line_mass=line_mass,
                        damping_ratio=d.damping_ratio, pedestrian_class=d.pedestrian_class, deck_width=width)


def _stability_options(spec: VerifySpec, L):
    """The ``stability`` block as a design.dynamics.StabilityOptions (None without one); "L/n" amplitudes
    are fractions of the developed rod length L [m]."""
    st = spec.stability
    if st is None:
        return None
    from bendact_cli.design.dynamics import StabilityOptions

    imp = st.imperfection
    return StabilityOptions(max_load_factor=st.max_load_factor, mode=None if imp is None else imp.mode,
                            amplitude=0.0 if imp is None else imp.value(L), cases=st.cases, max_steps=st.max_steps)


def _cable_loss_options(spec: VerifySpec, section, rope):
    """The ``cable_loss`` block for design.verify (None without one); masses: rod material density x A, the
    rope's mass per length (or ``dynamics.cable_mass``), deviators none, plus ``dynamics.deck_mass`` on the rod."""
    cl = spec.cable_loss
    if cl is None:
        return None
    d = spec.dynamics
    rod = spec.rod.material.density * section.A + (d.deck_mass if d is not None else 0.0)
    cable = d.cable_mass if d is not None and d.cable_mass is not None else rope.mass_per_length
    return {"case": cl.case, "cables": None if cl.cables == "each" else tuple(cl.cables), "factor": cl.factor,
            "damping_ratio": cl.damping_ratio, "duration": cl.duration, "dt": cl.dt,
            "line_mass": {"rod": rod, "cables": cable, "deviators": 0.0}}


def _design_EI(dj: dict) -> float | None:
    """The rod EI [N m^2] of a design_json (archgen: one per section, which must agree: the verify model
    has one rod section), or None if it gives none."""
    if "EI" not in dj:
        return None
    values = np.atleast_1d(np.asarray(dj["EI"], float))
    if values.size == 0 or not np.all(np.isfinite(values)) or np.any(values <= 0):
        raise SpecError("design_json: EI must be positive", key="design_json")
    if np.ptp(values) > 1e-9 * values.max():
        raise SpecError(f"design_json: the sections have different EI ({values.min():.4g} .. {values.max():.4g} "
                        "N m^2); verify models one rod section", key="design_json")
    return float(values[0])


# ----------------------------------------------------------------------------------------------
# output
# ----------------------------------------------------------------------------------------------
def _fmt(v, unit):
    if unit == "m":
        return f"{v * 1e3:.2f} mm"
    if unit == "MPa/GPa":
        return f"{v:.3g}"
    return f"{v:.4g}"


_RELATION = {"max": "<=", "min": ">=", "lt": "<"}


def check_rows(checks) -> list[tuple[str, list[tuple[str, str, str, str, str, bool]]]]:
    """The checks as printed: ``[(stage, [(check, at, value, limit, margin, passed), ...]), ...]`` in
    the order of the checks, one group per stage (``"-"``: checks of the design, before any stage);
    lengths in mm, margins in %."""
    groups: list[tuple[str, list]] = []
    for ch in checks:
        stage = ch.stage or "-"
        if not groups or groups[-1][0] != stage:
            groups.append((stage, []))
        at = ch.location.replace("quarter_", "q_").replace("s = ", "s=")
        groups[-1][1].append((ch.name.split(":")[0].replace("_", " "), at, _fmt(ch.value, ch.unit),
                              f"{_RELATION[ch.sense]} {_fmt(ch.limit, ch.unit)}", f"{100 * ch.margin:+.1f} %",
                              bool(ch.passed)))
    return groups


def checks_table(checks):
    """The limit-state checks as a rich table that reads in an 80-column terminal: the stage heads
    its group of rows instead of taking a column, the location has its own narrow column (folded
    if long), numbers never wrap (issue #11: the 6-column layout cropped every number at 80)."""
    from rich import box
    from rich.table import Table

    table = Table(title="bendact verify: limit-state checks", box=box.SIMPLE_HEAD, pad_edge=False)
    table.add_column("check", overflow="fold")
    table.add_column("at", overflow="fold", max_width=14)
    for col in ("value", "limit", "margin"):
        table.add_column(col, justify="right", no_wrap=True)
    table.add_column("result", no_wrap=True)
    for stage, rows in check_rows(checks):
        table.add_row(f"[bold]{stage if stage != '-' else 'design'}[/]")
        for name, at, value, limit, margin, passed in rows:
            table.add_row(f"  {name}", at, value, limit, margin, "[green]pass[/]" if passed else "[bold red]FAIL[/]")
    return table


def _print_table(outcome):
    console.print(checks_table(outcome.checks))


def _summary(problem, outcome):
    r = outcome.result
    s = {k: quantity(v, u) for k, (v, u) in problem.info.items()}
    if r.activation is not None:
        s.update({
            "T0": quantity(r.cable_force_outer, "N"), "T1_over_T0": quantity(r.cable_force_ratio, "-"),
            "span": quantity(r.span, "m"), "rise_to_span": quantity(r.rise_to_span, "-"),
            "family_forces": quantity(r.family_forces, "N"),
            "newton_iterations": r.newton_iterations, "newton_steps": r.newton_steps,
        })
    for name, d in r.deflections.items():
        for st, w in d.items():
            s[f"deflection_{name}_{st}"] = quantity(w, "m")
    if r.failed_case is not None:
        s["failed_case"] = r.failed_case
        s["load_factor_reached"] = quantity(r.load_factor_reached, "-")
    if outcome.design_departure is not None:
        s["design_shape_departure"] = quantity(outcome.design_departure, "-")
    if outcome.warnings:
        s["warnings"] = list(outcome.warnings)
    dyn = outcome.dynamics or {}
    if dyn.get("modes") is not None:
        md = dyn["modes"]
        s["frequencies"] = quantity(md.frequency, "Hz")
        s["mode_labels"] = list(md.labels)
        s["modal_method"] = md.method
        acc = [r.acceleration for r in dyn["comfort"] if r.required]
        s["comfort_peak_acceleration"] = quantity(max(acc) if acc else 0.0, "m/s^2")
    if dyn.get("buckling"):
        s["alpha_cr"] = {k: quantity(b.alpha_cr, "-") for k, b in dyn["buckling"].items()}
        s["second_order_needed"] = bool(any(b.second_order_needed for b in dyn["buckling"].values()))
    if dyn.get("stability"):
        s["limit_load_factor"] = {k: quantity(p.limit_load_factor, "-") for k, p in dyn["stability"].items()}
        s["limit_kind"] = {k: p.kind for k, p in dyn["stability"].items()}
    if dyn.get("cable_loss"):
        rows = dyn["cable_loss"]
        s["cable_loss_survived"] = f"{sum(r.survives for r in rows)} of {len(rows)}"
        s["cable_loss_equilibrium_kept"] = f"{sum(r.amplified_ok for r in rows)} of {len(rows)}"
    # one meaning per name in every output (sweep grid.csv, optimize population.csv too):
    # checks_passed is the "every check passes" flag, the counts are n_checks / n_checks_failed
    s["checks_passed"] = bool(outcome.checks) and all(ch.passed for ch in outcome.checks)
    s["n_checks"] = len(outcome.checks)
    s["n_checks_failed"] = sum(not ch.passed for ch in outcome.checks)
    return s


#: the methods of a verify run and where they come from (the run report)
METHODS = (
    "Rod: geometrically exact (Reissner-Simo) two-node elements, strains from the relative rotation at the "
    "midpoint (thesis ch. 3, eqs. 29-38); Newton with load stepping on the same discrete equations.",
    "Activation by cable prestress: the inner cable forces solved for deviators perpendicular to the rod and/or "
    "T0 for a rise-to-span target; cables tension-only, locked at the length reached (thesis ch. 5).",
    "Load cases: EN 1991-2 pedestrian load q_k on a loaded width, frequent (SLS) and ULS factors, symmetric and "
    "half-span patterns, from the activated state (thesis ch. 5-6).",
    "Checks: material suitability fu/E (Lienhard, eq. 1), rod activation N/Nu + M/Mu (eq. 95), rod ULS "
    "(eq. 98), cable utilisation, deflection L/ratio, deck gradient f/a (thesis ch. 5-6).",
)


def _report(spec, spec_path, doc, outcome):
    from bendact_cli.io.report import Report, input_rows, summary_rows
    from bendact_cli.spec.loading import input_units

    return Report("verify", spec.name or Path(spec_path).stem, doc["status"], doc["message"], list(METHODS),
                  input_rows(doc["spec"], input_units(spec)), summary_rows(doc["summary"]),
                  check_rows(outcome.checks), notes=list(outcome.warnings))


def verify_command(spec_path: Path, out: Optional[Path], no_figures: bool, quiet: bool) -> int:
    from bendact_cli.spec.loading import load_spec
    from bendact_cli.spec.verify import VerifySpec

    t0 = time.perf_counter()
    spec = load_spec(spec_path, VerifySpec)
    problem = problem_from_spec(spec, spec_path)
    inputs = () if spec.design_json is None else (Path(spec_path).parent / spec.design_json,)
    out_dir = resolve_out_dir("verify", spec_path, out, inputs=inputs)  # checked before the solve
    from bendact_cli.design.verify import checks_document, run_verify

    t1 = time.perf_counter()
    try:  # small dense systems: a threaded BLAS only costs (the sweep helper's switch, if present)
        from bendact_cli.design.sweep import set_blas_threads

        set_blas_threads(1)
    except Exception:  # noqa: BLE001 - an optional speed-up
        pass
    outcome = run_verify(problem)
    t2 = time.perf_counter()
    if outcome.exit_code == 2:
        raise DesignError(outcome.message)
    if outcome.warnings:
        from bendact_cli.cli.common import err_console

        for text in outcome.warnings:
            err_console.print(f"[bold yellow]warning:[/] {text}", soft_wrap=True)
    writer = RunOutput(out_dir)
    for name, cols in outcome.tables.items():
        writer.csv(name, cols)
    if outcome.checks:
        writer.json("checks.json", {"status": outcome.status, "checks": checks_document(outcome.checks)})
    r = outcome.result
    if not no_figures and r.activation is not None:
        from bendact_cli.plots import verify as pv

        writer.figure("fig46_activated_shape.png", pv.activated_shape(r))
        writer.figure("fig42_44_activation_section_forces.png",
                      pv.section_forces([r.activation], "section forces after activation (Figs. 42-44, 67-69)"))
        uls = [st for n, st in r.cases.items() if n.startswith("uls")]
        if uls:
            writer.figure("fig71_72_uls_section_forces.png",
                          pv.section_forces([r.activation] + uls, "section forces at ULS (Figs. 71-72)"))
        if pv.sls_case_names(r, outcome.checks):
            writer.figure("fig65_sls_deflections.png", pv.deflected_shapes(r, outcome.checks))
        dyn = outcome.dynamics or {}
        if dyn.get("modes") is not None or dyn.get("buckling"):
            from bendact_cli.plots import dynamics as pdyn

            model = r.arch.model
            if dyn.get("modes") is not None:
                writer.figure("modes.png", pdyn.mode_shapes(model, r.activation.x, dyn["modes"]))
            if dyn.get("buckling"):
                writer.figure("buckling_modes.png", pdyn.buckling_shapes(model, r.cases, dyn["buckling"]))
        if dyn.get("stability"):
            from bendact_cli.plots import dynamics as pdyn

            writer.figure("stability_paths.png", pdyn.load_paths(dyn["stability"], r.arch.station_nodes()))
    t3 = time.perf_counter()
    doc = result_document("verify", spec.model_dump(mode="json"), outcome.status, _summary(problem, outcome),
                          {"spec": t1 - t0, "analysis": t2 - t1, "output": t3 - t2, **{f"engine_{k}": v for k, v in r.timings.items()}},
                          outcome.message, spec_path=str(spec_path))
    from bendact_cli.io.report import add_report

    add_report(writer, _report(spec, spec_path, doc, outcome))
    writer.json("result.json", doc)
    writer.commit()
    if not quiet:
        if outcome.checks:
            _print_table(outcome)
        if r.activation is not None:
            console.print(f"activation: T0 = {r.cable_force_outer / 1e3:.4g} kN, T1/T0 = {r.cable_force_ratio:.4g}, "
                          f"a = {r.span:.4g} m, f/a = {r.rise_to_span:.4g} "
                          f"({r.newton_iterations} Newton iterations, {1e3 * r.timings.get('total', 0):.0f} ms)")
        console.print(f"{outcome.message}; outputs in {out_dir}")
    if outcome.exit_code == 3:
        from bendact_cli.cli.common import err_console

        err_console.print(f"[bold red]error:[/] not converged: {outcome.message}", soft_wrap=True)
    return outcome.exit_code


def register(app: typer.Typer) -> None:
    @app.command("verify")
    def verify(
        spec: Path = spec_argument("verify"),
        out: Optional[Path] = out_option("verify"),
        figures: bool = figures_option(),
        quiet: bool = quiet_option(),
    ) -> None:
        """Nonlinear analysis of a tied arch (activation by cable prestress + Eurocode load cases) and its
        limit-state checks. Exit 0 all pass, 1 a check fails, 2 bad input, 3 no convergence."""
        run_command(lambda: verify_command(spec, out, not figures, quiet))
