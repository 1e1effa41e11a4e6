"""What is simulated: step size, horizon, controller schedule, initial states, the loop's conditions."""

from __future__ import annotations

from dataclasses import dataclass

from colpitts_core.adaptive import PAPER_LAW, Law
from colpitts_core.checks import finite_real
from colpitts_core.conditions import IDEAL, Conditions
from colpitts_core.model import MASTER_X0, PAPER_PARAMS, SLAVE_X0, ColpittsParams


class InvalidScenarioError(ValueError):
    """A scenario setting is out of range; the message names the setting."""


def _finite(name: str, value: object) -> float:
    return finite_real(name, value, InvalidScenarioError)


def whole_steps(name: str, duration: float, dt: float) -> int:
    """``duration / dt`` as an integer, or an error if it is not a whole number of steps."""
    steps = round(duration / dt)
    if abs(steps * dt - duration) > 1e-9 * max(1.0, abs(duration)):
        raise InvalidScenarioError(f"{name} = {duration!r} s is not a whole number of steps of dt = {dt!r} s")
    return steps


@dataclass(frozen=True)
class Scenario:
    """The sampled-data scenario of the paper (section 6), validated at construction.

    Step k is at t_k = k * dt, k = 0..n_steps. The controller is active from
    ``enable_step`` on (U = 0 before it): 0 for tuning, 20 s / dt for the
    figure-5 scenario. ``params`` are the master's, which the law uses too (the
    nominal parameters); ``conditions`` are the loop's delay, slave mismatch and
    measurement noise (``colpitts_core.conditions``; default: the ideal loop); ``law`` is the control law that
    closes the loop (``colpitts_core.adaptive``; default: the paper's).
    """

    dt: float = 1e-3
    t_final: float = 70.0
    enable_at: float = 0.0
    master_x0: tuple[float, float, float] = MASTER_X0
    slave_x0: tuple[float, float, float] = SLAVE_X0
    params: ColpittsParams = PAPER_PARAMS
    conditions: Conditions = IDEAL
    law: Law = PAPER_LAW

    def __post_init__(self) -> None:
        dt = _finite("dt", self.dt)
        if not dt > 0.0:
            raise InvalidScenarioError(f"dt must be > 0, got {dt!r}")
        t_final = _finite("t_final", self.t_final)
        if not t_final > 0.0:
            raise InvalidScenarioError(f"t_final must be > 0, got {t_final!r}")
        enable_at = _finite("enable_at", self.enable_at)
        if not 0.0 <= enable_at <= t_final:
            raise InvalidScenarioError(f"enable_at = {enable_at!r} s must lie in [0, t_final = {t_final!r}]")
        whole_steps("t_final", t_final, dt)
        whole_steps("enable_at", enable_at, dt)
        for name in ("master_x0", "slave_x0"):
            state = tuple(_finite(f"{name}[{i}]", v) for i, v in enumerate(getattr(self, name)))
            if len(state) != 3:
                raise InvalidScenarioError(f"{name} must have 3 components (x, y, z), got {len(state)}")
            object.__setattr__(self, name, state)
        for name, value in (("dt", dt), ("t_final", t_final), ("enable_at", enable_at)):
            object.__setattr__(self, name, value)
        if not isinstance(self.conditions, Conditions):
            raise InvalidScenarioError(f"conditions must be Conditions, got {type(self.conditions).__name__}")
        if not isinstance(self.law, Law):
            raise InvalidScenarioError(f"law must be Law, got {type(self.law).__name__}")
        if not self.conditions.delay_steps < self.n_steps:
            raise InvalidScenarioError(
                f"delay_steps = {self.conditions.delay_steps} must be < n_steps = {self.n_steps}: "
                "the delay is longer than the run"
            )

    @property
    def n_steps(self) -> int:
        """Number of steps from t = 0 to t_final."""
        return whole_steps("t_final", self.t_final, self.dt)

    @property
    def enable_step(self) -> int:
        """First step k at which the controller is active."""
        return whole_steps("enable_at", self.enable_at, self.dt)

    @property
    def slave_params(self) -> ColpittsParams:
        """The parameters the slave is advanced with: its own (``conditions.slave_params``) or the master's."""
        own = self.conditions.slave_params
        return self.params if own is None else own

    @classmethod
    def from_steps(cls, *, dt: float, n_steps: int, enable_step: int, **kwargs: object) -> Scenario:
        """The scenario of a recorded or live run, given in steps rather than seconds."""
        return cls(dt=dt, t_final=n_steps * dt, enable_at=enable_step * dt, **kwargs)  # type: ignore[arg-type]
