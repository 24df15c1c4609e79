"""Composite Gauss–Legendre rules graded towards both ends of ``[0, 1]``.

The bundle's solutions have boundary layers of width ``1/|r|`` at the base and tip
(``|r| ~ sqrt(mu)`` or ``Sp``); geometric panels down to a fraction of that width make
a 16-point rule per panel exact to rounding for any ``mu <= 1e8``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["breakpoints", "graded_rule"]

_X16, _W16 = np.polynomial.legendre.leggauss(16)


def breakpoints(layer_width: float) -> np.ndarray:
    """Panel edges on [0, 1], geometric (ratio 4) towards each end down to ``layer_width/8``."""
    edges = [0.0]
    w = max(min(layer_width, 0.25), 1e-12) / 8.0
    left = []
    while w < 0.25:
        left.append(w)
        w *= 4.0
    left = left + [0.25, 0.5]
    edges += left
    edges += [1.0 - x for x in reversed(left[:-1])] + [1.0]
    return np.unique(np.array(edges))


def graded_rule(layer_width: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the graded composite rule on [0, 1]."""
    e = breakpoints(layer_width)
    a, b = e[:-1, None], e[1:, None]
    nodes = 0.5 * (a + b) + 0.5 * (b - a) * _X16
    weights = 0.5 * (b - a) * _W16
    return nodes.ravel(), weights.ravel()
