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

That difference is not how it is computed: P - exp(A^T T) P exp(A T) subtracts two
matrices of size |P| whose difference, the Gramian W(T) = integral_0^T
exp(A^T t) exp(A t) dt, is about T I when T is short against the error's time
scales; rounding errors of size eps |P| in the Lyapunov solution then exceed it and
the "TSS" came out negative (-7.8e-13 for T = 2e-16 s, e0 ~ 100). Instead W is built
by doubling, W(2t) = W(t) + exp(A^T t) W(t) exp(A t), from a t = T / 2^m short
enough (|A| t <= 1/2) that Van Loan's block exponential gives W(t) accurately: every
step adds a positive semi-definite term, nothing cancels, and the result is >= 0.
Each doubling keeps the slow modes' decay over t only to about eps / (|Re lambda_slow| t),
so error dynamics stiffer than ``MAX_STIFFNESS`` (|A| / |Re lambda_slow|; e.g. k3 = 1e300,
where the old formula gave NaN) have no closed form in double precision: ValueError.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from colpitts_core.control import law_coefficients
from colpitts_core.gains import Gains
from colpitts_core.model import ColpittsParams

# |A|_1 / min |Re lambda|: beyond it the doubling keeps the slow modes' decay to worse than about 1e-8 relative.
MAX_STIFFNESS = 1e8


def error_dynamics_matrix(gains: Gains, params: ColpittsParams) -> np.ndarray:
    """The matrix A (3, 3) of the closed-loop error dynamics e' = A e."""
    k1, k3, b, d = gains.k1, gains.k3, params.b, params.d
    p, q = law_coefficients(k1, b, d)
    return np.array([[-k3, 1.0 - p, -(p * k1 + q)], [-1.0, -b, -1.0], [0.0, 1.0, -d]])


def error_gramian(a_matrix: np.ndarray, duration: float) -> np.ndarray:
    """W(T) = integral_0^T exp(A^T t) exp(A t) dt (3, 3), positive semi-definite, by doubling (module docstring)."""
    n = a_matrix.shape[0]
    scale = float(np.linalg.norm(a_matrix, 1)) * duration
    doublings = max(0, int(np.ceil(np.log2(scale / 0.5)))) if scale > 0.5 else 0
    t = duration / 2.0**doublings
    # Van Loan: expm([[-A^T, I], [0, A]] t) = [[., F12], [0, exp(A t)]] with W(t) = exp(A t)^T F12.
    block = np.block([[-a_matrix.T, np.eye(n)], [np.zeros((n, n)), a_matrix]]) * t
    exponential = expm(block)
    phi = exponential[n:, n:]
    gramian = phi.T @ exponential[:n, n:]
    for _ in range(doublings):
        gramian = gramian + phi.T @ gramian @ phi
        phi = phi @ phi
    return 0.5 * (gramian + gramian.T)


def tss_closed_form(e0: np.ndarray, gains: Gains, params: ColpittsParams, duration: float) -> float:
    """Continuous-time TSS over [0, duration] from the initial error ``e0`` (3,): e0^T W(duration) e0 (never
    negative; ``error_gramian``).

    Raises ``ValueError`` if A is not Hurwitz (the error dynamics are not asymptotically stable), or if it is
    stiffer than ``MAX_STIFFNESS`` (no accurate closed form in double precision).
    """
    a_matrix = error_dynamics_matrix(gains, params)
    decay = -np.max(np.linalg.eigvals(a_matrix).real)
    if not decay > 0.0:
        raise ValueError(f"error dynamics are not asymptotically stable for k1={gains.k1}, k3={gains.k3}")
    if np.linalg.norm(a_matrix, 1) > MAX_STIFFNESS * decay:
        raise ValueError(
            f"error dynamics too stiff for a closed form in floating point for k1={gains.k1}, k3={gains.k3}"
        )
    e0 = np.asarray(e0, dtype=float)
    value = float(e0 @ error_gramian(a_matrix, duration) @ e0)
    return max(value, 0.0)  # a sum of positive semi-definite terms: >= 0 but for the last rounding of e0^T W e0
