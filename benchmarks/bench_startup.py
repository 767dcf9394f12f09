"""Start-up time of ``bendact --help`` and ``bendact COMMAND --help`` (issue #14 goal 3: under 0.3 s).

Each case runs in a fresh interpreter; the best of ``--repeat`` runs is kept, as wall time and as the
child's CPU time (user + sys, less disturbed by other jobs on a shared machine). References put the
numbers in context, measured in the same run (the machine's load moves every figure by up to 3x):
an empty interpreter; ``import typer`` (the floor: bendact's help is click's plain formatter, which
typer carries, ``rich_markup_mode=None`` in cli/app.py); ``import typer.rich_utils`` (typer plus the
module that renders its rich help: rich.console, rich.markdown with markdown_it, rich.traceback with
pygments, all imported at its top whether used or not -- what bendact's help cost before, and the
floor of any typer rich help); a one-command typer app's ``--help``, rich (typer's default) and plain.
``python -X importtime`` splits each case into the cumulative import time of typer, the rich help
renderer, pydantic and bendact's own modules.

    python benchmarks/bench_startup.py                     # this checkout
    python benchmarks/bench_startup.py --compare /work/main  # and another checkout, same cases
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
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
import os
from pathlib import Path
from typing import Optional
import typer
app = typer.Typer(add_completion=False, rich_markup_mode=os.environ.get("MARKUP") or None)
@app.command()
def run(spec: Path, out: Optional[Path] = typer.Option(None, "--out"), quiet: bool = typer.Option(False, "--quiet")):
    """One command."""
app()
'''


#: the environment of every run: bytecode cached (in a private folder, not beside the sources) as after
#: ``pip install`` or any second run; this sandbox sets PYTHONDONTWRITEBYTECODE=1, which makes every
#: run compile bendact's own modules again (the "no bytecode cache" rows)
NO_BYTECODE: dict[str, str | None] = {"PYTHONDONTWRITEBYTECODE": "1", "PYTHONPYCACHEPREFIX": None}


def child_env(*changes: dict[str, str | None]) -> dict[str, str]:
    """os.environ with ``changes`` applied in order (None removes a variable)."""
    env = dict(os.environ)
    for change in changes:
        for key, value in change.items():
            if value is None:
                env.pop(key, None)
            else:
                env[key] = value
    return env


def cached_env(pycache: Path, *changes: dict[str, str | None]) -> dict[str, str]:
    """The environment of a run with bytecode cached in ``pycache`` (then ``changes``)."""
    return child_env({"PYTHONDONTWRITEBYTECODE": None, "PYTHONPYCACHEPREFIX": str(pycache)}, *changes)


def run_once(argv: list[str], cwd: Path, env: dict[str, str]) -> tuple[float, float]:
    """(wall time [s], child CPU time [s]) of one run of ``argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def import_split(args: list[str], cwd: Path, env: dict[str, str]) -> dict[str, float]:
    """Cumulative import time [s] of the modules that make up ``bendact ARGS``
    (``-X importtime``; each includes what it imports first). The command module itself has no
    line of its own (app.py loads it with importlib.import_module, which -X importtime does not log);
    what it imports has."""
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", BENDACT, *args], cwd=cwd,
                         capture_output=True, text=True, check=False, env=env).stderr
    wanted = {"typer": "typer", "rich.console": "rich.console", "typer.rich_utils": "typer.rich_utils",
              "rich.markdown": "rich.markdown",
              "numpy": "numpy", "scipy": "scipy", "matplotlib": "matplotlib"}
    found: dict[str, float] = {}
    for line in out.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \| *(\S+)$", line)
        if not m:
            continue
        name = m.group(3)
        if name in wanted:
            found[wanted[name]] = found.get(wanted[name], 0.0) + int(m.group(2)) * 1e-6
        # typer imports pydantic's modules from several places, bendact its own: sums of self times
        for prefix, part in (("pydantic", "pydantic.* (self)"), ("bendact_cli", "bendact_cli.* (self)")):
            if name.split(".")[0] == prefix:
                found[part] = found.get(part, 0.0) + int(m.group(1)) * 1e-6
    return found


PARTS = ["typer", "rich.console", "typer.rich_utils", "rich.markdown", "pydantic.* (self)", "bendact_cli.* (self)",
         "numpy", "scipy", "matplotlib"]


def cases(trivial: Path, pycache: Path) -> list[tuple[str, list[str], dict[str, str]]]:
    """(row label, argv, environment) of every case, bytecode cached in ``pycache`` unless the label
    says otherwise."""
    py, env = sys.executable, cached_env(pycache)
    rows = [("python -c pass", [py, "-c", "pass"], env),
            ("python -c 'import typer'", [py, "-c", "import typer"], env),
            ("python -c 'import typer.rich_utils'", [py, "-c", "import typer.rich_utils"], env),
            ("one-command typer app --help (rich help)", [py, str(trivial), "--help"],
             cached_env(pycache, {"MARKUP": "rich"})),
            ("one-command typer app --help (plain help)", [py, str(trivial), "--help"], env),
            ("bendact --help", [py, "-c", BENDACT, "--help"], env)]
    rows += [(f"bendact {c} --help", [py, "-c", BENDACT, c, "--help"], env) for c in COMMANDS]
    rows += [("bendact --version", [py, "-c", BENDACT, "--version"], env),
             ("bendact formfind --no-such-option (usage error)", [py, "-c", BENDACT, "formfind", "--no-such-option"], env)]
    no_bytecode = child_env(NO_BYTECODE)
    rows += [("no bytecode cache: bendact --help", [py, "-c", BENDACT, "--help"], no_bytecode),
             ("no bytecode cache: bendact verify --help", [py, "-c", BENDACT, "verify", "--help"], no_bytecode)]
    return rows


def measure(roots: list[Path], repeat: int, trivial: Path, tmp: Path) -> list[list[tuple[str, float, float]]]:
    """Per checkout in ``roots``, (label, best wall time [s], best CPU time [s]) of every case over
    ``repeat`` runs after one uncounted warm-up run (which writes the bytecode cache). The runs are
    interleaved -- round after round, case after case, checkout after checkout -- so that the load of
    the shared machine falls alike on every row and checkout."""
    plans = [cases(trivial, tmp / f"pycache_{k}") for k in range(len(roots))]
    best = [[(float("inf"), float("inf")) for _ in plan] for plan in plans]
    for i in range(repeat + 1):
        for j in range(len(plans[0])):
            for k, root in enumerate(roots):
                _, argv, env = plans[k][j]
                wall, cpu = run_once(argv, root, env)
                if i > 0:
                    best[k][j] = (min(best[k][j][0], wall), min(best[k][j][1], cpu))
    return [[(label, *b) for (label, _, _), b in zip(plan, bk)] for plan, bk in zip(plans, best)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=11)
    ap.add_argument("--compare", type=Path, default=None, help="another checkout measured the same way")
    ap.add_argument("--no-record", action="store_true", help="print only, leave RESULTS.md alone")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trivial = Path(tmp) / "one_command.py"
        trivial.write_text(TRIVIAL_APP)
        measured = measure([ROOT] + ([args.compare] if args.compare else []), args.repeat, trivial, Path(tmp))
        ours, other = measured[0], (measured[1] if args.compare else None)
        helps = {"--help": ["--help"], **{c: [c, "--help"] for c in COMMANDS}}
        env = cached_env(Path(tmp) / "pycache_0")
        split = {n: import_split(a, ROOT, env) for n, a in helps.items()}
        env_other = cached_env(Path(tmp) / "pycache_1")
        split_other = {n: import_split(a, args.compare, env_other) for n, a in helps.items()} if args.compare else None

    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [f"## start-up (bench_startup.py, {stamp}, {platform.machine()}, Python {platform.python_version()}, "
             f"best of {args.repeat}, 2 cores shared with other jobs)", "",
             "Fresh interpreter per run, bytecode cached (PYTHONPYCACHEPREFIX in a temporary folder, one "
             "uncounted warm-up run per case) unless the row says otherwise; wall time and the child's CPU time "
             "(user + sys); runs interleaved (round after round, case after case"
             + (", checkout after checkout" if args.compare else "") + "). Goal (#14): under 0.3 s.", ""]
    if other:
        commit = subprocess.run(["git", "-C", str(args.compare), "log", "-1", "--format=%h"], capture_output=True,
                                text=True, check=False).stdout.strip() or "?"
        lines += [f"`before`: the checkout {args.compare} (commit {commit}), measured in the same rounds.", "",
                  f"| case | wall [s] | CPU [s] | before: {args.compare} wall [s] | CPU [s] |",
                  "| --- | ---: | ---: | ---: | ---: |"]
        lines += [f"| `{n}` | {w:.3f} | {c:.3f} | {ow:.3f} | {oc:.3f} |" for (n, w, c), (_, ow, oc) in zip(ours, other)]
    else:
        lines += ["| case | wall [s] | CPU [s] |", "| --- | ---: | ---: |"]
        lines += [f"| `{n}` | {w:.3f} | {c:.3f} |" for n, w, c in ours]
    cpu = {n: c for n, _, c in ours}
    floor_cpu, rich_cpu = cpu["python -c 'import typer'"], cpu["python -c 'import typer.rich_utils'"]
    excess = [cpu[f"bendact {c} --help"] - floor_cpu for c in COMMANDS]
    lines += ["", f"Floor: `import typer` takes {floor_cpu:.3f} s CPU (an empty interpreter "
              f"{cpu['python -c pass']:.3f} s); its rich help renderer would add {rich_cpu - floor_cpu:.3f} s "
              f"(`import typer.rich_utils` {rich_cpu:.3f} s), which bendact's plain help does not import. "
              f"`bendact --help` costs {cpu['bendact --help'] - floor_cpu:+.3f} s beside the floor, "
              f"`bendact COMMAND --help` {min(excess):+.3f} to {max(excess):+.3f} s (building the command, rendering "
              "the help, bendact's own modules); the split below shows where it goes."]
    if other:
        ocpu = {n: c for n, _, c in other}
        worst, oworst = (max(d[f"bendact {c} --help"] for c in COMMANDS) for d in (cpu, ocpu))
        lines += ["", f"Slowest `bendact COMMAND --help`: {worst:.3f} s CPU here, {oworst:.3f} s in {args.compare} "
                  f"(`bendact --help` {cpu['bendact --help']:.3f} against {ocpu['bendact --help']:.3f} s)."]
    parts = PARTS
    lines += ["", "Import time [s] of the modules of `bendact [COMMAND] --help` (`python -X importtime`, one run; "
              "cumulative, i.e. each includes what it imports first, except the self-time sums; 0 = not imported; "
              "rich.markdown is part of typer.rich_utils):", "",
              "| command | " + " | ".join(parts) + " |", "| --- |" + " ---: |" * len(parts)]
    lines += [f"| {c} | " + " | ".join(f"{split[c].get(p, 0.0):.3f}" for p in parts) + " |" for c in split]
    if split_other:
        lines += [f"| before: {c} | " + " | ".join(f"{split_other[c].get(p, 0.0):.3f}" for p in parts) + " |"
                  for c in split_other]
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_record:
        print(f"recorded in {record_section('start-up', text)}")


if __name__ == "__main__":
    main()
