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
Lint that runs without ROS: flake8 with ament_flake8's rules, and license headers.

The three ament linter tests in each package run these checks with ROS 2's own tools
where ROS is sourced; this test keeps the same rules enforced on a machine without it.
"""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
HEADER = '# Licensed under the Apache License, Version 2.0 (the "License");'


def python_files():
    out = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard',
                          '*.py'], cwd=ROOT, capture_output=True, text=True, check=True)
    return [ROOT / p for p in out.stdout.split() if (ROOT / p).is_file()]


def test_flake8_with_ament_rules():
    result = subprocess.run([sys.executable, '-m', 'flake8', '--config', str(ROOT / '.flake8'),
                             *map(str, python_files())],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


# ament_pep257's "ament" convention: pydocstyle with exactly these codes ignored.
AMENT_PEP257_IGNORE = 'D100,D101,D102,D103,D104,D105,D106,D107,D203,D212,D404'
# ament_pep257 (Jazzy) calls pydocstyle's check() with the codes and ignore_decorators
# only, so no decorator counts as a property there: a @property's docstring must be in
# the imperative mood too (D401).  pydocstyle's own default exempts them, which let two
# D401 through that colcon test found.  A name no decorator has turns the exemption off.
NO_PROPERTY_DECORATORS = '--property-decorators=__ament_pep257_has_none__'


def test_pydocstyle_with_ament_pep257_rules():
    result = subprocess.run([sys.executable, '-m', 'pydocstyle', f'--ignore={AMENT_PEP257_IGNORE}',
                             NO_PROPERTY_DECORATORS, *map(str, python_files())],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_python_file_has_the_license_header():
    missing = [str(p.relative_to(ROOT)) for p in python_files()
               if HEADER not in p.read_text(encoding='utf-8')]
    assert not missing, 'no Apache-2.0 header in: ' + ', '.join(missing)
