"""The communication graph and its Laplacian spectrum, one job per module.

- :mod:`~dpdesign.model.network.graph`: :class:`Network`, its validation and :func:`as_network`;
- :mod:`~dpdesign.model.network.undirected`: the exact spectrum or proven bounds of undirected graphs;
- :mod:`~dpdesign.model.network.directed`: the proven region of a digraph's nonzero eigenvalues,
  built from :mod:`~dpdesign.model.network.enclosure` (one diagonal block) and
  :mod:`~dpdesign.model.network.polygon` (hulls and half-plane polygons);
- :mod:`~dpdesign.model.network.left_vector`: strong components and the left null vector r;
- :mod:`~dpdesign.model.network.lanczos`: the randomised Lanczos certificate both large-graph proofs use.

The names below are re-exported for users; code inside dpdesign imports them from the
module that defines them.
"""

from dpdesign.model.network.graph import DENSE_SPECTRUM_LIMIT, Network, as_network
from dpdesign.model.network.undirected import SpectrumBounds, spectral_bounds

__all__ = ["DENSE_SPECTRUM_LIMIT", "Network", "SpectrumBounds", "as_network", "spectral_bounds"]
