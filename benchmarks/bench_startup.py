"""Start-up time of ``bendact --help`` and ``bendact COMMAND --help`` (issue #14 goal 3: under 0.3 s).

Each case runs in a fresh interpreter; the best of ``--repeat`` runs is kept, as wall time and as the
child's CPU time (user + sys, less disturbed by other jobs on a shared machine). References put the
numbers in context, measured in the same run (the machine's load moves every figure by up to 3x):
an empty interpreter; ``import typer``; ``import typer.rich_utils`` (typer plus the module that
renders its rich help: rich.console, rich.markdown with markdown_it, rich.traceback with pygments,
all imported at its top whether used or not -- the floor of any typer rich help); a one-command typer
app's ``--help``. ``TYPER_USE_RICH=0`` rows show typer's plain (click-style) help, which skips
rich_utils. ``python -X importtime`` splits each case into the cumulative import time of typer, the
help renderer, pydantic and bendact's own modules.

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
from pathlib import Path
from typing import Optional
import typer
app = typer.Typer(add_completion=False)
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


def run_best(argv: list[str], cwd: Path, repeat: int, env: dict[str, str]) -> tuple[float, float]:
    """(best wall time [s], best child CPU time [s]) of ``repeat`` runs of ``argv`` after one
    uncounted warm-up run (which writes the bytecode cache, if the environment allows it)."""
    best_wall = best_cpu = float("inf")
    for i in range(repeat + 1):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False, env=env)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if i > 0:
            best_wall, best_cpu = min(best_wall, wall), min(best_cpu, cpu)
    return best_wall, best_cpu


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
PLAIN = {"TYPER_USE_RICH": "0"}


def measure(root: Path, repeat: int, trivial: Path, pycache: Path) -> list[tuple[str, float, float]]:
    py, env = sys.executable, cached_env(pycache)
    rows = [("python -c pass", *run_best([py, "-c", "pass"], root, repeat, env)),
            ("python -c 'import typer'", *run_best([py, "-c", "import typer"], root, repeat, env)),
            ("python -c 'import typer.rich_utils'", *run_best([py, "-c", "import typer.rich_utils"], root, repeat, env)),
            ("one-command typer app --help", *run_best([py, str(trivial), "--help"], root, repeat, env))]
    rows.append(("bendact --help", *run_best([py, "-c", BENDACT, "--help"], root, repeat, env)))
    for c in COMMANDS:
        rows.append((f"bendact {c} --help", *run_best([py, "-c", BENDACT, c, "--help"], root, repeat, env)))
    plain = cached_env(pycache, PLAIN)
    rows.append(("TYPER_USE_RICH=0 bendact --help", *run_best([py, "-c", BENDACT, "--help"], root, repeat, plain)))
    rows.append(("TYPER_USE_RICH=0 bendact verify --help",
                 *run_best([py, "-c", BENDACT, "verify", "--help"], root, repeat, plain)))
    no_bytecode = child_env(NO_BYTECODE)
    rows.append(("no bytecode cache: bendact --help", *run_best([py, "-c", BENDACT, "--help"], root, repeat, no_bytecode)))
    rows.append(("no bytecode cache: bendact verify --help",
                 *run_best([py, "-c", BENDACT, "verify", "--help"], root, repeat, no_bytecode)))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=11)
    ap.add_argument("--compare", type=Path, default=None, help="another checkout measured the same way")
    ap.add_argument("--no-record", action="store_true", help="print only, leave RESULTS.md alone")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trivial = Path(tmp) / "one_command.py"
        trivial.write_text(TRIVIAL_APP)
        ours = measure(ROOT, args.repeat, trivial, Path(tmp) / "pycache")
        other = measure(args.compare, args.repeat, trivial, Path(tmp) / "pycache_other") if args.compare else None
        cases = {"--help": ["--help"], **{c: [c, "--help"] for c in COMMANDS}}
        env = cached_env(Path(tmp) / "pycache")
        split = {n: import_split(a, ROOT, env) for n, a in cases.items()}
        env_other = cached_env(Path(tmp) / "pycache_other")
        split_other = {n: import_split(a, args.compare, env_other) for n, a in cases.items()} if args.compare else None

    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [f"## start-up (bench_startup.py, {stamp}, {platform.machine()}, Python {platform.python_version()}, "
             f"best of {args.repeat}, 2 cores shared with other jobs)", "",
             "Fresh interpreter per run, bytecode cached (PYTHONPYCACHEPREFIX in a temporary folder, one "
             "uncounted warm-up run per case) unless the row says otherwise; wall time and the child's CPU time "
             "(user + sys). Goal (#14): under 0.3 s.", ""]
    if other:
        lines += [f"| case | wall [s] | CPU [s] | before: {args.compare} wall [s] | CPU [s] |",
                  "| --- | ---: | ---: | ---: | ---: |"]
        lines += [f"| `{n}` | {w:.3f} | {c:.3f} | {ow:.3f} | {oc:.3f} |" for (n, w, c), (_, ow, oc) in zip(ours, other)]
    else:
        lines += ["| case | wall [s] | CPU [s] |", "| --- | ---: | ---: |"]
        lines += [f"| `{n}` | {w:.3f} | {c:.3f} |" for n, w, c in ours]
    cpu = {n: c for n, _, c in ours}
    floor_cpu, typer_cpu = cpu["python -c 'import typer.rich_utils'"], cpu["python -c 'import typer'"]
    excess = [cpu[f"bendact {c} --help"] - floor_cpu for c in COMMANDS]
    lines += ["", f"Floor: importing typer and its rich help renderer takes {floor_cpu:.3f} s CPU "
              f"(`import typer` {typer_cpu:.3f} s, an empty interpreter "
              f"{cpu['python -c pass']:.3f} s). `bendact --help` costs {cpu['bendact --help'] - floor_cpu:+.3f} s beside it, "
              f"`bendact COMMAND --help` {min(excess):+.3f} to {max(excess):+.3f} s (building the command, rendering "
              "the help, bendact's own modules); the split below shows where it goes."]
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
