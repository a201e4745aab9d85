"""Readiness as a fact (docs/interfaces.md, "Readiness"): each node says whether it is connected.

Every node of the stack publishes one latched diagnostic_msgs/DiagnosticStatus on
`clover/readiness` (name = the node's fully qualified name, level OK when every condition
holds, WARN otherwise, one KeyValue per condition: 'true' / 'false', and one KeyValue
'subscribes': the absolute names of the node's subscriptions, comma-separated, so that a client
listing the graph knows which of them discovery has still to show), re-published whenever a
condition changes. `clover up` aggregates the nodes it started into a latched
DiagnosticArray on `clover/ready` (first status: the stack as a whole) and a std_srvs/Trigger
service `clover/ready`. Clients wait on those instead of sleeping.

`Readiness` and `StackReadiness` are plain data (tested without ROS); `ReadinessReporter` is
the node-side helper (needs rclpy).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType

from . import names

OK = 0                              # DiagnosticStatus levels
WARN = 1
STACK_ENV = 'CLOVER_STACK'          # set by `clover up` for its children: 'clover up'
STACK_STATUS_NAME = 'clover: stack'
SUBSCRIBES_KEY = 'subscribes'       # KeyValue of a node's subscriptions (see the module docstring)


@dataclass(frozen=True)
class Readiness:
    """One node's readiness: its conditions in a fixed order, each true or false."""
    node: str
    conditions: tuple[tuple[str, bool], ...]
    stack: str = ''                  # 'clover up' when started by it (clients then wait on the stack)
    subscribes: tuple[str, ...] = ()  # absolute names of the node's subscriptions (not a condition)

    @property
    def ready(self) -> bool:
        return all(ok for _, ok in self.conditions)

    @property
    def missing(self) -> list[str]:
        return [name for name, ok in self.conditions if not ok]

    def text(self) -> str:
        return 'ready' if self.ready else 'waiting for ' + ', '.join(self.missing)

    def to_status(self) -> DiagnosticStatus:
        values = [KeyValue(key=k, value='true' if ok else 'false') for k, ok in self.conditions]
        if self.stack:
            values.append(KeyValue(key='stack', value=self.stack))
        if self.subscribes:
            values.append(KeyValue(key=SUBSCRIBES_KEY, value=','.join(self.subscribes)))
        return DiagnosticStatus(level=bytes([OK if self.ready else WARN]), name=self.node,
                                message=self.text(), hardware_id='clover', values=values)

    @classmethod
    def from_status(cls, status: DiagnosticStatus) -> Readiness:
        conds, stack, subscribes = [], '', ()
        for kv in status.values:
            if kv.key == 'stack':
                stack = kv.value
            elif kv.key == SUBSCRIBES_KEY:
                subscribes = tuple(t for t in kv.value.split(',') if t)
            else:
                conds.append((kv.key, kv.value == 'true'))
        return cls(status.name, tuple(conds), stack, subscribes)


class StackReadiness:
    """What `clover up` knows: the latest Readiness of each node it expects."""

    def __init__(self, expected: dict[str, str]) -> None:
        self.expected = dict(expected)          # label ('driver') -> node name ('/clover/clover_driver')
        self.nodes: dict[str, Readiness] = {}

    def update(self, r: Readiness) -> bool:
        """Take one node's readiness; True if anything changed."""
        if r.node not in self.expected.values() or self.nodes.get(r.node) == r:
            return False
        self.nodes[r.node] = r
        return True

    @property
    def ready(self) -> bool:
        return all(self.nodes.get(n) is not None and self.nodes[n].ready for n in self.expected.values())

    def waiting_for(self) -> list[str]:
        """'driver: waiting for link up' ... for every node not ready (or never heard of)."""
        out = []
        for label, node in self.expected.items():
            r = self.nodes.get(node)
            if r is None:
                out.append(f'{label}: no readiness from {node} yet')
            elif not r.ready:
                out.append(f'{label}: {r.text()}')
        return out

    def text(self) -> str:
        if self.ready:
            return 'ready: ' + ', '.join(self.expected)
        return 'not ready: ' + '; '.join(self.waiting_for())

    def to_array(self, stamp=None) -> DiagnosticArray:
        head = DiagnosticStatus(level=bytes([OK if self.ready else WARN]), name=STACK_STATUS_NAME,
                                message=self.text(), hardware_id='clover',
                                values=[KeyValue(key=label, value='true' if (
                                    self.nodes.get(node) is not None and self.nodes[node].ready) else 'false')
                                    for label, node in self.expected.items()])
        msg = DiagnosticArray(status=[head] + [self.nodes[n].to_status() for n in self.expected.values()
                                               if n in self.nodes])
        if stamp is not None:
            msg.header.stamp = stamp
        return msg


def stack_ready(msg: DiagnosticArray) -> tuple[bool, str]:
    """(ready, text) of a `clover/ready` message."""
    for st in msg.status:
        if st.name == STACK_STATUS_NAME:
            return st.level[0] == OK, st.message
    return False, 'no stack status in the message'


def steady_timer(node, period: float, callback):
    """A node timer on the steady clock: it keeps firing with use_sim_time true and no /clock
    (a timer on the node's ROS clock would wait for simulated time that never comes)."""
    return node.create_timer(period, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


class ReadinessReporter:
    """Node side: evaluates `check()` (condition name -> bool) every `period` s and publishes
    the node's Readiness on `topic` (latched) whenever it changes."""

    def __init__(self, node, check: Callable[[], dict[str, bool]], period: float = 0.2,
                 topic: str = names.READINESS) -> None:
        from .qos import READINESS_PUB
        self._node = node
        self._check = check
        self._name = node.get_fully_qualified_name()
        self._stack = os.environ.get(STACK_ENV, '')
        self._pub = node.create_publisher(DiagnosticStatus, topic, READINESS_PUB)
        self.current: Readiness | None = None
        self._timer = steady_timer(node, period, self.update)
        self.update()

    def update(self) -> None:
        if not self._node.context.ok():
            return      # shutting down: the lost match is the stop itself, not news (no rosout)
        r = Readiness(self._name, tuple(self._check().items()), self._stack,
                      tuple(sorted({s.topic_name for s in self._node.subscriptions})))
        if r != self.current:
            self.current = r
            try:
                self._pub.publish(r.to_status())
            except Exception:   # noqa: BLE001 - the context is shutting down
                return
            if r.ready:
                self._node.get_logger().info('ready')
            else:
                self._node.get_logger().info(r.text())
