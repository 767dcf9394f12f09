"""The run report: ``report.md`` and ``report.html`` beside every command's results (issue #11).

The page an engineer attaches to a design note: what was computed and by which method (with the
thesis reference), the inputs in engineering units, the key results, the limit-state checks with
their margins, and the figures. Each command fills one small :class:`Report` and hands it to
:func:`add_report`, which stages both files in the command's :class:`~bendact_cli.io.writers.RunOutput`:
they are written with the other outputs, atomically, by the same commit.

``report.md`` links the figures (relative file names, so the folder moves as a whole);
``report.html`` embeds them as base64 PNG and needs no other file.
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

REPORT_MD = "report.md"
REPORT_HTML = "report.html"

#: SI unit -> (engineering unit, factor SI -> engineering) for the report's numbers
_ENGINEERING = {
    "N": ("kN", 1e-3), "N m": ("kN m", 1e-3), "N/m": ("kN/m", 1e-3), "N m^2": ("kN m^2", 1e-3),
    "N/m^3": ("kN/m^3", 1e-3), "m^2": ("mm^2", 1e6), "m^4": ("cm^4", 1e8), "rad": ("deg", 180.0 / math.pi),
    "1": ("", 1.0), "-": ("", 1.0),
}


_MAX_LIST = 8


def _number(value: float) -> str:
    if value == 0.0:
        return "0"
    return f"{value:.5g}"


def engineering(value: Any, unit: str | None) -> str:
    """``value`` (SI, in ``unit``) as text in engineering units: N -> kN, N m -> kN m, Pa -> kN/m^2
    (loads, below 0.1 MPa), MPa (strengths) or GPa (moduli, from 10 GPa), m -> mm below 1 m, rad -> deg;
    lists element-wise (long ones shortened), other values as text.

    >>> engineering(11678.0, "N"), engineering(30e9, "Pa"), engineering(0.01, "m")
    ('11.68 kN', '30 GPa', '10 mm')
    """
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return "-" if value is None else str(value).lower() if isinstance(value, bool) else value
    if isinstance(value, (list, tuple)):
        if not value:
            return "[]"
        shown = value[:3] if len(value) > _MAX_LIST else value
        more = [f"... ({len(value)} values)"] if len(value) > _MAX_LIST else []
        parts = [engineering(v, unit) for v in shown]
        common = {p.split(" ", 1)[1] for p in parts if " " in p}
        scalars = not any(isinstance(v, (list, tuple)) for v in shown)
        if scalars and len(common) == 1 and all(" " in p for p in parts):  # one unit: "[1, 2, 3] m"
            return "[" + ", ".join([p.split(" ", 1)[0] for p in parts] + more) + "] " + common.pop()
        return "[" + ", ".join(parts + more) + "]"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(v):
        return "-"
    unit = unit or ""
    if unit == "Pa":
        a = abs(v)
        eng, factor = ("kN/m^2", 1e-3) if a < 1e5 else ("MPa", 1e-6) if a < 1e10 else ("GPa", 1e-9)
    elif unit == "m":
        eng, factor = ("mm", 1e3) if 0 < abs(v) < 1.0 else ("m", 1.0)
    else:
        eng, factor = _ENGINEERING.get(unit, (unit, 1.0))
    return f"{_number(v * factor)} {eng}".strip()


@dataclass
class Report:
    """What a command reports (every value already text, or SI with its unit for :func:`engineering`).

    Attributes
    ----------
    command, title: ``"verify"``, the run's name (the spec's name or file stem).
    status, message: as in result.json.
    methods: one line per method used, each with its thesis (or published) reference.
    inputs: ``(quantity, value, SI unit)`` rows; ``unit`` None for text values.
    results: ``(quantity, value, SI unit)`` rows of the key results.
    checks: ``(stage, [(check, at, value, limit, margin, passed), ...])`` groups, or empty.
    figures: PNG file names of the run, in the order shown.
    notes: extra lines (warnings, what failed).
    """

    command: str
    title: str
    status: str
    message: str = ""
    methods: list[str] = field(default_factory=list)
    inputs: list[tuple[str, Any, str | None]] = field(default_factory=list)
    results: list[tuple[str, Any, str | None]] = field(default_factory=list)
    checks: list[tuple[str, list[tuple[str, str, str, str, str, bool]]]] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def input_rows(echo: Any, units: dict[str, str | None] | None = None, prefix: str = "") -> list[tuple[str, Any, str | None]]:
    """Flatten a spec echo (nested dicts, SI numbers) into ``(dotted key, value, unit)`` rows; ``units``
    maps a dotted key (list indices dropped: ``rods.section.E``) to its SI unit. ``None`` values
    (an option not given) are left out."""
    units = units or {}
    rows: list[tuple[str, Any, str | None]] = []

    def bare(key: str) -> str:
        import re

        return re.sub(r"\[\d+\]", "", key)

    def visit(value: Any, key: str) -> None:
        if value is None:
            return
        if isinstance(value, dict):
            for k, v in value.items():
                visit(v, f"{key}.{k}" if key else str(k))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for i, v in enumerate(value):
                visit(v, f"{key}[{i}]")
        else:
            rows.append((key, value, units.get(bare(key))))

    visit(echo, prefix)
    return rows


def summary_rows(summary: dict, prefix: str = "") -> list[tuple[str, Any, str | None]]:
    """The rows of a result.json ``summary``: ``{"value", "unit"}`` quantities and plain values; nested
    mappings flattened to dotted keys; lists of records (per-stage tables) left to the CSV files."""
    rows: list[tuple[str, Any, str | None]] = []
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and set(value) == {"value", "unit"}:
            rows.append((name, value["value"], value["unit"]))
        elif isinstance(value, dict):
            rows += summary_rows(value, f"{name}.")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            continue
        else:
            rows.append((name, value, None))
    return rows


# --------------------------------------------------------------------------- rendering

def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
    return lines


def _check_table_rows(report: Report) -> list[list[str]]:
    rows = []
    for stage, group in report.checks:
        for name, at, value, limit, margin, passed in group:
            rows.append([stage, name, at or "-", value, limit, margin, "pass" if passed else "FAIL"])
    return rows


CHECK_HEADER = ("stage", "check", "at", "value", "limit", "margin", "result")


def _counts(report: Report) -> str:
    rows = _check_table_rows(report)
    failed = sum(r[-1] == "FAIL" for r in rows)
    return f"{len(rows) - failed} of {len(rows)} checks pass" + (f", {failed} fail" if failed else "")


def report_markdown(report: Report) -> str:
    """``report.md``: figures as relative links."""
    out = [f"# bendact {report.command}: {report.title}", "",
           f"Status: **{report.status}**" + (f" - {report.message}" if report.message else ""), ""]
    if report.methods:
        out += ["## Methods", ""] + [f"- {m}" for m in report.methods] + [""]
    if report.inputs:
        out += ["## Inputs", ""] + _md_table(("input", "value"), ((k, engineering(v, u)) for k, v, u in report.inputs))
        out.append("")
    if report.results:
        out += ["## Results", ""] + _md_table(("quantity", "value"),
                                              ((k, engineering(v, u)) for k, v, u in report.results))
        out.append("")
    if report.checks:
        out += ["## Limit-state checks", "", _counts(report) + " (margin: distance to the limit, relative to it).", ""]
        out += _md_table(CHECK_HEADER, _check_table_rows(report)) + [""]
    if report.notes:
        out += ["## Notes", ""] + [f"- {n}" for n in report.notes] + [""]
    if report.figures:
        out += ["## Figures", ""]
        for name in report.figures:
            out += [f"![{name}]({name})", ""]
    return "\n".join(out).rstrip("\n") + "\n"


_CSS = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;color:#222}"
        "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:0.2em 0.6em}"
        "th{background:#eee}td.num{text-align:right;font-variant-numeric:tabular-nums}"
        ".fail{color:#b00;font-weight:bold}.pass{color:#070}img{max-width:100%;margin:0.5em 0}")


def _html_table(header: Sequence[str], rows: Iterable[Sequence[str]], numeric: Sequence[int] = ()) -> list[str]:
    out = ["<table>", "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"]
    for row in rows:
        cells = []
        for j, c in enumerate(row):
            cls = ' class="num"' if j in numeric else ""
            if c in ("pass", "FAIL") and j == len(row) - 1:
                cls = f' class="{c.lower()}"'
            cells.append(f"<td{cls}>{html.escape(str(c))}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    return out + ["</table>"]


def report_html(report: Report, images: dict[str, bytes]) -> str:
    """``report.html``: one self-contained page, the figures embedded as base64 PNG (``images``: file
    name -> PNG bytes; a figure missing from it is linked instead)."""
    title = f"bendact {report.command}: {report.title}"
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
           f"<h1>{html.escape(title)}</h1>",
           f"<p>Status: <b>{html.escape(report.status)}</b>"
           + (f" - {html.escape(report.message)}" if report.message else "") + "</p>"]
    if report.methods:
        out += ["<h2>Methods</h2>", "<ul>"] + [f"<li>{html.escape(m)}</li>" for m in report.methods] + ["</ul>"]
    if report.inputs:
        out += ["<h2>Inputs</h2>"] + _html_table(("input", "value"),
                                                 ((k, engineering(v, u)) for k, v, u in report.inputs), (1,))
    if report.results:
        out += ["<h2>Results</h2>"] + _html_table(("quantity", "value"),
                                                  ((k, engineering(v, u)) for k, v, u in report.results), (1,))
    if report.checks:
        out += ["<h2>Limit-state checks</h2>", f"<p>{html.escape(_counts(report))} (margin: distance to the limit, "
                "relative to it).</p>"] + _html_table(CHECK_HEADER, _check_table_rows(report), (3, 4, 5))
    if report.notes:
        out += ["<h2>Notes</h2>", "<ul>"] + [f"<li>{html.escape(n)}</li>" for n in report.notes] + ["</ul>"]
    if report.figures:
        out.append("<h2>Figures</h2>")
        for name in report.figures:
            data = images.get(name)
            src = (f"data:image/png;base64,{base64.b64encode(data).decode('ascii')}" if data is not None
                   else html.escape(name))
            out.append(f'<figure><img src="{src}" alt="{html.escape(name)}"><figcaption>{html.escape(name)}'
                       "</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def add_report(output: Any, report: Report) -> None:
    """Stage ``report.md`` and ``report.html`` in ``output`` (a :class:`~bendact_cli.io.writers.RunOutput`);
    the figures listed are those of ``report.figures`` that the run staged (PNG files), and all of
    the run's PNG files if the report lists none."""
    staged = output.names
    pngs = [n for n in staged if n.endswith(".png")]
    report.figures = [n for n in report.figures if n in staged] if report.figures else pngs
    output.text(REPORT_MD, report_markdown(report))
    output.text(REPORT_HTML, report_html(report, {n: output.data(n) for n in report.figures}))
