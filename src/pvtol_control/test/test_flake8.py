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

"""ament_flake8 over this package (runs where ROS 2 Jazzy's ament_lint is installed)."""

from pathlib import Path

import pytest

main_with_errors = pytest.importorskip(
    'ament_flake8.main', reason='ament_flake8 is not installed (source ROS 2 Jazzy); '
    'test/test_lint.py runs flake8 with the same rules').main_with_errors


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    package = str(Path(__file__).resolve().parents[1])
    rc, errors = main_with_errors(argv=[package])
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)
