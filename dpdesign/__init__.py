"""dpdesign: design and verification of observer-based differentially private consensus.

Implements, checks and corrects Zong, Wang, Wang and Zhang, "Observer-based
Differentially Private Consensus for Linear Multi-agent Systems".

The public names below are imported on first use (PEP 562): ``import dpdesign`` and
``dpdesign --help`` cost milliseconds, and ``dpdesign.design_gains`` loads the design
stack the first time it is read.
"""

import importlib as _importlib
import typing as _typing

from dpdesign.core.version import __version__ as __version__  # the alias marks a re-export

if _typing.TYPE_CHECKING:  # the same names, eagerly, for type checkers and editors
    from dpdesign.analysis.simulation.api import simulate
    from dpdesign.analysis.verification.api import verify
    from dpdesign.analysis.verification.report import VerificationReport
    from dpdesign.core.errors import (
        BudgetInfeasibleError, DpdesignError, DpdesignInputError, GraphError, InfeasibleDesignError, NotConsensusableError,
        NotDetectableError, NotStabilizableError, SolverFailedError, UnsoundClaimError,
    )
    from dpdesign.design.agreement_offset import Accuracy
    from dpdesign.design.api import accuracy, analyze, design_gains
    from dpdesign.design.composition import compose
    from dpdesign.design.record import load_design
    from dpdesign.design.result import Condition, Design
    from dpdesign.design.stabilizer import NoisyStabilizer, noisy_stabilizer
    from dpdesign.model.network.graph import Network, as_network
    from dpdesign.model.switching import SwitchingNetwork, as_switching_network
    from dpdesign.model.system import System, as_system
    from dpdesign.runtime.fleet import FleetRun, run_fleet
    from dpdesign.synthesis.riccati import critical_gamma, solve_mare
    from dpdesign.tradeoff import (
        AccuracyTradeoff, AmplitudeTradeoff, RateTradeoff, accuracy_tradeoff, amplitude_tradeoff, rate_tradeoff,
    )

#: Each public name and the module that defines it.
_HOME = {
    "design_gains": "dpdesign.design.api",
    "analyze": "dpdesign.design.api",
    "accuracy": "dpdesign.design.api",
    "compose": "dpdesign.design.composition",
    "load_design": "dpdesign.design.record",
    "Design": "dpdesign.design.result",
    "Condition": "dpdesign.design.result",
    "Accuracy": "dpdesign.design.agreement_offset",
    "noisy_stabilizer": "dpdesign.design.stabilizer",
    "NoisyStabilizer": "dpdesign.design.stabilizer",
    "simulate": "dpdesign.analysis.simulation.api",
    "run_fleet": "dpdesign.runtime.fleet",
    "FleetRun": "dpdesign.runtime.fleet",
    "verify": "dpdesign.analysis.verification.api",
    "VerificationReport": "dpdesign.analysis.verification.report",
    "rate_tradeoff": "dpdesign.tradeoff",
    "amplitude_tradeoff": "dpdesign.tradeoff",
    "accuracy_tradeoff": "dpdesign.tradeoff",
    "RateTradeoff": "dpdesign.tradeoff",
    "AmplitudeTradeoff": "dpdesign.tradeoff",
    "AccuracyTradeoff": "dpdesign.tradeoff",
    "solve_mare": "dpdesign.synthesis.riccati",
    "critical_gamma": "dpdesign.synthesis.riccati",
    "System": "dpdesign.model.system",
    "as_system": "dpdesign.model.system",
    "Network": "dpdesign.model.network.graph",
    "as_network": "dpdesign.model.network.graph",
    "SwitchingNetwork": "dpdesign.model.switching",
    "as_switching_network": "dpdesign.model.switching",
    **{name: "dpdesign.core.errors" for name in (
        "DpdesignError", "DpdesignInputError", "GraphError", "NotStabilizableError", "NotDetectableError",
        "InfeasibleDesignError", "NotConsensusableError", "BudgetInfeasibleError", "SolverFailedError", "UnsoundClaimError",
    )},
}

__all__ = [
    "design_gains",
    "analyze",
    "load_design",
    "Design",
    "Condition",
    "simulate",
    "run_fleet",
    "FleetRun",
    "verify",
    "VerificationReport",
    "rate_tradeoff",
    "amplitude_tradeoff",
    "RateTradeoff",
    "AmplitudeTradeoff",
    "accuracy",
    "Accuracy",
    "compose",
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


#: The subpackages and public modules ``dir(dpdesign)`` lists beside ``__all__`` (imported on first use).
_SUBMODULES = ("analysis", "baselines", "bench", "budget", "cli", "core", "design", "examples", "model", "plots", "privacy", "runtime",
               "synthesis", "tradeoff")


def __getattr__(name: str) -> object:
    """Import a public name's module (or a subpackage) on first access and keep the name here (later reads are plain lookups)."""
    if name in _SUBMODULES:
        return _importlib.import_module(f"dpdesign.{name}")
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'dpdesign' has no attribute {name!r}")
    value = getattr(_importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """``__all__`` and the subpackages: what a user may reach, not this module's helpers (``_importlib``, ``_typing``)."""
    return sorted(set(__all__) | set(_SUBMODULES))
