"""Base class of every spec model."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class SpecModel(BaseModel):
    """A spec block: unknown keys are rejected, values are immutable after validation."""

    # allow_inf_nan=False: a plain float field (a direction, a factor) refuses .nan and .inf like a quantity
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)
