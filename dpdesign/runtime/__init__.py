"""Running a design: the agent of one vehicle or inverter, its plant, its noise and the transports.

``agent`` holds :class:`Agent`, the transport-free state machine of one agent; ``plant`` the
default linear plant; ``noise`` the simulator's reproducible noise and the secure noise
(operating-system entropy, OpenDP's Laplace sampler on a grid, and what the grid costs in
epsilon); ``fleet`` :func:`run_fleet` and its :class:`FleetRun`, with the in-process
transport; ``zeromq`` the ZeroMQ transport on loopback, one operating-system process per agent.
"""

from dpdesign.runtime.agent import Agent
from dpdesign.runtime.fleet import FleetRun, run_fleet
from dpdesign.runtime.noise import SecureNoise, SimulationNoise
from dpdesign.runtime.plant import LinearPlant
from dpdesign.runtime.trace import Fault

__all__ = ["Agent", "Fault", "FleetRun", "LinearPlant", "SecureNoise", "SimulationNoise", "run_fleet"]
