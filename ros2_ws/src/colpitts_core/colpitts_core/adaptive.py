"""The adaptive law (issue 20): the paper's law plus a certainty-equivalence correction from estimated slave parameters.

Derivation, what it achieves and what it cannot: docs/adaptive-law.md. In short, with the estimates
theta^ = (a^, b^, c^, d^) of the slave's a', b', c', d' and the nominal (master's) a, b, c, d:

    U = U_paper + (a^ - a) F(z_s) + g2 * (-(c^ - c) + (b^ - b) y_s) + g3 * (d^ - d) z_s

where U_paper is ``control.control_input`` and (1, g2, g3) is the row g^T A^-1 / |g|^2, g = A^-1 (1, 0, 0)^T, of the
closed loop's error matrix A (``closed_form.error_dynamics_matrix``): the input that puts the quasi-static error
offset -A^-1 (w - (1, 0, 0)^T v) of the mismatch w at its smallest norm. The matched term (a) is cancelled exactly;
b, c and d enter the e2 and e3 equations, which U does not reach, and no input can cancel them (the doc proves it).

The estimates are updated by a one-step-predictor identifier on the slave's own sampled dynamics: at each
controller step the previous measured slave state S_prev is advanced by ``rk4_step`` with the input applied over
that step and the estimated parameters, and the prediction error eps = S - S_pred corrects the estimates by a
normalised gradient of gain ``gamma`` (``identifier_update``). With gamma = 0 the estimates stay at their initial
(nominal) values and U is the paper's law bit for bit (adding exact zeros).

One definition serves the reference path (floats) and the batch kernel (``register_jitable``), as in ``control``;
``AdaptiveLoop`` is the per-step rule around it (update, then the input) that ``simulate`` and the controller node
share.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba.extending import register_jitable

from colpitts_core.checks import is_real
from colpitts_core.control import control_input_given, law_coefficients
from colpitts_core.model import ColpittsParams, nonlinearity
from colpitts_core.stepper import rk4_step

LAWS = ("paper", "adaptive")
"""The control laws: the paper's (section 3, step 3; the default) and the adaptive one of this module."""

DEFAULT_ADAPTATION_GAIN = 5.0
"""The identifier's gain gamma of ``--law adaptive`` (docs/adaptive-law.md: how it was chosen)."""


OFFSET_WEIGHT = 1.5
"""The identifier's gain on c relative to b (the y channel's regressors are (-y, 1)): about the mean of y^2 on the
attractor, so that both directions of the (b, c) plane converge at about the same rate. With the weight 1, c (whose
regressor is 1) converged about 40x slower than b, and b^ drifted away from b' to make up for c^ meanwhile."""


class InvalidLawError(ValueError):
    """A law setting is out of range; the message names the setting, its value and the bound."""


def adaptation_gain(value: object) -> float:
    """``value`` as a float if it is a finite real >= 0 (not a bool, not a string), else ``InvalidLawError``."""
    if not is_real(value) or not value >= 0.0 or value == float("inf"):
        raise InvalidLawError(f"adaptation gain must be a finite number >= 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Law:
    """Which control law closes the loop, validated at construction; the default is the paper's.

    Attributes
    ----------
    name : {"paper", "adaptive"}
        The paper's law, or the adaptive law of this module.
    adaptation_gain : float
        The identifier's gain gamma >= 0 of the adaptive law; the paper's law adapts nothing and takes 0 only.
    """

    name: str = "paper"
    adaptation_gain: float = 0.0

    def __post_init__(self) -> None:
        if self.name not in LAWS:
            raise InvalidLawError(f"law must be one of {', '.join(LAWS)}, got {self.name!r}")
        object.__setattr__(self, "adaptation_gain", adaptation_gain(self.adaptation_gain))
        if self.name == "paper" and self.adaptation_gain != 0.0:
            raise InvalidLawError(
                f"the paper's law adapts nothing: adaptation gain must be 0, got {self.adaptation_gain!r}"
            )

    @property
    def is_adaptive(self) -> bool:
        return self.name == "adaptive"

    def record(self) -> dict[str, object]:
        """The law as JSON: its name and adaptation gain."""
        return {"name": self.name, "adaptation_gain": self.adaptation_gain}


PAPER_LAW = Law()
"""The paper's law, the default of every ``Scenario``."""


def adaptive_law(gain: float = DEFAULT_ADAPTATION_GAIN) -> Law:
    """The adaptive law with the identifier's gain ``gain``."""
    return Law(name="adaptive", adaptation_gain=gain)


@register_jitable
def feedforward_coefficients(k1, k3, coefficients, b, d):
    """(g2, g3): the correction's weights of the e2 and e3 mismatch (the e1 weight is 1), for the gains and b, d.

    A = [[-k3, 1 - p, -(p k1 + q)], [-1, -b, -1], [0, 1, -d]] with (p, q) = ``coefficients``
    (``control.law_coefficients``). With M = A^-1 and g = M[:, 0]: g_j = (g^T M)_j / |g|^2 for j = 1, 2 (for j = 0
    the ratio is 1 in exact arithmetic; the law uses 1 itself, so that the matched term cancels exactly).
    """
    p, q = coefficients
    a00, a01, a02 = -k3, 1.0 - p, -(p * k1 + q)
    a10, a11, a12 = -1.0, -b, -1.0
    a20, a21, a22 = 0.0, 1.0, -d
    # The adjugate (cofactor transpose) of A; M = adj / det, and the ratio below does not need det.
    c00 = a11 * a22 - a12 * a21
    c01 = a02 * a21 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c10 = a12 * a20 - a10 * a22
    c11 = a00 * a22 - a02 * a20
    c12 = a02 * a10 - a00 * a12
    c20 = a10 * a21 - a11 * a20
    c21 = a01 * a20 - a00 * a21
    c22 = a00 * a11 - a01 * a10
    g0, g1, g2 = c00, c10, c20
    norm = g0 * g0 + g1 * g1 + g2 * g2
    return (g0 * c01 + g1 * c11 + g2 * c21) / norm, (g0 * c02 + g1 * c12 + g2 * c22) / norm


@register_jitable
def adaptive_input(xm, ym, zm, xs, ys, zs, k1, k3, coefficients, feedforward, estimates, params, h):
    """U of the adaptive law: ``control_input_given`` plus the correction from the estimates (a^, b^, c^, d^).

    ``feedforward`` is ``feedforward_coefficients(k1, k3, coefficients, b, d)``, ``params`` the nominal
    ``(a, b, c, d, e)``, ``h`` the step over which U is held. With the estimates equal to the nominal parameters
    the correction is an exact zero. The matched term is F at the half step's predicted z, z_s + (h/2)(y_s - d^ z_s):
    the input is held over the step, so it cancels the mean of (a' - a) F(z_s(t)) over the step to O(h^2) rather
    than its value at the step's start (with F(z_s) itself the loop stopped at a floor of 1.6e-5 for a 10 % off at
    h = 1 ms, proportional to a' - a).
    """
    a, b, c, d, e = params
    a_hat, b_hat, c_hat, d_hat = estimates
    g2, g3 = feedforward
    f_mid = nonlinearity(zs + (0.5 * h) * (ys - d_hat * zs), e)
    correction = (a_hat - a) * f_mid + g2 * ((b_hat - b) * ys - (c_hat - c)) + g3 * ((d_hat - d) * zs)
    return control_input_given(xm, ym, zm, xs, ys, zs, k1, k3, coefficients, params) + correction


@register_jitable
def identifier_update(x_prev, y_prev, z_prev, u_prev, xs, ys, zs, estimates, gamma, h, e):
    """The estimates after one step: (a^, b^, c^, d^) corrected by the prediction error of the slave's last step.

    The prediction is ``rk4_step(S_prev, u_prev, h, (a^, b^, c^, d^, e))``: the previous measured slave state
    advanced with the input applied over the step. With eps = S - prediction and the regressors of each channel
    (x: -F(z) for a; y: -y for b, 1 for c; z: -z for d, at S_prev), each channel's estimates move by
    gamma * phi * eps / (1 + gamma h |phi|^2), the normalised gradient of |eps|^2 (it cannot overshoot for any
    gamma >= 0). gamma = 0 leaves them as they are, bit for bit.
    """
    a_hat, b_hat, c_hat, d_hat = estimates
    px, py, pz = rk4_step(x_prev, y_prev, z_prev, u_prev, h, (a_hat, b_hat, c_hat, d_hat, e))
    f = nonlinearity(z_prev, e)
    gx = gamma / (1.0 + gamma * h * (f * f))
    gy = gamma / (1.0 + gamma * h * (y_prev * y_prev + OFFSET_WEIGHT))
    gz = gamma / (1.0 + gamma * h * (z_prev * z_prev))
    ex, ey, ez = xs - px, ys - py, zs - pz
    return a_hat - gx * f * ex, b_hat - gy * y_prev * ey, c_hat + gy * OFFSET_WEIGHT * ey, d_hat - gz * z_prev * ez


class AdaptiveLoop:
    """The adaptive law's state across the steps of one loop: its estimates and the last measured slave state.

    One rule for every loop that runs the law step by step, the reference path (``simulate``) and the controller
    node: at each active step the estimates are first updated from the slave's last step (``identifier_update``:
    the slave state measured at the step before, advanced with the input applied over it, against the one measured
    now), then U is computed with them (``adaptive_input``). The first active step, and the first after a
    ``pause``, has no step before it to learn from: the estimates stay as they are.

    Parameters
    ----------
    law : Law
        The adaptive law (its ``adaptation_gain`` is gamma); ``law`` may be replaced between steps (a live gain).
    k1, k3 : float
        The backstepping gains (``set_gains`` changes them between steps).
    params : tuple of 5 floats
        The nominal (a, b, c, d, e): the paper's law's, and the estimates' initial values.
    h : float
        The step over which U is held.
    """

    def __init__(self, law: Law, *, k1: float, k3: float, params: tuple[float, ...], h: float) -> None:
        if not law.is_adaptive:
            raise InvalidLawError(f"an adaptive loop needs the adaptive law, got {law.name!r}")
        self.law, self.params, self.h = law, params, h
        self.estimates: tuple[float, float, float, float] = params[:4]
        self._previous: tuple[float, float, float] | None = None
        self.set_gains(k1, k3)

    def set_gains(self, k1: float, k3: float) -> None:
        """Use the gains (k1, k3) from the next step on."""
        self._k1, self._k3 = k1, k3
        self._coefficients = law_coefficients(k1, self.params[1], self.params[3])
        self._feedforward = feedforward_coefficients(k1, k3, self._coefficients, self.params[1], self.params[3])

    def input(self, xm: float, ym: float, zm: float, xs: float, ys: float, zs: float, u_applied: float) -> float:
        """U of an active step from the measured states, the estimates first updated from the slave's last step.

        ``u_applied`` is the input applied over the slave's last step (from the measured slave state before this
        one to this one); it is not read at the first step after the loop was made or paused.
        """
        if self._previous is not None:
            self.estimates = identifier_update(
                *self._previous, u_applied, xs, ys, zs, self.estimates, self.law.adaptation_gain, self.h, self.params[4]
            )
        self._previous = (xs, ys, zs)
        gains = (self._k1, self._k3, self._coefficients, self._feedforward)
        return adaptive_input(xm, ym, zm, xs, ys, zs, *gains, self.estimates, self.params, self.h)

    def pause(self) -> None:
        """A step without the law (the controller off): the estimates hold, and the next active step, whose
        measured step before it was not the law's, does not learn from it."""
        self._previous = None


def rms_error_floor(master: np.ndarray, slave: ColpittsParams, params: ColpittsParams, *, dt: float) -> float:
    """A lower bound on the RMS error |e| over a window, for any input U on dx/dt whatsoever (docs/adaptive-law.md).

    Parameters
    ----------
    master : ndarray, shape (W + 1, 3)
        The master's states over the window, at steps of ``dt``.
    slave, params : ColpittsParams
        The slave's parameters and the master's (nominal) ones.

    Returns
    -------
    float
        max over the e2 and e3 equations of |integral phi r dt| / (||g||_2 sqrt(T)), with the window phi =
        sin^2(pi t / T) and r the mismatch that equation carries on the master's trajectory (e2: -(c' - c) +
        (b' - b) y_m; e3: (d' - d) z_m), g the equation's dual weights (e2: (phi, -phi' + b' phi, phi); e3: (0, phi,
        phi' - d' phi)). Integration by parts and Cauchy-Schwarz give |integral phi r| <= ||g||_2 ||e||_2 for every
        solution, so the RMS error sqrt(||e||_2^2 / T) is at least this. Zero when only a (or e) differs.
    """
    master = np.asarray(master, dtype=float)
    t = np.arange(master.shape[0]) * dt
    duration = t[-1]
    phi = np.sin(np.pi * t / duration) ** 2
    dphi = (np.pi / duration) * np.sin(2.0 * np.pi * t / duration)
    y_m, z_m = master[:, 1], master[:, 2]
    r2 = -(slave.c - params.c) + (slave.b - params.b) * y_m
    r3 = (slave.d - params.d) * z_m
    bound2 = abs(np.trapezoid(phi * r2, dx=dt)) / np.sqrt(
        np.trapezoid(2.0 * phi**2 + (-dphi + slave.b * phi) ** 2, dx=dt)
    )
    bound3 = abs(np.trapezoid(phi * r3, dx=dt)) / np.sqrt(np.trapezoid(phi**2 + (dphi - slave.d * phi) ** 2, dx=dt))
    return float(max(bound2, bound3) / np.sqrt(duration))
