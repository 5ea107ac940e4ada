"""The design layer: the result types, the privacy-aware search and the user's entry points.

:func:`design_gains` designs gains and noise for a budget, :func:`analyze` prices gains a
user already has, :func:`load_design` rebuilds a saved record; each returns a frozen
:class:`Design` whose named :class:`Condition` s certify it.  Each call parses its arguments
once into a frozen :class:`DesignRequest` (:mod:`dpdesign.design.request`).
"""

from dpdesign.design.api import METHODS, analyze, design_gains
from dpdesign.design.record import load_design
from dpdesign.design.request import DesignRequest
from dpdesign.design.result import Condition, Design

__all__ = ["METHODS", "Condition", "Design", "DesignRequest", "analyze", "design_gains", "load_design"]
