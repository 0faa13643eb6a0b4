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

"""Parameter descriptions: refusals with reasons, params files, the config/ directory."""

import math
from pathlib import Path

from pvtol_control.nodes.params import CONTROLLER_PARAMS
from pvtol_control.nodes.paramspec import (check_value, load_params_file, node_section,
                                           ParamError, ParamSpec, validate)
import pytest

CONFIG = Path(__file__).resolve().parents[3] / 'config'
SPEC = ParamSpec('gain', 1.0, 'a gain', 0.0, 10.0)


@pytest.mark.parametrize('value, reason', [
    (1, 'is an integer but the parameter is a float'),
    (math.nan, 'not finite'),
    (math.inf, 'not finite'),
    (-0.5, 'below the minimum 0.0'),
    (11.0, 'above the maximum 10.0'),
    (True, 'expected a number'),
    ('1.0', 'expected a number'),
])
def test_bad_values_are_refused_with_a_reason(value, reason):
    with pytest.raises(ParamError, match=reason):
        check_value(SPEC, value)


def test_good_values_and_other_kinds():
    assert check_value(SPEC, 10.0) == 10.0
    assert check_value(ParamSpec('on', False, ''), True) is True
    with pytest.raises(ParamError, match='true or false'):
        check_value(ParamSpec('on', False, ''), 1)
    with pytest.raises(ParamError, match='not one of'):
        check_value(ParamSpec('mode', 'a', '', choices=('a', 'b')), 'c')
    with pytest.raises(ParamError, match='unknown parameter'):
        validate((SPEC,), {'gian': 1.0})


def test_node_section_precedence():
    doc = {'/**': {'ros__parameters': {'a': 1.0, 'b': 1.0}},
           '/**/ctrl': {'ros__parameters': {'b': 2.0}},
           'other': {'ros__parameters': {'a': 9.0}}}
    assert node_section(doc, 'ctrl') == {'a': 1.0, 'b': 2.0}
    assert node_section({'/pvtol/ctrl': {'ros__parameters': {'c': 3.0}}}, 'ctrl') == {'c': 3.0}
    with pytest.raises(ParamError, match='ros__parameters'):
        node_section({'ctrl': {'a': 1.0}}, 'ctrl')


def test_every_config_file_is_valid_for_the_controller():
    files = sorted(CONFIG.glob('*.yaml'))
    assert files
    for path in files:
        values = load_params_file(path, 'pvtol_controller', CONTROLLER_PARAMS)
        assert values['rate_hz'] > 0.0


def test_params_file_errors_name_the_file(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/pvtol_controller:\n  ros__parameters:\n    k11: -1.0\n')
    with pytest.raises(ParamError, match=r'bad.yaml \[pvtol_controller\]: k11'):
        load_params_file(bad, 'pvtol_controller', CONTROLLER_PARAMS)
    bad.write_text('[unclosed')
    with pytest.raises(ParamError, match='not valid YAML'):
        load_params_file(bad, 'pvtol_controller')


@pytest.mark.parametrize('value', [10**400, -(10**400)], ids=['+10**400', '-10**400'])
def test_a_huge_integer_is_refused_with_a_reason_not_an_overflow(value):
    spec = ParamSpec('seed', 0, 'a seed', 0, 2**31 - 1)
    with pytest.raises(ParamError, match='(above the maximum|below the minimum)'):
        check_value(spec, value)
    with pytest.raises(ParamError, match='is an integer but the parameter is a float'):
        check_value(SPEC, value)


def test_a_value_too_long_to_print_is_refused_with_a_short_reason():
    with pytest.raises(ParamError, match='an integer of 16610 bits') as error:
        check_value(SPEC, 10**5000)        # repr() of it raises ValueError in Python 3.11
    assert len(str(error.value)) < 200
    with pytest.raises(ParamError, match=r'expected a number, got .{77}\.\.\.$'):
        check_value(SPEC, '9' * 10000)


@pytest.mark.parametrize('content, reason', [
    (b'pvtol_controller:\n  ros__parameters:\n    a1: \xff\xfe\n', 'not UTF-8 text'),
    (b'[' * 5000, 'nested too deeply'),
    (b'pvtol_controller:\n  ros__parameters:\n    a1: ' + b'9' * 5000 + b'\n', 'not valid YAML'),
], ids=['not-utf8', 'deep', 'long-int'])
def test_a_hostile_params_file_is_refused_with_a_reason(tmp_path, content, reason):
    path = tmp_path / 'hostile.yaml'
    path.write_bytes(content)
    with pytest.raises(ParamError, match=reason):
        load_params_file(path, 'pvtol_controller', CONTROLLER_PARAMS)
