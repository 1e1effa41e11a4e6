"""One step of the sampled-data scheme: classical RK4 with the control held.

Every simulation in the project (the reference path, the batch evaluator, the
master and slave nodes) advances an oscillator with this function, so a
node run and an offline run are the same arithmetic step for step.
"""

from __future__ import annotations

from numba.extending import register_jitable

from colpitts_core.model import derivatives


@register_jitable
def rk4_step(x, y, z, u, h, params):
    """Advance eq. (2) by one classical RK4 step of size ``h`` with ``u`` held constant.

    ``params`` is the tuple ``(a, b, c, d, e)`` of the oscillator's parameters (``ColpittsParams.as_tuple()``), as
    ``control_input`` takes them. Returns the state (x, y, z) at t + h. Elementwise on floats or arrays.
    """
    a, b, c, d, e = params
    k1x, k1y, k1z = derivatives(x, y, z, u, a, b, c, d, e)
    k2x, k2y, k2z = derivatives(x + 0.5 * h * k1x, y + 0.5 * h * k1y, z + 0.5 * h * k1z, u, a, b, c, d, e)
    k3x, k3y, k3z = derivatives(x + 0.5 * h * k2x, y + 0.5 * h * k2y, z + 0.5 * h * k2z, u, a, b, c, d, e)
    k4x, k4y, k4z = derivatives(x + h * k3x, y + h * k3y, z + h * k3z, u, a, b, c, d, e)
    sixth = h / 6.0
    return (
        x + sixth * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
        y + sixth * (k1y + 2.0 * k2y + 2.0 * k3y + k4y),
        z + sixth * (k1z + 2.0 * k2z + 2.0 * k3z + k4z),
    )
