"""The plant node's watch over the loop's graph: who is silent when a step waits, and which
role has two publishers (lockstep refuses to run ambiguous). A mixin of
:class:`tbm_thrust_sim.nodes.plant_node.PlantNode`, whose publishers and subscriptions it
reads."""

from __future__ import annotations

from typing import Any

from tbm_thrust_control import messages as m
from tbm_thrust_sim.nodes import common as c


class LoopGraphWatch:
    """Methods of the plant node over the ROS graph (``self`` is the node)."""

    clock_pub: Any
    global_clock_pub: Any
    state_pubs: list[Any]
    sensor_pubs: list[Any]
    attitude_pub: Any
    measured_pub: Any
    command_subs: list[Any]
    moment_sub: Any
    zones: list[int]
    shield: bool
    ideal: bool
    lockstep: bool
    started: bool
    ambiguous: str
    n: int
    h: float
    _diag_due: bool
    _throttle: Any

    def _suspects(self, missing: list[str]) -> list[str]:
        """The missing answers of a step, each named by the node most likely silent: a
        command is missing when its controller is gone or when the controller lacks its set
        point (scenario node, or the attitude controller in the zones mode)."""
        out = []
        scenario_gone = self.clock_pub.get_subscription_count() == 0
        zones_mode = self.shield and not self.ideal
        for key in missing:
            if key == 'moments':
                out.append("the attitude controller's moments "
                           f'({self.moment_sub.topic_name})' if self.moment_sub else key)
                continue
            i = int(key.split('_')[1])
            sp = self.resolve_topic_name(c.zone_topic(i, 'setpoint'))
            if self.command_subs[i].get_publisher_count() == 0:
                out.append(f'zone {i} controller (nobody publishes '
                           f'{self.command_subs[i].topic_name})')
            elif zones_mode and self.count_publishers(sp) == 0:
                out.append(f'the attitude controller (zone {i} has no set point: nobody '
                           f'publishes {sp})')
            elif scenario_gone:
                out.append(f'the scenario node (zone {i} has no set point: nobody subscribes '
                           f'to {self.clock_pub.topic_name})')
            elif self.count_publishers(sp) == 0:
                out.append(f'the scenario node (zone {i} has no set point: nobody publishes '
                           f'{sp})')
            else:
                out.append(f'zone {i} controller ({self.command_subs[i].topic_name})')
        return out

    def _roles(self) -> list[tuple[str, int, str]]:
        """(topic, publishers allowed, who) of every role on this machine's loop topics."""
        own = [self.clock_pub, *self.state_pubs, *self.sensor_pubs, self.attitude_pub,
               self.measured_pub]
        if self.global_clock_pub is not None:
            own.append(self.global_clock_pub)
        roles = [(p.topic_name, 1, 'another plant (or a replay) publishes on this machine')
                 for p in own]
        for i in self.zones:
            roles.append((self.command_subs[i].topic_name, 1,
                          f'more than one node commands zone {i}'))
            roles.append((self.resolve_topic_name(c.zone_topic(i, 'setpoint')), 1,
                          f'two set-point sources for zone {i}'))
        if self.shield:
            roles.append((self.resolve_topic_name(c.relative(m.ATTITUDE_SETPOINT_TOPIC)), 1,
                          'two scenario nodes'))
            roles.append((self.resolve_topic_name(c.relative(m.ATTITUDE_CONTROLLER_STATE)), 1,
                          'two attitude controllers'))
        return roles

    def _check_graph(self, now: int) -> None:
        """Lockstep refuses to run ambiguous: a second publisher in a role pauses it (or
        keeps it from starting) until it is gone; realtime warns."""
        problems = []
        for topic, allowed, who in self._roles():
            if self.count_publishers(topic) <= allowed:
                continue
            nodes = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                           for i in self.get_publishers_info_by_topic(topic))
            problems.append(f'{len(nodes)} publishers on {topic} ({", ".join(nodes)}): {who}')
        text = '; '.join(problems)
        if text == self.ambiguous:
            if text and self._throttle('ambiguous', now):
                self._report_ambiguous(text)
            return
        was, self.ambiguous = self.ambiguous, text
        self._diag_due = True
        if text:
            self._throttle.reset('ambiguous')
            self._throttle('ambiguous', now)
            self._report_ambiguous(text)
        elif was:
            self.get_logger().info('one publisher per role again' + (
                f'; re-sending step t = {self.n * self.h:g} s' if self.lockstep
                and self.started else ''))
            if self.lockstep and self.started:
                self._publish_step()

    def _report_ambiguous(self, text: str) -> None:
        if not self.lockstep:
            self.get_logger().warn(text)
        elif self.started:
            self.get_logger().error(f'lockstep paused at t = {self.n * self.h:g} s: {text}; '
                                    'stop the extra node(s) to resume')
        else:
            self.get_logger().error(f'refusing to start: {text}; stop the extra node(s)')
