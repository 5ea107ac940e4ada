"""Which noise stream a design's mechanism draws from: the one door to the simulator's samplers.

The simulator's chunks and the fleet's simulation noise both open their streams here, so a
fleet draws exactly the variates of ``simulate(..., trials=1)``.  Numpy only (with the two
sampler modules it chooses between): an agent program imports it without the simulator.
"""

from __future__ import annotations

from dpdesign.analysis.simulation.gaussian_noise import GaussianNoiseStream
from dpdesign.analysis.simulation.noise import NoiseStream

__all__ = ["open_noise_stream"]


def open_noise_stream(mechanism: str, entropy: int, N: int, n: int, trials: int, t0: int,
                      t1: int) -> NoiseStream | GaussianNoiseStream:
    """The stream of standard variates of trials [t0, t1) for the design's mechanism ("laplace" or "gaussian").

    The one place a stream is chosen: the simulator's chunks open theirs here, and so does
    the fleet's simulation noise (an agent program imports this module, numpy only, and
    draws exactly the variates of ``simulate(..., trials=1)``).
    """
    stream = GaussianNoiseStream if mechanism == "gaussian" else NoiseStream
    return stream(entropy, N, n, trials, t0, t1)
