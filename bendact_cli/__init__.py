"""bendact: design toolchain for bending-active structures (Bessini 2021).

The package is layered (see DESIGN.md): ``cli`` -> ``spec``, ``io``, ``plots``,
``design`` -> ``mechanics``.  Engines in ``mechanics`` and ``design`` are pure.
"""

import os as _os

# Single-threaded BLAS by default (before NumPy is imported): the engines factorise many small dense
# systems, for which BLAS threads only add contention (Newton on a 40-element rod: 0.15 s single-
# threaded vs 7.7 s with default threads on a busy 2-CPU machine). A value set by the user wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
