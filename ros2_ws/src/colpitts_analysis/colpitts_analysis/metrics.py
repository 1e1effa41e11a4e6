"""The figures of merit of a recorded run besides its TSS after enabling: settling time, peak error, offline twin.

Pure functions of a ``BagRun``. The TSS after enabling is the run record's
(``colpitts_core.run_record.tss_after_enable``), the very function the
launcher's run summary uses, so both agree; the offline twin re-runs the
sampled-data scheme with ``colpitts_core.simulate`` for the recorded schedule,
gains and law.
"""

from __future__ import annotations

import numpy as np

from colpitts_analysis.run import BagRun
from colpitts_core.adaptive import adaptive_law
from colpitts_core.gains import Gains
from colpitts_core.run_record import enable_index
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate

DEFAULT_THRESHOLD = 1e-3


def error_norms(run: BagRun) -> np.ndarray:
    """|e_k| (Euclidean) per step, shape (N+1,)."""
    return np.linalg.norm(run.error, axis=1)


def settling_time(run: BagRun, threshold: float = DEFAULT_THRESHOLD) -> float | None:
    """First t after enabling from which |e| stays below ``threshold`` to the end; None if it never does."""
    i = enable_index(run)
    if i is None:
        return None
    above = np.flatnonzero(error_norms(run)[i:] >= threshold)
    if above.size == 0:
        return float(run.t[i])
    first_below = i + int(above[-1]) + 1
    return float(run.t[first_below]) if first_below <= run.n_steps else None


def peak_error(run: BagRun) -> dict[str, float] | None:
    """Largest |e| and largest |e_1|, |e_2|, |e_3| from the enable step on, with the time of the |e| peak."""
    i = enable_index(run)
    if i is None:
        return None
    norms = error_norms(run)[i:]
    j = int(np.argmax(norms))
    e = np.abs(run.error[i:])
    return {
        "norm": float(norms[j]),
        "t": float(run.t[i + j]),
        "e1": float(e[:, 0].max()),
        "e2": float(e[:, 1].max()),
        "e3": float(e[:, 2].max()),
    }


def offline_twin(run: BagRun) -> dict[str, float] | None:
    """The offline simulator on the recorded schedule, conditions and law: its TSS and the largest state difference
    (under the adaptive law also the largest difference of the estimates, ``max_estimate_difference``).

    The ideal scheme under the paper's law is a map of the (master, slave) state, so the simulation starts from the
    first recorded step's states (step 0 for a complete bag); under a delay or noise it also needs the past and the
    step count, and under the adaptive law the estimates, so only a bag from step 0 has a twin then. Only for one
    set of gains while enabled (the simulator holds the gains fixed), and under the adaptive law for one adaptation
    gain while enabled, as the estimates messages state it (a bag without them has no twin); None otherwise.
    """
    i = enable_index(run)
    adaptive = run.law.is_adaptive
    if i is None or run.n_steps < 1 or (run.steps[0] != 0 and not (run.conditions.is_ideal and not adaptive)):
        return None
    active = run.gains[run.enabled]
    if len(active) == 0 or np.any(active != active[0]):
        return None
    law = run.law
    if adaptive:
        on = np.isin(run.estimate_steps, run.control_steps[run.enabled])
        gammas = run.adaptation_gains[on]
        if len(gammas) == 0 or np.any(gammas != gammas[0]):
            return None
        law = adaptive_law(float(gammas[0]))
    k1, k2, k3 = (float(v) for v in active[0])
    scenario = Scenario.from_steps(
        dt=run.dt,
        n_steps=run.n_steps,
        enable_step=i,
        master_x0=tuple(run.master[0]),
        slave_x0=tuple(run.slave[0]),
        conditions=run.conditions,
        law=law,
    )
    twin = simulate(scenario, Gains(k1=k1, k2=k2, k3=k3, b=scenario.params.b))
    difference = max(float(np.max(np.abs(twin.master - run.master))), float(np.max(np.abs(twin.slave - run.slave))))
    result = {"from_step": int(run.steps[0]), "tss_after_enable": twin.tss, "max_state_difference": difference}
    if adaptive:
        steps = run.estimate_steps[run.estimate_steps < run.n_steps]
        recorded = run.estimates[: len(steps)]
        result["max_estimate_difference"] = float(np.max(np.abs(twin.estimates[steps] - recorded), initial=0.0))
    return result
