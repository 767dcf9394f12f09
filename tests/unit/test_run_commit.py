"""One run per output folder, whole or not at all (io/writers.py commit_folder / check_out_dir).

A commit is killed (SIGKILL, no clean-up) or fails (an injected OSError) at every one of its steps,
with the atomic exchange and with the two-rename fallback; afterwards the folder holds exactly the
previous run or exactly the new one, never a mixture, and the next commit leaves no stale siblings.
"""

from __future__ import annotations

import os
import signal
import stat

import pytest

from bendact_cli.errors import SpecError
from bendact_cli.io import writers
from bendact_cli.io.writers import check_out_dir, commit_folder

OLD = {"nodes.csv": b"old nodes\n", "figure.png": b"old png", "checks.json": b"{}\n",
       "result.json": b'{"command": "x", "bendact_version": "0", "run": "old"}\n'}
NEW = {"nodes.csv": b"new nodes\n", "history.csv": b"new history\n",
       "result.json": b'{"command": "x", "bendact_version": "0", "run": "new"}\n'}


def _content(folder):
    if not folder.exists():
        return None
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def _steps(files, exchange=True):
    return (["mkdir"] + [f"write:{n}" for n in files] + ["swap"]
            + ([] if exchange else ["swap2"]) + ["cleanup"])


def _killed_commit(out, files, step, exchange):
    """Run commit_folder in a forked child that SIGKILLs itself just before ``step``."""
    pid = os.fork()
    if pid == 0:  # child
        try:
            if not exchange:
                writers._exchange = lambda a, b: False

            def hook(name):
                if name == step:
                    os.kill(os.getpid(), signal.SIGKILL)

            writers._COMMIT_HOOK = hook
            commit_folder(out, files)
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    return os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL


@pytest.mark.parametrize("exchange", [True, False], ids=["exchange", "two-renames"])
@pytest.mark.parametrize("step_index", range(len(_steps(NEW, exchange=False))))
def test_kill_at_every_commit_step_leaves_one_whole_run(tmp_path, exchange, step_index):
    steps = _steps(NEW, exchange)
    if step_index >= len(steps):
        pytest.skip("the exchange path has one step fewer")
    step = steps[step_index]
    out = tmp_path / "run"
    commit_folder(out, OLD)
    assert _killed_commit(out, NEW, step, exchange), "the child was not killed at its step"
    writers.recover_out_dir(out)  # what the next command does first
    state = _content(out)
    # killed before the new run is in place (including between the two renames of the fallback,
    # whose parked previous run the recovery puts back): the previous run; after: the new one
    assert state == (NEW if step == "cleanup" else OLD)
    # the next run commits cleanly and leaves no stale sibling
    commit_folder(out, NEW)
    assert _content(out) == NEW
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("exchange", [True, False], ids=["exchange", "two-renames"])
@pytest.mark.parametrize("step", _steps(NEW, exchange=False)[:-1])
def test_failure_at_any_step_before_the_swap_keeps_the_previous_run(tmp_path, monkeypatch, exchange, step):
    if exchange and step == "swap2":
        pytest.skip("no second rename with the exchange")
    out = tmp_path / "run"
    commit_folder(out, OLD)
    if not exchange:
        monkeypatch.setattr(writers, "_exchange", lambda a, b: False)

    def hook(name):
        if name == step:
            raise OSError(28, "No space left on device (injected)")

    monkeypatch.setattr(writers, "_COMMIT_HOOK", hook)
    with pytest.raises(OSError, match="injected"):
        commit_folder(out, NEW)
    monkeypatch.setattr(writers, "_COMMIT_HOOK", None)
    writers.recover_out_dir(out)
    assert _content(out) == OLD  # at swap2 the parked previous run is put back by the recovery
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_rerun_replaces_every_file_of_the_previous_run(tmp_path):
    out = tmp_path / "run"
    commit_folder(out, OLD)
    commit_folder(out, NEW)
    assert _content(out) == NEW  # no old figure or checks.json left beside the new result


def test_outputs_follow_the_umask(tmp_path):
    previous = os.umask(0o022)
    try:
        out = commit_folder(tmp_path / "run", NEW)[0].parent
        assert stat.S_IMODE(out.stat().st_mode) == 0o755
        assert {stat.S_IMODE(p.stat().st_mode) for p in out.iterdir()} == {0o644}
        os.umask(0o077)
        commit_folder(tmp_path / "run", OLD)
        assert {stat.S_IMODE(p.stat().st_mode) for p in out.iterdir()} == {0o600}
    finally:
        os.umask(previous)


@pytest.mark.parametrize("name", ["../x.png", "/tmp/x.png", "a/b.png", "..", ""])
def test_file_names_must_be_plain(tmp_path, name):
    with pytest.raises(ValueError, match="plain names"):
        commit_folder(tmp_path / "run", {name: b"x"})
    assert not (tmp_path / "run").exists()


def test_check_out_dir_refuses_what_cannot_or_must_not_be_replaced(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("x")
    with pytest.raises(SpecError, match="is a file"):
        check_out_dir(tmp_path / "file")
    with pytest.raises(SpecError, match="below .* which is a file"):
        check_out_dir(tmp_path / "file" / "sub")
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(SpecError, match="not a bendact run"):
        check_out_dir(other)
    run = tmp_path / "run"
    commit_folder(run, OLD)
    check_out_dir(run)  # a previous run: fine
    (run / "spec.yaml").write_text("kind: x\n")
    with pytest.raises(SpecError, match="lies in the output folder"):
        check_out_dir(run, inputs=(run / "spec.yaml",))
    with pytest.raises(SpecError, match="working folder"):
        check_out_dir(tmp_path)
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        try:
            with pytest.raises(SpecError, match="cannot be written"):
                check_out_dir(locked / "out")
        finally:
            locked.chmod(0o700)
    err = pytest.raises(SpecError, check_out_dir, tmp_path / "file").value
    assert err.key == "--out"
