"""Closed-loop Monte Carlo simulation of a Design: :func:`simulate` and its :class:`Simulation`.

``api`` holds :func:`simulate`; ``chunk`` the time loop of one chunk of trials (``fused``:
the whole step as one block product, when the plant's outputs are measured); ``noise``
the reproducible Laplace stream; ``memory`` the memory budget and the chunking;
``signals`` the graph sequences of switching runs.
"""

from dpdesign.analysis.simulation.api import Simulation, simulate
from dpdesign.analysis.simulation.memory import DEFAULT_MAX_MEMORY, memory_needed

__all__ = ["Simulation", "simulate", "DEFAULT_MAX_MEMORY", "memory_needed"]
