"""The per-candidate reference path of the sampled-data scheme.

At step k (t_k = k h): U_k from the master and slave states at t_k (zero before
the enable step), held over [t_k, t_{k+1}]; each oscillator advanced by one
RK4 step. Straightforward Python, one candidate at a time: the reference the
batch evaluator is checked against, and the offline twin of a node run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colpitts_core.control import control_input
from colpitts_core.cost import tss
from colpitts_core.gains import Gains
from colpitts_core.scenario import Scenario
from colpitts_core.stepper import rk4_step


@dataclass(frozen=True)
class Trajectory:
    """A simulated run: ``t`` (N+1,), ``master`` and ``slave`` (N+1, 3), ``u`` (N,)."""

    scenario: Scenario
    gains: Gains
    t: np.ndarray
    master: np.ndarray
    slave: np.ndarray
    u: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """e = master - slave, shape (N+1, 3)."""
        return self.master - self.slave

    @property
    def tss(self) -> float:
        """TSS of eq. (14) from the enable step to t_f."""
        return tss(self.master, self.slave, dt=self.scenario.dt, start_step=self.scenario.enable_step)


def simulate(scenario: Scenario, gains: Gains) -> Trajectory:
    """Run the sampled-data scheme for one set of gains (the reference path)."""
    if gains.b != scenario.params.b:
        raise ValueError(f"gains were checked against b = {gains.b}, the scenario has b = {scenario.params.b}")
    a, b, c, d, e = scenario.params.as_tuple()
    n, h, k_on = scenario.n_steps, scenario.dt, scenario.enable_step
    master = np.empty((n + 1, 3))
    slave = np.empty((n + 1, 3))
    u = np.zeros(n)
    master[0] = scenario.master_x0
    slave[0] = scenario.slave_x0
    xm, ym, zm = scenario.master_x0
    xs, ys, zs = scenario.slave_x0
    for k in range(n):
        if k >= k_on:
            u[k] = control_input(xm, ym, zm, xs, ys, zs, gains.k1, gains.k3, a, b, d, e)
        xm, ym, zm = rk4_step(xm, ym, zm, 0.0, h, a, b, c, d, e)
        xs, ys, zs = rk4_step(xs, ys, zs, u[k], h, a, b, c, d, e)
        master[k + 1] = xm, ym, zm
        slave[k + 1] = xs, ys, zs
    return Trajectory(scenario=scenario, gains=gains, t=np.arange(n + 1) * h, master=master, slave=slave, u=u)
