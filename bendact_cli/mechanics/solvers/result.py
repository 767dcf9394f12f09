"""The one result type of the mechanics solvers (Newton, dynamic relaxation)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SolverResult", "STATUS_MESSAGES"]

#: status codes (scipy.optimize style)
STATUS_MESSAGES = {
    0: "converged",
    1: "maximum number of iterations / steps reached",
    2: "diverged or singular tangent (mechanism or bifurcation)",
    3: "load/step increment cut below the minimum",
    4: "stalled: no progress of the residual over many kinetic-damping resets (dynamic relaxation)",
}


@dataclass
class SolverResult:
    """Final state and histories of a static solve.

    x: (3, n) positions [m]; frames: (3, 3, n) nodal frames (columns a1, a2, a3).
    success: True when converged (status 0); status: see STATUS_MESSAGES; message: one line.
    iterations: Newton iterations (total over load steps) or DR time steps.
    history: dict of equal-length 1-D arrays, one entry per iteration/step. Keys: "step",
        "residual_norm" (relative, see the solver docstrings), "load_factor", "curve_length" [m],
        "strain_energy" [J], and for DR "kinetic_translational", "kinetic_rotational" [J].
    reactions: (6, n) support reactions [N, N m] (internal - external on held DoFs).
    snapshots: [(step, x (3, n))] shapes at requested steps (DR) or at converged load steps (Newton).
    load_factor: the load factor reached (1.0 when the full load / prescribed motion is applied).
    residual: relative residual of the final state.
    """

    x: np.ndarray
    frames: np.ndarray
    success: bool
    status: int
    message: str
    iterations: int
    history: dict = field(default_factory=dict)
    reactions: np.ndarray | None = None
    snapshots: list = field(default_factory=list)
    load_factor: float = 1.0
    residual: float = float("nan")
    solver: str = ""
    wall_time: float = 0.0

    def history_table(self) -> dict[str, np.ndarray]:
        """The history as a dict of 1-D arrays (for CSV writers)."""
        return {k: np.asarray(v) for k, v in self.history.items()}
