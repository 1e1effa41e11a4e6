"""A lean spin loop for nodes whose hot path is their subscriptions (the lockstep ring).

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set in Python for every
callback it runs; with ~100 us per message that alone caps the ring far below
the rate it needs. ``Spinner`` builds one wait set over the node's
subscriptions, services and clients, waits on it, and takes *every* queued
message of a ready subscription straight into its callback. Anything else
that is ready (a service request, a client response) is left to a standard
``SingleThreadedExecutor.spin_once(0)``, so parameter services, ``~/enable``
and futures work exactly as with ``rclpy.spin``.

Limits: the node's entities must all exist when the ``Spinner`` is made
(timers and guard conditions are not waited on: a node that needs a periodic
wakeup passes ``deadline``/``on_deadline`` instead); QoS event handlers and
executor tasks (e.g. a future's done-callbacks) run only when the fallback
executor runs, so callers poll ``future.done()`` instead. This uses rclpy's wait-set binding
(``rclpy.impl.implementation_singleton``), the one the executors use.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import ExitStack

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node


class Spinner:
    """Spin ``node``: subscriptions taken in bulk, everything else through a standard executor.

    Parameters
    ----------
    node : Node
        With all its subscriptions, services and clients already created.
    deadline : callable, optional
        ``time.perf_counter()`` value of the next wakeup the node wants, or None for none.
    on_deadline : callable, optional
        Called once a wakeup time has passed.
    """

    def __init__(
        self,
        node: Node,
        *,
        deadline: Callable[[], float | None] | None = None,
        on_deadline: Callable[[], None] | None = None,
    ) -> None:
        self.node = node
        self._deadline, self._on_deadline = deadline, on_deadline
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self._subs = list(node.subscriptions)
        self._services = list(node.services)
        self._clients = list(node.clients)
        self._stack = ExitStack()
        for entity in (*self._subs, *self._services, *self._clients):
            self._stack.enter_context(entity.handle)
        self._stack.enter_context(node.context.handle)
        self._wait_set = _rclpy.WaitSet(
            len(self._subs), 0, 0, len(self._clients), len(self._services), 0, node.context.handle
        )

    def close(self) -> None:
        """Release the handles (before the node is destroyed)."""
        self._stack.close()
        self.executor.shutdown(timeout_sec=0)

    def spin_once(self, timeout_s: float) -> None:
        """Wait at most ``timeout_s`` (less if a deadline is due) and run whatever is ready."""
        wait_set = self._wait_set
        if self._deadline is not None and (due := self._deadline()) is not None:
            timeout_s = max(0.0, min(timeout_s, due - time.perf_counter()))
        wait_set.clear_entities()
        for sub in self._subs:
            wait_set.add_subscription(sub.handle)
        for service in self._services:
            wait_set.add_service(service.handle)
        for client in self._clients:
            wait_set.add_client(client.handle)
        wait_set.wait(round(timeout_s * 1e9))
        other = bool(wait_set.get_ready_entities("service") or wait_set.get_ready_entities("client"))
        for i, sub in enumerate(self._subs):
            if wait_set.is_ready("subscription", i):
                handle, msg_type, raw, callback = sub.handle, sub.msg_type, sub.raw, sub.callback
                while (taken := handle.take_message(msg_type, raw)) is not None:
                    callback(taken[0])
        if self._deadline is not None and (due := self._deadline()) is not None and time.perf_counter() >= due:
            self._on_deadline()
        if other:
            self.executor.spin_once(timeout_sec=0)

    def spin(self, *, stop: Callable[[], bool], poll_s: float = 0.1) -> None:
        """Spin until ``stop()`` is true (checked at least every ``poll_s``) or the context is shut down."""
        while not stop() and rclpy.ok(context=self.node.context):
            self.spin_once(poll_s)
