"""The release number, in a module of its own so that the command line reads it without loading the design stack."""

from __future__ import annotations

__all__ = ["__version__"]

#: The release; pyproject.toml's ``version`` says the same.
__version__ = "0.1.0"
