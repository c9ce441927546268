"""pantocat: pantograph-catenary dynamic interaction as FMI 2.0 co-simulation components.

The physics core (``pantocat.fem``, ``pantocat.catenary``, ``pantocat.integrators``,
``pantocat.pantograph``, ``pantocat.contact``, ...) is plain numpy/scipy with no FMI
and no file I/O.  ``pantocat.fmi`` holds the thin FMU adapters, ``pantocat.cosim``
the fixed-step orchestrator.
"""

__version__ = "0.1.0"
