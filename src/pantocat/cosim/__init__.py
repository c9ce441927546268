"""Fixed-step co-simulation of Pantograph.fmu and Catenary.fmu (fmpy ``FMU2Slave``).

Front door: :func:`run_scenario` (a :class:`pantocat.scenario.Scenario` in, a
:class:`CosimResult` out); :class:`Cosimulation` for step-level control.
See :mod:`pantocat.cosim.orchestrator` for the coupling schemes and the
stability limit of the explicit mode.
"""

from .orchestrator import (  # __all__: the package re-exports exactly the module's names
    __all__,
    CosimError,
    CosimResult,
    Cosimulation,
    FmuSlave,
    RigidWire,
    EXPLICIT_LIMIT,
    coupling_growth,
    explicit_growth,
    run_scenario,
)
