"""One-entry state memo of an element group (what a Newton iterate computes twice).

The Newton loop evaluates a group's end forces at an iterate and then its tangent at the same
state (and the stages ask for axial forces there too): the memo keeps what was computed from the
state (chords, forces, rotation logs, ...) for the next call with *identical* element states.

Keys: the states' bytes (exact comparison; a -0.0 / 0.0 difference is just a miss) and the
identities of the group's reference arrays (the stages copy groups with ``copy.copy`` and replace
those arrays with ``object.__setattr__``, never edit them in place; the entry holds the arrays, so
their ids stay unique while it lives). The slot is swapped whole, never edited (threads)."""

from __future__ import annotations

import numpy as np


def state_key(*arrays) -> tuple:
    """Exact key of element states: their shapes and bytes."""
    return tuple(a.shape for a in arrays) + tuple(a.tobytes() for a in arrays)


def recall(slot: list, reference: tuple, key: tuple):
    """The payload stored under (reference, key) in ``slot`` (a one-element list), else None."""
    entry = slot[0]
    if entry is None:
        return None
    ref, k, payload = entry
    if len(ref) != len(reference) or not all(r is c for r, c in zip(ref, reference)) or k != key:
        return None
    return payload


def store(slot: list, reference: tuple, key: tuple, payload: tuple) -> tuple:
    """Keep ``payload`` (arrays made read-only: they are handed out again) and return it."""
    for a in payload:
        if isinstance(a, np.ndarray):
            a.setflags(write=False)
    slot[0] = (reference, key, payload)
    return payload
