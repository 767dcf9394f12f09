"""Shared test fixtures."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# Property-based tests are derandomised so that a run is reproducible (the same examples in CI as
# here); `HYPOTHESIS_PROFILE=explore pytest ...` draws fresh random examples to hunt for new ones.
settings.register_profile("default", derandomize=True, deadline=None)
settings.register_profile("explore", derandomize=False, deadline=None, max_examples=500)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

os.environ.setdefault("MPLBACKEND", "Agg")
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # small dense solves
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
SHARED = ROOT.parent / "shared"


def config_with_changes(tmp_path: Path, config: str, **changes) -> Path:
    """A shipped config with dotted-path changes (``"checks.deflection_ratio": 500``) written to
    ``tmp_path/spec.yaml``; returns its path."""
    import yaml

    data = yaml.safe_load((CONFIGS / config).read_text())
    for dotted, value in changes.items():
        node = data
        keys = dotted.split(".")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = value
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture
def write_yaml(tmp_path):
    """Write YAML text to a file in tmp_path and return its path."""

    def _write(text: str, name: str = "spec.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return _write


class FDOnly:
    """An element group without its analytic tangent: Newton then falls back to the central-difference
    tangent (the test oracle of the analytic tangents)."""

    def __init__(self, g):
        self._g = g

    def __getattr__(self, name):
        if name == "tangent":
            raise AttributeError(name)
        return getattr(self._g, name)
