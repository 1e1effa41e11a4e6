"""The loop's conditions and law as the ring nodes' parameters, and back: one mapping for the launcher, the bags and
the analysis.

The controller realises the transport delay and the measurement noise (``delay_steps``, ``noise_std``,
``noise_seed``) and the law (``law``, ``adaptation_gain``), the slave its own oscillator parameters (``a`` .. ``e``);
the law in the controller keeps the nominal ones. The nodes declare these parameters; this module only names them.
"""

from __future__ import annotations

from typing import Any

from colpitts_core.adaptive import Law
from colpitts_core.conditions import Conditions
from colpitts_core.model import ColpittsParams
from colpitts_core.scenario import Scenario
from colpitts_graph.topics import CONTROLLER_NODE, SLAVE_NODE

CONTROLLER_CONDITIONS = ("delay_steps", "noise_std", "noise_seed")
SLAVE_CONDITIONS = ("a", "b", "c", "d", "e")
CONTROLLER_LAW = ("law", "adaptation_gain")


def condition_parameters(scenario: Scenario) -> dict[str, dict[str, Any]]:
    """{node name: {parameter: value}} that give the controller and the slave ``scenario``'s conditions, and the
    controller its law."""
    conditions = scenario.conditions
    controller = dict(zip(CONTROLLER_CONDITIONS, (conditions.delay_steps, conditions.noise_std, conditions.noise_seed)))
    controller |= dict(zip(CONTROLLER_LAW, (scenario.law.name, scenario.law.adaptation_gain)))
    return {CONTROLLER_NODE: controller, SLAVE_NODE: dict(zip(SLAVE_CONDITIONS, scenario.slave_params.as_tuple()))}


def conditions_from_parameters(
    controller: dict[str, Any], slave: dict[str, Any], *, nominal: ColpittsParams
) -> Conditions:
    """The ``Conditions`` that the controller's and the slave's parameters (name -> value; a missing one has its
    default) describe; the slave on ``nominal`` parameters is no mismatch. ValueError if they are not admissible."""
    slave_params = ColpittsParams(*(slave.get(name, p) for name, p in zip(SLAVE_CONDITIONS, nominal.as_tuple())))
    defaults = Conditions()
    delay, std, seed = (controller.get(name, getattr(defaults, name)) for name in CONTROLLER_CONDITIONS)
    return Conditions(
        delay_steps=delay,
        slave_params=None if slave_params == nominal else slave_params,
        noise_std=std,
        noise_seed=seed,
    )


def law_from_parameters(controller: dict[str, Any]) -> Law:
    """The ``Law`` that the controller's parameters (name -> value; a missing one has its default: the paper's law)
    describe. ``InvalidLawError`` (a ValueError) if they are not one."""
    name = controller.get("law", "paper")
    return Law(name=name, adaptation_gain=controller.get("adaptation_gain", 0.0))
