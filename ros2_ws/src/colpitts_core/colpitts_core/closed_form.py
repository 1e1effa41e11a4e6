"""The continuous-time TSS of the controlled error dynamics, in closed form.

In continuous time the law cancels the nonlinearity exactly (the -aF(z_t) +
aF(z_t - e3) terms of U meet those of eq. 4), so the error obeys e' = A e with

    A = [[-k3, 1 - p, -(p k1 + q)],
         [-1,  -b,    -1         ],
         [ 0,   1,    -d         ]]

where p = k1^2 - b k1 + d k1 and q = d k1 - k1 + b k1^2 - k1^3 - 2 d k1^2 - d^2 k1
are the w2 and e3 coefficients of the law (``control.law_coefficients``; w2 = e2 + k1 e3, w3 = e1). Then

    TSS(T) = integral_0^T |e(t)|^2 dt = e0^T (P - exp(A^T T) P exp(A T)) e0,

with P the solution of the Lyapunov equation A^T P + P A = -I. The sampled-data
scheme holds U over each step, so its TSS converges to this as h -> 0, at first
order (the zero-order hold).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from colpitts_core.control import law_coefficients
from colpitts_core.gains import Gains
from colpitts_core.model import ColpittsParams


def error_dynamics_matrix(gains: Gains, params: ColpittsParams) -> np.ndarray:
    """The matrix A (3, 3) of the closed-loop error dynamics e' = A e."""
    k1, k3, b, d = gains.k1, gains.k3, params.b, params.d
    p, q = law_coefficients(k1, b, d)
    return np.array([[-k3, 1.0 - p, -(p * k1 + q)], [-1.0, -b, -1.0], [0.0, 1.0, -d]])


def tss_closed_form(e0: np.ndarray, gains: Gains, params: ColpittsParams, duration: float) -> float:
    """Continuous-time TSS over [0, duration] from the initial error ``e0`` (3,).

    Raises ``ValueError`` if A is not Hurwitz (the Lyapunov solution would not
    be the integral).
    """
    a_matrix = error_dynamics_matrix(gains, params)
    if np.max(np.linalg.eigvals(a_matrix).real) >= 0.0:
        raise ValueError(f"error dynamics are not asymptotically stable for k1={gains.k1}, k3={gains.k3}")
    p = solve_continuous_lyapunov(a_matrix.T, -np.eye(3))
    phi = expm(a_matrix * duration)
    gram = p - phi.T @ p @ phi
    e0 = np.asarray(e0, dtype=float)
    return float(e0 @ gram @ e0)
