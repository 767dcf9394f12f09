"""Hostile and broken input: a parametrised corpus generated from the shipped configs (issue 10).

Every case runs one command on a mutated spec (or a hostile file) in a forked child process; the
harness kills a child that has not finished within ``TIMEOUT_S`` (the time bound is enforced by the
harness, not asserted on a measured speed).  Each case must end with exit 2 and a one-line
message ``error: <key> (line N): ...`` naming the key the mutation touched (or, for whole-file
cases, the file), never a traceback, never exit 4, and nothing written to the output folder.

Mutations, applied to every key of every config below:
* ``garbage``   -- the value replaced by the string "#garbage#";
* ``unknown``   -- an unknown key added to every mapping;
* ``wrong_type``-- a scalar replaced by a mapping, a list or mapping by a scalar;
* ``nan``       -- numbers replaced by .nan.
The default suite runs two mutations per config and kind and each hostile file with one command;
the slow set (``make test-all``) runs all of them.
Files: /dev/zero, /dev/urandom, a folder, binary content, a 3 MB spec, an alias bomb, 3000-deep
nesting, a recursive alias, a list, an empty file; outputs: --out a file, below a file.
"""

from __future__ import annotations

import copy
import os
import pickle
import re
import signal
import time
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

import bendact_cli.design.archgen  # noqa: F401,E402  what the commands import lazily, imported once
import bendact_cli.design.formfind  # noqa: F401,E402  here so that the forked children do not
import bendact_cli.design.sweep  # noqa: F401,E402  each pay for it
import bendact_cli.design.verify  # noqa: F401,E402
import bendact_cli.plots.sweep  # noqa: F401,E402
from bendact_cli.cli.app import app  # imported once here: the forked children share it
from tests.conftest import CONFIGS

TIMEOUT_S = 30.0  # per case, enforced by killing the child

# command -> shipped configs the corpus is generated from
BASES = {
    "formfind": ["formfind_elastica.yaml", "formfind_bending_torsion.yaml"],
    "verify": ["verify_table24.yaml"],
    "archgen": ["archgen_table12.yaml", "archgen_table16.yaml"],
    "sweep": ["sweep_fig38.yaml", "sweep_fig54.yaml", "sweep_archgen_table16.yaml"],
}
# free text: any string is a valid value there
FREE_TEXT = {"title", "name", "description", "label", "message"}
GARBAGE = "#garbage#"


def _run_in_child(args: list[str], cwd: Path) -> tuple[int | None, str]:
    """Run the CLI in a forked child; (exit code, output), exit code None if killed at the timeout."""
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: never returns into pytest
        code, out = 99, ""
        try:
            os.close(read_fd)
            os.chdir(cwd)
            res = CliRunner().invoke(app, args)
            code, out = res.exit_code, res.output
            if res.exception is not None and not isinstance(res.exception, SystemExit):
                code, out = 98, f"{out}\nuncaught {type(res.exception).__name__}: {res.exception}"
        except BaseException as exc:  # noqa: BLE001 - report anything to the parent
            out = f"harness: {type(exc).__name__}: {exc}"
        finally:
            with os.fdopen(write_fd, "wb") as handle:
                handle.write(pickle.dumps((code, out)))
            os._exit(0)
    os.close(write_fd)
    deadline = time.monotonic() + TIMEOUT_S
    while True:
        done, _ = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os.close(read_fd)
            return None, "timed out"
        time.sleep(0.01)
    with os.fdopen(read_fd, "rb") as handle:
        data = handle.read()
    return pickle.loads(data) if data else (97, "child died without a report")


# --------------------------------------------------------------------------- corpus generation


def _paths(node, prefix=()):
    """Every key path of a YAML data tree (mappings and lists), depth first."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _get(node, path):
    for part in path:
        node = node[part]
    return node


def _set(data, path, value):
    data = copy.deepcopy(data)
    parent = _get(data, path[:-1])
    parent[path[-1]] = value
    return data


def _key(path) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + str(part)
    return out


def _mutations(command: str, config: str, slow: bool):
    """(id, kind, path) of every mutation of ``config``; the spec itself is built in the test."""
    data = _base_data(config)
    for path in _paths(data):
        if not path:
            continue
        value = _get(data, path)
        name = next((p for p in reversed(path) if isinstance(p, str)), "")
        if isinstance(value, dict):
            yield f"unknown@{_key(path)}", "unknown", path
            yield f"wrong_type@{_key(path)}", "scalar", path
        elif isinstance(value, list):
            yield f"wrong_type@{_key(path)}", "mapping", path
        else:
            if name not in FREE_TEXT and not (isinstance(value, bool) and not slow):
                yield f"garbage@{_key(path)}", "garbage", path
            if not isinstance(value, bool):
                yield f"wrong_type@{_key(path)}", "nested", path
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                yield f"nan@{_key(path)}", "nan", path
    yield "unknown@top", "unknown", ()


_BASE_CACHE: dict[str, object] = {}


def _base_data(config: str):
    if config not in _BASE_CACHE:
        _BASE_CACHE[config] = yaml.safe_load((CONFIGS / config).read_text())
    return _BASE_CACHE[config]


def _mutated(config: str, kind: str, path: tuple):
    """The config's data with one mutation; returns (data, key path the error must name)."""
    data = _base_data(config)
    if kind == "unknown":
        return _set(data, path + ("no_such_key",), 1) if path else {**data, "no_such_key": 1}, path + ("no_such_key",)
    value = {"scalar": 7, "mapping": {"a": 1}, "garbage": GARBAGE, "nested": {"a": [1]}, "nan": float("nan")}[kind]
    return _set(data, path, value), path


#: mutations per config and kind in the default suite (evenly spread over the keys); the slow set
#: (``make test-all``) runs every one
PER_KIND_DEFAULT = 2


def _cases(slow: bool):
    out = []
    for command, configs in BASES.items():
        for config in configs:
            by_kind: dict[str, list] = {}
            for name, kind, path in _mutations(command, config, slow):
                by_kind.setdefault(name.split("@")[0], []).append(
                    pytest.param(command, config, kind, path, id=f"{command}:{config[:-5]}:{name}"))
            for cases in by_kind.values():
                if not slow and len(cases) > PER_KIND_DEFAULT:
                    step = len(cases) / PER_KIND_DEFAULT
                    cases = [cases[int(i * step + step / 2)] for i in range(PER_KIND_DEFAULT)]
                out.extend(cases)
    return out


def _write_case(tmp_path: Path, config: str, data) -> Path:
    # files the config refers to (sweep base specs) sit beside it, as in configs/
    for ref in ("archgen_table16.yaml", "verify_table24.yaml"):
        (tmp_path / ref).write_text((CONFIGS / ref).read_text())
    spec = tmp_path / f"case_{config}"
    spec.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True))
    return spec


def _check_refused(code, output, out_dir: Path, key_path=None):
    assert code is not None, "the case did not finish within the time bound"
    assert "Traceback" not in output and "uncaught" not in output, output
    assert code == 2, f"exit {code}: {output}"
    lines = [ln for ln in output.strip().splitlines() if not ln.startswith(("warning:", "note:"))]
    assert len(lines) == 1 and lines[0].startswith("error: "), output
    assert not out_dir.exists(), "a refused run wrote its output folder"
    return lines[0]


def _key_named(message: str, path) -> bool:
    """The message names the mutated key, one of its parents, or a key below it."""
    m = re.match(r"error: (\S+?)(?: \(line \d+\))?: ", message)
    if not m:
        return False
    named = m.group(1)
    full = _key(path)
    return full.startswith(named) or named.startswith(full)


def _args(command: str, spec: Path, out_dir: Path) -> list[str]:
    args = [command, str(spec), "--out", str(out_dir)]
    if command in ("formfind", "sweep"):
        args.append("--no-figures")
    if command == "verify":
        args.append("--no-figures")
    return args


DEFAULT_CASES = _cases(slow=False)
_DEFAULT_IDS = {c.id for c in DEFAULT_CASES}


@pytest.mark.parametrize("command, config, kind, path", DEFAULT_CASES)
def test_mutated_spec_is_refused_naming_its_key(tmp_path, command, config, kind, path):
    data, path = _mutated(config, kind, path)
    spec = _write_case(tmp_path, config, data)
    out_dir = tmp_path / "out"
    code, output = _run_in_child(_args(command, spec, out_dir), tmp_path)
    message = _check_refused(code, output, out_dir)
    assert _key_named(message, path), f"the message does not name {_key(path)}: {message}"
    assert "line " in message, message


@pytest.mark.slow
@pytest.mark.parametrize("command, config, kind, path", [c for c in _cases(slow=True) if c.id not in _DEFAULT_IDS])
def test_mutated_spec_is_refused_naming_its_key_full_set(tmp_path, command, config, kind, path):
    test_mutated_spec_is_refused_naming_its_key(tmp_path, command, config, kind, path)


# --------------------------------------------------------------------------- hostile files

BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))


def _hostile_files(tmp_path: Path) -> dict[str, Path]:
    files = {"dev_zero": Path("/dev/zero"), "dev_urandom": Path("/dev/urandom"), "folder": tmp_path}
    (tmp_path / "binary.yaml").write_bytes(bytes(range(256)) * 4)
    (tmp_path / "huge.yaml").write_text("title: x\n" + "# filler\n" * 350_000)
    (tmp_path / "bomb.yaml").write_text(BOMB)
    (tmp_path / "deep.yaml").write_text("a: " + "[" * 3000 + "]" * 3000 + "\n")
    (tmp_path / "recursive.yaml").write_text("a: &a\n  b: *a\n")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    (tmp_path / "empty.yaml").write_text("")
    (tmp_path / "latin1.yaml").write_bytes("title: caf\xe9\n".encode("latin-1"))
    for name in ("binary", "huge", "bomb", "deep", "recursive", "list", "empty", "latin1"):
        files[name] = tmp_path / f"{name}.yaml"
    return files


HOSTILE = ["dev_zero", "dev_urandom", "folder", "binary", "huge", "bomb", "deep", "recursive", "list", "empty",
           "latin1"]


COMMANDS = list(BASES)


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
@pytest.mark.parametrize("command, kind", [(COMMANDS[i % len(COMMANDS)], kind) for i, kind in enumerate(HOSTILE)])
def test_hostile_spec_files_are_refused(tmp_path, command, kind):
    spec = _hostile_files(tmp_path)[kind]
    out_dir = tmp_path / "out"
    code, output = _run_in_child(_args(command, spec, out_dir), tmp_path)
    _check_refused(code, output, out_dir)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
@pytest.mark.parametrize("command, kind", [(c, k) for i, k in enumerate(HOSTILE) for j, c in enumerate(COMMANDS)
                                           if j != i % len(COMMANDS)])
def test_hostile_spec_files_are_refused_every_command(tmp_path, command, kind):
    test_hostile_spec_files_are_refused(tmp_path, command, kind)


@pytest.mark.parametrize("command", list(BASES))
@pytest.mark.parametrize("where", ["file", "below_file"])
def test_output_folder_that_cannot_be_a_folder_is_refused_before_the_solve(tmp_path, command, where):
    (tmp_path / "afile").write_text("x")
    out_dir = tmp_path / "afile" if where == "file" else tmp_path / "afile" / "sub"
    spec = _write_case(tmp_path, BASES[command][0], _base_data(BASES[command][0]))
    code, output = _run_in_child(_args(command, spec, out_dir), tmp_path)
    assert code == 2 and "--out" in output, output
    assert (tmp_path / "afile").read_text() == "x"


SWEEP_HOSTILE = {
    "base_spec_dev_zero": ("base.spec", "/dev/zero"),
    "base_spec_dev_urandom": ("base.spec", "/dev/urandom"),
    "base_spec_etc_passwd": ("base.spec", "/etc/passwd"),
    "base_spec_missing": ("base.spec", "missing.yaml"),
    "base_spec_folder": ("base.spec", "."),
    "figure_parent": ("figures.0.file", "../escape.png"),
    "figure_absolute": ("figures.0.file", "/tmp/escape.png"),
    "huge_num": ("parameters.0.num", 10_000_000_000),
    "large_grid": ("parameters.0.num", 2_000_000),
    "chunk_zero": ("chunk_size", 0),
}


@pytest.mark.parametrize("case", list(SWEEP_HOSTILE))
def test_hostile_sweep_values_are_refused(tmp_path, case):
    dotted, value = SWEEP_HOSTILE[case]
    data = yaml.safe_load((CONFIGS / "sweep_archgen_table16.yaml").read_text())
    data.setdefault("figures", [{"file": "f.png", "kind": "lines", "x": "x", "y": "y"}])
    path = tuple(int(p) if p.isdigit() else p for p in dotted.split("."))
    spec = _write_case(tmp_path, "sweep_archgen_table16.yaml", _set(data, path, value))
    out_dir = tmp_path / "out"
    code, output = _run_in_child(_args("sweep", spec, out_dir), tmp_path)
    message = _check_refused(code, output, out_dir)
    assert _key_named(message, path) or "parameters" in message, message
    assert not (tmp_path.parent / "escape.png").exists() and not Path("/tmp/escape.png").exists()


def test_duplicate_sweep_figure_files_are_refused(tmp_path):
    data = yaml.safe_load((CONFIGS / "sweep_fig54.yaml").read_text())
    data["figures"].append(copy.deepcopy(data["figures"][0]))
    spec = _write_case(tmp_path, "sweep_fig54.yaml", data)
    code, output = _run_in_child(_args("sweep", spec, tmp_path / "out"), tmp_path)
    message = _check_refused(code, output, tmp_path / "out")
    assert f"figures[{len(data['figures']) - 1}].file" in message


# --------------------------------------------------------------------------- hostile data files

NODES_HEADER = "rod,node,x [m],y [m],z [m]," + ",".join(f"a{j}{c} [-]" for j in (1, 2, 3) for c in "xyz")


def _nodes_csv(kind: str, n_nodes: int = 11) -> bytes | str:
    rows = [f"rod,{i},{i},0,0,1,0,0,0,1,0,0,0,1" for i in range(n_nodes)]
    if kind == "short_row":
        rows[3] = "rod,3,3,0"
    elif kind == "nan":
        rows[4] = rows[4].replace("rod,4,4,", "rod,4,nan,")
    elif kind == "text":
        rows[5] = rows[5].replace("rod,5,5,", "rod,5,five,")
    elif kind == "binary":
        return bytes(range(256)) * 8
    return NODES_HEADER + "\n" + "\n".join(rows) + "\n"


@pytest.mark.parametrize("kind", ["dev_zero", "dev_urandom", "binary", "short_row", "nan", "text", "folder"])
def test_hostile_nodes_csv_is_refused_naming_its_key(tmp_path, kind):
    data = copy.deepcopy(_base_data("formfind_elastica_newton.yaml"))
    target = {"dev_zero": "/dev/zero", "dev_urandom": "/dev/urandom", "folder": str(tmp_path)}.get(kind, "nodes.csv")
    if target == "nodes.csv":
        content = _nodes_csv(kind, data["rods"][0]["n_elements"] + 1)
        (tmp_path / "nodes.csv").write_bytes(content if isinstance(content, bytes) else content.encode())
    data["rods"][0]["geometry"] = {"nodes_csv": {"path": target}}
    spec = _write_case(tmp_path, "formfind_elastica_newton.yaml", data)
    code, output = _run_in_child(_args("formfind", spec, tmp_path / "out"), tmp_path)
    message = _check_refused(code, output, tmp_path / "out")
    assert message.startswith("error: rods[0].geometry.nodes_csv.path (line "), message


@pytest.mark.parametrize("kind", ["dev_urandom", "dev_zero", "binary", "not_json", "non_numeric", "list", "deep"])
def test_hostile_design_json_is_refused_naming_its_key(tmp_path, kind):
    data = copy.deepcopy(_base_data("verify_table24.yaml"))
    target = {"dev_zero": "/dev/zero", "dev_urandom": "/dev/urandom"}.get(kind, "design.json")
    content = {"binary": bytes(range(256)), "not_json": b"{rod_length: 4",
               "non_numeric": b'{"rod_length": 4, "deviator_positions": ["one", 2, 3], "deviator_lengths": [1, 1, 1]}',
               "list": b"[1, 2, 3]", "deep": b"[" * 100_000 + b"]" * 100_000}.get(kind)
    if content is not None:
        (tmp_path / "design.json").write_bytes(content)
    data["design_json"] = target
    spec = _write_case(tmp_path, "verify_table24.yaml", data)
    code, output = _run_in_child(_args("verify", spec, tmp_path / "out"), tmp_path)
    message = _check_refused(code, output, tmp_path / "out")
    assert message.startswith("error: design_json (line "), message
