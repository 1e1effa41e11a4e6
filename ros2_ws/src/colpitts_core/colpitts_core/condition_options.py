"""The loop's conditions on the command line: the options shared by ``sso_tuner`` and the launcher.

``add_condition_options`` adds ``--delay-steps``, ``--slave-params`` or ``--mismatch``, ``--noise-std`` and
``--noise-seed``; ``with_conditions`` makes them a scenario's ``Conditions`` (a bad value is one line naming the
option); ``conditions_record`` and ``conditions_text`` say what a scenario's conditions are, as JSON and as words.
"""

from __future__ import annotations

import argparse
import dataclasses

from colpitts_core.cli_support import ArgumentParser, UsageError, finite_float, int_at_least, non_negative_finite
from colpitts_core.conditions import Conditions, InvalidConditionsError, with_mismatch
from colpitts_core.model import ColpittsParams
from colpitts_core.scenario import InvalidScenarioError, Scenario


def _comma_floats(text: str, counts: tuple[int, ...]) -> tuple[float, ...]:
    values = tuple(finite_float(part) for part in text.split(","))
    if len(values) not in counts:
        raise argparse.ArgumentTypeError(
            f"needs {' or '.join(map(str, counts))} comma-separated values, got {len(values)} in {text!r}"
        )
    return values


def slave_parameters(text: str) -> tuple[float, ...]:
    """argparse type: the slave's a,b,c,d,e, each finite and > 0."""
    values = _comma_floats(text, (5,))
    for name, value in zip("abcde", values):
        if not value > 0.0:
            raise argparse.ArgumentTypeError(f"slave parameter {name} must be > 0, got {value!r}")
    return values


def mismatch(text: str) -> tuple[float, ...]:
    """argparse type: relative deviations r of a..e, one for all or five, each finite and > -1 (parameter > 0)."""
    values = _comma_floats(text, (1, 5))
    for value in values:
        if not value > -1.0:
            raise argparse.ArgumentTypeError(f"a relative deviation must be > -1 (parameters stay > 0), got {value!r}")
    return values * 5 if len(values) == 1 else values


def add_condition_options(parser: ArgumentParser, *, delay: bool = True) -> None:
    """The loop's conditions (``colpitts_core.conditions``); defaults: the ideal loop."""
    if delay:
        parser.add_argument(
            "--delay-steps",
            type=int_at_least(0),
            default=0,
            help="transport delay d in steps: U_k = law(states at k - d) (default 0)",
        )
    slave = parser.add_mutually_exclusive_group()
    slave.add_argument(
        "--slave-params",
        type=slave_parameters,
        metavar="A,B,C,D,E",
        help="the slave's own oscillator parameters, each > 0 (default: the master's)",
    )
    slave.add_argument(
        "--mismatch",
        type=mismatch,
        metavar="R[,R,R,R,R]",
        help="slave parameters (1 + r) times the master's: one r for all of a..e, or five (e.g. 0.05 = 5 %%)",
    )
    parser.add_argument(
        "--noise-std", type=non_negative_finite, default=0.0, help="sigma of the measurement noise (default 0)"
    )
    parser.add_argument(
        "--noise-seed", type=int_at_least(0), default=0, help="seed of the measurement noise, >= 0 (default 0)"
    )


def with_conditions(scenario: Scenario, args) -> Scenario:
    """``scenario`` under the conditions of the options; a delay longer than the run names ``--delay-steps``."""
    slave = None
    if args.slave_params is not None:
        slave = ColpittsParams(*args.slave_params)
    elif args.mismatch is not None:
        slave = with_mismatch(scenario.params, args.mismatch)
    delay = getattr(args, "delay_steps", 0)
    try:
        conditions = Conditions(
            delay_steps=delay, slave_params=slave, noise_std=args.noise_std, noise_seed=args.noise_seed
        )
    except InvalidConditionsError as error:
        raise UsageError(f"--slave-params/--mismatch: {error}") from None
    try:
        return dataclasses.replace(scenario, conditions=conditions)
    except InvalidScenarioError as error:
        raise UsageError(f"--delay-steps: {error}") from None


def conditions_record(conditions: Conditions, *, dt: float) -> dict:
    """``conditions`` (of a scenario with step ``dt``) as JSON: the delay in steps and ms, the slave's parameters
    (None: the master's), the noise."""
    slave = conditions.slave_params
    return {
        "delay_steps": conditions.delay_steps,
        "delay_ms": conditions.delay_steps * (dt * 1000.0),
        "slave_params": None if slave is None else dataclasses.asdict(slave),
        "noise_std": conditions.noise_std,
        "noise_seed": conditions.noise_seed,
    }


def conditions_text(record: dict, *, delay: bool = True) -> str:
    """One line saying the conditions of a ``conditions_record`` (without the delay if not ``delay``: a margin
    sweeps it)."""
    slave = record["slave_params"]
    if record["delay_steps"] == 0 and slave is None and record["noise_std"] == 0.0:
        return "conditions: ideal loop (no delay, slave on the master's parameters, no noise)"
    parts = [f"delay {record['delay_steps']} steps ({record['delay_ms']:g} ms)"] * delay
    parts += [
        "slave on the master's parameters"
        if slave is None
        else "slave " + ", ".join(f"{name} = {value:g}" for name, value in slave.items()),
        "no noise"
        if record["noise_std"] == 0.0
        else f"noise sigma {record['noise_std']:g} (seed {record['noise_seed']})",
    ]
    return "conditions: " + "; ".join(parts)
