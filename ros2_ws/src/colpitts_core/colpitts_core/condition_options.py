"""The loop's conditions on the command line: the options shared by ``sso_tuner`` and the launcher.

``add_condition_options`` adds ``--delay-steps``, ``--slave-params`` or ``--mismatch``, ``--noise-std`` and
``--noise-seed``; ``with_conditions`` makes them a scenario's ``Conditions`` (a bad value is one line naming the
option); ``conditions_record`` and ``conditions_text`` say what a scenario's conditions are, as JSON and as words.
``add_law_options`` adds ``--law paper|adaptive`` and ``--adaptation-gain``, ``with_law`` makes them the scenario's
``Law``. ``add_robust_options`` adds the set of conditions of a robust objective (``--robust-delays``,
``--robust-mismatch``, ``--robust-samples``, ``--robust-seed``, ``--robust-objective``), ``robust_set_from`` makes it
a ``ConditionSet`` and ``condition_set_text`` says it in words.
"""

from __future__ import annotations

import argparse
import dataclasses

from colpitts_core.adaptive import (
    DEFAULT_ADAPTATION_GAIN,
    LAWS,
    InvalidLawError,
    Law,
    adaptation_gain,
    adaptive_law,
)
from colpitts_core.cli_support import (
    ArgumentParser,
    UsageError,
    comma_floats,
    int_at_least,
    non_negative_finite,
)
from colpitts_core.conditions import Conditions, InvalidConditionsError, with_mismatch
from colpitts_core.model import ColpittsParams
from colpitts_core.robust import REDUCTIONS, ConditionSet
from colpitts_core.scenario import InvalidScenarioError, Scenario

ROBUST_SAMPLES = 8
"""Mismatch samples of a robust objective when ``--robust-mismatch`` is given without ``--robust-samples``."""


def slave_parameters(text: str) -> tuple[float, ...]:
    """argparse type: the slave's a,b,c,d,e, each finite and > 0."""
    values = comma_floats(text, (5,))
    for name, value in zip("abcde", values):
        if not value > 0.0:
            raise argparse.ArgumentTypeError(f"slave parameter {name} must be > 0, got {value!r}")
    return values


def mismatch(text: str) -> tuple[float, ...]:
    """argparse type: relative deviations r of a..e, one for all or five, each finite and > -1 (parameter > 0)."""
    values = comma_floats(text, (1, 5))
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


def adaptation_gain_option(text: str) -> float:
    """argparse type: the adaptive law's gain, a finite number >= 0."""
    try:
        return adaptation_gain(float(text))
    except ValueError:  # not a number, or InvalidLawError (a ValueError): one message for both
        raise argparse.ArgumentTypeError(f"adaptation gain must be a finite number >= 0, got {text!r}") from None


def add_law_options(parser: ArgumentParser) -> None:
    """The control law (``colpitts_core.adaptive``); default: the paper's."""
    parser.add_argument(
        "--law", choices=LAWS, default="paper", help="control law: the paper's (default) or the adaptive one"
    )
    parser.add_argument(
        "--adaptation-gain",
        type=adaptation_gain_option,
        metavar="G",
        help=f"the adaptive law's identifier gain, >= 0 (default {DEFAULT_ADAPTATION_GAIN:g}; 0: the paper's law)",
    )


def law_from(args):
    """The ``Law`` of the options; ``--adaptation-gain`` without ``--law adaptive`` is refused."""
    if args.law == "paper":
        if args.adaptation_gain is not None:
            raise UsageError("--adaptation-gain: the paper's law adapts nothing; use it with --law adaptive")
        return Law()
    try:
        return adaptive_law(DEFAULT_ADAPTATION_GAIN if args.adaptation_gain is None else args.adaptation_gain)
    except InvalidLawError as error:  # the type has checked it already; kept for callers that build args by hand
        raise UsageError(f"--adaptation-gain: {error}") from None


def with_law(scenario: Scenario, args) -> Scenario:
    """``scenario`` closed by the law of the options."""
    return dataclasses.replace(scenario, law=law_from(args))


def law_text(law: Law) -> str:
    """One line saying which law closes the loop."""
    if law.is_adaptive:
        return f"law: adaptive (docs/adaptive-law.md), adaptation gain {law.adaptation_gain:g}"
    return "law: the paper's (section 3, step 3)"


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


def delay_list(text: str) -> tuple[int, ...]:
    """argparse type: delays in steps, ``A..B`` (A to B inclusive) or comma-separated, integers >= 0, distinct."""
    parse = int_at_least(0)
    if ".." in text:
        first, last = (parse(part) for part in text.split("..", 1))
        if first > last:
            raise argparse.ArgumentTypeError(f"{text!r}: the range A..B needs A <= B")
        return tuple(range(first, last + 1))
    delays = tuple(parse(part) for part in text.split(","))
    if len(set(delays)) != len(delays):
        raise argparse.ArgumentTypeError(f"{text!r}: the delays must be distinct")
    return delays


def tolerance(text: str) -> float:
    """argparse type: a relative tolerance in [0, 1) (0.05 = 5 %; the parameters stay > 0)."""
    value = non_negative_finite(text)
    if not value < 1.0:
        raise argparse.ArgumentTypeError(f"must be < 1 (parameters stay > 0), got {text!r}")
    return value


def add_robust_options(parser: ArgumentParser, *, defaults: ConditionSet | None = None) -> None:
    """The set of conditions of a robust objective; ``defaults`` None: no set unless one is asked for."""
    if defaults is None:
        delays, mismatch, samples, seed = "none", "none", ROBUST_SAMPLES, 0
    else:
        delays = ",".join(map(str, defaults.delays)) or "the scenario's"
        mismatch, samples, seed = f"{defaults.mismatch:g}", defaults.samples or ROBUST_SAMPLES, defaults.seed
    parser.add_argument(
        "--robust-delays",
        type=delay_list,
        metavar="A..B|D,D,...",
        help=f"delays in steps of the robust objective's set, a range or a list (default {delays})",
    )
    parser.add_argument(
        "--robust-mismatch",
        type=tolerance,
        metavar="TOL",
        help="slaves in the set with each of a..e uniform within +-TOL of the master's, e.g. 0.05 "
        f"(default {mismatch}; 0: none)",
    )
    parser.add_argument("--robust-samples", type=int_at_least(1), help=f"number of those slaves (default {samples})")
    parser.add_argument(
        "--robust-seed", type=int_at_least(0), help=f"seed of the slaves' parameters, >= 0 (default {seed})"
    )
    parser.add_argument(
        "--robust-objective", choices=REDUCTIONS, help="the mean or the worst TSS over the set (default mean)"
    )
    parser.set_defaults(robust_defaults=defaults)


def robust_set_from(args) -> tuple[ConditionSet | None, str]:
    """The robust objective's set of the options and its reduction; (None, "mean") if none is asked for.

    The set is the product of the delays and the slaves (``ConditionSet``). It replaces the scenario's delay and
    slave, so ``--robust-delays`` with ``--delay-steps`` and ``--robust-mismatch`` with ``--slave-params`` or
    ``--mismatch`` are refused; so are sample options without a tolerance and a reduction without a set.
    """
    defaults = args.robust_defaults

    def given_or_default(value, name: str, fallback):
        return value if value is not None else getattr(defaults, name, fallback)

    delays = given_or_default(args.robust_delays, "delays", ())
    tol = given_or_default(args.robust_mismatch, "mismatch", 0.0)
    seed = given_or_default(args.robust_seed, "seed", 0)
    for option, value in (("--robust-samples", args.robust_samples), ("--robust-seed", args.robust_seed)):
        if value is not None and tol == 0.0:
            raise UsageError(f"{option} needs --robust-mismatch TOL > 0")
    if args.robust_delays is not None and getattr(args, "delay_steps", 0) != 0:
        raise UsageError("--robust-delays replaces --delay-steps: give one of them")
    if tol > 0.0 and (getattr(args, "slave_params", None) is not None or getattr(args, "mismatch", None) is not None):
        raise UsageError("--robust-mismatch replaces --slave-params/--mismatch: give one of them")
    if not delays and tol == 0.0:
        if args.robust_objective is not None:
            raise UsageError("--robust-objective needs a set: --robust-delays or --robust-mismatch")
        return None, "mean"
    samples = 0
    if tol > 0.0:
        samples = args.robust_samples or getattr(defaults, "samples", 0) or ROBUST_SAMPLES
    return ConditionSet(delays=delays, mismatch=tol, samples=samples, seed=seed), args.robust_objective or "mean"


def condition_set_text(conditions: ConditionSet, *, reduce: str, dt: float) -> str:
    """One line saying a robust objective: its reduction and its set, e.g. ``objective: mean TSS over 8
    conditions: delays 0, 20 steps (0, 20 ms) x 4 slaves with each of a..e within +-5 % (seed 1)``."""
    parts = []
    if conditions.delays:
        steps = ", ".join(map(str, conditions.delays))
        ms = ", ".join(f"{d * (dt * 1000.0):g}" for d in conditions.delays)
        parts.append(f"delays {steps} steps ({ms} ms)")
    if conditions.samples:
        parts.append(
            f"{conditions.samples} slaves with each of a..e within +-{conditions.mismatch * 100:g} % "
            f"(seed {conditions.seed})"
        )
    return f"objective: {reduce} TSS over {conditions.size} conditions: " + " x ".join(parts)
