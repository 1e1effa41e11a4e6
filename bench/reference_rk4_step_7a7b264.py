"""The pinned reference of the node's scalar step: ``rk4_step`` as of commit 7a7b264, kept verbatim.

``make bench`` (bench/bench_core.py) times the core's ``rk4_step`` on builtin floats against this one in the same
run: 7a7b264 is the commit that took numpy off the scalar path (F as ``v * (v > 0) + 0.0``, 5.2 -> 1.55 us per
step, issue 18's figure), and its step is the yardstick the node's step must keep. Self-contained on purpose: the
functions of that commit's model.py and stepper.py (``nonlinearity``, ``derivatives``, ``rk4_step``, which took the
parameters unpacked), so that a later change to the core cannot move it. Only the imports and this docstring differ
from that commit's files.
"""

from __future__ import annotations

from numba.extending import register_jitable


@register_jitable
def nonlinearity(z, e):
    """F(z) = e - 1 - z for z < e - 1, else 0 (section 2), i.e. max(e - 1 - z, 0).

    ``v * (v > 0)`` is that maximum on floats, arrays and in numba alike; ``+ 0.0`` turns the -0.0 of a
    negative v into the 0.0 that ``max`` gives, so the result is bit for bit ``np.maximum(v, 0.0)``.
    """
    v = e - 1.0 - z
    return v * (v > 0.0) + 0.0


@register_jitable
def derivatives(x, y, z, u, a, b, c, d, e):
    """Right-hand side of eq. (2): (dx/dt, dy/dt, dz/dt) with control ``u`` on dx/dt.

    With ``u = 0`` this is the free oscillator, eqs. (1) and (3).
    """
    dx = y - a * nonlinearity(z, e) + u
    dy = c - x - b * y - z
    dz = y - d * z
    return dx, dy, dz


@register_jitable
def rk4_step(x, y, z, u, h, a, b, c, d, e):
    """Advance eq. (2) by one classical RK4 step of size ``h`` with ``u`` held constant.

    Returns the state (x, y, z) at t + h. Elementwise on floats or arrays.
    """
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
