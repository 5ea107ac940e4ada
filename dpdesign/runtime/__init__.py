"""Running a design: the agent of one vehicle or inverter, its plant, its noise and the transports.

``agent`` holds :class:`Agent`, the transport-free state machine of one agent; ``spec`` the
public record of what the agents run (:class:`FleetSpec`); ``plant`` the default linear
plant; ``noise`` the simulator's reproducible noise and the secure noise (operating-system
entropy, OpenDP's Laplace or Gaussian sampler on a grid, and what the grid costs);
``fleet`` :func:`run_fleet` and its :class:`FleetRun`, with the in-process transport;
``peers`` the PEERS record of endpoints and CurveZMQ keys; ``node`` the ZeroMQ node of one
agent and ``program`` the ``dpdesign agent`` program around it; ``zeromq`` the fleet of
agent programs that :func:`run_fleet` starts.
"""

from dpdesign.runtime.agent import Agent
from dpdesign.runtime.fleet import FleetRun, run_fleet
from dpdesign.runtime.noise import SecureNoise, SimulationNoise, noise_scale
from dpdesign.runtime.plant import LinearPlant
from dpdesign.runtime.spec import FleetSpec
from dpdesign.runtime.trace import Fault

__all__ = ["Agent", "Fault", "FleetRun", "FleetSpec", "LinearPlant", "SecureNoise", "SimulationNoise", "noise_scale", "run_fleet"]
