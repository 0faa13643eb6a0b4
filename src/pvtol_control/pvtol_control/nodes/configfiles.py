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

"""Finding the params files of config/ both in a source checkout and after colcon build."""

import os
from pathlib import Path

PACKAGE = 'pvtol_control'
PAPER_CONFIG = 'paper.yaml'


def config_dir():
    """
    Return the directory holding the project's params files.

    After ``colcon build`` that is ``share/pvtol_control/config``; in a source checkout
    (or an editable install) it is the repository's ``config/``.
    """
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory(PACKAGE)) / 'config'
        if share.is_dir():
            return share
    except (ImportError, LookupError, ValueError):
        pass
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / 'config'
        if (candidate / PAPER_CONFIG).is_file():
            return candidate
    raise FileNotFoundError(
        'cannot find the config/ directory: pass a params file explicitly '
        f'(looked in the {PACKAGE} share directory and above {here})')


def find_config(name=PAPER_CONFIG):
    """Path of the params file ``name`` (a bare name or an existing path)."""
    if os.path.sep in name or Path(name).is_file():
        return Path(name)
    return config_dir() / name
