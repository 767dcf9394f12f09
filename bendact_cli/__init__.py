"""bendact: design toolchain for bending-active structures (Bessini 2021).

The package is layered (see DESIGN.md): ``cli`` -> ``spec``, ``io``, ``plots``,
``design`` -> ``mechanics``.  Engines in ``mechanics`` and ``design`` are pure.
"""

__version__ = "0.1.0"
