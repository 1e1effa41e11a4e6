"""The naive 3-process ring, the yardstick of the composed one's speed (issue 18): as a first rclpy version would be.

Three processes, each one node spun by ``rclpy.spin`` (rclpy's SingleThreadedExecutor), message objects
published and taken (rclpy's conversions both ways), the same lockstep protocol as the graph's ring: the master
runs at most ``WINDOW`` steps ahead of the slave, the controller pairs M_k and S_k and publishes U_k =
``control_input`` (the paper's gains), the slave publishes S_{k+1} = ``rk4_step``(S_k, U_k). Topics under
``naive/``, the ring's QoS. ``python naive_ring.py STEPS`` runs it as fast as possible and prints the master's
steps per second (from its first M to S_STEPS) as JSON.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import rclpy
import rclpy.executors
from rclpy.node import Node

from colpitts_core.control import control_input
from colpitts_core.gains import PAPER_GAINS
from colpitts_core.model import MASTER_X0, PAPER_PARAMS, SLAVE_X0
from colpitts_core.stepper import rk4_step
from colpitts_graph.topics import RING_QOS
from colpitts_msgs.msg import ControlInput, OscillatorState

WINDOW = 32
H = 1e-3
PARAMS = PAPER_PARAMS.as_tuple()
MASTER, SLAVE, CONTROL = "naive/master_state", "naive/slave_state", "naive/control"


def _state(step: int, state: tuple[float, float, float]) -> OscillatorState:
    msg = OscillatorState(step=step, t=step * H)
    msg.x, msg.y, msg.z = state
    return msg


class Master(Node):
    def __init__(self, steps: int) -> None:
        super().__init__("naive_master")
        self.steps, self.next, self.slave_step, self.state = steps, 0, -1, MASTER_X0
        self.started: float | None = None
        self.pub = self.create_publisher(OscillatorState, MASTER, RING_QOS)
        self.sub = self.create_subscription(OscillatorState, SLAVE, self.on_slave, RING_QOS)
        self.timer = self.create_timer(0.05, self.start)

    def start(self) -> None:
        if self.pub.get_subscription_count() and self.sub.get_publisher_count():
            self.timer.cancel()
            self.started = time.perf_counter()
            self.publish_due()

    def on_slave(self, msg: OscillatorState) -> None:
        self.slave_step = msg.step
        if msg.step >= self.steps:
            rate = self.steps / (time.perf_counter() - self.started)
            print(json.dumps({"steps": self.steps, "steps_per_s": rate}), flush=True)
            raise SystemExit(0)
        self.publish_due()

    def publish_due(self) -> None:
        while self.started is not None and self.next <= min(self.steps, self.slave_step + WINDOW):
            self.pub.publish(_state(self.next, self.state))
            self.state = rk4_step(*self.state, 0.0, H, PARAMS)
            self.next += 1


class Slave(Node):
    def __init__(self, steps: int) -> None:
        super().__init__("naive_slave")
        self.step, self.state = 0, SLAVE_X0
        self.pub = self.create_publisher(OscillatorState, SLAVE, RING_QOS)
        self.create_subscription(ControlInput, CONTROL, self.on_control, RING_QOS)
        self.timer = self.create_timer(0.05, self.start)

    def start(self) -> None:
        if self.pub.get_subscription_count() >= 2:
            self.timer.cancel()
            self.pub.publish(_state(0, self.state))

    def on_control(self, msg: ControlInput) -> None:
        self.state = rk4_step(*self.state, msg.u, H, PARAMS)
        self.step += 1
        self.pub.publish(_state(self.step, self.state))


class Controller(Node):
    def __init__(self, steps: int) -> None:
        super().__init__("naive_controller")
        self.next, self.connected = 0, False
        self.masters: dict[int, tuple] = {}
        self.slaves: dict[int, tuple] = {}
        self.pub = self.create_publisher(ControlInput, CONTROL, RING_QOS)
        self.create_subscription(OscillatorState, MASTER, self.on_master, RING_QOS)
        self.create_subscription(OscillatorState, SLAVE, self.on_slave, RING_QOS)
        self.create_timer(0.05, self.compute)

    def on_master(self, msg: OscillatorState) -> None:
        self.masters[msg.step] = (msg.x, msg.y, msg.z)
        self.compute()

    def on_slave(self, msg: OscillatorState) -> None:
        self.slaves[msg.step] = (msg.x, msg.y, msg.z)
        self.compute()

    def compute(self) -> None:
        self.connected = self.connected or self.pub.get_subscription_count() > 0
        while self.connected and self.next in self.masters and self.next in self.slaves:
            k = self.next
            u = control_input(*self.masters.pop(k), *self.slaves.pop(k), PAPER_GAINS.k1, PAPER_GAINS.k3, PARAMS)
            self.pub.publish(ControlInput(step=k, t=k * H, u=u, enabled=True, k1=PAPER_GAINS.k1, k3=PAPER_GAINS.k3))
            self.next = k + 1


def run(steps: int, timeout_s: float = 600.0) -> float:
    """Steps per second of the three processes, as fast as possible, for ``steps`` steps."""
    children = [
        subprocess.Popen([sys.executable, __file__, "--node", role, str(steps)], stdout=subprocess.PIPE, text=True)
        for role in ("slave", "controller", "master")
    ]
    try:
        out, _ = children[-1].communicate(timeout=timeout_s)
    finally:
        for child in children:
            if child.poll() is None:
                child.terminate()
                child.wait()
    return json.loads(out)["steps_per_s"]


def _node_main(role: str, steps: int) -> None:
    rclpy.init()
    node = {"master": Master, "slave": Slave, "controller": Controller}[role](steps)
    try:
        rclpy.spin(node)
    except (SystemExit, KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    if sys.argv[1] == "--node":
        _node_main(sys.argv[2], int(sys.argv[3]))
    else:
        print(json.dumps({"steps_per_s": run(int(sys.argv[1]))}))
