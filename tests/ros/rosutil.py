"""Helpers of the rclpy integration tests in tests/ros (tests/conftest.py is the one conftest).

Importing this module

* points Cyclone DDS at the loopback-only config next to this file and limits discovery to
  localhost, unless the environment already says otherwise (docs/ROS.md: LOCALHOST alone still
  lets Cyclone advertise other interfaces) — right for a single-machine test run, harmless
  elsewhere;
* skips the importing test module unless rclpy and the built tbm_thrust_msgs are available
  (``pytest.importorskip``), so without ROS the tests are collected and reported as skipped.

:func:`ros_session` gives each test a fresh ``Context`` on its own domain id, one executor
(the nodes' own LoopExecutor; rclpy's SingleThreadedExecutor when asked), and spinning on
explicit predicates (never sleeps); it tears down
nodes -> executor -> context.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

LOOPBACK = Path(__file__).with_name('cyclonedds-loopback.xml')
os.environ.setdefault('CYCLONEDDS_URI', LOOPBACK.as_uri())
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

rclpy = pytest.importorskip('rclpy', reason='needs ROS 2 Jazzy (rclpy) — not installable on '
                                            'this machine')
pytest.importorskip('tbm_thrust_msgs.msg', reason='needs tbm_thrust_msgs built by colcon and '
                                                  'its install/setup.bash sourced')

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402, F401
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from tbm_thrust_control.nodes.executor import LoopExecutor  # noqa: E402

_domains = itertools.count((os.getpid() * 7) % 100)


def _next_domain() -> int:
    """Candidate domain ids 1..100, a different one for each test of this process."""
    return next(_domains) % 100 + 1


@contextlib.contextmanager
def _domain_id() -> Iterator[int]:
    try:
        from domain_coordinator import domain_id
    except ImportError:  # not installed: rely on the per-test sequence alone
        yield _next_domain()
        return
    with domain_id(selector=_next_domain) as did:
        yield did


def params(**values: Any) -> list[Parameter]:
    """Parameter overrides; ``__`` in a keyword stands for '.' (``plant__V_dead=0.05``)."""
    return [Parameter(k.replace('__', '.'), value=v) for k, v in values.items()]


class RosSession:
    """One test's ROS world: ``context``, ``executor``, the nodes added to it."""

    def __init__(self, context: Context, domain_id: int,
                 executor: Callable[..., Any] = LoopExecutor) -> None:
        self.context = context
        self.domain_id = domain_id
        self.executor = executor(context=context)
        self.nodes: list[Node] = []

    def add(self, node: Node) -> Any:
        """Spin ``node`` in this session's executor; returns it."""
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name: str) -> Node:
        """A plain helper node (test publishers, subscribers, clients)."""
        return self.add(Node(name, context=self.context))

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 30.0,
                   what: str = 'condition') -> None:
        """Spin until ``predicate()`` is true; fail after ``timeout`` seconds of wall time."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                pytest.fail(f'timed out after {timeout:g} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.05)

    def spin_for(self, seconds: float) -> None:
        """Spin (serving every callback) for ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        for node in reversed(self.nodes):
            self.executor.remove_node(node)
            node.destroy_node()
        self.nodes.clear()
        self.executor.shutdown()


@contextlib.contextmanager
def ros_session(executor: Callable[..., Any] = LoopExecutor) -> Iterator[RosSession]:
    """A fresh Context on a domain id of its own, initialised; torn down on exit. The nodes
    spin on ``executor`` (the nodes' own LoopExecutor by default; rclpy's
    SingleThreadedExecutor for a comparison)."""
    with _domain_id() as did:
        context = Context()
        rclpy.init(context=context, domain_id=did)
        session = RosSession(context, did, executor)
        try:
            yield session
        finally:
            session.close()
            context.try_shutdown()


class Collector:
    """Messages received on topics, by topic (subscriptions on a helper node)."""

    def __init__(self, node: Node, topics: dict[str, Any], qos: Any = 10) -> None:
        self.node = node
        self.messages: dict[str, list[Any]] = {t: [] for t in topics}
        self.subs = {t: node.create_subscription(
            cls, t, lambda msg, t=t: self.messages[t].append(msg), qos)
            for t, cls in topics.items()}

    def matched(self) -> bool:
        """Every subscription has found a publisher."""
        return all(s.get_publisher_count() > 0 for s in self.subs.values())

    def count(self, topic: str) -> int:
        return len(self.messages[topic])


def set_parameter(ros: Any, client: Any, name: str, value: object) -> tuple[bool, str]:
    """``ros2 param set`` through a SetParameters ``client``: (successful, reason)."""
    from rcl_interfaces.srv import SetParameters
    future = client.call_async(SetParameters.Request(
        parameters=[p.to_parameter_msg() for p in params(**{name: value})]))
    ros.spin_until(future.done, what=f'set {name}')
    result = future.result().results[0]
    return result.successful, result.reason


def stamp(msg: Any) -> int:
    """Header stamp (or Clock time) of a message, ns."""
    t = getattr(msg, 'header', msg)
    t = getattr(t, 'stamp', getattr(t, 'clock', t))
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)
