"""Start-up time of ``bendact --help`` and ``bendact COMMAND --help`` (issue #14 goal 3: under 0.3 s).

Each case runs in a fresh interpreter; the best of ``--repeat`` runs is kept, as wall time and as the
child's CPU time (user + sys, less disturbed by other jobs on a shared machine). Two references put the
numbers in context: an empty interpreter, and a one-command typer app's ``--help`` (the floor that
typer + rich cost whatever bendact does: typer 0.29 builds pydantic adapters for the parameters and
its rich help imports rich.markdown). ``python -X importtime`` splits each ``COMMAND --help`` into
the cumulative import time of typer, the help renderer and bendact's own modules.

    python benchmarks/bench_startup.py                     # this checkout
    python benchmarks/bench_startup.py --compare /work/main  # and another checkout, same cases
"""

from __future__ import annotations

import argparse
import datetime as dt
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _results import record_section

ROOT = Path(__file__).resolve().parent.parent
COMMANDS = ["archgen", "formfind", "verify", "sweep", "optimize", "prototype"]
BENDACT = "import sys; sys.argv[0] = 'bendact'; from bendact_cli.cli.app import main; main()"
TRIVIAL_APP = '''
from pathlib import Path
from typing import Optional
import typer
app = typer.Typer(add_completion=False)
@app.command()
def run(spec: Path, out: Optional[Path] = typer.Option(None, "--out"), quiet: bool = typer.Option(False, "--quiet")):
    """One command."""
app()
'''


def run_best(argv: list[str], cwd: Path, repeat: int) -> tuple[float, float]:
    """(best wall time [s], best child CPU time [s]) of ``repeat`` runs of ``argv``."""
    best_wall = best_cpu = float("inf")
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        best_wall, best_cpu = min(best_wall, wall), min(best_cpu, cpu)
    return best_wall, best_cpu


def import_split(command: str, cwd: Path) -> dict[str, float]:
    """Cumulative import time [s] of the modules that make up ``bendact COMMAND --help``
    (``-X importtime``; each includes what it imports first)."""
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", BENDACT, command, "--help"], cwd=cwd,
                         capture_output=True, text=True, check=False).stderr
    wanted = {"typer": "typer", "rich.console": "rich.console", "typer._adapters": "typer._adapters (pydantic)",
              "typer.rich_utils": "typer.rich_utils", "numpy": "numpy", "scipy": "scipy", "matplotlib": "matplotlib"}
    found: dict[str, float] = {}
    for line in out.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \| *(\S+)$", line)
        if not m:
            continue
        if m.group(3) in wanted:
            found[wanted[m.group(3)]] = int(m.group(2)) * 1e-6
        if m.group(3).startswith("bendact_cli"):  # own code: self times only
            found["bendact_cli.* (self)"] = found.get("bendact_cli.* (self)", 0.0) + int(m.group(1)) * 1e-6
    return found


PARTS = ["typer", "rich.console", "typer._adapters (pydantic)", "typer.rich_utils", "bendact_cli.* (self)",
         "numpy", "scipy", "matplotlib"]


def measure(root: Path, repeat: int, trivial: Path) -> list[tuple[str, float, float]]:
    rows = [("python -c pass", *run_best([sys.executable, "-c", "pass"], root, repeat)),
            ("one-command typer app --help", *run_best([sys.executable, str(trivial), "--help"], root, repeat))]
    rows.append(("bendact --help", *run_best([sys.executable, "-c", BENDACT, "--help"], root, repeat)))
    for c in COMMANDS:
        rows.append((f"bendact {c} --help", *run_best([sys.executable, "-c", BENDACT, c, "--help"], root, repeat)))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--compare", type=Path, default=None, help="another checkout measured the same way")
    ap.add_argument("--no-record", action="store_true", help="print only, leave RESULTS.md alone")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trivial = Path(tmp) / "one_command.py"
        trivial.write_text(TRIVIAL_APP)
        ours = measure(ROOT, args.repeat, trivial)
        other = measure(args.compare, args.repeat, trivial) if args.compare else None
    split = {c: import_split(c, ROOT) for c in COMMANDS}
    split_other = {c: import_split(c, args.compare) for c in COMMANDS} if args.compare else None

    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [f"## start-up (bench_startup.py, {stamp}, {platform.machine()}, Python {platform.python_version()}, "
             f"best of {args.repeat}, 2 cores shared with other jobs)", "",
             "Fresh interpreter per run; wall time and the child's CPU time (user + sys). Goal (#14): under 0.3 s.", ""]
    if other:
        lines += [f"| case | wall [s] | CPU [s] | before: {args.compare} wall [s] | CPU [s] |",
                  "| --- | ---: | ---: | ---: | ---: |"]
        lines += [f"| `{n}` | {w:.3f} | {c:.3f} | {ow:.3f} | {oc:.3f} |" for (n, w, c), (_, ow, oc) in zip(ours, other)]
    else:
        lines += ["| case | wall [s] | CPU [s] |", "| --- | ---: | ---: |"]
        lines += [f"| `{n}` | {w:.3f} | {c:.3f} |" for n, w, c in ours]
    floor_cpu = ours[1][2]
    excess = [c - floor_cpu for n, _, c in ours if n.startswith("bendact ") and n != "bendact --help"]
    lines += ["", f"`bendact COMMAND --help` costs {min(excess):+.3f} to {max(excess):+.3f} s CPU beside the one-command "
              f"typer app ({floor_cpu:.3f} s, the floor of any typer + rich help here); the split below shows "
              "where it goes."]
    parts = PARTS
    lines += ["", "Cumulative import time [s] of the modules of `bendact COMMAND --help` (`python -X importtime`, "
              "one run; each includes what it imports first, 0 = not imported):", "",
              "| command | " + " | ".join(parts) + " |", "| --- |" + " ---: |" * len(parts)]
    lines += [f"| {c} | " + " | ".join(f"{split[c].get(p, 0.0):.3f}" for p in parts) + " |" for c in COMMANDS]
    if split_other:
        lines += [f"| before: {c} | " + " | ".join(f"{split_other[c].get(p, 0.0):.3f}" for p in parts) + " |"
                  for c in COMMANDS]
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_record:
        print(f"recorded in {record_section('start-up', text)}")


if __name__ == "__main__":
    main()
