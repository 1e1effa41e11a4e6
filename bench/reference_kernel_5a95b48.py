"""The pinned reference of the batch kernel: the evaluator of commit 5a95b48, kept verbatim.

``make bench`` times the core's kernel against this one in the same process run (bench/bench_core.py) and fails
below 0.9x. It is self-contained on purpose: the kernel of 5a95b48 (``batch._master_trajectory``,
``batch._tss_kernel``) and the functions it compiled (``model.nonlinearity``, ``model.derivatives``,
``stepper.rk4_step``, ``control.control_input``), as they were at that commit, so that a later change to the core
cannot move the yardstick. Only the imports and this docstring differ from that commit's files. The kernel runs the
ideal loop (no delay, no noise, the slave on the master's parameters); its TSS equals the core's bit for bit there.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.extending import register_jitable


@register_jitable
def nonlinearity(z, e):
    """F(z) = e - 1 - z for z < e - 1, else 0 (section 2), as max(e - 1 - z, 0)."""
    return np.maximum(e - 1.0 - z, 0.0)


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


@register_jitable
def control_input(xm, ym, zm, xs, ys, zs, k1, k3, a, b, d, e):
    """U from the master state (xm, ym, zm) and the slave state (xs, ys, zs).

    Works elementwise on floats or numpy arrays. ``F(z_t - e3)`` is evaluated
    as ``F(zs)``: z_t - e3 is the slave's z by definition of e3, and using it
    directly spares the rounding of subtracting e3 back off.
    """
    e1 = xm - xs
    e2 = ym - ys
    e3 = zm - zs
    w2 = e2 + k1 * e3
    w3 = e1
    c_w2 = k1 * k1 - b * k1 + d * k1
    c_e3 = d * k1 - k1 + b * k1 * k1 - k1 * k1 * k1 - 2.0 * d * k1 * k1 - d * d * k1
    return -a * nonlinearity(zm, e) + a * nonlinearity(zs, e) + k3 * w3 + c_w2 * w2 + c_e3 * e3


@numba.njit(cache=True)
def _master_trajectory(x0, n_steps, h, a, b, c, d, e):
    out = np.empty((n_steps + 1, 3))
    x, y, z = x0[0], x0[1], x0[2]
    out[0, 0], out[0, 1], out[0, 2] = x, y, z
    for k in range(n_steps):
        x, y, z = rk4_step(x, y, z, 0.0, h, a, b, c, d, e)
        out[k + 1, 0], out[k + 1, 1], out[k + 1, 2] = x, y, z
    return out


@numba.njit(parallel=True, cache=True)
def _tss_kernel(k1, k3, master, slave_x0, enable_step, h, a, b, c, d, e, n_blocks):
    # Candidates are the inner loop (structure of arrays), so that LLVM
    # vectorises the step over candidates; blocks of candidates run on the cores.
    n_candidates = k1.shape[0]
    n_steps = master.shape[0] - 1
    out = np.empty(n_candidates)
    for block in numba.prange(n_blocks):
        lo = block * n_candidates // n_blocks
        hi = (block + 1) * n_candidates // n_blocks
        m = hi - lo
        gain1 = k1[lo:hi].copy()
        gain3 = k3[lo:hi].copy()
        xs = np.full(m, slave_x0[0])
        ys = np.full(m, slave_x0[1])
        zs = np.full(m, slave_x0[2])
        q_prev = np.empty(m)
        total = np.zeros(m)
        for _ in range(enable_step):
            for j in range(m):
                xs[j], ys[j], zs[j] = rk4_step(xs[j], ys[j], zs[j], 0.0, h, a, b, c, d, e)
        # |e|^2 at the first controlled step starts the trapezoid sum.
        for j in range(m):
            e1, e2, e3 = master[enable_step, 0] - xs[j], master[enable_step, 1] - ys[j], master[enable_step, 2] - zs[j]
            q_prev[j] = e1 * e1 + e2 * e2 + e3 * e3
        for k in range(enable_step, n_steps):
            xm, ym, zm = master[k, 0], master[k, 1], master[k, 2]
            xn, yn, zn = master[k + 1, 0], master[k + 1, 1], master[k + 1, 2]
            for j in range(m):
                u = control_input(xm, ym, zm, xs[j], ys[j], zs[j], gain1[j], gain3[j], a, b, d, e)
                x, y, z = rk4_step(xs[j], ys[j], zs[j], u, h, a, b, c, d, e)
                xs[j], ys[j], zs[j] = x, y, z
                e1, e2, e3 = xn - x, yn - y, zn - z
                q = e1 * e1 + e2 * e2 + e3 * e3
                total[j] += q_prev[j] + q
                q_prev[j] = q
        for j in range(m):
            out[lo + j] = 0.5 * h * total[j]
    return out
