"""The controller's ~/enable answers, in this process: a second request tells when the first took effect (the
launcher's summary quotes the answer to its own request, which may come after someone else's)."""

from __future__ import annotations

import pytest
import rclpy
from std_srvs.srv import SetBool

from backstepping_controller.controller_node import ControllerNode

pytestmark = pytest.mark.ros


def test_an_enable_after_an_earlier_one_says_from_which_step_it_is_enabled():
    rclpy.init(args=["--ros-args", "-p", "enable_step:=2000", "-p", "rate_hz:=100.0"])
    try:
        node = ControllerNode()
        try:
            first = node.on_enable(SetBool.Request(data=True), SetBool.Response())  # someone, early
            assert (first.success, first.message) == (True, "enabled from step 2000 (t = 20.000000 s)")
            launcher = node.on_enable(SetBool.Request(data=True), SetBool.Response())
            assert launcher.success
            assert launcher.message == "already enabled; nothing changed (enabled from step 2000, t = 20.000000 s)"
            off = node.on_enable(SetBool.Request(data=False), SetBool.Response())
            assert off.message == "disabled from step 0 (t = 0.000000 s)"
            again = node.on_enable(SetBool.Request(data=False), SetBool.Response())
            assert again.message == "already disabled; nothing changed (next step 0)"
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
