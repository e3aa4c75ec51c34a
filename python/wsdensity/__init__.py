"""Workspace densities of discretely actuated manipulators on SE(2), as numpy arrays.

A Python front end of the ``wsdensity`` Rust library (the same code as the ``wsdensity``
command line tool)::

    import wsdensity
    m = wsdensity.Manipulator.paper()          # the paper's 8-module truss manipulator
    d = wsdensity.workspace(m)                 # what ``wsdensity workspace`` computes
    d.values.shape                             # (nx, ny, ntheta), float64, = density.npy
    d.x, d.y, d.theta                          # bin centres
    d.metadata                                 # = density.json
    d.save("out/paper")                        # the CLI's files
    plan = wsdensity.IkPlan(m)                 # inverse kinematics (``wsdensity ik``)
    plan.solve((0.1, 1.2, 0.3)).states         # one state per module

Long calls release the GIL and stop on Ctrl-C (``KeyboardInterrupt``). Bad input raises
``ValueError`` with the library's message, a refused allocation ``MemoryError``, file
problems ``OSError``.
"""

from __future__ import annotations

from . import _wsdensity
from ._wsdensity import (
    Density,
    Design,
    IkPlan,
    Manipulator,
    Series,
    Solution,
    Solutions,
    convolve,
    design,
    enumerate,
    fit,
    load,
    power,
    sample,
    workspace,
)
from ._plot import plot

__version__: str = _wsdensity.__version__

__all__ = [
    "Density",
    "Design",
    "IkPlan",
    "Manipulator",
    "Series",
    "Solution",
    "Solutions",
    "convolve",
    "design",
    "enumerate",
    "fit",
    "load",
    "plot",
    "power",
    "sample",
    "workspace",
]
