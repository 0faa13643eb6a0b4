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
Collection rules for the whole repository's test run.

Where ROS 2 is sourced, launch_testing's pytest plugin imports every test module itself,
by its bare name, to look for a launch test; the three packages' ament linter tests
share their names (test_flake8.py, ...), so a run over the whole tree would stop with
an import-path mismatch.  Only the topic-level tests (test/test_ros_*.py) are launch
tests: every other module is collected here first, the ordinary way.
"""

import pytest


@pytest.hookimpl(tryfirst=True)
def pytest_pycollect_makemodule(module_path, parent):
    if module_path.name.startswith('test_ros_'):
        return None
    return pytest.Module.from_parent(parent, path=module_path)
