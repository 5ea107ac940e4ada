"""placeholder"""
from __future__ import annotations
import numpy as np
from .triangle import triangle_exponential
def vertex_exponential(norms, idx, g, adj):
    return triangle_exponential(norms, idx, np.ones(idx.size), g, adj)
