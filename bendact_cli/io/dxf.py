"""The fabrication drawing of the footbridge as DXF text (ezdxf), from
:func:`bendact_cli.design.fabrication.drawing_data`.

Each view is a block, drawn at true size in metres in its own projection, and inserted once in
model space side by side (units: metres, ``$INSUNITS`` = 6):

=================  =========================================  ================================
block              view                                       block coordinates (X, Y)
=================  =========================================  ================================
``ELEVATION``      side view, from z > 0 looking towards -z    (x, y)
``PLAN``           from above, looking down (-y)               (x, -z)
``SECTION_Q1`` ..  the transverse cell at a deviator line,     (z, y)
``SECTION_MID``,   seen from x = 0 looking towards +x
``SECTION_Q3``
=================  =========================================  ================================

So a block's vertices are the erected node coordinates themselves (read back exactly). Layers: one
per member role (ROD, DEVIATOR, STRUT, BRACE, CABLE, DIAGONAL: rods as one polyline each, every other
element a LINE), LABEL (member labels ``member[element]`` as in ``stages.csv`` / ``cut_list.csv``,
at the element midpoints), NODE (a POINT and the node label at each joint), DIMENSION (linear
dimensions, text in mm), TITLE. Plan and elevation show every member; a section shows the members
of its transverse cell (both ends in the cell).
"""

from __future__ import annotations

import io

import numpy as np

__all__ = ["drawing_dxf", "VIEW_AXES", "LAYERS"]

# view -> (global axis index, sign) of the block's X and Y
VIEW_AXES = {"elevation": ((0, 1.0), (1, 1.0)), "plan": ((0, 1.0), (2, -1.0)), "section": ((2, 1.0), (1, 1.0))}
LAYERS = {"ROD": 7, "DEVIATOR": 1, "STRUT": 3, "BRACE": 6, "CABLE": 5, "DIAGONAL": 4, "LABEL": 8, "NODE": 8,
          "DIMENSION": 30, "TITLE": 7}
TEXT_HEIGHT = 0.02      # m (labels); titles 2x, node labels 0.75x
_AXIS = {"x": 0, "y": 1, "z": 2}


def _project(view: str, p) -> tuple:
    (i, si), (j, sj) = VIEW_AXES["section" if view.startswith("section") else view]
    return (si * float(p[i]), sj * float(p[j]))


def _view_members(data, view):
    if not view.startswith("section"):
        return data["members"]
    cell = set(data["sections"][view.split("_", 1)[1]])
    return [m for m in data["members"] if "nodes" in m and set(m["nodes"]) <= cell]


def _draw_view(doc, name, view, data, title):
    blk = doc.blocks.new(name)
    nodes = data["nodes"]
    pts_all = []
    for m in _view_members(data, view):
        layer = m["role"].upper()
        if "polyline" in m:
            pts = [_project(view, nodes[n]) for n in m["polyline"]]
            blk.add_lwpolyline(pts, dxfattribs={"layer": layer})
            mid = pts[len(pts) // 2]
        else:
            a, b = (_project(view, nodes[n]) for n in m["nodes"])
            blk.add_line(a, b, dxfattribs={"layer": layer})
            pts = [a, b]
            mid = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
        pts_all += pts
        blk.add_text(m["label"], height=TEXT_HEIGHT, dxfattribs={"layer": "LABEL"}).set_placement(mid)
    shown = {n for m in _view_members(data, view) for n in m.get("nodes", ())}
    for n in data["joints"]:
        if n in shown:
            p = _project(view, nodes[n])
            blk.add_point(p, dxfattribs={"layer": "NODE"})
            blk.add_text(n, height=0.75 * TEXT_HEIGHT, dxfattribs={"layer": "NODE"}).set_placement(
                (p[0] + 0.01, p[1] - 0.03))
    P = np.array(pts_all) if pts_all else np.zeros((1, 2))
    lo, hi = P.min(axis=0), P.max(axis=0)
    for d in data["dimensions"]:
        if d["view"] != view:
            continue
        a, b = _project(view, nodes[d["a"]]), _project(view, nodes[d["b"]])
        (i, _), (j, _) = VIEW_AXES["section" if view.startswith("section") else view]
        horizontal = _AXIS[d["axis"]] == i
        if horizontal:
            base, angle = (0.5 * (a[0] + b[0]), max(a[1], b[1]) + 0.12), 0.0
        else:
            base, angle = (max(a[0], b[0]) + 0.12, 0.5 * (a[1] + b[1])), 90.0
        dim = blk.add_linear_dim(base=base, p1=a, p2=b, angle=angle, dimstyle="EZDXF",
                                 override={"dimtxt": TEXT_HEIGHT, "dimasz": 0.6 * TEXT_HEIGHT, "dimlfac": 1000.0,
                                           "dimdec": 1, "dimpost": "<> mm", "dimexo": 0.01, "dimexe": 0.01,
                                           "dimgap": 0.005},
                                 dxfattribs={"layer": "DIMENSION"})
        dim.render()
        lo = np.minimum(lo, np.minimum(base, np.minimum(a, b)))
        hi = np.maximum(hi, np.maximum(base, np.maximum(a, b)))
    blk.add_text(title, height=2 * TEXT_HEIGHT, dxfattribs={"layer": "TITLE"}).set_placement(
        (lo[0], hi[1] + 0.1))
    return lo, hi + np.array([0.0, 0.1 + 2 * TEXT_HEIGHT])


def drawing_dxf(data: dict, title: str = "bendact prototype: erected state") -> str:
    """DXF (R2010) text of the drawing (see the module docstring) from ``data`` =
    :func:`~bendact_cli.design.fabrication.drawing_data` (node positions in m)."""
    import ezdxf

    doc = ezdxf.new("R2010", setup=True)
    doc.header["$INSUNITS"] = 6          # metres
    doc.header["$MEASUREMENT"] = 1       # metric
    for layer, color in LAYERS.items():
        doc.layers.add(layer, color=color)
    views = [("ELEVATION", "elevation", "ELEVATION (from z > 0; X = x, Y = y) [m]"),
             ("PLAN", "plan", "PLAN (from above; X = x, Y = -z) [m]")]
    for s in data["sections"]:
        views.append((f"SECTION_{s.upper()}", f"section_{s}",
                      f"SECTION {s} at x = {data['section_x'][s]:.3f} m (from x = 0; X = z, Y = y) [m]"))
    extents = {name: _draw_view(doc, name, view, data, t) for name, view, t in views}
    msp = doc.modelspace()
    # elevation at the origin, the plan below it, the sections to the right of the elevation
    lo_e, hi_e = extents["ELEVATION"]
    msp.add_blockref("ELEVATION", (0.0, 0.0))
    lo_p, hi_p = extents["PLAN"]
    msp.add_blockref("PLAN", (0.0, lo_e[1] - 0.3 - hi_p[1]))
    x0 = hi_e[0] + 0.6
    for name, _, _ in views[2:]:
        lo_s, hi_s = extents[name]
        msp.add_blockref(name, (x0 - lo_s[0], 0.0))
        x0 += hi_s[0] - lo_s[0] + 0.5
    msp.add_text(title, height=3 * TEXT_HEIGHT, dxfattribs={"layer": "TITLE"}).set_placement(
        (0.0, hi_e[1] + 0.25))
    buf = io.StringIO()
    doc.write(buf)
    return buf.getvalue()
