"""``python -m sso_tuner COMMAND``: evaluate gains, tune them, run the paper's experiments.

``evaluate``: the TSS of one pair of gains, in the ideal loop or under a transport delay, a slave mismatch and
measurement noise. ``margin``: the delay margin of one pair of gains. ``tune``: one SSO or PSO run, printed
(``--json``: one object), saved (``--out``) and optionally pushed to the running controller (``--push``).
``experiments``: the paper's protocol, seeded runs of both algorithms, a table, CSV, JSON and the convergence figure
in a directory. ``robustness``: the paper's, nominally tuned and robustly tuned gains under delay and mismatch, and
their delay margins, as a table, JSON and figures in a new directory.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from colpitts_core.adaptive import DEFAULT_ADAPTATION_GAIN
from colpitts_core.batch import BatchEvaluator, ConditionsEvaluator
from colpitts_core.cli_support import (
    ArgumentParser,
    UsageError,
    check_ros_domain_id,
    check_writable,
    finite_float,
    int_at_least,
    new_output_directory,
    output_directory,
    output_file,
    positive_finite,
    positive_int,
    run_main,
)
from colpitts_core.closed_form import tss_closed_form
from colpitts_core.condition_options import (
    adaptation_gain_option,
    add_condition_options,
    add_law_options,
    add_robust_options,
    condition_set_text,
    conditions_record,
    conditions_text,
    law_text,
    robust_set_from,
    with_conditions,
    with_law,
)
from colpitts_core.cost import divergence_message, divergence_step
from colpitts_core.gains import Gains
from colpitts_core.margin import DEFAULT_THRESHOLD, delay_margin
from colpitts_core.optimize import InvalidBoundsError, InvalidConfigError, gain_bounds
from colpitts_core.optimize.bounds import DEFAULT_K1_BOUNDS, DEFAULT_K3_BOUNDS
from colpitts_core.scenario import InvalidScenarioError, Scenario
from colpitts_core.simulate import simulate
from colpitts_graph.params import ParameterServiceError, absolute_node_name, parameter_client_node
from sso_tuner import robustness
from sso_tuner.experiments import format_table, run_experiments, summarise, write_outputs
from sso_tuner.push import DEFAULT_TARGET, push_gains
from sso_tuner.tuning import ALGORITHMS, TuningSetup, result_record, tune

PROG = "sso_tuner"
PUSH_FAILED = 1


def add_scenario_options(parser: ArgumentParser) -> None:
    """The sampled-data scenario options shared by the commands."""
    parser.add_argument("--dt", type=finite_float, default=1e-3, help="step size h in s (default 0.001)")
    parser.add_argument("--t-final", type=finite_float, default=70.0, help="horizon t_f in s (default 70)")
    parser.add_argument(
        "--enable-at", type=finite_float, default=0.0, help="controller on from this time in s (default 0: tuning)"
    )


def scenario_from(args) -> Scenario:
    try:
        return Scenario(dt=args.dt, t_final=args.t_final, enable_at=args.enable_at)
    except InvalidScenarioError as error:
        raise UsageError(f"--dt/--t-final/--enable-at: {error}") from None


def add_tuning_options(parser: ArgumentParser, *, seed_help: str) -> None:
    """The optimiser, search-box and scenario options shared by ``tune`` and ``experiments``."""
    parser.add_argument("--seed", type=int_at_least(0), default=0, help=seed_help)
    parser.add_argument("--population", type=int_at_least(2), default=50, help="population size (default 50)")
    parser.add_argument("--iterations", type=positive_int, default=30, help="iterations / SSO stages (default 30)")
    # The search box: one interval per tuned gain, each with the condition that gain must meet.
    for gain, default, condition in (("k1", DEFAULT_K1_BOUNDS, "0 <= k1 < b"), ("k3", DEFAULT_K3_BOUNDS, "k3 >= 0")):
        parser.add_argument(
            f"--{gain}-bounds",
            type=finite_float,
            nargs=2,
            default=default,
            metavar=("LO", "HI"),
            help=f"search interval of {gain}, inside {condition} (default %(default)s)",
        )
    add_scenario_options(parser)


def setup_from(args, *, algorithm: str, scenario: Scenario | None = None, robust: bool = False) -> TuningSetup:
    """The ``TuningSetup`` of the options (over ``scenario``, default that of the scenario options; with the
    robust objective's set if ``robust``); a bad search box or set names its option."""
    scenario = scenario or scenario_from(args)
    try:
        bounds = gain_bounds(k1=tuple(args.k1_bounds), k3=tuple(args.k3_bounds), b=scenario.params.b)
    except InvalidBoundsError as error:
        raise UsageError(f"--{error.name or 'k1'}-bounds: {error}") from None
    conditions, reduce = robust_set_from(args) if robust else (None, "mean")
    try:
        return TuningSetup(
            algorithm=algorithm,
            seed=args.seed,
            population=args.population,
            iterations=args.iterations,
            scenario=scenario,
            bounds=bounds,
            conditions=conditions,
            reduce=reduce,
        )
    except InvalidScenarioError as error:  # the base scenario is valid: a delay of the set is too long
        raise UsageError(f"--robust-delays: {error}") from None


def gains_and_scenario(gains: Gains, scenario: Scenario) -> dict:
    """The gains and the scenario a figure was computed for, as the JSON records of ``evaluate`` and ``margin``
    state them."""
    return {
        "k1": gains.k1,
        "k2": gains.k2,
        "k3": gains.k3,
        "dt": scenario.dt,
        "t_final": scenario.t_final,
        "enable_at": scenario.enable_at,
        "conditions": conditions_record(scenario.conditions, dt=scenario.dt),
        "law": scenario.law.record(),
    }


def evaluate(args) -> int:
    scenario = with_law(with_conditions(scenario_from(args), args), args)
    gains = Gains(k1=args.k1, k3=args.k3, b=scenario.params.b)
    # The RMS error over the run's last second (the margin criterion; the whole controlled part if shorter).
    window = min(round(1.0 / scenario.dt), scenario.n_steps - scenario.enable_step)
    tss, final_rms = ConditionsEvaluator([scenario]).tss_and_final_rms(
        np.array([[gains.k1, gains.k3]]), window_steps=max(window, 1)
    )
    value, final_rms = float(tss[0, 0]), float(final_rms[0, 0])
    diverged = None
    if not math.isfinite(value):  # where: from the reference path, which the batch path equals
        with np.errstate(all="ignore"):  # overflow is the finding here, not a warning
            trajectory = simulate(scenario, gains)
        diverged = divergence_step(trajectory.master, trajectory.slave)
    result = {
        "tss": value if diverged is None else None,
        "final_rms": final_rms if diverged is None and math.isfinite(final_rms) else None,
        "final_rms_window_steps": window,
        "diverged_at_step": diverged,
        **gains_and_scenario(gains, scenario),
    }
    if scenario.enable_step == 0 and scenario.conditions.is_ideal and not scenario.law.is_adaptive:
        # Controlled from t = 0 in the ideal loop: the error starts at the initial-condition difference and is linear.
        e0 = np.subtract(scenario.master_x0, scenario.slave_x0)
        try:
            result["tss_closed_form"] = tss_closed_form(e0, gains, scenario.params, scenario.t_final)
        except ValueError as no_closed_form:  # unstable, or too stiff for double precision: null, and why
            result["tss_closed_form"], result["closed_form_note"] = None, str(no_closed_form)
    if args.json:
        print(json.dumps(result, allow_nan=False))
    if diverged is not None:
        print(f"{PROG}: error: {divergence_message(diverged, scenario.dt)}", file=sys.stderr)
        return 1
    if not args.json:
        print(
            f"TSS = {value:.10g}  (k1 = {gains.k1:g}, k3 = {gains.k3:g}, dt = {scenario.dt:g} s, "
            f"t_final = {scenario.t_final:g} s, controller on from {scenario.enable_at:g} s)"
        )
        print(conditions_text(conditions_record(scenario.conditions, dt=scenario.dt)))
        print(f"{law_text(scenario.law)}; RMS error over the last {window * scenario.dt:g} s = {final_rms:.3g}")
        if result.get("tss_closed_form") is not None:
            print(f"continuous-time closed form: {result['tss_closed_form']:.10g}")
        elif "closed_form_note" in result:
            print(f"continuous-time closed form: none ({result['closed_form_note']})")
    return 0


def margin_command(args) -> int:
    scenario = with_law(with_conditions(scenario_from(args), args), args)
    gains = Gains(k1=args.k1, k3=args.k3, b=scenario.params.b)
    if not args.max_delay_steps < scenario.n_steps:
        raise UsageError(
            f"--max-delay-steps: {args.max_delay_steps} must be < n_steps = {scenario.n_steps}: "
            "the delay is longer than the run"
        )
    margin = delay_margin(gains, scenario, max_delay_steps=args.max_delay_steps, threshold=args.threshold)
    result = {
        "delay_margin_steps": margin.delay_steps,
        "delay_margin_ms": margin.delay_ms,
        "at_search_limit": margin.at_search_limit,
        "max_delay_steps": margin.max_delay_steps,
        "threshold": margin.threshold,
        "final_rms_without_delay": float(margin.final_rms[0]) if math.isfinite(margin.final_rms[0]) else None,
        **gains_and_scenario(gains, scenario),
    }
    diverges = not math.isfinite(margin.final_rms[0])
    if args.json:
        print(json.dumps(result, allow_nan=False))
    if diverges:
        print(f"{PROG}: error: no delay margin: the loop diverges even without delay", file=sys.stderr)
        return 1
    if args.json:
        return 0
    if margin.delay_steps is None:
        print(
            f"no delay margin: even without delay the RMS error over the last second is {margin.final_rms[0]:.3g}, "
            f"above the threshold {margin.threshold:g}"
        )
    else:
        limit = f" or more: every delay up to {margin.max_delay_steps} steps synchronises" * margin.at_search_limit
        print(f"delay margin: {margin.delay_steps} steps = {margin.delay_ms:g} ms{limit}")
    print(
        f"(k1 = {gains.k1:g}, k3 = {gains.k3:g}, dt = {scenario.dt:g} s, t_final = {scenario.t_final:g} s, "
        f"synchronised: RMS error over the last second <= {margin.threshold:g})"
    )
    print(conditions_text(conditions_record(scenario.conditions, dt=scenario.dt), delay=False))
    print(law_text(scenario.law))
    return 0


def tune_command(args) -> int:
    scenario = with_law(with_conditions(scenario_from(args), args), args)
    setup = setup_from(args, algorithm=args.algorithm, scenario=scenario, robust=True)
    target = checked_target(args.target) if args.push else None
    if target is not None:  # before the tuning, not when it pushes
        check_ros_domain_id()
    result = tune(setup)
    record = result_record(setup, result)
    failure = None
    if target is not None:
        failure = push_to(target, k1=record["k1"], k3=record["k3"], timeout_s=args.timeout)
        record["push"] = {"target": target, "ok": failure is None, "error": failure}
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=1) + "\n")
    if args.json:
        print(json.dumps(record))
    else:
        print(
            f"{setup.algorithm.upper()} (seed {setup.seed}, population {setup.population}, "
            f"{setup.iterations} iterations): k1 = {record['k1']:.6e}, k3 = {record['k3']:.6f}, "
            f"{objective_label(setup)} = {record['tss']:.10g}  ({record['nfev']} evaluations, "
            f"{record['ndiverged']} of them diverged, {record['wall_s']:.2f} s)"
        )
        print(conditions_text(record["conditions"]))
        print(law_text(setup.scenario.law))
        if setup.conditions is not None:
            print(condition_set_text(setup.conditions, reduce=setup.reduce, dt=setup.scenario.dt))
        if target is not None and failure is None:
            print(f"pushed k1, k3 to {target}")
    if failure is not None:
        print(f"{PROG}: error: push to {target} failed: {failure}", file=sys.stderr)
        return PUSH_FAILED
    return 0


def objective_label(setup: TuningSetup) -> str:
    """``TSS``, or ``mean TSS over C conditions`` / ``worst TSS over C conditions``."""
    if setup.conditions is None:
        return "TSS"
    return f"{setup.reduce} TSS over {setup.conditions.size} conditions"


def checked_target(text: str) -> str:
    """The fully qualified node name of ``--target``, checked before any work is done."""
    try:
        return absolute_node_name(text)
    except ValueError as error:
        raise UsageError(f"--target: {error}") from None


def push_to(target: str, *, k1: float, k3: float, timeout_s: float) -> str | None:
    """Push the gains from a short-lived client node; None on success, else the one-line reason."""
    try:
        with parameter_client_node() as node:
            push_gains(node, target=target, k1=k1, k3=k3, timeout_s=timeout_s)
    except ParameterServiceError as error:
        return str(error)
    return None


def experiments_command(args) -> int:
    setup = setup_from(args, algorithm="sso")
    evaluator = BatchEvaluator(setup.scenario)
    total = args.runs * args.iterations * len(ALGORITHMS)
    with tqdm(total=total, file=sys.stderr, desc="experiments", unit="it", leave=False) as bar:
        records = run_experiments(setup, runs=args.runs, evaluator=evaluator, on_iteration=bar.update)
    paths = write_outputs(args.out, records)
    print(format_table(records, summarise(records)), end="")
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0


def robustness_command(args) -> int:
    setup = setup_from(args, algorithm="sso", robust=True)
    n_steps = setup.scenario.n_steps
    if not args.margin_max_delay_steps < n_steps:
        raise UsageError(
            f"--margin-max-delay-steps: {args.margin_max_delay_steps} must be < n_steps = {n_steps}: "
            "the delay is longer than the run"
        )
    try:
        study = robustness.StudySetup(
            robust=setup,
            eval_samples=args.eval_samples,
            eval_seed=args.eval_seed,
            margin_max_delay_steps=args.margin_max_delay_steps,
            adaptation_gain=DEFAULT_ADAPTATION_GAIN if args.adaptation_gain is None else args.adaptation_gain,
        )
    except InvalidConfigError as error:  # the options are valid one by one: the run is too short for the sweep
        raise UsageError(f"--t-final: {error}") from None
    with tqdm(total=2 * args.iterations, file=sys.stderr, desc="robustness", unit="it", leave=False) as bar:
        results = robustness.run_study(study, on_iteration=bar.update)
    paths = robustness.write_outputs(args.out, results)
    print(robustness.format_table(results), end="")
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog=PROG, description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=ArgumentParser)
    p = commands.add_parser("evaluate", help="TSS (eq. 14) of one pair of gains")
    p.add_argument("--k1", type=finite_float, required=True, help="gain k1, 0 <= k1 < b = 0.8")
    p.add_argument("--k3", type=finite_float, required=True, help="gain k3 >= 0")
    add_scenario_options(p)
    add_condition_options(p)
    add_law_options(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(handler=evaluate)

    p = commands.add_parser(
        "margin", help="delay margin: the largest transport delay at which the loop still synchronises"
    )
    p.add_argument("--k1", type=finite_float, required=True, help="gain k1, 0 <= k1 < b = 0.8")
    p.add_argument("--k3", type=finite_float, required=True, help="gain k3 >= 0")
    p.add_argument(
        "--max-delay-steps", type=int_at_least(0), default=500, help="delays searched: 0..N steps (default 500)"
    )
    p.add_argument(
        "--threshold",
        type=positive_finite,
        default=DEFAULT_THRESHOLD,
        help="synchronised: RMS error over the last second at most this (default %(default)g)",
    )
    add_scenario_options(p)
    add_condition_options(p, delay=False)
    add_law_options(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(handler=margin_command)

    p = commands.add_parser("tune", help="one SSO or PSO run; print, save and optionally push the gains")
    p.add_argument("--algorithm", choices=tuple(ALGORITHMS), default="sso", help="optimiser (default sso)")
    add_tuning_options(p, seed_help="seed of the run's random generator, >= 0 (default 0)")
    add_condition_options(p)
    add_law_options(p)
    add_robust_options(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--out", type=output_file, help="also save the JSON object to this file")
    p.add_argument(
        "--push",
        action="store_true",
        help="set k1 and k3 on the running controller in one SetParametersAtomically call",
    )
    p.add_argument("--target", default=DEFAULT_TARGET, help=f"node to push to (default {DEFAULT_TARGET})")
    p.add_argument(
        "--timeout",
        type=positive_finite,
        default=10.0,
        help="seconds to wait for the node and for its answer (default 10)",
    )
    p.set_defaults(handler=tune_command)

    p = commands.add_parser("experiments", help="the paper's protocol: seeded SSO and PSO runs, Tables 1-2, Fig. 4")
    p.add_argument("--runs", type=positive_int, default=10, help="runs per algorithm (default 10)")
    add_tuning_options(p, seed_help="seed of run 1; run r uses seed + r - 1 (default 0)")
    p.add_argument(
        "--out",
        type=output_directory,
        default=Path("experiments_out"),
        help="output directory (default ./experiments_out)",
    )
    p.set_defaults(handler=experiments_command)

    p = commands.add_parser(
        "robustness",
        help="the paper's, nominally and robustly tuned gains (SSO) under delay and mismatch, and their delay margins",
    )
    add_tuning_options(p, seed_help="seed of both SSO runs, >= 0 (default 0)")
    add_robust_options(p, defaults=robustness.DEFAULT_ROBUST_SET)
    p.add_argument(
        "--eval-samples", type=positive_int, default=16, help="held-out slaves per mismatch tolerance (default 16)"
    )
    p.add_argument(
        "--eval-seed", type=int_at_least(0), default=100, help="seed of the held-out slaves, >= 0 (default 100)"
    )
    p.add_argument(
        "--margin-max-delay-steps",
        type=int_at_least(0),
        default=500,
        help="delay margin searched over 0..N steps (default 500)",
    )
    p.add_argument(
        "--adaptation-gain",
        type=adaptation_gain_option,
        metavar="G",
        help=f"the adaptive law's gain of the fourth row, >= 0 (default {DEFAULT_ADAPTATION_GAIN:g})",
    )
    p.add_argument("--out", type=new_output_directory, required=True, help="new or empty output directory")
    p.set_defaults(handler=robustness_command)
    return parser


def _main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "out", None) is not None:  # before the work, not after it (its result would be lost)
        check_writable(args.out, what="--out")
    return args.handler(args)


def main(argv: Sequence[str] | None = None) -> int:
    return run_main(_main, argv, prog=PROG)
