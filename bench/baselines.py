"""A straightforward per-candidate ``scipy.integrate.solve_ivp`` version of the objective.

The same sampled-data scheme as the core (U_k from the states at t_k, held over
the step), but each step integrated by ``solve_ivp`` (RK45, tight tolerances)
instead of one fixed RK4 step, and the TSS from the step points by the
trapezoid rule. It is the yardstick the batch evaluator's speed is quoted
against; it agrees with the core to the accuracy of RK4 at h (checked in
tests/test_core_batch.py).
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
