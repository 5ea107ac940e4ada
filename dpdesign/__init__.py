"""dpdesign: design and verification of observer-based differentially private consensus.

Implements, checks and corrects Zong, Wang, Wang and Zhang, "Observer-based
Differentially Private Consensus for Linear Multi-agent Systems".
"""

from dpdesign.design.accuracy import Accuracy
from dpdesign.design.api import accuracy, analyze, design_gains
from dpdesign.design.record import load_design
from dpdesign.design.result import Condition, Design
from dpdesign.core.errors import (
    BudgetInfeasibleError, DpdesignError, DpdesignInputError, GraphError, InfeasibleDesignError, NotConsensusableError,
    NotDetectableError, NotStabilizableError, SolverFailedError, UnsoundClaimError,
)
from dpdesign.model.network.graph import Network, as_network
from dpdesign.model.switching import SwitchingNetwork, as_switching_network
from dpdesign.analysis.simulation import simulate
from dpdesign.analysis.verification import VerificationReport, verify
from dpdesign.synthesis import critical_gamma, solve_mare
from dpdesign.model.system import System, as_system
from dpdesign.design.stabilizer import NoisyStabilizer, noisy_stabilizer
from dpdesign.tradeoff import (
    AccuracyTradeoff, AmplitudeTradeoff, RateTradeoff, accuracy_tradeoff, amplitude_tradeoff, rate_tradeoff,
)

__version__ = "0.1.0"

__all__ = [
    "design_gains",
    "analyze",
    "load_design",
    "Design",
    "Condition",
    "simulate",
    "verify",
    "VerificationReport",
    "rate_tradeoff",
    "amplitude_tradeoff",
    "RateTradeoff",
    "AmplitudeTradeoff",
    "accuracy",
    "Accuracy",
    "accuracy_tradeoff",
    "AccuracyTradeoff",
    "noisy_stabilizer",
    "NoisyStabilizer",
    "solve_mare",
    "critical_gamma",
    "System",
    "as_system",
    "Network",
    "as_network",
    "SwitchingNetwork",
    "as_switching_network",
    "DpdesignError",
    "DpdesignInputError",
    "GraphError",
    "NotStabilizableError",
    "NotDetectableError",
    "InfeasibleDesignError",
    "NotConsensusableError",
    "BudgetInfeasibleError",
    "SolverFailedError",
    "UnsoundClaimError",
]
