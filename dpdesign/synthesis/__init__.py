"""Gain synthesis: consensus gains K (Riccati or LMI) and observer gains L / Lbar."""

from dpdesign.synthesis.riccati import critical_gamma, riccati_interval, solve_mare
from dpdesign.synthesis.certificates import consensus_radius
from dpdesign.synthesis.consensus import ConsensusGain, consensus_gain, given_consensus_gain
from dpdesign.synthesis.observer import ObserverGain, observer_gain
from dpdesign.synthesis.switched import SwitchingConsensus, switching_consensus_certificate, switching_consensus_gain

__all__ = [
    "solve_mare",
    "critical_gamma",
    "riccati_interval",
    "ConsensusGain",
    "consensus_gain",
    "consensus_radius",
    "given_consensus_gain",
    "ObserverGain",
    "observer_gain",
    "SwitchingConsensus",
    "switching_consensus_gain",
    "switching_consensus_certificate",
]
