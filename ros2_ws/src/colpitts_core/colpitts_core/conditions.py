"""The conditions of a networked loop: transport delay, slave mismatch, measurement noise.

The paper's loop is ideal: the controller sees the exact states at the instant it acts, and the slave is an exact
copy of the master. ``Conditions`` describes the three departures from that, as part of a ``Scenario``:

- **Transport delay** of d >= 0 steps: the input applied at step k is computed from the states measured at step
  k - d, and it is zero until the first input computed at the enable step k_on arrives:

      U_k = law(M~_{k-d}, S~_{k-d})   if k - d >= k_on,   U_k = 0 otherwise.

- **Slave mismatch**: the slave is advanced with its own parameters (a, b, c, d, e), e.g. the master's within
  component tolerances (``with_mismatch``); the law keeps the nominal (master's, ``Scenario.params``) parameters,
  as a real controller would, and so does the master.
- **Measurement noise** on the six states the controller measures, from a seed: at step j

      M~_j = M_j + noise[j, 0:3],   S~_j = S_j + noise[j, 3:6],   noise[j, :] = sigma * N(0, 1),

  with ``noise`` from ``measurement_noise``; with sigma = 0 nothing is added, so the ideal case is the same
  arithmetic as without conditions.

The TSS (eq. 14) still counts from k_on and is computed on the true, noise-free states.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass

import numpy as np

from colpitts_core.checks import finite_real, integer
from colpitts_core.model import ColpittsParams

NOISE_BLOCK = 1024
"""Steps per block of measurement noise: block i holds steps i * NOISE_BLOCK .. (i + 1) * NOISE_BLOCK - 1."""

MEASURED_STATES = 6
"""Columns of the measurement noise: master x, y, z, then slave x, y, z."""


class InvalidConditionsError(ValueError):
    """A loop condition is out of range; the message names the setting, its value and the bound."""


def whole_number(name: str, value: object) -> int:
    """``value`` as an int if it is an integer (not a bool) >= 0, else ``InvalidConditionsError`` naming ``name``."""
    return integer(name, value, InvalidConditionsError, minimum=0)


def non_negative_number(name: str, value: object) -> float:
    """``value`` as a float if it is a finite real >= 0, else ``InvalidConditionsError`` naming ``name``."""
    finite_real(name, value, InvalidConditionsError)
    if value < 0.0:
        raise InvalidConditionsError(f"{name} must be >= 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Conditions:
    """The loop's conditions, validated at construction; the defaults are the ideal loop of the paper.

    Attributes
    ----------
    delay_steps : int
        Transport delay d >= 0 in steps: U_k = law(M~_{k-d}, S~_{k-d}) once k - d >= k_on, else 0.
    slave_params : ColpittsParams or None
        The slave's own oscillator parameters, each > 0 (a physical circuit); None: the master's (no mismatch).
    noise_std : float
        Standard deviation sigma >= 0 of the noise on each measured state component.
    noise_seed : int
        Seed >= 0 of the measurement noise (``measurement_noise``).
    """

    delay_steps: int = 0
    slave_params: ColpittsParams | None = None
    noise_std: float = 0.0
    noise_seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay_steps", whole_number("delay_steps", self.delay_steps))
        object.__setattr__(self, "noise_std", non_negative_number("noise_std", self.noise_std))
        object.__setattr__(self, "noise_seed", whole_number("noise_seed", self.noise_seed))
        if self.slave_params is not None:
            if not isinstance(self.slave_params, ColpittsParams):
                raise InvalidConditionsError(
                    f"slave_params must be ColpittsParams or None, got {type(self.slave_params).__name__}"
                )
            # ColpittsParams admits any finite a, c, d, e (the closed form's tests use d < 0); a slave is a circuit.
            for name, value in zip("abcde", astuple(self.slave_params)):
                if not value > 0.0:
                    raise InvalidConditionsError(f"slave parameter {name} must be > 0, got {value!r}")

    @property
    def is_ideal(self) -> bool:
        """True for the paper's loop: no delay, the slave on the master's parameters, no noise."""
        return self.delay_steps == 0 and self.slave_params is None and self.noise_std == 0.0


IDEAL = Conditions()
"""The paper's ideal loop, the default of every ``Scenario``."""


def measurement_noise(*, seed: int, std: float, first_step: int, n_steps: int) -> np.ndarray:
    """The noise added to the measured states at steps ``first_step`` .. ``first_step + n_steps - 1``.

    Parameters
    ----------
    seed : int
        Seed >= 0 (``Conditions.noise_seed``).
    std : float
        Standard deviation sigma >= 0 (``Conditions.noise_std``).
    first_step, n_steps : int
        The window of steps, both >= 0.

    Returns
    -------
    ndarray, shape (n_steps, 6)
        Row i is the noise of step ``first_step + i``: columns master x, y, z, slave x, y, z, each sigma * N(0, 1).

    Notes
    -----
    Counter-based, so a step's noise does not depend on who asks or for which window: step j lies in block
    j // NOISE_BLOCK, and block i is ``np.random.default_rng(np.random.SeedSequence([seed, i]))`` drawn as one
    (NOISE_BLOCK, 6) standard normal array. The offline batch, the reference path and a live node asking block by
    block therefore see the same bits.
    """
    seed = whole_number("noise seed", seed)
    std = non_negative_number("noise std", std)
    first_step = whole_number("first_step", first_step)
    n_steps = whole_number("n_steps", n_steps)
    first_block = first_step // NOISE_BLOCK
    end_block = -(-(first_step + n_steps) // NOISE_BLOCK)
    blocks = [
        np.random.default_rng(np.random.SeedSequence([seed, i])).standard_normal((NOISE_BLOCK, MEASURED_STATES))
        for i in range(first_block, end_block)
    ]
    offset = first_step - first_block * NOISE_BLOCK
    window = np.concatenate(blocks)[offset : offset + n_steps] if blocks else np.empty((0, MEASURED_STATES))
    return std * window


def with_mismatch(params: ColpittsParams, relative: tuple[float, ...]) -> ColpittsParams:
    """The parameters ``(1 + r_i) * p_i`` of a slave whose components are off by ``relative`` from ``params``.

    Parameters
    ----------
    params : ColpittsParams
        The nominal parameters (a, b, c, d, e).
    relative : tuple of 5 floats
        The relative deviations (r_a, r_b, r_c, r_d, r_e), each finite; 0.05 is 5 % above nominal.

    Returns
    -------
    ColpittsParams
        The slave's parameters (use them as ``Conditions.slave_params``, which requires each > 0).
    """
    relative = tuple(relative)
    if len(relative) != 5:
        raise InvalidConditionsError(f"a mismatch needs 5 relative deviations (a, b, c, d, e), got {len(relative)}")
    for name, r in zip("abcde", relative):
        finite_real(f"mismatch of {name}", r, InvalidConditionsError)
    return ColpittsParams(*((1.0 + r) * p for r, p in zip(relative, params.as_tuple())))
