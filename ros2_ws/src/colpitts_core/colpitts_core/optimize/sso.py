r"""Shark smell optimisation (SSO) of Abedinia, Amjady and Ghasemi, as the paper states it (section 4, eqs. 9-13).

Each of NP sharks at X_i^m (m = 1..M stages) moves as follows.

Forward movement, eq. (9), velocity from the odour gradient plus inertia::

    V_i^m = mu * R1 * grad(OF)(X_i^m) + alpha * R2 * V_i^(m-1)

Velocity limit, eq. (10), per coordinate j::

    |V_ij^m| = min(|mu R1 dOF/dx_j + alpha R2 V_ij^(m-1)|, |gamma V_ij^(m-1)|)   (sign of the first kept)

Forward move, eq. (11), with Delta T = 1: ``Y_i^(m+1) = X_i^m + V_i^m``.
Rotational local search, eq. (12): ``Z_i^(m+1,k) = Y_i^(m+1) + R3 * Y_i^(m+1)``, k = 1..K.
Selection, eq. (13): X_i^(m+1) is the best of Y_i^(m+1) and its K points Z.

Choices made here (the paper and the original leave them open):

- Minimisation. The original maximises an odour function OF; the cost is its negative, OF = -TSS, so eq. (9)
  reads ``V = -mu R1 grad(TSS) + alpha R2 V_prev`` and eq. (13) takes the lowest cost (as the paper says).
- Random numbers: R1 and R2 are drawn per shark and stage in [0, 1) and scale the whole gradient and the whole
  previous velocity (a vector equation with scalar factors, so the gradient keeps its direction); R3 is drawn per
  local-search point in [-1, 1) and scales the whole position (a point on the ray through Y), as printed.
- Zero previous velocity: eq. (10) would pin the velocity at zero forever (min(|v|, gamma * 0) = 0). A coordinate
  whose previous velocity is exactly zero (every coordinate at the first stage, V^0 = 0, and a coordinate stopped
  at a wall) takes the unlimited eq. (9) value instead.
- Bounds: the moves of eqs. (11) and (12) are projected onto the box (``Bounds.move``, ``Bounds.clip``) and the
  stored velocity is the displacement actually travelled, Y - X.
- The gradient is taken by finite differences of step h (``gradient.py``): central, or a second-order one-sided
  stencil next to a wall; it costs 2 D evaluations per shark and stage, all counted in nfev.
- mu, alpha, gamma are constant over the stages.
- A gradient component that is not finite (a probe whose cost is NaN or infinite) is taken as zero.

Cost per stage: NP (2 D + 1 + K) evaluations in two calls of the objective (all probes of all sharks; all Y and Z
points of all sharks); plus NP for the initial population.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from colpitts_core.optimize.bounds import Bounds
from colpitts_core.optimize.config import InvalidConfigError, check_int, check_real
from colpitts_core.optimize.gradient import gradient_from_probes, probe_points
from colpitts_core.optimize.solver import PopulationConfig, PopulationSolver
from colpitts_core.optimize.tracking import Tracker


@dataclass(frozen=True)
class SSOConfig(PopulationConfig):
    """Settings of shark smell optimisation, validated at construction.

    Parameters
    ----------
    population, iterations : int
        Numbers of sharks NP (>= 2) and of stages M (>= 1) (``PopulationConfig``). Defaults 50 and 30, the paper's.
    mu : float
        Gradient constant mu of eq. (9) (> 0). Default 1.0: near the tuning minimum the TSS curvature along k3 is
        about 0.84, so a full gradient step with R1 in [0, 1) never overshoots.
    alpha : float
        Inertia constant alpha of eq. (9), in (0, 1) as the paper requires. Default 0.1.
    gamma : float
        Velocity limit ratio gamma of eq. (10) (> 0). Default 4.0: a shark may at most quadruple its speed per stage.
    local_points : int
        Number K of rotational local-search points per shark, eq. (12) (>= 1). Default 3.
    gradient_step : float
        Finite-difference step h of the gradient (> 0; the box must be wider than 2 h). Default 1e-4.
    """

    mu: float = 1.0
    alpha: float = 0.1
    gamma: float = 4.0
    local_points: int = 3
    gradient_step: float = 1e-4

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "local_points", check_int("local_points", self.local_points, minimum=1))
        object.__setattr__(self, "mu", check_real("mu", self.mu, above=0.0))
        object.__setattr__(self, "alpha", check_real("alpha", self.alpha, above=0.0, below=1.0))
        object.__setattr__(self, "gamma", check_real("gamma", self.gamma, above=0.0))
        object.__setattr__(self, "gradient_step", check_real("gradient_step", self.gradient_step, above=0.0))

    def check_bounds(self, bounds: Bounds) -> None:
        """``InvalidConfigError`` unless ``bounds`` is wider than 2 * gradient_step (a central difference fits)."""
        if np.any(bounds.width <= 2.0 * self.gradient_step):
            raise InvalidConfigError(
                f"gradient_step = {self.gradient_step!r}: the bounds must be wider than 2 * gradient_step"
            )

    def evaluations(self, dim: int) -> int:
        """Evaluations of a full run in ``dim`` dimensions: NP + M NP (2 D + 1 + K)."""
        return self.population * (1 + self.iterations * (2 * dim + 1 + self.local_points))


def limit_velocity(raw: np.ndarray, previous: np.ndarray, *, gamma: float) -> np.ndarray:
    """Eq. (10): per coordinate, the smaller in magnitude of ``raw`` and gamma times ``previous``, sign of ``raw``.

    ``raw`` and ``previous`` have the same shape (NP, D). Where ``previous`` is exactly zero the limit would be
    zero, so ``raw`` is kept unlimited there (the documented choice).
    """
    limited = np.sign(raw) * np.minimum(np.abs(raw), gamma * np.abs(previous))
    return np.where(previous == 0.0, raw, limited)


class SharkSmellSolver(PopulationSolver, config_class=SSOConfig, iteration_name="stages"):
    """One SSO run; ``solve()`` performs it. Parameters as for ``PopulationSolver``, with an ``SSOConfig``."""

    config: SSOConfig

    def _iterations(self, track: Tracker, x: np.ndarray, f_x: np.ndarray) -> Iterator[None]:
        cfg, bounds, rng = self.config, self.bounds, self.rng
        n, dim = x.shape
        k = cfg.local_points
        velocity = np.zeros((n, dim))
        sharks = np.arange(n)
        for _stage in range(cfg.iterations):
            probes, stencils = probe_points(x, bounds=bounds, step=cfg.gradient_step)
            grad = gradient_from_probes(f_x, track(probes), stencils, step=cfg.gradient_step)
            grad[~np.isfinite(grad)] = 0.0  # a non-finite cost at a probe tells no slope: no forward pull there
            r1 = rng.random((n, 1))
            r2 = rng.random((n, 1))
            raw = -cfg.mu * r1 * grad + cfg.alpha * r2 * velocity  # eq. (9), OF = -cost
            velocity = limit_velocity(raw, velocity, gamma=cfg.gamma)  # eq. (10)
            y, velocity = bounds.move(x, velocity)  # eq. (11), Delta T = 1
            r3 = rng.uniform(-1.0, 1.0, (n, k, 1))
            z = bounds.clip(y[:, None, :] * (1.0 + r3))  # eq. (12)
            candidates = np.concatenate([y[:, None, :], z], axis=1)  # (NP, 1 + K, D)
            f_candidates = track(candidates.reshape(n * (1 + k), dim)).reshape(n, 1 + k)
            best = np.argmin(f_candidates, axis=1)  # eq. (13)
            x = candidates[sharks, best]
            f_x = f_candidates[sharks, best]
            yield


# shark_smell(objective, bounds, *, config=None, rng=None, callback=None): the thin function over the solver; see
# the module docstring for eqs. (9)-(13) and the choices made.
shark_smell = SharkSmellSolver.minimise
