"""The backstepping control law exactly as printed in section 3, step 3.

With the errors e = master - slave (eq. 4), k2 = 0, w2 = e2 + k1 e3 and w3 = e1:

    U = -a F(z_t) + a F(z_t - e3) + k3 w3 + (k1^2 - b k1 + d k1) w2
        + (d k1 - k1 + b k1^2 - k1^3 - 2 d k1^2 - d^2 k1) e3

The printed derivation is inconsistent in places (docs/derivation-notes.md);
this is the printed law, not a corrected one.
"""

from __future__ import annotations

from numba.extending import register_jitable

from colpitts_core.model import nonlinearity


@register_jitable
def law_coefficients(k1, b, d):
    """The law's coefficients (c_w2, c_e3) of w2 and e3 for the gain ``k1`` and the parameters ``b``, ``d``.

    c_w2 = k1^2 - b k1 + d k1 and c_e3 = d k1 - k1 + b k1^2 - k1^3 - 2 d k1^2 - d^2 k1, as printed; the closed form
    (``closed_form.error_dynamics_matrix``) uses the same two.
    """
    c_w2 = k1 * k1 - b * k1 + d * k1
    c_e3 = d * k1 - k1 + b * k1 * k1 - k1 * k1 * k1 - 2.0 * d * k1 * k1 - d * d * k1
    return c_w2, c_e3


@register_jitable
def control_input(xm, ym, zm, xs, ys, zs, k1, k3, params):
    """U from the master state (xm, ym, zm), the slave state (xs, ys, zs), the gains and ``params``.

    ``params`` is the tuple ``(a, b, c, d, e)`` of the nominal oscillator parameters
    (``ColpittsParams.as_tuple()``), as ``rk4_step`` takes them; the law does not use c.
    Works elementwise on floats or numpy arrays. ``F(z_t - e3)`` is evaluated
    as ``F(zs)``: z_t - e3 is the slave's z by definition of e3, and using it
    directly spares the rounding of subtracting e3 back off.
    """
    return control_input_given(xm, ym, zm, xs, ys, zs, k1, k3, law_coefficients(k1, params[1], params[3]), params)


@register_jitable
def control_input_given(xm, ym, zm, xs, ys, zs, k1, k3, coefficients, params):
    """``control_input`` with the law's coefficients ``(c_w2, c_e3) = law_coefficients(k1, b, d)`` given.

    They depend on k1 alone: the batch kernel computes them once per candidate, not at every step.
    """
    a, _, _, _, e = params
    c_w2, c_e3 = coefficients
    e1 = xm - xs
    e2 = ym - ys
    e3 = zm - zs
    w2 = e2 + k1 * e3
    w3 = e1
    return -a * nonlinearity(zm, e) + a * nonlinearity(zs, e) + k3 * w3 + c_w2 * w2 + c_e3 * e3
