"""Spec layer: pydantic models of the YAML inputs, unit conversion to SI, loading with located errors."""
