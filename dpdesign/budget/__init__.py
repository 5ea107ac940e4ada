"""The budget layer: the noise schedule (g_i, c_i) that meets a privacy budget eps_star.

It inverts the accounting of :mod:`dpdesign.privacy` (Theorems 5 and 10 of the paper for its
closed forms, the sound accountant otherwise) with one bracketed root search
(:mod:`dpdesign.budget.decay`), for one fixed graph (:mod:`~dpdesign.budget.fixed`) and for
switching sets (:mod:`~dpdesign.budget.switching`); :mod:`~dpdesign.budget.offset_schedule` picks, on
the budget curve, the schedule that moves the agreement least.
"""

from dpdesign.budget.offset_schedule import accuracy_schedule
from dpdesign.budget.decay import G_MARGIN
from dpdesign.budget.fixed import (
    noise_schedule, paper_decay_full, paper_decay_reduced, paper_design_epsilon, tight_amplitude, tight_decay,
    tight_design_epsilon,
)
from dpdesign.budget.switching import switching_amplitude, switching_decay, switching_noise_schedule

__all__ = [
    "G_MARGIN", "accuracy_schedule", "noise_schedule", "paper_decay_full", "paper_decay_reduced", "paper_design_epsilon",
    "switching_amplitude", "switching_decay", "switching_noise_schedule", "tight_amplitude", "tight_decay",
    "tight_design_epsilon",
]
