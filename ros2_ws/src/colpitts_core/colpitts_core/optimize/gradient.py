"""Finite-difference gradients of a whole population, with probes that never leave the box.

For each point x (S of them) and each coordinate j, two probes x + o1 h e_j and
x + o2 h e_j give the derivative by a second-order three-point stencil:

    central   (o1, o2) = (+1, -1):  g_j = (f(x + h e_j) - f(x - h e_j)) / (2h)
    forward   (o1, o2) = (+1, +2):  g_j = (-3 f(x) + 4 f(x + h e_j) - f(x + 2h e_j)) / (2h)
    backward  (o1, o2) = (-1, -2):  g_j = ( 3 f(x) - 4 f(x - h e_j) + f(x - 2h e_j)) / (2h)

Central differences are used wherever x_j - h and x_j + h lie in the box; a
point closer than h to the lower (upper) wall takes the forward (backward)
one-sided stencil, so a probe never leaves the admissible set (k1 = 0 is a wall
the minimum of the tuning problem sits on). All three are exact for quadratics
and cost the same two probes per coordinate, because f(x) is already known;
so a population costs exactly 2 D S evaluations, in one call.
"""

from __future__ import annotations

import numpy as np

from colpitts_core.optimize.bounds import Bounds

# Stencils: probe offsets (in units of h) and weights of (f(x), f(probe 1), f(probe 2)), divided by 2h.
_CENTRAL, _FORWARD, _BACKWARD = 0, 1, 2
_OFFSETS = np.array([[1.0, -1.0], [1.0, 2.0], [-1.0, -2.0]])
_WEIGHTS = np.array([[0.0, 1.0, -1.0], [-3.0, 4.0, -1.0], [3.0, -4.0, 1.0]])


def probe_points(x: np.ndarray, *, bounds: Bounds, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The probes of the gradients at the points ``x`` (S, D).

    Returns
    -------
    probes : ndarray, shape (S * D * 2, D)
        Point i, coordinate j, probe p at row (i * D + j) * 2 + p; all inside ``bounds``
        (which must be wider than 2 ``step`` in every coordinate).
    stencils : ndarray of int, shape (S, D)
        The stencil used for each coordinate of each point, for ``gradient_from_probes``.
    """
    lower, upper = np.asarray(bounds.lower), np.asarray(bounds.upper)
    stencils = np.full(x.shape, _CENTRAL)
    stencils[x - step < lower] = _FORWARD
    stencils[x + step > upper] = _BACKWARD
    n, dim = x.shape
    probes = np.repeat(np.repeat(x[:, None, None, :], dim, axis=1), 2, axis=2)  # (S, D, 2, D)
    rows = np.arange(dim)
    probes[:, rows, :, rows] += step * _OFFSETS[stencils].transpose(1, 0, 2)
    # Rounding of x + offset can land a hair outside a wall the offset was chosen to respect.
    return bounds.clip(probes.reshape(n * dim * 2, dim)), stencils


def gradient_from_probes(f_x: np.ndarray, f_probes: np.ndarray, stencils: np.ndarray, *, step: float) -> np.ndarray:
    """Gradients (S, D) from f at the points (S,), f at the probes (S * D * 2,) and the stencils (S, D)."""
    n, dim = stencils.shape
    values = np.concatenate([np.repeat(f_x[:, None, None], dim, axis=1), f_probes.reshape(n, dim, 2)], axis=2)
    return np.einsum("ijk,ijk->ij", _WEIGHTS[stencils], values) / (2.0 * step)
