"""A lean single-threaded executor for the loop nodes (rclpy; imported by the node mains).

Why: Jazzy's ``SingleThreadedExecutor.spin_once`` rebuilds its wait set from every entity of
every node on each call (a ``WaitSet`` object, a context manager per handle, the QoS event
handlers of each publisher and subscription, the seven parameter services) and wraps each
callback in a ``Task`` whose handler triggers the executor's guard condition twice — which
wakes the next wait at once for another rebuild. Measured on this 2-core machine: about 250 us
per message taken, the largest cost of a lockstep step (docs/ROS.md, "Lockstep speed").
rclpy's ``EventsExecutor`` (rclpy.experimental) is not in Jazzy's rclpy 7.1.

:class:`LoopExecutor` keeps one wait set, rebuilt only when the nodes' entities change, and
runs the hot entities itself: every ready subscription (message taken and its callback
called) and every ready timer, all of one wait in one pass. Everything else — parameter
services, clients, QoS event handlers, guard conditions — is rare, and the stock
implementation runs it: when a wait returns one of them ready (or nothing the fast path
runs), one ``SingleThreadedExecutor.spin_once(0)`` follows; so a ``ros2 param set`` is served
between two steps of a busy lockstep. Callbacks must be plain functions (no
coroutines), as in every node of this suite; one thread, so callback groups need no locks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.event_handler import EventHandler
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription

EVENT_EVERY = 128
"""QoS event handlers join every this many waits (and the stock path's)."""
IDLE_WAIT_NS = 250_000_000
"""Longest single wait (ns): an idle node runs the stock path this often."""


class LoopExecutor(SingleThreadedExecutor):
    """``SingleThreadedExecutor`` with a cached wait set and a direct path for subscriptions
    and timers (module docstring). ``taken`` counts the messages taken on the fast path."""

    def __init__(self, *, context: Any = None) -> None:
        super().__init__(context=context)
        self._key: tuple[Any, ...] | None = None
        self._ws: Any = None
        self._subs: list[tuple[Any, Any, bool]] = []
        self._timers: list[tuple[Any, Any]] = []
        self._guards: list[Any] = []
        self._node_guards: list[Any] = []
        self._services: list[Any] = []
        self._clients: list[Any] = []
        self._waitables: list[Any] = []
        self._events: list[Any] = []
        self._n_events = 0
        self._spins = 0
        self.taken = 0

    def _entities(self) -> tuple[Any, ...]:
        nodes = self.get_nodes()
        return (tuple(nodes),
                tuple(s for n in nodes for s in n.subscriptions),
                tuple(t for n in nodes for t in n.timers),
                tuple(g for n in nodes for g in n.guards),
                tuple(s for n in nodes for s in n.services),
                tuple(c for n in nodes for c in n.clients),
                tuple(w for n in nodes for w in n.waitables))

    def _rebuild(self, key: tuple[Any, ...]) -> None:
        _, subs, timers, guards, services, clients, waitables = key
        self._key = key
        self._subs = [(s, s.handle, s._callback_type is Subscription.CallbackType.MessageOnly)
                      for s in subs]
        self._timers = [(t, t.handle) for t in timers]
        self._node_guards = list(guards)
        self._guards = [g.handle for g in (*guards, self._guard, self._sigint_gc)
                        if g is not None]
        self._services = [s.handle for s in services]
        self._clients = [c.handle for c in clients]
        # QoS event handlers (one per publisher and subscription): their event handles go
        # into the wait set directly; other waitables add themselves
        self._events = [w._EventHandler__event for w in waitables
                        if type(w) is EventHandler]
        self._waitables = [w for w in waitables if type(w) is not EventHandler]
        events = sum(w.get_num_entities().num_events for w in waitables)
        self._n_events = events
        self._ws = _rclpy.WaitSet(len(self._subs), len(self._guards), len(self._timers),
                                  len(self._clients), len(self._services), events,
                                  self._context.handle)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Wait (``timeout_sec``; None = forever) and run every ready subscription and timer;
        anything else through the stock executor."""
        if self._is_shutdown:
            return
        key = self._entities()
        if key != self._key:
            self._rebuild(key)
        ws = self._ws
        ws.clear_entities()
        for _, handle, _ in self._subs:
            ws.add_subscription(handle)
        for handle in self._guards:
            ws.add_guard_condition(handle)
        for _, handle in self._timers:
            ws.add_timer(handle)
        for handle in self._clients:
            ws.add_client(handle)
        for handle in self._services:
            ws.add_service(handle)
        # QoS events (incompatible QoS or type: a warning) are rare and stay set until
        # taken: checked every EVENT_EVERY waits, and by the stock path whenever a wait
        # returns nothing — which an idle node's capped wait does every IDLE_WAIT
        events = self._spins % EVENT_EVERY == 0
        self._spins += 1
        if events:
            for event in self._events:
                ws.add_event(event)
            for w in self._waitables:
                w.add_to_wait_set(ws)
        timeout = (IDLE_WAIT_NS if timeout_sec is None or timeout_sec < 0
                   else min(int(timeout_sec * 1e9), IDLE_WAIT_NS))
        ws.wait(timeout)
        if self._is_shutdown:
            return
        if not self._context.ok():
            raise ExternalShutdownException()
        ready_timers = ws.get_ready_entities('timer')
        ready_subs = ws.get_ready_entities('subscription')
        ready_guards = ws.get_ready_entities('guard_condition')
        ran = False
        if ready_timers:
            for tmr, handle in self._timers:
                if handle.pointer in ready_timers and handle.is_timer_ready():
                    handle.call_timer()
                    tmr.callback()
                    ran = True
        if ready_subs:
            for sub, handle, message_only in self._subs:
                if handle.pointer in ready_subs:
                    info = handle.take_message(sub.msg_type, sub.raw)
                    if info is not None:
                        self.taken += 1
                        if message_only:
                            sub.callback(info[0])
                        else:
                            sub.callback(*info)
                        ran = True
        if (ready_guards or not ran or ws.get_ready_entities('service')
                or ws.get_ready_entities('client')
                or (events and any(ws.is_ready('event', i) for i in range(self._n_events)))):
            for gc in self._node_guards:  # consumed by this wait: the stock path runs them
                if gc.handle.pointer in ready_guards:
                    gc.trigger()
            super().spin_once(timeout_sec=0)


def spin(*nodes: Any, until: Callable[[], bool] | None = None, period: float = 0.1) -> None:
    """Run the callbacks of ``nodes`` (one context) on one :class:`LoopExecutor` until the
    context shuts down (or ``until()`` is true, checked every ``period`` s of wall time at
    least) — the nodes' ``rclpy.spin``."""
    context = nodes[0].context
    executor = LoopExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        while context.ok() and not (until is not None and until()):
            executor.spin_once(None if until is None else period)
    finally:
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown(timeout_sec=0.0)


def run(factory: Callable[[], Any], name: str, args: list[str] | None = None) -> None:
    """A node's ``main()``: rclpy.init, the node from ``factory`` (common.create_node: a
    configuration error is one line and exit status 2), :func:`spin` until Ctrl-C or an
    external shutdown, then the node destroyed and rclpy shut down."""
    import rclpy

    from tbm_thrust_control.nodes.common import create_node

    rclpy.init(args=args)
    node = create_node(factory, name)
    try:
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
