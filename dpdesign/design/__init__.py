"""The design layer: the result types, the privacy-aware search and the user's entry points.

:func:`design_gains` designs gains and noise for a budget, :func:`analyze` prices gains a
user already has; both return a frozen :class:`Design` whose named :class:`Condition` s
certify it.
"""

from dpdesign.design.api import METHODS, Condition, Design, analyze, design_gains

__all__ = ["METHODS", "Condition", "Design", "analyze", "design_gains"]
