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
Fuzz the parameters: the three tables, params files and the run-time paths.

``validate`` of the three parameter tables, ``load_params_file`` on hostile YAML files,
and the run-time paths (``ControllerSupervisor.propose``, ``SimStepper.reconfigure``,
``Bridge.reconfigure``) with values of every type; whatever is accepted must be of the
spec's type and within its range.
"""

import dataclasses
import json
import math
from pathlib import Path
import tempfile

from pvtol_bridge.params import BRIDGE_PARAMS, NODE_NAME as BRIDGE_NODE
from pvtol_control.nodes.params import CONTROLLER_PARAMS
from pvtol_control.nodes.params import NODE_NAME as CONTROLLER_NODE
from pvtol_control.nodes.paramspec import load_params_file, ParamError, validate
from pvtol_control.nodes.supervisor import ControllerSupervisor
from pvtol_sim.params import NODE_NAME as SIM_NODE_NAME, SIM_PARAMS
from pvtol_sim.plant import SimConfig
from pvtol_sim.stepper import SimStepper

from .bridge import BridgeUnderTest
from .common import check_values, Hostile, short, Tally


YAML_VALUES = ('.nan', '.inf', '-.inf', '1.0e400', '1e400', '9' * 400, '-9' * 1, '0x7fffffff',
               '~', 'null', 'yes', 'no', 'on', "'0.1'", '[1.0, 2.0]', '{a: 1}', '!!binary aGk=',
               '2001-12-14', '1_000.0', '0.1', '1.0', '100000.0', '-1.0', '4.9e-324', '""',
               '&a 1.0', '*a', '!!float 1', '!!python/object:os.system ls', '0o17', '.NaN',
               '"\\x00"', '!!str 0.1', '!!int 3', '[[[[[[[[]]]]]]]]', '? a : b')


def hostile_yaml(h, node, specs):
    """Return the text of a hostile ROS 2 params file for ``node``."""
    rng = h.rng
    r = rng.random()
    if r < 0.05:
        return bytes(rng.randrange(256) for _ in range(rng.randint(0, 200)))
    if r < 0.06:   # deep enough for a RecursionError in PyYAML's composer (it is slow)
        depth = rng.randint(300, 700) if rng.random() < 0.1 else rng.randint(1, 50)
        return '[' * depth + ']' * rng.randint(0, depth)
    if r < 0.10:
        return rng.choice(('', '---', '- a\n- b', '42', 'null', '{', 'a: [', '\t: x',
                           'a: &x [*x]', 'a: 1\na: 2', '\ufeffx: 1', '%YAML 9.9\n---\na: 1'))
    if r < 0.12:   # a small billion laughs
        lines = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
        for i in range(1, 6):
            prev = chr(ord('a') + i - 1)
            name = chr(ord('a') + i)
            lines.append(f'{name}: &{name} [' + ','.join([f'*{prev}'] * 9) + ']')
        return '\n'.join(lines) + '\n'
    key = rng.choice((node, f'/{node}', '/**', f'/ns/{node}', 'other', 42, '', '/**/' + node))
    lines = [f'{key}:']
    if rng.random() < 0.05:
        lines.append(rng.choice(('  ros__parameters: 5', '  ros__parameters:', '  other: {}',
                                 '  - a', '  ros__parameters: [1, 2]')))
        return '\n'.join(lines) + '\n'
    lines.append('  ros__parameters:')
    for _ in range(rng.randint(1, 6)):
        spec = rng.choice(specs)
        if rng.random() < 0.5:
            value = rng.choice(YAML_VALUES)
        else:
            v = h.param(spec)
            value = json.dumps(v) if isinstance(v, (bool, int, float, str, list)) \
                and not (isinstance(v, str) and len(v) > 100) else 'null'
            if isinstance(v, float) and math.isfinite(v):
                value = repr(v)
        name = spec.name if rng.random() < 0.95 else rng.choice(('unknown', '"a1"', '1', '~'))
        lines.append(f'    {name}: {value}')
    return '\n'.join(lines) + '\n'


def fuzz_params(n, seed):
    """Feed ``n`` hostile parameter sets (files, dicts, run-time changes); return the Tally."""
    tally = Tally('params')
    h = Hostile(seed)
    rng = h.rng
    tables = ((CONTROLLER_NODE, CONTROLLER_PARAMS), (SIM_NODE_NAME, SIM_PARAMS),
              (BRIDGE_NODE, BRIDGE_PARAMS))
    sup = ControllerSupervisor()
    stepper = SimStepper(SimConfig())
    under = BridgeUnderTest()
    with tempfile.TemporaryDirectory(prefix='pvtol-stress-') as tmp:
        paths = [Path(tmp) / f'params{i}.yaml' for i in range(16)]
        while tally.inputs < n:
            r = rng.random()
            node, specs = rng.choice(tables)
            what = 'file' if r < 0.2 else 'validate' if r < 0.6 else 'propose' if r < 0.8 \
                else 'sim reconfigure' if r < 0.95 else 'bridge reconfigure'
            try:
                if what == 'file':
                    path = rng.choice(paths)
                    text = hostile_yaml(h, node, specs)
                    if isinstance(text, bytes):
                        path.write_bytes(text)
                    else:
                        path.write_text(text, encoding='utf-8')
                    try:
                        values = load_params_file(str(path), node, specs)
                        tally.commands += 1
                        check_values(tally, specs, values, 'load_params_file')
                    except ParamError as error:
                        tally.refuse(f'file: {short(str(error).split(": ", 1)[-1])}')
                elif what == 'validate':
                    try:
                        values = validate(specs, h.changes(specs))
                        tally.commands += 1
                        check_values(tally, specs, values, 'validate')
                    except ParamError as error:
                        tally.refuse(f'validate: {short(str(error).split(": ")[-1])}')
                elif what == 'propose':
                    ok, why = sup.propose(h.changes(CONTROLLER_PARAMS))
                    tally.commands += ok
                    if not ok:
                        tally.refuse(f'propose: {short(why.split(": ")[-1])}')
                    check_values(tally, CONTROLLER_PARAMS, sup.values, 'propose')
                    cfg = sup.config
                    if not cfg.u1_min < cfg.u1_max:
                        tally.violate('propose: u1_min >= u1_max accepted', cfg)
                elif what == 'sim reconfigure':
                    ok, why = stepper.reconfigure(h.changes(SIM_PARAMS, 0.1))
                    tally.commands += ok
                    if not ok:
                        tally.refuse(f'sim reconfigure: {short(why.split(": ")[-1])}')
                    check_values(tally, SIM_PARAMS, dataclasses.asdict(stepper.plant.config),
                                 'sim reconfigure')
                else:
                    b = under.bridge
                    proposed = dict(b.values, **h.changes(BRIDGE_PARAMS))
                    try:
                        b.reconfigure(proposed)
                        tally.commands += 1
                    except ParamError as error:
                        tally.refuse(f'bridge reconfigure: {short(str(error).split(": ")[-1])}')
                    check_values(tally, BRIDGE_PARAMS, b.values, 'bridge reconfigure')
            except Exception as error:  # noqa: B902  (an escape is what is counted)
                tally.escape(what, error, (node, text if what == 'file' else ''))
                sup, stepper, under = (ControllerSupervisor(), SimStepper(SimConfig()),
                                       BridgeUnderTest())
            tally.inputs += 1
    return tally
