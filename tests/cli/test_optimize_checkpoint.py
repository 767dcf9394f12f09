"""The checkpoint of `bendact optimize` (cli/optimize.py ``Checkpoint``): generations queued by ``save``
and written by one writer thread in order, each whole (appends, then the state by atomic rename); a
write error stops every later write (the state never counts lines that are not there) and is raised;
``load`` gives back what was saved; a resume drops the lines beyond the state's counts by atomic rename."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from bendact_cli.cli import optimize as cli_opt


def _records(g: int, n: int = 3) -> list[dict]:
    return [{"genome": [g + 0.1 * i, 0.5, 1.0 / 3.0], "fitness": 0.1 * g + 0.01 * i, "status": "ok", "message": ""}
            for i in range(n)]


def _save_generations(ck, n_gen: int):
    history = []
    for g in range(n_gen):
        recs = _records(g)
        history.append(float(g))
        ck.save(recs, np.array([r["genome"] for r in recs]), {"best_history": history, "stall": g, "status": None})


def test_queued_generations_are_written_in_order_and_load_back(tmp_path):
    ck = cli_opt.Checkpoint(tmp_path, "h1")
    _save_generations(ck, 7)
    ck.close()
    loaded = cli_opt.Checkpoint(tmp_path, "h1").load()
    cache, gens, state, algorithm = loaded
    assert state["n_generations"] == 7 and state["n_evaluations"] == 21 and state["stall"] == 6
    assert state["best_history"] == [float(g) for g in range(7)] and algorithm is None
    assert [g.tolist() for g in gens] == [[r["genome"] for r in _records(g)] for g in range(7)]
    assert sorted(cache.values(), key=lambda r: r["fitness"]) == [r for g in range(7) for r in _records(g)]
    assert ck.write_time > 0


def test_a_write_error_stops_later_generations_and_is_raised(tmp_path, monkeypatch):
    ck = cli_opt.Checkpoint(tmp_path, "h2")
    original, calls = cli_opt.Checkpoint._append, {"n": 0}

    def failing_append(self, name, lines):
        calls["n"] += 1
        if calls["n"] == 5:   # generation 3's evaluations (two appends a generation)
            raise OSError(28, "No space left on device")
        original(self, name, lines)

    monkeypatch.setattr(cli_opt.Checkpoint, "_append", failing_append)
    _save_generations(ck, 5)
    with pytest.raises(OSError, match="No space left"):
        ck.close()
    state = json.loads((tmp_path / cli_opt.CHECKPOINT_DIR / "state.json").read_text())
    assert state["n_generations"] == 2 and calls["n"] == 5   # nothing written after the failure
    assert state["best_history"] == [0.0, 1.0]   # the GA state at that save, not the one when written
    monkeypatch.setattr(cli_opt.Checkpoint, "_append", original)
    _, gens, _, _ = cli_opt.Checkpoint(tmp_path, "h2").load()
    assert len(gens) == 2


def test_the_next_save_raises_an_earlier_write_error(tmp_path, monkeypatch):
    ck = cli_opt.Checkpoint(tmp_path, "h3")

    def failing_append(self, name, lines):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(cli_opt.Checkpoint, "_append", failing_append)
    _save_generations(ck, 1)
    with pytest.raises(PermissionError):
        for _ in range(200):   # the writer fails soon; a later save raises its error
            _save_generations(ck, 1)
            time.sleep(0.01)
    ck.close(raise_error=False)
    assert not (tmp_path / cli_opt.CHECKPOINT_DIR / "state.json").exists()


def test_resume_drops_lines_beyond_the_state_and_keeps_a_whole_file(tmp_path):
    ck = cli_opt.Checkpoint(tmp_path, "h4")
    _save_generations(ck, 2)
    ck.close()
    folder = tmp_path / cli_opt.CHECKPOINT_DIR
    with (folder / "evaluations.jsonl").open("a") as h:   # what a kill -9 between the appends and the state leaves
        h.write(json.dumps(_records(9)[0]) + "\n" + '{"genome": [0.1, 0.2')
    with (folder / "generations.jsonl").open("a") as h:
        h.write("[[1.0, 2.0")
    cache, gens, _, _ = cli_opt.Checkpoint(tmp_path, "h4").load()
    assert len(cache) == 6 and len(gens) == 2
    for name, n in (("evaluations.jsonl", 6), ("generations.jsonl", 2)):
        text = (folder / name).read_text()
        assert text.endswith("\n") and len(text.splitlines()) == n
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]
