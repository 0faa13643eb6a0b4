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
rclpy plumbing shared by the nodes: declaring ParamSpecs, refusing changes, spinning.

This module imports rclpy and message types; the cores never import it.
"""

import signal
import sys

from pvtol_control.nodes.paramspec import ParamError
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException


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

    Each handler is a waitable the executor walks on every wake (about 170 a second in
    the controller), and on a publisher the defaults only repeat what the subscriber
    on the other end reports itself (incompatible QoS or type).  Subscriptions keep
    theirs: there a mismatch means our node receives nothing, and it says so.
    """
    return node.create_publisher(msg_type, topic, qos,
                                 event_callbacks=PublisherEventCallbacks(
                                     use_default_callbacks=False))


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
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
