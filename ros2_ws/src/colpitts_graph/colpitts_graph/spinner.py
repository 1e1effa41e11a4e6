"""A lean spin loop for nodes whose hot path is their subscriptions (the lockstep ring).

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set in Python for every
callback it runs; with ~100 us per message that alone caps the ring far below
the rate it needs. ``Spinner`` spins one or several nodes of one context (a
node container spins the whole ring): it makes one wait set over their
subscriptions, services, clients and timers once, waits on it, and takes
*every* queued message of a ready subscription straight into its callback,
and calls a ready timer's callback directly too (the heartbeat fires 10 times
a second in every node). Anything else that is ready (a service request, a
client response) is left to a standard ``SingleThreadedExecutor.spin_once(0)``,
so parameter services, ``~/enable`` and futures work exactly as with
``rclpy.spin``; that executor rebuilds its wait set over every entity of every
node each time (0.3 ms, 1.2 ms at the 99th percentile, in the container), too
much to pay 30 times a second.

Nodes in one process hand their messages over intra-process: a message is in
the reader's queue as soon as ``publish`` returns. So when the callbacks of a
wake-up took anything, the spinner sweeps every subscription again at once
(a take is cheap, a wait is not), until a sweep takes nothing or
``SWEEP_BUDGET_S`` has passed; then it waits again. The budget matters as fast
as possible, where the ring feeds itself and a sweep would never end: services
and timers (the heartbeat) are seen only by a wait. With one node per process
a sweep could find nothing the wait did not report, and it is skipped.

A node with ``next_deadline()`` (a ``time.perf_counter()`` value or None) and
``on_deadline()`` methods is woken at those times (the master's pacing). The
due deadlines are served first in a turn; in a container what they published
is swept in the same turn, so a paced step costs one wait, not two.

With ``COLPITTS_STALL_TRACE=DIR`` in the environment each slow turn of the loop
is time-stamped, phase by phase (``colpitts_graph.stall_trace``); off, it costs
one ``is None`` test per phase.

Limits: the nodes' entities must all exist when the ``Spinner`` is made;
guard conditions and QoS event handlers are not waited on, and executor tasks
(e.g. a future's done-callbacks) run only when the fallback executor runs, so
callers poll ``future.done()`` instead. This uses rclpy's wait-set binding
(``rclpy.impl.implementation_singleton``), the one the executors use.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from colpitts_graph.stall_trace import StallTrace

SWEEP_BUDGET_S = 0.005


_Take = tuple[object, type, bool, Callable[[object], None]]  # (handle, message type, raw, callback)


def _take_all(takes: Sequence[_Take]) -> bool:
    """Take every queued message of each subscription into its callback; whether any was taken."""
    took = False
    for handle, msg_type, raw, callback in takes:
        while (taken := handle.take_message(msg_type, raw)) is not None:
            callback(taken[0])
            took = True
    return took


class Spinner:
    """Spin ``nodes``: subscriptions taken in bulk, everything else through a standard executor.

    Parameters
    ----------
    nodes : sequence of Node
        Of one context, with all their subscriptions, services, clients and timers already created.
    """

    def __init__(self, nodes: Sequence[Node]) -> None:
        self.nodes = list(nodes)
        context = self.nodes[0].context
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)
        for node in self.nodes:
            self.executor.add_node(node)
        subscriptions = [sub for node in self.nodes for sub in node.subscriptions]
        services = [service for node in self.nodes for service in node.services]
        clients = [client for node in self.nodes for client in node.clients]
        timers = [timer for node in self.nodes for timer in node.timers]
        self._stack = ExitStack()
        for entity in (*subscriptions, *services, *clients, *timers):
            self._stack.enter_context(entity.handle)
        self._stack.enter_context(context.handle)
        # What the loop needs per subscription, looked up once.
        self._takes: list[_Take] = [(sub.handle, sub.msg_type, sub.raw, sub.callback) for sub in subscriptions]
        self._sub_handles = [sub.handle for sub in subscriptions]
        self._service_handles = [service.handle for service in services]
        self._client_handles = [client.handle for client in clients]
        self._timer_handles = [timer.handle for timer in timers]
        self._timer_callbacks = [timer.callback for timer in timers]
        self._paced = [node for node in self.nodes if hasattr(node, "next_deadline")]
        self._sweep = len(self.nodes) > 1
        self._wait_set = _rclpy.WaitSet(
            len(subscriptions), 0, len(timers), len(clients), len(services), 0, context.handle
        )
        self._trace = StallTrace.from_env()

    def close(self) -> None:
        """Release the handles (before the nodes are destroyed)."""
        self._stack.close()
        if self._trace is not None:
            self._trace.close()
        self.executor.shutdown(timeout_sec=0)

    def _next_due(self) -> float | None:
        dues = [due for node in self._paced if (due := node.next_deadline()) is not None]
        return min(dues) if dues else None

    def spin_once(self, timeout_s: float) -> None:
        """Wait at most ``timeout_s`` (less if a deadline is due) and run whatever is ready."""
        wait_set = self._wait_set
        trace = self._trace
        start = time.perf_counter()
        if (due := self._next_due()) is not None:
            timeout_s = max(0.0, min(timeout_s, due - start))
        wait_set.clear_entities()
        for handle in self._sub_handles:
            wait_set.add_subscription(handle)
        for handle in self._service_handles:
            wait_set.add_service(handle)
        for handle in self._client_handles:
            wait_set.add_client(handle)
        for handle in self._timer_handles:
            wait_set.add_timer(handle)
        wait_set.wait(round(timeout_s * 1e9))
        if trace is not None:
            marks, ran = [start, time.perf_counter()], []
        other = bool(wait_set.get_ready_entities("service") or wait_set.get_ready_entities("client"))
        paced = False
        if self._paced:
            now = time.perf_counter()
            for node in self._paced:
                if (due := node.next_deadline()) is not None and now >= due:
                    node.on_deadline()
                    paced = True
        if trace is not None:
            marks.append(time.perf_counter())
        # What a paced publish set off is in this process's queues already: in a container it is swept at once,
        # not after another wait (a wait-set build and wait cost more than the sweep's takes).
        if paced and self._sweep:
            took = _take_all(self._takes)
        else:
            took = _take_all([take for i, take in enumerate(self._takes) if wait_set.is_ready("subscription", i)])
        sweep_until = time.perf_counter() + SWEEP_BUDGET_S
        while took and self._sweep and time.perf_counter() < sweep_until:
            took = _take_all(self._takes)
        if trace is not None:
            marks.append(time.perf_counter())
        for i, handle in enumerate(self._timer_handles):
            # is_timer_ready: a cancelled timer can be reported ready (rclpy's executor checks it too).
            if wait_set.is_ready("timer", i) and handle.is_timer_ready():
                handle.call_timer()
                self._timer_callbacks[i]()
                if trace is not None:
                    ran.append(getattr(self._timer_callbacks[i], "__qualname__", "timer"))
        if trace is not None:
            marks.append(time.perf_counter())
        if other:
            self.executor.spin_once(timeout_sec=0)
        if trace is not None:
            marks.append(time.perf_counter())
            trace.turn(marks, max(0.0, marks[1] - start - timeout_s), ran)

    def spin(self, *, stop: Callable[[], bool], poll_s: float = 0.1, batch_s: float = 0.0) -> None:
        """Spin until ``stop()`` is true (checked at least every ``poll_s``) or the context is shut down.

        ``batch_s`` > 0 sleeps that long after each wake-up, so that messages queue up and one wake-up takes a
        batch: for a node that only watches (a viewer), waking per message would cost a core on its own.
        """
        while not stop() and rclpy.ok(context=self.context):
            self.spin_once(poll_s)
            if batch_s > 0.0:
                time.sleep(batch_s)
