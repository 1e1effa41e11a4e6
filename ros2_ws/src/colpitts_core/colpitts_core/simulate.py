"""The per-candidate reference path of the sampled-data scheme.

At step k (t_k = k h): U_k from the master and slave states at t_k (zero before
the enable step), held over [t_k, t_{k+1}]; each oscillator advanced by one
RK4 step. Straightforward Python, one candidate at a time: the reference the
batch evaluator is checked against, and the offline twin of a node run.

Under the scenario's conditions (``colpitts_core.conditions``) the law sees the
measured states M~_j = M_j + noise[j, :3], S~_j = S_j + noise[j, 3:] (nothing is
added without noise), U_k = law(M~_{k-d}, S~_{k-d}) once k - d >= k_on with the
nominal parameters, and the slave is advanced with its own parameters.

Under the adaptive law (``Scenario.law``, ``colpitts_core.adaptive``) the law at step k first updates its estimates
from the slave's last step (the measured S~_{k-d-1} advanced with the input U_{k-d-1} applied over it, against
S~_{k-d}; from its second active step on), then computes U_k with them (``AdaptiveLoop``, which the controller node
runs too).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from colpitts_core.adaptive import AdaptiveLoop
from colpitts_core.conditions import NOISE_BLOCK, measurement_noise
from colpitts_core.control import control_input
from colpitts_core.cost import tss
from colpitts_core.gains import Gains
from colpitts_core.scenario import Scenario
from colpitts_core.stepper import rk4_step


@dataclass(frozen=True)
class Trajectory:
    """A simulated run: ``t`` (N+1,), ``master`` and ``slave`` (N+1, 3), ``u`` (N,), ``estimates`` (N, 4).

    ``estimates[k]`` are the (a, b, c, d) the law used at step k: the nominal parameters under the paper's law and
    before the adaptive law acts.
    """

    scenario: Scenario
    gains: Gains
    t: np.ndarray
    master: np.ndarray
    slave: np.ndarray
    u: np.ndarray
    estimates: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """e = master - slave, shape (N+1, 3)."""
        return self.master - self.slave

    @property
    def tss(self) -> float:
        """TSS of eq. (14) from the enable step to t_f."""
        return tss(self.master, self.slave, dt=self.scenario.dt, start_step=self.scenario.enable_step)


def simulate(scenario: Scenario, gains: Gains) -> Trajectory:
    """Run the sampled-data scheme for one set of gains under the scenario's conditions (the reference path)."""
    if gains.b != scenario.params.b:
        raise ValueError(f"gains were checked against b = {gains.b}, the scenario has b = {scenario.params.b}")
    params = scenario.params.as_tuple()
    slave_params = scenario.slave_params.as_tuple()
    conditions = scenario.conditions
    n, h, k_on, delay = scenario.n_steps, scenario.dt, scenario.enable_step, conditions.delay_steps
    noisy = conditions.noise_std > 0.0
    adaptive = (
        AdaptiveLoop(scenario.law, k1=gains.k1, k3=gains.k3, params=params, h=h) if scenario.law.is_adaptive else None
    )
    estimates = np.empty((n, 4))
    noise: list[list[float]] = []
    master = np.empty((n + 1, 3))
    slave = np.empty((n + 1, 3))
    u = np.zeros(n)
    master[0] = scenario.master_x0
    slave[0] = scenario.slave_x0
    xm, ym, zm = scenario.master_x0
    xs, ys, zs = scenario.slave_x0
    # The measured states of steps k - d .. k: measured[0] is the one the law sees at step k once k >= d.
    measured = deque(maxlen=delay + 1)
    for k in range(n):
        states = (xm, ym, zm, xs, ys, zs)
        if noisy:
            if k % NOISE_BLOCK == 0:
                # One block at a time, as a live controller draws it: memory stays flat over long runs, and the rows
                # are builtin floats so that the arithmetic below stays on floats.
                noise = measurement_noise(
                    seed=conditions.noise_seed, std=conditions.noise_std, first_step=k, n_steps=NOISE_BLOCK
                ).tolist()
            states = tuple(s + w for s, w in zip(states, noise[k % NOISE_BLOCK]))
        measured.append(states)
        if k - delay >= k_on and adaptive is not None:
            # U_{k-d-1}: the input applied over the slave's step from the measured state before to this one.
            u[k] = adaptive.input(*measured[0], u[k - delay - 1] if k - delay > k_on else 0.0)
        elif k - delay >= k_on:
            u[k] = control_input(*measured[0], gains.k1, gains.k3, params)
        estimates[k] = params[:4] if adaptive is None else adaptive.estimates
        xm, ym, zm = rk4_step(xm, ym, zm, 0.0, h, params)
        xs, ys, zs = rk4_step(xs, ys, zs, u[k], h, slave_params)
        master[k + 1] = xm, ym, zm
        slave[k + 1] = xs, ys, zs
    return Trajectory(
        scenario=scenario, gains=gains, t=np.arange(n + 1) * h, master=master, slave=slave, u=u, estimates=estimates
    )
