# Copyright 2026 The PVTOL node suite authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
rclpy plumbing shared by the nodes: parameters, refusing changes, spinning, tick inputs.

This module imports rclpy and message types; the cores never import it.
"""

import signal
import sys

from pvtol_control.nodes.paramspec import ParamError
from pvtol_control.nodes.ticker import SteadyTicker
from pvtol_control.nodes.tickinputs import INPUT_PATHS, InputQueue, LossCounter
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import InvalidHandle, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.qos import HistoryPolicy, QoSProfile
from rclpy.subscription import Subscription


def descriptor(spec):
    """Build a ParameterDescriptor with the spec's description, range and read-only flag."""
    desc = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.kind == 'float' and spec.low is not None and spec.high is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    elif spec.kind == 'int' and spec.low is not None and spec.high is not None:
        desc.integer_range = [IntegerRange(
            from_value=int(spec.low), to_value=int(spec.high), step=1)]
    if spec.choices:
        desc.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    return desc


def declare(node, specs):
    """Declare every spec on ``node``; return the values it starts with, by name."""
    return {s.name: node.declare_parameter(s.name, s.default, descriptor(s)).value
            for s in specs}


def publisher(node, msg_type, topic, qos=10):
    """
    Create a publisher without rclpy's default event handlers; return it.

    Each handler is a waitable the executor walks on every wake, and on a publisher the
    defaults only repeat what the subscriber on the other end reports itself
    (incompatible QoS or type).  Subscriptions keep theirs (a ``TickInput``'s too:
    ``TakenAtTick`` lets them be waited on): there a mismatch means our node receives
    nothing, and it says so.
    """
    return node.create_publisher(msg_type, topic, qos,
                                 event_callbacks=PublisherEventCallbacks(
                                     use_default_callbacks=False))


class TakenAtTick(CallbackGroup):
    """
    A callback group whose subscriptions the executor never waits on: the tick takes.

    rclpy's executor (``Executor._wait_for_ready_callbacks``, rclpy 7.1) puts into its
    wait set only the entities whose group's ``can_execute`` says yes; a message for a
    subscription here wakes nobody and waits in the subscription's history.  The
    group's other entities (the subscription's QoS event handlers) are waited on and
    run as in a reentrant group.
    """

    def can_execute(self, entity):
        """Whether the executor may wait on and run ``entity``: not a subscription."""
        return not isinstance(entity, Subscription)

    def beginning_execution(self, entity):
        """Let everything but a subscription run (they never become ready here)."""
        return not isinstance(entity, Subscription)

    def ending_execution(self, entity):
        """Nothing to release."""


def _with_depth(qos, depth):
    """Return a copy of ``qos`` (a QoSProfile or a depth) as KEEP_LAST of ``depth``."""
    if not isinstance(qos, QoSProfile):
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth)
    fields = {slot[1:]: getattr(qos, slot) for slot in QoSProfile.__slots__}
    fields.update(history=HistoryPolicy.KEEP_LAST, depth=depth)
    return QoSProfile(**fields)


class TickInput:
    """
    One subscription whose messages the node's tick takes, oldest first.

    ``take`` (the default path): the subscription's history is KEEP_LAST of ``depth``
    (``tickinputs.queue_depth``), in a ``TakenAtTick`` group, so no message wakes the
    executor; ``take`` empties it with ``Subscription.handle.take_message(msg_type,
    raw)``, the ``_rclpy`` call ``Executor._take_subscription`` makes (rclpy 7.1 has no
    public take on a subscription).  Losses to a full history are estimated from the
    stamps (``tickinputs.LossCounter``).

    ``raw``: the messages are the serialized bytes (``cdr`` reads them), on both paths.

    ``callbacks`` (the fallback, chosen by ``path`` or taken by itself when that call is
    missing or refuses its arguments, at start-up or later): an ordinary subscription
    whose callback puts each message with ``received()`` (its arrival time) into a
    ``tickinputs.InputQueue`` of ``depth``, which counts its losses exactly.
    """

    def __init__(self, node, msg_type, topic, qos, depth, stamp_of, received, path='take',
                 raw=False):
        if path not in INPUT_PATHS:
            raise ParamError(f'input path {path!r} is not one of {", ".join(INPUT_PATHS)}')
        self.node, self.msg_type, self.topic = node, msg_type, topic
        self.qos, self.depth = qos, int(depth)
        self._stamp_of, self._received, self.raw = stamp_of, received, raw
        self.queue = InputQueue(self.depth)
        self.losses = LossCounter(self.depth)
        self.sub = None
        self.path = None
        self.fallback_reason = ''
        self._pending = []
        if path == 'take':
            self.sub = node.create_subscription(
                msg_type, topic, self._never, _with_depth(qos, self.depth),
                callback_group=TakenAtTick(), raw=raw)
            self.path = 'take'
            self._pending = self._take_all()     # a probe: None at once where it cannot
        if self.path != 'take':
            self._open_callbacks()

    @staticmethod
    def _never(msg):
        """Do nothing: the callback of a taken subscription, which the executor never runs."""

    def _open_callbacks(self):
        self.path = 'callbacks'
        self.sub = self.node.create_subscription(self.msg_type, self.topic, self._on_msg,
                                                 self.qos, raw=self.raw)

    def _on_msg(self, msg):
        self.queue.put((msg, self._received()))

    def _fall_back(self, why):
        self.fallback_reason = why
        self.node.get_logger().warning(
            f'{self.topic}: cannot take from the subscription at the tick ({why}); one '
            'callback per message instead')
        self.node.destroy_subscription(self.sub)
        self._open_callbacks()

    def _take_all(self):
        """Take what the history holds (a little more if it arrives meanwhile)."""
        sub = self.sub
        out = []
        try:
            with sub.handle:
                for _ in range(self.depth + 1):
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                    if taken is None:
                        break
                    out.append(taken[0])
        except InvalidHandle:           # destroyed (shutting down)
            pass
        except (AttributeError, TypeError) as error:
            self._fall_back(f'{type(error).__name__}: {error}')
        return out

    def take(self):
        """Return [(message, received)] since the last take; received None where taken."""
        if self.path == 'take':
            msgs, self._pending = self._pending + self._take_all(), []
            if self.path == 'take':
                self.losses.taken([self._stamp_of(m) for m in msgs])
            return [(m, None) for m in msgs]
        return self.queue.take()

    @property
    def lost(self):
        """Messages lost to a full queue: counted (callbacks) or estimated (take)."""
        return self.losses.lost + self.queue.lost

    @property
    def full_takes(self):
        """Count the takes that found the queue full (only then can one have been lost)."""
        return self.losses.full_takes + self.queue.full_takes


def steady_ticker(node, period, callback, name, between=None):
    """
    Return a started ``ticker.SteadyTicker`` calling ``callback`` every ``period`` s.

    ``between(timeout)`` is what the thread does while it waits (see ``ticker``).

    A failure of ``callback`` is logged with its traceback and shuts rclpy down, so the
    process ends (status 1 from ``spin``, which looks for ``node.ticker``) instead of
    living on without its tick.
    """
    def failed(error, text):
        if not rclpy.ok():              # shutting down: the publishers went first
            ticker.failed = None
            return
        node.get_logger().error(f'{name} failed: {error}\n{text}')
        rclpy.try_shutdown()
    ticker = SteadyTicker(period, callback, name, failed, between=between)
    return ticker.start()


def header_stamp(msg):
    """Return the header stamp of ``msg`` in seconds."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def result(ok, reason=''):
    """Build the SetParametersResult a parameters callback returns."""
    return SetParametersResult(successful=bool(ok), reason=reason)


def changes(params):
    """Return the {name: value} of a parameters callback's list, without use_sim_time."""
    return {p.name: p.value for p in params if p.name != 'use_sim_time'}


def spin(node_class, args=None):
    """
    Run one node until shutdown, the Jazzy way; return the process exit status.

    init, build the node, spin; KeyboardInterrupt and ExternalShutdownException end
    the spin; the node is destroyed and rclpy shut down in any case.  A second SIGINT
    during the clean-up (a terminal's Ctrl-C reaches the node and ``ros2 launch``
    forwards another) is ignored, so clean-up is not cut short.  A refused parameter
    at start-up (ours, or rclpy's range and type checks) ends the process with
    status 1 and the reason on stderr.
    """
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = node_class()
        rclpy.spin(node)
    except (ParamError, ParameterException) as error:
        print(f'{node_class.__name__}: refused to start: {error}', file=sys.stderr)
        status = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        if getattr(getattr(node, 'ticker', None), 'failed', None) is not None:
            status = 1
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
