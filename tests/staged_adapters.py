"""Adapter that expresses the tied-arch analysis path on the staged engine (tests and benchmarks).

``tied_arch_stages(params, load_cases)``: the planar tied arch as a Structure and its stage list, a thin
call of :func:`bendact_cli.design.tied_arch.tied_arch_stages` (since session 4 both analysis paths run on
the staged engine: design/tied_arch.py generates its structure and stages, and formfind's
``build_structure`` + ``formfind_stages`` live in design/formfind.py). The tests run with
``--import-mode=importlib`` (this folder is not on sys.path): load the module by its path
(``importlib.util.spec_from_file_location``).
"""

from __future__ import annotations


def tied_arch_stages(p, load_cases=(), options=None):
    """(structure, stages, arch) of ``analyse_tied_arch(p, load_cases)``: a thin call of
    :func:`bendact_cli.design.tied_arch.tied_arch_stages` (the tied arch lives on the staged engine since
    the migration; ``options`` a NewtonOptions)."""
    from bendact_cli.design.tied_arch import NewtonOptions
    from bendact_cli.design.tied_arch import tied_arch_stages as stages

    return stages(p, load_cases, NewtonOptions() if options is None else options)
