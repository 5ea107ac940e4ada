"""The budget layer: the noise schedule (g_i, c_i) that meets a privacy budget eps_star.

It inverts the accounting of :mod:`dpdesign.privacy` (Corollaries 6 and 11 of the paper for
its closed forms, the sound accountant otherwise) with one bracketed root search, for one
fixed graph and for switching sets.
"""

from dpdesign.budget.fixed import (
    G_MARGIN, noise_schedule, paper_decay_full, paper_decay_reduced, paper_design_epsilon, switching_amplitude,
    switching_noise_schedule, tight_amplitude, tight_decay, tight_design_epsilon,
)

__all__ = [
    "G_MARGIN", "noise_schedule", "paper_decay_full", "paper_decay_reduced", "paper_design_epsilon",
    "switching_amplitude", "switching_noise_schedule", "tight_amplitude", "tight_decay", "tight_design_epsilon",
]
