"""Verifier: confirms a Design by simulation, by a worst adjacent pair and by a statistical audit.

``api`` holds :func:`verify`; ``checks`` the consensus, privacy and accuracy checks;
``claims`` the rate the certificates promise; ``fit`` the measured rates; ``report`` the
result dataclasses, the report text and the figures.

References
----------
Zong et al., Theorem 1 (consensus, full order), Theorem 2 (mean-square rate, full order), Theorems 3 and 8
(differential privacy of the full- and reduced-order protocols); Bichsel et al., S&P 2021.
"""

from dpdesign.analysis.audit import audit
from dpdesign.analysis.pairs.losses import pair_loss
from dpdesign.analysis.pairs.search import worst_pair
from dpdesign.analysis.verification.api import verify
from dpdesign.analysis.verification.claims import claimed_rate
from dpdesign.analysis.verification.fit import verification_steps
from dpdesign.analysis.verification.report import (
    AccuracyCheck, ClassTightness, ConsensusCheck, PrivacyCheck, SwitchingPrivacyCheck, VerificationReport,
)

__all__ = ["ConsensusCheck", "PrivacyCheck", "SwitchingPrivacyCheck", "AccuracyCheck", "ClassTightness", "VerificationReport",
           "verify", "verification_steps", "claimed_rate", "pair_loss", "worst_pair", "audit"]
