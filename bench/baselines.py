"""Straightforward per-candidate ``scipy.integrate.solve_ivp`` versions of the objective.

``solve_ivp_tss``: the same sampled-data scheme as the core (U_k from the states at t_k, held over
the step), but each step integrated by ``solve_ivp`` (RK45, tight tolerances)
instead of one fixed RK4 step, and the TSS from the step points by the
trapezoid rule. It is the yardstick the batch evaluator's speed is quoted
against; it agrees with the core to the accuracy of RK4 at h (checked in
tests/test_core_batch.py).

``solve_ivp_tss_continuous``: what a first scipy version of the tuner would write, one ``solve_ivp`` call over
the whole horizon with the law inside the right-hand side (U continuous, not held: another problem than the
core's by the hold's O(h) effect), the states read at the step points, the TSS by the same trapezoid rule.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from colpitts_core.control import control_input
from colpitts_core.cost import tss
from colpitts_core.model import vector_field
from colpitts_core.scenario import Scenario


def _coupled(t: float, y: np.ndarray, params, u: float) -> np.ndarray:
    out = np.empty(6)
    out[:3] = vector_field(t, y[:3], (params, 0.0))
    out[3:] = vector_field(t, y[3:], (params, u))
    return out


def solve_ivp_tss(k1: float, k3: float, scenario: Scenario, *, rtol: float = 1e-10, atol: float = 1e-12) -> float:
    """TSS of one candidate, integrating every held-input step with ``solve_ivp``."""
    params = scenario.params.as_tuple()
    n, h = scenario.n_steps, scenario.dt
    states = np.empty((n + 1, 6))
    states[0] = (*scenario.master_x0, *scenario.slave_x0)
    for k in range(n):
        y = states[k]
        u = control_input(*y, k1, k3, params) if k >= scenario.enable_step else 0.0
        sol = solve_ivp(
            _coupled, (k * h, (k + 1) * h), y, method="RK45", rtol=rtol, atol=atol, args=(scenario.params, float(u))
        )
        states[k + 1] = sol.y[:, -1]
    return tss(states[:, :3], states[:, 3:], dt=h, start_step=scenario.enable_step)


def solve_ivp_tss_continuous(k1: float, k3: float, scenario: Scenario, *, rtol: float, atol: float) -> float:
    """TSS of one candidate under the continuous law (controller on from t = 0), one ``solve_ivp`` call."""
    if scenario.enable_step != 0:
        raise ValueError("the continuous loop runs the law from t = 0")
    params = scenario.params.as_tuple()

    def closed_loop(t: float, y: np.ndarray) -> np.ndarray:
        return _coupled(t, y, scenario.params, float(control_input(*y, k1, k3, params)))

    n, h = scenario.n_steps, scenario.dt
    sol = solve_ivp(
        closed_loop,
        (0.0, n * h),
        (*scenario.master_x0, *scenario.slave_x0),
        method="RK45",
        rtol=rtol,
        atol=atol,
        t_eval=np.arange(n + 1) * h,
    )
    states = sol.y.T
    return tss(states[:, :3], states[:, 3:], dt=h)


def matched_rtol(k1: float, k3: float, scenario: Scenario, *, batch_tss: float) -> tuple[float, float, float]:
    """(rtol, its TSS error, the batch path's TSS error): the loosest ``solve_ivp_tss`` tolerance in 1e-6..1e-9
    whose relative TSS error against a tight solution (rtol 1e-12) is at most that of ``batch_tss``, the batch
    path's TSS of the same candidate: both sides as accurate."""
    tight = solve_ivp_tss(k1, k3, scenario, rtol=1e-12, atol=1e-14)
    batch_error = abs(batch_tss - tight) / tight
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9):
        error = abs(solve_ivp_tss(k1, k3, scenario, rtol=rtol, atol=rtol * 1e-2) - tight) / tight
        if error <= batch_error:
            return rtol, error, batch_error
    return 1e-9, float("nan"), batch_error
