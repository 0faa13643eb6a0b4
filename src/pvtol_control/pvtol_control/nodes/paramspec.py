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
Parameter descriptions shared by the ROS nodes and the embedded runner.

A node declares each parameter from its ``ParamSpec`` (default, range, description,
read-only flag) and validates every change with ``check_value``; the embedded runner
reads the same ROS 2 params files through ``load_params_file`` and validates them the
same way.  So a value that a node would refuse is refused off-ROS too, with the same
reason.
"""

from dataclasses import dataclass
import math

import yaml


class ParamError(ValueError):
    """A parameter value was refused; the message says which and why."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its name, default (which fixes its type), range and meaning."""

    name: str
    default: object
    description: str
    low: float = None
    high: float = None
    read_only: bool = False
    choices: tuple = ()

    @property
    def kind(self):
        """Return the parameter's type name: 'bool', 'int', 'float' or 'str'."""
        return type(self.default).__name__


def _shown(value):
    """Return ``repr(value)`` cut short; a huge integer only by its size (its repr can raise)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**30:
        return f'an integer of {value.bit_length()} bits'
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + '...'


def check_value(spec, value):
    """Return ``value`` if ``spec`` accepts it, else raise ParamError with the reason."""
    kind = spec.kind
    if kind == 'bool':
        if not isinstance(value, bool):
            raise ParamError(f'{spec.name}: expected true or false, got {_shown(value)}')
        return value
    if kind == 'str':
        if not isinstance(value, str):
            raise ParamError(f'{spec.name}: expected a string, got {_shown(value)}')
        if spec.choices and value not in spec.choices:
            raise ParamError(f'{spec.name}: {_shown(value)} is not one of '
                             f'{", ".join(spec.choices)}')
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamError(f'{spec.name}: expected a number, got {_shown(value)}')
    if kind == 'float' and isinstance(value, int):
        write = repr(float(value)) if abs(value) <= 10**30 else 'it with a decimal point'
        raise ParamError(f'{spec.name}: {_shown(value)} is an integer but the parameter is a '
                         f'float (rclpy refuses it): write {write}')
    if kind == 'int' and not isinstance(value, int):
        raise ParamError(f'{spec.name}: expected an integer, got {_shown(value)}')
    # An int is always finite; math.isfinite would raise OverflowError on a huge one.
    if isinstance(value, float) and not math.isfinite(value):
        raise ParamError(f'{spec.name}: {_shown(value)} is not finite')
    if spec.low is not None and value < spec.low:
        raise ParamError(f'{spec.name}: {_shown(value)} is below the minimum {spec.low!r}')
    if spec.high is not None and value > spec.high:
        raise ParamError(f'{spec.name}: {_shown(value)} is above the maximum {spec.high!r}')
    return value


def defaults(specs):
    """Return the default value of every parameter in ``specs``, by name."""
    return {s.name: s.default for s in specs}


def validate(specs, values):
    """Return the defaults overridden by ``values``, each checked; unknown names are refused."""
    by_name = {s.name: s for s in specs}
    result = defaults(specs)
    for name, value in values.items():
        if name not in by_name:
            raise ParamError(f'unknown parameter {name!r} (known: {", ".join(sorted(by_name))})')
        result[name] = check_value(by_name[name], value)
    return result


def build(cls, specs, values):
    """
    Build an instance of dataclass ``cls`` from validated ``values`` over ``specs``' defaults.

    Only the fields ``cls`` has are taken, so a node's extra parameters may be present.
    """
    merged = validate(specs, values)
    return cls(**{k: merged[k] for k in cls.__dataclass_fields__})


def whole_ratio(fast, slow, what):
    """
    Return ``fast / slow`` as an integer, or raise ParamError saying what must divide what.

    The physics step must fit a whole number of times into the controller's and each
    sensor's period, or the sampled loop would not be the one the ROS graph runs.
    """
    n = round(fast / slow)
    if n < 1 or abs(n * slow - fast) > 1e-9 * fast:
        raise ParamError(f'physics_rate_hz ({fast:g}) must be a whole multiple of {what} '
                         f'({slow:g})')
    return n


def node_section(document, node_name):
    """
    Return the ``ros__parameters`` of ``node_name`` in a parsed ROS 2 params file.

    Keys that apply to the node, in increasing precedence: ``/**``, then the node's own
    name written as ``node``, ``/node``, ``/**/node`` or ``/<namespace>/node``.
    """
    if not isinstance(document, dict):
        raise ParamError('a params file must map node names to {ros__parameters: ...}')
    merged = {}
    ordered = sorted(document.items(), key=lambda kv: kv[0] != '/**')
    for key, body in ordered:
        name = str(key).rstrip('/')
        applies = name == '/**' or name.split('/')[-1] == node_name
        if not applies:
            continue
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            raise ParamError(f'{key}: expected a ros__parameters mapping')
        params = body['ros__parameters'] or {}
        if not isinstance(params, dict):
            raise ParamError(f'{key}: ros__parameters must be a mapping')
        merged.update(params)
    return merged


def load_params_file(path, node_name, specs=None):
    """Read ``node_name``'s parameters from a ROS 2 params file, validated if ``specs``."""
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except OSError as error:
        raise ParamError(f'cannot read params file {path}: {error.strerror}') from None
    except UnicodeDecodeError as error:
        raise ParamError(f'params file {path} is not UTF-8 text ({error.reason} at byte '
                         f'{error.start})') from None
    except RecursionError:
        raise ParamError(f'params file {path} is nested too deeply') from None
    except (yaml.YAMLError, ValueError) as error:
        # ValueError: PyYAML's int() of a literal longer than Python's 4300 digits
        raise ParamError(f'params file {path} is not valid YAML: {error}') from None
    values = node_section(document, node_name)
    if specs is None:
        return values
    try:
        return validate(specs, values)
    except ParamError as error:
        raise ParamError(f'{path} [{node_name}]: {error}') from None
