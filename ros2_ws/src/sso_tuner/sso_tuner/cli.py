"""``python -m sso_tuner COMMAND``: evaluate gains, tune them, run the paper's experiments."""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np

from colpitts_core.batch import evaluate_tss
from colpitts_core.cli_support import ArgumentParser, finite_float, run
from colpitts_core.closed_form import tss_closed_form
from colpitts_core.gains import Gains
from colpitts_core.scenario import Scenario

PROG = "sso_tuner"


def add_scenario_options(parser: ArgumentParser) -> None:
    """The sampled-data scenario options shared by the commands."""
    parser.add_argument("--dt", type=finite_float, default=1e-3, help="step size h in s (default 0.001)")
    parser.add_argument("--t-final", type=finite_float, default=70.0, help="horizon t_f in s (default 70)")
    parser.add_argument(
        "--enable-at", type=finite_float, default=0.0, help="controller on from this time in s (default 0: tuning)"
    )


def scenario_from(args) -> Scenario:
    return Scenario(dt=args.dt, t_final=args.t_final, enable_at=args.enable_at)


def evaluate(args) -> int:
    scenario = scenario_from(args)
    gains = Gains(k1=args.k1, k3=args.k3, b=scenario.params.b)
    value = float(evaluate_tss(np.array([[gains.k1, gains.k3]]), scenario)[0])
    result = {
        "tss": value,
        "k1": gains.k1,
        "k2": gains.k2,
        "k3": gains.k3,
        "dt": scenario.dt,
        "t_final": scenario.t_final,
        "enable_at": scenario.enable_at,
    }
    if scenario.enable_step == 0:
        # Controlled from t = 0: the error starts at the initial-condition difference and is linear.
        e0 = np.subtract(scenario.master_x0, scenario.slave_x0)
        result["tss_closed_form"] = tss_closed_form(e0, gains, scenario.params, scenario.t_final)
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"TSS = {value:.10g}  (k1 = {gains.k1:g}, k3 = {gains.k3:g}, dt = {scenario.dt:g} s, "
            f"t_final = {scenario.t_final:g} s, controller on from {scenario.enable_at:g} s)"
        )
        if "tss_closed_form" in result:
            print(f"continuous-time closed form: {result['tss_closed_form']:.10g}")
    return 0


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog=PROG, description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=ArgumentParser)
    p = commands.add_parser("evaluate", help="TSS (eq. 14) of one pair of gains")
    p.add_argument("--k1", type=finite_float, required=True, help="gain k1, 0 <= k1 < b = 0.8")
    p.add_argument("--k3", type=finite_float, required=True, help="gain k3 >= 0")
    add_scenario_options(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(handler=evaluate)
    return parser


def _main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    return args.handler(args)


def main(argv: Sequence[str] | None = None) -> int:
    return run(_main, argv, prog=PROG)
