"""Run every shipped config of every available command (the ``make run`` main job).

Configs are ``configs/<command>_<case>.yaml``; each writes to ``<out>/<command>/<config stem>/``.
``verify`` exits 1 when a design fails a check: that is a result, not a failure of
the job.  With ``--figures``, the sweep configs (slow design diagrams) are run too;
without it, configs whose first line is ``# figures-only`` are skipped.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ORDER = ["archgen", "formfind", "verify", "sweep"]


def available_commands() -> list[str]:
    from bendact_cli.cli.app import COMMAND_MODULES

    return [c for c in ORDER if c in COMMAND_MODULES] + [c for c in COMMAND_MODULES if c not in ORDER]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="outputs")
    parser.add_argument("--figures", action="store_true", help="also run figures-only configs")
    parser.add_argument("--workers", type=int, default=2, help="parallel workers for sweeps")
    args = parser.parse_args()
    failures = []
    for command in available_commands():
        for config in sorted((ROOT / "configs").glob(f"{command}_*.yaml")):
            first = config.read_text(encoding="utf-8").splitlines()[:1]
            if first and first[0].strip().startswith("# figures-only") and not args.figures:
                continue
            out = Path(args.out) / command / config.stem
            print(f"bendact {command} {config.relative_to(ROOT)} --out {out}", flush=True)
            argv = [sys.executable, "-m", "bendact_cli", command, str(config), "--out", str(out)]
            if command == "sweep":
                argv += ["--workers", str(args.workers)]
            proc = subprocess.run(argv)
            ok_codes = (0, 1) if command == "verify" else (0,)
            if proc.returncode not in ok_codes:
                failures.append((config.name, proc.returncode))
    if failures:
        for name, code in failures:
            print(f"FAILED: {name} (exit {code})", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
